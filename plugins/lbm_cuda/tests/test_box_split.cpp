// The split step (rheo::FluidSolver::step_outside; step_impl.cuh) on the host: the cells outside a
// region first, then a change of the force field inside the region (what a coupler spreads while
// the outside runs), then the region's cells, against one plain step with the changed force:
// populations and fields must be bitwise equal. The per-cell code is the kernels' (aa_step.hpp);
// the partition is the kernels' too: each thread mapping's thread-to-cell map, skips_cell() and,
// for the region pass, only the blocks step_region_blocks() launches. (On the host every form is
// bitwise every other, so this checks the partition; Gpu.SplitStepIsBitwiseThePlainStep in ibm's
// gpu tests checks the kernels.) Needs no GPU (label unit).
#include "host_models.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <random>
#include <tuple>
#include <string>
#include <vector>

namespace rheo::lbm_cuda::test {
namespace {

using lbm::CollisionModel;
using lbm::FaceKind;
using lbm::LesModel;

constexpr StepMapping kMappings[] = {StepMapping::RowAligned, StepMapping::WarpVote, StepMapping::WarpVoteInline,
                                     StepMapping::ZColumns};

unsigned launch_threads(const lbm::BoxBoundary& box, StepMapping mapping) {
  return mapping == StepMapping::ZColumns ? column_plane_threads(box) : plane_threads(box, mapping);
}

// The cell thread p of plane z owns under `mapping` (step_impl.cuh's step_kernel); false: none.
// ZColumns: thread p's column, whose cell at plane z it owns (every chunk is launched).
bool thread_cell(const lbm::BoxBoundary& box, StepMapping mapping, unsigned p, int z, int& x, int& y) {
  const unsigned nx = unsigned(box.n[0]);
  switch (mapping) {
    case StepMapping::WarpVote:
    case StepMapping::WarpVoteInline:
      if (p >= nx * unsigned(box.n[1])) return false;
      divide_plane_index(p, nx, x, y);
      return true;
    case StepMapping::RowAligned: {
      CellForm form;
      return map_row_aligned_thread(box, p, z, x, y, form);
    }
    case StepMapping::ZColumns: {
      bool in_rows = false;
      if (!column_thread_cell(box, p, plane_divisor_magic(nx), x, y, in_rows)) return false;
      return !in_rows || (x >= 1 && x + 2 <= box.n[0]);  // update_column()'s owns
    }
  }
  return false;
}

// The AA state and fields of one lattice, stepped by a host loop over the per-cell functions.
template <class VS, class S, CollisionModel M, LesModel LES>
struct SplitHost {
  LatticeSetup s;
  std::vector<S> f;
  std::vector<float> u, rho;
  long steps = 0;

  explicit SplitHost(const LatticeSetup& setup) : s(setup), f(VS::Q * s.cells()), u(3 * s.cells()), rho(s.cells()) {
    const auto feq = inflow_equilibrium<VS>(s);
    const StepArgs<S> a = args();
    for (unsigned c = 0; c < unsigned(s.cells()); ++c) init_cell<VS, S>(a, c, feq.data());
  }

  StepArgs<S> args() {
    StepArgs<S> a;
    a.f = f.data();
    a.force = s.force.data();
    a.density = rho.data();
    a.velocity = u.data();
    a.cells = unsigned(s.cells());
    a.all_fields = true;  // what a coupler asks for (velocity() every step)
    a.box = s.box;
    a.collision = s.collision;
    const auto inlet = inflow_equilibrium<VS>(s);
    for (int i = 0; i < VS::Q; ++i) a.inlet[i] = inlet[std::size_t(i)];
    set_interior_bases<VS>(a);  // the interior form's pointer table, as LbmCuda::args() sets it
    set_sponge_layer(a);
    return a;
  }

  void update(const StepArgs<S>& a, int x, int y, int z) {
    const unsigned cell = s.index(x, y, z);
    if (steps % 2 == 0) update_cell_in_form<VS, S, M, LES, true, true>(a, cell, x, y, z, cell_form(a.box, x, y, z));
    else update_cell_in_form<VS, S, M, LES, true, false>(a, cell, x, y, z, cell_form(a.box, x, y, z));
  }

  // One pass of the step kernel in `mapping` over the threads of blocks [first, end) of each
  // plane, the cells skips_cell() leaves to it; returns how many it took.
  unsigned pass(StepMapping mapping, const StepRegion& region, bool region_pass, unsigned block, unsigned first,
                unsigned end) {
    StepArgs<S> a = args();
    a.region = region;
    a.region_pass = region_pass;
    unsigned taken = 0;
    for (int z = 0; z < s.box.n[2]; ++z)
      for (unsigned p = first * block; p < end * block; ++p) {
        int x, y;
        if (thread_cell(a.box, mapping, p, z, x, y) && !skips_cell(a, x, y, z)) {
          update(a, x, y, z);
          ++taken;
        }
      }
    return taken;
  }
  // The full launch (the outside pass when `skip` is not empty).
  unsigned step_outside(StepMapping mapping, const StepRegion& skip, unsigned block) {
    return pass(mapping, skip, false, block, 0, (launch_threads(s.box, mapping) + block - 1) / block);
  }
  unsigned step_region(StepMapping mapping, const StepRegion& r, unsigned block) {
    if (step_region_cells(r) == 0) return 0;  // the launch returns before any kernel
    unsigned first, end;
    step_region_blocks(s.box, mapping, r, block, first, end);
    return pass(mapping, r, true, block, first, end);
  }
  void plain_step(StepMapping mapping) {
    step_outside(mapping, StepRegion{}, 128);
    ++steps;
  }
};

LatticeSetup make_setup(const int n[3], const FaceKind face[6], const float inflow[3], std::uint32_t seed) {
  LatticeSetup s;
  for (int a = 0; a < 3; ++a) s.box.n[a] = n[a];
  for (int k = 0; k < 6; ++k) s.box.face[k] = face[k];
  for (int a = 0; a < 3; ++a) s.inflow[a] = inflow[a];
  s.collision = lbm::make_collision_params(0.52f, 3.0f / 16.0f, 0.17f);
  s.collision.sponge_cells = 3;
  s.collision.sponge_tau = 0.05f;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(-1e-4f, 1e-4f);
  s.force.resize(3 * s.cells());
  for (float& v : s.force) v = d(rng);
  return s;
}

// A new force inside the region (the coupler's spreading of this step), the same outside.
void change_force_inside(LatticeSetup& s, const StepRegion& r, std::mt19937& rng) {
  std::uniform_real_distribution<float> d(-2e-4f, 2e-4f);
  const std::size_t n = s.cells();
  for (int z = 0; z < s.box.n[2]; ++z)
    for (int y = 0; y < s.box.n[1]; ++y)
      for (int x = 0; x < s.box.n[0]; ++x)
        if (in_step_region(r, x, y, z))
          for (int c = 0; c < 3; ++c) s.force[std::size_t(c) * n + s.index(x, y, z)] = d(rng);
}

template <class S>
bool same_bits(const std::vector<S>& a, const std::vector<S>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(S)) == 0;
}

struct RegionCase {
  const char* name;
  StepRegion r;
};

// A channel like the paper's scene (inlet, outflow, periodic, walls) and a box with every face
// open, small enough to run in well under a second at -O0; regions inside, touching faces and
// corners, one cell, the whole lattice and empty.
template <class VS, class S, CollisionModel M, LesModel LES>
void check_split_equals_plain(std::initializer_list<StepMapping> mappings) {
  const int n1[3] = {14, 11, 9};
  const FaceKind channel[6] = {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Wall, FaceKind::Wall};
  const FaceKind open[6] = {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Inlet, FaceKind::Outflow, FaceKind::Outflow, FaceKind::Outflow};
  const float inflow_x[3] = {0.04f, 0.0f, 0.0f}, oblique[3] = {0.03f, 0.02f, 0.01f};
  const RegionCase regions[] = {
      {"interior", {{4, 3, 2}, {10, 8, 7}}},
      {"touching the low faces", {{0, 0, 0}, {5, 4, 3}}},
      {"touching the high faces", {{9, 6, 5}, {14, 11, 9}}},
      {"one cell", {{7, 5, 4}, {8, 6, 5}}},
      {"whole lattice", {{0, 0, 0}, {14, 11, 9}}},
      {"empty", {{5, 5, 5}, {5, 9, 9}}},
  };
  for (const auto& [face, inflow, label] : {std::tuple{channel, inflow_x, "channel"}, std::tuple{open, oblique, "open box"}}) {
    for (const StepMapping mapping : mappings) {
      for (const RegionCase& rc : regions) {
        SCOPED_TRACE(std::string(VS::name) + " " + Storage<S>::name + ", " + label + ", " + mapping_name(mapping) +
                     ", region " + rc.name);
        const LatticeSetup s0 = make_setup(n1, face, inflow, 11u);
        SplitHost<VS, S, M, LES> plain(s0), split(s0);
        std::mt19937 rng(5u);
        const unsigned expected = step_region_cells(rc.r);
        // 7 steps: both layouts (pull from O, in place from N), ending in N.
        for (int t = 0; t < 7; ++t) {
          EXPECT_EQ(split.step_outside(mapping, rc.r, 32), unsigned(s0.cells()) - expected);
          change_force_inside(split.s, rc.r, rng);
          plain.s.force = split.s.force;  // the plain step sees the final force everywhere
          EXPECT_EQ(split.step_region(mapping, rc.r, 32), expected);
          ++split.steps;
          plain.plain_step(mapping);
          ASSERT_TRUE(same_bits(split.f, plain.f)) << "populations after step " << t + 1;
          ASSERT_TRUE(same_bits(split.u, plain.u)) << "velocity after step " << t + 1;
          ASSERT_TRUE(same_bits(split.rho, plain.rho)) << "density after step " << t + 1;
        }
      }
    }
  }
}

// Every mapping once (FP32); the other models in their default mapping (on the host the forms are
// bitwise each other, so more mappings would check only the partition, which the next test does).
TEST(AaPattern, BoxSplitStepIsBitwiseThePlainStepD3Q19Fp32) {
  check_split_equals_plain<lbm::D3Q19, float, CollisionModel::BGK, LesModel::Smagorinsky>(
      {StepMapping::RowAligned, StepMapping::WarpVote, StepMapping::WarpVoteInline, StepMapping::ZColumns});
}
TEST(AaPattern, BoxSplitStepIsBitwiseThePlainStepD3Q19Fp16) {
  check_split_equals_plain<lbm::D3Q19, __half, CollisionModel::BGK, LesModel::Smagorinsky>({StepMapping::RowAligned});
}
TEST(AaPattern, BoxSplitStepIsBitwiseThePlainStepD3Q27Regularized) {
  check_split_equals_plain<lbm::D3Q27, float, CollisionModel::Regularized, LesModel::Smagorinsky>({StepMapping::WarpVote});
}

// The partition itself: for every thread mapping and block size, the full launch with the
// region skipped and the region pass over step_region_blocks()' blocks take every cell of the
// lattice exactly once, for regions of every shape within the lattice (row widths that 32 does and
// does not divide, lattices with and without interior cells).
TEST(AaPattern, BoxSplitTakesEveryCellOnce) {
  const int shapes[][3] = {{13, 7, 5}, {32, 6, 4}, {40, 3, 3}, {2, 9, 4}};
  std::mt19937 rng(3u);
  for (const auto& n : shapes) {
    lbm::BoxBoundary box{};
    for (int a = 0; a < 3; ++a) box.n[a] = n[a];
    for (const StepMapping mapping : kMappings) {
      for (const unsigned block : {32u, 96u, 128u}) {
        for (int trial = 0; trial < 60; ++trial) {
          StepRegion r;
          for (int a = 0; a < 3; ++a) {
            std::uniform_int_distribution<int> d(0, box.n[a]);
            int p = d(rng), q = d(rng);
            if (p > q) std::swap(p, q);
            r.lo[a] = p;
            r.hi[a] = q;
          }
          SCOPED_TRACE(std::string(mapping_name(mapping)) + ", block " + std::to_string(block) + ", lattice " +
                       std::to_string(n[0]) + "x" + std::to_string(n[1]) + "x" + std::to_string(n[2]) + ", trial " +
                       std::to_string(trial));
          std::vector<int> count(std::size_t(box.n[0] * box.n[1] * box.n[2]), 0);
          const auto take = [&](bool region_pass, unsigned first, unsigned end) {
            StepArgs<float> a;
            a.box = box;
            a.region = r;
            a.region_pass = region_pass;
            for (int z = 0; z < box.n[2]; ++z)
              for (unsigned p = first * block; p < end * block; ++p) {
                int x, y;
                if (!thread_cell(box, mapping, p, z, x, y) || skips_cell(a, x, y, z)) continue;
                ASSERT_TRUE(x >= 0 && x < box.n[0] && y >= 0 && y < box.n[1]);
                ++count[std::size_t(x + box.n[0] * (y + box.n[1] * z))];
              }
          };
          take(false, 0, (launch_threads(box, mapping) + block - 1) / block);
          if (step_region_cells(r) > 0) {
            unsigned first, end;
            step_region_blocks(box, mapping, r, block, first, end);
            ASSERT_LE(first, end);
            take(true, first, end);
          }
          for (int c : count) ASSERT_EQ(c, 1);
        }
      }
    }
  }
}

}  // namespace
}  // namespace rheo::lbm_cuda::test
