// PFC, path-following control (the paper, §V-C): follow a circle (radius 1 m, clockwise) or a
// polyline. Each control step: P(k) the closest path point, d(k) the cross-track error, q the
// look-ahead point (farthest path point ahead within R_E). The observation is the ATS observation
// with q as the target, so an ATS policy drives PFC unchanged. Reward 1 / (1 + delta d(k)).
// Metrics: mean and max cross-track error, fraction of the path covered, and the rheotaxis angle
// (mean |heading - upstream direction| over the last rheotaxis_window seconds).
#pragma once

#include "rheo_tasks/fish_observation.hpp"
#include "rheo_tasks/path.hpp"

#include <rheo/config.hpp>
#include <rheo/params.hpp>
#include <rheo/task.hpp>

#include <numbers>
#include <optional>
#include <vector>

namespace rheo::tasks {

struct PfcParams {
  int joints = 4;
  Path path = Path::circle({0.0, 0.0}, 1.0, true, std::numbers::pi);
  double plane_z = 0.0;            // m
  double look_ahead = 0.3;         // R_E, m
  double reward_delta = 18;        // 1/m
  double max_cross_track = 1.0;    // m; terminated beyond it (0: never)
  int max_steps = 300;             // control steps
  double start_position_noise = 0; // m: start uniform in a disc of this radius about the path start
  double start_heading_noise = 0;  // rad: heading uniform within +- this of the path tangent
  double cover_tolerance = 0.1;    // m: path counts as covered where passed within this cross-track error
  double rheotaxis_window = 4.0;   // s
  FlowState flow_state = FlowState::Oracle;
};

class Pfc : public Task {
 public:
  static Schema schema();
  explicit Pfc(const Config& config);
  explicit Pfc(PfcParams params);

  TaskSpec spec() const override;
  std::vector<double> reset(std::uint64_t seed, World& world) override;
  void apply_action(std::span<const double> action, World& world) override;
  StepOutcome observe(World& world) override;
  std::map<std::string, double> episode_metrics() const override;

  const PfcParams& params() const { return p_; }

 private:
  StepOutcome outcome(World& world, PathPoint* closest) const;
  void mark_covered(double s0, double s1);

  PfcParams p_;
  int steps_ = 0;
  double sum_cross_ = 0, max_cross_ = 0;
  std::vector<char> covered_;
  std::optional<PathPoint> last_on_path_;
  std::vector<std::pair<double, double>> heading_log_;  // (t, heading)
  double upstream_ = 0;
};

}  // namespace rheo::tasks
