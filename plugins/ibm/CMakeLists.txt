# plugins/ibm: the `ibm` coupler (OpenMP on host fields; CUDA kernels on device fields when
# RHEO_HAVE_CUDA is ON).
add_library(rheo_ibm_core STATIC src/ibm.cpp)
target_include_directories(rheo_ibm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rheo_ibm_core PUBLIC rheo::api OpenMP::OpenMP_CXX)
target_compile_options(rheo_ibm_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RHEO_WARNINGS}>)
set_target_properties(rheo_ibm_core PROPERTIES POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden CUDA_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
if(RHEO_HAVE_CUDA)
  target_sources(rheo_ibm_core PRIVATE src/ibm_cuda.cu)
  target_compile_definitions(rheo_ibm_core PUBLIC RHEO_IBM_CUDA)
  target_link_libraries(rheo_ibm_core PUBLIC CUDA::cudart_static)
  set_target_properties(rheo_ibm_core PROPERTIES CUDA_STANDARD 20 CUDA_STANDARD_REQUIRED ON)
endif()

rheo_add_plugin(ibm SOURCES src/plugin.cpp LIBRARIES rheo_ibm_core)

include(GoogleTest)
add_executable(rheo_ibm_kernel_tests tests/test_kernels.cpp)
target_link_libraries(rheo_ibm_kernel_tests PRIVATE rheo_ibm_core GTest::gtest_main)
target_compile_options(rheo_ibm_kernel_tests PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(rheo_ibm_kernel_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# Tests on a real fluid and real bodies need lbm_cpu and fish_body in the build (checked by
# name: fish_body may be configured after ibm; targets are resolved at generation).
if("lbm_cpu" IN_LIST RHEO_PLUGINS AND "fish_body" IN_LIST RHEO_PLUGINS)
  add_executable(rheo_ibm_coupling_tests tests/test_coupling.cpp tests/test_swimming.cpp tests/test_drag.cpp)
  target_link_libraries(rheo_ibm_coupling_tests PRIVATE rheo_ibm_core rheo_lbm_cpu_core rheo_fish_body_core GTest::gtest_main)
  target_include_directories(rheo_ibm_coupling_tests PRIVATE ${CMAKE_SOURCE_DIR}/plugins/tasks/include)
  target_compile_options(rheo_ibm_coupling_tests PRIVATE ${RHEO_WARNINGS})
  gtest_discover_tests(rheo_ibm_coupling_tests TEST_FILTER "Coupling.*:Swimming.*" PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(rheo_ibm_coupling_tests TEST_FILTER "CouplingValidation.*:SwimmingValidation.*" TEST_SUFFIX .validation
                       PROPERTIES LABELS validation DISCOVERY_TIMEOUT 60)

  # What the GPU path relies on, checked on the host: shared skinning, the reduced coupled solve.
  add_executable(rheo_ibm_device_host_tests tests/test_device_coupling.cpp)
  target_link_libraries(rheo_ibm_device_host_tests PRIVATE rheo_ibm_core rheo_fish_body_core GTest::gtest_main)
  target_compile_options(rheo_ibm_device_host_tests PRIVATE ${RHEO_WARNINGS})
  gtest_discover_tests(rheo_ibm_device_host_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

  add_executable(rheo_ibm_long_tests tests/test_long.cpp)
  target_link_libraries(rheo_ibm_long_tests PRIVATE rheo_ibm_core rheo_lbm_cpu_core rheo_fish_body_core GTest::gtest_main)
  target_include_directories(rheo_ibm_long_tests PRIVATE ${CMAKE_SOURCE_DIR}/plugins/tasks/include)
  target_compile_options(rheo_ibm_long_tests PRIVATE ${RHEO_WARNINGS})
  gtest_discover_tests(rheo_ibm_long_tests PROPERTIES LABELS long DISCOVERY_TIMEOUT 60)

  if(RHEO_HAVE_CUDA AND "lbm_cuda" IN_LIST RHEO_PLUGINS)
    add_executable(rheo_ibm_gpu_tests tests/test_gpu.cpp)
    target_link_libraries(rheo_ibm_gpu_tests PRIVATE rheo_ibm_core rheo_lbm_cpu_core rheo_lbm_cuda_core rheo_fish_body_core GTest::gtest_main)
    target_include_directories(rheo_ibm_gpu_tests PRIVATE ${CMAKE_SOURCE_DIR}/plugins/tasks/include)
    target_compile_definitions(rheo_ibm_gpu_tests PRIVATE RHEO_IBM_TEST_CUDA)
    target_compile_options(rheo_ibm_gpu_tests PRIVATE ${RHEO_WARNINGS})
    gtest_discover_tests(rheo_ibm_gpu_tests PROPERTIES LABELS gpu DISCOVERY_TIMEOUT 60)
  endif()
else()
  message(STATUS "ibm: coupling tests need lbm_cpu and fish_body in RHEO_PLUGINS; not built")
endif()

if(COMMAND rheo_conformance)
  rheo_conformance(ibm)
endif()
