// bench_fluid: throughput of a fluid plugin in MLUPS against the copy bandwidth where it runs.
#include "runner.hpp"

#include <rheo/errors.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <sstream>

#include <omp.h>

namespace rheo::host {

namespace {

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      o += buf;
    } else {
      o += c;
    }
  }
  return o + "\"";
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

int bench_fluid(const FluidBenchOptions& options, Logger& log) {
  try {
    if (!options.plugin) throw Error("bench fluid: no plugin given");
    if (options.steps < 1) throw Error("bench fluid: --steps must be at least 1");
    Context ctx;
    ctx.log = &log;
    ctx.quiet = true;
    ctx.threads = options.threads > 0 ? options.threads : omp_get_num_procs();
    omp_set_num_threads(ctx.threads);
    auto fluid = options.plugin->make<FluidSolver>(options.config, ctx);
    const Grid& g = fluid->grid();
    const double cells = double(g.cells());
    log.info("bench: " + options.plugin->name + " " + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " x " +
             std::to_string(g.nz) + "; " + fluid->summary());
    fluid->reset(1);
    // A coupled run asks for the force field (the step then reads it: zero here, which costs the
    // same bytes as any other value) and for the fields every step; the bench can do the same.
    if (options.force_field) (void)fluid->force();
    if (options.fields_every_step) (void)fluid->velocity();
    // Warm-up: first-touch page faults, caches, device clocks.
    const int warmup = std::max(1, std::min(20, options.steps / 5));
    for (int i = 0; i < warmup; ++i) fluid->step();
    fluid->synchronize();
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < options.steps; ++i) fluid->step();
    fluid->synchronize();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    fluid->check_health();
    const double mlups = cells * options.steps / seconds / 1e6;
    const BenchInfo info = fluid->bench_info();
    const double roofline = info.copy_gbps > 0 ? mlups * 1e6 * info.bytes_per_cell / (info.copy_gbps * 1e9) : 0.0;

    std::map<std::string, std::string> extra;  // the lattice choices, when the plugin has them
    for (const char* key : {"velocity_set", "precision", "collision", "storage", "streaming"})
      if (options.config.has(key)) {
        const auto& v = options.config.entry(key).value;
        if (auto* s = std::get_if<std::string>(&v)) extra[key] = *s;
      }

    std::printf("plugin            %s\n", options.plugin->name.c_str());
    std::printf("cells             %d x %d x %d = %.0f\n", g.nx, g.ny, g.nz, cells);
    for (const auto& [k, v] : extra) std::printf("%-17s %s\n", k.c_str(), v.c_str());
    std::printf("force field       %s\n", options.force_field ? "read every step" : "off");
    std::printf("fields            %s\n", options.fields_every_step ? "every step" : "on demand");
    std::printf("threads           %d\n", ctx.threads);
    std::printf("steps             %d (after %d warm-up)\n", options.steps, warmup);
    std::printf("time              %.4f s (%.3f ms/step)\n", seconds, 1e3 * seconds / options.steps);
    std::printf("MLUPS             %.1f\n", mlups);
    std::printf("bytes/cell/step   %.1f\n", info.bytes_per_cell);
    std::printf("copy bandwidth    %.1f GB/s (measured)\n", info.copy_gbps);
    std::printf("roofline fraction %.3f\n", roofline);
    if (options.json) {
      std::ostringstream j;
      j << "{\"plugin\":" << json_string(options.plugin->name) << ",\"cells\":[" << g.nx << ',' << g.ny << ','
        << g.nz << "],\"cell_count\":" << json_number(cells) << ",\"steps\":" << options.steps << ",\"threads\":" << ctx.threads
        << ",\"seconds\":" << json_number(seconds) << ",\"mlups\":" << json_number(mlups)
        << ",\"bytes_per_cell\":" << json_number(info.bytes_per_cell) << ",\"copy_gbps\":" << json_number(info.copy_gbps)
        << ",\"roofline_fraction\":" << json_number(roofline) << ",\"force_field\":" << (options.force_field ? "true" : "false")
        << ",\"fields_every_step\":" << (options.fields_every_step ? "true" : "false");
      for (const auto& [k, v] : extra) j << ',' << json_string(k) << ':' << json_string(v);
      j << '}';
      std::printf("%s\n", j.str().c_str());
    }
    std::fflush(stdout);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << error_line(e.what()) << std::endl;
    return 1;
  }
}

}  // namespace rheo::host
