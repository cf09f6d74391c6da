// One fused collide-stream-boundary update per cell with in-place streaming (the AA pattern,
// Bailey et al. 2009), built on the shared lattice math of rheo_lbm/lattice.hpp, used unchanged.
//
// The per-cell functions here are RHEO_HD: the CUDA kernels call them once per thread, and the
// unit tests call them from a plain host loop (the pattern is race-free, so a sequential sweep
// computes exactly what the GPU computes) and compare against lbm_cpu on machines without a GPU.
//
// Semantics are those of lattice.hpp (and so of lbm_cpu): the state between steps is the set of
// post-collision populations f*(x); a step gathers f_i(x) from x - c_i (stream_source() decides
// Cell / Wall / Inlet / Outflow), collides, and keeps f*(x). The AA pattern stores that state in
// one array of Q * cells values, in two layouts that alternate:
//
//   layout O ("own, opposite"), after an even number of steps:  slot opp(i) of x holds f*_i(x)
//   layout N ("neighbour, natural"), after an odd number:        slot i of x + c_i holds f*_i(x)
//
// Step from O (PULL): thread x reads f*_i(x - c_i) at (x - c_i, opp(i)), collides, and writes
//   f*_i(x) to (x + c_i, i): every location it writes is one only it has read -> no race.
// Step from N (in place): thread x reads (x, i) = f*_i(x - c_i), collides, writes f*_i(x) to
//   (x, opp(i)).
// Boundaries. A direction i whose source x - c_i is outside (a non-periodic face) has no cell
// to read; the rule value of lattice.hpp (Wall: own f*_opp(i), Outflow: outflow_ghost() of the
// own f*, Inlet: the inflow equilibrium) is what the step must see. Location (x, i) is the one no neighbour reads or
// writes in either layout (its partner cell x - c_i does not exist), so each step stores the rule
// value there and the next step reads it from there: the whole boundary stays local to the cell.
// (The outflow value, outflow_ghost(), needs all Q post-collision populations of the cell: the
// step has them in registers right after collide().)
// Inlet values are never read back: they are the per-step constant `inlet[i]`, so set_flow()
// takes effect at the very next step, as in lbm_cpu.
//
// FP16 storage: shifted populations (lattice.hpp stores f - w) times 2^15 in IEEE half; all
// arithmetic in float. |f - w| < 2 holds far beyond any stable state (the watchdog trips first).
#pragma once

#include <rheo_lbm/lattice.hpp>

#include <cuda_fp16.h>

#include <cstddef>
#include <stdexcept>
#include <string>

namespace rheo::lbm_cuda {

namespace lbm = ::rheo::lbm;

// ---------------------------------------------------------------------------------------------
// Population storage.

template <class S>
struct Storage;

template <>
struct Storage<float> {
  static constexpr const char* name = "fp32";
  RHEO_HD static RHEO_LBM_INLINE float load(const float* p) { return *p; }
  RHEO_HD static RHEO_LBM_INLINE void store(float* p, float v) { *p = v; }
  RHEO_HD static RHEO_LBM_INLINE float round_trip(float v) { return v; }  // load(store(v))
};

template <>
struct Storage<__half> {
  static constexpr const char* name = "fp16";
  static constexpr float kScale = 32768.0f;  // 2^15: exact in both directions
  static constexpr float kInverseScale = 1.0f / 32768.0f;
  RHEO_HD static RHEO_LBM_INLINE float load(const __half* p) { return __half2float(*p) * kInverseScale; }
  RHEO_HD static RHEO_LBM_INLINE void store(__half* p, float v) { *p = __float2half_rn(v * kScale); }
  RHEO_HD static RHEO_LBM_INLINE float round_trip(float v) { return __half2float(__float2half_rn(v * kScale)) * kInverseScale; }
};

// ---------------------------------------------------------------------------------------------
// Everything one step needs, passed to the kernel by value (it lands in the constant bank).

// How the step kernel's threads of a plane map to cells and forms (both take every cell once and
// give it a form bit-identical to the others; step_impl.cuh):
//   RowAligned: thread p < nx (ny-2) of an interior plane takes cell p of rows 1..ny-2 in the
//     interior form (the threads at x = 0 and nx - 1 compute it too but store nothing: their
//     cells are rim threads'), the rest of the plane's threads take the rim (rows y = 0, ny - 1,
//     then the x-edge cells) in the rim forms (x-edge, general), inline.
//   WarpVote: thread p takes plane cell p; a warp whose 32 cells are all interior runs the
//     interior form, else the x-edge (y-z-interior) or the general form for the whole warp (session 3's
//     mapping, the rim forms out of line).
//   WarpVoteInline: WarpVote with the general forms inline in the step kernel (session 3's
//     kernel): no call, parameters from the constant bank, at the price of the general forms'
//     registers in the kernel's allocation.
//   ZColumns: each thread takes one (x, y) of RowAligned's plane mapping and a run of planes
//     (blockIdx.y: a chunk of z); in interior rows it issues the loads of its next plane's cell
//     before the collision of the current one (update_column()), so every warp keeps loads in
//     flight while it computes, instead of waiting for its 19 loads once per cell.
// (A packed mapping, interior cells row by row from x = 1, ran at 0.64 of copy in FP32 on the
// H100 against 0.83 aligned: every warp's accesses straddled sectors.)
enum class StepMapping : unsigned { RowAligned = 0, WarpVote = 1, WarpVoteInline = 2, ZColumns = 3 };
inline constexpr unsigned kStepMappings = 4;
constexpr const char* mapping_name(StepMapping m) {
  return m == StepMapping::RowAligned       ? "row_aligned"
         : m == StepMapping::WarpVote       ? "warp_vote"
         : m == StepMapping::WarpVoteInline ? "warp_vote_inline"
                                            : "z_columns";
}

// A box of cells [lo, hi) per axis (empty when some hi <= lo): the region of a split step
// (rheo::FluidSolver::step_outside; step_impl.cuh). Each cell's update reads and writes only
// locations no other cell's update of the same step touches (above), so a step may run as the
// cells outside the region, then those inside, bitwise equal to one launch over all, provided each
// cell runs the same machine code both ways: the region pass is the same step kernel (same mapping,
// budget and launch geometry, hence the same form per cell) with the skip inverted, launched over
// the blocks that hold the region's cells (step_region_blocks()). (On the host the forms are
// bitwise each other; on the GPU nothing promises that: nvcc contracts multiply-adds into FMAs per
// function body, and the interior and general forms are different code.)
struct StepRegion {
  int lo[3] = {0, 0, 0};
  int hi[3] = {0, 0, 0};
};

RHEO_HD RHEO_LBM_INLINE bool in_step_region(const StepRegion& r, int x, int y, int z) {
  return x >= r.lo[0] && x < r.hi[0] && y >= r.lo[1] && y < r.hi[1] && z >= r.lo[2] && z < r.hi[2];
}

template <class S>
struct StepArgs {
  S* f = nullptr;               // Q * cells populations, component i at f + i * cells
  const float* force = nullptr;  // 3 * cells, lattice force density (read when FORCE)
  float* density = nullptr;      // cells: lattice density rho (1 = reference)
  float* velocity = nullptr;     // 3 * cells: force-corrected velocity, lattice units
  unsigned cells = 0;
  unsigned nx_magic = 0;         // plane_divisor_magic(box.n[0]): the step kernel's row division
  bool all_fields = false;       // write density/velocity of every cell (else boundary cells only)
  // Thread mapping of the step kernel (StepMapping, step_impl.cuh); the same cells and results.
  StepMapping mapping = StepMapping::RowAligned;
  lbm::BoxBoundary box{};
  lbm::CollisionParams collision{};
  float inlet[27] = {};          // shifted equilibrium at (rho 1, inflow velocity)
  // Split step: region_pass false: the step kernel skips the cells of `region` (empty: none);
  // true: it updates only the cells of `region`. block_x0 / plane0: the launch's first block of a
  // plane and first plane (a region pass launches only the blocks that hold region cells; 0 else).
  StepRegion region{};
  bool region_pass = false;
  unsigned block_x0 = 0;
  int plane0 = 0;
  // The interior form's per-direction base pointers (set_interior_bases(), on the host): the
  // location direction i gathers from / scatters to is base[i] + cell. Layout O (PULL): gather
  // f + opp(i) n - (c_i . (1, nx, nxy)), scatter f + i n + (c_i . (1, nx, nxy)); layout N: f + i n
  // both. In the constant bank they make each address one IMAD.WIDE (SASS: the offsets computed
  // per thread cost ~60 uniform and move instructions in the FP16 pull form).
  S* pull_gather[27] = {};
  S* pull_scatter[27] = {};
  S* own_slot[27] = {};
  // 4 * edge_fields_count(box): density, then the 3 velocity components of the x-face cells of
  // interior rows, written there instead of density/velocity by a step without all_fields
  // (null: in place; on_x_face_of_interior_row(), edge_fields_in()). Last, so that the other
  // members keep their constant-bank offsets (the kernels without the buffer keep their SASS).
  float* edge_fields = nullptr;
  // The absorbing layer for the branch-free form (sponge_extra_tau_from_table(),
  // set_sponge_layer() on the host): per axis the pads of the distance to the low / high face,
  // and the increment by distance. After edge_fields, for the same reason.
  int sponge_lo[3] = {}, sponge_hi[3] = {};
  float sponge_ramp_table[lbm::kMaxSpongeCells + 1] = {};
};

// Whether the step kernel leaves cell (x, y, z) to the other pass of a split step.
template <class S>
RHEO_HD RHEO_LBM_INLINE bool skips_cell(const StepArgs<S>& a, int x, int y, int z) {
  return in_step_region(a.region, x, y, z) != a.region_pass;
}

// Sources of the Q directions of cell (x, y, z): kind and the linear index of the (wrapped)
// source cell, meaningful when the kind is Cell.
template <class VS>
struct CellSources {
  lbm::Source kind[VS::Q];
  unsigned index[VS::Q];
};

template <class VS>
RHEO_HD RHEO_LBM_INLINE void find_sources(const lbm::BoxBoundary& box, int x, int y, int z,
                                          CellSources<VS>& s) {
  const unsigned nx = unsigned(box.n[0]), ny = unsigned(box.n[1]);
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    int sx = 0, sy = 0, sz = 0;
    s.kind[i] = lbm::stream_source(box, x, y, z, VS::c(i, 0), VS::c(i, 1), VS::c(i, 2), sx, sy, sz);
    s.index[i] = unsigned(sx) + nx * (unsigned(sy) + ny * unsigned(sz));
  }
}

// ghost[i] = outflow_ghost() of the post-collision populations fstar for every direction whose
// source lies beyond an outflow face (what lbm_cpu computes from the stored f* at the next
// step); other entries are left 0. Interior cells skip it with one uniform branch.
template <class VS>
RHEO_HD RHEO_LBM_INLINE void outflow_values(const lbm::BoxBoundary& box, int x, int y, int z,
                                            const CellSources<VS>& src, const float fstar[VS::Q],
                                            float ghost[VS::Q]) {
  bool any = false;
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    ghost[i] = 0.0f;
    any = any || src.kind[i] == lbm::Source::Outflow;
  }
  if (!any) return;
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i)
    if (src.kind[i] == lbm::Source::Outflow) ghost[i] = lbm::outflow_ghost<VS, float>(box, x, y, z, i, fstar);
}

// ---------------------------------------------------------------------------------------------
// The step of one cell, in three forms that compute bit-identical results:
//  * update_cell_interior(): the cell and all its Q neighbours lie inside the box (no face rule,
//    no wrap). Addresses are the cell index -/+ a per-direction constant (c_x + nx (c_y + ny c_z),
//    32-bit), no source kinds, no ghost; the absorbing layer only where a cheap distance test says
//    it is non-zero. This is what almost every cell of a large box runs.
//  * update_cell_general(): any cell; the face rule of each direction follows from six per-axis
//    links (cell_links()), the same precedence as stream_source().
//  * update_cell_x_edge(): cells whose y and z neighbours all exist without wrapping (the x-edge
//    cells of interior rows): the interior form with the x faces' rules patched in.
// The GPU kernel picks the interior form for a whole warp when all its 32 cells are interior (one
// vote, no divergence); the host loop of the tests picks it per cell (is_interior()). Both must
// agree with the pull step of lattice.hpp bit for bit, which tests/test_aa_pattern.cpp checks.

// True when every neighbour x + c (|c_a| <= 1) lies inside the box without wrapping.
RHEO_HD RHEO_LBM_INLINE bool is_interior(const lbm::BoxBoundary& box, int x, int y, int z) {
  return x >= 1 && x + 1 < box.n[0] && y >= 1 && y + 1 < box.n[1] && z >= 1 && z + 1 < box.n[2];
}

// The same along y and z only.
RHEO_HD RHEO_LBM_INLINE bool is_yz_interior(const lbm::BoxBoundary& box, int y, int z) {
  return y >= 1 && y + 1 < box.n[1] && z >= 1 && z + 1 < box.n[2];
}

// The x-face cells of interior rows: y and z neighbours all inside, x = 0 or nx - 1 on a
// non-periodic x face. A step that does not write every cell's fields (StepArgs::all_fields false)
// writes their state (density, velocity) to StepArgs::edge_fields, index edge_fields_index(), and
// the fields kernel copies it over when a consumer asks. Written in place, each such cell's four
// values are lone 4-byte pieces of 32-byte sectors that no other cell writes in that mode (session
// 12, H200: periodic x faces with open y and z faces ran 11% faster than the open box in FP32 and
// FP16, as fast as the periodic box, whatever the x faces' rule; likely a DRAM read-modify-write
// per partial sector). In the edge buffer consecutive rows' cells are neighbours: H100, 256^3
// FP32 16,369 -> 17,418 MLUPS, FP16 25,484 -> 27,499.
RHEO_HD RHEO_LBM_INLINE bool on_x_face_of_interior_row(const lbm::BoxBoundary& box, int x, int y, int z) {
  return is_yz_interior(box, y, z) && ((x == 0 && box.face[0] != lbm::FaceKind::Periodic) ||
                                       (x + 1 == box.n[0] && box.face[1] != lbm::FaceKind::Periodic));
}
RHEO_HD RHEO_LBM_INLINE unsigned edge_fields_count(const lbm::BoxBoundary& box) {
  return 2u * unsigned(box.n[1]) * unsigned(box.n[2]);
}
RHEO_HD RHEO_LBM_INLINE unsigned edge_fields_index(const lbm::BoxBoundary& box, int x, int y, int z) {
  return (unsigned(z) * unsigned(box.n[1]) + unsigned(y)) * 2u + (x == 0 ? 0u : 1u);
}

// False when the cell is certainly outside the absorbing layer (sponge_tau_increment() is then
// exactly 0): farther than sponge_cells from every open face.
RHEO_HD RHEO_LBM_INLINE bool may_be_in_sponge(const lbm::BoxBoundary& box, const lbm::CollisionParams& p,
                                              int x, int y, int z) {
  if (p.sponge_cells <= 0) return false;
  const int c[3] = {x, y, z};
  bool near = false;
  RHEO_UNROLL
  for (int a = 0; a < 3; ++a) {
    const lbm::FaceKind lo = box.face[2 * a], hi = box.face[2 * a + 1];
    const bool lo_open = lo == lbm::FaceKind::Inlet || lo == lbm::FaceKind::Outflow;
    const bool hi_open = hi == lbm::FaceKind::Inlet || hi == lbm::FaceKind::Outflow;
    near = near || (lo_open && c[a] < p.sponge_cells) || (hi_open && box.n[a] - 1 - c[a] < p.sponge_cells);
  }
  return near;
}

RHEO_HD RHEO_LBM_INLINE float sponge_extra_tau(const lbm::BoxBoundary& box, const lbm::CollisionParams& p,
                                               int x, int y, int z) {
  return may_be_in_sponge(box, p, x, y, z) ? lbm::sponge_tau_increment(box, p, x, y, z) : 0.0f;
}

// The same value without a branch, from the host's tables (set_sponge_layer()): the distance to
// the nearest open face is min(sponge_cells, c_a + sponge_lo[a], sponge_hi[a] - c_a) (a closed
// face's pad puts it at sponge_cells or beyond), the increment sponge_ramp_table[d] (lattice.hpp's
// sponge_ramp(), 0 from sponge_cells on): bit for bit sponge_tau_increment() everywhere
// (AaPattern.BranchFreeSpongeIsTheLatticeIncrement). ~15 SASS instructions in every warp (the
// pads are constant-bank operands of six VIADDMNMX; the table load is uniform in the warps outside
// the layer and replays per distinct distance in the others) against may_be_in_sponge()'s ~70 in
// every warp plus the increment's ~50 (a division) in the warps near an open face (a third of the
// interior warps of the 256^3 open box), all branches: the FP16 interior form 871 -> 766.
template <class S>
RHEO_HD RHEO_LBM_INLINE float sponge_extra_tau_from_table(const StepArgs<S>& a, int x, int y, int z) {
  const int c[3] = {x, y, z};
  int d = a.collision.sponge_cells;
  RHEO_UNROLL
  for (int k = 0; k < 3; ++k) {
    const int lo = c[k] + a.sponge_lo[k], hi = a.sponge_hi[k] - c[k];
    d = lo < d ? lo : d;
    d = hi < d ? hi : d;
  }
  return a.sponge_ramp_table[d];
}

// Fills StepArgs' absorbing-layer tables from box and collision (call after setting those).
template <class S>
void set_sponge_layer(StepArgs<S>& a) {
  const int cells = a.collision.sponge_cells;
  if (cells < 0 || cells > lbm::kMaxSpongeCells)
    throw std::out_of_range("lbm_cuda: sponge_cells " + std::to_string(cells) + " outside [0, " +
                            std::to_string(lbm::kMaxSpongeCells) + "]");
  for (int k = 0; k < 3; ++k) {
    const bool lo_open = lbm::is_open_face(a.box.face[2 * k]), hi_open = lbm::is_open_face(a.box.face[2 * k + 1]);
    a.sponge_lo[k] = lo_open ? 0 : cells;
    a.sponge_hi[k] = a.box.n[k] - 1 + (hi_open ? 0 : cells);
  }
  for (int d = 0; d <= lbm::kMaxSpongeCells; ++d)
    a.sponge_ramp_table[d] = d < cells ? lbm::sponge_ramp(a.collision, d) : 0.0f;
}

// Which step kernels read the absorbing layer from the table (sponge_extra_tau_from_table()),
// and where the interior form takes it: per kernel the faster of the two forms on the H100
// (PERFORMANCE.md "Session 13", run C: 194db4b, the table in every FP16 kernel, against 0ed4ad0,
// may_be_in_sponge() everywhere, same card). The table wins where the step does the most
// arithmetic per byte: D3Q27 FP16 +10.0% (17,125 -> 18,831 MLUPS at 256^3), D3Q19 FP16 with the
// force field +2.6% (paper grid + force + fields 18,539 -> 19,018). It loses in the D3Q19 FP16
// kernels without force field (256^3 open box -0.6%, paper grid -1.3%, periodic box -2.7%),
// although their interior form runs 766 SASS instructions instead of 871 and the H200 measured
// +1.6% (session 13 runs A, B): at 0.70 of the H100's copy rate the schedule of the loads decides,
// not the issue count. Those kernels and all FP32 kernels keep may_be_in_sponge(), after the
// conversions of the loaded populations (their SASS is 0ed4ad0's). In the D3Q27 FP16 interior form
// without force field the table goes before the conversions (the form run C measured).
RHEO_HD constexpr bool sponge_table_in(bool fp16, bool force, int q) { return fp16 && (force || q != 19); }
RHEO_HD constexpr bool sponge_before_conversion_in(bool fp16, bool force, int q) {
  return sponge_table_in(fp16, force, q) && !force;
}

template <class VS, class S, bool FORCE>
RHEO_HD RHEO_LBM_INLINE float sponge_extra_tau_for(const StepArgs<S>& a, int x, int y, int z) {
  if constexpr (sponge_table_in(sizeof(S) == 2, FORCE, VS::Q))
    return sponge_extra_tau_from_table(a, x, y, z);
  else
    return sponge_extra_tau(a.box, a.collision, x, y, z);
}

// Element offset, relative to slot 0 of an interior cell x, of the location direction i gathers
// from ((x - c_i, opp(i)) in layout O, (x, i) in layout N) and of the one it scatters to
// ((x + c_i, i), resp. (x, opp(i))). For i > 0 both are in [n - nxy - nx - 1, Q n): non-negative
// (n >= 3 nxy when interior cells exist), so 32-bit unsigned offsets, zero-extended, are exact.
template <class VS, bool PULL>
RHEO_HD RHEO_LBM_INLINE unsigned gather_offset(int i, unsigned n, unsigned nx, unsigned nxy) {
  const unsigned neighbour = unsigned(VS::c(i, 0)) + unsigned(VS::c(i, 1)) * nx + unsigned(VS::c(i, 2)) * nxy;
  return PULL ? unsigned(lbm::opposite(i)) * n - neighbour : unsigned(i) * n;
}
template <class VS, bool PULL>
RHEO_HD RHEO_LBM_INLINE unsigned scatter_offset(int i, unsigned n, unsigned nx, unsigned nxy) {
  const unsigned neighbour = unsigned(VS::c(i, 0)) + unsigned(VS::c(i, 1)) * nx + unsigned(VS::c(i, 2)) * nxy;
  return PULL ? unsigned(i) * n + neighbour : unsigned(i) * n;
}

// Fills StepArgs' interior base pointers from f, cells and box (call after setting those), which
// the interior and the x-edge forms use. A box with fewer than 3 cells along y or z keeps them
// null (neither form runs there; the offsets assume n >= 3 nxy).
template <class VS, class S>
void set_interior_bases(StepArgs<S>& a) {
  if (a.box.n[1] < 3 || a.box.n[2] < 3) return;  // no cell with all y and z neighbours
  const unsigned n = a.cells, nx = unsigned(a.box.n[0]), nxy = nx * unsigned(a.box.n[1]);
  for (int i = 0; i < VS::Q; ++i) {
    a.pull_gather[i] = a.f + gather_offset<VS, true>(i, n, nx, nxy);
    a.pull_scatter[i] = a.f + scatter_offset<VS, true>(i, n, nx, nxy);
    a.own_slot[i] = a.f + gather_offset<VS, false>(i, n, nx, nxy);
  }
}

// Base pointer of direction i for the gather (SCATTER false) or the scatter of the interior form.
// A host caller that did not set_interior_bases() (a test building StepArgs by hand) gets the same
// pointer computed here; the device always reads the table.
template <class VS, bool PULL, bool SCATTER, class S>
RHEO_HD RHEO_LBM_INLINE S* interior_base(const StepArgs<S>& a, int i) {
#ifndef __CUDA_ARCH__
  if (a.own_slot[0] == nullptr) {
    const unsigned n = a.cells, nx = unsigned(a.box.n[0]), nxy = nx * unsigned(a.box.n[1]);
    return a.f + (SCATTER ? scatter_offset<VS, PULL>(i, n, nx, nxy) : gather_offset<VS, PULL>(i, n, nx, nxy));
  }
#endif
  return PULL ? (SCATTER ? a.pull_scatter[i] : a.pull_gather[i]) : a.own_slot[i];
}

// Density and force-corrected velocity of an interior cell after a step, from its post-collision
// populations: collision keeps the density and adds F to the momentum exactly (BGK, TRT and the
// regularized model of lattice.hpp alike), so u = (sum c f* - F/2) / rho with the step's force.
template <class VS>
RHEO_HD RHEO_LBM_INLINE void moments_after_step(const float fstar[VS::Q], float fx, float fy, float fz,
                                                float& rho, float& ux, float& uy, float& uz) {
  float drho, jx, jy, jz;
  lbm::moments<VS>(fstar, drho, jx, jy, jz);
  // j* = j + F, so j + F/2 = j* - F/2: velocity_from_moments with -F.
  lbm::velocity_from_moments(drho, jx, jy, jz, -fx, -fy, -fz, ux, uy, uz);
  rho = drho + 1.0f;
}

// The fields of a cell without a face rule, written by a step that writes every cell's fields:
// from its post-collision populations as stored (rounded to the storage type), exactly what
// launch_fields() computes on demand, so the fields have the same bits either way (a consumer
// that starts reading fields mid-run, or the conformance suite's reset-twice comparison, sees no
// rounding-level jump). Cells with a face rule write collide()'s state in both modes.
template <class VS, class S>
RHEO_HD RHEO_LBM_INLINE void write_fields_from_post_collision(const StepArgs<S>& a, unsigned cell, const float f[VS::Q],
                                                              float fx, float fy, float fz) {
  float stored[VS::Q];
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) stored[i] = Storage<S>::round_trip(f[i]);
  float rho, ux, uy, uz;
  moments_after_step<VS>(stored, fx, fy, fz, rho, ux, uy, uz);
  const std::size_t n = a.cells;
  a.density[cell] = rho;
  a.velocity[cell] = ux;
  a.velocity[n + cell] = uy;
  a.velocity[2 * n + cell] = uz;
}

// Which step kernels use the edge buffer (the others write every boundary cell in place). Session
// 12 (PERFORMANCE.md "Session 12", run D, H200, same card): D3Q19 without force field, open box
// 256^3 FP32 21,407 -> 22,815 MLUPS (+6.6%), FP16 30,593 -> 31,947 (+4.4%), paper grid +6.2% /
// +4.7%; with the force field +2.4% at 256^3 but -2.3% (FP32) and -1.2% (FP16) with the fields
// written every step (the coupled configuration, where the buffer is unused: the kernels' code
// moved, SASS spills 24 -> 60 bytes), D3Q27 FP32 -4.8%: those keep the fields in place.
RHEO_HD constexpr bool edge_fields_in(int q, bool force) { return q == 19 && !force; }

// The fields of a cell with a face rule in a kernel that uses the edge buffer (edge_fields_in();
// the others write them in place, inline: through this function even the in-place stores changed
// those kernels' SASS): collide()'s state, every step (the stored populations lack the directions
// its rules replace). EDGE: the caller knows the cell is y-z-interior (the x-edge forms); else the
// test is made here. To the edge buffer when on_x_face_of_interior_row() and the step does not
// write every cell's fields.
template <bool EDGE, class S>
RHEO_HD RHEO_LBM_INLINE void write_boundary_fields(const StepArgs<S>& a, unsigned cell, int x, int y, int z,
                                                   const lbm::CellState<float>& state) {
  float* rho = a.density;
  float* u = a.velocity;
  std::size_t at = cell, n = a.cells;
  if (!a.all_fields && a.edge_fields != nullptr && (EDGE || is_yz_interior(a.box, y, z))) {
    n = edge_fields_count(a.box);
    at = edge_fields_index(a.box, x, y, z);
    rho = a.edge_fields;
    u = a.edge_fields + n;
  }
  rho[at] = state.drho + 1.0f;
  u[at] = state.ux;
  u[n + at] = state.uy;
  u[2 * n + at] = state.uz;
}

// What a fields pass (on demand) does for a cell with a face rule: an x-face cell of an interior
// row takes its state from the edge buffer when the last step wrote it there (the caller passes
// edge_fields null otherwise); the others' fields were written by the step itself.
template <class S>
RHEO_HD RHEO_LBM_INLINE void copy_edge_fields(const StepArgs<S>& a, unsigned cell, int x, int y, int z) {
  if (a.edge_fields == nullptr || !on_x_face_of_interior_row(a.box, x, y, z)) return;
  const std::size_t n = a.cells, e = edge_fields_count(a.box), at = edge_fields_index(a.box, x, y, z);
  a.density[cell] = a.edge_fields[at];
  a.velocity[cell] = a.edge_fields[e + at];
  a.velocity[n + cell] = a.edge_fields[2 * e + at];
  a.velocity[2 * n + cell] = a.edge_fields[3 * e + at];
}

// The value unchanged, but opaque to the device compiler's common-subexpression elimination.
RHEO_HD RHEO_LBM_INLINE unsigned opaque_index(unsigned v) {
#ifdef __CUDA_ARCH__
  asm volatile("" : "+r"(v));
#endif
  return v;
}

// The interior form in two halves, so that a thread can issue the loads of its next cell before
// the collision of the current one (the ZColumns mapping, update_column()): load_interior() reads
// the Q populations in storage format (and the force), finish_interior() converts, collides,
// writes the fields and scatters. update_cell_interior() is the two back to back: the same
// operations on the same values in every mapping.
template <class VS, class S, bool FORCE>
struct InteriorLoads {
  S f[VS::Q];
  float force[FORCE ? 3 : 1];
};

template <class VS, class S, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void load_interior(const StepArgs<S>& a, unsigned cell, InteriorLoads<VS, S, FORCE>& l) {
  // Addresses: a per-direction base pointer from the constant bank (StepArgs::pull_gather, ...)
  // plus the cell index. Interior cells only, so every address lies inside the array.
  // PULL reads f*_i(x - c_i) at (x - c_i, opp(i)); in place reads (x, i).
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) l.f[i] = interior_base<VS, PULL, false>(a, i)[cell];
  if (FORCE) {
    const std::size_t n = a.cells;
    l.force[0] = a.force[cell];
    l.force[1] = a.force[n + cell];
    l.force[2] = a.force[2 * n + cell];
  }
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void finish_interior(const StepArgs<S>& a, unsigned cell, int x, int y, int z,
                                             const InteriorLoads<VS, S, FORCE>& l, bool store = true) {
  constexpr int Q = VS::Q;
  using St = Storage<S>;
  // The absorbing layer first or after the conversions: in source order is where ptxas schedules
  // it (sponge_before_conversion_in(); the same value either way).
  constexpr bool kSpongeFirst = sponge_before_conversion_in(sizeof(S) == 2, FORCE, Q);
  float tau_extra = 0.0f;
  if constexpr (kSpongeFirst) tau_extra = sponge_extra_tau_for<VS, S, FORCE>(a, x, y, z);
  float f[Q];
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) f[i] = St::load(&l.f[i]);
  const float fx = FORCE ? l.force[0] : 0.0f;
  const float fy = FORCE ? l.force[FORCE ? 1 : 0] : 0.0f;
  const float fz = FORCE ? l.force[FORCE ? 2 : 0] : 0.0f;
  if constexpr (!kSpongeFirst) tau_extra = sponge_extra_tau_for<VS, S, FORCE>(a, x, y, z);
  (void)lbm::collide<VS, M, LES, FORCE>(f, fx, fy, fz, a.collision, tau_extra);
  if (a.all_fields && store) write_fields_from_post_collision<VS, S>(a, cell, f, fx, fy, fz);

  // Scatter: PULL writes f*_i(x) to (x + c_i, i); in place writes f*_opp(i)(x) to (x, i). The
  // addresses are formed anew from an opaque copy of the cell index: left to itself the compiler
  // keeps the gather's 19 64-bit addresses live across collide() (SASS, CUDA 13.0: 80 bytes of
  // spills in the FP16 interior form at 72 registers, 16 in FP32 at 80); one IMAD.WIDE per store
  // is cheaper. `store` false (a RowAligned thread whose cell is a rim thread's): no store at all.
  const unsigned scatter_cell = opaque_index(cell);
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i)
    if (store) St::store(interior_base<VS, PULL, true>(a, i) + scatter_cell, PULL ? f[i] : f[lbm::opposite(i)]);
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_cell_interior(const StepArgs<S>& a, unsigned cell, int x, int y, int z,
                                                  bool store = true) {
  InteriorLoads<VS, S, FORCE> l;
  load_interior<VS, S, FORCE, PULL>(a, cell, l);
  finish_interior<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z, l, store);
}

// Per-axis links of a cell: the linear offset to its neighbour below / above along each axis
// (wrapped across a periodic face), and where that neighbour does not exist the rank of the
// face's rule (0: it exists; 1 outflow, 2 inlet, 3 wall: stream_source()'s precedence, the
// strongest rule of the faces a direction crosses wins).
struct CellLinks {
  unsigned below[3], above[3];
  int rank_below[3], rank_above[3];
};

RHEO_HD RHEO_LBM_INLINE int face_rank(lbm::FaceKind k) {
  return k == lbm::FaceKind::Wall ? 3 : (k == lbm::FaceKind::Inlet ? 2 : (k == lbm::FaceKind::Outflow ? 1 : 0));
}

// YZ_INTERIOR: the caller knows the y and z neighbours exist (is_yz_interior()); their links are
// then the plain strides and their ranks 0 (constants the compiler folds into every direction).
template <bool YZ_INTERIOR>
RHEO_HD RHEO_LBM_INLINE CellLinks cell_links(const lbm::BoxBoundary& box, int x, int y, int z) {
  const int p[3] = {x, y, z};
  const unsigned stride[3] = {1u, unsigned(box.n[0]), unsigned(box.n[0]) * unsigned(box.n[1])};
  CellLinks l;
  RHEO_UNROLL
  for (int a = 0; a < 3; ++a) {
    if (YZ_INTERIOR && a > 0) {
      l.below[a] = 0u - stride[a];
      l.above[a] = stride[a];
      l.rank_below[a] = 0;
      l.rank_above[a] = 0;
      continue;
    }
    const unsigned wrap = unsigned(box.n[a] - 1) * stride[a];
    const lbm::FaceKind lo = box.face[2 * a], hi = box.face[2 * a + 1];
    l.below[a] = 0u - stride[a];
    l.rank_below[a] = 0;
    if (p[a] == 0) {
      l.below[a] = lo == lbm::FaceKind::Periodic ? wrap : 0u;
      l.rank_below[a] = face_rank(lo);
    }
    l.above[a] = stride[a];
    l.rank_above[a] = 0;
    if (p[a] == box.n[a] - 1) {
      l.above[a] = hi == lbm::FaceKind::Periodic ? 0u - wrap : 0u;
      l.rank_above[a] = face_rank(hi);
    }
  }
  return l;
}

// Offset of the source x - c_i of direction i (meaningful when its rank is 0), and its rank.
template <class VS>
RHEO_HD RHEO_LBM_INLINE unsigned source_offset(const CellLinks& l, int i) {
  unsigned off = 0;
  RHEO_UNROLL
  for (int a = 0; a < 3; ++a) {
    if (VS::c(i, a) > 0) off += l.below[a];
    if (VS::c(i, a) < 0) off += l.above[a];
  }
  return off;
}

template <class VS>
RHEO_HD RHEO_LBM_INLINE int source_rank(const CellLinks& l, int i) {
  int r = 0;
  RHEO_UNROLL
  for (int a = 0; a < 3; ++a) {
    if (VS::c(i, a) > 0) r = r > l.rank_below[a] ? r : l.rank_below[a];
    if (VS::c(i, a) < 0) r = r > l.rank_above[a] ? r : l.rank_above[a];
  }
  return r;
}

constexpr int kRankCell = 0, kRankOutflow = 1, kRankInlet = 2;

// outflow_ghost_from_velocity() with the crossed faces read from the cell's links instead of its
// coordinates and the box: direction i's source lies beyond an outflow face along axis a exactly
// when c_ia > 0 and the link below is an outflow rank, or c_ia < 0 and the one above is. The same
// clamps in the same order, so the same bits (tests/test_aa_pattern.cpp); per direction a few
// compile-time-selected compares instead of the coordinate tests against the box's six face kinds.
template <class VS>
RHEO_HD RHEO_LBM_INLINE float outflow_ghost_from_links(const CellLinks& l, int i, const float own_u[3]) {
  float u[3] = {own_u[0], own_u[1], own_u[2]};
  RHEO_UNROLL
  for (int a = 0; a < 3; ++a) {
    if (VS::c(i, a) > 0 && l.rank_below[a] == kRankOutflow) u[a] = lbm::lattice_min(u[a], 0.0f);
    if (VS::c(i, a) < 0 && l.rank_above[a] == kRankOutflow) u[a] = lbm::lattice_max(u[a], 0.0f);
  }
  return lbm::outflow_ghost_of_clamped<VS, float>(i, u);
}

// Which outflow ghost the general form computes (the same bits either way): from the links
// (outflow_ghost_from_links()) or from the coordinates (lbm::outflow_ghost_from_velocity()).
// Session 12 (H100, PERFORMANCE.md "Session 12", runs A): from the links the general segment of
// the FP32 pull kernel has 20% fewer SASS instructions and the paper grid (4% of its cells on the
// z faces) gains 0.9-1.7% (FP32 15,582 -> 15,808 MLUPS, + force + fields 14,207 -> 14,329, FP16
// + force + fields 18,096 -> 18,399); but every kernel's interior path is rescheduled with it
// (SASS), and the FP32 kernel with force field fell 1.0% at 256^3 (15,511 -> 15,353: below
// issue 4's 15,500), D3Q27 2.8%: those keep the coordinates.
RHEO_HD constexpr bool outflow_ghost_from_links_in(int q, bool fp16, bool force) { return q == 19 && (fp16 || !force); }

// The update of any cell. PULL: the state is in layout O (an even number of steps done), else N.
// YZ_INTERIOR: the caller knows the y and z neighbours exist (is_yz_interior()): their links are
// constants (cell_links()), only x is resolved per cell. (update_cell_x_edge() is the leaner form
// for such cells; this one stays for the kernel where it measured faster, kernels.hpp.)
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL, bool YZ_INTERIOR = false>
RHEO_HD RHEO_LBM_INLINE void update_cell_general(const StepArgs<S>& a, unsigned cell, int x, int y, int z) {
  constexpr int Q = VS::Q;
  using St = Storage<S>;
  const std::size_t n = a.cells;
  const CellLinks links = cell_links<YZ_INTERIOR>(a.box, x, y, z);

  // Gather. One load per direction, its address chosen without branches; a direction without a
  // source cell reads the cell's own slot (the rule value the previous step left there: wall or
  // outflow), an inlet direction takes the constant instead.
  float f[Q];
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const int rank = source_rank<VS>(links, i);
    const std::size_t at = (PULL && rank == kRankCell)
                               ? std::size_t(lbm::opposite(i)) * n + (cell + source_offset<VS>(links, i))
                               : std::size_t(i) * n + cell;
    const float v = St::load(a.f + at);
    f[i] = rank == kRankInlet ? a.inlet[i] : v;
  }

  float fx = 0.0f, fy = 0.0f, fz = 0.0f;
  if (FORCE) {
    fx = a.force[cell];
    fy = a.force[n + cell];
    fz = a.force[2 * n + cell];
  }
  const float tau_extra = sponge_extra_tau_for<VS, S, FORCE>(a, x, y, z);
  const lbm::CellState<float> state = lbm::collide<VS, M, LES, FORCE>(f, fx, fy, fz, a.collision, tau_extra);

  bool boundary = false;
  RHEO_UNROLL
  for (int ax = 0; ax < 3; ++ax) boundary = boundary || links.rank_below[ax] != 0 || links.rank_above[ax] != 0;
  if (boundary) {
    if constexpr (edge_fields_in(Q, FORCE)) {
      write_boundary_fields<YZ_INTERIOR>(a, cell, x, y, z, state);
    } else {
      a.density[cell] = state.drho + 1.0f;
      a.velocity[cell] = state.ux;
      a.velocity[n + cell] = state.uy;
      a.velocity[2 * n + cell] = state.uz;
    }
  } else if (a.all_fields) {
    write_fields_from_post_collision<VS, S>(a, cell, f, fx, fy, fz);
  }

  // The outflow rule value of each direction whose source lies beyond an outflow face: what
  // lbm_cpu computes from the stored f* at the next step (outflow_ghost(), its velocity once).
  bool any_outflow = false;
  RHEO_UNROLL
  for (int ax = 0; ax < 3; ++ax)
    any_outflow = any_outflow || links.rank_below[ax] == kRankOutflow || links.rank_above[ax] == kRankOutflow;
  float own_u[3] = {0.0f, 0.0f, 0.0f};
  if (any_outflow) lbm::outflow_velocity<VS, float>(f, own_u);

  // Scatter. The value for the own slot i of a boundary direction is the rule value the next
  // step must read: Outflow -> outflow_ghost() of this cell's post-collision populations,
  // Wall -> f*_opp(i) (Inlet: anything; it is never read).
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const int o = lbm::opposite(i);
    const int rank_i = source_rank<VS>(links, i);
    float own_slot_value = f[o];
    if (rank_i == kRankOutflow) {
      if constexpr (outflow_ghost_from_links_in(Q, sizeof(S) == 2, FORCE))
        own_slot_value = outflow_ghost_from_links<VS>(links, i, own_u);
      else
        own_slot_value = lbm::outflow_ghost_from_velocity<VS, float>(a.box, x, y, z, i, own_u);
    }
    if (PULL) {
      // f*_i(x) goes to (x + c_i, i): x + c_i is the source of direction opp(i).
      if (source_rank<VS>(links, o) == kRankCell)
        St::store(a.f + std::size_t(i) * n + (cell + source_offset<VS>(links, o)), f[i]);
      if (rank_i != kRankCell) St::store(a.f + std::size_t(i) * n + cell, own_slot_value);
    } else {
      // In place: slot i of x receives f*_opp(i)(x) (layout O), or the rule value at a face.
      St::store(a.f + std::size_t(i) * n + cell, own_slot_value);
    }
  }
}

// The update of a cell whose y and z neighbours all exist without wrapping (is_yz_interior()),
// at any x: the interior form with the x faces' rules patched in per direction, for the x-edge
// cells of interior rows (in the warp-vote mappings the warps at each row's ends, a quarter of all
// warps on 256-wide rows, run it for all 32 cells). Only x can cross a face and the face kinds are
// uniform, so a direction costs a select or two over the interior form instead of the general
// form's per-axis links (ncu, H100: the general form's version of this ran 891 warp instructions
// in a periodic box and ~1,125 with open faces against the interior form's 542). Values as
// update_cell_general() (tests/test_aa_pattern.cpp: both bitwise the pull step of lattice.hpp).
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_cell_x_edge(const StepArgs<S>& a, unsigned cell, int x, int y, int z) {
  constexpr int Q = VS::Q;
  using St = Storage<S>;
  const unsigned nx = unsigned(a.box.n[0]);
  const lbm::FaceKind lo = a.box.face[0], hi = a.box.face[1];
  const bool at_lo = x == 0, at_hi = unsigned(x) + 1 == nx;
  // The rule rank of a direction whose source (or scatter target) lies beyond the low / high x
  // face: 0 where the cell is not on that face or the face is periodic (then it wraps by nx).
  const int rank_lo = at_lo ? face_rank(lo) : kRankCell, rank_hi = at_hi ? face_rank(hi) : kRankCell;
  const unsigned wrap_lo = at_lo && lo == lbm::FaceKind::Periodic ? nx : 0u;
  const unsigned wrap_hi = at_hi && hi == lbm::FaceKind::Periodic ? nx : 0u;
  const auto source_rank_of = [&](int i) {
    return VS::c(i, 0) > 0 ? rank_lo : (VS::c(i, 0) < 0 ? rank_hi : kRankCell);
  };

  // Gather: PULL reads (x - c_i, opp(i)), wrapped across a periodic x face; a rule direction reads
  // its own slot (x, i) (wall, outflow: the value the previous step left there), an inlet one the
  // constant. In place reads (x, i) for every direction, as the interior form does.
  float f[Q];
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const int rank = source_rank_of(i);
    unsigned source = cell;
    if (VS::c(i, 0) > 0) source += wrap_lo;
    if (VS::c(i, 0) < 0) source -= wrap_hi;
    const S* at = PULL && rank == kRankCell ? interior_base<VS, true, false>(a, i) + source
                                            : interior_base<VS, false, false>(a, i) + cell;
    const float v = St::load(at);
    f[i] = rank == kRankInlet ? a.inlet[i] : v;
  }

  float fx = 0.0f, fy = 0.0f, fz = 0.0f;
  if (FORCE) {
    const std::size_t n = a.cells;
    fx = a.force[cell];
    fy = a.force[n + cell];
    fz = a.force[2 * n + cell];
  }
  const float tau_extra = sponge_extra_tau_for<VS, S, FORCE>(a, x, y, z);
  const lbm::CellState<float> state = lbm::collide<VS, M, LES, FORCE>(f, fx, fy, fz, a.collision, tau_extra);

  if (rank_lo != kRankCell || rank_hi != kRankCell) {
    if constexpr (edge_fields_in(Q, FORCE)) {
      write_boundary_fields<true>(a, cell, x, y, z, state);
    } else {
      const std::size_t n = a.cells;
      a.density[cell] = state.drho + 1.0f;
      a.velocity[cell] = state.ux;
      a.velocity[n + cell] = state.uy;
      a.velocity[2 * n + cell] = state.uz;
    }
  } else if (a.all_fields) {
    write_fields_from_post_collision<VS, S>(a, cell, f, fx, fy, fz);
  }

  // Outflow rule values (outflow_ghost_from_velocity()): the cell's velocity with its x component
  // clamped to point out of the face the direction's source lies beyond.
  float u_lo[3] = {0.0f, 0.0f, 0.0f}, u_hi[3] = {0.0f, 0.0f, 0.0f};
  if (rank_lo == kRankOutflow || rank_hi == kRankOutflow) {
    lbm::outflow_velocity<VS, float>(f, u_lo);
    u_hi[0] = lbm::lattice_max(u_lo[0], 0.0f);
    u_hi[1] = u_lo[1];
    u_hi[2] = u_lo[2];
    u_lo[0] = lbm::lattice_min(u_lo[0], 0.0f);
  }

  // Scatter: PULL writes f*_i(x) to (x + c_i, i) where that cell exists (wrapped across a
  // periodic face), and the rule value to (x, i) for a rule direction; in place writes (x, i).
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const int o = lbm::opposite(i);
    const int rank_i = source_rank_of(i);
    float own_slot_value = f[o];
    if (rank_i == kRankOutflow) own_slot_value = lbm::outflow_ghost_of_clamped<VS, float>(i, VS::c(i, 0) > 0 ? u_lo : u_hi);
    S* own = interior_base<VS, false, false>(a, i) + cell;
    if (PULL) {
      unsigned target = cell;
      if (VS::c(i, 0) > 0) target -= wrap_hi;
      if (VS::c(i, 0) < 0) target += wrap_lo;
      if (source_rank_of(o) == kRankCell) St::store(interior_base<VS, true, true>(a, i) + target, f[i]);
      if (rank_i != kRankCell) St::store(own, own_slot_value);
    } else {
      St::store(own, own_slot_value);
    }
  }
}

// Coordinates of a linear cell index.
RHEO_HD RHEO_LBM_INLINE void cell_coordinates(const lbm::BoxBoundary& box, unsigned cell, int& x, int& y, int& z) {
  const unsigned nx = unsigned(box.n[0]), ny = unsigned(box.n[1]);
  const unsigned row = cell / nx;
  x = int(cell - row * nx);
  y = int(row % ny);
  z = int(row / ny);
}

// Which form a host loop runs (the GPU kernel decides per warp). ZColumns: the host loop runs the
// ZColumns kernel's threads (update_column()) warp by warp, chunk by chunk.
// YzGeneral: Auto with the general form's y-z-interior version on the x-edge cells (the FP32
// warp-vote kernel without force field runs it there, kernels.hpp x_edge_form_in_vote_warps()).
enum class CellPath { Auto, GeneralOnly, ZColumns, YzGeneral };

// The form a cell gets when its whole warp qualifies (the host loop: when the cell does).
enum class CellForm { Interior, YzInterior, General };

RHEO_HD RHEO_LBM_INLINE CellForm cell_form(const lbm::BoxBoundary& box, int x, int y, int z) {
  if (is_interior(box, x, y, z)) return CellForm::Interior;
  return is_yz_interior(box, y, z) ? CellForm::YzInterior : CellForm::General;
}

// p = q d + r with 0 <= r < d, without a division per thread: q from the high half of p m with
// m = floor((2^32 - 1) / d) (the same for every thread of a launch: the step kernel takes it
// from StepArgs::nx_magic, computed on the host), which is q or q - 1 for p < 2^24 (the deficit
// is below 2 p / 2^32 < 1), fixed by one remainder test. The plugin refuses planes of 2^24 cells
// or more.
RHEO_HD constexpr unsigned plane_divisor_magic(unsigned d) { return 0xffffffffu / d; }
RHEO_HD RHEO_LBM_INLINE void divide_plane_index(unsigned p, unsigned d, unsigned m, int& r_out, int& q_out) {
#ifdef __CUDA_ARCH__
  unsigned q = __umulhi(p, m);
#else
  unsigned q = unsigned((static_cast<unsigned long long>(p) * m) >> 32);
#endif
  unsigned r = p - q * d;
  if (r >= d) {
    ++q;
    r -= d;
  }
  r_out = int(r);
  q_out = int(q);
}
RHEO_HD RHEO_LBM_INLINE void divide_plane_index(unsigned p, unsigned d, int& r_out, int& q_out) {
  divide_plane_index(p, d, plane_divisor_magic(d), r_out, q_out);
}

// The pieces of the step kernel's RowAligned mapping (step_impl.cuh), called there in its own
// branch order. In a plane with interior cells (1 <= z <= nz - 2, nx, ny >= 3): thread p < nx (ny-2)
// takes cell x = p mod nx of row y = 1 + p / nx, its plane-linear position, so warps start where
// rows do (sector-aligned when 32 divides nx); the threads at x = 0 and nx - 1 return at once.
// The next 2 nx threads take the rows y = 0 and y = ny - 1, the last 2 (ny - 2) the x-edge cells
// x = 0 and nx - 1 of the interior rows. Every cell is taken by exactly one thread
// (map_row_aligned_thread() composes the pieces for tests/test_aa_pattern.cpp, which checks that
// and the forms). The planes z = 0 and nz - 1 go row by row, general form.
RHEO_HD RHEO_LBM_INLINE bool plane_has_interior(const lbm::BoxBoundary& box, int z) {
  return box.n[0] >= 3 && box.n[1] >= 3 && z >= 1 && z + 1 < box.n[2];
}
RHEO_HD RHEO_LBM_INLINE unsigned interior_row_threads(const lbm::BoxBoundary& box) {
  return unsigned(box.n[0]) * unsigned(box.n[1] - 2);
}
// Threads the launch gives each plane (the most any plane needs).
RHEO_HD RHEO_LBM_INLINE unsigned plane_threads(const lbm::BoxBoundary& box, StepMapping mapping) {
  const unsigned nxy = unsigned(box.n[0]) * unsigned(box.n[1]);
  const bool any_interior = box.n[0] >= 3 && box.n[1] >= 3 && box.n[2] >= 3;
  return nxy + (mapping == StepMapping::RowAligned && any_interior ? 2u * unsigned(box.n[1] - 2) : 0u);
}
// Rim thread e = p - interior_row_threads(): true for the x-edge cells of interior rows (the
// x-edge form), false for the rows y = 0 and ny - 1 (general form).
RHEO_HD RHEO_LBM_INLINE bool rim_thread_cell(const lbm::BoxBoundary& box, unsigned e, int& x, int& y) {
  const unsigned nx = unsigned(box.n[0]);
  if (e >= 2 * nx) {
    e -= 2 * nx;
    y = 1 + int(e >> 1);
    x = (e & 1u) ? int(nx) - 1 : 0;
    return true;
  }
  y = e < nx ? 0 : box.n[1] - 1;
  x = int(e < nx ? e : e - nx);
  return false;
}

// The cell and form of thread p of plane z in the RowAligned mapping; false: no cell.
RHEO_HD RHEO_LBM_INLINE bool map_row_aligned_thread(const lbm::BoxBoundary& box, unsigned p, int z, int& x, int& y,
                                                    CellForm& form) {
  if (p >= plane_threads(box, StepMapping::RowAligned)) return false;
  const unsigned nx = unsigned(box.n[0]);
  if (!plane_has_interior(box, z)) {
    if (p >= nx * unsigned(box.n[1])) return false;
    divide_plane_index(p, nx, x, y);
    form = CellForm::General;
    return true;
  }
  const unsigned rows = interior_row_threads(box);
  if (p < rows) {
    divide_plane_index(p, nx, x, y);
    ++y;
    form = CellForm::Interior;
    return x >= 1 && x + 1 < box.n[0];
  }
  form = rim_thread_cell(box, p - rows, x, y) ? CellForm::YzInterior : CellForm::General;
  return true;
}

// The ZColumns mapping (step_impl.cuh): thread p of a launch plane takes the column (x, y) that
// RowAligned gives thread p of an interior plane (where nx, ny >= 3: interior rows first, x-edge
// threads own nothing there, then the rim), for the planes [z_begin, z_end) of its block's chunk
// of z. Without interior rows (nx or ny < 3) thread p takes plane cell p. in_rows: the thread's
// column lies in an interior row (the interior form runs there for 1 <= z <= nz - 2).
RHEO_HD RHEO_LBM_INLINE bool column_has_rows(const lbm::BoxBoundary& box) { return box.n[0] >= 3 && box.n[1] >= 3; }
RHEO_HD RHEO_LBM_INLINE unsigned column_plane_threads(const lbm::BoxBoundary& box) {
  const unsigned nxy = unsigned(box.n[0]) * unsigned(box.n[1]);
  return nxy + (column_has_rows(box) ? 2u * unsigned(box.n[1] - 2) : 0u);
}
RHEO_HD RHEO_LBM_INLINE bool column_thread_cell(const lbm::BoxBoundary& box, unsigned p, unsigned nx_magic, int& x,
                                                int& y, bool& in_rows) {
  const unsigned nx = unsigned(box.n[0]);
  in_rows = false;
  x = 0;
  y = 0;
  if (p >= column_plane_threads(box)) return false;
  if (!column_has_rows(box)) {
    divide_plane_index(p, nx, nx_magic, x, y);
    return true;
  }
  const unsigned rows = interior_row_threads(box);
  if (p < rows) {
    divide_plane_index(p, nx, nx_magic, x, y);
    ++y;
    in_rows = true;
    return true;
  }
  (void)rim_thread_cell(box, p - rows, x, y);
  return true;
}

// Number of z chunks (blockIdx.y) of the ZColumns launch for `planes` planes per thread, and the
// planes [z_begin, z_end) of chunk k (chunks of equal size to within one plane).
RHEO_HD RHEO_LBM_INLINE unsigned column_chunks(int nz, unsigned planes) {
  const unsigned p = planes == 0 ? 1u : planes;
  return (unsigned(nz) + p - 1) / p;
}
RHEO_HD RHEO_LBM_INLINE void column_chunk_planes(int nz, unsigned chunks, unsigned k, int& z_begin, int& z_end) {
  z_begin = int(k * unsigned(nz) / chunks);
  z_end = int((k + 1) * unsigned(nz) / chunks);
}

// Out-of-line forms for the few cells of a column that are not interior: their registers stay out
// of the pipelined interior loop's allocation (on the host: ordinary functions).
#if defined(__CUDACC__)
#define RHEO_LBM_CUDA_NOINLINE __noinline__
#else
#define RHEO_LBM_CUDA_NOINLINE
#endif
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_CUDA_NOINLINE void update_cell_general_out_of_line(const StepArgs<S>& a, unsigned cell, int x, int y,
                                                                    int z) {
  update_cell_general<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
}
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_CUDA_NOINLINE void update_cell_x_edge_out_of_line(const StepArgs<S>& a, unsigned cell, int x, int y,
                                                                   int z) {
  update_cell_x_edge<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
}
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_CUDA_NOINLINE void update_cell_interior_out_of_line(const StepArgs<S>& a, unsigned cell, int x, int y,
                                                                     int z) {
  update_cell_interior<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
}

// One ZColumns thread: the cells (x, y, z), z in [z_begin, z_end), that column_thread_cell() gave
// it, each in the form the tests check (interior exactly on interior cells, the y-z form on the
// x-edge cells of interior rows and planes, the general form elsewhere), skipping the split step's
// region. warp_in_rows: all 32 threads of the warp have in_rows (a vote on the GPU: the pipelined
// loop then runs under a warp-uniform branch, see step_impl.cuh). The pipelined loop issues the
// next cell's loads before the current cell's collision and stores: each cell's update reads and
// writes only locations no other cell's update of this step touches (AA pattern), so the order of
// the two cells' accesses does not matter. x-edge threads of interior rows run it with their stores
// off (their cells are rim threads').
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_column(const StepArgs<S>& a, int x, int y, bool in_rows, bool warp_in_rows,
                                           int z_begin, int z_end) {
  const int nx = a.box.n[0], nz = a.box.n[2];
  const unsigned nxy = unsigned(nx) * unsigned(a.box.n[1]);
  const unsigned column = unsigned(y) * unsigned(nx) + unsigned(x);
  const bool x_interior = x >= 1 && x + 2 <= nx;
  // Planes with interior cells in this chunk: [zi0, zi1).
  const int zi0 = z_begin > 1 ? z_begin : 1;
  const int zi1 = zi0 > (z_end < nz - 1 ? z_end : nz - 1) ? zi0 : (z_end < nz - 1 ? z_end : nz - 1);
  const int first_end = zi0 < z_end ? zi0 : z_end;
  // In an interior row the x-edge cells are rim threads' (also in the planes z = 0, nz - 1).
  const bool owns = !in_rows || x_interior;
  for (int z = z_begin; z < first_end; ++z)
    if (owns && !skips_cell(a, x, y, z))
      update_cell_general_out_of_line<VS, S, M, LES, FORCE, PULL>(a, column + unsigned(z) * nxy, x, y, z);
  if (warp_in_rows) {
    if (zi0 < zi1) {
      unsigned cell = column + unsigned(zi0) * nxy;
      int z = zi0;
      // One cell: the next one's loads (into `next`), then this one's collision and stores; false
      // after the chunk's last interior plane. Called with the two buffers in turn (no copies).
      const auto cell_step = [&](const InteriorLoads<VS, S, FORCE>& current, InteriorLoads<VS, S, FORCE>& next) {
        const bool more = z + 1 < zi1;
        if (more) load_interior<VS, S, FORCE, PULL>(a, cell + nxy, next);
        finish_interior<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z, current,
                                                    x_interior && !skips_cell(a, x, y, z));
        ++z;
        cell += nxy;
        return more;
      };
      InteriorLoads<VS, S, FORCE> even, odd;
      load_interior<VS, S, FORCE, PULL>(a, cell, even);
      while (cell_step(even, odd) && cell_step(odd, even)) {
      }
    }
  } else {
    // A warp straddling the last interior row's end, a rim thread, or a box without interior rows.
    const bool yz = in_rows ? false : (x == 0 || x == nx - 1) && y >= 1 && y + 2 <= a.box.n[1];
    for (int z = zi0; z < zi1; ++z) {
      if (!owns || skips_cell(a, x, y, z)) continue;
      const unsigned cell = column + unsigned(z) * nxy;
      if (in_rows) update_cell_interior_out_of_line<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
      else if (yz) update_cell_x_edge_out_of_line<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
      else update_cell_general_out_of_line<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
    }
  }
  for (int z = zi1 > first_end ? zi1 : first_end; z < z_end; ++z)
    if (owns && !skips_cell(a, x, y, z))
      update_cell_general_out_of_line<VS, S, M, LES, FORCE, PULL>(a, column + unsigned(z) * nxy, x, y, z);
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_cell_in_form(const StepArgs<S>& a, unsigned cell, int x, int y, int z,
                                                 CellForm form) {
  if (form == CellForm::Interior) update_cell_interior<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
  else if (form == CellForm::YzInterior) update_cell_x_edge<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
  else update_cell_general<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z);
}

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_cell(const StepArgs<S>& a, unsigned cell, CellPath path = CellPath::Auto) {
  int x, y, z;
  cell_coordinates(a.box, cell, x, y, z);
  const CellForm form = path == CellPath::GeneralOnly ? CellForm::General : cell_form(a.box, x, y, z);
  if (path == CellPath::YzGeneral && form == CellForm::YzInterior)
    update_cell_general<VS, S, M, LES, FORCE, PULL, true>(a, cell, x, y, z);
  else
    update_cell_in_form<VS, S, M, LES, FORCE, PULL>(a, cell, x, y, z, form);
}

// Initial state (layout O) from uniform populations feq (shifted): what an update_cell in place
// would have stored had every cell collided to feq.
template <class VS, class S>
RHEO_HD RHEO_LBM_INLINE void init_cell(const StepArgs<S>& a, unsigned cell, const float feq[VS::Q]) {
  const std::size_t n = a.cells;
  const unsigned nx = unsigned(a.box.n[0]), ny = unsigned(a.box.n[1]);
  const unsigned row = cell / nx;
  const int x = int(cell - row * nx);
  const int y = int(row % ny);
  const int z = int(row / ny);
  CellSources<VS> src;
  find_sources<VS>(a.box, x, y, z, src);
  float ghost[VS::Q];
  outflow_values<VS>(a.box, x, y, z, src, feq, ghost);
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    const float v = src.kind[i] == lbm::Source::Outflow ? ghost[i] : feq[lbm::opposite(i)];
    Storage<S>::store(a.f + std::size_t(i) * n + cell, v);
  }
}

// Post-collision populations f*(x) of a cell whose Q directions all come from cells (an interior
// cell: on a boundary some of them are not kept), read from either layout.
template <class VS, class S>
RHEO_HD RHEO_LBM_INLINE void load_post_collision(const S* f, std::size_t n, unsigned cell,
                                                 const CellSources<VS>& src, bool layout_o,
                                                 float out[VS::Q]) {
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    const int o = lbm::opposite(i);
    // Layout O: (x, opp(i)). Layout N: (x + c_i, i), and x + c_i is the source of opp(i).
    const std::size_t at = layout_o ? std::size_t(o) * n + cell : std::size_t(i) * n + src.index[o];
    out[i] = Storage<S>::load(f + at);
  }
}


RHEO_HD RHEO_LBM_INLINE unsigned step_region_cells(const StepRegion& r) {
  const int b[3] = {r.hi[0] - r.lo[0], r.hi[1] - r.lo[1], r.hi[2] - r.lo[2]};
  if (b[0] <= 0 || b[1] <= 0 || b[2] <= 0) return 0u;
  return unsigned(b[0]) * unsigned(b[1]) * unsigned(b[2]);
}

// The blocks [first, end) of a plane (of a ZColumns launch plane) whose threads own the cells of a
// non-empty region `r` (within the lattice) under `mapping`, blocks of `block` threads. WarpVote(Inline):
// thread p = y nx + x. RowAligned and ZColumns: interior-row threads p = (y - 1) nx + x first, then
// the rim threads (rows y = 0, ny - 1 and the x-edge cells), and planes without interior cells go
// p = y nx + x: from row max(lo_y - 1, 0) on, to row hi_y, or to the plane's end when the region
// touches a rim (tests/test_box_split.cpp checks every region cell's thread falls inside).
RHEO_HD RHEO_LBM_INLINE void step_region_blocks(const lbm::BoxBoundary& box, StepMapping mapping, const StepRegion& r,
                                                unsigned block, unsigned& first, unsigned& end) {
  const unsigned nx = unsigned(box.n[0]);
  const unsigned threads = mapping == StepMapping::ZColumns ? column_plane_threads(box) : plane_threads(box, mapping);
  const bool vote = mapping == StepMapping::WarpVote || mapping == StepMapping::WarpVoteInline;
  const bool rim = r.lo[0] == 0 || r.hi[0] == box.n[0] || r.lo[1] == 0 || r.hi[1] == box.n[1];
  const unsigned p_first = (vote ? unsigned(r.lo[1]) : unsigned(r.lo[1] > 0 ? r.lo[1] - 1 : 0)) * nx;
  unsigned p_end = rim && !vote ? threads : unsigned(r.hi[1]) * nx;
  if (p_end > threads) p_end = threads;
  first = p_first / block;
  end = (p_end + block - 1) / block;
}

}  // namespace rheo::lbm_cuda
