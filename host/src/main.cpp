// `rheo`: the host executable. Commands: run, check, plugins, bench fluid.
#include "plugin_listing.hpp"
#include "plugin_loader.hpp"
#include "run_dir.hpp"
#include "scene_loader.hpp"
#include "stderr_logger.hpp"

#include "runner.hpp"

#include <rheo/api.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>

// Weak: while the runner library does not (yet) define them, they are null and `run` / `bench`
// say the runner is not built instead of failing to link or faking a run.
namespace rheo::host {
__attribute__((weak)) int run_scene(const ResolvedScene& scene, const RunOptions& options, Logger& log);
__attribute__((weak)) int bench_fluid(const FluidBenchOptions& options, Logger& log);
}  // namespace rheo::host

namespace fs = std::filesystem;
using namespace rheo;
using namespace rheo::host;

namespace {

constexpr int kExitOk = 0;
constexpr int kExitError = 1;

// Loads the plugin path; a refused library is an error for every command (a stale or foreign
// library on the path is something the user must fix, not something to run around).
PluginRegistry load_plugins(const std::vector<std::string>& dirs, bool& ok) {
  std::vector<fs::path> explicit_dirs(dirs.begin(), dirs.end());
  PluginRegistry registry = PluginRegistry::load(plugin_search_path(explicit_dirs));
  for (const auto& problem : registry.problems()) std::cerr << problem << "\n";
  ok = registry.problems().empty();
  return registry;
}

std::string join_names(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) {
    if (!out.empty()) out += ", ";
    out += n;
  }
  return out;
}

int report(const SceneError& e) {
  std::cerr << e.what() << "\n";
  const auto n = e.diagnostics().size();
  std::cerr << n << (n == 1 ? " error" : " errors") << "\n";
  return kExitError;
}

std::string scene_summary(const ResolvedScene& scene) {
  std::string parts;
  for (const auto& role : role_sections())
    if (const Section* s = scene.find(role.name))
      {
      if (!parts.empty()) parts += ", ";
      parts += role.name + " = " + s->plugin->name;
    }
  return parts.empty() ? "no plugins" : parts;
}

struct RunArgs {
  std::string scene;
  std::string out;
  std::vector<std::string> sets;
  std::vector<std::string> plugin_path;
  bool quiet = false;
  bool force = false;
  std::string resume;
};

int command_run(const RunArgs& args) {
  bool plugins_ok = true;
  PluginRegistry registry = load_plugins(args.plugin_path, plugins_ok);
  if (!plugins_ok) return kExitError;
  ResolvedScene scene;
  fs::path run_dir;
  if (!args.resume.empty()) {
    run_dir = args.resume;
    const fs::path resolved = run_dir / "resolved.toml";
    if (!args.sets.empty()) {
      std::cerr << "error: --set cannot be combined with --resume: a resumed run continues with the scene in "
                << resolved.string() << "\n";
      return kExitError;
    }
    if (!fs::is_directory(run_dir)) {
      std::cerr << "error: --resume " << run_dir.string() << ": no such run directory\n";
      return kExitError;
    }
    if (!fs::exists(resolved)) {
      std::cerr << "error: --resume " << run_dir.string() << ": it holds no resolved.toml, so it is not a run directory\n";
      return kExitError;
    }
    if (!args.scene.empty())
      std::cerr << "note: resuming " << run_dir.string() << " with its resolved.toml; " << args.scene << " is not read\n";
    scene = load_scene(resolved, {}, registry);
  } else {
    if (args.scene.empty()) {
      std::cerr << "error: run needs a SCENE file (or --resume DIR)\n";
      return kExitError;
    }
    scene = load_scene(args.scene, args.sets, registry);
    run_dir = args.out.empty()
                  ? default_run_dir(fs::current_path(), scene.host("scene").get<std::string>("name"),
                                    std::chrono::system_clock::now())
                  : fs::path(args.out);
    prepare_run_dir(run_dir, args.force);
  }
  if (&run_scene == nullptr) {
    std::cerr << "error: this rheo was built without the runner (host/src/runner/ does not provide run_scene), so "
                 "it cannot run scenes; the scene is valid ("
              << scene_summary(scene) << "). Use `rheo check` to validate scenes.\n";
    return kExitError;
  }
  if (args.resume.empty()) write_file_atomically(run_dir, "resolved.toml", scene.resolved_toml);
  StderrLogger log(args.quiet);
  log.info("rheo: " + std::string(args.resume.empty() ? "running " : "resuming ") + scene.file.string() + " (" +
           scene_summary(scene) + ") in " + run_dir.string());
  RunOptions options;
  options.run_dir = run_dir;
  options.resume = !args.resume.empty();
  options.quiet = args.quiet;
  const int code = run_scene(scene, options, log);
  if (!args.quiet) std::cerr << "rheo: outputs in " << run_dir.string() << "\n";
  return code;
}

int command_check(const std::string& scene_file, const std::vector<std::string>& sets,
                  const std::vector<std::string>& plugin_path, bool print_resolved) {
  bool plugins_ok = true;
  PluginRegistry registry = load_plugins(plugin_path, plugins_ok);
  if (!plugins_ok) return kExitError;
  ResolvedScene scene = load_scene(scene_file, sets, registry);
  if (print_resolved)
    std::cout << scene.resolved_toml;
  else
    std::cout << scene_file << ": ok (" << scene_summary(scene) << ")\n";
  return kExitOk;
}

int command_plugins(const std::vector<std::string>& plugin_path, bool json) {
  bool plugins_ok = true;
  PluginRegistry registry = load_plugins(plugin_path, plugins_ok);
  std::cout << (json ? plugins_json(registry) : plugins_text(registry));
  return plugins_ok ? kExitOk : kExitError;
}

struct BenchArgs {
  std::string plugin;
  std::string cells = "128,128,128";
  int steps = 100;
  int threads = 0;
  std::vector<std::string> sets;
  std::vector<std::string> plugin_path;
  bool json = false;
  bool force_field = false;
  bool fields_every_step = false;
};

int command_bench_fluid(const BenchArgs& args) {
  bool plugins_ok = true;
  PluginRegistry registry = load_plugins(args.plugin_path, plugins_ok);
  if (!plugins_ok) return kExitError;
  std::array<int, 3> cells{};
  {
    std::stringstream list(args.cells);
    std::string item;
    std::size_t n = 0;
    bool ok = true;
    while (std::getline(list, item, ',')) {
      try {
        std::size_t used = 0;
        const long v = std::stol(item, &used);
        ok = ok && used == item.size() && v >= 1 && v <= 100000 && n < 3;
        if (n < 3) cells[n] = static_cast<int>(v);
      } catch (const std::exception&) {
        ok = false;
      }
      ++n;
    }
    if (!ok || n != 3) {
      std::cerr << "error: --cells " << args.cells << ": expected three positive integers X,Y,Z (e.g. 128,128,128)\n";
      return kExitError;
    }
  }
  // The fluid's configuration is validated exactly as a scene's [fluid] section would be.
  std::string text = "[fluid]\nplugin = \"" + args.plugin + "\"\n";
  if (auto reason = invalid_plugin_name(args.plugin)) {
    std::cerr << "error: --plugin " << args.plugin << ": " << *reason << "\n";
    return kExitError;
  }
  const PluginInfo* plugin = registry.find(args.plugin);
  if (!plugin || plugin->kind() != Kind::Fluid) {
    const auto names = registry.names_of_kind(Kind::Fluid);
    std::string message = "--plugin: error: ";
    message += plugin ? "'" + args.plugin + "' is a " + to_string(plugin->kind()) + " plugin, not a fluid plugin"
                      : "unknown fluid plugin '" + args.plugin + "'";
    if (auto near = nearest_match(args.plugin, names); !plugin && !near.empty()) message += "; did you mean '" + near + "'?";
    message += names.empty() ? " (no fluid plugins were found on the plugin path)" : " fluid plugins found: " + join_names(names);
    std::cerr << message << "\n";
    return kExitError;
  }
  std::vector<std::string> sets;
  for (const auto& s : args.sets) sets.push_back(s.starts_with("fluid.") ? s : "fluid." + s);
  if (plugin->schema.find("cells"))
    sets.push_back("fluid.cells=[" + args.cells + "]");
  ResolvedScene scene = load_scene_text(text, "--plugin", sets, registry);
  if (&bench_fluid == nullptr) {
    std::cerr << "error: this rheo was built without the runner (host/src/runner/ does not provide bench_fluid), "
                 "so it cannot benchmark\n";
    return kExitError;
  }
  FluidBenchOptions options;
  options.plugin = scene.find("fluid")->plugin;
  options.config = scene.find("fluid")->config;
  options.cells = cells;
  options.steps = args.steps;
  options.threads = args.threads;
  options.json = args.json;
  options.force_field = args.force_field;
  options.fields_every_step = args.fields_every_step;
  StderrLogger log(false);
  return bench_fluid(options, log);
}

void add_plugin_path_option(CLI::App* app, std::vector<std::string>& dirs) {
  app->add_option("--plugin-path", dirs,
                  "directory to search for plugin libraries before RHEO_PLUGIN_PATH and the build/install folders "
                  "(repeatable)")
      ->allow_extra_args(false)
      ->type_name("DIR");
}

void add_set_option(CLI::App* app, std::vector<std::string>& sets, const std::string& form) {
  app->add_option("--set", sets, "override one scene value: " + form + " (repeatable; value in TOML syntax)")
      ->allow_extra_args(false)
      ->type_name(form);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rheo: fish-like robots in moving water (lattice Boltzmann + immersed boundary + RL), run from "
               "TOML scenes with runtime-loaded plugins"};
  app.set_version_flag("--version", std::string("rheo ") + RHEO_VERSION + " (plugin API " +
                                        std::to_string(kApiVersion) + ", build tag " + kBuildTag + ")");
  app.require_subcommand(1);

  RunArgs run;
  auto* run_cmd = app.add_subcommand("run", "validate a scene, create its run directory and run it");
  run_cmd->add_option("scene", run.scene, "scene file (TOML)")->type_name("SCENE");
  run_cmd->add_option("--out", run.out, "run directory (default: runs/<scene name>-<UTC time>)")->type_name("DIR");
  add_set_option(run_cmd, run.sets, "section.key=value");
  add_plugin_path_option(run_cmd, run.plugin_path);
  run_cmd->add_flag("--quiet", run.quiet, "no progress output");
  run_cmd->add_flag("--force", run.force, "write into an existing non-empty run directory");
  run_cmd->add_option("--resume", run.resume, "continue the run in DIR from its last checkpoint (uses DIR/resolved.toml)")
      ->type_name("DIR");

  std::string check_scene;
  std::vector<std::string> check_sets, check_path;
  bool check_print = false;
  auto* check_cmd = app.add_subcommand("check", "validate a scene: exit 0 when valid, 1 (with every error) when not");
  check_cmd->add_option("scene", check_scene, "scene file (TOML)")->required()->type_name("SCENE");
  add_set_option(check_cmd, check_sets, "section.key=value");
  add_plugin_path_option(check_cmd, check_path);
  check_cmd->add_flag("--print-resolved", check_print, "print the resolved scene (every default filled in)");

  std::vector<std::string> plugins_path;
  bool plugins_as_json = false;
  auto* plugins_cmd = app.add_subcommand("plugins", "list every plugin on the plugin path with its parameters");
  plugins_cmd->add_flag("--json", plugins_as_json, "print JSON instead of text");
  add_plugin_path_option(plugins_cmd, plugins_path);

  BenchArgs bench;
  auto* bench_cmd = app.add_subcommand("bench", "benchmarks");
  bench_cmd->require_subcommand(1);
  auto* bench_fluid_cmd = bench_cmd->add_subcommand("fluid", "time a fluid solver: MLUPS and fraction of the memory roofline");
  bench_fluid_cmd->add_option("--plugin", bench.plugin, "fluid plugin name")->required()->type_name("NAME");
  bench_fluid_cmd->add_option("--cells", bench.cells, "grid size X,Y,Z")->capture_default_str()->type_name("X,Y,Z");
  bench_fluid_cmd->add_option("--steps", bench.steps, "time steps to time")->capture_default_str()->check(CLI::Range(1, 100000000));
  add_set_option(bench_fluid_cmd, bench.sets, "key=value");
  add_plugin_path_option(bench_fluid_cmd, bench.plugin_path);
  bench_fluid_cmd->add_option("--threads", bench.threads, "OpenMP threads for CPU backends (0: all cores)")
      ->capture_default_str()->check(CLI::Range(0, 4096));
  bench_fluid_cmd->add_flag("--json", bench.json, "also print one JSON object as the last line");
  bench_fluid_cmd->add_flag("--force-field", bench.force_field, "the step reads a force field, as in a coupled run");
  bench_fluid_cmd->add_flag("--fields-every-step", bench.fields_every_step,
                            "write density and velocity every step, as a coupler needs them");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  try {
    if (*run_cmd) return command_run(run);
    if (*check_cmd) return command_check(check_scene, check_sets, check_path, check_print);
    if (*plugins_cmd) return command_plugins(plugins_path, plugins_as_json);
    if (*bench_fluid_cmd) return command_bench_fluid(bench);
  } catch (const SceneError& e) {
    return report(e);
  } catch (const ConfigError& e) {
    std::cerr << e.what() << "\n";
    return kExitError;
  } catch (const std::exception& e) {
    std::cerr << error_line(e.what()) << "\n";
    return kExitError;
  }
  return kExitError;
}
