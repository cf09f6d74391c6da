// Kernels for D3Q19 with fp16 population storage.
#include "kernels_impl.cuh"

namespace rheo::lbm_cuda {
RHEO_LBM_CUDA_INSTANTIATE(lbm::D3Q19, __half)
}  // namespace rheo::lbm_cuda
