#include "rheo_tasks/pendulum.hpp"

#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace rheo::tasks {

PendulumStep pendulum_dynamics(const PendulumParams& p, double th, double thdot, double u) {
  u = std::clamp(u, -p.max_torque, p.max_torque);
  // Cost of the state before the update (Gymnasium computes it first).
  const double an = wrap_angle(th);
  const double cost = an * an + 0.1 * thdot * thdot + 0.001 * u * u;
  double new_thdot =
      thdot + (3.0 * p.g / (2.0 * p.l) * std::sin(th) + 3.0 / (p.m * p.l * p.l) * u) * p.dt;
  new_thdot = std::clamp(new_thdot, -p.max_speed, p.max_speed);
  const double new_th = th + new_thdot * p.dt;
  return {new_th, new_thdot, -cost};
}

Schema Pendulum::schema() {
  const PendulumParams d;
  Schema s;
  s.real("max_speed", "rad/s", d.max_speed, "angular speed limit (clip)").range(1e-3, 1e3);
  s.real("max_torque", "N m", d.max_torque, "torque limit: the action bound").range(1e-3, 1e3);
  s.real("dt", "s", d.dt, "integration step per action (Gymnasium: 0.05)").range(1e-5, 1.0);
  s.real("g", "m/s^2", d.g, "gravitational acceleration").range(0.0, 100.0);
  s.real("m", "kg", d.m, "mass").range(1e-3, 1e3);
  s.real("l", "m", d.l, "length").range(1e-3, 1e3);
  s.integer("max_steps", "control steps", d.max_steps, "steps before truncation (Gymnasium: 200)")
      .range(1, 1e7);
  return s;
}

Pendulum::Pendulum(const Config& c) {
  p_.max_speed = c.get<double>("max_speed");
  p_.max_torque = c.get<double>("max_torque");
  p_.dt = c.get<double>("dt");
  p_.g = c.get<double>("g");
  p_.m = c.get<double>("m");
  p_.l = c.get<double>("l");
  p_.max_steps = c.get<int>("max_steps");
}

TaskSpec Pendulum::spec() const {
  TaskSpec s;
  s.observation.low = {-1.0, -1.0, -p_.max_speed};
  s.observation.high = {1.0, 1.0, p_.max_speed};
  s.observation.names = {"cos_theta", "sin_theta", "theta_dot"};
  s.action.low = {-p_.max_torque};
  s.action.high = {p_.max_torque};
  s.action.names = {"torque"};
  s.needs_body = false;
  s.needs_fluid = false;
  s.max_steps = p_.max_steps;
  s.control_dt = p_.dt;
  return s;
}

std::vector<double> Pendulum::reset(std::uint64_t seed, World& /*world*/) {
  Random rng(seed);
  th_ = rng.uniform(-std::numbers::pi, std::numbers::pi);
  thdot_ = rng.uniform(-1.0, 1.0);
  steps_ = 0;
  return_ = 0;
  last_reward_ = 0;
  last_torque_ = 0;
  return observation();
}

void Pendulum::apply_action(std::span<const double> action, World& /*world*/) {
  if (action.size() != 1)
    throw Error("pendulum: expected 1 action, got " + std::to_string(action.size()));
  if (!std::isfinite(action[0])) throw Error("pendulum: the action is not finite");
  const PendulumStep next = pendulum_dynamics(p_, th_, thdot_, action[0]);
  th_ = next.th;
  thdot_ = next.thdot;
  last_reward_ = next.reward;
  last_torque_ = std::clamp(action[0], -p_.max_torque, p_.max_torque);
  ++steps_;
  return_ += next.reward;
}

StepOutcome Pendulum::observe(World& /*world*/) {
  StepOutcome o;
  o.observation = observation();
  o.reward = last_reward_;
  o.terminated = false;  // Pendulum-v1 never terminates
  o.truncated = steps_ >= p_.max_steps;
  o.info = {{"theta", wrap_angle(th_)}, {"theta_dot", thdot_}, {"torque", last_torque_}};
  return o;
}

std::map<std::string, double> Pendulum::episode_metrics() const {
  return {{"final_abs_theta", std::abs(wrap_angle(th_))}};
}

std::vector<double> Pendulum::observation() const {
  return {std::cos(th_), std::sin(th_), thdot_};
}

}  // namespace rheo::tasks
