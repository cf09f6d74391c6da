// Host-side entry points of the lbm_cuda kernels (no CUDA syntax here: included by plain C++).
#pragma once

#include "aa_step.hpp"

#include <cuda_runtime.h>

#include <cstdint>

namespace rheo::lbm_cuda {

struct LaunchShape {
  unsigned block = 256;  // threads per block (one cell per thread)
};

// What a step kernel is specialised on at compile time, besides the velocity set and storage.
struct StepVariant {
  lbm::CollisionModel collision = lbm::CollisionModel::Regularized;
  lbm::LesModel les = lbm::LesModel::Smagorinsky;
  bool force = false;  // read the force field (false: identical to a zero force, without the reads)
  bool pull = true;    // the state is in layout O (an even number of steps done)
};

// One fused collide-stream-boundary step. Defined per (VS, S) in kernels_<vs>_<storage>.cu.
template <class VS, class S>
void launch_step(const StepArgs<S>& args, const StepVariant& variant, const LaunchShape& shape,
                 cudaStream_t stream);

// Initial state in layout O: every cell at the (shifted) populations feq; density and velocity
// fields set to rho and u of feq.
template <class VS, class S>
void launch_init(const StepArgs<S>& args, const float* feq, float rho, const float u[3],
                 cudaStream_t stream);

// Every cell at the equilibrium of its own density and velocity, taken from args.density and
// args.velocity (already on the device); layout O.
template <class VS, class S>
void launch_equilibrium(const StepArgs<S>& args, cudaStream_t stream);

// Density and velocity of the interior cells from the stored post-collision populations and the
// force field (boundary cells are written by every step). layout_o: an even number of steps done.
template <class VS, class S>
void launch_fields(const StepArgs<S>& args, bool layout_o, bool with_force, cudaStream_t stream);

// Watchdog reduction over the density/velocity fields: the largest |u|^2 (non-finite values
// count as +infinity) and its cell, packed as (float bits << 32) | cell, atomically maxed into
// *result (which the caller zeroes first).
void launch_health(const float* density, const float* velocity, unsigned cells,
                   unsigned long long* result, cudaStream_t stream);

}  // namespace rheo::lbm_cuda
