// The second half of a split step (rheo::FluidSolver::step_outside; gpucoupling, issue 5): the
// cells of one small region (the coupled body's box), after the step kernel took every other
// cell (StepArgs::region, step_kernel's skip). Included at the end of step_impl.cuh, so every
// generated step translation unit instantiates it next to the step kernels of its model.
//
// One thread per region cell, its form chosen per cell (cell_form(): the region is a few thousand
// cells, a warp may straddle interior and rim cells); the forms are bit-identical to each other
// and to the step kernel's (tests/test_aa_pattern.cpp), so the split step is bitwise the plain
// one (tests/test_box_split.cpp on the host, Gpu.SplitStepIsBitwiseThePlainStep in ibm's gpu
// tests on the device). Only with the force field (a split is for couplers); default registers.
#pragma once

#include "cuda_check.hpp"
#include "kernels.hpp"

namespace rheo::lbm_cuda {

inline constexpr unsigned kRegionStepThreads = 128;

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool PULL>
__global__ void __launch_bounds__(kRegionStepThreads) region_step_kernel(const __grid_constant__ StepArgs<S> a) {
  const unsigned t = blockIdx.x * blockDim.x + threadIdx.x;
  int x, y, z;
  if (!step_region_cell(a.region, t, x, y, z)) return;
  const unsigned cell = unsigned(x) + unsigned(a.box.n[0]) * (unsigned(y) + unsigned(a.box.n[1]) * unsigned(z));
  const CellForm form = cell_form(a.box, x, y, z);
  if (form == CellForm::Interior) update_cell_interior<VS, S, M, LES, true, PULL>(a, cell, x, y, z);
  else if (form == CellForm::YzInterior) update_rim_cell<VS, S, M, LES, true, PULL, true>(a, cell, x, y, z);
  else update_rim_cell<VS, S, M, LES, true, PULL, false>(a, cell, x, y, z);
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES>
void launch_region_step(const StepArgs<S>& a, const StepVariant& v, cudaStream_t stream) {
  if (!v.force) throw rheo::Error("lbm_cuda: a split step needs the force field in use (it is for couplers)");
  const unsigned cells = step_region_cells(a.region);
  if (cells == 0) return;
  const unsigned blocks = (cells + kRegionStepThreads - 1) / kRegionStepThreads;
  if (v.pull) region_step_kernel<VS, S, M, LES, true><<<blocks, kRegionStepThreads, 0, stream>>>(a);
  else region_step_kernel<VS, S, M, LES, false><<<blocks, kRegionStepThreads, 0, stream>>>(a);
  RHEO_CUDA_CHECK_LAUNCH();
}

}  // namespace rheo::lbm_cuda
