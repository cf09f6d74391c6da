// Soft Actor-Critic (Haarnoja et al. 2018, with automatic temperature), following the
// Stable-Baselines3 update order: temperature, then critics, then actor, then Polyak targets.
#pragma once

#include "rheo_agents/nn.hpp"
#include "rheo_agents/replay_buffer.hpp"

#include <rheo/agent.hpp>
#include <rheo/config.hpp>
#include <rheo/context.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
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
  int threads = 1;  // libtorch intra-op threads
};

Schema sac_schema();
SacParams sac_params(const Config& config);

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

  // One gradient update on a sampled batch (exposed for the benchmark and tests).
  std::map<std::string, double> update();

  const ReplayBuffer& replay() const { return replay_; }
  std::int64_t total_steps() const { return total_steps_; }
  std::int64_t updates() const { return updates_; }
  double alpha() const;
  const SacParams& params() const { return p_; }
  // Every learned tensor, by name (what checkpoint.npz holds, replay buffer excepted).
  NpzArchive state_arrays() const;

 private:
  void build();
  torch::Tensor normal_noise(std::int64_t rows);
  void require_setup(const char* what) const;

  SacParams p_;
  Context context_;
  TaskSpec spec_;
  bool is_setup_ = false;
  std::int64_t obs_dim_ = 0, act_dim_ = 0;

  Rng rng_;
  SquashedGaussianActor actor_;
  Mlp critic1_, critic2_, target1_, target2_;
  torch::Tensor log_alpha_;
  Adam actor_opt_, critic_opt_, alpha_opt_;
  ReplayBuffer replay_;
  std::int64_t total_steps_ = 0, updates_ = 0, episode_step_ = 0;
};

}  // namespace rheo::agents
