// The versioned plugin ABI: what a plugin library exports and what the host checks at load.
//
// Every plugin library has exactly one entry point, `rheo_register_v<API>`, exported with
// BOOST_DLL_ALIAS, plus two C functions the host can always read, even from a library built
// against another API version, so that a mismatch is reported as "expected X, found Y":
//   int         rheo_api_version();
//   const char* rheo_build_tag();
//
// In a plugin's single registration source file:
//
//   #include <rheo/plugin.hpp>
//   static void register_plugins(rheo::Registry& r) { r.add(...); }
//   RHEO_PLUGIN_LIBRARY(register_plugins)
#pragma once

// Any standard header defines _GLIBCXX_USE_CXX11_ABI, which the build tag below reads; without
// one included first the tag would say "other-stdlib" whatever the library is.
#include <cstddef>

// Bumped whenever a plugin interface's layout changes (a virtual added to a base class moves the
// vtable: a plugin built against older headers would be called through the wrong slot).
// 2: Body gained the implicit coupling (implicit_coupling, solve_coupled_step) and the skinning
//    rig for couplers that move markers themselves (skinning_rig, link_frames,
//    solve_coupled_step_reduced).
// 3: ParamSpec gained `length` (a list's exact number of elements, checked by the host).
#define RHEO_API_VERSION_DEFAULT 3
#ifndef RHEO_API_VERSION
#define RHEO_API_VERSION RHEO_API_VERSION_DEFAULT
#endif

#define RHEO_STRINGIFY_(x) #x
#define RHEO_STRINGIFY(x) RHEO_STRINGIFY_(x)

// Symbols the host must see (entry points, exception and interface type info) are exported
// explicitly; plugins build with hidden visibility otherwise.
#define RHEO_EXPORT __attribute__((visibility("default")))

#if defined(__clang__)
#define RHEO_COMPILER_TAG "clang-" RHEO_STRINGIFY(__clang_major__)
#elif defined(__GNUC__)
#define RHEO_COMPILER_TAG "gcc-" RHEO_STRINGIFY(__GNUC__)
#else
#define RHEO_COMPILER_TAG "unknown-compiler"
#endif

#if defined(_GLIBCXX_USE_CXX11_ABI) && _GLIBCXX_USE_CXX11_ABI
#define RHEO_STDLIB_TAG "libstdcxx-cxx11abi"
#elif defined(_GLIBCXX_USE_CXX11_ABI)
#define RHEO_STDLIB_TAG "libstdcxx-oldabi"
#else
#define RHEO_STDLIB_TAG "other-stdlib"
#endif

// Build tag: API version, compiler family and major version, C++ library ABI, scalar precision
// of the interfaces. Two libraries with different tags cannot safely exchange std:: types.
#define RHEO_BUILD_TAG                                                                         \
  "rheo-api-" RHEO_STRINGIFY(RHEO_API_VERSION) ";" RHEO_COMPILER_TAG ";" RHEO_STDLIB_TAG \
                                               ";fields-float32"

#define RHEO_ENTRY_NAME_(v) rheo_register_v##v
#define RHEO_ENTRY_NAME(v) RHEO_ENTRY_NAME_(v)
#define RHEO_ENTRY_SYMBOL RHEO_STRINGIFY(RHEO_ENTRY_NAME(RHEO_API_VERSION))

namespace rheo {

inline constexpr int kApiVersion = RHEO_API_VERSION;
inline constexpr const char* kBuildTag = RHEO_BUILD_TAG;
inline constexpr const char* kEntrySymbol = RHEO_ENTRY_SYMBOL;

}  // namespace rheo
