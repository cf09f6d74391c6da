// fish_body_bench: host cost of the fish's two per-step solves, the numbers a GPU coupler waits
// for (ibm's markers-on-device path runs solve_coupled_step_reduced between two kernels: the
// GPU idles for it, docs/PERFORMANCE.md ## coupling).
//
//   fish_body_bench [--steps N] [--substeps S]
//
// Default fish (5 links, planar head, 4 joints), alternating joint torques; per call: the body's
// free step (RK4, `substeps`), and the reduced coupled solve from per-link attached sums of the
// size a 10000-marker fish meets on the paper's grid, then the step that commits it.
#include "rheo_fish/bodies.hpp"

#include <rheo/context.hpp>
#include <rheo/params.hpp>
#include <rheo/skinning.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace {

rheo::Config default_config(int substeps) {
  const rheo::Schema schema = rheo::fish::fish_body_schema();
  rheo::Config c("body", rheo::SourceLocation{"fish_body_bench", 1, 1});
  for (const auto& p : schema.params())
    if (p.default_value) c.set(p.name, *p.default_value, rheo::SourceLocation{"fish_body_bench", 1, 1});
  c.set("substeps", std::int64_t(substeps), rheo::SourceLocation{"fish_body_bench", 2, 1});
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 2000, substeps = 4;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    if (a == "--steps" && k + 1 < argc) steps = std::max(1, std::atoi(argv[++k]));
    else if (a == "--substeps" && k + 1 < argc) substeps = std::max(1, std::atoi(argv[++k]));
    else {
      std::fprintf(stderr, "usage: fish_body_bench [--steps N] [--substeps S]\n");
      return a == "--help" ? 0 : 1;
    }
  }
  using clock = std::chrono::steady_clock;
  const double dt = 0.004;
  rheo::fish::FishBody fish(default_config(substeps), rheo::Context{});
  const std::size_t links = fish.num_links();
  const auto torques = [&](int s) {
    const double sign = (s / 50) % 2 == 0 ? 1.0 : -1.0;
    std::vector<double> t(links - 1);
    for (std::size_t j = 0; j < t.size(); ++j) t[j] = sign * (j % 2 == 0 ? 0.01 : -0.01);
    fish.set_joint_torques(t);
  };
  // Free steps.
  auto t0 = clock::now();
  for (int s = 0; s < steps; ++s) {
    torques(s);
    fish.step(dt);
  }
  const double free_us = 1e6 * std::chrono::duration<double>(clock::now() - t0).count() / steps;

  // Coupled steps: per link an attached fluid mass of ~ the link's own share of the body's mass
  // (the relaxation x forced fluid mass of a neutrally buoyant fish), spread over its length.
  const int per = rheo::skinning::kAttachedDoubles;
  std::vector<double> attached(links * std::size_t(per), 0.0), frames(links * std::size_t(rheo::skinning::kFrameDoubles));
  const double m = fish.mass() / double(links);
  for (std::size_t k = 0; k < links; ++k) {
    double* a = attached.data() + k * std::size_t(per);
    a[0] = m;
    a[1] = 0.01 * m;                     // m c (link coordinates)
    a[4] = 2e-3 * m, a[7] = 1e-4 * m, a[9] = 2e-4 * m;  // m c c^T: xx, yy, zz
    a[13] = 0.05 * m;                    // momentum, world x
  }
  double solve_us = 0, commit_us = 0;
  for (int s = 0; s < steps; ++s) {
    torques(s);
    const auto a = clock::now();
    fish.solve_coupled_step_reduced(dt, attached, frames);
    const auto b = clock::now();
    fish.step(dt);
    const auto c = clock::now();
    solve_us += 1e6 * std::chrono::duration<double>(b - a).count();
    commit_us += 1e6 * std::chrono::duration<double>(c - b).count();
  }
  std::printf("fish_body_bench: %zu links, %d RK4 substeps, %d steps: free step %.2f us, reduced coupled solve %.2f us "
              "(+ commit %.2f us) per step\n",
              links, substeps, steps, free_us, solve_us / steps, commit_us / steps);
  std::printf("{\"bench\":\"fish_body\",\"links\":%zu,\"substeps\":%d,\"steps\":%d,\"free_step_us\":%.3f,"
              "\"coupled_solve_us\":%.3f,\"commit_us\":%.3f}\n",
              links, substeps, steps, free_us, solve_us / steps, commit_us / steps);
  return 0;
}
