// Test fixture: a plugin library built with RHEO_API_VERSION=999 (see tests/CMakeLists.txt), so
// the host must refuse it with "expected <RHEO_API_VERSION>, found 999".
#include <rheo/plugin.hpp>

namespace {
void register_mismatched(rheo::Registry&) {}
}  // namespace

RHEO_PLUGIN_LIBRARY(register_mismatched)
