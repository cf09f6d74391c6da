// Everything a plugin library needs. Use RHEO_PLUGIN_LIBRARY once per library.
#pragma once

#include <rheo/api.hpp>
#include <rheo/registry.hpp>

#include <boost/dll/alias.hpp>

// Exports the library's entry point (rheo_register_v<API>, via BOOST_DLL_ALIAS) and the two
// handshake functions. `fn` is a `void(rheo::Registry&)` at namespace scope; tests may call it
// directly. The handshake functions are weak so that tests linking several plugins statically
// still link.
#define RHEO_PLUGIN_LIBRARY(fn)                                                              \
  extern "C" RHEO_EXPORT __attribute__((weak)) int rheo_api_version() { return RHEO_API_VERSION; } \
  extern "C" RHEO_EXPORT __attribute__((weak)) const char* rheo_build_tag() { return RHEO_BUILD_TAG; } \
  BOOST_DLL_ALIAS(fn, RHEO_ENTRY_NAME(RHEO_API_VERSION))
