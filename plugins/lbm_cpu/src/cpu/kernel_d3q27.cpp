// The CPU step for D3Q27 (one translation unit per velocity set keeps builds parallel).
#include "kernel_impl.hpp"

namespace rheo::lbm::cpu {
RHEO_LBM_INSTANTIATE(D3Q27)
}  // namespace rheo::lbm::cpu
