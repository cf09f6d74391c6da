// The GPU kernels' per-cell code (AA pattern, aa_step.hpp), run by a host loop, against the
// plain two-buffer pull step of lattice.hpp: every face rule, edges and corners, both velocity
// sets, every collision model, with and without a force field. Needs no GPU (label unit).
#include "host_models.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace rheo::lbm_cuda::test {
namespace {

using lbm::CollisionModel;
using lbm::FaceKind;
using lbm::LesModel;

struct BoxCase {
  const char* name;
  int n[3];
  FaceKind face[6];
  float inflow[3];
};

// Small boxes that put every rule on faces, edges and corners, including a 1-cell periodic axis.
const BoxCase kBoxes[] = {
    {"oblique_inflow", {9, 7, 5},
     {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Inlet, FaceKind::Outflow, FaceKind::Outflow, FaceKind::Outflow},
     {0.04f, 0.03f, 0.0f}},
    {"channel_walls_periodic", {6, 8, 4},
     {FaceKind::Periodic, FaceKind::Periodic, FaceKind::Wall, FaceKind::Wall, FaceKind::Periodic, FaceKind::Periodic},
     {0.02f, 0.0f, 0.0f}},
    {"closed_box", {6, 5, 7},
     {FaceKind::Wall, FaceKind::Wall, FaceKind::Wall, FaceKind::Wall, FaceKind::Wall, FaceKind::Wall},
     {0.0f, 0.0f, 0.0f}},
    {"periodic_2d_one_cell_z", {8, 6, 1},
     {FaceKind::Periodic, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Periodic},
     {0.05f, -0.02f, 0.0f}},
    {"inlet_outflow_walls_periodic", {7, 4, 6},
     {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Wall, FaceKind::Wall},
     {-0.05f, 0.0f, 0.0f}},
    // Larger than twice the absorbing layer (3 cells) on x and y: interior cells inside and outside
    // the layer, next to outflow, inlet, wall and periodic faces.
    {"oblique_walls_periodic_z", {14, 12, 5},
     {FaceKind::Outflow, FaceKind::Inlet, FaceKind::Inlet, FaceKind::Wall, FaceKind::Periodic, FaceKind::Periodic},
     {-0.03f, 0.04f, 0.0f}},
    // Rows of one and two cells: every cell is an x-edge cell of both (resp. one) x faces, the
    // x-edge form's wrap by nx and its rules on both sides of one cell.
    {"one_cell_rows_periodic_x", {1, 5, 5},
     {FaceKind::Periodic, FaceKind::Periodic, FaceKind::Wall, FaceKind::Wall, FaceKind::Inlet, FaceKind::Outflow},
     {0.0f, 0.0f, 0.04f}},
    {"two_cell_rows_open_x", {2, 6, 5},
     {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic, FaceKind::Wall, FaceKind::Outflow},
     {0.03f, 0.01f, -0.02f}},
};

LatticeSetup make_setup(const BoxCase& b, float tau, float smagorinsky_c, bool force, std::uint32_t seed) {
  LatticeSetup s;
  for (int a = 0; a < 3; ++a) s.box.n[a] = b.n[a];
  for (int f = 0; f < 6; ++f) s.box.face[f] = b.face[f];
  for (int a = 0; a < 3; ++a) s.inflow[a] = b.inflow[a];
  s.collision = lbm::make_collision_params(tau, 3.0f / 16.0f, smagorinsky_c);
  // lbm_cpu's absorbing layer at the open faces, shortened to fit the small boxes.
  s.collision.sponge_cells = 3;
  s.collision.sponge_tau = 0.05f;
  if (force) {
    // A random force density of the size the coupler spreads (1e-4 lattice units): it drives
    // shear everywhere, so LES, walls and outflow all see non-equilibrium populations.
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(-1e-4f, 1e-4f);
    s.force.resize(3 * s.cells());
    for (float& v : s.force) v = d(rng);
  }
  return s;
}

struct Diff {
  double velocity = 0;    // max |u_aa - u_ref| (lattice units)
  double density = 0;     // max |rho_aa - rho_ref|
  long interior_mismatch = 0;  // interior post-collision populations not bit-identical
  long interior_updates = 0;   // cell updates that ran the interior form
  long yz_interior_updates = 0;  // ... the x-edge form or the general form's y-z version (y-z-interior cells)
};

template <class VS, class S, CollisionModel M, LesModel LES, bool FORCE>
Diff run_pair(const LatticeSetup& s, int steps, CellPath path = CellPath::Auto) {
  PullReference<VS, M, LES, FORCE> ref(s);
  AaHost<VS, S, M, LES, FORCE> aa(s, path);
  Diff d;
  for (int t = 0; t < steps; ++t) {
    ref.step();
    aa.step();
    aa.complete_fields();
    const std::size_t n = s.cells();
    for (std::size_t c = 0; c < 3 * n; ++c)
      d.velocity = std::fmax(d.velocity, std::fabs(double(aa.velocity()[c]) - double(ref.velocity()[c])));
    for (std::size_t c = 0; c < n; ++c)
      d.density = std::fmax(d.density, std::fabs(double(aa.density()[c]) - double(ref.density()[c])));
    for (int z = 0; z < s.box.n[2]; ++z)
      for (int y = 0; y < s.box.n[1]; ++y)
        for (int x = 0; x < s.box.n[0]; ++x) {
          float f[VS::Q];
          if (!aa.post_collision(x, y, z, f)) continue;
          for (int i = 0; i < VS::Q; ++i)
            if (f[i] != ref.post_collision(i, s.index(x, y, z))) ++d.interior_mismatch;
        }
  }
  d.interior_updates = aa.interior_updates();
  d.yz_interior_updates = aa.yz_interior_updates();
  return d;
}

// FP32: the AA layout must reproduce the pull step exactly: the same float operations on the
// same values, so interior post-collision populations are bit-identical. Boundary-cell fields come
// from the step itself (identical); interior fields are reconstructed from the post-collision
// populations (u = (sum c f* - F/2) / rho), which differs from the pre-collision sum by rounding
// only: a few ulp of |u| <= 0.06, far below 1e-6. A wrong rule or index shows up as >= 1e-4.
constexpr double kFieldTolerance = 1e-6;

template <class VS, CollisionModel M, LesModel LES, bool FORCE>
void check_all_boxes(float tau, float smagorinsky_c) {
  for (const BoxCase& b : kBoxes) {
    SCOPED_TRACE(std::string(VS::name) + " " + b.name + (FORCE ? " force" : " no-force"));
    const LatticeSetup s = make_setup(b, tau, smagorinsky_c, FORCE, 7u);
    // Interior cells (all neighbours inside, no wrap) run the interior form, the x-edge cells of
    // interior rows the x-edge form (or the general form's y-z version), the others the general one, as the GPU does
    // for whole warps; then every cell through the general form alone.
    long interior_cells = 0, yz_interior_cells = 0;
    for (int z = 1; z + 1 < b.n[2]; ++z)
      for (int y = 1; y + 1 < b.n[1]; ++y)
        for (int x = 0; x < b.n[0]; ++x) ++(x >= 1 && x + 1 < b.n[0] ? interior_cells : yz_interior_cells);
    // ZColumns: the kernel's threads in order (update_column(), two planes per thread: chunks of one
    // and two planes, the pipelined loop over two cells where a chunk has two interior planes).
    for (CellPath path : {CellPath::Auto, CellPath::GeneralOnly, CellPath::ZColumns, CellPath::YzGeneral}) {
      SCOPED_TRACE(path == CellPath::Auto          ? "interior + x-edge + general form"
                   : path == CellPath::ZColumns  ? "z columns (pipelined interior form)"
                   : path == CellPath::YzGeneral ? "interior + general form (its y-z-interior version on x edges)"
                                                 : "general form only");
      // 13 steps: both layouts, odd end state (layout N) ...
      const Diff odd = run_pair<VS, float, M, LES, FORCE>(s, 13, path);
      EXPECT_EQ(odd.interior_mismatch, 0);
      EXPECT_LT(odd.velocity, kFieldTolerance);
      EXPECT_LT(odd.density, kFieldTolerance);
      if (path != CellPath::ZColumns) {  // the per-cell loop counts its forms
        const bool per_form = path == CellPath::Auto || path == CellPath::YzGeneral;
        EXPECT_EQ(odd.interior_updates, per_form ? 13 * interior_cells : 0);
        EXPECT_EQ(odd.yz_interior_updates, per_form ? 13 * yz_interior_cells : 0);
      }
      // ... and an even one (layout O).
      const Diff even = run_pair<VS, float, M, LES, FORCE>(s, 8, path);
      EXPECT_EQ(even.interior_mismatch, 0);
      EXPECT_LT(even.velocity, kFieldTolerance);
    }
  }
}

TEST(AaPattern, BoxesExerciseBothForms) {
  // The fast forms must have been tested: most boxes have interior cells and y-z-interior edge
  // cells, and one has interior cells outside the absorbing layer (its skip test) as well as
  // inside it.
  long boxes_with_interior = 0, boxes_with_yz_interior = 0;
  bool interior_outside_sponge = false, interior_inside_sponge = false;
  for (const BoxCase& b : kBoxes) {
    const LatticeSetup s = make_setup(b, 0.8f, 0.0f, false, 1u);
    bool any = false, any_yz = false;
    for (int z = 0; z < b.n[2]; ++z)
      for (int y = 0; y < b.n[1]; ++y)
        for (int x = 0; x < b.n[0]; ++x) {
          any_yz = any_yz || cell_form(s.box, x, y, z) == CellForm::YzInterior;
          if (!is_interior(s.box, x, y, z)) continue;
          any = true;
          const bool sponge = lbm::sponge_tau_increment(s.box, s.collision, x, y, z) > 0.0f;
          EXPECT_EQ(sponge_extra_tau(s.box, s.collision, x, y, z),
                    lbm::sponge_tau_increment(s.box, s.collision, x, y, z));
          (sponge ? interior_inside_sponge : interior_outside_sponge) = true;
        }
    boxes_with_interior += any;
    boxes_with_yz_interior += any_yz;
  }
  EXPECT_GE(boxes_with_interior, 4);
  EXPECT_GE(boxes_with_yz_interior, 4);
  EXPECT_TRUE(interior_outside_sponge);
  EXPECT_TRUE(interior_inside_sponge);
}

TEST(AaPattern, BranchFreeSpongeIsTheLatticeIncrement) {
  // The FP16 kernels' table form of the absorbing layer (sponge_extra_tau_from_table()) against
  // lattice.hpp's sponge_tau_increment(), bit for bit, in every cell of every box (all face
  // kinds on every axis), for a layer thinner and thicker than the boxes, and off.
  long inside = 0, outside = 0;
  for (const BoxCase& b : kBoxes)
    for (int cells : {0, 1, 3, 7, lbm::kMaxSpongeCells}) {
      LatticeSetup s = make_setup(b, 0.8f, 0.0f, false, 1u);
      s.collision.sponge_cells = cells;
      StepArgs<__half> a;
      a.box = s.box;
      a.collision = s.collision;
      set_sponge_layer(a);
      for (int z = 0; z < b.n[2]; ++z)
        for (int y = 0; y < b.n[1]; ++y)
          for (int x = 0; x < b.n[0]; ++x) {
            const float expected = lbm::sponge_tau_increment(s.box, s.collision, x, y, z);
            const float got = sponge_extra_tau_from_table(a, x, y, z);
            EXPECT_EQ(std::memcmp(&got, &expected, sizeof(float)), 0)
                << b.name << " sponge_cells " << cells << " cell " << x << "," << y << "," << z << ": " << got
                << " vs " << expected;
            (expected > 0.0f ? inside : outside) += 1;
          }
    }
  EXPECT_GT(inside, 100);  // both sides of the layer were compared
  EXPECT_GT(outside, 100);
  StepArgs<__half> a;
  a.collision.sponge_cells = lbm::kMaxSpongeCells + 1;
  EXPECT_THROW(set_sponge_layer(a), std::out_of_range);
}

TEST(AaPattern, D3Q19BgkMatchesPullStep) {
  check_all_boxes<lbm::D3Q19, CollisionModel::BGK, LesModel::None, false>(0.8f, 0.0f);
  check_all_boxes<lbm::D3Q19, CollisionModel::BGK, LesModel::None, true>(0.8f, 0.0f);
}

TEST(AaPattern, D3Q19TrtMatchesPullStep) {
  check_all_boxes<lbm::D3Q19, CollisionModel::TRT, LesModel::None, true>(0.6f, 0.0f);
}

TEST(AaPattern, D3Q19RegularizedLesMatchesPullStep) {
  // The production model at the paper's tau (0.50003) with Smagorinsky.
  check_all_boxes<lbm::D3Q19, CollisionModel::Regularized, LesModel::Smagorinsky, false>(0.50003f, 0.1f);
  check_all_boxes<lbm::D3Q19, CollisionModel::Regularized, LesModel::Smagorinsky, true>(0.50003f, 0.1f);
}

TEST(AaPattern, D3Q27MatchesPullStep) {
  check_all_boxes<lbm::D3Q27, CollisionModel::BGK, LesModel::None, true>(0.7f, 0.0f);
  check_all_boxes<lbm::D3Q27, CollisionModel::Regularized, LesModel::Smagorinsky, true>(0.50003f, 0.1f);
}

// The x-edge form and the general form's y-z version must leave every stored value as the
// general form does, not only what the next step reads back: the same bits in all Q n slots (the
// rule values of wall and outflow directions, the inlet directions' unread own slots) and in
// the fields, over both layouts, in both storages, with the force field and fields every step.
// The pull-step comparison above sees boundary cells only through their fields and neighbours.
template <class S>
void expect_forms_store_the_same(const BoxCase& b) {
  const LatticeSetup s = make_setup(b, 0.50003f, 0.1f, true, 5u);
  AaHost<lbm::D3Q19, S, CollisionModel::BGK, LesModel::Smagorinsky, true> general(s, CellPath::GeneralOnly),
      x_edge(s, CellPath::Auto), yz_general(s, CellPath::YzGeneral);
  for (auto* h : {&general, &x_edge, &yz_general}) h->set_all_fields(true);
  for (int t = 0; t < 7; ++t) {
    general.step();
    x_edge.step();
    yz_general.step();
    for (const auto* h : {&x_edge, &yz_general}) {
      SCOPED_TRACE(std::string(h == &x_edge ? "x-edge form" : "general y-z version") + ", step " + std::to_string(t + 1));
      ASSERT_EQ(std::memcmp(h->storage().data(), general.storage().data(), general.storage().size() * sizeof(S)), 0);
      ASSERT_EQ(std::memcmp(h->velocity().data(), general.velocity().data(), general.velocity().size() * sizeof(float)), 0);
      ASSERT_EQ(std::memcmp(h->density().data(), general.density().data(), general.density().size() * sizeof(float)), 0);
    }
  }
}

TEST(AaPattern, XEdgeFormsStoreWhatTheGeneralFormStores) {
  for (const BoxCase& b : kBoxes) {
    SCOPED_TRACE(b.name);
    expect_forms_store_the_same<float>(b);
    expect_forms_store_the_same<__half>(b);
  }
}

TEST(AaPattern, Fp16StorageStaysCloseToFp32) {
  // Half precision keeps 11 significant bits of each shifted population (|f - w| <~ 0.02 here:
  // absolute rounding <= 0.02 * 2^-11 ~ 1e-5 per value and step). Over 40 steps of the oblique
  // inflow the velocity error must stay a small fraction of the inflow speed (0.05): 2% bounds
  // 40 steps of such rounding summed over 19 populations; a wrong scale or layout gives O(1).
  const LatticeSetup s = make_setup(kBoxes[0], 0.50003f, 0.1f, true, 11u);
  const Diff d = run_pair<lbm::D3Q19, __half, CollisionModel::Regularized, LesModel::Smagorinsky, true>(s, 40);
  const double inflow = std::hypot(double(s.inflow[0]), double(s.inflow[1]));
  std::printf("fp16 storage, 40 steps oblique inflow: max |du| = %.3g lattice (%.3g of the inflow)\n",
              d.velocity, d.velocity / inflow);
  EXPECT_LT(d.velocity / inflow, 0.02);
  EXPECT_GT(d.velocity, 0.0);  // half precision cannot be exact: a zero means fp32 ran instead
}

TEST(AaPattern, StorageRoundTrip) {
  // The FP16 scale 2^15 is exact, so representable values come back unchanged.
  __half h;
  for (float v : {0.0f, 1.0f / 1024.0f, -0.25f, 1.5f, 3.0517578125e-05f}) {
    Storage<__half>::store(&h, v);
    EXPECT_EQ(Storage<__half>::load(&h), v);
  }
}

// The step kernel's thread mappings (StepMapping): every thread of every plane gets a distinct
// cell of the box, all cells are covered, and the form it runs is one the tests above check
// against the pull step for that cell: the general form anywhere, the y-z form only where
// is_yz_interior(), the interior form exactly on the interior cells (RowAligned: where nx, ny >= 3
// it is cell_form()'s choice). RowAligned through map_row_aligned_thread(), whose pieces the
// kernel calls; WarpVote as the kernel votes: plane-linear cells, per 32 threads the cheapest form
// all 32 allow (threads past the plane count as not interior). Boxes: the ones above, thin ones,
// and rows longer than a warp.
TEST(AaPattern, KernelThreadMappingsCoverEveryCellOnceInAnAdmissibleForm) {
  std::vector<std::array<int, 3>> sizes;
  for (const BoxCase& b : kBoxes) sizes.push_back({b.n[0], b.n[1], b.n[2]});
  for (const std::array<int, 3>& n : {std::array<int, 3>{3, 3, 3}, {2, 5, 4}, {5, 2, 4}, {1, 1, 1},
                                      {70, 9, 3}, {33, 34, 6}, {64, 4, 4}})
    sizes.push_back(n);
  // WarpVoteInline maps threads exactly as WarpVote (the forms are inline, not other forms).
  for (const StepMapping mapping : {StepMapping::RowAligned, StepMapping::WarpVote, StepMapping::WarpVoteInline})
    for (const std::array<int, 3>& n : sizes) {
      SCOPED_TRACE(std::to_string(n[0]) + "x" + std::to_string(n[1]) + "x" + std::to_string(n[2]) + " " +
                   mapping_name(mapping));
      lbm::BoxBoundary box{};
      for (int a = 0; a < 3; ++a) box.n[a] = n[a];
      const unsigned nxy = unsigned(n[0] * n[1]);
      std::vector<int> hits(std::size_t(nxy) * std::size_t(n[2]), 0);
      int interior_seen = 0, inadmissible = 0, not_as_host = 0, out_of_box = 0;
      // Whole warps past plane_threads() are launched and must find no cell.
      const unsigned launched = (plane_threads(box, mapping) + 31) / 32 * 32 + 32;
      for (int z = 0; z < n[2]; ++z)
        for (unsigned p0 = 0; p0 < launched; p0 += 32) {
          bool warp_interior = true, warp_yz = true;
          for (unsigned p = p0; p < p0 + 32; ++p) {
            const bool valid = p < nxy;
            const int x = valid ? int(p % unsigned(n[0])) : 0, y = valid ? int(p / unsigned(n[0])) : 0;
            warp_interior = warp_interior && valid && is_interior(box, x, y, z);
            warp_yz = warp_yz && valid && is_yz_interior(box, y, z);
          }
          for (unsigned p = p0; p < p0 + 32; ++p) {
            int x = -1, y = -1;
            CellForm form = CellForm::General;
            if (mapping == StepMapping::RowAligned) {
              if (!map_row_aligned_thread(box, p, z, x, y, form)) continue;
            } else {
              if (p >= nxy) continue;
              x = int(p % unsigned(n[0]));
              y = int(p / unsigned(n[0]));
              form = warp_interior ? CellForm::Interior : (warp_yz ? CellForm::YzInterior : CellForm::General);
            }
            if (x < 0 || x >= n[0] || y < 0 || y >= n[1]) {
              ++out_of_box;
              continue;
            }
            ++hits[std::size_t(z) * nxy + std::size_t(y) * std::size_t(n[0]) + std::size_t(x)];
            const bool admissible = form == CellForm::General ? true
                                    : form == CellForm::YzInterior ? is_yz_interior(box, y, z)
                                                                   : is_interior(box, x, y, z);
            inadmissible += admissible ? 0 : 1;
            if (mapping == StepMapping::RowAligned && n[0] >= 3 && n[1] >= 3)
              not_as_host += form == cell_form(box, x, y, z) ? 0 : 1;
            interior_seen += form == CellForm::Interior ? 1 : 0;
          }
        }
      EXPECT_EQ(out_of_box, 0);
      EXPECT_EQ(inadmissible, 0);
      EXPECT_EQ(not_as_host, 0);
      EXPECT_EQ(std::count(hits.begin(), hits.end(), 1), std::ptrdiff_t(hits.size()));
      const int interior = std::max(n[0] - 2, 0) * std::max(n[1] - 2, 0) * std::max(n[2] - 2, 0);
      if (mapping == StepMapping::RowAligned) EXPECT_EQ(interior_seen, interior);
      else EXPECT_LE(interior_seen, interior);
    }
  // The vote gives a 64-cell interior row segment of a 64 x 4 x 4 box no interior warp (every
  // warp holds an x-edge cell); a 70-wide row has one fully interior warp of 32 (x = 32..63):
  // checked by the counts above through EXPECT_LE only, the GPU tests compare the results.
}

// The ZColumns kernel's threads (update_column(): a thread's column over a chunk of planes, the
// next cell's loads before the current cell's collision) give the stored populations and fields of
// the per-cell loop bit for bit, for 1, 2, 3 and 8 planes per thread (chunks of one plane up to the
// whole box), both storages, with the force field and fields every step. Boxes: the
// absorbing-layer box of the tests above and one with rows longer than a warp that 32 does not
// divide (whole warps in interior rows, a warp straddling the last row's end, the rim threads).
template <class S>
void expect_z_columns_bitwise(const LatticeSetup& s, unsigned planes, bool all_fields) {
  AaHost<lbm::D3Q19, S, CollisionModel::BGK, LesModel::Smagorinsky, true> per_cell(s), columns(s, CellPath::ZColumns);
  columns.set_column_planes(planes);
  per_cell.set_all_fields(all_fields);
  columns.set_all_fields(all_fields);
  long differ = 0, fields_differ = 0;
  for (int t = 0; t < 7; ++t) {
    per_cell.step();
    columns.step();
    for (std::size_t k = 0; k < per_cell.storage().size(); ++k)
      differ += std::memcmp(&per_cell.storage()[k], &columns.storage()[k], sizeof(S)) != 0;
    for (std::size_t k = 0; k < per_cell.velocity().size(); ++k)
      fields_differ += std::memcmp(&per_cell.velocity()[k], &columns.velocity()[k], sizeof(float)) != 0;
    for (std::size_t k = 0; k < per_cell.density().size(); ++k)
      fields_differ += std::memcmp(&per_cell.density()[k], &columns.density()[k], sizeof(float)) != 0;
  }
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(fields_differ, 0);
}

TEST(AaPattern, ZColumnsIsBitwiseThePerCellStep) {
  const BoxCase long_rows{"long_rows", {37, 6, 9},
                          {FaceKind::Inlet, FaceKind::Outflow, FaceKind::Periodic, FaceKind::Periodic,
                           FaceKind::Wall, FaceKind::Outflow},
                          {0.03f, 0.01f, -0.02f}};
  for (const BoxCase& b : {kBoxes[5], kBoxes[0], kBoxes[3], long_rows})
    for (unsigned planes : {1u, 2u, 3u, 8u})
      for (bool all_fields : {false, true}) {
        SCOPED_TRACE(std::string(b.name) + ", " + std::to_string(planes) + " planes per thread" +
                     (all_fields ? ", fields every step" : ""));
        const LatticeSetup s = make_setup(b, 0.50003f, 0.1f, true, 3u);
        expect_z_columns_bitwise<float>(s, planes, all_fields);
        expect_z_columns_bitwise<__half>(s, planes, all_fields);
      }
}

// divide_plane_index() (multiply-high with a remainder fix-up) against integer division over
// the range the plugin admits (p < 2^24): every divisor up to 300 densely, then large divisors
// and the largest p for each.
TEST(AaPattern, PlaneIndexDivisionIsExact) {
  int wrong = 0;
  // The kernel's form: the magic from StepArgs::nx_magic (plane_divisor_magic(), on the host).
  auto check = [&](unsigned p, unsigned d) {
    int r = -1, q = -1;
    divide_plane_index(p, d, plane_divisor_magic(d), r, q);
    wrong += (unsigned(q) != p / d || unsigned(r) != p % d) ? 1 : 0;
  };
  for (unsigned d = 1; d <= 300; ++d)
    for (unsigned p = 0; p < 40000; p += 7) check(p, d);
  for (unsigned d : {1u, 2u, 3u, 254u, 255u, 256u, 4094u, 4096u, 65535u, 65536u, 1u << 23, (1u << 24) - 1u})
    for (unsigned p : {0u, d - 1u, d, (1u << 24) - 1u, (1u << 24) - 2u, (1u << 24) - d % (1u << 24), 12345678u})
      if (p < (1u << 24)) check(p, d);
  EXPECT_EQ(wrong, 0);
}

// The fields a step writes for every cell (the plugin's mode once a consumer asked for velocity())
// have the same bits as the fields reconstructed on demand (launch_fields(): complete_fields()
// here): otherwise a run whose consumer starts reading mid-way sees a rounding-level jump, and the
// shared conformance suite's reset-twice comparison (velocity() switches the mode between its two
// runs) fails on the GPU. Both storages, with a force field, inlet/outflow/walls and interior cells.
template <class S>
void expect_fields_every_step_match_on_demand() {
  for (const BoxCase& b : {kBoxes[0], kBoxes[5]}) {
    SCOPED_TRACE(std::string(b.name) + " " + Storage<S>::name);
    const LatticeSetup setup = make_setup(b, 0.52f, 0.16f, true, 11);
    AaHost<lbm::D3Q19, S, CollisionModel::BGK, LesModel::Smagorinsky, true> every(setup), on_demand(setup);
    every.set_all_fields(true);
    for (int step = 0; step < 7; ++step) {
      every.step();
      on_demand.step();
    }
    on_demand.complete_fields();
    std::size_t differing = 0;
    for (std::size_t k = 0; k < every.velocity().size(); ++k)
      differing += std::memcmp(&every.velocity()[k], &on_demand.velocity()[k], sizeof(float)) != 0 ? 1 : 0;
    for (std::size_t k = 0; k < every.density().size(); ++k)
      differing += std::memcmp(&every.density()[k], &on_demand.density()[k], sizeof(float)) != 0 ? 1 : 0;
    EXPECT_EQ(differing, 0u) << "of " << every.velocity().size() + every.density().size() << " field values";
  }
}

TEST(AaPattern, FieldsEveryStepHaveTheBitsOfFieldsOnDemand) {
  expect_fields_every_step_match_on_demand<float>();
  expect_fields_every_step_match_on_demand<__half>();
}

// The RowAligned kernel runs the interior form with its stores off on the x-edge threads of
// interior rows (their cells are rim threads'; step_impl.cuh): such an update must leave every
// population and field as it was, in both layouts, with fields written every step. (The reads it
// does are of the neighbouring rows' cells: inside the array for 1 <= y, z <= n - 2.)
template <class S>
void expect_interior_form_with_stores_off_changes_nothing() {
  const LatticeSetup setup = make_setup(kBoxes[5], 0.52f, 0.16f, true, 13);
  AaHost<lbm::D3Q19, S, CollisionModel::BGK, LesModel::Smagorinsky, true> host(setup);
  host.set_all_fields(true);
  const int nx = setup.box.n[0], ny = setup.box.n[1], nz = setup.box.n[2];
  for (int parity = 0; parity < 2; ++parity) {
    SCOPED_TRACE(std::string(Storage<S>::name) + (parity == 0 ? " layout N (in place)" : " layout O (pull)"));
    host.step();  // populations and fields away from the initial state; parity flips each time
    const std::vector<S> f = host.storage();
    const std::vector<float> u = host.velocity(), rho = host.density();
    int updates = 0;
    for (int z = 1; z + 1 < nz; ++z)
      for (int y = 1; y + 1 < ny; ++y)
        for (const int x : {0, nx - 1}) {
          host.interior_form_with_stores_off(x, y, z);
          ++updates;
        }
    EXPECT_EQ(updates, 2 * (ny - 2) * (nz - 2));
    EXPECT_EQ(std::memcmp(host.storage().data(), f.data(), f.size() * sizeof(S)), 0);
    EXPECT_EQ(std::memcmp(host.velocity().data(), u.data(), u.size() * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(host.density().data(), rho.data(), rho.size() * sizeof(float)), 0);
  }
}

TEST(AaPattern, InteriorFormWithStoresOffChangesNothing) {
  expect_interior_form_with_stores_off_changes_nothing<float>();
  expect_interior_form_with_stores_off_changes_nothing<__half>();
}

}  // namespace
}  // namespace rheo::lbm_cuda::test
