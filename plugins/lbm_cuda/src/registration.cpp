#include "registration.hpp"

#include "lbm_cuda.hpp"

#include <rheo_lbm/params.hpp>

#include <memory>

namespace rheo::lbm_cuda {

void register_plugins(Registry& registry) {
  registry.add<FluidSolver>(
      "lbm_cuda",
      "D3Q19/D3Q27 lattice Boltzmann on a CUDA GPU (same keys and physics as lbm_cpu; FP32 or FP16 storage)",
      lbm::lbm_schema(), [](const Config& config, const Context& context) {
        return std::make_unique<LbmCuda>(config, context);
      });
}

}  // namespace rheo::lbm_cuda
