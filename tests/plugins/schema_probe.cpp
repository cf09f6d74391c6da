// Test fixture for the host's scene validation tests: a task plugin whose schema has one key of
// every type, a required key, ranges and choices. It lives in the test build's own plugin folder
// (never the main plugins/ folder) and refuses construction: the host tests never build it.
#include <rheo/plugin.hpp>

namespace {

rheo::Schema probe_schema() {
  rheo::Schema s;
  s.real("gain", "1/s", 1.0, "a bounded real").range(0.0, 10.0);
  s.integer("count", "1", 3, "an integer with a lower bound").min(1);
  s.string("mode", "fast", "a string with choices").choices({"fast", "slow", "careful"});
  s.boolean("enabled", true, "a boolean");
  s.reals("weights", "1", {0.5, 0.25}, "a list of reals, each in [0, 1]").range(0.0, 1.0);
  s.integers("cells", "1", {4, 4, 4}, "a list of 3 integers, each >= 1").min(1).length(3);
  s.strings("tags", {"a"}, "a list of strings");
  s.real("target", "m", 0.0, "a required real").required();
  return s;
}

void register_fixtures(rheo::Registry& r) {
  r.add<rheo::Task>("schema_probe", "host-test fixture: one key of every type (not constructible)", probe_schema(),
                    [](const rheo::Config&, const rheo::Context&) -> std::unique_ptr<rheo::Task> {
                      throw rheo::Error("schema_probe is a host-test fixture and cannot be constructed");
                    });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_fixtures)
