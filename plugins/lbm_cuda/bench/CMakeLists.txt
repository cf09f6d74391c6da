# The issue-4 benchmark table in one run (not a test): build/plugins/lbm_cuda/bench/lbm_cuda_bench.
add_executable(lbm_cuda_bench lbm_cuda_bench.cpp)
target_link_libraries(lbm_cuda_bench PRIVATE rheo_lbm_cuda_core)
target_compile_options(lbm_cuda_bench PRIVATE ${RHEO_WARNINGS})
