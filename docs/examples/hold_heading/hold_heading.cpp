// hold_heading: keep a vessel on a commanded heading with its rudder. A fluid-free Rheo task
// plugin, small enough to read in one sitting, that builds out of tree against an installed Rheo
// (see docs/writing-a-plugin.md).
//
// Yaw dynamics: Nomoto's first-order steering model (Nomoto et al. 1957), the standard reduced
// model of ship and AUV heading response,
//     T r' + r = K delta,    psi' = r,
// with yaw rate r (rad/s), heading psi (rad), rudder angle delta (rad), gain K (1/s) and time
// constant T (s). With delta held over a control step of length h the solution is exact:
//     r(h)   = K delta + (r0 - K delta) exp(-h/T)
//     psi(h) = psi0 + K delta h + (r0 - K delta) T (1 - exp(-h/T)).
#include <rheo/plugin.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace {

double wrap_angle(double a) {  // to (-pi, pi]
  a = std::remainder(a, 2 * std::numbers::pi);
  return a <= -std::numbers::pi ? a + 2 * std::numbers::pi : a;
}

class HoldHeading : public rheo::Task {
 public:
  HoldHeading(const rheo::Config& c, const rheo::Context&)
      : gain_(c.get<double>("gain")),
        time_constant_(c.get<double>("time_constant")),
        max_rudder_(c.get<double>("max_rudder")),
        target_(c.get<double>("target_heading")),
        initial_error_(c.get<double>("initial_error")),
        dt_(c.get<double>("dt")),
        rate_weight_(c.get<double>("rate_weight")),
        rudder_weight_(c.get<double>("rudder_weight")),
        max_steps_(c.get<int>("max_steps")) {}

  rheo::TaskSpec spec() const override {
    rheo::TaskSpec s;
    // The steady turn rate K * max_rudder bounds |r| from rest.
    const double max_rate = gain_ * max_rudder_;
    s.observation = {{-1, -1, -max_rate}, {1, 1, max_rate}, {"sin_error", "cos_error", "yaw_rate"}};
    s.action = {{-max_rudder_}, {max_rudder_}, {"rudder"}};
    s.max_steps = max_steps_;
    s.control_dt = dt_;
    return s;
  }

  std::vector<double> reset(std::uint64_t seed, rheo::World&) override {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> error(-initial_error_, initial_error_);
    heading_ = wrap_angle(target_ + error(rng));
    rate_ = 0;
    steps_ = 0;
    sum_abs_error_ = 0;
    return observation();
  }

  void apply_action(std::span<const double> action, rheo::World&) override {
    rudder_ = std::clamp(action[0], -max_rudder_, max_rudder_);
    const double steady = gain_ * rudder_, decay = std::exp(-dt_ / time_constant_);
    heading_ = wrap_angle(heading_ + steady * dt_ + (rate_ - steady) * time_constant_ * (1 - decay));
    rate_ = steady + (rate_ - steady) * decay;
    ++steps_;
  }

  rheo::StepOutcome observe(rheo::World&) override {
    const double e = error();
    sum_abs_error_ += std::abs(e);
    rheo::StepOutcome o;
    o.observation = observation();
    o.reward = -(e * e + rate_weight_ * rate_ * rate_ + rudder_weight_ * rudder_ * rudder_);
    o.truncated = steps_ >= max_steps_;
    o.info = {{"heading_error", e}, {"yaw_rate", rate_}, {"rudder", rudder_}};
    return o;
  }

  std::map<std::string, double> episode_metrics() const override {
    return {{"mean_abs_heading_error", steps_ ? sum_abs_error_ / double(steps_) : 0.0},
            {"final_abs_heading_error", std::abs(error())}};
  }

 private:
  double error() const { return wrap_angle(heading_ - target_); }
  std::vector<double> observation() const { return {std::sin(error()), std::cos(error()), rate_}; }

  double gain_, time_constant_, max_rudder_, target_, initial_error_, dt_, rate_weight_, rudder_weight_;
  int max_steps_;
  double heading_ = 0, rate_ = 0, rudder_ = 0, sum_abs_error_ = 0;
  int steps_ = 0;
};

rheo::Schema hold_heading_schema() {
  rheo::Schema s;
  s.real("gain", "1/s", 0.5, "Nomoto gain K: steady yaw rate per radian of rudder").range(1e-3, 100.0);
  s.real("time_constant", "s", 2.0, "Nomoto time constant T of the yaw response").range(1e-3, 1e3);
  s.real("max_rudder", "rad", 0.6, "rudder angle limit: the action bound").range(0.01, 1.5);
  s.real("target_heading", "rad", 0.0, "heading to hold").range(-std::numbers::pi, std::numbers::pi);
  s.real("initial_error", "rad", 1.0, "episode start: heading error drawn uniformly in +-this").range(0.0, std::numbers::pi);
  s.real("dt", "s", 0.1, "control step: the rudder is held this long").range(1e-3, 10.0);
  s.real("rate_weight", "s^2", 0.1, "reward penalty per (rad/s)^2 of yaw rate").range(0.0, 1e3);
  s.real("rudder_weight", "1/rad^2", 0.01, "reward penalty per rad^2 of rudder").range(0.0, 1e3);
  s.integer("max_steps", "control steps", 200, "steps before truncation").range(1, 1e7);
  return s;
}

void register_plugins(rheo::Registry& registry) {
  registry.add<rheo::Task>(
      "hold_heading", "hold a commanded heading with a rudder (Nomoto first-order yaw model, fluid-free)",
      hold_heading_schema(),
      [](const rheo::Config& c, const rheo::Context& x) { return std::make_unique<HoldHeading>(c, x); });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_plugins)
