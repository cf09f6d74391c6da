// pi_o(mu_hat): the full-information controller (a trained `sac` actor) acting on observations
// whose s_flow entries come from the flow estimator's online estimate instead of the oracle.
//
// The task runs with flow_state = "estimated" (s_flow slots zero). At control step k:
//   1. k < n (fewer than n earlier steps in this episode): mu_hat = the prior flow
//      ([prior_direction, prior_speed], default still water), as no full history exists yet.
//   2. otherwise eq. (6) needs a_k, which depends on mu_hat(k): a tentative a_k is taken with the
//      previous estimate, mu_hat(k) = phi(history, tentative a_k), and the action is recomputed
//      with mu_hat(k) (one fixed-point step; the flow is constant within an episode).
// s_flow = [wrap(theta_hat - theta_robot), v_hat - |v_robot|], the ats/pfc formula
// (plugins/tasks/include/rheo_tasks/flow_state.hpp), with theta_robot the observation's
// entry 0 and v_robot its entries 1, 2; s_flow are the last two entries.
#pragma once

#include "rheo_agents/flow_estimator.hpp"
#include "rheo_agents/sac.hpp"

#include <rheo/agent.hpp>
#include <rheo/config.hpp>

#include <deque>

namespace rheo::agents {

struct EstimatedFlowControllerParams {
  std::string controller;  // sac checkpoint folder (the FIC)
  std::string estimator;   // flow_estimator checkpoint folder (the FCE)
  Flow prior;              // assumed before n steps of history exist
  int threads = 1;
};

Schema estimated_flow_controller_schema();
EstimatedFlowControllerParams estimated_flow_controller_params(const Config& config);

// The s_flow entries for flow `mu` given an ats/pfc observation (its first three entries).
std::array<double, 2> fish_flow_state(std::span<const double> observation, const Flow& mu);

class EstimatedFlowController : public Agent {
 public:
  EstimatedFlowController(EstimatedFlowControllerParams p, Config config);
  void setup(const TaskSpec& spec) override;
  void reset(std::uint64_t seed) override;
  void begin_episode(std::span<const double> observation) override;
  std::vector<double> act(std::span<const double> observation, bool explore) override;
  std::map<std::string, double> observe(const Transition&) override;
  void save(const std::filesystem::path& dir) const override;
  void load(const std::filesystem::path& dir) override;

  Flow last_estimate() const { return estimate_; }
  std::int64_t history_length() const { return static_cast<std::int64_t>(states_.size()); }

 private:
  std::vector<double> act_with(std::span<const double> observation, const Flow& mu, bool explore, Rng& rng);

  EstimatedFlowControllerParams p_;
  Config config_;
  SquashedGaussianActor actor_;
  FlowEstimatorModel fce_;
  std::size_t obs_dim_ = 0, act_dim_ = 0;
  Rng rng_;
  // The episode's last n (state, normalised action) pairs, oldest first.
  std::deque<std::vector<float>> states_, actions_;
  Flow estimate_;
};

}  // namespace rheo::agents
