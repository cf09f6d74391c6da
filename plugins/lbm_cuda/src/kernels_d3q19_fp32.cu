// Kernels for D3Q19 with fp32 population storage.
#include "kernels_impl.cuh"

namespace rheo::lbm_cuda {
RHEO_LBM_CUDA_INSTANTIATE(lbm::D3Q19, float)
}  // namespace rheo::lbm_cuda
