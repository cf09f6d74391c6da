// Two host-side models used by the lbm_cuda tests that need no GPU:
//  * PullReference: the step as lattice.hpp defines it, written the plainest way (two buffers,
//    pull, stream_source() per direction): the specification the AA kernels must reproduce.
//  * AaHost: the GPU kernels' per-cell functions (aa_step.hpp) driven by a sequential host loop.
//    The AA pattern is race-free, so the sequential sweep computes exactly what the GPU does.
#pragma once

#include "aa_step.hpp"

#include <cstddef>
#include <vector>

namespace rheo::lbm_cuda::test {

namespace lbm = ::rheo::lbm;

struct LatticeSetup {
  lbm::BoxBoundary box{};
  lbm::CollisionParams collision{};
  float inflow[3] = {0, 0, 0};
  std::vector<float> force;  // 3 * cells (SoA), empty: no force
  std::size_t cells() const { return std::size_t(box.n[0]) * std::size_t(box.n[1]) * std::size_t(box.n[2]); }
  unsigned index(int x, int y, int z) const { return unsigned(x + box.n[0] * (y + box.n[1] * z)); }
};

template <class VS>
std::vector<float> inflow_equilibrium(const LatticeSetup& s) {
  std::vector<float> feq(VS::Q);
  lbm::equilibrium<VS, float>(0.0f, s.inflow[0], s.inflow[1], s.inflow[2], feq.data());
  return feq;
}

template <class VS, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE>
class PullReference {
 public:
  explicit PullReference(const LatticeSetup& s) : s_(s), n_(s.cells()), a_(VS::Q * n_), b_(VS::Q * n_), u_(3 * n_), rho_(n_) {
    const auto feq = inflow_equilibrium<VS>(s_);
    for (int i = 0; i < VS::Q; ++i)
      for (std::size_t c = 0; c < n_; ++c) a_[std::size_t(i) * n_ + c] = feq[std::size_t(i)];
  }

  void step() {
    const auto inlet = inflow_equilibrium<VS>(s_);
    const int nx = s_.box.n[0], ny = s_.box.n[1], nz = s_.box.n[2];
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x) {
          const std::size_t c = s_.index(x, y, z);
          float f[VS::Q];
          for (int i = 0; i < VS::Q; ++i) {
            int sx, sy, sz;
            switch (lbm::stream_source(s_.box, x, y, z, VS::c(i, 0), VS::c(i, 1), VS::c(i, 2), sx, sy, sz)) {
              case lbm::Source::Cell: f[i] = a_[std::size_t(i) * n_ + s_.index(sx, sy, sz)]; break;
              case lbm::Source::Wall: f[i] = a_[std::size_t(lbm::opposite(i)) * n_ + c]; break;
              case lbm::Source::Inlet: f[i] = inlet[std::size_t(i)]; break;
              case lbm::Source::Outflow: {
                float own[VS::Q];
                for (int j = 0; j < VS::Q; ++j) own[j] = a_[std::size_t(j) * n_ + c];
                f[i] = lbm::outflow_ghost<VS, float>(s_.box, x, y, z, i, own);
                break;
              }
            }
          }
          float fx = 0, fy = 0, fz = 0;
          if (FORCE) {
            fx = s_.force[c];
            fy = s_.force[n_ + c];
            fz = s_.force[2 * n_ + c];
          }
          const float tau_extra = lbm::sponge_tau_increment(s_.box, s_.collision, x, y, z);
          const auto st = lbm::collide<VS, M, LES, FORCE>(f, fx, fy, fz, s_.collision, tau_extra);
          for (int i = 0; i < VS::Q; ++i) b_[std::size_t(i) * n_ + c] = f[i];
          u_[c] = st.ux;
          u_[n_ + c] = st.uy;
          u_[2 * n_ + c] = st.uz;
          rho_[c] = st.drho + 1.0f;
        }
    a_.swap(b_);
  }

  float post_collision(int i, std::size_t cell) const { return a_[std::size_t(i) * n_ + cell]; }
  const std::vector<float>& velocity() const { return u_; }
  const std::vector<float>& density() const { return rho_; }
  LatticeSetup& setup() { return s_; }

 private:
  LatticeSetup s_;
  std::size_t n_;
  std::vector<float> a_, b_, u_, rho_;
};

template <class VS, class S, lbm::CollisionModel M, lbm::LesModel LES, bool FORCE>
class AaHost {
 public:
  // path: Auto runs the interior form on interior cells and the general one elsewhere (as the GPU
  // does per warp); GeneralOnly runs the general form on every cell.
  explicit AaHost(const LatticeSetup& s, CellPath path = CellPath::Auto)
      : s_(s), path_(path), n_(s.cells()), f_(VS::Q * n_), u_(3 * n_), rho_(n_), edge_(4 * edge_fields_count(s.box)) {
    const auto feq = inflow_equilibrium<VS>(s_);
    const StepArgs<S> a = args();
    for (unsigned c = 0; c < n_; ++c) init_cell<VS, S>(a, c, feq.data());
  }

  void step() {
    const StepArgs<S> a = args();
    if (path_ == CellPath::ZColumns) {
      step_z_columns(a);
      ++steps_;
      return;
    }
    for (unsigned c = 0; c < n_; ++c) {
      int x, y, z;
      cell_coordinates(a.box, c, x, y, z);
      if (path_ == CellPath::Auto || path_ == CellPath::YzGeneral) {
        const CellForm form = cell_form(a.box, x, y, z);
        interior_updates_ += form == CellForm::Interior ? 1 : 0;
        yz_interior_updates_ += form == CellForm::YzInterior ? 1 : 0;
      }
      if (steps_ % 2 == 0) update_cell<VS, S, M, LES, FORCE, true>(a, c, path_);
      else update_cell<VS, S, M, LES, FORCE, false>(a, c, path_);
    }
    ++steps_;
  }

  // ZColumns: planes per thread of the kernel's z chunks (column_chunks()).
  void set_column_planes(unsigned planes) { column_planes_ = planes; }

  // The interior form of cell (x, y, z) with its stores off (store = false), in the layout the
  // state is in: what the RowAligned kernel's x-edge threads of interior rows run.
  void interior_form_with_stores_off(int x, int y, int z) {
    const StepArgs<S> a = args();
    const unsigned c = s_.index(x, y, z);
    if (steps_ % 2 == 0) update_cell_interior<VS, S, M, LES, FORCE, true>(a, c, x, y, z, false);
    else update_cell_interior<VS, S, M, LES, FORCE, false>(a, c, x, y, z, false);
  }

  // Every step writes every cell's fields (the plugin's mode once velocity() or density() was
  // asked for), instead of the boundary cells' only.
  void set_all_fields(bool on) { all_fields_ = on; }

  // How many cell updates ran the interior form, and the x-edge form (or the general form's y-z
  // version) for y-z-interior cells.
  long interior_updates() const { return interior_updates_; }
  long yz_interior_updates() const { return yz_interior_updates_; }

  // Fields as the plugin exposes them after a step: boundary cells from the step itself (the
  // x-face cells of interior rows from the edge buffer), interior cells reconstructed from the
  // post-collision populations.
  void complete_fields() {
    const int nx = s_.box.n[0], ny = s_.box.n[1], nz = s_.box.n[2];
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x) {
          const unsigned c = s_.index(x, y, z);
          CellSources<VS> src;
          find_sources<VS>(s_.box, x, y, z, src);
          if (!interior(src)) {
            StepArgs<S> a = args();
            if (all_fields_ || !edge_fields_in(VS::Q, FORCE)) a.edge_fields = nullptr;  // as LbmCuda::ensure_fields()
            copy_edge_fields(a, c, x, y, z);
            continue;
          }
          float fstar[VS::Q];
          load_post_collision<VS, S>(f_.data(), n_, c, src, steps_ % 2 == 0, fstar);
          float fx = 0, fy = 0, fz = 0;
          if (FORCE) {
            fx = s_.force[c];
            fy = s_.force[n_ + c];
            fz = s_.force[2 * n_ + c];
          }
          moments_after_step<VS>(fstar, fx, fy, fz, rho_[c], u_[c], u_[n_ + c], u_[2 * n_ + c]);
        }
  }

  // f*_i of an interior cell (all directions kept), or false for a boundary cell.
  bool post_collision(int x, int y, int z, float out[VS::Q]) const {
    CellSources<VS> src;
    find_sources<VS>(s_.box, x, y, z, src);
    if (!interior(src)) return false;
    load_post_collision<VS, S>(f_.data(), n_, s_.index(x, y, z), src, steps_ % 2 == 0, out);
    return true;
  }

  const std::vector<float>& velocity() const { return u_; }
  const std::vector<float>& density() const { return rho_; }
  LatticeSetup& setup() { return s_; }
  // The stored populations as they are (both layouts alternate; compare after an even number).
  const std::vector<S>& storage() const { return f_; }

 private:
  static bool interior(const CellSources<VS>& src) {
    for (int i = 0; i < VS::Q; ++i)
      if (src.kind[i] != lbm::Source::Cell) return false;
    return true;
  }

  // The ZColumns kernel's threads in a host loop: per chunk of planes and warp of 32 threads the
  // vote on in_rows, then each thread's update_column() (the pipelined interior loop included).
  void step_z_columns(const StepArgs<S>& a) {
    const unsigned chunks = column_chunks(a.box.n[2], column_planes_);
    const unsigned launched = (column_plane_threads(a.box) + 31) / 32 * 32 + 32;  // whole warps, one past
    for (unsigned k = 0; k < chunks; ++k) {
      int z_begin, z_end;
      column_chunk_planes(a.box.n[2], chunks, k, z_begin, z_end);
      for (unsigned p0 = 0; p0 < launched; p0 += 32) {
        int x[32], y[32];
        bool in_rows[32], valid[32], warp_in_rows = true;
        for (unsigned l = 0; l < 32; ++l) {
          valid[l] = column_thread_cell(a.box, p0 + l, a.nx_magic, x[l], y[l], in_rows[l]);
          warp_in_rows = warp_in_rows && valid[l] && in_rows[l];
        }
        for (unsigned l = 0; l < 32; ++l)
          if (valid[l])
            update_column_in_layout(a, x[l], y[l], in_rows[l], warp_in_rows, z_begin, z_end);
      }
    }
  }
  void update_column_in_layout(const StepArgs<S>& a, int x, int y, bool in_rows, bool warp_in_rows, int z_begin,
                               int z_end) {
    if (steps_ % 2 == 0) update_column<VS, S, M, LES, FORCE, true>(a, x, y, in_rows, warp_in_rows, z_begin, z_end);
    else update_column<VS, S, M, LES, FORCE, false>(a, x, y, in_rows, warp_in_rows, z_begin, z_end);
  }

  StepArgs<S> args() {
    StepArgs<S> a;
    a.f = f_.data();
    a.force = s_.force.empty() ? nullptr : s_.force.data();
    a.density = rho_.data();
    a.velocity = u_.data();
    a.edge_fields = edge_.data();
    a.cells = unsigned(n_);
    a.nx_magic = plane_divisor_magic(unsigned(s_.box.n[0]));
    a.all_fields = all_fields_;
    a.box = s_.box;
    a.collision = s_.collision;
    const auto inlet = inflow_equilibrium<VS>(s_);
    for (int i = 0; i < VS::Q; ++i) a.inlet[i] = inlet[std::size_t(i)];
    set_interior_bases<VS>(a);  // the table the GPU reads (tests of the interior form cover it)
    set_sponge_layer(a);
    return a;
  }

  LatticeSetup s_;
  CellPath path_;
  std::size_t n_;
  std::vector<S> f_;
  std::vector<float> u_, rho_;
  std::vector<float> edge_;  // 4 * edge_fields_count(): what LbmCuda's edge_fields_ holds
  long steps_ = 0;
  unsigned column_planes_ = 2;
  bool all_fields_ = false;
  long interior_updates_ = 0;
  long yz_interior_updates_ = 0;
};

}  // namespace rheo::lbm_cuda::test
