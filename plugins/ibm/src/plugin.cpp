// Entry point of librheo_ibm.so.
#include "rheo_ibm/ibm.hpp"

#include <rheo/plugin.hpp>

RHEO_PLUGIN_LIBRARY(rheo::ibm::register_ibm_plugins)
