# plugins/fish_body: the `fish_body` and `rigid_shape` body plugins.
find_package(tinyobjloader REQUIRED)

add_library(rheo_fish_body_core STATIC
  src/articulated.cpp
  src/geometry.cpp
  src/sampling.cpp
  src/fish_body.cpp
  src/reduced_coupling.cpp
  src/rigid_shape.cpp
  src/registration.cpp)
target_include_directories(rheo_fish_body_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rheo_fish_body_core PUBLIC rheo::api OpenMP::OpenMP_CXX PRIVATE tinyobjloader::tinyobjloader)
target_compile_options(rheo_fish_body_core PRIVATE ${RHEO_WARNINGS})
set_target_properties(rheo_fish_body_core PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

rheo_add_plugin(fish_body SOURCES src/plugin.cpp LIBRARIES rheo_fish_body_core)

# Host cost of the body's solves (what a GPU coupler waits for between its kernels).
add_executable(fish_body_bench bench/fish_body_bench.cpp)
target_link_libraries(fish_body_bench PRIVATE rheo_fish_body_core)
target_compile_options(fish_body_bench PRIVATE ${RHEO_WARNINGS})

if(BUILD_TESTING OR NOT DEFINED BUILD_TESTING)
  add_executable(rheo_fish_body_tests
    tests/test_dynamics.cpp tests/test_geometry.cpp tests/test_sampling.cpp tests/test_bodies.cpp
    tests/test_implicit_coupling.cpp)
  target_link_libraries(rheo_fish_body_tests PRIVATE rheo_fish_body_core GTest::gtest_main)
  target_compile_options(rheo_fish_body_tests PRIVATE ${RHEO_WARNINGS})
  include(GoogleTest)
  gtest_discover_tests(rheo_fish_body_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()

if(COMMAND rheo_conformance)
  rheo_conformance(fish_body rigid_shape)
endif()
