// libFuzzer target: the scene parser + validator (host/src/scene_loader.cpp) on arbitrary bytes.
// The first line of the input is also tried as a --set override. Properties checked beyond "no
// crash, no leak, no undefined behaviour": a rejected scene always has at least one located
// diagnostic, and an accepted scene's resolved_toml is itself accepted with the same text.
// The plugin schemas are the real ones, read from `rheo plugins --json` (RHEO_FUZZ_SCHEMAS), so
// seed scenes reach deep into key validation; factories are never called.
#include "plugin_loader.hpp"
#include "scene_loader.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

using namespace rheo;
using namespace rheo::host;

namespace {

PluginRegistry* plugins = nullptr;

std::optional<Value> value_from_json(const nlohmann::json& j, ParamType type) {
  if (j.is_null()) return std::nullopt;
  switch (type) {
    case ParamType::Bool: return Value{j.get<bool>()};
    case ParamType::Int: return Value{j.get<std::int64_t>()};
    case ParamType::Real: return Value{j.get<double>()};
    case ParamType::String: return Value{j.get<std::string>()};
    case ParamType::RealList: return Value{j.get<std::vector<double>>()};
    case ParamType::IntList: return Value{j.get<std::vector<std::int64_t>>()};
    case ParamType::StringList: return Value{j.get<std::vector<std::string>>()};
  }
  return std::nullopt;
}

template <class Role>
void add_schema_only(Registry& r, const std::string& name, Schema schema) {
  r.add<Role>(name, "fuzzing stand-in (schema only)", std::move(schema),
              [](const Config&, const Context&) -> std::unique_ptr<Role> { std::abort(); });
}

void load_schemas(const char* file, Registry& r) {
  std::ifstream in(file);
  const auto doc = nlohmann::json::parse(in);
  const std::map<std::string, ParamType> types = {
      {"bool", ParamType::Bool},         {"int", ParamType::Int},         {"real", ParamType::Real},
      {"string", ParamType::String},     {"real[]", ParamType::RealList}, {"int[]", ParamType::IntList},
      {"string[]", ParamType::StringList}};
  for (const auto& p : doc.at("plugins")) {
    Schema s;
    for (const auto& q : p.at("parameters")) {
      ParamSpec spec;
      spec.name = q.at("name").get<std::string>();
      spec.type = types.at(q.at("type").get<std::string>());
      spec.unit = q.at("unit").get<std::string>();
      spec.default_value = value_from_json(q.at("default"), spec.type);
      if (!q.at("min").is_null()) spec.min = q.at("min").get<double>();
      if (!q.at("max").is_null()) spec.max = q.at("max").get<double>();
      if (!q.at("length").is_null()) spec.length = q.at("length").get<std::size_t>();
      spec.choices = q.at("choices").get<std::vector<std::string>>();
      spec.doc = q.at("doc").get<std::string>();
      s.add(std::move(spec));
    }
    const std::string kind = p.at("kind").get<std::string>(), name = p.at("name").get<std::string>();
    if (kind == "fluid") add_schema_only<FluidSolver>(r, name, std::move(s));
    if (kind == "coupler") add_schema_only<Coupler>(r, name, std::move(s));
    if (kind == "body") add_schema_only<Body>(r, name, std::move(s));
    if (kind == "task") add_schema_only<Task>(r, name, std::move(s));
    if (kind == "agent") add_schema_only<Agent>(r, name, std::move(s));
  }
}

// Always present, whatever is built: one plugin with a key of every type and a required key.
void add_probe(Registry& r) {
  Schema s;
  s.real("gain", "1/s", 1.0, "bounded real").range(0.0, 10.0);
  s.integer("count", "1", 3, "integer").min(1);
  s.string("mode", "fast", "choices").choices({"fast", "slow"});
  s.boolean("enabled", true, "boolean");
  s.reals("weights", "1", {0.5}, "real list").range(0.0, 1.0);
  s.integers("cells", "1", {4, 4, 4}, "int list").min(1);
  s.strings("tags", {}, "string list");
  s.real("target", "m", 0.0, "required").required();
  add_schema_only<Task>(r, "probe", std::move(s));
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  Registry r;
  add_probe(r);
  if (const char* file = std::getenv("RHEO_FUZZ_SCHEMAS")) {
    try {
      load_schemas(file, r);
    } catch (const std::exception& e) {
      std::cerr << "fuzz_scene: cannot read plugin schemas from " << file << ": " << e.what() << "\n";
      std::exit(1);
    }
  }
  plugins = new PluginRegistry();
  plugins->add_static(r, "<fuzz>");
  std::cerr << "fuzz_scene: " << plugins->plugins().size() << " plugin schemas\n";
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> overrides;
  if (const auto newline = text.find('\n'); newline != std::string::npos && text.starts_with("#set "))
    overrides.push_back(text.substr(5, newline - 5));
  try {
    const ResolvedScene scene = load_scene_text(text, "fuzz.toml", overrides, *plugins);
    // An accepted scene's resolved form is accepted again and resolves to the same text (bar
    // the "(default)" notes, absent the second time, and the source line).
    const ResolvedScene again = load_scene_text(scene.resolved_toml, "resolved.toml", {}, *plugins);
    const ResolvedScene third = load_scene_text(again.resolved_toml, "resolved.toml", {}, *plugins);
    if (third.resolved_toml != again.resolved_toml) __builtin_trap();
  } catch (const SceneError& e) {
    if (e.diagnostics().empty() || std::string(e.what()).find(": error: ") == std::string::npos) __builtin_trap();
  }
  return 0;
}
