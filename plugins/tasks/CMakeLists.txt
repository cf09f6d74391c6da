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

# ATS end to end through the `rheo` executable on a coarse CPU scene (needs lbm_cpu, ibm,
# fish_body and the agents' open_loop; skips with the reason when they are not built).
if(TARGET rheo)
  add_test(NAME tasks.ats_scripted_end_to_end
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/ats_scripted_test.sh $<TARGET_FILE:rheo>
                   ${PROJECT_SOURCE_DIR}/scenes/ats_scripted.toml ${CMAKE_CURRENT_BINARY_DIR}/ats_scripted_run)
  set_tests_properties(tasks.ats_scripted_end_to_end PROPERTIES LABELS validation SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
