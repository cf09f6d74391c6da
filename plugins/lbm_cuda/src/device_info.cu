// GPU presence check and the copy-bandwidth measurement of bench_info().
#include "device_info.hpp"

#include "cuda_check.hpp"
#include "device_buffer.hpp"

#include <algorithm>
#include <vector>

namespace rheo::lbm_cuda {

namespace {
__global__ void probe_kernel(int* out) {
  if (out) *out = 1;
}
}  // namespace

std::string gpu_unavailable_reason() {
  int count = 0;
  const cudaError_t status = cudaGetDeviceCount(&count);
  if (status != cudaSuccess) {
    cudaGetLastError();  // clear the sticky error so a later caller starts clean
    return std::string("no CUDA GPU was found (cudaGetDeviceCount: ") + cudaGetErrorName(status) +
           ", " + cudaGetErrorString(status) + ")";
  }
  if (count == 0) return "no CUDA device is present";
  // A device this build has no code for (neither SASS nor PTX it can JIT) fails here.
  cudaFuncAttributes attributes{};
  const cudaError_t image = cudaFuncGetAttributes(&attributes, probe_kernel);
  if (image != cudaSuccess) {
    cudaGetLastError();
    cudaDeviceProp prop{};
    cudaGetDeviceProperties(&prop, 0);
    return std::string("the CUDA device '") + prop.name + "' (compute capability " +
           std::to_string(prop.major) + "." + std::to_string(prop.minor) +
           ") cannot run this build's kernels (" + cudaGetErrorString(image) +
           "); rebuild with -DCMAKE_CUDA_ARCHITECTURES=" + std::to_string(prop.major * 10 + prop.minor);
  }
  return {};
}

DeviceSummary device_summary() {
  int device = 0;
  RHEO_CUDA_CHECK(cudaGetDevice(&device));
  cudaDeviceProp prop{};
  RHEO_CUDA_CHECK(cudaGetDeviceProperties(&prop, device));
  DeviceSummary s;
  s.name = prop.name;
  s.multiprocessors = prop.multiProcessorCount;
  s.l2_bytes = prop.l2CacheSize;
  s.global_bytes = prop.totalGlobalMem;
  s.compute_capability = prop.major * 10 + prop.minor;
  return s;
}

double measure_copy_gbps(cudaStream_t stream, std::size_t bytes) {
  // Large enough to defeat the L2 (50 MB on an H100) many times over.
  bytes = std::max<std::size_t>(bytes, std::size_t(256) << 20);
  std::size_t free_bytes = 0, total_bytes = 0;
  RHEO_CUDA_CHECK(cudaMemGetInfo(&free_bytes, &total_bytes));
  bytes = std::min(bytes, free_bytes / 4);
  bytes &= ~std::size_t(255);
  DeviceBuffer<unsigned char> src(bytes), dst(bytes);
  RHEO_CUDA_CHECK(cudaMemsetAsync(src.data(), 1, bytes, stream));
  cudaEvent_t start, stop;
  RHEO_CUDA_CHECK(cudaEventCreate(&start));
  RHEO_CUDA_CHECK(cudaEventCreate(&stop));
  std::vector<float> times;
  constexpr int kWarmup = 2, kRepeats = 10;
  for (int r = 0; r < kWarmup + kRepeats; ++r) {
    RHEO_CUDA_CHECK(cudaEventRecord(start, stream));
    RHEO_CUDA_CHECK(cudaMemcpyAsync(dst.data(), src.data(), bytes, cudaMemcpyDeviceToDevice, stream));
    RHEO_CUDA_CHECK(cudaEventRecord(stop, stream));
    RHEO_CUDA_CHECK(cudaEventSynchronize(stop));
    float ms = 0;
    RHEO_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
    if (r >= kWarmup) times.push_back(ms);
  }
  cudaEventDestroy(start);
  cudaEventDestroy(stop);
  std::nth_element(times.begin(), times.begin() + kRepeats / 2, times.end());
  const double median_s = double(times[kRepeats / 2]) * 1e-3;
  return 2.0 * double(bytes) / median_s / 1e9;  // bytes read + bytes written
}

}  // namespace rheo::lbm_cuda
