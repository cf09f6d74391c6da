// The lbm_cpu plugin library's single entry point.
#include "lbm_cpu.hpp"

#include <rheo/plugin.hpp>

namespace {

void register_lbm_cpu(rheo::Registry& registry) {
  registry.add<rheo::FluidSolver>(
      "lbm_cpu", "D3Q19/D3Q27 lattice-Boltzmann fluid on the CPU (OpenMP, SIMD), Smagorinsky LES, Guo forcing",
      rheo::lbm::lbm_schema(), [](const rheo::Config& config, const rheo::Context& context) {
        return std::unique_ptr<rheo::FluidSolver>(rheo::lbm::LbmCpu::create(config, context));
      });
}

}  // namespace

RHEO_PLUGIN_LIBRARY(register_lbm_cpu)
