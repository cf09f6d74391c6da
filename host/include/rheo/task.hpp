// Role interface: a task (ats, pfc, pendulum), with Gymnasium semantics.
//
// The environment loop (host) for one control step:
//   task.apply_action(a, world);
//   repeat control_dt / simulation_dt times:
//     task.substep(world); body.update_markers(); coupler.exchange(); fluid.step(); body.step(dt);
//   outcome = task.observe(world);
// Fluid-free tasks (pendulum) integrate their own dynamics in apply_action().
#pragma once

#include <rheo/plugin_base.hpp>
#include <rheo/world.hpp>

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace rheo {

struct Box {
  std::vector<double> low, high;
  std::vector<std::string> names;  // one per element, for CSV headers
  std::size_t size() const { return low.size(); }
};

struct TaskSpec {
  Box observation;
  Box action;               // agents act in these bounds
  bool needs_body = false;  // true: the scene must have [body] (and [fluid], [coupler] when needs_fluid)
  bool needs_fluid = false;
  int max_steps = 0;        // control steps before truncation
  // Fluid-free tasks with their own time step (pendulum: 0.05 s): the environment's control_dt
  // (and so World::time()) follows it instead of [run].control_dt. 0: use [run].control_dt.
  double control_dt = 0;
};

struct StepOutcome {
  std::vector<double> observation;
  double reward = 0;
  bool terminated = false;  // a terminal state of the MDP (e.g. left the disc)
  bool truncated = false;   // time limit
  std::map<std::string, double> info;  // logged per step (e.g. "d", "eta")
};

class RHEO_EXPORT Task : public Plugin {
 public:
  static constexpr Kind kind = Kind::Task;

  virtual TaskSpec spec() const = 0;

  // Start an episode: draw the initial state from `seed` (place the body), return the observation.
  virtual std::vector<double> reset(std::uint64_t seed, World& world) = 0;

  // Apply an action (within spec().action) for the coming control step.
  virtual void apply_action(std::span<const double> action, World& world) = 0;

  // Before each simulation step of the control step: inner loops at the simulation rate.
  virtual void substep(World& /*world*/) {}

  // After the control step's physics.
  virtual StepOutcome observe(World& world) = 0;

  // At episode end: task metrics for episodes.csv (e.g. mean cross-track error).
  virtual std::map<std::string, double> episode_metrics() const { return {}; }
};

}  // namespace rheo
