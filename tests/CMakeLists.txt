# Host tests (label unit), the conformance suite (rheo-conformance, label conformance), the scene
# fuzz target and the out-of-tree plugin test. Test plugins are built into test-plugins/<set>/,
# never into the main plugins/ folder, so users never see them.
include(GoogleTest)
find_package(nlohmann_json 3.10 REQUIRED)

set(RHEO_TEST_PLUGIN_DIR ${CMAKE_BINARY_DIR}/test-plugins)

function(rheo_test_plugin target output_name folder)
  add_library(${target} MODULE ${ARGN})
  target_link_libraries(${target} PRIVATE rheo::api)
  target_compile_options(${target} PRIVATE ${RHEO_WARNINGS})
  target_link_options(${target} PRIVATE -Wl,--no-undefined)
  set_target_properties(${target} PROPERTIES
    OUTPUT_NAME ${output_name} PREFIX lib
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${RHEO_TEST_PLUGIN_DIR}/${folder})
endfunction()

rheo_test_plugin(rheo_test_schema_probe rheo_schema_probe fixture plugins/schema_probe.cpp)
rheo_test_plugin(rheo_test_badabi rheo_badabi badabi plugins/badabi.cpp)
target_compile_definitions(rheo_test_badabi PRIVATE RHEO_API_VERSION=999)
rheo_test_plugin(rheo_test_twin_a rheo_twin_a twin plugins/twin.cpp)
rheo_test_plugin(rheo_test_twin_b rheo_twin_b twin plugins/twin.cpp)
add_library(rheo_test_not_a_plugin MODULE plugins/not_a_plugin.cpp)
set_target_properties(rheo_test_not_a_plugin PROPERTIES OUTPUT_NAME rheo_not_a_plugin PREFIX lib
  LIBRARY_OUTPUT_DIRECTORY ${RHEO_TEST_PLUGIN_DIR}/not_a_plugin)

add_executable(rheo_host_tests host/test_cli.cpp host/test_scene_loader.cpp)
target_link_libraries(rheo_host_tests PRIVATE rheo_host_core nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_options(rheo_host_tests PRIVATE ${RHEO_WARNINGS})
target_compile_definitions(rheo_host_tests PRIVATE
  RHEO_EXE="$<TARGET_FILE:rheo>"
  FIXTURE_PLUGIN_DIR="${RHEO_TEST_PLUGIN_DIR}/fixture"
  BADABI_PLUGIN_DIR="${RHEO_TEST_PLUGIN_DIR}/badabi"
  TWIN_PLUGIN_DIR="${RHEO_TEST_PLUGIN_DIR}/twin"
  NOT_A_PLUGIN_DIR="${RHEO_TEST_PLUGIN_DIR}/not_a_plugin")
add_dependencies(rheo_host_tests rheo rheo_test_schema_probe rheo_test_badabi rheo_test_twin_a rheo_test_twin_b
  rheo_test_not_a_plugin)
gtest_discover_tests(rheo_host_tests PROPERTIES LABELS unit)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/conformance/CMakeLists.txt)
  add_subdirectory(conformance)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree/CMakeLists.txt)
  add_subdirectory(out_of_tree)
endif()
