// Entry point of librheo_fish_body.so: registers `fish_body` and `rigid_shape`.
#include "rheo_fish/bodies.hpp"

#include <rheo/plugin.hpp>

RHEO_PLUGIN_LIBRARY(rheo::fish::register_fish_body_plugins)
