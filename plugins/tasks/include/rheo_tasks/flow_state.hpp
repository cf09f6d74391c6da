// s_flow = [dtheta, dv] of the fish tasks' observation (the paper's eq. 5), header-only so an agent
// that estimates mu (estimated_flow_controller) fills the slots with exactly the tasks' formula.
//
// Observation layout (ats and pfc, N joints; fish_observation.hpp):
//   [0] theta_robot  [1] v_robot_forward  [2] v_robot_lateral  [3 .. 3+N) theta_joints
//   [3+N .. 3+2N) v_joints  [3+2N] d  [4+2N] eta  [5+2N] dtheta_flow  [6+2N] dv_flow
// s_flow is always the last two entries.
//   dtheta = wrap(theta_flow - theta_robot) into [-pi, pi)
//   dv     = v_flow - |v_robot|  (speeds; |v_robot| = hypot(forward, lateral), frame-independent)
#pragma once

#include <rheo/fluid.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <span>
#include <stdexcept>

namespace rheo::tasks {

inline constexpr std::size_t kFlowStateSize = 2;

// Index of dtheta_flow in an observation of `size` numbers (dv_flow follows it).
inline std::size_t flow_state_index(std::size_t observation_size) { return observation_size - kFlowStateSize; }

inline double flow_state_wrap(double x) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  double r = std::fmod(x + std::numbers::pi, two_pi);
  if (r < 0) r += two_pi;
  return r - std::numbers::pi;
}

// From the robot's heading and body-frame velocity.
inline std::array<double, 2> flow_state(double theta_robot, double v_forward, double v_lateral, const Flow& mu) {
  return {flow_state_wrap(mu.direction - theta_robot), mu.speed - std::hypot(v_forward, v_lateral)};
}

// From an observation laid out as above.
inline std::array<double, 2> flow_state(std::span<const double> observation, const Flow& mu) {
  if (observation.size() < 3 + kFlowStateSize)
    throw std::invalid_argument("flow_state: the observation is too short to be a fish-task observation");
  return flow_state(observation[0], observation[1], observation[2], mu);
}

}  // namespace rheo::tasks
