// Cost of one SAC update (batch 256 by default) on this machine:
//   rheo_agents_bench [obs_dim act_dim threads updates batch]
// Fills the replay buffer with random transitions, warms up, then times `updates` updates.
#include "rheo_agents/sac.hpp"

#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  using namespace rheo::agents;
  const int obs_dim = argc > 1 ? std::atoi(argv[1]) : 15;
  const int act_dim = argc > 2 ? std::atoi(argv[2]) : 4;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 1;
  const int updates = argc > 4 ? std::atoi(argv[4]) : 300;
  const int batch = argc > 5 ? std::atoi(argv[5]) : 256;
  SacParams p;
  p.threads = threads;
  p.batch_size = batch;
  p.replay_size = 10000;
  p.warmup_steps = 1 << 30;  // no updates inside observe()
  rheo::Context ctx;
  Sac sac(p, ctx);
  rheo::TaskSpec spec;
  for (int i = 0; i < obs_dim; ++i) {
    spec.observation.low.push_back(-1);
    spec.observation.high.push_back(1);
  }
  for (int i = 0; i < act_dim; ++i) {
    spec.action.low.push_back(-1);
    spec.action.high.push_back(1);
  }
  sac.setup(spec);
  sac.reset(7);
  Rng rng(3);
  std::vector<double> o(obs_dim), n(obs_dim), a(act_dim);
  for (int t = 0; t < 5000; ++t) {
    for (auto& x : o) x = rng.uniform(-1, 1);
    for (auto& x : n) x = rng.uniform(-1, 1);
    for (auto& x : a) x = rng.uniform(-1, 1);
    rheo::Transition tr{o, a, rng.uniform(-1, 0), n, false, false, {}};
    sac.observe(tr);
  }
  for (int i = 0; i < 30; ++i) sac.update();
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  for (int i = 0; i < updates; ++i) sac.update();
  const std::clock_t c1 = std::clock();
  const auto t1 = std::chrono::steady_clock::now();
  const double ms = std::chrono::duration<double, std::milli>(t1 - t0).count() / updates;
  // Process CPU time: on a shared machine wall time includes waiting for a core.
  const double cpu_ms = 1000.0 * double(c1 - c0) / CLOCKS_PER_SEC / updates;
  std::printf("sac update: obs %d act %d batch %d threads %d: %.3f ms wall, %.3f ms cpu per update (%d updates)\n", obs_dim,
              act_dim, batch, threads, ms, cpu_ms, updates);
  // The REFERENCES.md §7 anchor on the same machine and moment: one Adam step of a 19-256-256-1
  // MLP on a batch of 256 (~1.7 ms on an idle core), so a loaded machine's numbers can be scaled.
  Mlp mlp({19, 256, 256, 1}, rng);
  Adam adam(mlp.parameters(), 1e-3);
  const auto x = torch::randn({256, 19});
  auto adam_step = [&] {
    const auto loss = mlp.forward(x).pow(2).mean();
    adam.step(torch::autograd::grad({loss}, mlp.parameters()));
  };
  for (int i = 0; i < 20; ++i) adam_step();
  const std::clock_t a0 = std::clock();
  const auto w0 = std::chrono::steady_clock::now();
  for (int i = 0; i < updates; ++i) adam_step();
  const auto w1 = std::chrono::steady_clock::now();
  const std::clock_t a1 = std::clock();
  const double anchor_ms = std::chrono::duration<double, std::milli>(w1 - w0).count() / updates;
  const double anchor_cpu = 1000.0 * double(a1 - a0) / CLOCKS_PER_SEC / updates;
  std::printf("anchor (Adam step, 19-256-256-1, batch 256): %.3f ms wall, %.3f ms cpu; sac update / anchor = %.2f (cpu %.2f)\n",
              anchor_ms, anchor_cpu, ms / anchor_ms, cpu_ms / anchor_cpu);
  return 0;
}
