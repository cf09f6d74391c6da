// Shared set-up of the ibm tests: an lbm_cpu fluid, bodies and the coupler, stepped in the
// environment's order (markers -> exchange -> fluid step -> body step).
#pragma once

#include "rheo_fish/bodies.hpp"
#include "rheo_ibm/ibm.hpp"
#include "lbm_cpu.hpp"
#ifdef RHEO_IBM_TEST_CUDA
#include "lbm_cuda.hpp"
#include <cuda_runtime.h>
#endif
#include "../../fish_body/tests/test_config.hpp"

#include <rheo_lbm/params.hpp>

#include <memory>
#include <vector>

namespace rheo::ibm::test {

struct Scene {
  std::unique_ptr<FluidSolver> fluid;
  std::vector<std::unique_ptr<Body>> bodies;
  std::unique_ptr<Ibm> coupler;
  double dt = 0;

  void step() {
    for (auto& b : bodies) b->update_markers();
    coupler->exchange();
    fluid->step();
    for (auto& b : bodies) b->step(dt);
  }
};

enum class Backend { Cpu, Cuda };

inline std::unique_ptr<FluidSolver> make_fluid(const std::vector<std::pair<std::string, Value>>& overrides, int threads = 2,
                                               Backend backend = Backend::Cpu) {
  Context ctx;
  ctx.threads = threads;
  if (backend == Backend::Cuda) {
#ifdef RHEO_IBM_TEST_CUDA
    return std::make_unique<lbm_cuda::LbmCuda>(lbm::make_lbm_config(overrides), ctx);
#else
    throw Error("this test binary was built without lbm_cuda");
#endif
  }
  return lbm::LbmCpu::create(lbm::make_lbm_config(overrides), ctx);
}

// Empty when a CUDA device is usable, else the reason.
inline std::string no_gpu_reason() {
#ifdef RHEO_IBM_TEST_CUDA
  int count = 0;
  const cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess) return std::string("no CUDA device: ") + cudaGetErrorString(e);
  if (count == 0) return "no CUDA device";
  return "";
#else
  return "built without CUDA";
#endif
}

inline std::unique_ptr<Ibm> make_coupler(const std::map<std::string, Value>& overrides = {}, int threads = 2) {
  Context ctx;
  ctx.threads = threads;
  return std::make_unique<Ibm>(rheo::test::make_config(ibm_schema(), "coupler", overrides), ctx);
}

inline std::unique_ptr<Body> make_sphere(const std::map<std::string, Value>& overrides) {
  return std::make_unique<fish::RigidShape>(rheo::test::make_config(fish::rigid_shape_schema(), "body", overrides), Context{});
}

inline void attach(Scene& s) {
  std::vector<Body*> raw;
  for (auto& b : s.bodies) raw.push_back(b.get());
  s.coupler->attach(*s.fluid, raw);
  s.dt = s.fluid->grid().dt;
}

}  // namespace rheo::ibm::test
