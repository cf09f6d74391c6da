// Role interface: fluid-body coupling (ibm).
#pragma once

#include <rheo/body.hpp>
#include <rheo/fluid.hpp>
#include <rheo/plugin_base.hpp>

#include <cstdint>
#include <map>
#include <span>
#include <string>

namespace rheo {

class RHEO_EXPORT Coupler : public Plugin {
 public:
  static constexpr Kind kind = Kind::Coupler;

  // Called once, after construction, with the solver and the bodies it couples. The coupler
  // keeps the references; they outlive it. It runs where the fluid's fields live.
  virtual void attach(FluidSolver& fluid, std::span<Body* const> bodies) = 0;

  virtual void reset(std::uint64_t seed) = 0;

  // One coupling exchange, before fluid.step(): markers (already updated) -> interpolate fluid
  // velocity -> marker forces -> spread into fluid.force() -> per-link wrenches, equal and
  // opposite, handed to each body with apply_wrenches().
  virtual void exchange() = 0;

  // Diagnostics of the last exchange for logs and tests (e.g. "force_x" in N on body 0).
  virtual std::map<std::string, double> diagnostics() const = 0;
};

}  // namespace rheo
