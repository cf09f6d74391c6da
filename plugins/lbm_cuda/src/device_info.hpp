// What the plugin asks of the GPU outside the lattice kernels.
#pragma once

#include <cuda_runtime.h>

#include <cstddef>
#include <string>

namespace rheo::lbm_cuda {

struct DeviceSummary {
  std::string name;
  int multiprocessors = 0;
  int l2_bytes = 0;
  std::size_t global_bytes = 0;
  int compute_capability = 0;
};

// Empty when a CUDA GPU can run this build's kernels; otherwise the reason (no device, no driver,
// an architecture the build has no code for).
std::string gpu_unavailable_reason();

DeviceSummary device_summary();

// Device-to-device cudaMemcpyAsync of `bytes` (at least 256 MiB, at most a quarter of the free
// memory), median of 10 after 2 warm-ups; returns GB/s counting bytes read plus bytes written.
double measure_copy_gbps(cudaStream_t stream, std::size_t bytes);

}  // namespace rheo::lbm_cuda
