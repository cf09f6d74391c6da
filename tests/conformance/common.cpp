// Helpers, and the suite every plugin passes whatever its kind: manifest and ABI, a documented
// schema with sane ranges, an unknown key refused, construction from defaults and clean destruction.
#include "conformance.hpp"

#include <rheo/api.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <regex>
#include <set>

namespace fs = std::filesystem;

namespace rheo::conformance {

Selection& selection() {
  static Selection s;
  return s;
}

const PluginInfo& plugin(const std::string& name) {
  const PluginInfo* p = selection().registry.find(name);
  if (!p) throw Error("conformance: no plugin '" + name + "'");
  return *p;
}

std::string section_of(Kind kind) {
  for (const auto& r : host::role_sections())
    if (r.kind == kind) return r.name;
  return "?";
}

std::optional<Config> default_config(const PluginInfo& info, const std::vector<std::string>& overrides,
                                     std::string& why) {
  for (const auto& p : info.schema.params())
    if (p.required()) {
      bool given = false;
      for (const auto& o : overrides) given = given || o.starts_with(p.name + "=");
      if (!given) {
        why = "plugin '" + info.name + "' has the required key '" + p.name +
              "' (no default), so it cannot be constructed from defaults alone";
        return std::nullopt;
      }
    }
  const std::string section = section_of(info.kind());
  std::vector<std::string> sets;
  for (const auto& o : overrides) sets.push_back(section + "." + o);
  const auto scene = host::load_scene_text("[" + section + "]\nplugin = \"" + info.name + "\"\n", "<conformance>",
                                           sets, selection().registry);
  return scene.find(section)->config;
}

std::vector<std::string> small_fluid_overrides(const PluginInfo& info) {
  const ParamSpec* cells = info.schema.find("cells");
  if (cells && cells->type == rheo::ParamType::IntList) return {"cells=[16, 16, 16]"};
  return {};
}

namespace {
class QuietLogger : public Logger {
 public:
  void info(const std::string&) override {}
  void warn(const std::string& message) override { std::cerr << "[plugin warning] " << message << "\n"; }
};
}  // namespace

Context test_context() {
  static QuietLogger logger;
  Context c;
  c.threads = 1;
  c.log = &logger;
  c.quiet = true;
  return c;
}

TempDir::TempDir(const std::string& tag) {
  static int counter = 0;
  path_ = fs::temp_directory_path() /
          ("rheo-conformance-" + tag + "-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}
TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string param_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string s = info.param;
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

namespace {

class AnyPlugin : public ::testing::TestWithParam<std::string> {};

TEST_P(AnyPlugin, ManifestAndAbi) {
  const PluginInfo& p = plugin(GetParam());
  EXPECT_FALSE(host::invalid_plugin_name(p.name).has_value()) << *host::invalid_plugin_name(p.name);
  EXPECT_FALSE(p.summary.empty()) << "every plugin has a one-line summary";
  EXPECT_EQ(p.summary.find('\n'), std::string::npos) << "the summary is one line";
  ASSERT_FALSE(p.library.empty()) << "the loader fills in the library";
  const host::LibraryInfo* lib = selection().registry.library_of(p);
  ASSERT_NE(lib, nullptr);
  EXPECT_EQ(lib->api_version, kApiVersion);
  EXPECT_EQ(lib->build_tag, kBuildTag);
  EXPECT_NE(std::find(lib->plugins.begin(), lib->plugins.end(), p.name), lib->plugins.end());
}

bool value_has_type(const Value& v, ParamType t) {
  switch (t) {
    case rheo::ParamType::Bool: return std::holds_alternative<bool>(v);
    case rheo::ParamType::Int: return std::holds_alternative<std::int64_t>(v);
    case rheo::ParamType::Real: return std::holds_alternative<double>(v) || std::holds_alternative<std::int64_t>(v);
    case rheo::ParamType::String: return std::holds_alternative<std::string>(v);
    case rheo::ParamType::RealList: return std::holds_alternative<std::vector<double>>(v);
    case rheo::ParamType::IntList: return std::holds_alternative<std::vector<std::int64_t>>(v);
    case rheo::ParamType::StringList: return std::holds_alternative<std::vector<std::string>>(v);
  }
  return false;
}

TEST_P(AnyPlugin, EveryParameterDocumentedWithDefaultAndSaneRange) {
  const PluginInfo& p = plugin(GetParam());
  const std::regex key_pattern("[a-z][a-z0-9_]*");
  std::set<std::string> seen;
  for (const auto& s : p.schema.params()) {
    SCOPED_TRACE("parameter '" + s.name + "'");
    EXPECT_TRUE(std::regex_match(s.name, key_pattern)) << "keys are lower_snake_case";
    EXPECT_NE(s.name, "plugin") << "'plugin' is the host's key in every role section";
    EXPECT_TRUE(seen.insert(s.name).second) << "declared twice";
    EXPECT_FALSE(s.doc.empty()) << "every parameter has a one-line doc";
    const bool numeric = s.type == rheo::ParamType::Int || s.type == rheo::ParamType::Real || s.type == rheo::ParamType::RealList ||
                         s.type == rheo::ParamType::IntList;
    if (numeric) { EXPECT_FALSE(s.unit.empty()) << "numbers declare a unit (\"1\" when dimensionless)"; }
    if (!s.choices.empty()) {
      EXPECT_TRUE(s.type == rheo::ParamType::String || s.type == rheo::ParamType::StringList) << "choices are for strings";
    }
    if (s.min) { EXPECT_FALSE(std::isnan(*s.min)); }
    if (s.max) { EXPECT_FALSE(std::isnan(*s.max)); }
    if (s.min && s.max) { EXPECT_LE(*s.min, *s.max) << "empty range"; }
    if (s.required()) continue;  // explicitly required: no default to check
    EXPECT_TRUE(value_has_type(*s.default_value, s.type)) << "the default has the declared type";
  }
  // The defaults pass the validator (ranges and choices), checked through a scene section.
  std::string why;
  try {
    (void)default_config(p, {}, why);
  } catch (const host::SceneError& e) {
    ADD_FAILURE() << "the defaults do not pass the plugin's own schema:\n" << e.what();
  }
}

TEST_P(AnyPlugin, UnknownKeyIsRejected) {
  const PluginInfo& p = plugin(GetParam());
  std::string why;
  try {
    (void)default_config(p, {"rheo_conformance_unknown_key=1"}, why);
    if (!why.empty()) GTEST_SKIP() << why;
    FAIL() << "an unknown key passed validation";
  } catch (const host::SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key 'rheo_conformance_unknown_key'"), std::string::npos) << e.what();
  }
}

// Construction from defaults (small grids for fluids) and destruction. The kind's own suite
// (which runs after this one) then constructs again: a factory must leave no global state
// behind that breaks a second instance.
TEST_P(AnyPlugin, ConstructsFromDefaultsAndDestroysCleanly) {
  const PluginInfo& p = plugin(GetParam());
  std::string why;
  const auto overrides = p.kind() == Kind::Fluid ? small_fluid_overrides(p) : std::vector<std::string>{};
  const auto config = default_config(p, overrides, why);
  if (!config) GTEST_SKIP() << why;
  const Context context = test_context();
  switch (p.kind()) {
    case Kind::Fluid: EXPECT_NE(p.make<FluidSolver>(*config, context), nullptr); break;
    case Kind::Coupler: EXPECT_NE(p.make<Coupler>(*config, context), nullptr); break;
    case Kind::Body: EXPECT_NE(p.make<Body>(*config, context), nullptr); break;
    case Kind::Task: EXPECT_NE(p.make<Task>(*config, context), nullptr); break;
    case Kind::Agent: EXPECT_NE(p.make<Agent>(*config, context), nullptr); break;
  }
}

INSTANTIATE_TEST_SUITE_P(Plugins, AnyPlugin, ::testing::ValuesIn(selection().all), param_name);

}  // namespace
}  // namespace rheo::conformance
