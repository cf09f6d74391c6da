// The tasks library's single entry point: registers every task plugin.
#include "rheo_tasks/pendulum.hpp"

#include <rheo/plugin.hpp>

#include <memory>

namespace {

void register_tasks(rheo::Registry& r) {
  using rheo::Config;
  using rheo::Context;
  using rheo::Task;
  r.add<Task>("pendulum", "Gymnasium Pendulum-v1 (fluid-free swing-up)", rheo::tasks::Pendulum::schema(),
              [](const Config& c, const Context&) { return std::make_unique<rheo::tasks::Pendulum>(c); });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_tasks)
