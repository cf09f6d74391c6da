#include "conformance.hpp"

#include <algorithm>
#include <cmath>

namespace rheo::conformance {

namespace {

const PluginInfo* pick(Kind kind, const std::string& preferred) {
  const auto& registry = selection().registry;
  if (const PluginInfo* p = registry.find(preferred); p && p->kind() == kind) return p;
  const auto all = registry.of_kind(kind);
  return all.empty() ? nullptr : all.front();
}

template <class T>
T default_of(const PluginInfo& p, const std::string& key, T fallback) {
  const ParamSpec* s = p.schema.find(key);
  if (!s || !s->default_value) return fallback;
  if (auto* v = std::get_if<T>(&*s->default_value)) return *v;
  return fallback;
}

// cells=[...] that hold the body's markers with 16 cells to spare on every side, never more than
// the defaults; nothing when the fluid does not declare cells and dx.
std::vector<std::string> fitted_cells(const PluginInfo& fluid, Body& body) {
  const ParamSpec* cells = fluid.schema.find("cells");
  if (!cells || cells->type != ParamType::IntList || !fluid.schema.find("dx")) return {};
  const double dx = default_of<double>(fluid, "dx", 0);
  const auto defaults = default_of<std::vector<std::int64_t>>(fluid, "cells", {});
  const auto centre = default_of<std::vector<double>>(fluid, "domain_center", {0, 0, 0});
  if (dx <= 0 || defaults.size() != 3 || centre.size() != 3) return {};
  body.update_markers();
  const MarkerView m = body.markers();
  double extent[3] = {0, 0, 0};
  for (std::size_t i = 0; i < m.count; ++i) {
    extent[0] = std::max(extent[0], std::abs(m.x[i] - centre[0]));
    extent[1] = std::max(extent[1], std::abs(m.y[i] - centre[1]));
    extent[2] = std::max(extent[2], std::abs(m.z[i] - centre[2]));
  }
  std::string text = "cells=[";
  for (int d = 0; d < 3; ++d) {
    auto n = static_cast<std::int64_t>(std::ceil(2 * extent[d] / dx)) + 32;
    n = std::min<std::int64_t>(defaults[std::size_t(d)], (n + 3) / 4 * 4);
    if (d) text += ", ";
    text += std::to_string(n);
  }
  return {text + "]"};
}

}  // namespace

std::optional<PhysicsKit> make_kit(bool with_fluid, const std::string& coupler_name, bool fit_fluid,
                                   std::string& why) {
  PhysicsKit kit;
  const PluginInfo* body = pick(Kind::Body, "fish_body");
  if (!body) {
    why = "no body plugin on the plugin path to test with";
    return std::nullopt;
  }
  auto body_config = default_config(*body, {}, why);
  if (!body_config) return std::nullopt;
  kit.body = body->make<Body>(*body_config, test_context());
  kit.body->reset(1);
  kit.description = body->name;
  if (!with_fluid) return kit;
  const PluginInfo* fluid = pick(Kind::Fluid, "lbm_cpu");
  const PluginInfo* coupler = pick(Kind::Coupler, coupler_name.empty() ? "ibm" : coupler_name);
  if (!fluid || !coupler) {
    why = std::string("no ") + (fluid ? "coupler" : "fluid") + " plugin on the plugin path to test with";
    return std::nullopt;
  }
  auto fluid_config = default_config(*fluid, fit_fluid ? fitted_cells(*fluid, *kit.body) : std::vector<std::string>{}, why);
  auto coupler_config = default_config(*coupler, {}, why);
  if (!fluid_config || !coupler_config) return std::nullopt;
  kit.fluid = fluid->make<FluidSolver>(*fluid_config, test_context());
  kit.coupler = coupler->make<Coupler>(*coupler_config, test_context());
  kit.description += " + " + fluid->name + " + " + coupler->name;
  return kit;
}

}  // namespace rheo::conformance
