# The CPU backend core (static, PIC: tests and the bench link it without the host) and the plugin.
set(RHEO_LBM_CPU_ARCH "native" CACHE STRING
    "-march= for the lbm_cpu kernel (native: the build machine's SIMD width; x86-64-v3: AVX2; empty: compiler default)")

add_library(rheo_lbm_cpu_core STATIC lbm_cpu.cpp kernel_d3q19.cpp kernel_d3q27.cpp)
target_include_directories(rheo_lbm_cpu_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rheo_lbm_cpu_core PUBLIC rheo_lbm_common OpenMP::OpenMP_CXX)
set_target_properties(rheo_lbm_cpu_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(rheo_lbm_cpu_core PRIVATE ${RHEO_WARNINGS}
  # Folding x + 0 (from the unrolled c-component sums) needs no signed zeros; no other
  # value-changing optimisation is enabled, and FMA contraction keeps results deterministic
  # for a given build.
  -fno-signed-zeros -ffp-contract=fast)
if(RHEO_LBM_CPU_ARCH)
  target_compile_options(rheo_lbm_cpu_core PRIVATE -march=${RHEO_LBM_CPU_ARCH})
endif()

rheo_add_plugin(lbm_cpu SOURCES plugin.cpp LIBRARIES rheo_lbm_cpu_core)

# The conformance suite (tests/conformance) runs against the built plugin.
if(COMMAND rheo_conformance)
  rheo_conformance(lbm_cpu)
endif()
