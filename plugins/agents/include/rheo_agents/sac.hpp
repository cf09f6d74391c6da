// Soft Actor-Critic (Haarnoja et al. 2018, with automatic temperature), following the
// Stable-Baselines3 update order: temperature, then critics, then actor, then Polyak targets.
#pragma once

#include "rheo_agents/job_pair.hpp"
#include "rheo_agents/nn.hpp"
#include "rheo_agents/replay_buffer.hpp"

#include <rheo/agent.hpp>
#include <rheo/config.hpp>
#include <rheo/context.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace rheo::agents {

struct SacParams {
  std::vector<std::int64_t> hidden_sizes{256, 256};
  double actor_lr = 3e-4;    // the paper's values
  double critic_lr = 1e-3;
  double alpha_lr = 1e-3;
  double gamma = 0.9;
  double tau = 0.005;
  std::int64_t batch_size = 256;
  std::int64_t replay_size = 1000000;
  std::int64_t warmup_steps = 100;  // uniform random actions, no updates (SB3 learning_starts)
  std::int64_t updates_per_step = 1;
  double initial_alpha = 1.0;
  bool auto_alpha = true;
  double target_entropy_per_action = -1.0;  // target entropy = this x dim(A)
  double log_std_min = -20.0, log_std_max = 2.0;
  int threads = 1;  // >= 2: the update's job pairs on two threads (JobPair); every GEMM single-threaded
  // Precision of the hidden-to-hidden GEMMs of the update: false = float32 everywhere; true =
  // bfloat16 inputs with float32 accumulation (oneDNN), first and last layers, Adam, the targets
  // and all stored parameters float32. Off by default; see README "Performance".
  bool bf16_hidden = false;
};

Schema sac_schema();
SacParams sac_params(const Config& config);
bool bf16_gemm_supported();  // the CPU has AVX512-BF16 (what oneDNN's bfloat16 GEMMs need)

// The squashed-Gaussian policy alone: what a deployed controller needs (no critics, no buffer).
struct SquashedGaussianActor {
  Mlp net;  // obs -> hidden... -> 2 dim(A): [mean, log_std]
  double log_std_min = -20, log_std_max = 2;
  std::vector<double> low, high;  // action bounds

  // Normalised actions in [-1, 1] and their log-probabilities for a batch of observations;
  // `noise` [B, A] standard normal draws (reparameterisation).
  std::pair<torch::Tensor, torch::Tensor> sample(const torch::Tensor& obs, const torch::Tensor& noise) const;
  torch::Tensor deterministic(const torch::Tensor& obs) const;  // tanh(mean)
  std::vector<double> to_env(const torch::Tensor& normalized) const;  // one row -> bounds
  std::vector<double> to_normalized(std::span<const double> env_action) const;

  // One action for one observation, without autograd; explore: a sample, else tanh(mean).
  std::vector<double> act(std::span<const double> observation, bool explore, Rng& rng) const;
};

// Loads the actor of a `sac` checkpoint folder (its weights.npz): for estimated_flow_controller.
SquashedGaussianActor load_sac_actor(const std::filesystem::path& checkpoint_dir);

// Gradients of the three SAC losses on one minibatch, one tensor per parameter in the optimisers'
// order (actor: w0, b0, w1, ...; critic: critic 1's then critic 2's; alpha: log alpha).
struct SacGradients {
  std::vector<torch::Tensor> alpha, critic, actor;
};

// Views of one MLP's parameters (or gradients), layer by layer, into a flat buffer; w16: the
// bfloat16 copies of the hidden-to-hidden weights with bf16_hidden (undefined elsewhere).
struct MlpView {
  std::vector<torch::Tensor> w, b, w16;
  std::vector<torch::Tensor> wt, w16t;  // the transposed views the forward GEMMs take (made once)
};

// The buffers of one pass of `rows` rows through an MLP of L layers, forward and backward.
// Boundary k is the input of layer k (k = 0: the network input, given per call), k = L the output.
struct MlpPass {
  std::vector<torch::Tensor> act;     // k = 1..L-1: [rows, size k] after ReLU (act[0] unused)
  std::vector<torch::Tensor> act16;   // bfloat16 copy of act[k] where layer k is a bfloat16 layer
  std::vector<torch::Tensor> z16;     // bfloat16 layer k: its GEMM output [rows, size k+1]
  torch::Tensor out;                  // [rows, size L]
  std::vector<torch::Tensor> grad;    // k = 1..L: d loss / d pre-activation at boundary k (grad[L]: d loss / d out)
  std::vector<torch::Tensor> grad16;  // bfloat16 copy of grad[k + 1] where layer k is bfloat16 (index k + 1)
  std::vector<torch::Tensor> gx16;    // bfloat16 layer k: g W [rows, size k]
  std::vector<torch::Tensor> gw16;    // bfloat16 layer k: g^T x [size k+1, size k]
  std::vector<double> colsum;         // bias-gradient sums (widest layer)
};

// What one update needs, allocated once per batch size: update() creates no tensors of its own.
// Rows 0..B-1 of actor_in are s (the minibatch), rows B..2B-1 its successors s'.
struct SacWorkspace {
  std::int64_t batch = 0;
  torch::Tensor actor_in;                   // [2B, O]
  torch::Tensor noise;                      // [2B, A]: for s, then for s'
  torch::Tensor log_prob;                   // [2B]
  torch::Tensor critic_in, target_in, policy_in;  // [B, O+A]: (s, a), (s', a'), (s, a_pi)
  torch::Tensor reward, not_done, target;   // [B]
  std::array<MlpPass, 2> actor;             // the actor on s (kept for its backward pass) and on s'
  std::array<MlpPass, 2> actor_half;        // row halves of actor[0] for the backward pass (views, own scratch)
  std::array<MlpPass, 2> critic;            // critic c (and target c, before it)
  std::array<torch::Tensor, 2> actor_rows;  // rows of actor_in: s, s'
  std::array<torch::Tensor, 2> half_rows;   // the row halves of s (the actor's backward pass)
  std::array<torch::Tensor, 2> dq_da;       // [B, A]: d Q_c(s, a_pi) / d a_pi, row by row
  // Per-job partial sums: squared critic errors, sum of Q_1(s, a) (job 0), actor loss (by half).
  std::array<double, 2> critic_sq_err{}, actor_loss{};
  double q1_sum = 0;
  torch::Tensor alpha_grad;                 // [1]
};

// Two critics of the same shape stored layer by layer as stacked tensors ([2, out, in] weights,
// [2, out] biases) in one flat buffer, so that Adam and the Polyak average are single loops.
struct TwinParams {
  torch::Tensor flat;
  std::vector<torch::Tensor> weight, bias;  // per layer, stacked over the two critics
  std::vector<torch::Tensor> weight16;      // bf16_hidden: bfloat16 copies (hidden-to-hidden layers only)
};

// A stretch of a flat parameter buffer for the fused Adam loop, with where its bfloat16 copies
// (and those of the Polyak targets at the same offsets) go, when it has them.
struct AdamSegment {
  std::int64_t offset = 0, length = 0;
  kernels::bf16_t *param16 = nullptr, *target16 = nullptr;
};

// Time per phase of update() (wall) and per kind of work (summed over the threads), in ms summed
// over the profiled updates: what rheo_agents_bench reports. Filled only while attached.
struct SacProfile {
  enum Phase { draw, actor_forward, alpha, target_forward, critics, actor_backward, actor_adam, phases };
  enum Kind { gemm_f32, gemm_bf16, epilogue, grad_convert, adam, squash, sample, kinds };
  static constexpr const char* phase_names[phases] = {"draw batch + noise", "actor forward (s, s') + sample",
                                                      "temperature",          "target critics forward",
                                                      "critics: loss, backward, Adam+Polyak, Q(s,a_pi) and dQ/da",
                                                      "actor backward",       "actor Adam"};
  static constexpr const char* kind_names[kinds] = {
      "float32 GEMM (OpenBLAS)", "bfloat16 GEMM (oneDNN)", "bias+ReLU / mask+bias-sum / bf16 activations",
      "bf16 weight gradients -> float32", "Adam + Polyak + bf16 weights", "squashed Gaussian, losses",
      "minibatch gather + RNG"};
  double phase_ms[phases] = {};
  double kind_ms[kinds] = {};
  std::int64_t updates = 0;
};

class Sac : public Agent {
 public:
  Sac(SacParams params, const Context& context);

  void setup(const TaskSpec& spec) override;
  void reset(std::uint64_t seed) override;
  // Restarts the in-episode step count the replay buffer records (episodes can also end without
  // a terminal flag, e.g. when the fluid diverges), so estimator windows never span episodes.
  void begin_episode(std::span<const double> /*observation*/) override { episode_step_ = 0; }
  std::vector<double> act(std::span<const double> observation, bool explore) override;
  std::map<std::string, double> observe(const Transition& t) override;
  void save(const std::filesystem::path& dir) const override;
  void load(const std::filesystem::path& dir) override;

  // One gradient update on a sampled batch (exposed for the benchmark and tests): hand-written
  // forward and backward passes on preallocated tensors, no autograd.
  std::map<std::string, double> update();

  // For tests: draws one minibatch as update() does (the RNG advances) and returns the gradients
  // of the temperature, critic and actor losses at the current parameters, from the hand-written
  // backward pass ([0]) and from libtorch autograd on the same batch ([1]). Nothing is updated.
  std::array<SacGradients, 2> gradients_manual_and_autograd();
  // For tests, bf16_hidden: every bfloat16 weight copy equals its float32 weight rounded.
  bool bf16_copies_current() const;
  // For the benchmark: accumulate phase and kind times of the following updates into `profile`
  // (nullptr: stop). Costs two clock reads per GEMM or loop.
  void set_profile(SacProfile* profile) { profile_ = profile; }
  // Jobs of the update's pairs run by the helper thread so far (0 with threads = 1).
  std::int64_t helper_jobs() const { return pair_ ? pair_->helper_jobs() : 0; }

  const ReplayBuffer& replay() const { return replay_; }
  std::int64_t total_steps() const { return total_steps_; }
  std::int64_t updates() const { return updates_; }
  double alpha() const;
  const SacParams& params() const { return p_; }
  // Every learned tensor, by name (what checkpoint.npz holds, replay buffer excepted).
  NpzArchive state_arrays() const;

 private:
  void build();
  void build_workspace(const std::vector<std::int64_t>& actor_sizes, const std::vector<std::int64_t>& critic_sizes);
  // One update's gradients, and with `step` its optimiser steps (the critics' inside their jobs,
  // so the actor's loss sees the updated critics, as in SB3); without, all three gradients at the
  // current parameters (for gradients_manual_and_autograd).
  void update_phases(bool step, double alpha_now, double* alpha_loss, double* critic_loss, double* q_mean,
                     double* actor_loss);
  void draw_batch();                        // minibatch and noise into ws_
  void actor_forward_rows(int half);        // actor on s (0) or s' (1), sample and log-probability
  double alpha_gradient(double target_entropy);  // into ws_.alpha_grad; returns the loss
  void critic_target(double alpha_now);     // ws_.target from ws_.critic[c].out (the targets)
  void critic_job(int c, bool step, const kernels::AdamCoefficients& adam);  // loss, backward, step, dQ/da
  void actor_backward_half(int half, double alpha_now);  // d loss / d actor parameters of its rows
  void actor_adam_half(int half, const kernels::AdamCoefficients& adam);
  bool is_bf16_layer(std::size_t layer, std::size_t layers) const;
  // Forward through `net` from `input` [rows, size 0] into pass.out (hidden layers kept in pass).
  void mlp_forward(const MlpView& net, const torch::Tensor& input, MlpPass& pass);
  // Backward from pass.grad[L]: parameter gradients into `grads` (when not null) and, when
  // `input_grad` is defined, d loss / d input columns [col0, col0 + its width) into it.
  void mlp_backward(const MlpView& net, const torch::Tensor& input, MlpPass& pass, MlpView* grads,
                    torch::Tensor input_grad, std::int64_t col0);
  // Runs job(0) and job(1), on two threads when threads > 1 (JobPair: a descheduled helper's
  // share is taken by this thread); the arithmetic of a job does not depend on which thread runs it.
  template <class Job>
  void run_pair(Job&& job);
  void refresh_bf16();  // every bfloat16 weight copy from its float32 weights (build, load)
  void require_setup(const char* what) const;
  // Profiling (bench): clock() is 0 unless profiling; add_* add the time since `since_ms` to a
  // kind of work (of the calling thread) or to a phase.
  double clock() const;
  void add_kind(int work, double since_ms);
  void add_phase(int phase, double since_ms);

  SacParams p_;
  Context context_;
  TaskSpec spec_;
  bool is_setup_ = false;
  std::int64_t obs_dim_ = 0, act_dim_ = 0;

  Rng rng_;
  SquashedGaussianActor actor_;
  Mlp critic1_, critic2_, target1_, target2_;  // views into critics_ / targets_
  torch::Tensor actor_flat_;                     // the actor's parameters (actor_.net views)
  std::array<torch::Tensor, 2> actor_grad_;      // its gradient from rows 0..B/2-1 and from the rest (summed in Adam)
  std::vector<torch::Tensor> actor_weight16_;    // bf16_hidden: hidden-to-hidden layers' copies
  TwinParams critics_, targets_, critic_grads_;
  MlpView actor_view_;
  std::array<MlpView, 2> actor_grad_view_, critic_view_, target_view_, critic_grad_view_;
  std::vector<AdamSegment> actor_segments_;
  std::array<std::vector<AdamSegment>, 2> critic_segments_;  // critic c's stretches of critics_.flat
  SacWorkspace ws_;
  torch::Tensor log_alpha_;
  Adam actor_opt_, critic_opt_, alpha_opt_;
  ReplayBuffer replay_;
  std::int64_t total_steps_ = 0, updates_ = 0, episode_step_ = 0;
  std::unique_ptr<JobPair> pair_;  // the helper thread of the update's job pairs (threads > 1)
  SacProfile* profile_ = nullptr;
  std::array<std::array<double, SacProfile::kinds>, 2> kind_ms_{};  // caller, helper: while profiling
  std::thread::id caller_;
};

}  // namespace rheo::agents
