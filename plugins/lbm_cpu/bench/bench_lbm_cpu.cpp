// bench_lbm_cpu NX NY NZ STEPS [key=value ...]: times LbmCpu::step() and prints MLUPS, bytes per
// cell, the copy bandwidth measured in the same run and the roofline fraction (one JSON line).
// Extra key=value pairs are fluid keys (velocity_set=D3Q27, collision=bgk, les=none, ...);
// threads=N sets the OpenMP threads; force=1 applies a (small, uniform) force field.
#include "lbm_cpu.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s NX NY NZ STEPS [key=value ...]\n", argv[0]);
    return 2;
  }
  std::vector<std::pair<std::string, rheo::Value>> overrides;
  overrides.push_back({"cells", std::vector<std::int64_t>{std::atoll(argv[1]), std::atoll(argv[2]), std::atoll(argv[3])}});
  const int steps = std::atoi(argv[4]);
  int threads = 0;
  bool force = false;
  for (int a = 5; a < argc; ++a) {
    const std::string kv = argv[a];
    const auto eq = kv.find('=');
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    if (k == "threads") threads = std::atoi(v.c_str());
    else if (k == "force") force = v == "1";
    else if (k == "smagorinsky_constant" || k == "viscosity" || k == "dt" || k == "dx" || k == "sponge_tau") overrides.push_back({k, std::stod(v)});
    else if (k == "sponge_cells") overrides.push_back({k, std::int64_t(std::stoll(v))});
    else overrides.push_back({k, v});
  }
  rheo::Context ctx;
  ctx.threads = threads;
  auto fluid = rheo::lbm::LbmCpu::create(rheo::lbm::make_lbm_config(overrides), ctx);
  fluid->set_flow(rheo::Flow{0.0, 0.3});
  fluid->reset(1);
  if (force) {
    auto f = fluid->force();
    for (std::size_t k = 0; k < f.component_stride; ++k) f.data[k] = 1e-7f;
  }
  fluid->step();  // warm-up
  // Mean over all steps, and the fastest single step: on a shared machine (other jobs running)
  // the fastest step is the best estimate of the unshared rate; bench_info()'s copy is a
  // best-of-5 likewise.
  double sec = 0, best = 1e30;
  for (int s = 0; s < steps; ++s) {
    const auto t0 = std::chrono::steady_clock::now();
    fluid->step();
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    sec += dt;
    best = std::min(best, dt);
  }
  fluid->check_health();
  const auto info = fluid->bench_info();
  const double cells = double(fluid->grid().cells());
  const double mlups = cells * steps / sec / 1e6;
  const double gbps = mlups * 1e6 * info.bytes_per_cell / 1e9;
  const double mlups_best = cells / best / 1e6;
  const double gbps_best = mlups_best * 1e6 * info.bytes_per_cell / 1e9;
  std::printf("{\"plugin\":\"lbm_cpu\",\"cells\":[%d,%d,%d],\"steps\":%d,\"threads\":%d,\"mlups\":%.2f,"
              "\"bytes_per_cell\":%.0f,\"achieved_gbps\":%.2f,\"copy_gbps\":%.2f,\"roofline_fraction\":%.3f,"
              "\"mlups_best_step\":%.2f,\"roofline_fraction_best_step\":%.3f}\n",
              fluid->grid().nx, fluid->grid().ny, fluid->grid().nz, steps, fluid->threads(), mlups,
              info.bytes_per_cell, gbps, info.copy_gbps, gbps / info.copy_gbps, mlups_best,
              gbps_best / info.copy_gbps);
  return 0;
}
