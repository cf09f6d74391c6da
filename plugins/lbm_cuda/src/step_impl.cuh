// The fused step kernel and its launch for one (velocity set, storage, collision, LES): included
// only by the generated translation units step_<vs>_<storage>_<collision>_<les>.cu (see
// CMakeLists.txt), each of which compiles the four (force, layout) variants of one model at the
// register budgets this build has (kernels.hpp: budget_built()).
#pragma once

#include "cuda_check.hpp"
#include "kernels.hpp"

namespace rheo::lbm_cuda {

// The boundary forms out of line (the WarpVote mapping, D3Q27's default): their register needs
// do not enter the allocation of the interior form; __grid_constant__ lets them read the kernel's
// parameter block in place (no per-thread copy of StepArgs), but through generic loads (ncu, FP16
// RowAligned: 260 LD.E per general-form call, ~8x an interior warp's time), so RowAligned calls
// its rim forms inline since session 11 (their spills stay on the rim path: SASS of the interior
// path unchanged).
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL, bool X_EDGE>
__device__ __noinline__ void update_rim_cell(const StepArgs<S>& a, unsigned cell, int x, int y, int z) {
  if constexpr (X_EDGE && x_edge_form_in_vote_warps(VS::Q, sizeof(S) == 2, FORCE))
    update_cell_x_edge<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
  else
    update_cell_general<VS, S, M, LES, FORCE, PULL, X_EDGE>(a, cell, x, y, z);
}

// Thread mapping (StepMapping, aa_step.hpp): blockIdx.y = z, p the thread of the plane. Each cell
// is one thread's, whatever order runs it: the AA pattern is race-free per cell (aa_step.hpp).
// The mapping is a template parameter: two in one kernel spilled 15-30 B at 64-80 registers
// (ptxas CUDA 13.0), each alone is spill-free there. RowAligned takes the branches of
// map_row_aligned_thread() here, interior form first; WarpVote(Inline): one vote per warp (blocks
// are whole warps) for the cheapest form all its 32 cells allow.
// Every branch into the interior form is warp-uniform (a vote): under a divergent branch (session
// 4's RowAligned `if (p < rows)`, then a per-thread return) ptxas copied the global memory
// descriptor into a fresh uniform register pair before every load and store (SASS: ~70 R2UR in
// the interior form, ~11% of its instructions), so the RowAligned threads at x = 0 and nx - 1
// run the interior form with their stores off instead of returning.
// Split step (StepArgs::region, region_pass; aa_step.hpp): the outside pass skips the region's
// cells, the region pass runs this same kernel over the blocks that hold them (block_x0, plane0)
// and skips the rest, so every cell runs the same code in both (bitwise the plain step).
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL, StepMapping MAPPING,
          int REGS>
__global__ void __maxnreg__(REGS) step_kernel(const __grid_constant__ StepArgs<S> a) {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
  // Programmatic dependent launch (LaunchShape::programmatic; no-ops for a plain launch): the
  // next step may be launched once every block of this one has started, and waits here for the
  // previous step's completion (and its memory) before any read, so its blocks are resident as
  // the SMs free up instead of a launch gap per step (+1.7% on the paper's grid, H100).
  asm volatile("griddepcontrol.launch_dependents;" ::: "memory");
  asm volatile("griddepcontrol.wait;" ::: "memory");
#endif
  const unsigned nx = unsigned(a.box.n[0]), nxy = nx * unsigned(a.box.n[1]);
  const unsigned p = (blockIdx.x + a.block_x0) * blockDim.x + threadIdx.x;
  if constexpr (MAPPING == StepMapping::ZColumns) {
    // blockIdx.y: a chunk of planes; the pipelined interior loop under a vote (update_column()).
    int z_begin, z_end;
    column_chunk_planes(a.box.n[2], gridDim.y, blockIdx.y, z_begin, z_end);
    if (a.region_pass && (z_end <= a.region.lo[2] || z_begin >= a.region.hi[2])) return;  // the whole block
    int x, y;
    bool in_rows;
    const bool valid = column_thread_cell(a.box, p, a.nx_magic, x, y, in_rows);
    const bool warp_in_rows = __all_sync(0xffffffffu, valid && in_rows);
    if (!valid) return;
    update_column<VS, S, M, LES, FORCE, PULL>(a, x, y, in_rows, warp_in_rows, z_begin, z_end);
    return;
  }
  const int z = int(blockIdx.y) + a.plane0;
  const unsigned cell_of_plane = unsigned(z) * nxy;
  int x, y;
  if constexpr (MAPPING == StepMapping::WarpVote || MAPPING == StepMapping::WarpVoteInline) {
    const bool valid = p < nxy;
    divide_plane_index(p, nx, a.nx_magic, x, y);
    const bool warp_interior = __all_sync(0xffffffffu, valid && is_interior(a.box, x, y, z));
    const bool warp_yz_interior = __all_sync(0xffffffffu, valid && is_yz_interior(a.box, y, z));
    // Split step: the other pass's cells are skipped after the votes (the warp's other cells keep
    // the form all 32 allow, in either pass).
    if (!valid || skips_cell(a, x, y, z)) return;
    if (warp_interior) {
      update_cell_interior<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + p, x, y, z);
    } else if constexpr (MAPPING == StepMapping::WarpVoteInline) {
      if (warp_yz_interior) {
        if constexpr (x_edge_form_in_vote_warps(VS::Q, sizeof(S) == 2, FORCE))
          update_cell_x_edge<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + p, x, y, z);
        else
          update_cell_general<VS, S, M, LES, FORCE, PULL, true>(a, cell_of_plane + p, x, y, z);
      } else {
        update_cell_general<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + p, x, y, z);
      }
    } else {
      if (warp_yz_interior) update_rim_cell<VS, S, M, LES, FORCE, PULL, true>(a, cell_of_plane + p, x, y, z);
      else update_rim_cell<VS, S, M, LES, FORCE, PULL, false>(a, cell_of_plane + p, x, y, z);
    }
  } else {
    if (plane_has_interior(a.box, z)) {
      const unsigned rows = interior_row_threads(a.box);
      if (__all_sync(0xffffffffu, p < rows)) {  // the whole warp in interior rows (see above)
        divide_plane_index(p, nx, a.nx_magic, x, y);
        ++y;
        // x = 0 or nx - 1: a rim thread's cell; split step: the other pass's cells.
        const bool mine = x >= 1 && x + 2 <= int(nx) && !skips_cell(a, x, y, z);
        update_cell_interior<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + unsigned(y) * nx + unsigned(x), x, y, z,
                                                         mine);
        return;
      }
      if (p < rows) {  // a warp straddling the last interior row's end (when 32 does not divide it)
        divide_plane_index(p, nx, a.nx_magic, x, y);
        ++y;
        if (x < 1 || x + 2 > int(nx)) return;
        if (skips_cell(a, x, y, z)) return;
        update_cell_interior<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + unsigned(y) * nx + unsigned(x), x, y, z);
        return;
      }
      if (p >= plane_threads(a.box, StepMapping::RowAligned)) return;
      if (rim_thread_cell(a.box, p - rows, x, y)) {
        if (skips_cell(a, x, y, z)) return;
        update_cell_x_edge<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + unsigned(y) * nx + unsigned(x), x, y, z);
        return;
      }
    } else {
      if (p >= nxy) return;
      divide_plane_index(p, nx, a.nx_magic, x, y);
    }
    if (skips_cell(a, x, y, z)) return;
    update_cell_general<VS, S, M, LES, FORCE, PULL>(a, cell_of_plane + unsigned(y) * nx + unsigned(x), x, y, z);
  }
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL, StepMapping MAPPING,
          int REGS>
void launch_step_kernel(const StepArgs<S>& a, const LaunchShape& shape, cudaStream_t stream) {
  const auto kernel = step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, REGS>;
  // A region pass: the blocks of each plane that hold region cells, and (plane mappings) only the
  // region's planes; the same block size and (ZColumns) the same chunks as the full launch.
  unsigned first_block = 0, end_block = 0;
  if (a.region_pass) step_region_blocks(a.box, MAPPING, a.region, shape.block, first_block, end_block);
  StepArgs<S> region_args;
  if (a.region_pass) {
    region_args = a;
    region_args.block_x0 = first_block;
    if constexpr (MAPPING != StepMapping::ZColumns) region_args.plane0 = a.region.lo[2];
  }
  const StepArgs<S>& la = a.region_pass ? region_args : a;
  if constexpr (MAPPING == StepMapping::ZColumns) {
    const unsigned plane_blocks = (column_plane_threads(a.box) + shape.block - 1) / shape.block;
    unsigned planes = shape.planes;
    if (planes == 0) {
      // As many planes per thread as keep the last wave of blocks short (column_planes_for()).
      static int resident_per_sm = -1, sms = 0;
      static unsigned resident_block = 0;
      if (resident_per_sm < 0 || resident_block != shape.block) {
        int device = 0;
        RHEO_CUDA_CHECK(cudaGetDevice(&device));
        RHEO_CUDA_CHECK(cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, device));
        RHEO_CUDA_CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&resident_per_sm, kernel, int(shape.block), 0));
        resident_block = shape.block;
      }
      planes = column_planes_for(a.box.n[2], plane_blocks, unsigned(resident_per_sm) * unsigned(sms));
    }
    const dim3 blocks(a.region_pass ? end_block - first_block : plane_blocks, column_chunks(a.box.n[2], planes));
    kernel<<<blocks, shape.block, 0, stream>>>(la);
  } else {
    const unsigned threads = plane_threads(a.box, MAPPING);
    const dim3 blocks(a.region_pass ? end_block - first_block : (threads + shape.block - 1) / shape.block,
                      a.region_pass ? unsigned(a.region.hi[2] - a.region.lo[2]) : unsigned(a.box.n[2]));
    if (shape.programmatic) {
      cudaLaunchConfig_t config = {};
      config.gridDim = blocks;
      config.blockDim = dim3(shape.block);
      config.stream = stream;
      cudaLaunchAttribute attribute = {};
      attribute.id = cudaLaunchAttributeProgrammaticStreamSerialization;
      attribute.val.programmaticStreamSerializationAllowed = 1;
      config.attrs = &attribute;
      config.numAttrs = 1;
      RHEO_CUDA_CHECK(cudaLaunchKernelEx(&config, kernel, la));
    } else {
      kernel<<<blocks, shape.block, 0, stream>>>(la);
    }
  }
  RHEO_CUDA_CHECK_LAUNCH();
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL, StepMapping MAPPING>
void launch_step_mapping(const StepArgs<S>& a, const LaunchShape& shape, cudaStream_t stream) {
  constexpr bool kFp16 = sizeof(S) == 2;
  constexpr int kDefault = int(default_launch_shape(VS::Q, kFp16, FORCE).max_registers);
#ifdef RHEO_CUDA_REGISTER_SWEEP
  if constexpr (sweep_model(VS::Q, M, LES)) {
    switch (shape.max_registers) {
      case 64: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 64>(a, shape, stream);
      case 80: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 80>(a, shape, stream);
      case 96: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 96>(a, shape, stream);
      case 128: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 128>(a, shape, stream);
      default: break;
    }
  }
#elif defined(RHEO_CUDA_CANDIDATES)
  if constexpr (sweep_model(VS::Q, M, LES) && MAPPING == StepMapping::ZColumns) {
    static_assert(candidate_kernel(MAPPING, 96) && candidate_kernel(MAPPING, 128));
    switch (shape.max_registers) {
      case 96: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 96>(a, shape, stream);
      case 128: return launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, 128>(a, shape, stream);
      default: break;
    }
  }
#endif
  // LbmCuda::set_launch_shape refuses budgets this build lacks (budget_built()).
  if (shape.max_registers != unsigned(kDefault))
    throw rheo::Error("lbm_cuda: no step kernel of " + std::to_string(shape.max_registers) + " registers in this build");
  // A candidate mapping (not the default) exists only at its candidate budgets.
  if constexpr (!kRegisterSweepBuilt && MAPPING != default_step_mapping(VS::Q, kFp16, FORCE))
    throw rheo::Error(std::string("lbm_cuda: no ") + mapping_name(MAPPING) + " step kernel of " +
                      std::to_string(kDefault) + " registers in this build");
  else
    launch_step_kernel<VS, S, M, LES, FORCE, PULL, MAPPING, kDefault>(a, shape, stream);
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
void launch_step_variant(const StepArgs<S>& a, const LaunchShape& shape, cudaStream_t stream) {
  constexpr StepMapping kDefaultMapping = default_step_mapping(VS::Q, sizeof(S) == 2, FORCE);
  if (a.mapping == kDefaultMapping)
    return launch_step_mapping<VS, S, M, LES, FORCE, PULL, kDefaultMapping>(a, shape, stream);
#ifdef RHEO_CUDA_REGISTER_SWEEP
  if constexpr (sweep_model(VS::Q, M, LES)) {
    switch (a.mapping) {
      case StepMapping::RowAligned:
        if constexpr (sweep_mapping(StepMapping::RowAligned) && kDefaultMapping != StepMapping::RowAligned)
          return launch_step_mapping<VS, S, M, LES, FORCE, PULL, StepMapping::RowAligned>(a, shape, stream);
        break;
      case StepMapping::WarpVote:
        if constexpr (sweep_mapping(StepMapping::WarpVote) && kDefaultMapping != StepMapping::WarpVote)
          return launch_step_mapping<VS, S, M, LES, FORCE, PULL, StepMapping::WarpVote>(a, shape, stream);
        break;
      case StepMapping::WarpVoteInline:
        if constexpr (sweep_mapping(StepMapping::WarpVoteInline) && kDefaultMapping != StepMapping::WarpVoteInline)
          return launch_step_mapping<VS, S, M, LES, FORCE, PULL, StepMapping::WarpVoteInline>(a, shape, stream);
        break;
      case StepMapping::ZColumns:
        if constexpr (sweep_mapping(StepMapping::ZColumns) && kDefaultMapping != StepMapping::ZColumns)
          return launch_step_mapping<VS, S, M, LES, FORCE, PULL, StepMapping::ZColumns>(a, shape, stream);
        break;
    }
  }
#elif defined(RHEO_CUDA_CANDIDATES)
  if constexpr (sweep_model(VS::Q, M, LES) && kDefaultMapping != StepMapping::ZColumns)
    if (a.mapping == StepMapping::ZColumns)
      return launch_step_mapping<VS, S, M, LES, FORCE, PULL, StepMapping::ZColumns>(a, shape, stream);
#endif
  throw rheo::Error(std::string("lbm_cuda: thread mapping ") + mapping_name(a.mapping) +
                    " is not in this build (the register sweep builds row_aligned, warp_vote_inline and z_columns "
                    "for D3Q19 BGK + Smagorinsky)");
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES>
void launch_step_model(const StepArgs<S>& a, const StepVariant& v, const LaunchShape& shape,
                       cudaStream_t stream) {
  if (a.region_pass) {  // the second half of a split step: only with the force field (it is for couplers)
    if (!v.force) throw rheo::Error("lbm_cuda: a split step needs the force field in use (it is for couplers)");
    if (step_region_cells(a.region) == 0) return;
  }
  if (v.force) {
    if (v.pull) launch_step_variant<VS, S, M, LES, true, true>(a, shape, stream);
    else launch_step_variant<VS, S, M, LES, true, false>(a, shape, stream);
  } else {
    if (v.pull) launch_step_variant<VS, S, M, LES, false, true>(a, shape, stream);
    else launch_step_variant<VS, S, M, LES, false, false>(a, shape, stream);
  }
}

}  // namespace rheo::lbm_cuda
