// Definition of step_rows(); included by one translation unit per velocity set.
#pragma once

#include "kernel.hpp"
#include "simd.hpp"

#include <omp.h>

#include <cstdint>
#include <algorithm>
#include <cstring>

namespace rheo::lbm::cpu {

namespace {

constexpr int kMaxRow = 4096 + kWidth;  // the schema's largest nx, padded

// Incoming population i of cell (x, y, z) by the shared rule, for cells off the fast path.
// own_u: the cell's outflow velocity (outflow_velocity()), computed on first use (own_u_valid).
template <class VS>
inline float incoming(const StepArgs& a, int i, int x, int y, int z, std::size_t own_row, float own_u[3],
                      bool& own_u_valid) {
  int sx, sy, sz;
  const Source s = stream_source(a.boundary, x, y, z, VS::c(i, 0), VS::c(i, 1), VS::c(i, 2), sx, sy, sz);
  switch (s) {
    case Source::Cell:
      return a.src[std::size_t(i) * a.pop_stride + (std::size_t(sz) * std::size_t(a.ny) + std::size_t(sy)) * std::size_t(a.nxp) + std::size_t(sx)];
    case Source::Wall:
      return a.src[std::size_t(opposite(i)) * a.pop_stride + own_row + std::size_t(x)];
    case Source::Inlet:
      return a.inlet[i];
    case Source::Outflow: {
      if (!own_u_valid) {
        float own[VS::Q];
        for (int j = 0; j < VS::Q; ++j) own[j] = a.src[std::size_t(j) * a.pop_stride + own_row + std::size_t(x)];
        outflow_velocity<VS>(own, own_u);
        own_u_valid = true;
      }
      return outflow_ghost_from_velocity<VS>(a.boundary, x, y, z, i, own_u);
    }
  }
  return 0.0f;
}

template <class VS>
void gather_row(const StepArgs& a, int y, int z, float* rows) {
  const int nx = a.nx, ny = a.ny, nz = a.nz, nxp = a.nxp;
  const std::size_t own_row = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nxp);
  bool row_slow[VS::Q];  // population i of this row needs the per-cell rule everywhere
  bool any_slow = false;
  for (int i = 0; i < VS::Q; ++i) {
    float* r = rows + std::size_t(i) * std::size_t(nxp);
    const int cx = VS::c(i, 0), cy = VS::c(i, 1), cz = VS::c(i, 2);
    // Source row in y and z: inside, wrapped (periodic) or outside a face.
    int sy = y - cy, sz = z - cz;
    bool outside = false;
    if (sy < 0 || sy >= ny) {
      if (a.boundary.face[2 + (sy < 0 ? 0 : 1)] == FaceKind::Periodic) sy = sy < 0 ? sy + ny : sy - ny;
      else outside = true;
    }
    if (sz < 0 || sz >= nz) {
      if (a.boundary.face[4 + (sz < 0 ? 0 : 1)] == FaceKind::Periodic) sz = sz < 0 ? sz + nz : sz - nz;
      else outside = true;
    }
    row_slow[i] = outside;
    any_slow = any_slow || outside;
    if (!outside) {
      // Whole vectors, shifted by -c_x: the two end cells read one float outside the row (a
      // neighbouring row's padding, or the grid's guard floats) and are fixed below.
      const float* s = a.src + std::size_t(i) * a.pop_stride +
                       (std::size_t(sz) * std::size_t(ny) + std::size_t(sy)) * std::size_t(nxp) - cx;
      for (int x0 = 0; x0 < nxp; x0 += kWidth) VFloat::loadu(s + x0).store(r + x0);
      // The same source row two rows ahead (the next rows this thread gathers), into L2.
      if (y + 2 < ny) {
        const float* ahead = s + 2 * std::size_t(nxp);
        for (int x0 = 0; x0 < nxp; x0 += kWidth) __builtin_prefetch(ahead + x0, 0, 2);
      }
    }
    for (int x = nx; x < nxp; ++x) r[x] = 0.0f;  // padding lanes: rest state, never stored to the API fields
  }
  // Rows next to a y or z face: populations from beyond it follow one rule along the whole row
  // (the strongest of the faces crossed), applied with vector loops; the two end cells, where
  // the x faces may add a stronger rule, go through the general per-cell rule below.
  if (any_slow) {
    bool need_u = false;
    int kind[VS::Q];
    for (int i = 0; i < VS::Q; ++i) {
      if (!row_slow[i]) continue;
      int sx, sy, sz;
      // x = 1 is interior along x (nx >= 4), so this is the row's y/z rule.
      kind[i] = int(stream_source(a.boundary, 1, y, z, 0, VS::c(i, 1), VS::c(i, 2), sx, sy, sz));
      need_u = need_u || kind[i] == int(Source::Outflow);
    }
    alignas(64) float u_row[3][kMaxRow];
    if (need_u) {
      for (int x0 = 0; x0 < nxp; x0 += kWidth) {
        VFloat own[VS::Q];
        for (int j = 0; j < VS::Q; ++j) own[j] = VFloat::load(a.src + std::size_t(j) * a.pop_stride + own_row + std::size_t(x0));
        VFloat u[3];
        outflow_velocity<VS>(own, u);
        for (int c = 0; c < 3; ++c) u[c].store(&u_row[c][x0]);
      }
    }
    for (int i = 0; i < VS::Q; ++i) {
      if (!row_slow[i]) continue;
      float* r = rows + std::size_t(i) * std::size_t(nxp);
      switch (Source(kind[i])) {
        case Source::Wall: {
          const float* o = a.src + std::size_t(opposite(i)) * a.pop_stride + own_row;
          for (int x0 = 0; x0 < nxp; x0 += kWidth) VFloat::load(o + x0).store(r + x0);
          break;
        }
        case Source::Inlet:
          for (int x = 0; x < nxp; ++x) r[x] = a.inlet[i];
          break;
        case Source::Outflow:
          for (int x0 = 0; x0 < nxp; x0 += kWidth) {
            const VFloat u[3] = {VFloat::load(&u_row[0][x0]), VFloat::load(&u_row[1][x0]), VFloat::load(&u_row[2][x0])};
            // x = 1: interior along x, so only the y/z faces clip (the ends are redone below).
            outflow_ghost_from_velocity<VS>(a.boundary, 1, y, z, i, u).store(r + x0);
          }
          break;
        case Source::Cell:
          break;  // not reached: row_slow means the source row is outside
      }
      for (int x = nx; x < nxp; ++x) r[x] = 0.0f;
    }
  }
  // The two end cells: the general rule for every population crossing a face there.
  for (int x : {0, nx - 1}) {
    float own_u[3] = {0.0f, 0.0f, 0.0f};
    bool own_u_valid = false;
    for (int i = 0; i < VS::Q; ++i) {
      const int cx = VS::c(i, 0);
      const bool end = (cx > 0 && x == 0) || (cx < 0 && x == nx - 1);
      if (row_slow[i] || end)
        rows[std::size_t(i) * std::size_t(nxp) + std::size_t(x)] = incoming<VS>(a, i, x, y, z, own_row, own_u, own_u_valid);
    }
  }
}

}  // namespace

template <class VS, CollisionModel M, LesModel L, bool FORCE>
void step_rows(const StepArgs& a) {
  constexpr int Q = VS::Q;
  const int nx = a.nx, ny = a.ny, nz = a.nz, nxp = a.nxp;
#pragma omp parallel num_threads(a.threads)
  {
    float* rows = a.scratch + std::size_t(omp_get_thread_num()) * a.scratch_floats_per_thread;
    float* force_rows = rows + std::size_t(Q) * std::size_t(nxp);  // 3 rows
    float* vel_rows = force_rows + 3 * std::size_t(nxp);            // 3 rows
    float* sponge_row = vel_rows + 3 * std::size_t(nxp);            // 1 row
    const int S = a.collision.sponge_cells > 0 && a.collision.sponge_tau > 0.0f ? a.collision.sponge_cells : 0;
    float sponge_table[kMaxSpongeCells + 1];
    for (int d = 0; d < S && d <= kMaxSpongeCells; ++d) sponge_table[d] = sponge_ramp(a.collision, d);
#pragma omp for collapse(2) schedule(static)
    for (int z = 0; z < nz; ++z) {
      for (int y = 0; y < ny; ++y) {
        gather_row<VS>(a, y, z, rows);
        const std::size_t api_row = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nx);
        const std::size_t own_row = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nxp);
        if (FORCE) {
          for (int c = 0; c < 3; ++c) {
            std::memcpy(force_rows + std::size_t(c) * std::size_t(nxp), a.force + std::size_t(c) * a.cells + api_row,
                        std::size_t(nx) * sizeof(float));
            for (int x = nx; x < nxp; ++x) force_rows[std::size_t(c) * std::size_t(nxp) + std::size_t(x)] = 0.0f;
          }
        }
        // Absorbing layer: the same values as sponge_tau_increment(), from the distance to the
        // nearest open face (y, z once per row; x per cell) and a table by distance.
        bool sponge = false;
        if (S > 0) {
          int d_yz = S;
          const FaceKind* fk = a.boundary.face;
          auto open = [](FaceKind k) { return k == FaceKind::Inlet || k == FaceKind::Outflow; };
          if (open(fk[2])) d_yz = std::min(d_yz, y);
          if (open(fk[3])) d_yz = std::min(d_yz, ny - 1 - y);
          if (open(fk[4])) d_yz = std::min(d_yz, z);
          if (open(fk[5])) d_yz = std::min(d_yz, nz - 1 - z);
          const bool lo = open(fk[0]), hi = open(fk[1]);
          if (d_yz < S || lo || hi) {
            for (int x = 0; x < nxp; ++x) {
              int d = d_yz;
              if (lo) d = std::min(d, x);
              if (hi) d = std::min(d, nx - 1 - x);
              sponge_row[x] = (x < nx && d < S) ? sponge_table[d] : 0.0f;
            }
            sponge = true;
          }
        }
        for (int x0 = 0; x0 < nxp; x0 += kWidth) {
          VFloat f[Q];
          RHEO_UNROLL
          for (int i = 0; i < Q; ++i) f[i] = VFloat::load(rows + std::size_t(i) * std::size_t(nxp) + std::size_t(x0));
          VFloat fx(0.0f), fy(0.0f), fz(0.0f);
          if (FORCE) {
            fx = VFloat::load(force_rows + std::size_t(x0));
            fy = VFloat::load(force_rows + std::size_t(nxp) + std::size_t(x0));
            fz = VFloat::load(force_rows + 2 * std::size_t(nxp) + std::size_t(x0));
          }
          const VFloat tau_extra = sponge ? VFloat::load(sponge_row + std::size_t(x0)) : VFloat(0.0f);
          const CellState<VFloat> s = collide<VS, M, L, FORCE>(f, fx, fy, fz, a.collision, tau_extra);
          RHEO_UNROLL
          for (int i = 0; i < Q; ++i) f[i].stream(a.dst + std::size_t(i) * a.pop_stride + own_row + std::size_t(x0));
          s.ux.store(vel_rows + std::size_t(x0));
          s.uy.store(vel_rows + std::size_t(nxp) + std::size_t(x0));
          s.uz.store(vel_rows + 2 * std::size_t(nxp) + std::size_t(x0));
        }
        for (int c = 0; c < 3; ++c) {
          float* out = a.velocity + std::size_t(c) * a.cells + api_row;
          const float* in = vel_rows + std::size_t(c) * std::size_t(nxp);
          if (nx == nxp && (reinterpret_cast<std::uintptr_t>(out) % (kWidth * sizeof(float))) == 0) {
            // Rows a whole number of vectors long (128^3, ...): stream the velocity as well.
            for (int x0 = 0; x0 < nx; x0 += kWidth) VFloat::load(in + x0).stream(out + x0);
          } else {
            std::memcpy(out, in, std::size_t(nx) * sizeof(float));
          }
        }
      }
    }
    store_fence();  // make this thread's non-temporal stores visible before the next step reads them
  }
}

#define RHEO_LBM_INSTANTIATE(VS)                                                                 \
  template void step_rows<VS, CollisionModel::BGK, LesModel::None, false>(const StepArgs&);          \
  template void step_rows<VS, CollisionModel::BGK, LesModel::None, true>(const StepArgs&);           \
  template void step_rows<VS, CollisionModel::BGK, LesModel::Smagorinsky, false>(const StepArgs&);   \
  template void step_rows<VS, CollisionModel::BGK, LesModel::Smagorinsky, true>(const StepArgs&);    \
  template void step_rows<VS, CollisionModel::TRT, LesModel::None, false>(const StepArgs&);          \
  template void step_rows<VS, CollisionModel::TRT, LesModel::None, true>(const StepArgs&);           \
  template void step_rows<VS, CollisionModel::TRT, LesModel::Smagorinsky, false>(const StepArgs&);   \
  template void step_rows<VS, CollisionModel::TRT, LesModel::Smagorinsky, true>(const StepArgs&);    \
  template void step_rows<VS, CollisionModel::Regularized, LesModel::None, false>(const StepArgs&);  \
  template void step_rows<VS, CollisionModel::Regularized, LesModel::None, true>(const StepArgs&);   \
  template void step_rows<VS, CollisionModel::Regularized, LesModel::Smagorinsky, false>(const StepArgs&); \
  template void step_rows<VS, CollisionModel::Regularized, LesModel::Smagorinsky, true>(const StepArgs&);

}  // namespace rheo::lbm::cpu
