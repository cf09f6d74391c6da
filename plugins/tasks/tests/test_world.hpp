// A minimal World for task tests: optional body, no fluid, a flow and a clock set by the test.
#pragma once

#include <rheo/world.hpp>

namespace rheo::tasks::testing {

class TestWorld : public World {
 public:
  Body* body_ptr = nullptr;
  Flow flow_value;
  double time_value = 0;
  double control = 0.2;
  double simulation = 0.004;

  Body* body() override { return body_ptr; }
  FluidSolver* fluid() override { return nullptr; }
  Flow flow() const override { return flow_value; }
  double time() const override { return time_value; }
  double control_dt() const override { return control; }
  double simulation_dt() const override { return simulation; }
};

}  // namespace rheo::tasks::testing
