// The flow characteristic estimator (FCE) of the paper, eq. (6):
//   mu_hat(k) = phi((s_{k-n}, a_{k-n}), ..., (s_{k-1}, a_{k-1}), a_k)
// an MLP n (dim s + dim a) + dim a -> 256 -> 256 -> 2, trained by supervised learning (MSE) on
// the latest K transitions of a full-information controller's replay buffer (the `sac`
// checkpoint holds each transition's flow mu), with no new simulation.
//
// s is the observation without its trailing s_flow entries (`flow_entries`, 2 for ats): those
// hold the oracle's flow in the FIC's data and would hand the answer to the estimator.
// Actions are the normalised [-1, 1] actions the replay buffer stores.
#pragma once

#include "rheo_agents/nn.hpp"
#include "rheo_agents/replay_buffer.hpp"

#include <rheo/agent.hpp>
#include <rheo/config.hpp>
#include <rheo/context.hpp>

#include <deque>
#include <filesystem>
#include <string>
#include <vector>

namespace rheo::agents {

enum class FlowOutput { AngleSpeed, Cartesian };  // [theta, v] (the paper's) or [v cos, v sin]

struct FlowEstimatorParams {
  std::string checkpoint;                     // the FIC's sac checkpoint folder
  std::int64_t history = 4;                   // n
  std::int64_t samples = 10000;               // K: the latest transitions used
  std::int64_t flow_entries = 2;              // trailing observation entries left out of s
  FlowOutput output = FlowOutput::AngleSpeed;
  std::vector<std::int64_t> hidden_sizes{256, 256};
  double lr = 1e-3;
  std::int64_t epochs = 100;
  std::int64_t batch_size = 256;
  double holdout_fraction = 0.2;              // of the episodes, held out for the error report
  int threads = 1;
};

Schema flow_estimator_schema();
FlowEstimatorParams flow_estimator_params(const Config& config);

// The trained estimator: network plus the input/output standardisation, and the layout.
struct FlowEstimatorModel {
  Mlp net;
  torch::Tensor in_mean, in_std, out_mean, out_std;  // [inputs], [2]
  std::int64_t history = 4, state_dim = 0, act_dim = 0;
  FlowOutput output = FlowOutput::AngleSpeed;

  std::int64_t inputs() const { return history * (state_dim + act_dim) + act_dim; }
  // Rows of the layout above [N, inputs] -> flows.
  std::vector<Flow> estimate(const torch::Tensor& inputs) const;
  Flow estimate(const std::vector<float>& input_row) const;

  void save(const std::filesystem::path& file) const;  // estimator.npz
  static FlowEstimatorModel load(const std::filesystem::path& file);
};

// Supervised training data cut from a replay buffer: each row is (history window, a_k) -> mu_k.
struct FlowDataset {
  std::vector<float> inputs;        // [N, model inputs]
  std::vector<float> flow_direction, flow_speed;  // [N]
  std::vector<std::int64_t> episode;              // [N], episode index within the window
  std::int64_t rows = 0, width = 0;
};
// Uses the latest `samples` transitions of `replay` that have a full in-episode history of n.
FlowDataset make_flow_dataset(const ReplayBuffer& replay, std::int64_t history, std::int64_t state_dim,
                              std::int64_t samples);

class FlowEstimator : public Agent {
 public:
  FlowEstimator(FlowEstimatorParams params, Config config, const Context& context);

  void setup(const TaskSpec& spec) override;
  void reset(std::uint64_t seed) override;
  // The estimator has no policy: act() throws (use estimated_flow_controller to act with it).
  std::vector<double> act(std::span<const double> observation, bool explore) override;
  bool has_policy() const override { return false; }
  std::map<std::string, double> observe(const Transition&) override { return {}; }
  // Loads the replay buffer of `checkpoint`, trains, returns the held-out errors:
  // heldout_direction_error_deg (mean |wrapped angle error| over transitions with v_flow > 0),
  // heldout_speed_error_mps (mean |v_hat - v|), train_mse / heldout_mse (standardised outputs).
  std::map<std::string, double> train_offline() override;
  // Trains on a replay buffer given directly (tests; train_offline reads it from the checkpoint).
  std::map<std::string, double> train_on(const ReplayBuffer& replay);
  void save(const std::filesystem::path& dir) const override;
  void load(const std::filesystem::path& dir) override;

  const FlowEstimatorModel& model() const { return model_; }
  bool trained() const { return trained_; }

 private:
  FlowEstimatorParams p_;
  Config config_;
  Context context_;
  std::int64_t obs_dim_ = 0, act_dim_ = 0;  // from setup (0: take the replay buffer's)
  Rng rng_;
  FlowEstimatorModel model_;
  bool trained_ = false;
};

}  // namespace rheo::agents
