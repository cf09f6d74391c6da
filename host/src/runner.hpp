// What `rheo run` and `rheo bench` call once a scene is loaded and validated.
#pragma once

#include "scene.hpp"

#include <rheo/context.hpp>

#include <array>
#include <filesystem>
#include <string>

namespace rheo::host {

struct RunOptions {
  std::filesystem::path run_dir;  // exists, holds resolved.toml already
  bool resume = false;            // continue from run_dir/checkpoints
  bool quiet = false;
};

// Builds the environment (fluid, coupler, body, task) and the agent from the scene and runs
// [run].mode. Returns the process exit code; writes results so far even when it fails.
int run_scene(const ResolvedScene& scene, const RunOptions& options, Logger& log);

struct FluidBenchOptions {
  const PluginInfo* plugin = nullptr;  // a fluid plugin
  Config config;                       // its validated configuration (defaults + overrides)
  std::array<int, 3> cells{128, 128, 128};
  int steps = 100;
  int threads = 0;  // OpenMP threads for CPU backends (0: all cores, as [run] threads)
  bool json = false;
  bool force_field = false;        // the step reads a force field, as in a coupled run
  bool fields_every_step = false;  // density/velocity written every step, as a coupler needs them
};

// A failure as the line the user reads: "error: " in front unless the message already carries it
// after its location ("FILE:LINE:COL: error: ...", rheo::ConfigError).
inline std::string error_line(const std::string& what) {
  const bool located = what.starts_with("error:") || what.find(": error: ") != std::string::npos;
  return located ? what : "error: " + what;
}

// `rheo bench fluid`: MLUPS, bytes per cell, measured copy bandwidth, roofline fraction.
int bench_fluid(const FluidBenchOptions& options, Logger& log);

}  // namespace rheo::host
