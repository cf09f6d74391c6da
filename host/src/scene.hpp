// A scene after validation: every section checked against its schema, defaults filled in.
// Produced by the scene loader (scene_loader.cpp), consumed by the runner (runner/).
#pragma once

#include <rheo/config.hpp>
#include <rheo/registry.hpp>

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace rheo::host {

// Sections the host itself owns; their keys are declared in host_sections.cpp.
struct HostSection {
  std::string name;  // "scene", "run", "flow", "output"
  std::string doc;
  Schema schema;
};
const std::vector<HostSection>& host_sections();

// Sections that name a plugin with `plugin = "..."`, and the role the plugin must have.
struct RoleSection {
  std::string name;  // "fluid", "coupler", "body", "task", "agent"
  Kind kind;
};
const std::vector<RoleSection>& role_sections();

struct Section {
  std::string name;
  const PluginInfo* plugin = nullptr;  // null for host sections
  Config config;                       // validated, defaults filled in (`plugin` key not included)
};

struct ResolvedScene {
  std::filesystem::path file;
  std::map<std::string, Section> sections;  // every host section is present; role sections when written
  std::string resolved_toml;                // the scene with every default filled in

  const Section* find(const std::string& name) const {
    auto it = sections.find(name);
    return it == sections.end() ? nullptr : &it->second;
  }
  const Config& host(const std::string& name) const { return sections.at(name).config; }
};

}  // namespace rheo::host
