#include "plugin_listing.hpp"

#include "scene_loader.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>

namespace rheo::host {

namespace {

using Json = nlohmann::ordered_json;

Json to_json(const Value& value) {
  return std::visit([](const auto& v) { return Json(v); }, value);
}

// JSON has no infinities: a bound of +-inf is written as null, like no bound.
Json bound(const std::optional<double>& b) {
  if (!b || !std::isfinite(*b)) return nullptr;
  return *b;
}

// "int[]", or "int[3]" for a list of fixed length.
std::string type_of(const ParamSpec& p) {
  std::string type = to_string(p.type);
  if (p.length && type.ends_with("[]")) type.insert(type.size() - 1, std::to_string(p.length));
  return type;
}

std::string range_of(const ParamSpec& p) {
  if (!p.choices.empty()) {
    std::string s;
    for (const auto& c : p.choices) {
      if (!s.empty()) s += "|";
      s += c;
    }
    return s;
  }
  const std::string range = range_text(p);
  return range.empty() ? std::string("-") : range;
}

}  // namespace

std::string plugins_json(const PluginRegistry& registry) {
  Json doc;
  doc["api_version"] = kApiVersion;
  doc["build_tag"] = kBuildTag;
  Json path = Json::array();
  for (const auto& d : registry.path()) path.push_back(d.string());
  doc["plugin_path"] = path;
  Json plugins = Json::array();
  for (const auto& p : registry.plugins()) {
    Json entry;
    entry["name"] = p.name;
    entry["kind"] = to_string(p.kind());
    entry["summary"] = p.summary;
    entry["library"] = p.library;
    const LibraryInfo* lib = registry.library_of(p);
    entry["api_version"] = lib ? lib->api_version : kApiVersion;
    entry["build_tag"] = lib ? lib->build_tag : std::string(kBuildTag);
    Json params = Json::array();
    for (const auto& s : p.schema.params()) {
      Json param;
      param["name"] = s.name;
      param["type"] = to_string(s.type);
      param["length"] = s.length ? Json(s.length) : Json(nullptr);
      param["unit"] = s.unit;
      param["required"] = s.required();
      param["default"] = s.default_value ? to_json(*s.default_value) : Json(nullptr);
      param["min"] = bound(s.min);
      param["max"] = bound(s.max);
      param["choices"] = s.choices;
      param["doc"] = s.doc;
      params.push_back(param);
    }
    entry["parameters"] = params;
    plugins.push_back(entry);
  }
  doc["plugins"] = plugins;
  Json problems = Json::array();
  for (const auto& problem : registry.problems()) problems.push_back(problem);
  doc["problems"] = problems;
  // Invalid UTF-8 in a doc string must not abort the listing: replace it.
  return doc.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

std::string plugins_text(const PluginRegistry& registry) {
  std::ostringstream out;
  out << "Plugin path:";
  if (registry.path().empty()) out << " (empty)";
  for (const auto& d : registry.path()) out << "\n  " << d.string();
  out << "\n";
  if (registry.plugins().empty()) out << "\nNo plugins found.\n";
  for (const auto& p : registry.plugins()) {
    const LibraryInfo* lib = registry.library_of(p);
    out << "\n" << p.name << " (" << to_string(p.kind()) << "): " << p.summary << "\n"
        << "  library: " << p.library << "\n"
        << "  API version: " << (lib ? lib->api_version : kApiVersion) << ", build tag: "
        << (lib ? lib->build_tag : std::string(kBuildTag)) << "\n";
    if (p.schema.params().empty()) {
      out << "  parameters: none\n";
      continue;
    }
    out << "  parameters:\n";
    for (const auto& s : p.schema.params()) {
      out << "    " << s.name << " : " << type_of(s);
      if (!s.unit.empty()) out << " [" << s.unit << "]";
      out << " = " << (s.default_value ? format_value(*s.default_value) : std::string("(required)"));
      out << "  range " << range_of(s) << "\n      " << s.doc << "\n";
    }
  }
  return out.str();
}

}  // namespace rheo::host
