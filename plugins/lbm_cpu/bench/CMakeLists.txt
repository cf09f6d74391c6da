# Not a test: a small benchmark of LbmCpu::step() until `rheo bench fluid` exists.
add_executable(bench_lbm_cpu bench_lbm_cpu.cpp)
target_link_libraries(bench_lbm_cpu PRIVATE rheo_lbm_cpu_core)
target_compile_options(bench_lbm_cpu PRIVATE ${RHEO_WARNINGS})
