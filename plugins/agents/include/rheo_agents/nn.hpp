// Small neural-network pieces for the agents, on the libtorch C++ frontend API that libtorch
// 1.13 (Debian) and 2.x (pip) share: a seeded RNG of our own (so checkpoints hold every random
// stream and nothing depends on torch's global generator), an MLP with explicit parameters, and
// Adam with inspectable state (the same update as torch.optim.Adam).
#pragma once

#include "rheo_agents/kernels.hpp"
#include "rheo_agents/npz.hpp"

#include <torch/torch.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace rheo::agents {

// mt19937_64 with uniform and normal draws of our own (no distribution objects with hidden state),
// so the whole stream state is the engine's state and is saved as text.
class Rng {
 public:
  explicit Rng(std::uint64_t seed = 1) : engine_(seed) {}
  void seed(std::uint64_t s) { engine_.seed(s); }
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal();  // Box-Muller, one value per call
  std::uint64_t index(std::uint64_t n) { return static_cast<std::uint64_t>(uniform() * double(n)) % n; }
  std::uint64_t next() { return engine_(); }
  std::string state() const;
  void set_state(const std::string& s);

 private:
  std::mt19937_64 engine_;
};

// Sets the GEMM threads of this process (REFERENCES.md §7: OpenBLAS threads competing with OpenMP
// threads cost 4x): `threads` to OpenBLAS's pool and libtorch's OpenMP pool at 1, or, when the
// GEMMs go to oneDNN (bfloat16, which runs on libtorch's OpenMP pool), the other way round.
void set_torch_threads(int threads, bool onednn_gemms = false);

// A fully connected ReLU network: sizes {in, h1, ..., out}; no activation after the last layer.
// Weights [out, in] as torch.nn.Linear (y = x W^T + b), initialised like torch.nn.Linear
// (U(-1/sqrt(in), 1/sqrt(in)) for weights and biases), from our Rng.
class Mlp {
 public:
  Mlp() = default;
  Mlp(std::vector<std::int64_t> sizes, Rng& rng);
  // An MLP over existing tensors (e.g. views into one flat parameter buffer): weights[l] is
  // [sizes[l+1], sizes[l]], biases[l] [sizes[l+1]]; they are shared, not copied.
  Mlp(std::vector<std::int64_t> sizes, std::vector<torch::Tensor> weights, std::vector<torch::Tensor> biases);

  torch::Tensor forward(const torch::Tensor& x) const;
  std::vector<torch::Tensor> parameters() const;  // w0, b0, w1, b1, ...
  const std::vector<torch::Tensor>& weights() const { return weights_; }
  const std::vector<torch::Tensor>& biases() const { return biases_; }
  const std::vector<std::int64_t>& sizes() const { return sizes_; }
  bool empty() const { return weights_.empty(); }

  void copy_from(const Mlp& other);                // hard copy (targets at start)
  void polyak_from(const Mlp& other, double tau);  // this = (1 - tau) this + tau other

  // Arrays "<prefix>.<layer>.weight" / ".bias" (float32), readable by numpy.
  void save(NpzArchive& out, const std::string& prefix) const;
  void load(const NpzArchive& in, const std::string& prefix, const std::string& file);

 private:
  std::vector<std::int64_t> sizes_;
  std::vector<torch::Tensor> weights_, biases_;
};

// Adam (Kingma & Ba), bias-corrected, as torch.optim.Adam with weight decay 0.
class Adam {
 public:
  Adam() = default;
  Adam(std::vector<torch::Tensor> params, double lr, double beta1 = 0.9, double beta2 = 0.999,
       double eps = 1e-8);
  // Flat mode: every parameter is a contiguous view into `flat` (float32, 1-D) and together they
  // cover it exactly; the moments are kept flat as well, so one step is six whole-buffer
  // operations (step_flat) instead of six per tensor. The arithmetic per element is the same.
  Adam(torch::Tensor flat, std::vector<torch::Tensor> params, double lr, double beta1 = 0.9,
       double beta2 = 0.999, double eps = 1e-8);
  void step(const std::vector<torch::Tensor>& grads);
  // Flat mode only: `grad` laid out like the flat parameter buffer.
  void step_flat(const torch::Tensor& grad);
  // Flat mode only, for a fused loop of the caller's own (kernels::adam_step) in place of
  // step_flat(): advances the step count and returns this step's coefficients; the moments are
  // m_flat() / v_flat(), laid out like the flat parameter buffer.
  kernels::AdamCoefficients begin_flat_step();
  float* m_flat() { return m_flat_.data_ptr<float>(); }
  float* v_flat() { return v_flat_.data_ptr<float>(); }
  std::int64_t steps() const { return step_; }
  double lr() const { return lr_; }

  void save(NpzArchive& out, const std::string& prefix) const;
  void load(const NpzArchive& in, const std::string& prefix, const std::string& file);

 private:
  std::vector<torch::Tensor> params_, m_, v_;
  torch::Tensor flat_, m_flat_, v_flat_, denom_;  // flat mode (defined) only
  double lr_ = 1e-3, beta1_ = 0.9, beta2_ = 0.999, eps_ = 1e-8;
  std::int64_t step_ = 0;
};

// Offset (in elements) of the contiguous float32 view `piece` inside the 1-D buffer `flat`;
// throws unless the piece lies wholly inside it.
std::int64_t offset_in(const torch::Tensor& flat, const torch::Tensor& piece);

// Tensor <-> npz (float32, contiguous copies).
NpyArray to_npy(const torch::Tensor& t);
void copy_from_npy(torch::Tensor& dst, const NpyArray& a, const std::string& what);

}  // namespace rheo::agents
