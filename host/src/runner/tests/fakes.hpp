// Recording test doubles for the environment loop: a body, a fluid and a coupler that do no
// physics but log every call in order, and a task that counts what it sees.
#pragma once

#include <rheo/body.hpp>
#include <rheo/coupler.hpp>
#include <rheo/errors.hpp>
#include <rheo/fluid.hpp>
#include <rheo/task.hpp>

#include <string>
#include <vector>

namespace rheo::host::testing {

using CallLog = std::vector<std::string>;

class FakeBody : public Body {
 public:
  explicit FakeBody(CallLog& log) : log_(log) {}
  void reset(std::uint64_t seed) override { log_.push_back("body.reset"); seed_ = seed; state_ = {}; }
  void set_root_pose(const Eigen::Vector3d& p, double heading) override {
    log_.push_back("body.set_root_pose");
    state_.root.position = p;
    state_.heading = heading;
  }
  BodyState state() const override { return state_; }
  std::size_t num_links() const override { return 1; }
  std::size_t num_joints() const override { return 0; }
  std::vector<double> effort_limits() const override { return {}; }
  void set_joint_torques(std::span<const double>) override { log_.push_back("body.set_joint_torques"); }
  void apply_wrenches(std::span<const Wrench>) override {}
  void step(double dt) override { log_.push_back("body.step"); last_dt = dt; }
  void update_markers() override { log_.push_back("body.update_markers"); }
  MarkerView markers() const override { return {}; }
  double volume() const override { return 1e-3; }
  double mass() const override { return 1.0; }
  double length() const override { return 0.3; }
  std::vector<double> joint_arclengths() const override { return {}; }
  void write_surface(const std::filesystem::path&) const override {}

  std::uint64_t seed_ = 0;
  double last_dt = 0;
  BodyState state_;

 private:
  CallLog& log_;
};

class FakeFluid : public FluidSolver {
 public:
  FakeFluid(CallLog& log, double dt) : log_(log) {
    grid_.nx = grid_.ny = grid_.nz = 2;
    grid_.dx = 0.02;
    grid_.dt = dt;
    grid_.density = 1000;
  }
  const Grid& grid() const override { return grid_; }
  void set_flow(const Flow& f) override { log_.push_back("fluid.set_flow"); flow_ = f; }
  Flow flow() const override { return flow_; }
  void reset(std::uint64_t seed) override { log_.push_back("fluid.reset"); seed_ = seed; steps_ = 0; }
  void step() override { log_.push_back("fluid.step"); ++steps_; }
  std::int64_t steps_done() const override { return steps_; }
  FieldView velocity() override { return {}; }
  FieldView density() override { return {}; }
  FieldView force() override { return {}; }
  void clear_force() override {}
  void check_health() override {
    log_.push_back("fluid.check_health");
    if (fail_health) throw DivergenceError("fake fluid: diverged");
  }
  std::string summary() const override { return "fake"; }
  void write_fields(const std::filesystem::path&) override {}
  BenchInfo bench_info() override { return {}; }

  bool fail_health = false;
  std::uint64_t seed_ = 0;

 private:
  CallLog& log_;
  Grid grid_;
  Flow flow_;
  std::int64_t steps_ = 0;
};

class FakeCoupler : public Coupler {
 public:
  explicit FakeCoupler(CallLog& log) : log_(log) {}
  void attach(FluidSolver&, std::span<Body* const> bodies) override {
    log_.push_back("coupler.attach");
    attached = bodies.size();
  }
  void reset(std::uint64_t) override { log_.push_back("coupler.reset"); }
  void exchange() override { log_.push_back("coupler.exchange"); }
  std::map<std::string, double> diagnostics() const override { return {}; }
  std::size_t attached = 0;

 private:
  CallLog& log_;
};

// A task with one action in [-1, 1] that reports the action it was given and the time.
class FakeTask : public Task {
 public:
  FakeTask(CallLog& log, bool needs_body, bool needs_fluid, int max_steps)
      : log_(log), needs_body_(needs_body), needs_fluid_(needs_fluid), max_steps_(max_steps) {}
  TaskSpec spec() const override {
    TaskSpec s;
    s.observation = {{-10, -10}, {10, 10}, {"a", "t"}};
    s.action = {{-1}, {1}, {"u"}};
    s.needs_body = needs_body_;
    s.needs_fluid = needs_fluid_;
    s.max_steps = max_steps_;
    return s;
  }
  std::vector<double> reset(std::uint64_t seed, World& w) override {
    log_.push_back("task.reset");
    seed_ = seed;
    if (w.body()) w.body()->set_root_pose(Eigen::Vector3d(1, 2, 3), 0.5);
    return {0.0, w.time()};
  }
  void apply_action(std::span<const double> a, World&) override {
    log_.push_back("task.apply_action");
    action_ = a[0];
  }
  void substep(World&) override { log_.push_back("task.substep"); }
  StepOutcome observe(World& w) override {
    log_.push_back("task.observe");
    StepOutcome o;
    o.observation = {action_, w.time()};
    o.reward = nan_reward ? std::nan("") : action_;
    o.terminated = terminate_when_positive && action_ > 0;
    return o;
  }
  std::uint64_t seed_ = 0;
  bool nan_reward = false;
  bool terminate_when_positive = false;

 private:
  CallLog& log_;
  bool needs_body_, needs_fluid_;
  int max_steps_;
  double action_ = 0;
};

}  // namespace rheo::host::testing
