#include "rheo_tasks/fish_observation.hpp"

#include "rheo_tasks/flow_state.hpp"
#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace rheo::tasks {

FlowState parse_flow_state(const std::string& s) {
  if (s == "oracle") return FlowState::Oracle;
  if (s == "none") return FlowState::None;
  if (s == "estimated") return FlowState::Estimated;
  throw Error("flow_state '" + s + "' is not one of oracle, none, estimated");
}

RobotState robot_state(const BodyState& s) {
  RobotState r;
  if (s.links.empty()) {
    r.position = s.root.position.head<2>();
    r.velocity = s.root.velocity.head<2>();
  } else {
    for (const auto& l : s.links) {
      r.position += l.position.head<2>();
      r.velocity += l.velocity.head<2>();
    }
    r.position /= double(s.links.size());
    r.velocity /= double(s.links.size());
  }
  r.heading = wrap_angle(s.heading);
  r.joint_positions = s.joint_positions;
  r.joint_velocities = s.joint_velocities;
  return r;
}

FishObservation fish_observation(const RobotState& robot, const Eigen::Vector2d& target, const Flow& flow,
                                 FlowState mode) {
  const double c = std::cos(robot.heading), s = std::sin(robot.heading);
  const double v_forward = c * robot.velocity.x() + s * robot.velocity.y();
  const double v_lateral = -s * robot.velocity.x() + c * robot.velocity.y();
  const Eigen::Vector2d to_target = target - robot.position;
  FishObservation o;
  o.d = to_target.norm();
  o.eta = o.d > 0 ? wrap_angle(std::atan2(to_target.y(), to_target.x()) - robot.heading) : 0.0;
  auto& v = o.values;
  v.reserve(7 + 2 * robot.joint_positions.size());
  v.push_back(robot.heading);
  v.push_back(v_forward);
  v.push_back(v_lateral);
  for (double q : robot.joint_positions) v.push_back(wrap_angle(q));
  for (double w : robot.joint_velocities) v.push_back(w);
  v.push_back(o.d);
  v.push_back(o.eta);
  if (mode == FlowState::Oracle) {
    const auto s_flow = tasks::flow_state(robot.heading, v_forward, v_lateral, flow);
    v.push_back(s_flow[0]);
    v.push_back(s_flow[1]);
  } else {
    v.push_back(0.0);
    v.push_back(0.0);
  }
  return o;
}

Box fish_observation_box(int joints) {
  constexpr double pi = std::numbers::pi;
  constexpr double inf = std::numeric_limits<double>::infinity();
  Box b;
  auto add = [&](const std::string& name, double lo, double hi) {
    b.names.push_back(name);
    b.low.push_back(lo);
    b.high.push_back(hi);
  };
  add("theta_robot", -pi, pi);
  add("v_robot_forward", -inf, inf);
  add("v_robot_lateral", -inf, inf);
  for (int j = 0; j < joints; ++j) add("theta_joint_" + std::to_string(j), -pi, pi);
  for (int j = 0; j < joints; ++j) add("v_joint_" + std::to_string(j), -inf, inf);
  add("d", 0, inf);
  add("eta", -pi, pi);
  add("dtheta_flow", -pi, pi);
  add("dv_flow", -inf, inf);
  return b;
}

Box fish_action_box(int joints) {
  Box b;
  for (int j = 0; j < joints; ++j) {
    b.low.push_back(-1.0);
    b.high.push_back(1.0);
    b.names.push_back("torque_" + std::to_string(j));
  }
  return b;
}

TaskSpec fish_task_spec(int joints, int max_steps) {
  TaskSpec s;
  s.observation = fish_observation_box(joints);
  s.action = fish_action_box(joints);
  s.needs_body = true;
  s.needs_fluid = true;
  s.max_steps = max_steps;
  return s;
}

void place_body_centroid(Body& body, const Eigen::Vector2d& centroid, double z, double heading) {
  body.set_root_pose(Eigen::Vector3d(centroid.x(), centroid.y(), z), heading);
  // The centroid sits behind the head: shift the root by the offset just measured.
  const RobotState placed = robot_state(body.state());
  const Eigen::Vector2d offset = placed.position - centroid;
  if (offset.norm() > 0)
    body.set_root_pose(Eigen::Vector3d(centroid.x() - offset.x(), centroid.y() - offset.y(), z), heading);
}

void apply_normalised_torques(Body& body, std::span<const double> action) {
  const std::vector<double> limits = body.effort_limits();
  if (limits.size() != action.size())
    throw Error("the body has " + std::to_string(limits.size()) + " actuated joints, the action " +
                std::to_string(action.size()));
  std::vector<double> tau(action.size());
  for (std::size_t j = 0; j < action.size(); ++j) tau[j] = std::clamp(action[j], -1.0, 1.0) * limits[j];
  body.set_joint_torques(tau);
}

Body& require_body(World& world, int joints, const std::string& task) {
  Body* body = world.body();
  if (!body) throw Error(task + ": the scene has no [body]; this task needs one");
  if (body->num_joints() != std::size_t(joints))
    throw Error(task + ": joints = " + std::to_string(joints) + " but the body has " +
                std::to_string(body->num_joints()) + " actuated joints; set [task] joints = " +
                std::to_string(body->num_joints()));
  return *body;
}

}  // namespace rheo::tasks
