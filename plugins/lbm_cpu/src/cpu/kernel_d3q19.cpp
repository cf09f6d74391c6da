// The CPU step for D3Q19 (one translation unit per velocity set keeps builds parallel).
#include "kernel_impl.hpp"

namespace rheo::lbm::cpu {
RHEO_LBM_INSTANTIATE(D3Q19)
}  // namespace rheo::lbm::cpu
