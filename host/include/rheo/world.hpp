// What a task sees of the simulated world. The host's environment implements it.
#pragma once

#include <rheo/body.hpp>
#include <rheo/fluid.hpp>

namespace rheo {

class RHEO_EXPORT World {
 public:
  virtual ~World() = default;
  virtual Body* body() = 0;          // nullptr in a scene without a body
  virtual FluidSolver* fluid() = 0;  // nullptr in a scene without a fluid
  virtual Flow flow() const = 0;     // this episode's background flow (the oracle's mu)
  virtual double time() const = 0;   // s since the episode's reset
  virtual double control_dt() const = 0;     // s per control step
  virtual double simulation_dt() const = 0;  // s per simulation step (control_dt for fluid-free scenes)
};

}  // namespace rheo
