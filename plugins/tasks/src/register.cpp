// The tasks library's single entry point: registers every task plugin.
#include "rheo_tasks/ats.hpp"
#include "rheo_tasks/pendulum.hpp"
#include "rheo_tasks/pfc.hpp"
#include "rheo_tasks/swim.hpp"

#include <rheo/plugin.hpp>

#include <memory>

namespace {

void register_tasks(rheo::Registry& r) {
  using rheo::Config;
  using rheo::Context;
  using rheo::Task;
  r.add<Task>("pendulum", "Gymnasium Pendulum-v1 (fluid-free swing-up)", rheo::tasks::Pendulum::schema(),
              [](const Config& c, const Context&) { return std::make_unique<rheo::tasks::Pendulum>(c); });
  r.add<Task>("ats", "Approaching Target and Stay: reach a point and hold it (the paper's ATS)",
              rheo::tasks::Ats::schema(),
              [](const Config& c, const Context&) { return std::make_unique<rheo::tasks::Ats>(c); });
  r.add<Task>("pfc", "path following (circle or polyline) with the ATS observation toward a look-ahead point",
              rheo::tasks::Pfc::schema(),
              [](const Config& c, const Context&) { return std::make_unique<rheo::tasks::Pfc>(c); });
  r.add<Task>("swim", "prescribed carangiform swimming (no actions): speed, tail-beat frequency, Strouhal number",
              rheo::tasks::Swim::schema(),
              [](const Config& c, const Context&) { return std::make_unique<rheo::tasks::Swim>(c); });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_tasks)
