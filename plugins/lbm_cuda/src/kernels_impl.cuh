// The non-step kernels (init, equilibrium, fields) and the step dispatch; each
// kernels_<vs>_<storage>.cu instantiates one (velocity set, storage) pair. The step kernels
// themselves live in step_impl.cuh, one generated translation unit per (velocity set, storage,
// collision, LES) so the device compile spreads over many files.
#pragma once

#include "cuda_check.hpp"
#include "kernels.hpp"

namespace rheo::lbm_cuda {

template <class VS, class S>
void launch_step(const StepArgs<S>& a, const StepVariant& v, const LaunchShape& shape,
                 cudaStream_t stream) {
  const bool les = v.les == lbm::LesModel::Smagorinsky;
  using lbm::CollisionModel;
  using lbm::LesModel;
  switch (v.collision) {
    case CollisionModel::BGK:
      if (les) return launch_step_model<VS, S, CollisionModel::BGK, LesModel::Smagorinsky>(a, v, shape, stream);
      return launch_step_model<VS, S, CollisionModel::BGK, LesModel::None>(a, v, shape, stream);
    case CollisionModel::TRT:
      if (les) return launch_step_model<VS, S, CollisionModel::TRT, LesModel::Smagorinsky>(a, v, shape, stream);
      return launch_step_model<VS, S, CollisionModel::TRT, LesModel::None>(a, v, shape, stream);
    case CollisionModel::Regularized:
      if (les) return launch_step_model<VS, S, CollisionModel::Regularized, LesModel::Smagorinsky>(a, v, shape, stream);
      return launch_step_model<VS, S, CollisionModel::Regularized, LesModel::None>(a, v, shape, stream);
  }
  throw rheo::Error("lbm_cuda: unknown collision model");
}

// ---------------------------------------------------------------------------------------------

template <class VS>
struct Populations {
  float v[VS::Q];
};

template <class VS, class S>
__global__ void init_kernel(const StepArgs<S> a, const Populations<VS> feq, float rho, float ux,
                            float uy, float uz) {
  const unsigned cell = blockIdx.x * blockDim.x + threadIdx.x;
  if (cell >= a.cells) return;
  init_cell<VS, S>(a, cell, feq.v);
  const std::size_t n = a.cells;
  a.density[cell] = rho;
  a.velocity[cell] = ux;
  a.velocity[n + cell] = uy;
  a.velocity[2 * n + cell] = uz;
}

template <class VS, class S>
void launch_init(const StepArgs<S>& a, const float* feq, float rho, const float u[3],
                 cudaStream_t stream) {
  Populations<VS> p;
  for (int i = 0; i < VS::Q; ++i) p.v[i] = feq[i];
  const unsigned block = 256, blocks = (a.cells + block - 1) / block;
  init_kernel<VS, S><<<blocks, block, 0, stream>>>(a, p, rho, u[0], u[1], u[2]);
  RHEO_CUDA_CHECK_LAUNCH();
}

// Equilibrium at the cell's own density and velocity, read from the field buffers.
template <class VS, class S>
__global__ void equilibrium_kernel(const StepArgs<S> a) {
  const unsigned cell = blockIdx.x * blockDim.x + threadIdx.x;
  if (cell >= a.cells) return;
  const std::size_t n = a.cells;
  float feq[VS::Q];
  lbm::equilibrium<VS, float>(a.density[cell] - 1.0f, a.velocity[cell], a.velocity[n + cell],
                              a.velocity[2 * n + cell], feq);
  init_cell<VS, S>(a, cell, feq);
}

template <class VS, class S>
void launch_equilibrium(const StepArgs<S>& a, cudaStream_t stream) {
  const unsigned block = 256, blocks = (a.cells + block - 1) / block;
  equilibrium_kernel<VS, S><<<blocks, block, 0, stream>>>(a);
  RHEO_CUDA_CHECK_LAUNCH();
}

template <class VS, class S, bool LAYOUT_O, bool FORCE>
__global__ void fields_kernel(const StepArgs<S> a) {
  const unsigned cell = blockIdx.x * blockDim.x + threadIdx.x;
  if (cell >= a.cells) return;
  const unsigned nx = unsigned(a.box.n[0]), ny = unsigned(a.box.n[1]);
  const unsigned row = cell / nx;
  const int x = int(cell - row * nx), y = int(row % ny), z = int(row / ny);
  CellSources<VS> src;
  find_sources<VS>(a.box, x, y, z, src);
  // A cell with a face rule in some direction has its fields written by every step itself (the
  // x-face cells of interior rows to the edge buffer: copy_edge_fields()).
  bool boundary = false;
#pragma unroll
  for (int i = 0; i < VS::Q; ++i) boundary = boundary || src.kind[i] != lbm::Source::Cell;
  if (boundary) return copy_edge_fields(a, cell, x, y, z);
  float fstar[VS::Q];
  load_post_collision<VS, S>(a.f, a.cells, cell, src, LAYOUT_O, fstar);
  const std::size_t n = a.cells;
  float fx = 0.0f, fy = 0.0f, fz = 0.0f;
  if (FORCE) {
    fx = a.force[cell];
    fy = a.force[n + cell];
    fz = a.force[2 * n + cell];
  }
  float rho, ux, uy, uz;
  moments_after_step<VS>(fstar, fx, fy, fz, rho, ux, uy, uz);
  a.density[cell] = rho;
  a.velocity[cell] = ux;
  a.velocity[n + cell] = uy;
  a.velocity[2 * n + cell] = uz;
}

template <class VS, class S>
void launch_fields(const StepArgs<S>& a, bool layout_o, bool with_force, cudaStream_t stream) {
  const unsigned block = 256, blocks = (a.cells + block - 1) / block;
  if (layout_o) {
    if (with_force) fields_kernel<VS, S, true, true><<<blocks, block, 0, stream>>>(a);
    else fields_kernel<VS, S, true, false><<<blocks, block, 0, stream>>>(a);
  } else {
    if (with_force) fields_kernel<VS, S, false, true><<<blocks, block, 0, stream>>>(a);
    else fields_kernel<VS, S, false, false><<<blocks, block, 0, stream>>>(a);
  }
  RHEO_CUDA_CHECK_LAUNCH();
}

}  // namespace rheo::lbm_cuda

// In namespace rheo::lbm_cuda:
#define RHEO_LBM_CUDA_INSTANTIATE(VS, S)                                                          \
  template void launch_step<VS, S>(const StepArgs<S>&, const StepVariant&, const LaunchShape&,    \
                                   cudaStream_t);                                                 \
  template void launch_init<VS, S>(const StepArgs<S>&, const float*, float, const float[3],       \
                                   cudaStream_t);                                                 \
  template void launch_fields<VS, S>(const StepArgs<S>&, bool, bool, cudaStream_t);          \
  template void launch_equilibrium<VS, S>(const StepArgs<S>&, cudaStream_t);
