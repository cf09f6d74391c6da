#include "rheo_tasks/ats.hpp"

#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace rheo::tasks {

Schema Ats::schema() {
  const AtsParams d;
  Schema s;
  s.integer("joints", "1", d.joints, "actuated joints of the body (the observation has 4 + 2 joints numbers)")
      .range(0, 64);
  s.reals("target", "m", {d.target.x(), d.target.y(), d.target.z()},
          "target point p* (x, y, z); z is the swimming plane where the body is placed")
      .range(-1e3, 1e3)
      .length(3);
  s.real("boundary_radius", "m", d.boundary_radius, "R_B: the episode terminates when d >= R_B").range(1e-3, 1e3);
  s.real("start_radius", "m", d.start_radius, "random start: centroid uniform in the disc of this radius around p*")
      .range(0.0, 1e3);
  s.string("start", "random", "random: disc + uniform heading (training); fixed: start_offset, start_heading")
      .choices({"random", "fixed"});
  s.reals("start_offset", "m", {d.start_offset.x(), d.start_offset.y()}, "fixed start: centroid - target (x, y)")
      .range(-1e3, 1e3)
      .length(2);
  s.real("start_heading", "rad", d.start_heading, "fixed start: heading (0 = +x)").range(-7.0, 7.0);
  s.real("reward_delta", "1/m", d.reward_delta, "delta in the reward 1 / (1 + delta d)").range(0.0, 1e6);
  s.integer("max_steps", "control steps", d.max_steps, "k_max: truncation after this many control steps")
      .range(1, 1e7);
  s.string("flow_state", "oracle",
           "s_flow: oracle (true flow), none (zeros: randomisation baseline), estimated (zeros for the estimating agent)")
      .choices({"oracle", "none", "estimated"});
  return s;
}

Ats::Ats(const Config& c) {
  p_.joints = c.get<int>("joints");
  const auto target = c.get<std::vector<double>>("target");
  if (target.size() != 3) c.fail("target", "needs 3 numbers [x, y, z], got " + std::to_string(target.size()));
  p_.target = {target[0], target[1], target[2]};
  p_.boundary_radius = c.get<double>("boundary_radius");
  p_.start_radius = c.get<double>("start_radius");
  if (p_.start_radius > p_.boundary_radius)
    c.fail("start_radius", "must not exceed boundary_radius (" + std::to_string(p_.boundary_radius) +
                               " m): the episode would end at once");
  p_.random_start = c.get<std::string>("start") == "random";
  const auto offset = c.get<std::vector<double>>("start_offset");
  if (offset.size() != 2) c.fail("start_offset", "needs 2 numbers [x, y], got " + std::to_string(offset.size()));
  p_.start_offset = {offset[0], offset[1]};
  if (!p_.random_start && p_.start_offset.norm() >= p_.boundary_radius)
    c.fail("start_offset", "the fixed start lies outside the boundary disc (|offset| >= boundary_radius)");
  p_.start_heading = c.get<double>("start_heading");
  p_.reward_delta = c.get<double>("reward_delta");
  p_.max_steps = c.get<int>("max_steps");
  p_.flow_state = parse_flow_state(c.get<std::string>("flow_state"));
}

TaskSpec Ats::spec() const { return fish_task_spec(p_.joints, p_.max_steps); }

std::vector<double> Ats::reset(std::uint64_t seed, World& world) {
  Body& body = require_body(world, p_.joints, "ats");
  Eigen::Vector2d start;
  double heading;
  if (p_.random_start) {
    Random rng(seed);
    const auto offset = rng.in_disc(p_.start_radius);
    heading = rng.uniform(-std::numbers::pi, std::numbers::pi);
    start = p_.target.head<2>() + Eigen::Vector2d(offset[0], offset[1]);
  } else {
    start = p_.target.head<2>() + p_.start_offset;
    heading = p_.start_heading;
  }
  place_body_centroid(body, start, p_.target.z(), heading);
  steps_ = 0;
  sum_d_ = 0;
  const StepOutcome first = outcome(world);
  last_d_ = min_d_ = first.info.at("d");
  return first.observation;
}

void Ats::apply_action(std::span<const double> action, World& world) {
  apply_normalised_torques(require_body(world, p_.joints, "ats"), action);
}

StepOutcome Ats::outcome(World& world) const {
  const RobotState robot = robot_state(require_body(world, p_.joints, "ats").state());
  const FishObservation o = fish_observation(robot, p_.target.head<2>(), world.flow(), p_.flow_state);
  StepOutcome out;
  out.observation = o.values;
  out.reward = 1.0 / (1.0 + p_.reward_delta * o.d);
  out.terminated = o.d >= p_.boundary_radius;
  out.info = {{"d", o.d}, {"eta", o.eta}, {"x", robot.position.x()}, {"y", robot.position.y()},
              {"heading", robot.heading}};
  return out;
}

StepOutcome Ats::observe(World& world) {
  StepOutcome out = outcome(world);
  ++steps_;
  out.truncated = !out.terminated && steps_ >= p_.max_steps;
  last_d_ = out.info.at("d");
  sum_d_ += last_d_;
  min_d_ = std::min(min_d_, last_d_);
  return out;
}

std::map<std::string, double> Ats::episode_metrics() const {
  return {{"mean_distance", steps_ > 0 ? sum_d_ / steps_ : last_d_},
          {"final_distance", last_d_},
          {"min_distance", min_d_}};
}

}  // namespace rheo::tasks
