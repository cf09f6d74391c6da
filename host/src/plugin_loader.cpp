#include "plugin_loader.hpp"

#include <rheo/api.hpp>
#include <rheo/errors.hpp>

#include <boost/dll/import.hpp>
#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>

#include <algorithm>
#include <cstdlib>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace rheo::host {

namespace {

// Libraries are never unloaded: factories, vtables and type info of live objects point into
// them. Deliberately leaked so no static destructor closes them at exit either.
std::vector<boost::dll::shared_library>& loaded_libraries() {
  static auto* libraries = new std::vector<boost::dll::shared_library>();
  return *libraries;
}

bool is_plugin_file_name(const std::string& name) {
  const std::string prefix = "librheo_", suffix = ".so";
  return name.size() > prefix.size() + suffix.size() && name.starts_with(prefix) &&
         name.ends_with(suffix);
}

// True when `child` lies inside `parent` (both made canonical where they exist).
bool is_inside(const fs::path& child, const fs::path& parent) {
  std::error_code ec;
  const fs::path c = fs::weakly_canonical(child, ec);
  const fs::path p = fs::weakly_canonical(parent, ec);
  auto [pe, ce] = std::mismatch(p.begin(), p.end(), c.begin(), c.end());
  return pe == p.end();
}

}  // namespace

std::vector<fs::path> plugin_search_path(const std::vector<fs::path>& explicit_dirs) {
  std::vector<fs::path> path;
  for (const auto& dir : explicit_dirs) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
      throw Error("error: --plugin-path '" + dir.string() + "' is not a directory");
    path.push_back(dir);
  }
  if (const char* env = std::getenv("RHEO_PLUGIN_PATH")) {
    std::stringstream list(env);
    std::string entry;
    while (std::getline(list, entry, ':'))
      if (!entry.empty()) path.emplace_back(entry);
  }
  // Hermetic runs (tests, CI of a single plugin): only the explicit directories and the variable.
  if (const char* only = std::getenv("RHEO_NO_DEFAULT_PLUGIN_PATH"); only && std::string(only) == "1") return path;
  std::error_code ec;
  const fs::path exe = boost::dll::program_location(ec);
#ifdef RHEO_BUILD_DIR
  // The build tree's plugins only serve executables of that build tree; an installed rheo
  // must not pick up a build folder that happens to still exist.
  if (!ec && is_inside(exe, RHEO_BUILD_DIR)) path.emplace_back(RHEO_BUILD_PLUGIN_DIR);
#endif
#ifdef RHEO_INSTALL_PLUGIN_RELDIR
  // <prefix>/bin/rheo -> <prefix>/lib/rheo/plugins
  if (!ec) path.push_back(exe.parent_path().parent_path() / RHEO_INSTALL_PLUGIN_RELDIR);
#endif
  return path;
}

std::optional<std::string> invalid_plugin_name(const std::string& name) {
  if (name.empty()) return "a plugin name cannot be empty";
  if (name.find('/') != std::string::npos || name.find('\\') != std::string::npos)
    return "plugin names are names, not paths: '" + name +
           "' contains a path separator (plugins are found by name on the plugin path)";
  if (name.ends_with(".so") || name == "." || name == "..")
    return "plugin names are names, not files: write the name the plugin registers (see `rheo plugins`)";
  return std::nullopt;
}

void PluginRegistry::add_plugins(std::vector<PluginInfo> found, const std::string& origin) {
  for (auto& info : found) {
    info.library = origin;
    if (const PluginInfo* other = find(info.name)) {
      problems_.push_back(origin + ": error: plugin '" + info.name + "' is registered by both " +
                          other->library + " and " + origin + "; rename one or remove a library from the plugin path");
      continue;
    }
    plugins_.push_back(std::move(info));
  }
}

void PluginRegistry::add_static(const Registry& registry, const std::string& origin) {
  LibraryInfo lib{origin, kApiVersion, kBuildTag, {}};
  for (const auto& p : registry.plugins()) lib.plugins.push_back(p.name);
  libraries_.push_back(std::move(lib));
  add_plugins(registry.plugins(), origin);
}

PluginRegistry PluginRegistry::load(const std::vector<fs::path>& path) {
  PluginRegistry registry;
  registry.path_ = path;
  std::set<std::string> seen_file_names;
  for (const auto& dir : path) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;  // optional entries (env, install) may be absent
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(dir, ec))
      if (is_plugin_file_name(entry.path().filename().string()) && entry.is_regular_file(ec))
        files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    for (const auto& file : files) {
      // The same library file name earlier on the path shadows this one (an install next to
      // a build tree, or a user's rebuilt copy in --plugin-path).
      if (!seen_file_names.insert(file.filename().string()).second) continue;
      const std::string where = file.string();
      boost::dll::shared_library lib;
      try {
        lib.load(file, boost::dll::load_mode::rtld_now | boost::dll::load_mode::rtld_local);
      } catch (const std::exception& e) {
        registry.problems_.push_back(where + ": error: cannot load plugin library: " + e.what());
        continue;
      }
      if (!lib.has("rheo_api_version") || !lib.has("rheo_build_tag")) {
        registry.problems_.push_back(where + ": error: not a Rheo plugin library (no rheo_api_version()/rheo_build_tag(); "
                                     "build it with RHEO_PLUGIN_LIBRARY)");
        continue;
      }
      LibraryInfo info;
      info.file = file;
      info.api_version = lib.get<int()>("rheo_api_version")();
      const char* tag = lib.get<const char*()>("rheo_build_tag")();
      info.build_tag = tag ? tag : "";
      if (info.api_version != kApiVersion) {
        registry.problems_.push_back(where + ": error: plugin API version mismatch: expected " +
                                     std::to_string(kApiVersion) + ", found " + std::to_string(info.api_version) +
                                     " (build tag expected '" + kBuildTag + "', found '" + info.build_tag +
                                     "'); rebuild the plugin against this Rheo");
        continue;
      }
      if (info.build_tag != kBuildTag) {
        registry.problems_.push_back(where + ": error: plugin build tag mismatch: expected '" + std::string(kBuildTag) +
                                     "', found '" + info.build_tag +
                                     "' (compiler or C++ library ABI differs); rebuild the plugin with the host's toolchain");
        continue;
      }
      if (!lib.has(kEntrySymbol)) {
        registry.problems_.push_back(where + ": error: plugin library has no entry point '" + kEntrySymbol +
                                     "' (use RHEO_PLUGIN_LIBRARY once in the library)");
        continue;
      }
      Registry found;
      try {
        auto entry = boost::dll::import_alias<RegisterFunction>(lib, kEntrySymbol);
        entry(found);
      } catch (const std::exception& e) {
        registry.problems_.push_back(where + ": error: plugin registration failed: " + e.what());
        continue;
      }
      for (const auto& p : found.plugins()) info.plugins.push_back(p.name);
      registry.libraries_.push_back(info);
      registry.add_plugins(std::move(found.plugins()), where);
      loaded_libraries().push_back(std::move(lib));
    }
  }
  return registry;
}

const PluginInfo* PluginRegistry::find(const std::string& name) const {
  for (const auto& p : plugins_)
    if (p.name == name) return &p;
  return nullptr;
}

const LibraryInfo* PluginRegistry::library_of(const PluginInfo& plugin) const {
  for (const auto& l : libraries_)
    if (l.file.string() == plugin.library) return &l;
  return nullptr;
}

std::vector<const PluginInfo*> PluginRegistry::of_kind(Kind kind) const {
  std::vector<const PluginInfo*> out;
  for (const auto& p : plugins_)
    if (p.kind() == kind) out.push_back(&p);
  return out;
}

std::vector<std::string> PluginRegistry::names_of_kind(Kind kind) const {
  std::vector<std::string> out;
  for (const auto* p : of_kind(kind)) out.push_back(p->name);
  return out;
}

}  // namespace rheo::host
