# The scene fuzz target, built with clang (-fsanitize=fuzzer,address,undefined) whatever compiler
# the main build uses: tests/fuzz/CMakeLists.txt builds this project as an ExternalProject.
cmake_minimum_required(VERSION 3.25)
project(rheo_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT RHEO_SOURCE_DIR)
  message(FATAL_ERROR "pass -DRHEO_SOURCE_DIR=<the Rheo checkout>")
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_path(TOMLPP_INCLUDE_DIR toml++/toml.h REQUIRED)

add_executable(rheo-fuzz-scene
  fuzz_scene.cpp
  ${RHEO_SOURCE_DIR}/host/src/scene_loader.cpp
  ${RHEO_SOURCE_DIR}/host/src/host_sections.cpp
  ${RHEO_SOURCE_DIR}/host/src/plugin_loader.cpp)
target_include_directories(rheo-fuzz-scene PRIVATE ${RHEO_SOURCE_DIR}/host/include ${RHEO_SOURCE_DIR}/host/src
  ${TOMLPP_INCLUDE_DIR})
# TOML++ header-only here, so the parser itself is instrumented and fuzzed too.
target_compile_definitions(rheo-fuzz-scene PRIVATE TOML_HEADER_ONLY=1 BOOST_DLL_USE_STD_FS)
target_link_libraries(rheo-fuzz-scene PRIVATE Eigen3::Eigen Boost::headers nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_compile_options(rheo-fuzz-scene PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
target_link_options(rheo-fuzz-scene PRIVATE -fsanitize=fuzzer,address,undefined)
