// ATS, Approaching Target and Stay (the paper, §V-A; REFERENCES.md §1): reach the target p* and
// stay near it. Reward 1 / (1 + delta d); terminated when d >= R_B; truncated after max_steps
// control steps; reset: the centroid uniform in the disc of start_radius around p*, heading
// uniform in [-pi, pi) (or a fixed start for evaluation).
#pragma once

#include "rheo_tasks/fish_observation.hpp"

#include <rheo/config.hpp>
#include <rheo/params.hpp>
#include <rheo/task.hpp>

#include <Eigen/Core>

namespace rheo::tasks {

struct AtsParams {
  int joints = 4;
  Eigen::Vector3d target{0.0, 0.0, 0.0};  // m; z is the swimming plane (the fluid box is centred at 0 by default)
  double boundary_radius = 0.5;           // R_B, m
  double start_radius = 0.5;              // m
  bool random_start = true;
  Eigen::Vector2d start_offset{-0.3, 0.0};  // fixed start: centroid - target, m
  double start_heading = 0;                 // fixed start, rad
  double reward_delta = 18;                 // 1/m
  int max_steps = 100;
  FlowState flow_state = FlowState::Oracle;
};

class Ats : public Task {
 public:
  static Schema schema();
  explicit Ats(const Config& config);
  explicit Ats(AtsParams params) : p_(std::move(params)) {}

  TaskSpec spec() const override;
  std::vector<double> reset(std::uint64_t seed, World& world) override;
  void apply_action(std::span<const double> action, World& world) override;
  StepOutcome observe(World& world) override;
  std::map<std::string, double> episode_metrics() const override;

  const AtsParams& params() const { return p_; }

 private:
  StepOutcome outcome(World& world) const;

  AtsParams p_;
  int steps_ = 0;
  double sum_d_ = 0, min_d_ = 0, last_d_ = 0;
};

}  // namespace rheo::tasks
