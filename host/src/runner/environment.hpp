// The environment loop: fluid + coupler + body + task behind one reset/step pair with Gymnasium
// semantics. Implements rheo::World for the task. The runner drives it; the conformance suite and
// plugin tests may build one from their own objects.
//
// One control step (step(action)):
//   task.apply_action(a, world)
//   repeat substeps() times:  task.substep; body.update_markers; coupler.exchange; fluid.step; body.step(dt)
//   fluid.check_health(); outcome = task.observe(world)
// Scenes without a fluid: a body (if any) steps with simulation_dt; a task alone just applies
// the action and observes (its own dynamics, e.g. the pendulum).
#pragma once

#include <rheo/body.hpp>
#include <rheo/coupler.hpp>
#include <rheo/fluid.hpp>
#include <rheo/task.hpp>
#include <rheo/world.hpp>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace rheo::host {

// A seed for stream `stream` derived from `seed` (splitmix64 of both): distinct, well mixed,
// the same on every platform. Used for every episode's and plugin's seed.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

// Simulation steps per control step: control_dt / dt when it is a whole number (to 1e-9
// relative), otherwise nullopt.
std::optional<int> substeps_for(double control_dt, double dt);

class Environment : public World {
 public:
  // Non-owning: every object must outlive the environment. `body`, `fluid` and `coupler` may be
  // null when the task does not need them; a fluid with a body needs a coupler (attached here).
  // `control_dt`: [run].control_dt (a fluid-free task's spec().control_dt takes precedence);
  // `simulation_dt`: the body's step without a fluid (0: one step of control_dt).
  // Throws rheo::Error naming what is missing or inconsistent.
  Environment(Task& task, Body* body, FluidSolver* fluid, Coupler* coupler, double control_dt,
              double simulation_dt = 0);

  const TaskSpec& spec() const { return spec_; }

  // Start an episode: the fluid set to `flow` and reset, body, coupler and task reset with seeds
  // derived from `seed`. Returns the first observation.
  std::vector<double> reset(std::uint64_t seed, const Flow& flow);

  // One control step with the action (clipped to spec().action). Throws DivergenceError when the
  // fluid is unhealthy or the task's outcome is not finite, rheo::Error on a wrong action size,
  // a non-finite action, or a step after the episode ended. Sets truncated at spec().max_steps.
  StepOutcome step(std::span<const double> action);

  int substeps() const { return substeps_; }
  std::int64_t control_steps() const { return control_steps_; }  // since reset
  bool episode_over() const { return done_; }
  const std::vector<double>& last_action() const { return last_action_; }  // as applied (clipped)

  Task& task() { return task_; }
  Coupler* coupler() { return coupler_; }

  // World
  Body* body() override { return body_; }
  FluidSolver* fluid() override { return fluid_; }
  Flow flow() const override { return flow_; }
  double time() const override { return double(simulation_steps_) * simulation_dt_; }
  double control_dt() const override { return control_dt_; }
  double simulation_dt() const override { return simulation_dt_; }

 private:
  Task& task_;
  Body* body_;
  FluidSolver* fluid_;
  Coupler* coupler_;
  TaskSpec spec_;
  double control_dt_ = 0;
  double simulation_dt_ = 0;
  int substeps_ = 1;
  Flow flow_;
  std::int64_t control_steps_ = 0;
  std::int64_t simulation_steps_ = 0;
  bool done_ = true;  // no episode yet
  std::vector<double> last_action_;
};

}  // namespace rheo::host
