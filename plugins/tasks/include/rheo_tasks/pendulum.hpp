// Gymnasium's Pendulum-v1, exactly (REFERENCES.md §4): a fluid-free task that checks agents in seconds.
#pragma once

#include <rheo/config.hpp>
#include <rheo/params.hpp>
#include <rheo/task.hpp>

#include <map>
#include <string>

namespace rheo::tasks {

struct PendulumParams {
  double max_speed = 8.0;   // rad/s
  double max_torque = 2.0;  // N m
  double dt = 0.05;         // s
  double g = 10.0;          // m/s^2
  double m = 1.0;           // kg
  double l = 1.0;           // m
  int max_steps = 200;      // control steps before truncation
};

// One Pendulum-v1 update from state (th, thdot) with torque u (clipped to +-max_torque).
struct PendulumStep {
  double th, thdot, reward;
};
PendulumStep pendulum_dynamics(const PendulumParams& p, double th, double thdot, double u);

class Pendulum : public Task {
 public:
  static Schema schema();
  explicit Pendulum(const Config& config);
  explicit Pendulum(PendulumParams params) : p_(params) {}

  TaskSpec spec() const override;
  std::vector<double> reset(std::uint64_t seed, World& world) override;
  void apply_action(std::span<const double> action, World& world) override;
  StepOutcome observe(World& world) override;
  std::map<std::string, double> episode_metrics() const override;

  // Direct state access for tests: the state the next action starts from.
  void set_state(double th, double thdot) { th_ = th; thdot_ = thdot; }
  double theta() const { return th_; }
  double theta_dot() const { return thdot_; }

 private:
  std::vector<double> observation() const;

  PendulumParams p_;
  double th_ = 0, thdot_ = 0;
  double last_reward_ = 0;
  double last_torque_ = 0;
  int steps_ = 0;
  double return_ = 0;
};

}  // namespace rheo::tasks
