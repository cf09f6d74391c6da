// Adds the lbm_cuda fluid plugin, with the schema of rheo_lbm_common, so a scene switches between
// lbm_cpu and lbm_cuda by its `plugin =` line alone. Callable directly from tests.
#pragma once

#include <rheo/registry.hpp>

namespace rheo::lbm_cuda {
void register_plugins(Registry& registry);
}
