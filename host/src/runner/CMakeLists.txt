# The runner: the environment loop, run_scene (simulate / train / evaluate / train_estimator)
# and bench_fluid, linked into `rheo` by host/CMakeLists.txt.
add_library(rheo_runner STATIC
  environment.cpp
)
target_include_directories(rheo_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(rheo_runner PUBLIC rheo::api)
set_target_properties(rheo_runner PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_runner PRIVATE ${RHEO_WARNINGS})

add_executable(rheo_runner_tests tests/test_environment.cpp)
target_link_libraries(rheo_runner_tests PRIVATE rheo_runner GTest::gtest_main)
target_compile_options(rheo_runner_tests PRIVATE ${RHEO_WARNINGS})
if(TARGET rheo_tasks_core)
  target_link_libraries(rheo_runner_tests PRIVATE rheo_tasks_core)
  target_compile_definitions(rheo_runner_tests PRIVATE RHEO_HAVE_TASKS=1)
endif()
include(GoogleTest)
gtest_discover_tests(rheo_runner_tests PROPERTIES LABELS unit)
