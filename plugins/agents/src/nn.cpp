#include "rheo_agents/nn.hpp"

#include <rheo/errors.hpp>

#include <cmath>
#include <cstring>
#include <dlfcn.h>
#include <numbers>
#include <sstream>

namespace rheo::agents {

double Rng::normal() {
  // 1 - uniform() lies in (0, 1], so the log is finite.
  const double u1 = 1.0 - uniform();
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

std::string Rng::state() const {
  std::ostringstream s;
  s << engine_;
  return s.str();
}

void Rng::set_state(const std::string& text) {
  std::istringstream s(text);
  s >> engine_;
  if (!s) throw Error("corrupt random-generator state in checkpoint");
}

void set_torch_threads(int threads, bool onednn_gemms) {
  if (threads < 1) threads = 1;
  // The arithmetic of these networks is GEMMs, which libtorch hands to its BLAS (OpenBLAS here,
  // with its own pthread pool): `threads` goes to that pool. libtorch's OpenMP pool would only
  // split the small elementwise operations, and two pools on the same cores spin against each
  // other (measured: 2 + 2 threads made one SAC update 20x slower on the loaded 2-core machine),
  // so libtorch itself stays on one thread.
  using SetThreads = void (*)(int);
  const int blas = onednn_gemms ? 1 : threads, omp = onednn_gemms ? threads : 1;
  if (auto* f = reinterpret_cast<SetThreads>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(blas);
  if (torch::get_num_threads() != omp) torch::set_num_threads(omp);
}

Mlp::Mlp(std::vector<std::int64_t> sizes, Rng& rng) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw Error("Mlp needs at least an input and an output size");
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    const std::int64_t in = sizes_[l], out = sizes_[l + 1];
    const double bound = 1.0 / std::sqrt(double(in));
    std::vector<float> w(static_cast<std::size_t>(in * out)), b(static_cast<std::size_t>(out));
    for (auto& x : w) x = static_cast<float>(rng.uniform(-bound, bound));
    for (auto& x : b) x = static_cast<float>(rng.uniform(-bound, bound));
    weights_.push_back(torch::from_blob(w.data(), {out, in}, torch::kFloat32).clone().requires_grad_(true));
    biases_.push_back(torch::from_blob(b.data(), {out}, torch::kFloat32).clone().requires_grad_(true));
  }
}

Mlp::Mlp(std::vector<std::int64_t> sizes, std::vector<torch::Tensor> weights, std::vector<torch::Tensor> biases)
    : sizes_(std::move(sizes)), weights_(std::move(weights)), biases_(std::move(biases)) {
  if (sizes_.size() < 2 || weights_.size() != sizes_.size() - 1 || biases_.size() != weights_.size())
    throw Error("Mlp: sizes, weights and biases do not match");
  for (std::size_t l = 0; l < weights_.size(); ++l)
    if (weights_[l].sizes() != torch::IntArrayRef{sizes_[l + 1], sizes_[l]} ||
        biases_[l].sizes() != torch::IntArrayRef{sizes_[l + 1]})
      throw Error("Mlp: layer " + std::to_string(l) + " has the wrong shape");
}

torch::Tensor Mlp::forward(const torch::Tensor& x) const {
  torch::Tensor h = x;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    h = torch::nn::functional::linear(h, weights_[l], biases_[l]);
    if (l + 1 < weights_.size()) h = torch::relu(h);
  }
  return h;
}

std::vector<torch::Tensor> Mlp::parameters() const {
  std::vector<torch::Tensor> p;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    p.push_back(weights_[l]);
    p.push_back(biases_[l]);
  }
  return p;
}

void Mlp::copy_from(const Mlp& other) {
  torch::NoGradGuard no_grad;
  auto dst = parameters(), src = other.parameters();
  for (std::size_t i = 0; i < dst.size(); ++i) dst[i].copy_(src[i]);
}

void Mlp::polyak_from(const Mlp& other, double tau) {
  torch::NoGradGuard no_grad;
  auto dst = parameters(), src = other.parameters();
  for (std::size_t i = 0; i < dst.size(); ++i) dst[i].mul_(1.0 - tau).add_(src[i], tau);
}

void Mlp::save(NpzArchive& out, const std::string& prefix) const {
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    out[prefix + "." + std::to_string(l) + ".weight"] = to_npy(weights_[l]);
    out[prefix + "." + std::to_string(l) + ".bias"] = to_npy(biases_[l]);
  }
}

void Mlp::load(const NpzArchive& in, const std::string& prefix, const std::string& file) {
  torch::NoGradGuard no_grad;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    const std::string w = prefix + "." + std::to_string(l) + ".weight";
    const std::string b = prefix + "." + std::to_string(l) + ".bias";
    copy_from_npy(weights_[l], require(in, w, file), file + ":" + w);
    copy_from_npy(biases_[l], require(in, b, file), file + ":" + b);
  }
}

Adam::Adam(std::vector<torch::Tensor> params, double lr, double beta1, double beta2, double eps)
    : params_(std::move(params)), lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps) {
  for (const auto& p : params_) {
    m_.push_back(torch::zeros_like(p).detach());
    v_.push_back(torch::zeros_like(p).detach());
  }
}

std::int64_t offset_in(const torch::Tensor& flat, const torch::Tensor& piece) {
  if (flat.dim() != 1 || flat.scalar_type() != torch::kFloat32 || piece.scalar_type() != torch::kFloat32 ||
      !flat.is_contiguous() || !piece.is_contiguous())
    throw Error("offset_in: needs a contiguous 1-D float32 buffer and a contiguous float32 piece");
  const std::int64_t offset = piece.data_ptr<float>() - flat.data_ptr<float>();
  if (offset < 0 || offset + piece.numel() > flat.numel()) throw Error("offset_in: the piece lies outside the buffer");
  return offset;
}

Adam::Adam(torch::Tensor flat, std::vector<torch::Tensor> params, double lr, double beta1, double beta2, double eps)
    : params_(std::move(params)), lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps) {
  torch::NoGradGuard no_grad;
  flat_ = flat;
  m_flat_ = torch::zeros_like(flat_);
  v_flat_ = torch::zeros_like(flat_);
  denom_ = torch::empty_like(flat_);
  std::int64_t covered = 0;
  for (const auto& p : params_) {
    const std::int64_t offset = offset_in(flat_, p);
    m_.push_back(m_flat_.narrow(0, offset, p.numel()).view(p.sizes()));
    v_.push_back(v_flat_.narrow(0, offset, p.numel()).view(p.sizes()));
    covered += p.numel();
  }
  if (covered != flat_.numel()) throw Error("Adam: the parameters do not cover the flat buffer exactly");
}

void Adam::step_flat(const torch::Tensor& grad) {
  if (!flat_.defined()) throw Error("Adam::step_flat on an optimiser built from separate tensors");
  torch::NoGradGuard no_grad;
  ++step_;
  const double bias1 = 1.0 - std::pow(beta1_, double(step_));
  const double bias2 = 1.0 - std::pow(beta2_, double(step_));
  const double step_size = lr_ / bias1;
  const double bias2_sqrt = std::sqrt(bias2);
  // The same operations as step(), in place on preallocated buffers.
  m_flat_.mul_(beta1_).add_(grad, 1.0 - beta1_);
  v_flat_.mul_(beta2_).addcmul_(grad, grad, 1.0 - beta2_);
  at::sqrt_out(denom_, v_flat_);
  denom_.div_(bias2_sqrt).add_(eps_);
  flat_.addcdiv_(m_flat_, denom_, -step_size);
}

kernels::AdamCoefficients Adam::begin_flat_step() {
  if (!flat_.defined()) throw Error("Adam::begin_flat_step on an optimiser built from separate tensors");
  ++step_;
  const double bias1 = 1.0 - std::pow(beta1_, double(step_));
  const double bias2 = 1.0 - std::pow(beta2_, double(step_));
  // float32 coefficients, as the tensor operations of step() apply their double scalars.
  return {static_cast<float>(beta1_), static_cast<float>(1.0 - beta1_), static_cast<float>(beta2_),
          static_cast<float>(1.0 - beta2_), static_cast<float>(lr_ / bias1), static_cast<float>(std::sqrt(bias2)),
          static_cast<float>(eps_)};
}

void Adam::step(const std::vector<torch::Tensor>& grads) {
  torch::NoGradGuard no_grad;
  ++step_;
  const double bias1 = 1.0 - std::pow(beta1_, double(step_));
  const double bias2 = 1.0 - std::pow(beta2_, double(step_));
  const double step_size = lr_ / bias1;
  const double bias2_sqrt = std::sqrt(bias2);
  for (std::size_t i = 0; i < params_.size(); ++i) {
    const auto& g = grads[i];
    m_[i].mul_(beta1_).add_(g, 1.0 - beta1_);
    v_[i].mul_(beta2_).addcmul_(g, g, 1.0 - beta2_);
    const auto denom = (v_[i].sqrt() / bias2_sqrt).add_(eps_);
    params_[i].addcdiv_(m_[i], denom, -step_size);
  }
}

void Adam::save(NpzArchive& out, const std::string& prefix) const {
  for (std::size_t i = 0; i < params_.size(); ++i) {
    out[prefix + ".m." + std::to_string(i)] = to_npy(m_[i]);
    out[prefix + ".v." + std::to_string(i)] = to_npy(v_[i]);
  }
  out[prefix + ".step"] = NpyArray::from_int64s({step_}, {1});
}

void Adam::load(const NpzArchive& in, const std::string& prefix, const std::string& file) {
  for (std::size_t i = 0; i < params_.size(); ++i) {
    const std::string m = prefix + ".m." + std::to_string(i), v = prefix + ".v." + std::to_string(i);
    copy_from_npy(m_[i], require(in, m, file), file + ":" + m);
    copy_from_npy(v_[i], require(in, v, file), file + ":" + v);
  }
  step_ = require(in, prefix + ".step", file).int64s().at(0);
}

NpyArray to_npy(const torch::Tensor& t) {
  const auto c = t.detach().to(torch::kFloat32).contiguous();
  std::vector<std::int64_t> shape(c.sizes().begin(), c.sizes().end());
  std::vector<float> v(static_cast<std::size_t>(c.numel()));
  if (!v.empty()) std::memcpy(v.data(), c.data_ptr<float>(), v.size() * sizeof(float));
  return NpyArray::from_floats(v, shape);
}

void copy_from_npy(torch::Tensor& dst, const NpyArray& a, const std::string& what) {
  std::vector<std::int64_t> shape(dst.sizes().begin(), dst.sizes().end());
  if (a.dtype != "<f4" || a.shape != shape)
    throw Error(what + ": shape or dtype does not match this agent's network (was it trained for another task?)");
  auto v = a.floats();
  torch::NoGradGuard no_grad;
  dst.copy_(torch::from_blob(v.data(), dst.sizes(), torch::kFloat32));
}

}  // namespace rheo::agents
