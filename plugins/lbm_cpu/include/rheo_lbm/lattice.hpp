// The lattice-Boltzmann math shared by lbm_cpu and lbm_cuda: velocity sets, equilibrium,
// collision (BGK, TRT, regularized; optional Smagorinsky LES), Guo forcing and the per-face
// boundary rules. Included unchanged by host code and by CUDA device code: no std:: containers,
// no exceptions, no Eigen, no dynamic memory; every function is RHEO_HD inline.
//
// Conventions (both backends rely on them):
//  * Lattice units: dx = dt = 1, reference density 1, c_s^2 = 1/3.
//  * Populations are stored SHIFTED by their weight: fs_i = f_i - w_i (FluidX3D's "DDF shifting").
//    At rest fs is ~1e-3 instead of ~0.3, so float32 keeps ~3 more significant digits in the
//    deviations that carry the flow. Density is kept as drho = rho - 1 = sum_i fs_i for the same
//    reason. Every function below takes and returns shifted populations.
//  * Velocity order (both sets): 0 rest; then opposite pairs (2k-1, 2k), so opposite(i) is a bit
//    flip; 1..6 faces, 7..18 edges, 19..26 corners (D3Q27 only).
//  * Forcing (Guo, Zheng & Shi 2002): F is a force density in lattice units; the macroscopic
//    velocity is the force-corrected u = (sum_i c_i f_i + F/2) / rho, which is what collide()
//    reports and what the solver exposes.
//  * A backend's step for one cell is: gather the Q incoming populations (streaming + boundary,
//    see stream_source()), call collide() on them in registers, write Q post-collision values.
//    All boundary rules read only constants or the cell's OWN stored post-collision populations,
//    never a neighbour's, so a fused collide-stream-boundary kernel with in-place streaming
//    (AA pattern or esoteric pull) needs no extra synchronisation at the faces.
//
// Cost per cell, D3Q19, counted in the lbm_cpu AVX-512 build (GCC 12; FMA = 2 flops; loads,
// stores, shuffles not counted): BGK 268 flops; BGK + Smagorinsky 333 flops + 2 sqrt + 1 div
// (the LES costs ~65 flops, 25%); BGK + Smagorinsky + Guo forcing 486; TRT + Smagorinsky +
// forcing 579; regularized + Smagorinsky + forcing 565. At ~170 B of traffic per cell the step
// is memory-bound on both backends (see the lbm_cpu README).
#pragma once

#if defined(__CUDACC__)
#define RHEO_HD __host__ __device__
#define RHEO_LBM_INLINE __forceinline__
#define RHEO_UNROLL _Pragma("unroll")
#elif defined(__clang__)
#define RHEO_HD
#define RHEO_LBM_INLINE inline __attribute__((always_inline))
#define RHEO_UNROLL _Pragma("unroll")
#elif defined(__GNUC__)
#define RHEO_HD
#define RHEO_LBM_INLINE inline __attribute__((always_inline))
#define RHEO_UNROLL _Pragma("GCC unroll 32")
#else
#define RHEO_HD
#define RHEO_LBM_INLINE inline
#define RHEO_UNROLL
#endif

#include <math.h>

namespace rheo::lbm {

// ---------------------------------------------------------------------------------------------
// Velocity sets. Tables are local constexpr arrays inside constexpr functions, so they are legal
// in device code (no host-only static storage); with unrolled loops every lookup folds to a
// constant.

struct D3Q19 {
  static constexpr int Q = 19;
  static constexpr const char* name = "D3Q19";
  RHEO_HD static constexpr int c(int i, int axis) {
    constexpr signed char t[19][3] = {
        {0, 0, 0},  {1, 0, 0},   {-1, 0, 0}, {0, 1, 0},  {0, -1, 0}, {0, 0, 1},  {0, 0, -1},
        {1, 1, 0},  {-1, -1, 0}, {1, 0, 1},  {-1, 0, -1}, {0, 1, 1},  {0, -1, -1}, {1, -1, 0},
        {-1, 1, 0}, {1, 0, -1},  {-1, 0, 1}, {0, 1, -1}, {0, -1, 1}};
    return t[i][axis];
  }
  RHEO_HD static constexpr float w(int i) {
    return i == 0 ? 1.0f / 3.0f : (i < 7 ? 1.0f / 18.0f : 1.0f / 36.0f);
  }
};

struct D3Q27 {
  static constexpr int Q = 27;
  static constexpr const char* name = "D3Q27";
  RHEO_HD static constexpr int c(int i, int axis) {
    constexpr signed char t[27][3] = {
        {0, 0, 0},   {1, 0, 0},   {-1, 0, 0},  {0, 1, 0},   {0, -1, 0},  {0, 0, 1},   {0, 0, -1},
        {1, 1, 0},   {-1, -1, 0}, {1, 0, 1},   {-1, 0, -1}, {0, 1, 1},   {0, -1, -1}, {1, -1, 0},
        {-1, 1, 0},  {1, 0, -1},  {-1, 0, 1},  {0, 1, -1},  {0, -1, 1},  {1, 1, 1},   {-1, -1, -1},
        {1, 1, -1},  {-1, -1, 1}, {1, -1, 1},  {-1, 1, -1}, {-1, 1, 1},  {1, -1, -1}};
    return t[i][axis];
  }
  RHEO_HD static constexpr float w(int i) {
    return i == 0 ? 8.0f / 27.0f
                  : (i < 7 ? 2.0f / 27.0f : (i < 19 ? 1.0f / 54.0f : 1.0f / 216.0f));
  }
};

// Opposite direction: pairs (2k-1, 2k) in both sets.
RHEO_HD constexpr int opposite(int i) { return i == 0 ? 0 : ((i & 1) ? i + 1 : i - 1); }

// ---------------------------------------------------------------------------------------------
// Choices shared with the parameter struct (rheo_lbm/params.hpp).

enum class VelocitySetKind : int { D3Q19 = 0, D3Q27 = 1 };
enum class CollisionModel : int { BGK = 0, TRT = 1, Regularized = 2 };
enum class LesModel : int { None = 0, Smagorinsky = 1 };

// What a face of the box does, after `auto` has been resolved against the flow direction.
enum class FaceKind : int {
  Periodic = 0,  // wraps to the opposite face (both faces of an axis must be periodic)
  Inlet = 1,     // incoming populations = equilibrium at (rho = 1, inflow velocity)
  Outflow = 2,   // zero-gradient velocity, ambient pressure: ghost at equilibrium (rho = 1, the cell's own u)
  Wall = 3       // no-slip half-way bounce-back: wall half a cell outside the last node
};

// Face order everywhere: x_min, x_max, y_min, y_max, z_min, z_max (index 2 * axis + side).
struct BoxBoundary {
  int n[3];          // cells per axis
  FaceKind face[6];  // resolved kinds
};

// Where population i of cell (x, y, z) comes from when streaming (pull: from x - c_i).
enum class Source : int {
  Cell = 0,     // stored post-collision population i of cell (sx, sy, sz) (wrapped if periodic)
  Wall = 1,     // own stored post-collision population opposite(i)  (half-way bounce-back)
  Inlet = 2,    // the inflow equilibrium value of direction i (a constant per step)
  Outflow = 3,  // outflow_ghost(): equilibrium at rho = 1 and the velocity of the cell's own
                // stored post-collision populations
};

// When the source lies outside across several faces (edges, corners) the strongest rule wins:
// Wall > Inlet > Outflow. Periodic axes wrap and are never "outside".
RHEO_HD RHEO_LBM_INLINE Source stream_source(const BoxBoundary& b, int x, int y, int z, int cx,
                                             int cy, int cz, int& sx, int& sy, int& sz) {
  int s[3] = {x - cx, y - cy, z - cz};
  int worst = -1;  // -1: inside; else the FaceKind value with the highest priority
  for (int a = 0; a < 3; ++a) {
    int side = -1;
    if (s[a] < 0) side = 0;
    else if (s[a] >= b.n[a]) side = 1;
    if (side < 0) continue;
    const FaceKind k = b.face[2 * a + side];
    if (k == FaceKind::Periodic) {
      s[a] = side == 0 ? s[a] + b.n[a] : s[a] - b.n[a];
      continue;
    }
    const int rank = k == FaceKind::Wall ? 3 : (k == FaceKind::Inlet ? 2 : 1);
    if (rank > worst) worst = rank;
  }
  sx = s[0];
  sy = s[1];
  sz = s[2];
  if (worst == 3) return Source::Wall;
  if (worst == 2) return Source::Inlet;
  if (worst == 1) return Source::Outflow;
  return Source::Cell;
}

// ---------------------------------------------------------------------------------------------
// Small helpers: sums over c components in {-1, 0, 1} without multiplying by 0 (x * 0 cannot be
// folded in IEEE arithmetic; selects can, since c is a compile-time constant after unrolling).

RHEO_HD RHEO_LBM_INLINE float lattice_sqrt(float x) { return sqrtf(x); }
// Exactly the x86 minps / maxps semantics, so SIMD backends match lane by lane.
RHEO_HD RHEO_LBM_INLINE float lattice_min(float a, float b) { return a < b ? a : b; }
RHEO_HD RHEO_LBM_INLINE float lattice_max(float a, float b) { return a > b ? a : b; }

template <class T>
RHEO_HD RHEO_LBM_INLINE T signed_term(int c, const T& v) {
  return c > 0 ? v : (c < 0 ? -v : T(0.0f));
}

template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE T c_dot(int i, const T& vx, const T& vy, const T& vz) {
  return signed_term(VS::c(i, 0), vx) + signed_term(VS::c(i, 1), vy) + signed_term(VS::c(i, 2), vz);
}

// ---------------------------------------------------------------------------------------------
// Equilibrium, second order, shifted:  feq_i - w_i = w_i (drho + rho (3 cu + 4.5 cu^2 - 1.5 u^2)).

template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE void equilibrium(const T& drho, const T& ux, const T& uy, const T& uz,
                                         T feq[VS::Q]) {
  const T rho = drho + T(1.0f);
  const T usq15 = T(1.5f) * (ux * ux + uy * uy + uz * uz);
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    const T cu = c_dot<VS>(i, ux, uy, uz);
    feq[i] = T(VS::w(i)) * (drho + rho * (T(3.0f) * cu + T(4.5f) * cu * cu - usq15));
  }
}

// Density deviation and momentum of shifted populations (sum_i w_i = 1, sum_i w_i c_i = 0).
template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE void moments(const T f[VS::Q], T& drho, T& jx, T& jy, T& jz) {
  T r = T(0.0f), mx = T(0.0f), my = T(0.0f), mz = T(0.0f);
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    r = r + f[i];
    mx = mx + signed_term(VS::c(i, 0), f[i]);
    my = my + signed_term(VS::c(i, 1), f[i]);
    mz = mz + signed_term(VS::c(i, 2), f[i]);
  }
  drho = r;
  jx = mx;
  jy = my;
  jz = mz;
}

// Force-corrected velocity u = (j + F/2) / rho.
template <class T>
RHEO_HD RHEO_LBM_INLINE void velocity_from_moments(const T& drho, const T& jx, const T& jy,
                                                   const T& jz, const T& fx, const T& fy,
                                                   const T& fz, T& ux, T& uy, T& uz) {
  const T inv_rho = T(1.0f) / (drho + T(1.0f));
  ux = (jx + T(0.5f) * fx) * inv_rho;
  uy = (jy + T(0.5f) * fy) * inv_rho;
  uz = (jz + T(0.5f) * fz) * inv_rho;
}

// The incoming population i of cell (x, y, z) whose source lies beyond an outflow face: the
// ghost cell outside is at equilibrium with the reference density (rho = 1: ambient pressure)
// and the velocity u* = sum c f* / rho* of the cell's OWN stored post-collision populations
// `own` (shifted): zero gradient of velocity, fixed pressure. Two measured reasons for this
// form (lbm_cpu README): copying f*_i itself feeds its non-equilibrium part back every step and
// diverges at tau -> 1/2; a floating density lets a disturbed domain settle to another uniform
// state (rho, u) instead of the inflow. A velocity component pointing INTO the box through the
// face is set to 0: a zero-gradient face that lets fluid back in at its own speed feeds eddies
// through it without bound (the "backflow" instability). Local, so in-place streaming needs no
// extra synchronisation.
// The two halves of outflow_ghost(), for backends that compute the cell's velocity once and
// resolve several populations with it.
template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE void outflow_velocity(const T own[VS::Q], T u[3]) {
  T drho, jx, jy, jz;
  moments<VS>(own, drho, jx, jy, jz);
  const T inv_rho = T(1.0f) / (drho + T(1.0f));
  u[0] = jx * inv_rho;
  u[1] = jy * inv_rho;
  u[2] = jz * inv_rho;
}

// The ghost of direction i from the velocity already clamped per crossed outflow face (below).
template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE T outflow_ghost_of_clamped(int i, const T u[3]) {
  const T cu = c_dot<VS>(i, u[0], u[1], u[2]);
  return T(VS::w(i)) * (T(3.0f) * cu + T(4.5f) * cu * cu - T(1.5f) * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]));
}

// Along each axis whose outflow face direction i's source lies beyond, only outgoing velocity is
// kept (no inflow through an outflow face).
template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE T outflow_ghost_from_velocity(const BoxBoundary& b, int x, int y, int z, int i,
                                                      const T own_u[3]) {
  T u[3] = {own_u[0], own_u[1], own_u[2]};
  const int p[3] = {x, y, z};
  for (int a = 0; a < 3; ++a) {
    const int s = p[a] - VS::c(i, a);
    if (s < 0 && b.face[2 * a] == FaceKind::Outflow) u[a] = lattice_min(u[a], T(0.0f));
    if (s >= b.n[a] && b.face[2 * a + 1] == FaceKind::Outflow) u[a] = lattice_max(u[a], T(0.0f));
  }
  return outflow_ghost_of_clamped<VS>(i, u);
}

template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE T outflow_ghost(const BoxBoundary& b, int x, int y, int z, int i, const T own[VS::Q]) {
  T u[3];
  outflow_velocity<VS>(own, u);
  return outflow_ghost_from_velocity<VS>(b, x, y, z, i, u);
}

// ---------------------------------------------------------------------------------------------
// Collision.

// Per-run constants of the collision, computed once on the host (make_collision_params()).
struct CollisionParams {
  float tau = 1.0f;             // molecular relaxation time: nu = (tau - 1/2) / 3
  float trt_magic = 0.1875f;    // TRT Lambda = (tau+ - 1/2)(tau- - 1/2); 3/16 puts bounce-back walls exactly half-way
  float smagorinsky_c2 = 0.0f;  // C_s^2 (filter width = 1 cell); 0 turns LES off
  // Absorbing layer at the open (inlet, outflow) faces: tau rises by up to sponge_tau over the
  // last sponge_cells cells (sponge_tau_increment()). 0 cells: off.
  int sponge_cells = 0;
  float sponge_tau = 0.0f;
};

RHEO_HD inline CollisionParams make_collision_params(float tau, float trt_magic, float smagorinsky_c) {
  CollisionParams p;
  p.tau = tau;
  p.trt_magic = trt_magic;
  p.smagorinsky_c2 = smagorinsky_c * smagorinsky_c;
  return p;
}

// Non-equilibrium momentum flux Pi = sum_i c_i c_i (f_i - feq_i) + (u F + F u) / 2; the force
// term removes the forcing's contribution, so Pi is the viscous stress: Pi = -2 rho c_s^2 tau S.
// Order: xx, yy, zz, xy, xz, yz.
template <class VS, class T>
RHEO_HD RHEO_LBM_INLINE void nonequilibrium_stress(const T f[VS::Q], const T feq[VS::Q],
                                                   const T& ux, const T& uy, const T& uz,
                                                   const T& fx, const T& fy, const T& fz,
                                                   T pi[6]) {
  T xx = T(0.0f), yy = T(0.0f), zz = T(0.0f), xy = T(0.0f), xz = T(0.0f), yz = T(0.0f);
  RHEO_UNROLL
  for (int i = 0; i < VS::Q; ++i) {
    const int cx = VS::c(i, 0), cy = VS::c(i, 1), cz = VS::c(i, 2);
    if (cx == 0 && cy == 0 && cz == 0) continue;
    const T d = f[i] - feq[i];
    if (cx != 0) xx = xx + d;
    if (cy != 0) yy = yy + d;
    if (cz != 0) zz = zz + d;
    xy = xy + signed_term(cx * cy, d);
    xz = xz + signed_term(cx * cz, d);
    yz = yz + signed_term(cy * cz, d);
  }
  pi[0] = xx + ux * fx;
  pi[1] = yy + uy * fy;
  pi[2] = zz + uz * fz;
  pi[3] = xy + T(0.5f) * (ux * fy + uy * fx);
  pi[4] = xz + T(0.5f) * (ux * fz + uz * fx);
  pi[5] = yz + T(0.5f) * (uy * fz + uz * fy);
}

// Extra relaxation time of cell (x, y, z) in the absorbing layer: sponge_tau (1 - d / S)^2 at
// distance d (cells, 0 on the face's own cells) from the nearest open face, S = sponge_cells.
// At tau -> 1/2 the equilibrium inlet and the zero-gradient outflow reflect grid-scale noise
// that nothing damps; the layer absorbs it (without it, uniform flow at the paper's 0.59 m/s
// diverges within ~1500 steps; see the lbm_cpu README).
// The schema's limit of sponge_cells (backends size their tables by it).
inline constexpr int kMaxSpongeCells = 64;

RHEO_HD RHEO_LBM_INLINE bool is_open_face(FaceKind k) { return k == FaceKind::Inlet || k == FaceKind::Outflow; }

// The ramp at distance d in [0, sponge_cells] (0 at d = sponge_cells): every backend's one formula.
RHEO_HD RHEO_LBM_INLINE float sponge_ramp(const CollisionParams& p, int d) {
  const float r = 1.0f - float(d) / float(p.sponge_cells);
  return p.sponge_tau * r * r;
}

RHEO_HD inline float sponge_tau_increment(const BoxBoundary& b, const CollisionParams& p, int x, int y, int z) {
  if (p.sponge_cells <= 0) return 0.0f;
  const int c[3] = {x, y, z};
  int d = p.sponge_cells;
  for (int a = 0; a < 3; ++a) {
    const FaceKind lo = b.face[2 * a], hi = b.face[2 * a + 1];
    if ((lo == FaceKind::Inlet || lo == FaceKind::Outflow) && c[a] < d) d = c[a];
    if ((hi == FaceKind::Inlet || hi == FaceKind::Outflow) && b.n[a] - 1 - c[a] < d) d = b.n[a] - 1 - c[a];
  }
  if (d >= p.sponge_cells) return 0.0f;
  return sponge_ramp(p, d);
}

// Smagorinsky: nu_t = (C_s dx)^2 |S|, |S| = sqrt(2 S:S), with S taken locally from Pi
// (Hou et al. 1996). Solving tau_eff = tau0 + 3 nu_t for tau_eff gives
//   tau_eff = (tau0 + sqrt(tau0^2 + 18 sqrt(2) C_s^2 |Pi| / rho)) / 2.
template <class T>
RHEO_HD RHEO_LBM_INLINE T smagorinsky_tau(const CollisionParams& p, const T pi[6], const T& rho, const T& tau0) {
  const T pi_norm2 = pi[0] * pi[0] + pi[1] * pi[1] + pi[2] * pi[2] +
                     T(2.0f) * (pi[3] * pi[3] + pi[4] * pi[4] + pi[5] * pi[5]);
  const T k = T(18.0f * 1.41421356f * p.smagorinsky_c2);
  return T(0.5f) * (tau0 + lattice_sqrt(tau0 * tau0 + k * lattice_sqrt(pi_norm2) / rho));
}
template <class T>
RHEO_HD RHEO_LBM_INLINE T smagorinsky_tau(const CollisionParams& p, const T pi[6], const T& rho) {
  return smagorinsky_tau(p, pi, rho, T(p.tau));
}

// What collide() reports about the cell (the state at this time level).
template <class T>
struct CellState {
  T drho;        // rho - 1
  T ux, uy, uz;  // force-corrected velocity
};

// One cell's collision with Guo forcing, in place on the shifted populations f (the gathered,
// streamed values). M and LES are compile-time so each backend instantiates only what it runs.
// With FORCE false the force arguments are ignored (and cost nothing). tau_extra: the cell's
// sponge_tau_increment() (0 outside the absorbing layer), added to the molecular tau.
template <class VS, CollisionModel M, LesModel LES, bool FORCE, class T>
RHEO_HD RHEO_LBM_INLINE CellState<T> collide(T f[VS::Q], const T& fx_in, const T& fy_in,
                                             const T& fz_in, const CollisionParams& p,
                                             const T& tau_extra) {
  constexpr int Q = VS::Q;
  const T fx = FORCE ? fx_in : T(0.0f);
  const T fy = FORCE ? fy_in : T(0.0f);
  const T fz = FORCE ? fz_in : T(0.0f);

  T drho, jx, jy, jz, ux, uy, uz;
  moments<VS>(f, drho, jx, jy, jz);
  velocity_from_moments(drho, jx, jy, jz, fx, fy, fz, ux, uy, uz);
  const T rho = drho + T(1.0f);

  T feq[Q];
  equilibrium<VS>(drho, ux, uy, uz, feq);

  // The stress is needed by the regularized model and by LES.
  T pi[6];
  if (M == CollisionModel::Regularized || LES == LesModel::Smagorinsky)
    nonequilibrium_stress<VS>(f, feq, ux, uy, uz, fx, fy, fz, pi);

  T tau = T(p.tau) + tau_extra;
  if (LES == LesModel::Smagorinsky) tau = smagorinsky_tau(p, pi, rho, tau);
  const T omega = T(1.0f) / tau;

  // Guo source, split into the part odd in c (3 c.F) and the even part (9 (c.u)(c.F) - 3 u.F).
  const T uf3 = T(3.0f) * (ux * fx + uy * fy + uz * fz);

  if (M == CollisionModel::BGK) {
    const T keep = T(1.0f) - omega;
    const T src = T(1.0f) - T(0.5f) * omega;
    RHEO_UNROLL
    for (int i = 0; i < Q; ++i) {
      T out = feq[i] + keep * (f[i] - feq[i]);
      if (FORCE) {
        const T cf = c_dot<VS>(i, fx, fy, fz);
        const T cu = c_dot<VS>(i, ux, uy, uz);
        out = out + src * T(VS::w(i)) * (T(3.0f) * cf + T(9.0f) * cu * cf - uf3);
      }
      f[i] = out;
    }
  } else if (M == CollisionModel::TRT) {
    // omega+ = 1/tau (viscosity); omega- from the magic parameter.
    const T tau_minus = T(0.5f) + T(p.trt_magic) / (tau - T(0.5f));
    const T omega_m = T(1.0f) / tau_minus;
    const T src_p = T(1.0f) - T(0.5f) * omega;
    const T src_m = T(1.0f) - T(0.5f) * omega_m;
    T out[Q];
    out[0] = feq[0] + (T(1.0f) - omega) * (f[0] - feq[0]);
    if (FORCE) out[0] = out[0] + src_p * T(VS::w(0)) * (-uf3);
    RHEO_UNROLL
    for (int i = 1; i < Q; i += 2) {
      const int o = i + 1;  // opposite(i)
      const T np = T(0.5f) * ((f[i] - feq[i]) + (f[o] - feq[o]));
      const T nm = T(0.5f) * ((f[i] - feq[i]) - (f[o] - feq[o]));
      T a = feq[i] - omega * np - omega_m * nm + (f[i] - feq[i]);
      T b = feq[o] - omega * np + omega_m * nm + (f[o] - feq[o]);
      if (FORCE) {
        const T cf = c_dot<VS>(i, fx, fy, fz);
        const T cu = c_dot<VS>(i, ux, uy, uz);
        const T w = T(VS::w(i));
        const T even = src_p * w * (T(9.0f) * cu * cf - uf3);  // same for i and opposite(i)
        const T odd = src_m * w * (T(3.0f) * cf);               // flips sign for opposite(i)
        a = a + even + odd;
        b = b + even - odd;
      }
      out[i] = a;
      out[o] = b;
    }
    RHEO_UNROLL
    for (int i = 0; i < Q; ++i) f[i] = out[i];
  } else {
    // Regularized (Latt & Chopard 2006): replace f - feq by its projection on the first- and
    // second-order Hermite polynomials. The first-order part of f - feq is exactly -F/2 (from the
    // force-corrected u); keeping it makes the momentum gain per step exactly F, as in BGK.
    // Higher-order (ghost) content is dropped: this is what keeps tau -> 1/2 stable.
    const T keep = T(1.0f) - omega;
    const T src = T(1.0f) - T(0.5f) * omega;
    const T tr15 = T(1.5f) * (pi[0] + pi[1] + pi[2]);
    const T pxy2 = T(2.0f) * pi[3], pxz2 = T(2.0f) * pi[4], pyz2 = T(2.0f) * pi[5];
    RHEO_UNROLL
    for (int i = 0; i < Q; ++i) {
      const int cx = VS::c(i, 0), cy = VS::c(i, 1), cz = VS::c(i, 2);
      // c.Pi.c with c components in {-1, 0, 1}
      T cpc = T(0.0f);
      if (cx != 0) cpc = cpc + pi[0];
      if (cy != 0) cpc = cpc + pi[1];
      if (cz != 0) cpc = cpc + pi[2];
      cpc = cpc + signed_term(cx * cy, pxy2) + signed_term(cx * cz, pxz2) +
            signed_term(cy * cz, pyz2);
      const T w = T(VS::w(i));
      T neq = w * (T(4.5f) * cpc - tr15);
      if (FORCE) neq = neq - w * T(1.5f) * c_dot<VS>(i, fx, fy, fz);
      T out = feq[i] + keep * neq;
      if (FORCE) {
        const T cf = c_dot<VS>(i, fx, fy, fz);
        const T cu = c_dot<VS>(i, ux, uy, uz);
        out = out + src * w * (T(3.0f) * cf + T(9.0f) * cu * cf - uf3);
      }
      f[i] = out;
    }
  }

  CellState<T> s;
  s.drho = drho;
  s.ux = ux;
  s.uy = uy;
  s.uz = uz;
  return s;
}

// The same without an absorbing layer.
template <class VS, CollisionModel M, LesModel LES, bool FORCE, class T>
RHEO_HD RHEO_LBM_INLINE CellState<T> collide(T f[VS::Q], const T& fx_in, const T& fy_in,
                                             const T& fz_in, const CollisionParams& p) {
  return collide<VS, M, LES, FORCE, T>(f, fx_in, fy_in, fz_in, p, T(0.0f));
}

}  // namespace rheo::lbm
