// Shared state and helpers of the conformance suites (rheo-conformance).
#pragma once

#include "plugin_loader.hpp"
#include "scene_loader.hpp"

#include <rheo/registry.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rheo::conformance {

// Filled by main() before InitGoogleTest, which is when the parameter generators run.
struct Selection {
  host::PluginRegistry registry;
  std::vector<std::string> all, fluids, couplers, bodies, tasks, agents;
};
Selection& selection();

const PluginInfo& plugin(const std::string& name);

// Section name a plugin of `kind` goes in ("fluid", "task", ...).
std::string section_of(Kind kind);

// The plugin's configuration from its defaults plus `overrides` ("key=value", TOML values),
// validated by the host's scene validator exactly as a scene section would be. Empty (with
// `why` set) when the plugin has required keys, which conformance cannot invent.
std::optional<Config> default_config(const PluginInfo& info, const std::vector<std::string>& overrides,
                                     std::string& why);

// A fluid's small settings: `cells` overridden to 16^3 when the schema has that key.
std::vector<std::string> small_fluid_overrides(const PluginInfo& info);

Context test_context();

// A scratch directory, removed at destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& tag);
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// "lbm_cpu" -> "lbm_cpu"; other characters become '_' (gtest parameter names).
std::string param_name(const ::testing::TestParamInfo<std::string>& info);

}  // namespace rheo::conformance

namespace rheo::conformance {

// Default physics for suites that need partners (tasks with a body, couplers): the body plugin
// `fish_body` (else the first body found), the fluid `lbm_cpu` (else the first fluid) and the
// coupler `ibm` (else the first coupler), each from its defaults. `fit_fluid`: the fluid's cells
// reduced to a box around the body's markers (16 cells of margin) to keep the suite fast.
struct PhysicsKit {
  std::unique_ptr<Body> body;
  std::unique_ptr<FluidSolver> fluid;
  std::unique_ptr<Coupler> coupler;
  std::string description;  // "fish_body + lbm_cpu + ibm"
};
std::optional<PhysicsKit> make_kit(bool with_fluid, const std::string& coupler_name, bool fit_fluid,
                                   std::string& why);

}  // namespace rheo::conformance
