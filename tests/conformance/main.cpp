// rheo-conformance: the conformance suites for every plugin kind, parameterised by plugin name.
//   rheo-conformance [--plugin NAME]... [--plugin-path DIR]... [gtest options]
// Without --plugin every plugin found on the plugin path is tested.
#include "conformance.hpp"

#include <iostream>

using namespace rheo;

int main(int argc, char** argv) {
  std::vector<std::string> names;
  std::vector<std::filesystem::path> dirs;
  std::vector<char*> rest{argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](const std::string& option) -> std::string {
      if (arg.size() > option.size() && arg.starts_with(option + "=")) return arg.substr(option.size() + 1);
      if (i + 1 >= argc) {
        std::cerr << "rheo-conformance: error: " << option << " needs a value\n";
        std::exit(1);
      }
      return argv[++i];
    };
    if (arg == "--plugin" || arg.starts_with("--plugin=")) {
      names.push_back(value("--plugin"));
    } else if (arg == "--plugin-path" || arg.starts_with("--plugin-path=")) {
      dirs.emplace_back(value("--plugin-path"));
    } else if (arg == "--help" || arg == "-h") {
      std::cout << "Usage: rheo-conformance [--plugin NAME]... [--plugin-path DIR]... [gtest options]\n"
                   "Runs the conformance suite of each named plugin (default: every plugin on the plugin path).\n"
                   "The plugin path is --plugin-path, then RHEO_PLUGIN_PATH, then the build/install folders.\n";
      rest.push_back(argv[i]);
    } else {
      rest.push_back(argv[i]);
    }
  }

  auto& s = conformance::selection();
  try {
    s.registry = host::PluginRegistry::load(host::plugin_search_path(dirs));
  } catch (const std::exception& e) {
    std::cerr << "rheo-conformance: " << e.what() << "\n";
    return 1;
  }
  for (const auto& problem : s.registry.problems()) std::cerr << problem << "\n";
  if (!s.registry.problems().empty()) return 1;
  if (names.empty())
    for (const auto& p : s.registry.plugins()) names.push_back(p.name);
  for (const auto& name : names) {
    const PluginInfo* info = s.registry.find(name);
    if (!info) {
      std::cerr << "rheo-conformance: error: no plugin '" << name << "' on the plugin path:";
      for (const auto& d : s.registry.path()) std::cerr << " " << d.string();
      std::cerr << "\n  plugins found:";
      for (const auto& p : s.registry.plugins()) std::cerr << " " << p.name;
      std::cerr << "\n";
      return 1;
    }
    s.all.push_back(name);
    switch (info->kind()) {
      case Kind::Fluid: s.fluids.push_back(name); break;
      case Kind::Coupler: s.couplers.push_back(name); break;
      case Kind::Body: s.bodies.push_back(name); break;
      case Kind::Task: s.tasks.push_back(name); break;
      case Kind::Agent: s.agents.push_back(name); break;
    }
  }
  if (s.all.empty()) {
    std::cerr << "rheo-conformance: error: no plugins to test (none found on the plugin path)\n";
    return 1;
  }
  int rest_argc = static_cast<int>(rest.size());
  ::testing::InitGoogleTest(&rest_argc, rest.data());
  return RUN_ALL_TESTS();
}
