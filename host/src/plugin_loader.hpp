// Finding and loading plugin libraries on the plugin path, and the host's registry of plugins.
#pragma once

#include <rheo/registry.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace rheo::host {

// One library the loader looked at.
struct LibraryInfo {
  std::filesystem::path file;
  int api_version = 0;
  std::string build_tag;
  std::vector<std::string> plugins;  // names it registered
};

// The plugin path in search order: explicit directories (--plugin-path), then RHEO_PLUGIN_PATH
// (':'-separated), then the build tree's plugins/ folder (only for executables running from the
// build tree) and the install prefix's lib/rheo/plugins (relative to the executable). With
// RHEO_NO_DEFAULT_PLUGIN_PATH=1 only the first two are searched.
// Throws rheo::Error if an explicit directory does not exist.
std::vector<std::filesystem::path> plugin_search_path(const std::vector<std::filesystem::path>& explicit_dirs);

// Every plugin found on a path. Libraries are loaded RTLD_NOW, checked (API version, build tag),
// and stay loaded for the rest of the process: objects made by their factories may live anywhere.
class PluginRegistry {
 public:
  PluginRegistry() = default;

  // Scans each directory's librheo_*.so (sorted by name). A library whose file name was already
  // seen in an earlier directory is shadowed (skipped). Every refused library (not a plugin, API
  // version or build tag mismatch, entry point missing, registration failed) and every plugin
  // name registered twice is recorded in problems(); the other plugins stay usable.
  static PluginRegistry load(const std::vector<std::filesystem::path>& path);

  // Adds plugins registered in-process (tests, fuzzing); `library` is set to `origin`.
  void add_static(const Registry& registry, const std::string& origin);

  const std::vector<PluginInfo>& plugins() const { return plugins_; }
  const std::vector<LibraryInfo>& libraries() const { return libraries_; }
  const std::vector<std::filesystem::path>& path() const { return path_; }
  // One complete line per problem ("FILE: error: ..."); the host treats any as an error.
  const std::vector<std::string>& problems() const { return problems_; }

  const PluginInfo* find(const std::string& name) const;
  const LibraryInfo* library_of(const PluginInfo& plugin) const;
  std::vector<const PluginInfo*> of_kind(Kind kind) const;
  std::vector<std::string> names_of_kind(Kind kind) const;

 private:
  std::vector<std::filesystem::path> path_;
  std::vector<LibraryInfo> libraries_;
  std::vector<PluginInfo> plugins_;
  std::vector<std::string> problems_;

  void add_plugins(std::vector<PluginInfo> found, const std::string& origin);
};

// A plugin name as scenes may write it: no path separators, no file extension, not empty.
// Returns the reason it is not, or nothing when it is fine.
std::optional<std::string> invalid_plugin_name(const std::string& name);

}  // namespace rheo::host
