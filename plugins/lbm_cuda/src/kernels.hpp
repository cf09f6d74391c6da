// Host-side entry points of the lbm_cuda kernels (no CUDA syntax here: included by plain C++).
#pragma once

#include "aa_step.hpp"

#include <cuda_runtime.h>

#include <cstdint>

namespace rheo::lbm_cuda {

// Register budgets of the step kernel (__maxnreg__; ptxas -v in the build log). A lower budget
// keeps more warps resident (65536 registers per multiprocessor: 64 -> 32 warps at block 256, 80
// -> 24, 128 -> 16), which the FP16 kernels need to keep enough bytes in flight; too
// low a budget spills. The interior form (almost every cell) is what the budget is for: it is
// spill-free from 64 registers up (session 5, with and without the force field); the boundary
// forms (__noinline__ functions, or inline in the WarpVoteInline mapping) may spill at a low
// budget, which touches only the rim. 48 and 56 were slower everywhere in the session-4 H100
// sweep (FP16 at 48: 0.80 of 72's speed). 72 is not built since session 6 (sweep build time): in
// session 5's sweep it beat 64 and 80 by at most 0.3% with RowAligned and WarpVoteInline.
inline constexpr unsigned kSweepRegisters[] = {64, 80, 96, 128};


struct LaunchShape {
  unsigned block = 256;         // threads per block (one cell per thread), a multiple of 32
  unsigned max_registers = 64;  // one of kSweepRegisters; block * max_registers <= 65536
  unsigned planes = 0;          // ZColumns mapping: planes per thread (0: column_planes_for())
  bool programmatic = true;     // plane mappings: programmatic dependent launch (step_impl.cuh; RHEO_CUDA_PDL=0: off)
};

// ZColumns: planes per thread, the most of 8, 4, 2 whose launch fills its last wave of blocks to
// at least 90% (waves = blocks / resident blocks; a longer run per thread hides more load latency,
// but each block runs longer, so a part-filled last wave idles more of the device), else 1.
constexpr unsigned column_planes_for(int nz, unsigned plane_blocks, unsigned resident_blocks) {
  if (resident_blocks == 0) return 1;
  for (unsigned planes = 8; planes > 1; planes /= 2) {
    const unsigned chunks = (unsigned(nz) + planes - 1) / planes;
    const unsigned blocks = chunks * plane_blocks;
    const unsigned full_waves = (blocks + resident_blocks - 1) / resident_blocks;
    if (10ull * blocks >= 9ull * full_waves * resident_blocks) return planes;
  }
  return 1;
}

// The default launch shape and thread mapping per (velocity set, storage, force field): what the
// plugin uses, and the only budgets and mappings a build without RHEO_CUDA_REGISTER_SWEEP
// compiles. From the sweep of session 5 (PERFORMANCE.md, "## lbm_cuda", run B, commit 3b19ff4;
// that run got an H200, so its MLUPS rank the shapes but are not the H100's): per case the
// fastest (block, budget, mapping); with the force field the force + fields case of the paper's
// grid (the coupled configuration training runs) decides. H200 MLUPS: FP32 256^3 WarpVoteInline
// 128/80 21,059 (128/72..128 within 0.4%; WarpVote 128/80 20,031, RowAligned best 19,951); paper
// grid 19,728 (WarpVote 18,616); FP32 + force + fields, paper grid, WarpVoteInline 128/80 16,299
// (RowAligned best 15,554; 256^3 with force: RowAligned 128/96 18,908, WarpVoteInline 128/80
// 18,461); FP16 256^3 RowAligned 128/64 30,053 (72: 28,489; the warp votes <= 25,651), paper
// 26,273; FP16 + force + fields, paper grid, RowAligned 128/80 20,113 (72 spills with the force:
// 19,970). D3Q27 was not in that sweep: session 4's entries (FP32 WarpVote 128/128 10,330 on the
// H100; FP16 RowAligned, the rim in separate threads, 128/128). D3Q27 with force uses the entry
// without (no bench case). Selection is this table alone: no run-time tuning.
constexpr LaunchShape default_launch_shape(int q, bool fp16, bool force) {
  if (q == 27) return LaunchShape{128, 128};
  if (fp16) return force ? LaunchShape{128, 80} : LaunchShape{128, 64};
  return LaunchShape{128, 80};
}
constexpr StepMapping default_step_mapping(int q, bool fp16, bool force) {
  (void)force;
  if (fp16) return StepMapping::RowAligned;
  return q == 27 ? StepMapping::WarpVote : StepMapping::WarpVoteInline;
}
// Which form the warp-vote mappings' warps at the row ends (x-edge cells of interior rows) run:
// update_cell_x_edge() or the general form's y-z-interior version (aa_step.hpp; the same values).
// Session 11 (H100, PERFORMANCE.md "Session 11"): the x-edge form runs 7.5% fewer warp
// instructions in FP32 at 256^3; with the force field the step is 5-6% faster (256^3 open box
// 14,684-14,918 -> 15,500-15,513 MLUPS, periodic 15,870 -> 16,746; paper grid + force + fields
// 13,498 -> 14,052-14,111), D3Q27 (WarpVote) 3.6-4.3%; without the force field the FP32
// WarpVoteInline step is 6-8% slower with it (16,292 -> 15,368, periodic 17,867 -> 16,500: its
// loads wait longer, ncu long-scoreboard stalls +87% in those warps and +18% in the interior
// warps, the same DRAM bytes; not understood), so that kernel keeps the general form there.
RHEO_HD constexpr bool x_edge_form_in_vote_warps(int q, bool fp16, bool force) { return q == 27 || fp16 || force; }

#ifdef RHEO_CUDA_REGISTER_SWEEP
inline constexpr bool kRegisterSweepBuilt = true;
#else
inline constexpr bool kRegisterSweepBuilt = false;
#endif
// Build option RHEO_CUDA_CANDIDATES (a small alternative to the sweep, for a short device run):
// besides the defaults, the candidate kernels below for the sweep model (D3Q19 BGK + Smagorinsky),
// so one run measures them against the default table without the sweep build.
#ifdef RHEO_CUDA_CANDIDATES
inline constexpr bool kCandidatesBuilt = true;
#else
inline constexpr bool kCandidatesBuilt = false;
#endif
constexpr bool candidate_kernel(StepMapping m, unsigned regs) {
  return m == StepMapping::ZColumns && (regs == 96 || regs == 128);
}

// The register sweep builds every budget and the sweep's thread mappings (kSweepMappings) for the
// schema's default model only (BGK + Smagorinsky, what training runs and the bench measures) and
// only for D3Q19 (the targets; D3Q27 keeps its defaults since session 6, which halves the
// sweep build); the other models keep the defaults.
constexpr bool sweep_model(int q, lbm::CollisionModel m, lbm::LesModel les) {
  return q == 19 && m == lbm::CollisionModel::BGK && les == lbm::LesModel::Smagorinsky;
}
// WarpVote (out-of-line rim forms) lost to WarpVoteInline in every D3Q19 FP32 case and to
// RowAligned in every FP16 case of session 5's sweep: it stays D3Q27's default, not in the sweep.
constexpr bool sweep_mapping(StepMapping m) { return m != StepMapping::WarpVote; }

constexpr bool is_sweep_budget(unsigned regs) {
  bool found = false;
  for (unsigned r : kSweepRegisters) found = found || r == regs;
  return found;
}

// Whether this build has the step kernels of budget `regs` for that configuration.
// (With the candidates, a budget of a candidate kernel counts for every mapping here: the launch
// refuses a (mapping, budget) pair the build lacks.)
constexpr bool budget_built(int q, bool fp16, bool force, lbm::CollisionModel m, lbm::LesModel les, unsigned regs) {
  return regs == default_launch_shape(q, fp16, force).max_registers ||
         (kRegisterSweepBuilt && sweep_model(q, m, les) && is_sweep_budget(regs)) ||
         (kCandidatesBuilt && sweep_model(q, m, les) && candidate_kernel(StepMapping::ZColumns, regs));
}
// Whether this build has step kernels of thread mapping `mapping` for that model (at some budget).
constexpr bool mapping_built(int q, bool fp16, bool force, lbm::CollisionModel m, lbm::LesModel les,
                             StepMapping mapping) {
  return mapping == default_step_mapping(q, fp16, force) ||
         (kRegisterSweepBuilt && sweep_model(q, m, les) && sweep_mapping(mapping)) ||
         (kCandidatesBuilt && sweep_model(q, m, les) && mapping == StepMapping::ZColumns);
}

// What a step kernel is specialised on at compile time, besides the velocity set and storage.
struct StepVariant {
  lbm::CollisionModel collision = lbm::CollisionModel::Regularized;
  lbm::LesModel les = lbm::LesModel::Smagorinsky;
  bool force = false;  // read the force field (false: identical to a zero force, without the reads)
  bool pull = true;    // the state is in layout O (an even number of steps done)
};

// One fused collide-stream-boundary step of one model; defined in step_impl.cuh, instantiated
// per (VS, S, M, LES) in the generated step_*.cu files.
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES>
void launch_step_model(const StepArgs<S>& args, const StepVariant& variant, const LaunchShape& shape,
                       cudaStream_t stream);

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
