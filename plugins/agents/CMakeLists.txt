# Agents: sac, flow_estimator, estimated_flow_controller, open_loop (one plugin library, libtorch).
find_package(Torch REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenMP REQUIRED)  # the SAC update's two jobs (libgomp, the runtime libtorch uses)

add_library(rheo_agents_core STATIC
  src/npz.cpp
  src/job_pair.cpp
  src/kernels.cpp
  src/nn.cpp
  src/replay_buffer.cpp
  src/sac.cpp
  src/flow_estimator.cpp
  src/estimated_flow_controller.cpp
  src/open_loop.cpp
)
target_include_directories(rheo_agents_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# rheo_tasks/flow_state.hpp (header-only): the fish tasks' s_flow formula, shared with ats/pfc.
target_include_directories(rheo_agents_core PRIVATE ${PROJECT_SOURCE_DIR}/plugins/tasks/include)
# torch as a SYSTEM include: its headers are not warning-clean under RHEO_WARNINGS.
target_include_directories(rheo_agents_core SYSTEM PUBLIC ${TORCH_INCLUDE_DIRS})
target_link_libraries(rheo_agents_core PUBLIC rheo::api ${TORCH_LIBRARIES} PRIVATE ZLIB::ZLIB OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
set_target_properties(rheo_agents_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# sqrt without errno (never set for these finite inputs) is what lets the Adam loop vectorise (8x).
set_source_files_properties(src/kernels.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
target_compile_options(rheo_agents_core PRIVATE ${RHEO_WARNINGS})

rheo_add_plugin(agents SOURCES src/plugin.cpp LIBRARIES rheo_agents_core)
if(COMMAND rheo_conformance)
  rheo_conformance(sac flow_estimator open_loop)
endif()

include(GoogleTest)
add_executable(rheo_agents_tests
  tests/test_npz.cpp
  tests/test_sac.cpp
  tests/test_open_loop.cpp
  tests/test_flow_estimator.cpp
  tests/test_kernels.cpp
)
target_link_libraries(rheo_agents_tests PRIVATE rheo_agents_core GTest::gtest_main)
target_compile_options(rheo_agents_tests PRIVATE ${RHEO_WARNINGS})
# Test names prefixed "agents." so that `ctest -R agents` selects this folder's tests.
gtest_discover_tests(rheo_agents_tests TEST_PREFIX "agents." PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60
                     ENVIRONMENT "OPENBLAS_NUM_THREADS=1")

# Learning tests against the pendulum task (rheo_tasks_core, when the tasks folder is built).
if(TARGET rheo_tasks_core)
  add_executable(rheo_agents_learning_tests tests/test_pendulum_learning.cpp tests/test_estimated_flow_controller.cpp)
  target_link_libraries(rheo_agents_learning_tests PRIVATE rheo_agents_core rheo_tasks_core GTest::gtest_main)
  target_compile_options(rheo_agents_learning_tests PRIVATE ${RHEO_WARNINGS})
  gtest_discover_tests(rheo_agents_learning_tests TEST_PREFIX "agents." PROPERTIES LABELS validation DISCOVERY_TIMEOUT 60
                       ENVIRONMENT "OPENBLAS_NUM_THREADS=1")
endif()

# Tools: the SAC update benchmark and the multi-seed pendulum acceptance run.
add_executable(rheo_agents_bench tools/bench_sac_update.cpp)
target_link_libraries(rheo_agents_bench PRIVATE rheo_agents_core)
target_compile_options(rheo_agents_bench PRIVATE ${RHEO_WARNINGS})
if(TARGET rheo_tasks_core)
  add_executable(rheo_agents_pendulum tools/pendulum_acceptance.cpp)
  target_link_libraries(rheo_agents_pendulum PRIVATE rheo_agents_core rheo_tasks_core)
  target_compile_options(rheo_agents_pendulum PRIVATE ${RHEO_WARNINGS})
endif()

# SIGKILL mid-training, `rheo run --resume`, identical learning curve (needs the host's rheo).
if(TARGET rheo AND TARGET rheo_tasks_core)
  add_test(NAME agents.resume_after_sigkill
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/resume_after_sigkill.sh $<TARGET_FILE:rheo>
                   ${RHEO_PLUGIN_BUILD_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/tests/scenes/pendulum_sac_resume.toml
                   ${CMAKE_CURRENT_BINARY_DIR}/resume_test)
  set_tests_properties(agents.resume_after_sigkill PROPERTIES LABELS validation TIMEOUT 600)
endif()

# The paper's three stages end to end on a coarse CPU grid with the real fluid, coupler and fish.
if(TARGET rheo AND TARGET rheo_plugin_lbm_cpu AND TARGET rheo_plugin_ibm AND TARGET rheo_plugin_fish_body
   AND TARGET rheo_plugin_tasks)
  add_test(NAME agents.ats_pipeline
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tests/ats_pipeline.sh $<TARGET_FILE:rheo> ${RHEO_PLUGIN_BUILD_DIR}
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests/scenes ${CMAKE_CURRENT_BINARY_DIR}/ats_pipeline)
  # ~24 control steps of the coupled fish: minutes on 2 shared cores, so `long` (run by hand,
  # result in docs/RESULTS.md), not CI.
  set_tests_properties(agents.ats_pipeline PROPERTIES LABELS long TIMEOUT 1800)
else()
  message(STATUS "agents: agents.ats_pipeline needs rheo, lbm_cpu, ibm, fish_body and tasks in RHEO_PLUGINS")
endif()
