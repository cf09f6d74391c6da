// The divergence watchdog's device-side reduction: no full-grid copy to the host.
#include "cuda_check.hpp"
#include "kernels.hpp"

#include <math.h>

namespace rheo::lbm_cuda {

namespace {

// Positive floats order like their bit patterns, so (bits << 32) | cell orders by |u|^2 first.
__device__ unsigned long long health_key(float speed2, unsigned cell) {
  if (!isfinite(speed2)) speed2 = INFINITY;
  return (static_cast<unsigned long long>(__float_as_uint(speed2)) << 32) | cell;
}

__global__ void health_kernel(const float* density, const float* velocity, unsigned cells,
                              unsigned long long* result) {
  unsigned long long best = 0;
  const std::size_t n = cells;
  for (unsigned cell = blockIdx.x * blockDim.x + threadIdx.x; cell < cells;
       cell += gridDim.x * blockDim.x) {
    const float ux = velocity[cell], uy = velocity[n + cell], uz = velocity[2 * n + cell];
    float s2 = ux * ux + uy * uy + uz * uz;
    const float rho = density[cell];
    if (!isfinite(rho) || !(rho > 0.0f)) s2 = INFINITY;  // lost mass is divergence too
    const unsigned long long k = health_key(s2, cell);
    best = k > best ? k : best;
  }
  for (int offset = 16; offset > 0; offset /= 2) {
    const unsigned long long other = __shfl_down_sync(0xffffffffu, best, offset);
    best = other > best ? other : best;
  }
  if ((threadIdx.x & 31) == 0) atomicMax(result, best);
}

}  // namespace

void launch_health(const float* density, const float* velocity, unsigned cells,
                   unsigned long long* result, cudaStream_t stream) {
  int device = 0, sms = 0;
  RHEO_CUDA_CHECK(cudaGetDevice(&device));
  RHEO_CUDA_CHECK(cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, device));
  const unsigned block = 256;
  unsigned blocks = unsigned(sms) * 8;
  const unsigned needed = (cells + block - 1) / block;
  if (blocks > needed) blocks = needed;
  health_kernel<<<blocks, block, 0, stream>>>(density, velocity, cells, result);
  RHEO_CUDA_CHECK_LAUNCH();
}

}  // namespace rheo::lbm_cuda
