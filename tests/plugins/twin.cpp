// Test fixture: built twice (librheo_twin_a.so, librheo_twin_b.so), both registering the plugin
// name "twin", so the host must report the duplicate naming both files.
#include <rheo/plugin.hpp>

namespace {
void register_twin(rheo::Registry& r) {
  r.add<rheo::Task>("twin", "host-test fixture: a name registered by two libraries", rheo::Schema{},
                    [](const rheo::Config&, const rheo::Context&) -> std::unique_ptr<rheo::Task> {
                      throw rheo::Error("twin is a host-test fixture and cannot be constructed");
                    });
}
}  // namespace

RHEO_PLUGIN_LIBRARY(register_twin)
