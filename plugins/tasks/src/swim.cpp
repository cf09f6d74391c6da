#include "rheo_tasks/swim.hpp"

#include "rheo_tasks/fish_observation.hpp"
#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <numbers>

namespace rheo::tasks {

namespace {

// The tail tip: the surface marker that is farthest behind along the heading at reset (body
// straight), followed by its index afterwards (markers move with their links; picking the
// rearmost marker anew each step would jump between fin tips and add spurious crossings). The
// markers are skinned at the start of each simulation step, one step (4 ms) behind the state:
// a constant lag that changes neither the beat frequency nor the amplitude. Without markers:
// the last link's centre of mass.
std::optional<std::size_t> rearmost_marker(const Body& body, double heading) {
  const MarkerView m = body.markers();
  if (m.count == 0 || !m.x || !m.y) return std::nullopt;
  const Eigen::Vector2d axis(std::cos(heading), std::sin(heading));
  std::size_t best = 0;
  double best_proj = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < m.count; ++i) {
    const double proj = axis.x() * m.x[i] + axis.y() * m.y[i];
    if (proj < best_proj) {
      best_proj = proj;
      best = i;
    }
  }
  return best;
}

Eigen::Vector2d tail_point(const Body& body, const BodyState& st, std::optional<std::size_t> marker) {
  const MarkerView m = body.markers();
  if (marker && *marker < m.count && m.x && m.y) return {m.x[*marker], m.y[*marker]};
  if (!st.links.empty()) return st.links.back().position.head<2>();
  return st.root.position.head<2>();
}

}  // namespace

std::map<std::string, double> swim_metrics(const std::vector<SwimSample>& samples, double window, double length) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::map<std::string, double> m = {{"speed_body_lengths_per_s", nan}, {"speed", nan}, {"tail_beat_frequency", nan},
                                     {"tail_amplitude", nan}, {"strouhal", nan}, {"measured_time", 0.0}};
  if (samples.size() < 3) return m;
  const double t_end = samples.back().t;
  std::size_t first = 0;
  while (first + 1 < samples.size() && samples[first].t < t_end - window) ++first;
  const SwimSample &a = samples[first], &b = samples.back();
  const double span = b.t - a.t;
  if (!(span > 0)) return m;
  const Eigen::Vector2d travel = b.centroid - a.centroid;
  const double speed = travel.norm() / span;
  m["measured_time"] = span;
  m["speed"] = speed;
  m["speed_body_lengths_per_s"] = speed / length;
  // Lateral tail excursion across the mean swimming line of the window.
  const Eigen::Vector2d dir = travel.norm() > 1e-9 ? Eigen::Vector2d(travel / travel.norm())
                                                   : Eigen::Vector2d(std::cos(b.heading), std::sin(b.heading));
  std::vector<double> lateral;
  for (std::size_t i = first; i < samples.size(); ++i) {
    const Eigen::Vector2d r = samples[i].tail - samples[i].centroid;
    lateral.push_back(dir.x() * r.y() - dir.y() * r.x());
  }
  const auto [lo, hi] = std::minmax_element(lateral.begin(), lateral.end());
  const double amplitude = *hi - *lo;
  m["tail_amplitude"] = amplitude;
  double mean = 0;
  for (double v : lateral) mean += v;
  mean /= double(lateral.size());
  // Upward zero crossings of the lateral excursion (linear interpolation between samples).
  std::vector<double> crossings;
  for (std::size_t i = 1; i < lateral.size(); ++i) {
    const double y0 = lateral[i - 1] - mean, y1 = lateral[i] - mean;
    if (y0 < 0 && y1 >= 0) {
      const double t0 = samples[first + i - 1].t, t1 = samples[first + i].t;
      crossings.push_back(t0 + (t1 - t0) * (-y0) / (y1 - y0));
    }
  }
  if (crossings.size() >= 2) {
    const double f = double(crossings.size() - 1) / (crossings.back() - crossings.front());
    m["tail_beat_frequency"] = f;
    if (speed > 0) m["strouhal"] = f * amplitude / speed;
  }
  return m;
}

Schema Swim::schema() {
  const SwimParams d;
  Schema s;
  s.real("frequency", "Hz", d.gait.frequency, "tail-beat frequency f = 1/T").range(0.01, 100.0);
  s.real("wavelength", "body lengths", d.gait.wavelength, "lambda: body wave length").range(0.05, 100.0);
  s.real("amplitude_scale", "1", d.gait.amplitude_scale, "multiplies the envelope A(s) (1: tail amplitude 0.1 L)")
      .range(0.0, 10.0);
  s.real("ramp_time", "s", d.gait.ramp_time, "the amplitude grows smoothly from 0 over this time").range(0.0, 1e3);
  s.real("kp", "N m/rad", d.gait.kp, "PD stiffness of the joint tracking").range(0.0, 1e6);
  s.real("kd", "N m s/rad", d.gait.kd, "PD damping of the joint tracking").range(0.0, 1e6);
  s.reals("kp_scale", "1", d.gait.kp_scale, "per-joint multipliers of kp, one per actuated joint (empty: all 1)")
      .range(0.0, 1e6);
  s.real("rate_feedforward", "N m s/rad", d.gait.rate_feedforward,
         "adds this times the target joint rate to the torque (with the body's joint_damping equal to it: a stable PD)")
      .range(0.0, 1e6);
  s.string("segment_angle", "chord", "joint targets from the chords between joints or the midline slope")
      .choices({"chord", "slope"});
  s.reals("start", "m", {d.start.x(), d.start.y(), d.start.z()}, "start centroid (x, y) and swimming plane z")
      .range(-1e3, 1e3)
      .length(3);
  s.real("start_heading", "rad", d.start_heading, "start heading (0 = +x)").range(-7.0, 7.0);
  s.integer("max_steps", "control steps", d.max_steps, "episode length (truncation)").range(1, 1e7);
  s.real("measure_cycles", "tail beats", d.measure_cycles, "metrics over this many tail beats at the end")
      .range(0.5, 1e4);
  return s;
}

Swim::Swim(const Config& c) {
  p_.gait.frequency = c.get<double>("frequency");
  p_.gait.wavelength = c.get<double>("wavelength");
  p_.gait.amplitude_scale = c.get<double>("amplitude_scale");
  p_.gait.ramp_time = c.get<double>("ramp_time");
  p_.gait.kp = c.get<double>("kp");
  p_.gait.kd = c.get<double>("kd");
  p_.gait.kp_scale = c.get<std::vector<double>>("kp_scale");
  p_.gait.rate_feedforward = c.get<double>("rate_feedforward");
  p_.gait.segment_angle =
      c.get<std::string>("segment_angle") == "chord" ? gait::SegmentAngle::Chord : gait::SegmentAngle::Slope;
  const auto start = c.get<std::vector<double>>("start");
  if (start.size() != 3) c.fail("start", "needs 3 numbers [x, y, z]");
  p_.start = {start[0], start[1], start[2]};
  p_.start_heading = c.get<double>("start_heading");
  p_.max_steps = c.get<int>("max_steps");
  p_.measure_cycles = c.get<double>("measure_cycles");
}

TaskSpec Swim::spec() const {
  TaskSpec s;
  s.observation.names = {"x", "y", "heading", "speed_forward"};
  const double inf = std::numeric_limits<double>::infinity();
  s.observation.low = {-inf, -inf, -std::numbers::pi, -inf};
  s.observation.high = {inf, inf, std::numbers::pi, inf};
  s.needs_body = true;
  s.needs_fluid = false;  // swims in a fluid; without one the gait still drives the joints (kinematics checks)
  s.max_steps = p_.max_steps;
  return s;
}

std::vector<double> Swim::reset(std::uint64_t /*seed*/, World& world) {
  Body* body = world.body();
  if (!body) throw Error("swim: the scene has no [body]; this task needs one");
  length_ = body->length();
  joint_s_ = body->joint_arclengths();
  if (!(length_ > 0)) throw Error("swim: the body reports no length; it needs an articulated fish body");
  if (joint_s_.size() != body->num_joints())
    throw Error("swim: the body reports " + std::to_string(joint_s_.size()) + " joint arclengths for " +
                std::to_string(body->num_joints()) + " actuated joints");
  if (!p_.gait.kp_scale.empty() && p_.gait.kp_scale.size() != body->num_joints())
    throw Error("swim: kp_scale has " + std::to_string(p_.gait.kp_scale.size()) + " values but the body has " +
                std::to_string(body->num_joints()) + " actuated joints");
  // Validate the joint placement once, with a clear message.
  try {
    (void)gait::joint_targets(p_.gait, length_, joint_s_, 0.0);
  } catch (const std::invalid_argument& e) {
    throw Error(std::string("swim: ") + e.what());
  }
  place_body_centroid(*body, p_.start.head<2>(), p_.start.z(), p_.start_heading);
  body->update_markers();  // at the placed pose, to find the tail marker
  tail_marker_ = rearmost_marker(*body, p_.start_heading);
  samples_.clear();
  steps_ = 0;
  const RobotState r = robot_state(body->state());
  last_centroid_ = r.position;
  return {r.position.x(), r.position.y(), r.heading, 0.0};
}

void Swim::apply_action(std::span<const double> action, World& /*world*/) {
  if (!action.empty()) throw Error("swim: takes no actions, got " + std::to_string(action.size()));
}

void Swim::substep(World& world) {
  Body& body = *world.body();
  const BodyState st = body.state();
  const double t = world.time();
  const gait::JointTargets target = gait::joint_targets(p_.gait, length_, joint_s_, t);
  body.set_joint_torques(gait::pd_torques(p_.gait, target, st.joint_positions, st.joint_velocities,
                                          body.effort_limits()));
  const RobotState r = robot_state(st);
  samples_.push_back({t, r.position, tail_point(body, st, tail_marker_), r.heading});
}

StepOutcome Swim::observe(World& world) {
  const RobotState r = robot_state(world.body()->state());
  const Eigen::Vector2d axis(std::cos(r.heading), std::sin(r.heading));
  const double forward = axis.dot(r.position - last_centroid_) / world.control_dt();
  last_centroid_ = r.position;
  ++steps_;
  StepOutcome out;
  out.observation = {r.position.x(), r.position.y(), r.heading, forward};
  out.reward = forward;  // m/s: swimming speed over the control step, for the logs
  out.truncated = steps_ >= p_.max_steps;
  out.info = {{"x", r.position.x()}, {"y", r.position.y()}, {"heading", r.heading}, {"speed_forward", forward}};
  return out;
}

std::map<std::string, double> Swim::episode_metrics() const {
  return swim_metrics(samples_, p_.measure_cycles / p_.gait.frequency, length_ > 0 ? length_ : 1.0);
}

}  // namespace rheo::tasks
