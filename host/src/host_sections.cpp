// The scene sections the host owns. Plugin sections are declared by the plugins themselves.
#include "scene.hpp"

namespace rheo::host {

namespace {

Schema scene_schema() {
  Schema s;
  s.string("name", "scene", "name of the scene; the default run directory is runs/<name>-<UTC time>");
  s.string("description", "", "one line saying what the scene is for");
  s.integer("seed", "1", 1, "master seed: every episode's and plugin's seed is derived from it").min(0);
  return s;
}

Schema run_schema() {
  Schema s;
  s.string("mode", "simulate", "what to do with the environment")
      .choices({"simulate", "train", "evaluate", "train_estimator"});
  s.integer("episodes", "1", 1, "episodes to run (train: training episodes)").min(1);
  s.real("control_dt", "s", 0.2, "time between actions; a multiple of the fluid's dt").range(1e-6, 100.0);
  s.integer("threads", "1", 0, "OpenMP threads (0: all cores)").min(0);
  s.integer("eval_interval", "1", 0, "train: evaluate every this many episodes (0: never)").min(0);
  s.integer("eval_episodes", "1", 10, "episodes per evaluation").min(1);
  s.integer("checkpoint_interval", "1", 10, "train: checkpoint every this many episodes (0: only at the end)").min(0);
  s.string("checkpoint", "", "evaluate / train_estimator: checkpoint folder of a trained agent to load");
  s.real("simulation_dt", "s", 0.0,
         "a body without a fluid steps with this dt (0: one step per control step); with a fluid, its dt rules")
      .range(0.0, 100.0);
  s.real("max_wall_time", "s", 0.0, "stop cleanly (checkpoint written) after this much wall time (0: no limit)").min(0.0);
  return s;
}

Schema flow_schema() {
  Schema s;
  s.reals("speeds", "m/s", {0.0}, "background flow speeds to draw from, per episode").range(0.0, 10.0);
  s.reals("directions", "rad", {0.0}, "directions the flow moves toward (0 = +x), drawn per episode")
      .range(-7.0, 7.0);
  s.string("sampling", "random", "how each episode's flow is drawn from speeds x directions")
      .choices({"random", "cycle"});
  return s;
}

Schema output_schema() {
  Schema s;
  s.integer("fields_interval", "control steps", 0, "write fields/*.vti every this many control steps (0: never)").min(0);
  s.integer("surface_interval", "control steps", 0, "write bodies/*.vtp every this many control steps (0: never)").min(0);
  s.boolean("trajectories", true, "write one trajectory CSV per episode");
  s.boolean("plots", true, "render plots/*.png at the end (gnuplot)");
  s.integer("trajectory_episodes", "1", 20, "write trajectories of at most this many episodes (0: all)").min(0);
  return s;
}

}  // namespace

const std::vector<HostSection>& host_sections() {
  static const std::vector<HostSection> sections = {
      {"scene", "what the scene is", scene_schema()},
      {"run", "what the runner does", run_schema()},
      {"flow", "background flow of each episode", flow_schema()},
      {"output", "what is written to the run directory", output_schema()},
  };
  return sections;
}

const std::vector<RoleSection>& role_sections() {
  static const std::vector<RoleSection> roles = {
      {"fluid", Kind::Fluid}, {"coupler", Kind::Coupler}, {"body", Kind::Body},
      {"task", Kind::Task},   {"agent", Kind::Agent},
  };
  return roles;
}

}  // namespace rheo::host
