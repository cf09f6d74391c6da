// The registry a plugin library fills from its entry point: {kind, name, schema, factory}.
#pragma once

#include <rheo/agent.hpp>
#include <rheo/body.hpp>
#include <rheo/config.hpp>
#include <rheo/context.hpp>
#include <rheo/coupler.hpp>
#include <rheo/errors.hpp>
#include <rheo/fluid.hpp>
#include <rheo/params.hpp>
#include <rheo/task.hpp>

#include <functional>
#include <memory>
#include <string>
#include <variant>
#include <vector>

namespace rheo {

template <class Role>
using FactoryOf = std::function<std::unique_ptr<Role>(const Config&, const Context&)>;

// Alternative index == static_cast<int>(Kind).
using Factory = std::variant<FactoryOf<FluidSolver>, FactoryOf<Coupler>, FactoryOf<Body>,
                             FactoryOf<Task>, FactoryOf<Agent>>;

struct PluginInfo {
  std::string name;     // unique across the plugin path; what scenes write in `plugin = "..."`
  std::string summary;  // one line
  Schema schema;
  Factory factory;
  std::string library;  // filled in by the host's loader: the file it came from

  Kind kind() const { return static_cast<Kind>(factory.index()); }

  // Typed construction; throws Error if this plugin is not of that role.
  template <class Role>
  std::unique_ptr<Role> make(const Config& config, const Context& context) const {
    auto* f = std::get_if<FactoryOf<Role>>(&factory);
    if (!f)
      throw Error("plugin '" + name + "' is a " + to_string(kind()) + " plugin, not a " +
                  to_string(Role::kind) + " plugin");
    return (*f)(config, context);
  }
};

class Registry {
 public:
  // r.add<FluidSolver>("lbm_cpu", "D3Q19/D3Q27 lattice Boltzmann on the CPU", schema,
  //                    [](const Config& c, const Context& x) { return std::make_unique<LbmCpu>(c, x); });
  template <class Role, class F>
  void add(std::string name, std::string summary, Schema schema, F&& make) {
    plugins_.push_back(PluginInfo{std::move(name), std::move(summary), std::move(schema),
                                  Factory{FactoryOf<Role>(std::forward<F>(make))}, {}});
  }

  const std::vector<PluginInfo>& plugins() const { return plugins_; }
  std::vector<PluginInfo>& plugins() { return plugins_; }
  const PluginInfo* find(const std::string& name) const {
    for (const auto& p : plugins_)
      if (p.name == name) return &p;
    return nullptr;
  }

 private:
  std::vector<PluginInfo> plugins_;
};

using RegisterFunction = void(Registry&);

}  // namespace rheo
