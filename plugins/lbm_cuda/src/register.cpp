// The lbm_cuda plugin library's single entry point.
#include "registration.hpp"

#include <rheo/plugin.hpp>

namespace {
void register_lbm_cuda(rheo::Registry& registry) { rheo::lbm_cuda::register_plugins(registry); }
}  // namespace

RHEO_PLUGIN_LIBRARY(register_lbm_cuda)
