// A small Gymnasium-style loop over the real `pendulum` task (rheo_tasks_core) through the
// rheo::Task interface, for the SAC learning test and the acceptance tool, independent of the runner.
#pragma once

#include "rheo_agents/sac.hpp"

#include <rheo_tasks/pendulum.hpp>

#include <rheo/world.hpp>

#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

namespace rheo::agents::loop {

// Fluid- and body-free world: the pendulum integrates its own dynamics.
class EmptyWorld : public World {
 public:
  Body* body() override { return nullptr; }
  FluidSolver* fluid() override { return nullptr; }
  Flow flow() const override { return {}; }
  double time() const override { return 0; }
  double control_dt() const override { return 0.05; }
  double simulation_dt() const override { return 0.05; }
};

inline double run_episode(Task& task, Agent& agent, World& world, std::uint64_t seed, bool explore, bool learn,
                          std::int64_t* steps = nullptr) {
  auto obs = task.reset(seed, world);
  agent.begin_episode(obs);
  double ret = 0;
  for (;;) {
    const auto a = agent.act(obs, explore);
    task.apply_action(a, world);
    auto out = task.observe(world);
    ret += out.reward;
    if (learn) {
      Transition t{obs, a, out.reward, out.observation, out.terminated, out.truncated, world.flow()};
      agent.observe(t);
    }
    if (steps) ++*steps;
    obs = std::move(out.observation);
    if (out.terminated || out.truncated) break;
  }
  return ret;
}

struct CurvePoint {
  std::int64_t steps;
  double eval_mean, eval_std, last_train_return;
};

// Trains for `total_steps` environment steps (whole episodes), evaluating `eval_episodes`
// deterministic episodes every `eval_every` steps and at the end. Episode seeds derive from `seed`.
inline std::vector<CurvePoint> train_pendulum(Sac& agent, std::uint64_t seed, std::int64_t total_steps,
                                              std::int64_t eval_every, int eval_episodes,
                                              const std::function<void(const CurvePoint&)>& on_point = {}) {
  rheo::tasks::Pendulum task{rheo::tasks::PendulumParams{}};
  EmptyWorld world;
  agent.setup(task.spec());
  agent.reset(seed);
  std::vector<CurvePoint> curve;
  std::int64_t steps = 0, next_eval = eval_every;
  std::uint64_t episode = 0;
  double last = 0;
  auto evaluate = [&] {
    std::vector<double> r;
    for (int e = 0; e < eval_episodes; ++e)
      r.push_back(run_episode(task, agent, world, 1000000007ull * (seed + 1) + std::uint64_t(e), false, false));
    double m = 0, v = 0;
    for (double x : r) m += x;
    m /= double(r.size());
    for (double x : r) v += (x - m) * (x - m);
    CurvePoint p{steps, m, std::sqrt(v / double(r.size())), last};
    curve.push_back(p);
    if (on_point) on_point(p);
  };
  while (steps < total_steps) {
    last = run_episode(task, agent, world, seed * 7919ull + episode++, true, true, &steps);
    if (steps >= next_eval && steps < total_steps) {
      evaluate();
      next_eval += eval_every;
    }
  }
  evaluate();
  return curve;
}

// SB3 zoo Pendulum-v1 settings: lr 1e-3 everywhere, gamma 0.99, otherwise SB3 defaults.
inline SacParams pendulum_reference_params() {
  SacParams p;
  p.actor_lr = p.critic_lr = p.alpha_lr = 1e-3;
  p.gamma = 0.99;
  p.tau = 0.005;
  p.batch_size = 256;
  p.replay_size = 1000000;
  p.warmup_steps = 100;
  return p;
}

}  // namespace rheo::agents::loop
