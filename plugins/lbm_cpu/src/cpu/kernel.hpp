// The CPU step: one fused pass per time step, pull streaming between two population grids.
// Rows along x are gathered (streaming + boundary rules of lattice.hpp) into a small per-thread
// buffer that stays in L1/L2, collided kWidth cells at a time, and streamed to the destination
// grid with non-temporal stores. Rows are distributed statically over OpenMP threads; the step
// has no reductions, so the result does not depend on the thread count at all.
#pragma once

#include <rheo_lbm/lattice.hpp>

#include <cstddef>

namespace rheo::lbm::cpu {

struct StepArgs {
  const float* src = nullptr;  // post-collision populations of the previous step
  float* dst = nullptr;        // written: post-collision populations of this step
  std::size_t pop_stride = 0;  // floats between population i and i + 1 (= nxp * ny * nz)
  int nx = 0, ny = 0, nz = 0;
  int nxp = 0;                 // row length in the population grids (nx rounded up to kWidth)
  BoxBoundary boundary{};
  float inlet[27] = {};        // shifted equilibrium at the inflow, per direction
  CollisionParams collision{};
  const float* force = nullptr;  // SoA, API layout (stride cells); null when no force
  float* velocity = nullptr;     // SoA, API layout, written
  std::size_t cells = 0;
  float* scratch = nullptr;      // per thread: scratch_floats_per_thread floats, 64-byte aligned
  std::size_t scratch_floats_per_thread = 0;
  int threads = 1;
};

// Floats of scratch one thread needs for a velocity set with Q directions.
inline std::size_t scratch_floats(int q, int nxp) { return std::size_t(q + 7) * std::size_t(nxp); }

template <class VS, CollisionModel M, LesModel L, bool FORCE>
void step_rows(const StepArgs& a);

}  // namespace rheo::lbm::cpu
