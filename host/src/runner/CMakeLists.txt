# The runner: the environment loop, run_scene (simulate / train / evaluate / train_estimator)
# and bench_fluid, linked into `rheo` by host/CMakeLists.txt.
add_library(rheo_runner STATIC
  environment.cpp
  outputs.cpp
  runner.cpp
  bench.cpp
)
target_include_directories(rheo_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(rheo_runner PUBLIC rheo::api PRIVATE OpenMP::OpenMP_CXX)
set_target_properties(rheo_runner PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_runner PRIVATE ${RHEO_WARNINGS})

add_executable(rheo_runner_tests tests/test_environment.cpp tests/test_bench.cpp)
# The tasks plugin folder is added after host/ (top-level order), so test for it by its folder:
# target names resolve at generate time.
set(RHEO_RUNNER_TESTS_WITH_TASKS OFF)
if("tasks" IN_LIST RHEO_PLUGINS AND EXISTS ${PROJECT_SOURCE_DIR}/plugins/tasks/CMakeLists.txt AND TARGET rheo_host_core)
  set(RHEO_RUNNER_TESTS_WITH_TASKS ON)
  target_sources(rheo_runner_tests PRIVATE tests/test_run_scene.cpp)
  target_link_libraries(rheo_runner_tests PRIVATE rheo_host_core rheo_tasks_core)
  target_compile_definitions(rheo_runner_tests PRIVATE RHEO_HAVE_TASKS=1)
endif()
target_link_libraries(rheo_runner_tests PRIVATE rheo_runner GTest::gtest_main)
target_compile_options(rheo_runner_tests PRIVATE ${RHEO_WARNINGS})
include(GoogleTest)
gtest_discover_tests(rheo_runner_tests PROPERTIES LABELS unit)
