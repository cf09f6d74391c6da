include(GoogleTest)

# No GPU needed: the kernels' per-cell code on the host against the pull step of lattice.hpp,
# the schema, and the refusal without a GPU.
add_executable(lbm_cuda_unit_tests test_aa_pattern.cpp test_plugin.cpp)
target_link_libraries(lbm_cuda_unit_tests PRIVATE rheo_lbm_cuda_core GTest::gtest_main)
target_compile_options(lbm_cuda_unit_tests PRIVATE ${RHEO_WARNINGS})
gtest_discover_tests(lbm_cuda_unit_tests PROPERTIES LABELS unit)

# Needs a GPU (label gpu): conformance with lbm_cpu on the same scene, the lbm_cpu validation
# cases on lbm_cuda, the watchdog and field output. Without a GPU each test prints why it skips.
if(TARGET rheo_lbm_validation AND TARGET rheo_lbm_cpu_core)
  add_executable(lbm_cuda_gpu_tests test_gpu_conformance.cpp test_gpu_validation.cpp)
  target_link_libraries(lbm_cuda_gpu_tests PRIVATE rheo_lbm_cuda_core rheo_lbm_cpu_core rheo_lbm_validation
                        GTest::gtest_main)
  target_compile_options(lbm_cuda_gpu_tests PRIVATE ${RHEO_WARNINGS})
  gtest_discover_tests(lbm_cuda_gpu_tests PROPERTIES LABELS gpu)
else()
  message(STATUS "lbm_cuda: gpu tests need rheo_lbm_validation and rheo_lbm_cpu_core (lbm_cpu)")
endif()
