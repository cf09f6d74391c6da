// The observation the paper's fish tasks share (REFERENCES.md §1, ATS and PFC alike):
//   s_robot = [theta_robot, v_robot (2), theta_joints (N), v_joints (N)]
//   s_task  = [d, eta]
//   s_flow  = [dtheta_flow, dv_flow]
// 4 + 2 N numbers, 15 for the paper's 4 joints. Conventions (see the tasks README):
// - p, the robot's position, is its centroid: the mean of its links' centres of mass (the paper's
//   "centroid of the fish-like robot"); v_robot is the centroid's velocity in the body frame,
//   [forward (along the heading), lateral (to the left)], so a policy sees it independent of heading.
// - theta_robot: the heading (yaw of the head's forward axis), wrapped to [-pi, pi).
// - d = |p* - p| in the x-y plane; eta = wrap(atan2(p* - p) - theta_robot) (0 when d = 0).
// - dtheta_flow = wrap(theta_flow - theta_robot); dv_flow = v_flow - |v_robot| (speeds, eq. 5).
// - flow_state "none" and "estimated" write zeros for s_flow: "none" is the randomisation
//   baseline's input; "estimated" leaves the slots for the estimated-flow controller agent,
//   which overwrites them with its own estimate before acting.
#pragma once

#include <rheo/body.hpp>
#include <rheo/fluid.hpp>
#include <rheo/task.hpp>

#include <Eigen/Core>

#include <string>
#include <vector>

namespace rheo::tasks {

enum class FlowState { Oracle, None, Estimated };
FlowState parse_flow_state(const std::string& s);  // "oracle" | "none" | "estimated"

struct RobotState {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // centroid, m
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  // centroid velocity, world frame, m/s
  double heading = 0;                                  // rad, wrapped
  std::vector<double> joint_positions, joint_velocities;
};
RobotState robot_state(const BodyState& s);

// The observation for a target point; `d` and `eta` are returned too.
struct FishObservation {
  std::vector<double> values;
  double d = 0, eta = 0;
};
FishObservation fish_observation(const RobotState& robot, const Eigen::Vector2d& target, const Flow& flow,
                                 FlowState flow_state);

// Observation box and names for N joints; the action box: N torques normalised to [-1, 1].
Box fish_observation_box(int joints);
Box fish_action_box(int joints);
// The spec of a fish task (ATS, PFC): those boxes, a body and a fluid, `max_steps` control steps.
TaskSpec fish_task_spec(int joints, int max_steps);

// Put the body so that its centroid is at `centroid` (x, y) in the plane z, heading `heading`.
void place_body_centroid(Body& body, const Eigen::Vector2d& centroid, double z, double heading);

// Normalised actions in [-1, 1] times the body's effort limits.
void apply_normalised_torques(Body& body, std::span<const double> action);

// The body a fish task runs on, checked against the joints the task was configured for.
Body& require_body(World& world, int joints, const std::string& task);

}  // namespace rheo::tasks
