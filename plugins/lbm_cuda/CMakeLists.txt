# lbm_cuda: the lattice-Boltzmann fluid on a CUDA GPU (issue 4). Built only when the top level
# found nvcc (RHEO_HAVE_CUDA); the host and every other plugin build and run without it.
if(NOT RHEO_HAVE_CUDA)
  message(STATUS "lbm_cuda: not built (no CUDA compiler; RHEO_CUDA=${RHEO_CUDA})")
  return()
endif()
if(NOT TARGET rheo_lbm_common)
  message(FATAL_ERROR "lbm_cuda needs rheo_lbm_common: list lbm_cpu before lbm_cuda in RHEO_PLUGINS")
endif()

# Kernels and the solver, as a static library so tests and the benchmark link it without the host.
add_library(rheo_lbm_cuda_core STATIC
  src/lbm_cuda.cpp
  src/registration.cpp
  src/device_info.cu
  src/health.cu
  src/kernels_d3q19_fp32.cu
  src/kernels_d3q19_fp16.cu
  src/kernels_d3q27_fp32.cu
  src/kernels_d3q27_fp16.cu)
target_include_directories(rheo_lbm_cuda_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(rheo_lbm_cuda_core PUBLIC rheo_lbm_common rheo::api CUDA::cudart_static)
set_target_properties(rheo_lbm_cuda_core PROPERTIES
  POSITION_INDEPENDENT_CODE ON
  CUDA_STANDARD 17
  CUDA_STANDARD_REQUIRED ON
  CUDA_VISIBILITY_PRESET hidden
  CXX_VISIBILITY_PRESET hidden)
target_compile_options(rheo_lbm_cuda_core PRIVATE
  $<$<COMPILE_LANGUAGE:CXX>:${RHEO_WARNINGS}>
  # Device code: no fast-math (lbm_cpu must be matched to float rounding); report registers/spills
  # with RHEO_CUDA_VERBOSE=ON.
  $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall,-Wextra,-Wno-unknown-pragmas>
  $<$<AND:$<COMPILE_LANGUAGE:CUDA>,$<BOOL:${RHEO_CUDA_VERBOSE}>>:-Xptxas=-v>)

rheo_add_plugin(lbm_cuda SOURCES src/register.cpp LIBRARIES rheo_lbm_cuda_core)

add_subdirectory(bench)
add_subdirectory(tests)
