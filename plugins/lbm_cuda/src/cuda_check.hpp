// Error handling for CUDA runtime calls: every failure becomes a rheo::Error naming the call,
// the source line and CUDA's own message (the only exception types that cross the plugin boundary).
#pragma once

#include <rheo/errors.hpp>

#include <cuda_runtime.h>

#include <string>

namespace rheo::lbm_cuda {

[[noreturn]] inline void throw_cuda_error(cudaError_t code, const char* call, const char* file,
                                          int line) {
  throw rheo::Error(std::string("lbm_cuda: ") + call + " failed at " + file + ":" +
                    std::to_string(line) + ": " + cudaGetErrorName(code) + ": " +
                    cudaGetErrorString(code));
}


}  // namespace rheo::lbm_cuda

#define RHEO_CUDA_CHECK(call)                                                      \
  do {                                                                             \
    const cudaError_t rheo_cuda_status_ = (call);                                  \
    if (rheo_cuda_status_ != cudaSuccess)                                          \
      ::rheo::lbm_cuda::throw_cuda_error(rheo_cuda_status_, #call, __FILE__, __LINE__); \
  } while (0)

// After a kernel launch: launch-configuration errors show up here, not at the launch.
#define RHEO_CUDA_CHECK_LAUNCH() RHEO_CUDA_CHECK(cudaGetLastError())
