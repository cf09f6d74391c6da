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
};

template <>
struct Storage<__half> {
  static constexpr const char* name = "fp16";
  static constexpr float kScale = 32768.0f;  // 2^15: exact in both directions
  static constexpr float kInverseScale = 1.0f / 32768.0f;
  RHEO_HD static RHEO_LBM_INLINE float load(const __half* p) { return __half2float(*p) * kInverseScale; }
  RHEO_HD static RHEO_LBM_INLINE void store(__half* p, float v) { *p = __float2half_rn(v * kScale); }
};

// ---------------------------------------------------------------------------------------------
// Everything one step needs, passed to the kernel by value (it lands in the constant bank).

template <class S>
struct StepArgs {
  S* f = nullptr;               // Q * cells populations, component i at f + i * cells
  const float* force = nullptr;  // 3 * cells, lattice force density (read when FORCE)
  float* density = nullptr;      // cells: lattice density rho (1 = reference)
  float* velocity = nullptr;     // 3 * cells: force-corrected velocity, lattice units
  unsigned cells = 0;
  bool all_fields = false;       // write density/velocity of every cell (else boundary cells only)
  lbm::BoxBoundary box{};
  lbm::CollisionParams collision{};
  float inlet[27] = {};          // shifted equilibrium at (rho 1, inflow velocity)
};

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

// The update of one cell. PULL: the state is in layout O (an even number of steps done), else N.
template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE, bool PULL>
RHEO_HD RHEO_LBM_INLINE void update_cell(const StepArgs<S>& a, unsigned cell) {
  constexpr int Q = VS::Q;
  using St = Storage<S>;
  const std::size_t n = a.cells;
  const unsigned nx = unsigned(a.box.n[0]), ny = unsigned(a.box.n[1]);
  const unsigned row = cell / nx;
  const int x = int(cell - row * nx);
  const int y = int(row % ny);
  const int z = int(row / ny);

  CellSources<VS> src;
  find_sources<VS>(a.box, x, y, z, src);

  // Gather. One load per direction, its address chosen without branches; an inlet direction
  // takes the constant instead (its load is a harmless read of the cell's own slot).
  float f[Q];
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const bool from_cell = src.kind[i] == lbm::Source::Cell;
    const std::size_t at = (PULL && from_cell)
                               ? std::size_t(lbm::opposite(i)) * n + src.index[i]
                               : std::size_t(i) * n + cell;
    const float v = St::load(a.f + at);
    f[i] = src.kind[i] == lbm::Source::Inlet ? a.inlet[i] : v;
  }

  float fx = 0.0f, fy = 0.0f, fz = 0.0f;
  if (FORCE) {
    fx = a.force[cell];
    fy = a.force[n + cell];
    fz = a.force[2 * n + cell];
  }

  // The absorbing layer at open faces: extra relaxation time from the cell's position.
  const float tau_extra = lbm::sponge_tau_increment(a.box, a.collision, x, y, z);
  const lbm::CellState<float> state = lbm::collide<VS, M, LES, FORCE>(f, fx, fy, fz, a.collision, tau_extra);

  bool boundary = false;
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) boundary = boundary || src.kind[i] != lbm::Source::Cell;
  if (a.all_fields || boundary) {
    a.density[cell] = state.drho + 1.0f;
    a.velocity[cell] = state.ux;
    a.velocity[n + cell] = state.uy;
    a.velocity[2 * n + cell] = state.uz;
  }

  // Scatter. The value for the own slot i of a boundary direction is the rule value the next
  // step must read: Outflow -> outflow_ghost() of this cell's post-collision populations,
  // Wall -> f*_opp(i) (Inlet: anything; it is never read).
  float ghost[Q];
  outflow_values<VS>(a.box, x, y, z, src, f, ghost);
  RHEO_UNROLL
  for (int i = 0; i < Q; ++i) {
    const int o = lbm::opposite(i);
    const float own_slot_value = src.kind[i] == lbm::Source::Outflow ? ghost[i] : f[o];
    if (PULL) {
      // f*_i(x) goes to (x + c_i, i): x + c_i is the source of direction opp(i).
      if (src.kind[o] == lbm::Source::Cell) St::store(a.f + std::size_t(i) * n + src.index[o], f[i]);
      if (src.kind[i] != lbm::Source::Cell) St::store(a.f + std::size_t(i) * n + cell, own_slot_value);
    } else {
      // In place: slot i of x receives f*_opp(i)(x) (layout O), or the rule value at a face.
      St::store(a.f + std::size_t(i) * n + cell, own_slot_value);
    }
  }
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

}  // namespace rheo::lbm_cuda
