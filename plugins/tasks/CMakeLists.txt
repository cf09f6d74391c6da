# Tasks: pendulum, ats, pfc, swim (one plugin library), the gait header, and their tests.
add_library(rheo_tasks_core STATIC
  src/pendulum.cpp
  src/fish_observation.cpp
  src/ats.cpp
  src/path.cpp
  src/pfc.cpp
  src/swim.cpp
)
target_include_directories(rheo_tasks_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rheo_tasks_core PUBLIC rheo::api)
set_target_properties(rheo_tasks_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_tasks_core PRIVATE ${RHEO_WARNINGS})

rheo_add_plugin(tasks SOURCES src/register.cpp LIBRARIES rheo_tasks_core)
if(COMMAND rheo_conformance)
  rheo_conformance(pendulum ats pfc swim)
endif()

add_executable(rheo_tasks_tests
  tests/test_pendulum.cpp
  tests/test_gait.cpp
  tests/test_ats.cpp
  tests/test_pfc.cpp
  tests/test_swim.cpp
)
target_link_libraries(rheo_tasks_tests PRIVATE rheo_tasks_core GTest::gtest_main)
target_compile_options(rheo_tasks_tests PRIVATE ${RHEO_WARNINGS})
include(GoogleTest)
gtest_discover_tests(rheo_tasks_tests PROPERTIES LABELS unit)
