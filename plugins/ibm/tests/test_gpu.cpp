// The coupler's CUDA part on lbm_cuda (label gpu; skipped with the reason printed when no GPU is
// present): sphere drag against lbm_cpu, swimming on the paper's full grid, and the cost of
// coupling + body per simulation step against the fluid step.
#include "drag_support.hpp"
#include "swim_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <map>
#include <sstream>
#include <string>
#include <omp.h>

using namespace rheo;
using namespace rheo::ibm;
using namespace rheo::ibm::test;

namespace {
constexpr double kPi = 3.14159265358979323846;

#define SKIP_WITHOUT_GPU()                                             \
  do {                                                                 \
    const std::string why = no_gpu_reason();                           \
    if (!why.empty()) {                                                \
      std::printf("skipped: %s\n", why.c_str());                       \
      GTEST_SKIP() << why;                                             \
    }                                                                  \
  } while (0)

// Fixed sphere at Re = 100, 16 cells per diameter: exactly the long CPU case (drag_support.hpp).
double sphere_cd(Backend backend, int threads) {
  SphereDragCase c;
  c.cells_per_diameter = 16;
  c.backend = backend;
  c.threads = threads;
  c.verbose = false;
  return sphere_drag(c).cd;
}
}  // namespace

TEST(Gpu, SphereDragMatchesCpuAndReference) {
  SKIP_WITHOUT_GPU();
  const int threads = omp_get_max_threads();
  const double gpu = sphere_cd(Backend::Cuda, threads);
  const double cpu = sphere_cd(Backend::Cpu, threads);
  std::printf("sphere Re 100, 16 cells/D: Cd lbm_cuda %.4f, lbm_cpu %.4f (difference %.3f%%), reference 1.09\n", gpu, cpu,
              100 * std::abs(gpu - cpu) / cpu);
  EXPECT_NEAR(gpu / cpu, 1.0, 0.01);
  EXPECT_NEAR(gpu, 1.09, 0.05 * 1.09);
}

TEST(Gpu, SwimmingPapersGrid) {
  SKIP_WITHOUT_GPU();
  // The CPU long test's case (Long.SwimmingPapersGridHat2) on lbm_cuda.
  SwimResult result[2];
  for (int k = 0; k < 2; ++k) {
    SwimCase c = papers_grid_swim_case(k == 0 ? 2.0 : 3.0);
    c.backend = Backend::Cuda;
    c.threads = omp_get_max_threads();
    c.verbose = false;
    result[k] = swim_case(c);
  }
  const SwimResult &slow = result[0], &fast = result[1];
  std::printf("swimming, paper's grid 200x200x50 on lbm_cuda, 10000 markers: 2 Hz: %.3f BL/s, tail %.3f m, St %.3f; 3 Hz: %.3f BL/s, tail %.3f m, St %.3f\n",
              slow.speed_bl, slow.tail_pp, slow.strouhal, fast.speed_bl, fast.tail_pp, fast.strouhal);
  for (const SwimResult* r : {&slow, &fast}) {
    EXPECT_GT(r->speed_bl, 0.2);
    EXPECT_LT(r->speed_bl, 2.0);
    EXPECT_GT(r->strouhal, 0.2);
    EXPECT_LT(r->strouhal, 1.0);
  }
  EXPECT_GT(fast.speed_bl, slow.speed_bl);
}

namespace {
// Sets an environment variable for a scope (the coupler's benchmark switches, ibm_cuda.cu
// Ibm::Device: read when its device part is made, i.e. at the first exchange).
struct ScopedEnv {
  std::string name;
  ScopedEnv(const char* n, const char* value) : name(n) {
    if (value) setenv(n, value, 1);
    else unsetenv(n);
  }
  ~ScopedEnv() { unsetenv(name.c_str()); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;
};

// A fish in a 0.2 m/s flow on the paper's spacing (dx 2 cm, dt 4 ms) with alternating joint
// torques, `steps` steps; the markers on the device (rig) or per marker (host skinning).
struct FishRun {
  Eigen::VectorXd q, v;
  std::map<std::string, double> diagnostics;
  bool rig_active = false;
};
FishRun run_fish(Backend backend, bool device_markers, int steps, std::vector<std::int64_t> cells = {64, 40, 24},
                 const std::string& kernel = "peskin4") {
  const int threads = omp_get_max_threads();
  Scene s;
  s.fluid = make_fluid({{"cells", cells}, {"dx", 0.02}, {"dt", 0.004}, {"viscosity", 1e-4}, {"max_speed", 0.6}}, threads, backend);
  const double x0 = s.fluid->grid().origin[0] + 0.4 * double(cells[0]) * 0.02 + 0.32;
  auto fish = std::make_unique<fish::FishBody>(
      rheo::test::make_config(fish::fish_body_schema(), "body", {{"position", std::vector<double>{x0, 0.01, 0.005}}, {"heading", 0.1}}),
      Context{});
  fish::FishBody* body = fish.get();
  s.bodies.push_back(std::move(fish));
  s.coupler = make_coupler({{"kernel", kernel}}, threads);
  s.coupler->set_device_markers(device_markers);
  attach(s);
  s.fluid->set_flow(Flow{0, 0.2});
  s.fluid->reset(1);
  for (int i = 0; i < steps; ++i) {
    const double sign = (i / 25) % 2 ? 1.0 : -1.0;
    body->set_joint_torques(std::vector<double>{0.02 * sign, -0.02 * sign, 0.02 * sign, -0.02 * sign});
    s.step();
  }
  s.fluid->synchronize();
  return FishRun{body->q(), body->v(), s.coupler->diagnostics(), s.coupler->device_markers_active()};
}
}  // namespace

// The markers-on-device path (skinning, reduced implicit solve, wrenches on the GPU) against the
// per-marker device path and against lbm_cpu's host path: the same fish, flow and torques, 100
// steps. Same arithmetic in double at the markers; the fields are float32 and the GPU spreads with
// float atomics (order varies), so runs differ by float rounding grown over 100 steps of a free
// body: state within 1e-4 of its scale (the per-step rounding ~1e-7, measured: see the printout),
// forces within 1e-3 of their scale. The CPU comparison carries lbm_cpu vs lbm_cuda's own
// rounding too (same bound: the sphere drag agrees to ~1e-5).
TEST(Gpu, DeviceMarkersMatchPerMarkerAndHostPaths) {
  SKIP_WITHOUT_GPU();
  const int steps = 100;
  const FishRun rig = run_fish(Backend::Cuda, true, steps), per_marker = run_fish(Backend::Cuda, false, steps),
                host = run_fish(Backend::Cpu, true, steps);
  FishRun atomic;
  {
    const ScopedEnv spread("RHEO_IBM_SPREAD", "atomic"), order("RHEO_IBM_SORT", "0"), wait("RHEO_IBM_WAIT", "sync");
    atomic = run_fish(Backend::Cuda, true, steps);
  }
  FishRun looped, lanes16, shared;
  {
    // Session 6's shared box accumulators (the default until session 7): the same sums per box
    // cell (host-tested bitwise), the blocks' atomics in another order.
    const ScopedEnv share("RHEO_IBM_SHARE", "1");
    shared = run_fish(Backend::Cuda, true, steps);
  }
  {
    // The plane kernels on 40 blocks looping over their virtual blocks (benchmark switch): the
    // same work per virtual block, spreading order apart.
    const ScopedEnv grid("RHEO_IBM_GRID", "40");
    looped = run_fish(Backend::Cuda, true, steps);
  }
  {
    // Session 5's lane kernels (16 lanes per marker, stencils evaluated in each kernel, a
    // separate overlap kernel), register-bounded: the same arithmetic per marker and per cell,
    // sums in another order (butterflies of 16 lanes vs 4; the spreading's atomics).
    const ScopedEnv lanes("RHEO_IBM_LANES", "16"), bounds("RHEO_IBM_BOUNDS", "1");
    lanes16 = run_fish(Backend::Cuda, true, steps);
  }
  EXPECT_TRUE(rig.rig_active) << "the fish should take the markers-on-device path";
  EXPECT_TRUE(atomic.rig_active);
  for (const auto& [name, other] : {std::pair<const char*, const FishRun*>{"plane kernels on 40 looping blocks", &looped},
                                    {"session 5's lane kernels (16 lanes, bounded)", &lanes16},
                                    {"shared box accumulators (RHEO_IBM_SHARE=1)", &shared}}) {
    const double dq = (rig.q - other->q).cwiseAbs().maxCoeff(), dv = (rig.v - other->v).cwiseAbs().maxCoeff();
    const double v_scale = std::max(0.05, rig.v.cwiseAbs().maxCoeff());
    std::printf("device markers, %s vs default after %d steps: |dq| %.3g, |dv| %.3g (v scale %.3g), force x %.6g vs %.6g, "
                "slip %.5g vs %.5g m/s, overlap min %.6g vs %.6g\n",
                name, steps, dq, dv, v_scale, other->diagnostics.at("force_x"), rig.diagnostics.at("force_x"), other->diagnostics.at("slip_rms"),
                rig.diagnostics.at("slip_rms"), other->diagnostics.at("overlap_min"), rig.diagnostics.at("overlap_min"));
    EXPECT_TRUE(other->rig_active) << name;
    EXPECT_LT(dq, 1e-4) << name;
    EXPECT_LT(dv, 1e-4 * v_scale) << name;
    EXPECT_NEAR(other->diagnostics.at("overlap_min"), rig.diagnostics.at("overlap_min"), 1e-5 * rig.diagnostics.at("overlap_min")) << name;
    EXPECT_NEAR(other->diagnostics.at("slip_rms"), rig.diagnostics.at("slip_rms"), 1e-3 * rig.diagnostics.at("slip_rms") + 1e-6) << name;
  }
  {
    // Block-tile spreading in Morton order, polled sums (default) against one atomic per stencil
    // cell in the body's marker order, stream synchronisation (session 3): the same sums in
    // another order, float rounding apart (same bounds as below).
    const double dq = (rig.q - atomic.q).cwiseAbs().maxCoeff(), dv = (rig.v - atomic.v).cwiseAbs().maxCoeff();
    const double v_scale = std::max(0.05, rig.v.cwiseAbs().maxCoeff());
    std::printf("device markers, tiles vs atomics after %d steps: |dq| %.3g, |dv| %.3g (v scale %.3g), force x %.6g vs %.6g, slip %.5g vs %.5g m/s\n",
                steps, dq, dv, v_scale, rig.diagnostics.at("force_x"), atomic.diagnostics.at("force_x"), rig.diagnostics.at("slip_rms"),
                atomic.diagnostics.at("slip_rms"));
    EXPECT_LT(dq, 1e-4);
    EXPECT_LT(dv, 1e-4 * v_scale);
    EXPECT_NEAR(rig.diagnostics.at("overlap_min"), atomic.diagnostics.at("overlap_min"), 1e-5 * atomic.diagnostics.at("overlap_min"));
    EXPECT_NEAR(rig.diagnostics.at("slip_rms"), atomic.diagnostics.at("slip_rms"), 1e-3 * atomic.diagnostics.at("slip_rms") + 1e-6);
  }
  EXPECT_FALSE(per_marker.rig_active);
  const double v_scale = std::max(0.05, rig.v.cwiseAbs().maxCoeff()), f_scale = std::max(
      {1e-4, std::abs(host.diagnostics.at("force_x")), std::abs(host.diagnostics.at("force_y"))});
  for (const auto& [name, other] : {std::pair<const char*, const FishRun*>{"per-marker", &per_marker}, {"host", &host}}) {
    const double dq = (rig.q - other->q).cwiseAbs().maxCoeff(), dv = (rig.v - other->v).cwiseAbs().maxCoeff();
    const double dfx = std::abs(rig.diagnostics.at("force_x") - other->diagnostics.at("force_x"));
    const double dfy = std::abs(rig.diagnostics.at("force_y") - other->diagnostics.at("force_y"));
    const double dtz = std::abs(rig.diagnostics.at("torque_z") - other->diagnostics.at("torque_z"));
    std::printf("device markers vs %s path after %d steps: |dq| %.3g, |dv| %.3g (v scale %.3g), force x %.5g vs %.5g, y %.5g vs %.5g, "
                "torque z %.4g vs %.4g, slip %.4g vs %.4g m/s, overlap min %.4g vs %.4g\n",
                name, steps, dq, dv, v_scale, rig.diagnostics.at("force_x"), other->diagnostics.at("force_x"), rig.diagnostics.at("force_y"),
                other->diagnostics.at("force_y"), rig.diagnostics.at("torque_z"), other->diagnostics.at("torque_z"),
                rig.diagnostics.at("slip_rms"), other->diagnostics.at("slip_rms"), rig.diagnostics.at("overlap_min"),
                other->diagnostics.at("overlap_min"));
    EXPECT_LT(dq, 1e-4) << name;
    EXPECT_LT(dv, 1e-4 * v_scale) << name;
    EXPECT_LT(dfx, 1e-3 * f_scale) << name;
    EXPECT_LT(dfy, 1e-3 * f_scale) << name;
    EXPECT_NEAR(rig.diagnostics.at("overlap_min"), other->diagnostics.at("overlap_min"), 1e-5 * other->diagnostics.at("overlap_min")) << name;
    EXPECT_NEAR(rig.diagnostics.at("forced_fluid_mass"), other->diagnostics.at("forced_fluid_mass"),
                1e-5 * other->diagnostics.at("forced_fluid_mass")) << name;
    (void)dtz;
  }
}

// The 2-point hat (kernel = "hat2", the swim scenes' choice) on both device paths against lbm_cpu's
// host path: the same fish, flow, torques and bounds as above (the hat's support is 2 cells; the
// lane and tile code take it from delta::support_of).
TEST(Gpu, DeviceMarkersMatchHostPathWithHat2) {
  SKIP_WITHOUT_GPU();
  const int steps = 100;
  const FishRun rig = run_fish(Backend::Cuda, true, steps, {64, 40, 24}, "hat2"),
                per_marker = run_fish(Backend::Cuda, false, steps, {64, 40, 24}, "hat2"),
                host = run_fish(Backend::Cpu, true, steps, {64, 40, 24}, "hat2");
  EXPECT_TRUE(rig.rig_active);
  const double v_scale = std::max(0.05, host.v.cwiseAbs().maxCoeff()), f_scale = std::max(
      {1e-4, std::abs(host.diagnostics.at("force_x")), std::abs(host.diagnostics.at("force_y"))});
  for (const auto& [name, run] : {std::pair<const char*, const FishRun*>{"device markers", &rig}, {"per-marker", &per_marker}}) {
    const double dq = (run->q - host.q).cwiseAbs().maxCoeff(), dv = (run->v - host.v).cwiseAbs().maxCoeff();
    std::printf("hat2, %s path vs host path after %d steps: |dq| %.3g, |dv| %.3g (v scale %.3g), force x %.5g vs %.5g, y %.5g vs %.5g, "
                "slip %.4g vs %.4g m/s, overlap min %.4g vs %.4g\n",
                name, steps, dq, dv, v_scale, run->diagnostics.at("force_x"), host.diagnostics.at("force_x"), run->diagnostics.at("force_y"),
                host.diagnostics.at("force_y"), run->diagnostics.at("slip_rms"), host.diagnostics.at("slip_rms"),
                run->diagnostics.at("overlap_min"), host.diagnostics.at("overlap_min"));
    EXPECT_LT(dq, 1e-4) << name;
    EXPECT_LT(dv, 1e-4 * v_scale) << name;
    EXPECT_LT(std::abs(run->diagnostics.at("force_x") - host.diagnostics.at("force_x")), 1e-3 * f_scale) << name;
    EXPECT_LT(std::abs(run->diagnostics.at("force_y") - host.diagnostics.at("force_y")), 1e-3 * f_scale) << name;
    EXPECT_NEAR(run->diagnostics.at("overlap_min"), host.diagnostics.at("overlap_min"), 1e-5 * host.diagnostics.at("overlap_min")) << name;
  }
}

// The split step on the device (rheo::FluidSolver::step_outside; lbm_cuda step_impl.cuh): the
// cells outside a box, then a new force inside the box (what the coupler spreads meanwhile), then
// the box's cells, against plain steps with the same force: velocity and density fields (every
// cell's, from its stored populations, every step) bitwise equal, step after step, for boxes
// inside, at the faces, past the grid (clipped) and empty. Exact: the region pass is the same
// kernel as the outside pass, so every cell runs the same code on the same values either way (the
// host emulation, lbm_cuda's AaPattern.BoxSplit*, checks the partition; this checks the kernels).
// (Until session 7 a separate per-cell kernel ran the box's cells, each in its own form, where the
// step kernel's WarpVote warps of a 64-wide lattice all hold a rim cell and run the general form:
// nothing promised those bits equal on the GPU.) D3Q19's default storages: FP32 (WarpVoteInline)
// and FP16 (RowAligned).
TEST(Gpu, SplitStepIsBitwiseThePlainStep) {
  SKIP_WITHOUT_GPU();
  for (const char* precision : {"fp32", "fp16"}) {
    SCOPED_TRACE(precision);
    const std::vector<std::pair<std::string, Value>> cfg = {{"cells", std::vector<std::int64_t>{64, 40, 24}}, {"dx", 0.02}, {"dt", 0.004},
                                                            {"viscosity", 1e-4}, {"max_speed", 0.6}, {"precision", std::string(precision)}};
    auto plain = make_fluid(cfg, 1, Backend::Cuda), split = make_fluid(cfg, 1, Backend::Cuda);
    const Grid& grid = plain->grid();
    const std::size_t n = grid.cells();
    std::mt19937 rng(9u);
    std::uniform_real_distribution<float> d(-1e-4f, 1e-4f);
    std::vector<float> force(3 * n);
    for (float& v : force) v = d(rng);
    // The solver's stream is non-blocking: cudaMemcpy (legacy stream) does not wait for it, and an
    // upload from pageable memory may return before its DMA lands. So the whole device is
    // synchronised around every copy (session 7 run A: without it the fields were read while the
    // step kernels still ran, 3 million values "differed" by up to 6e-4).
    const auto upload = [&](FluidSolver& fl) {
      const FieldView fv = fl.force();
      ASSERT_EQ(cudaDeviceSynchronize(), cudaSuccess);
      ASSERT_EQ(cudaMemcpy(fv.data, force.data(), force.size() * sizeof(float), cudaMemcpyHostToDevice), cudaSuccess);
      ASSERT_EQ(cudaDeviceSynchronize(), cudaSuccess);
    };
    const auto download = [](FluidSolver& fl, std::vector<float>& u, std::vector<float>& rho) {
      const FieldView uv = fl.velocity(), rv = fl.density();
      u.resize(3 * uv.component_stride);
      rho.resize(rv.component_stride);
      fl.synchronize();
      ASSERT_EQ(cudaDeviceSynchronize(), cudaSuccess);
      ASSERT_EQ(cudaMemcpy(u.data(), uv.data, u.size() * sizeof(float), cudaMemcpyDeviceToHost), cudaSuccess);
      ASSERT_EQ(cudaMemcpy(rho.data(), rv.data, rho.size() * sizeof(float), cudaMemcpyDeviceToHost), cudaSuccess);
    };
    for (FluidSolver* fl : {plain.get(), split.get()}) {
      fl->set_flow(Flow{0.4, 0.2});
      fl->reset(1);
      upload(*fl);
      (void)fl->velocity();  // fields every step, as with a coupler
    }
    const CellBox boxes[] = {{{20, 12, 6}, {34, 22, 15}}, {{0, 0, 0}, {10, 8, 5}}, {{50, 30, 18}, {64, 40, 24}},
                             {{-5, -5, -5}, {100, 100, 100}}, {{10, 10, 10}, {10, 20, 20}}};
    std::vector<float> u_plain, rho_plain, u_split, rho_split;
    long differing = 0, box_cells = 0;
    int first_differing_step = -1;
    double max_difference = 0.0;
    for (int t = 0; t < 20; ++t) {
      const CellBox& box = boxes[t / 4];
      ASSERT_TRUE(split->step_outside(box)) << "lbm_cuda should split a step with the force field in use";
      split->synchronize();
      for (int z = std::max(box.lo[2], 0); z < std::min(box.hi[2], grid.nz); ++z)
        for (int y = std::max(box.lo[1], 0); y < std::min(box.hi[1], grid.ny); ++y)
          for (int x = std::max(box.lo[0], 0); x < std::min(box.hi[0], grid.nx); ++x) {
            for (int c = 0; c < 3; ++c) force[std::size_t(c) * n + grid.index(x, y, z)] = 2.0f * d(rng);
            ++box_cells;
          }
      upload(*split);
      upload(*plain);
      split->step();
      plain->step();
      ASSERT_EQ(split->steps_done(), plain->steps_done());
      download(*plain, u_plain, rho_plain);
      download(*split, u_split, rho_split);
      const long before = differing;
      const auto compare = [&](const std::vector<float>& a, const std::vector<float>& b) {
        for (std::size_t c = 0; c < a.size(); ++c)
          if (std::memcmp(&a[c], &b[c], sizeof(float)) != 0) {
            ++differing;
            max_difference = std::max(max_difference, double(std::abs(a[c] - b[c])));
          }
      };
      compare(u_plain, u_split);
      compare(rho_plain, rho_split);
      if (differing > before && first_differing_step < 0) first_differing_step = t;
    }
    std::printf("split step (%s) vs plain step, 20 steps, 5 boxes (%ld box cells in all): %ld field values differ in bits "
                "(first at step %d, largest difference %.3g lattice units)\n",
                precision, box_cells, differing, first_differing_step, max_difference);
    EXPECT_EQ(differing, 0);
    EXPECT_GT(box_cells, 0);
  }
}

// Cost per simulation step at the paper's resolution: fluid step alone, then markers + exchange +
// body step, for the markers-on-device path (default: block-tile spreading, Morton order, the host
// polls a mapped flag for the attached-fluid sums), its session-3 form (one atomic per stencil
// cell, body order, stream synchronisation), the steps between, and the per-marker path. A benchmark, not a timed test: it prints the percentage against the target
// of issue 5 (coupling + body <= 15% of the fluid step; docs/PERFORMANCE.md `## coupling`) and,
// per variant, a profile (CUDA events per kernel, host clocks per phase: RHEO_IBM_PROFILE);
// it asserts only that the fish took the markers-on-device path.
namespace {
struct CostVariant {
  const char* name = nullptr;
  bool device_markers = false;
  const char* spread = nullptr;  // RHEO_IBM_SPREAD (null: default)
  const char* sort = nullptr;    // RHEO_IBM_SORT
  const char* wait = nullptr;    // RHEO_IBM_WAIT
  const char* split = nullptr;   // RHEO_IBM_SPLIT
  const char* bounds = nullptr;  // RHEO_IBM_BOUNDS
  const char* grid = nullptr;    // RHEO_IBM_GRID
  const char* lanes = nullptr;   // RHEO_IBM_LANES (16: session 5's lane kernels)
  const char* share = nullptr;   // RHEO_IBM_SHARE (1: plane kernels with the shared box accumulators)
  const char* partition = nullptr;  // RHEO_GPU_PARTITION (N: the coupler on a green context of ~N SMs, the fluid on the rest)
  const char* scope = nullptr;      // RHEO_GPU_PARTITION_SCOPE (all: every fluid step on the fluid's SMs; default: the outside half)
};

struct CostScene {
  Scene s;
  fish::FishBody* body = nullptr;
};
std::unique_ptr<CostScene> cost_scene(bool device_markers) {
  auto c = std::make_unique<CostScene>();
  const int threads = omp_get_max_threads();
  c->s.fluid = make_fluid({{"cells", std::vector<std::int64_t>{200, 200, 50}}, {"dx", 0.02}, {"dt", 0.004}, {"viscosity", 1e-4}, {"max_speed", 0.6}},
                          threads, Backend::Cuda);
  // COST_MARKERS: the fish's marker count (default 10000, the paper's), to see what scales with it.
  std::map<std::string, Value> body;
  if (const char* m = std::getenv("COST_MARKERS")) body["markers"] = std::int64_t(std::atoll(m));
  auto fish = std::make_unique<fish::FishBody>(rheo::test::make_config(fish::fish_body_schema(), "body", body), Context{});
  c->body = fish.get();
  c->s.bodies.push_back(std::move(fish));
  c->s.coupler = make_coupler({}, threads);
  c->s.coupler->set_device_markers(device_markers);
  attach(c->s);
  c->s.fluid->set_flow(Flow{0, 0.2});
  c->s.fluid->reset(1);
  c->body->set_joint_torques(std::vector<double>{0.01, -0.01, 0.01, -0.01});
  for (int i = 0; i < 50; ++i) c->s.step();
  c->s.fluid->synchronize();
  return c;
}
}  // namespace

TEST(Gpu, CouplingCostAtPapersResolution) {
  SKIP_WITHOUT_GPU();
  // Session 3's and 4's other variants (per-marker path, atomics) and session 5's (register-bounded
  // kernels, 264 looping blocks, normal priority) are in PERFORMANCE.md; this compares session 5's
  // default (split step, 16-lane kernels) with session 6's plane kernels (4 lanes per marker,
  // stored stencils, the overlap in the attached-fluid reduction, marker-ordered shared tiles),
  // with and without the split, with the shared box accumulators (session 6's default) and with
  // session 4's per-cell tiles (session 7's default), without an SM partition and with the
  // partition of rheo/gpu_partition.hpp (automatic: session 10's default; N SMs; scope all).
  // Designated fields: the environment switches each variant sets (unset: the default).
  const CostVariant variants[] = {
      {.name = "plane kernels, no split (the coupling chain alone, on the fluid's stream)", .device_markers = true, .split = "0"},
      {.name = "session 5's lane kernels (16 lanes per marker), split step (session 5's default)", .device_markers = true, .lanes = "16",
       .partition = "0"},
      {.name = "plane kernels, split step, shared box accumulators (RHEO_IBM_SHARE=1, session 6's default)", .device_markers = true,
       .share = "1", .partition = "0"},
      {.name = "plane kernels, split step, per-cell tiles, no partition (session 7's default)", .device_markers = true,
       .partition = "0"},
      {.name = "default (session 10): per-cell tiles, the automatic SM partition (RHEO_GPU_PARTITION unset)", .device_markers = true},
      // Experiment (rheo/gpu_partition.hpp): the SMs split between the coupler's stream and the fluid's,
      // the fluid's SMs for the outside half only (default scope) or for every step (scope all).
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=24 (coupler on 24 SMs, outside half on the rest)", .device_markers = true,
       .partition = "24"},
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=32 (coupler on 32 SMs, outside half on the rest)", .device_markers = true,
       .partition = "32"},
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=40 (coupler on 40 SMs, outside half on the rest)", .device_markers = true,
       .partition = "40"},
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=48 (coupler on 48 SMs, outside half on the rest)", .device_markers = true,
       .partition = "48"},
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=32, scope all (every fluid step on the rest)", .device_markers = true,
       .partition = "32", .scope = "all"},
      {.name = "plane kernels, split step, RHEO_GPU_PARTITION=40, scope all (every fluid step on the rest)", .device_markers = true,
       .partition = "40", .scope = "all"}};
  // COST_VARIANTS (a comma-separated list of indices into the table above): only those.
  std::vector<bool> chosen(std::size(variants), true);
  if (const char* only = std::getenv("COST_VARIANTS")) {
    chosen.assign(std::size(variants), false);
    for (const char* p = only; *p;) {
      char* end = nullptr;
      const long k = std::strtol(p, &end, 10);
      ASSERT_NE(end, p) << "COST_VARIANTS=" << only << ": expected indices separated by commas";
      ASSERT_TRUE(k >= 0 && k < long(std::size(variants))) << "COST_VARIANTS: no variant " << k;
      chosen[std::size_t(k)] = true;
      p = *end == ',' ? end + 1 : end;
    }
  }
  using clock = std::chrono::steady_clock;
  // With RHEO_GPU_PARTITION_SCOPE=all the fluid runs every step on fewer SMs, so its own "fluid step
  // alone" is slower: the issue's ratio is against the fluid step on the whole GPU (the other
  // variants' fluid step alone: the default scope partitions only the coupled outside half).
  double whole_gpu_fluid = 0;
  for (std::size_t k = 0; k < std::size(variants); ++k) {
    if (!chosen[k]) continue;
    const CostVariant& var = variants[k];
    const ScopedEnv spread("RHEO_IBM_SPREAD", var.spread), order("RHEO_IBM_SORT", var.sort), wait("RHEO_IBM_WAIT", var.wait),
        split("RHEO_IBM_SPLIT", var.split), bounds("RHEO_IBM_BOUNDS", var.bounds), grid("RHEO_IBM_GRID", var.grid),
        lanes("RHEO_IBM_LANES", var.lanes), share("RHEO_IBM_SHARE", var.share), partition("RHEO_GPU_PARTITION", var.partition),
        scope("RHEO_GPU_PARTITION_SCOPE", var.scope);
    const bool splits = var.split == nullptr || std::string(var.split) != "0";
    {
      auto c = cost_scene(var.device_markers);
      Scene& s = c->s;
      fish::FishBody* body = c->body;
      const int n = var.device_markers ? 500 : 200;
      double fluid_s = 0, markers_s = 0, exchange_s = 0, body_s = 0, solve_ms = 0, box_cells = 0;
      for (int i = 0; i < n; ++i) {
        auto t0 = clock::now();
        body->update_markers();
        auto t1 = clock::now();
        s.coupler->exchange();
        s.fluid->synchronize();
        // The wrenches and diagnostics complete (the device path reads them on demand): counted.
        const auto d = s.coupler->diagnostics();
        auto t2 = clock::now();
        s.fluid->step();
        s.fluid->synchronize();
        auto t3 = clock::now();
        body->step(0.004);
        auto t4 = clock::now();
        markers_s += std::chrono::duration<double>(t1 - t0).count();
        exchange_s += std::chrono::duration<double>(t2 - t1).count();
        fluid_s += std::chrono::duration<double>(t3 - t2).count();
        body_s += std::chrono::duration<double>(t4 - t3).count();
        if (d.count("coupled_solve_ms")) solve_ms += d.at("coupled_solve_ms");
        if (d.count("split_box_cells")) box_cells += d.at("split_box_cells");
      }
      // With the split, the exchange holds the fluid's outside half (it waits for the whole
      // stream) and the fluid step only the box's cells: the unsynchronised line below is the cost.
      if (splits) {
        std::printf("split step: box of %.0f cells on average (%.2f%% of the grid)%s\n", box_cells / n,
                    100 * box_cells / n / double(s.fluid->grid().cells()),
                    "; synchronised parts: the exchange includes the outside half of the fluid step");
        EXPECT_GT(box_cells, 0.0) << "the split step did not run";
      }
      const double ratio = (markers_s + exchange_s + body_s) / fluid_s;
      std::printf("per step at 200x200x50, 10000 markers, %s: fluid %.4f ms, markers %.4f ms, exchange %.4f ms (of it the body's coupled "
                  "solve %.4f ms), body %.4f ms; (coupling + body) / fluid = %.1f%%\n",
                  var.name, 1e3 * fluid_s / n, 1e3 * markers_s / n, 1e3 * exchange_s / n, solve_ms / n, 1e3 * body_s / n, 100 * ratio);
      // The same steps as the runner takes them (no synchronisation between the parts, no
      // diagnostics: host/src/runner/environment.cpp): the time a whole coupled step adds to the
      // fluid step alone, both averaged over n steps.
      auto t0 = clock::now();
      for (int i = 0; i < n; ++i) s.step();
      s.fluid->synchronize();
      auto t1 = clock::now();
      for (int i = 0; i < n; ++i) s.fluid->step();
      s.fluid->synchronize();
      auto t2 = clock::now();
      const double full = std::chrono::duration<double>(t1 - t0).count() / n, alone = std::chrono::duration<double>(t2 - t1).count() / n;
      std::printf("per step, unsynchronised, %s: coupled step %.4f ms, fluid step alone %.4f ms: coupling + body add %.1f%%\n", var.name,
                  1e3 * full, 1e3 * alone, 100 * (full - alone) / alone);
      // The fluid step alone runs on the whole GPU unless the partition's scope is every step.
      if (!var.scope) whole_gpu_fluid = whole_gpu_fluid > 0 ? std::min(whole_gpu_fluid, alone) : alone;
      if (var.scope && whole_gpu_fluid > 0)
        std::printf("per step, unsynchronised, %s: coupled step %.4f ms against the fluid step alone on the whole GPU %.4f ms: "
                    "coupling + body + partition add %.1f%% (the issue's measure)\n",
                    var.name, 1e3 * full, 1e3 * whole_gpu_fluid, 100 * (full - whole_gpu_fluid) / whole_gpu_fluid);
      if (var.device_markers) {
        EXPECT_TRUE(s.coupler->device_markers_active()) << var.name;
        std::printf("%s: (coupling + body) / fluid = %.1f%% synchronised, %.1f%% unsynchronised; target (issue 5) <= 15%%\n", var.name,
                    100 * ratio, 100 * (full - alone) / alone);
      }
    }
    if (!var.device_markers) continue;
    // Profile of the same variant (a fresh coupler: the switch is read when its device part is
    // made): mean per step of each profile.* diagnostic, runner-like steps plus the on-demand sums.
    const ScopedEnv profile("RHEO_IBM_PROFILE", "1");
    auto c = cost_scene(true);
    std::map<std::string, double> sum;
    const int n = 300;
    for (int i = 0; i < n; ++i) {
      c->s.step();
      for (const auto& [key, value] : c->s.coupler->diagnostics())
        if (key.rfind("profile.", 0) == 0) sum[key] += value;
    }
    c->s.fluid->synchronize();
    std::string line;
    for (const auto& [key, value] : sum) {
      char buf[96];
      std::snprintf(buf, sizeof buf, " %s %.1f", key.c_str() + 8, value / n);
      line += buf;
    }
    std::printf("profile (us per step, mean of %d), %s:%s\n", n, var.name, line.c_str());
  }
}

// Hand experiment on the GPU host (run with --gtest_also_run_disabled_tests): the gait-driven fish
// on the paper's grid for each "frequency,kp,kd,joint_damping" tuple of SWIM_SWEEP (';'-separated).
TEST(GpuExperiment, DISABLED_SwimSweep) {
  SKIP_WITHOUT_GPU();
  const char* sweep = std::getenv("SWIM_SWEEP");
  if (!sweep) GTEST_SKIP() << "set SWIM_SWEEP";
  const double seconds = std::getenv("SWIM_T") ? std::atof(std::getenv("SWIM_T")) : 5.0;
  std::string list = sweep;
  std::size_t at = 0;
  while (at < list.size()) {
    const std::size_t end = std::min(list.find(';', at), list.size());
    double f = 2, kp = 0.3, kd = 0, damp = 0.005;
    std::sscanf(list.substr(at, end - at).c_str(), "%lf,%lf,%lf,%lf", &f, &kp, &kd, &damp);
    at = end + 1;
    try {
      const SwimResult r = swim(f, {200, 200, 50}, 10000, seconds, false, Backend::Cuda, omp_get_max_threads(), kp, damp, {}, 1.0, kd);
      std::printf("sweep f %.1f kp %.2f kd %.3f damp %.3f: %.3f BL/s, tail %.3f m, heading pp %.3f rad, St %.3f\n", f, kp, kd, damp,
                  r.speed_bl, r.tail_pp, r.heading_pp, r.strouhal);
    } catch (const std::exception& e) {
      std::printf("sweep f %.1f kp %.2f kd %.3f damp %.3f: failed: %s\n", f, kp, kd, damp, e.what());
    }
  }
}

// Hand experiment on the GPU host (run with --gtest_also_run_disabled_tests): a list of variants
// of the paper-grid swimmer on lbm_cuda, env SWIM_VARIANTS = "label:KEY=value,KEY=value;label2:..."
// with the keys of Long.SwimExperiment (swim_keys(), swim_support.hpp) without the SWIM_ prefix.
// Each variant starts from papers_grid_swim_case (200 x 200 x 50, 10000 markers, hat2, 12 s, last
// 2 s) on Backend::Cuda; env SWIM_<KEY> set outside the list apply to every variant first (e.g.
// SWIM_T). One line per variant; a failing variant prints its error and the next one runs.
TEST(GpuExperiment, DISABLED_SwimVariants) {
  SKIP_WITHOUT_GPU();
  const char* text = std::getenv("SWIM_VARIANTS");
  if (!text) GTEST_SKIP() << "set SWIM_VARIANTS";
  std::vector<SwimVariant> variants;
  try {
    variants = parse_swim_variants(text);
  } catch (const std::exception& e) {
    FAIL() << e.what();
  }
  std::printf("variants: %zu\n", variants.size());
  const auto all_start = std::chrono::steady_clock::now();
  for (const SwimVariant& v : variants) {
    const auto start = std::chrono::steady_clock::now();
    try {
      SwimCase c = papers_grid_swim_case(2.0);
      c.backend = Backend::Cuda;
      c.threads = omp_get_max_threads();
      c.verbose = false;
      apply_swim_keys(c, swim_env);
      apply_swim_keys(c, [&](const std::string& key) -> std::optional<std::string> {
        const auto it = v.keys.find(key);
        if (it == v.keys.end()) return std::nullopt;
        return it->second;
      });
      const SwimResult r = swim_case(c);
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::string joints;
      for (std::size_t j = 0; j < r.joint_pp.size(); ++j) {
        char b[48];
        std::snprintf(b, sizeof b, "%s%.3f/%.3f", j ? " " : "", r.joint_pp[j], r.joint_target_pp[j]);
        joints += b;
      }
      std::printf("variant %-16s f %.1f: %7.3f BL/s (before %7.3f), tail %.4f m, St %6.2f, yaw pp %.3f rad, joints %s, "
                  "force_x %.4f N, %s, %.1f s\n",
                  v.label.c_str(), c.frequency, r.speed_bl, r.speed_previous_bl, r.tail_pp, r.strouhal, r.heading_pp,
                  joints.c_str(), r.force_x, r.finite ? "finite" : "NOT FINITE", wall);
    } catch (const std::exception& e) {
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::printf("variant %-16s failed after %.1f s: %s\n", v.label.c_str(), wall, e.what());
    }
    std::fflush(stdout);
  }
  std::printf("variants done: %.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - all_start).count());
}

// Hand experiment on the GPU host (run with --gtest_also_run_disabled_tests): the towed-body
// instrument (towed_study, swim_support.hpp; Borazjani & Sotiropoulos 2008's St*) on lbm_cuda.
// Env TOWED_RUNS = "dx:nu:U[:f1/f2/...[:KEY=value/KEY=value...]];..." (default "0.02:1e-4:0.094"):
// per run its frequencies (Hz; 0 = the straight rigid body; default TOWED_F, else 1/2/3) and
// experiment keys (swim_keys(), e.g. INSET=0.01/INSETFLOOR=0.01); TOWED_TANK (x,y,z m; 4,1,0.6),
// TOWED_T (s; 10), and any SWIM_<KEY> (applied to every case before the run's own keys).
TEST(GpuExperiment, DISABLED_TowedNetForce) {
  SKIP_WITHOUT_GPU();
  const auto default_f = env_list("TOWED_F", {1.0, 2.0, 3.0});
  const auto tank = env_list("TOWED_TANK", {4.0, 1.0, 0.6});
  ASSERT_EQ(tank.size(), 3u);
  const double seconds = env_list("TOWED_T", {10.0})[0];
  const char* runs_env = std::getenv("TOWED_RUNS");
  std::stringstream runs(runs_env ? runs_env : "0.02:1e-4:0.094");
  std::string run;
  const auto all_start = std::chrono::steady_clock::now();
  while (std::getline(runs, run, ';')) {
    std::vector<std::string> part;
    std::stringstream pieces(run);
    std::string piece;
    while (std::getline(pieces, piece, ':')) part.push_back(piece);
    try {
      if (part.size() < 3 || part.size() > 5) throw std::invalid_argument("not dx:nu:U[:f1/f2[:KEY=value/...]]");
      const double dx = std::stod(part[0]), nu = std::stod(part[1]), u = std::stod(part[2]);
      std::vector<double> f = default_f;
      if (part.size() >= 4) {
        f.clear();
        std::stringstream fs(part[3]);
        while (std::getline(fs, piece, '/')) f.push_back(std::stod(piece));
      }
      std::map<std::string, std::string> keys;
      if (part.size() == 5) {
        std::stringstream ks(part[4]);
        while (std::getline(ks, piece, '/')) {
          const std::size_t eq = piece.find('=');
          if (eq == std::string::npos) throw std::invalid_argument("'" + piece + "' is not KEY=value");
          keys[piece.substr(0, eq)] = piece.substr(eq + 1);
        }
      }
      const std::string label = "gpu" + (part.size() == 5 ? " [" + part[4] + "]" : std::string());
      towed_study(f, dx, nu, u, {tank[0], tank[1], tank[2]}, seconds, Backend::Cuda, omp_get_max_threads(), label.c_str(),
                  [&](const std::string& key) -> std::optional<std::string> {
                    const auto it = keys.find(key);
                    if (it != keys.end()) return it->second;
                    return swim_env(key);
                  });
    } catch (const std::exception& e) {
      std::printf("towed run %s failed: %s\n", run.c_str(), e.what());
    }
  }
  std::printf("towed runs done: %.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - all_start).count());
}

// The towed-body instrument as a validation (towed_study, swim_support.hpp): Borazjani &
// Sotiropoulos (J. Exp. Biol. 211:1541, 2008) tow a mackerel with prescribed carangiform kinematics
// (the envelope of REFERENCES.md §5, tail peak-to-peak 0.2 L) at fixed Re and vary St: the mean net
// force vanishes at St*, which "is a decreasing function of Re and approaches the range of St at
// which most carangiform swimmers swim in nature (St ~ 0.25) only as Re approaches infinity"
// (their abstract). Here: the built-in fish, its whole midline prescribed (head included), towed at
// U = 0.094 m/s in the resolution study's 4 x 1 x 0.6 m tank, 10 s, the mean force over the last
// 4 s of whole periods (0.5 cm: 8 s and 3 s), at Re = U L / nu = 300 (nu 1e-4, FishGym's viscosity) and 4000 (nu 7.52e-6)
// on dx 2 / 1 / 0.5 cm (the step scaled with dx). The frequencies bracket the crossings measured
// on the CPU at 2 cm (Re 300: f* ~5 Hz, St* ~3.2) and expected from the free-swimming resolution
// study (St 1.1-1.9 at 1 and 0.5 cm), and start at St = 1 (f = U / A = 1.6 Hz with A = 0.0595 m)
// on the fine grids so that the sign there answers St* < 1 directly. ~1.5 min on an H100.
// Asserted: a drag -> thrust crossing inside the sampled range for every grid and Re; St* (Re 300)
// falls at each halving of dx (the grid's excess drag and lost thrust, README session 3); St*
// (Re 4000) < St* (Re 300) on each grid (Borazjani & Sotiropoulos: St* falls with Re); St* above
// their inviscid limit ~0.25 at Re 300. Printed, not asserted: St* against 1 (the acceptance band's
// top) at 0.5 cm.
TEST(Gpu, TowedCriticalStrouhalFallsWithResolutionAndReynolds) {
  SKIP_WITHOUT_GPU();
  struct Run {
    double dx, viscosity;
    std::vector<double> frequencies;
    double seconds, window;
  };
  const double speed = 0.094;
  const double nu300 = 1e-4, nu4000 = speed * 0.32 / 4000;
  // 0.5 cm: 8 s runs averaged over their last 3 s (the start-up is over by ~2-3 s, a physical time;
  // ~11 s per point on an H100 against 14 s for 10 s runs).
  const Run runs[] = {
      {0.02, nu300, {0.0, 4.0, 5.0, 6.0}, 10.0, 4.0},  {0.01, nu300, {0.0, 1.6, 2.4, 3.2, 4.0, 5.0}, 10.0, 4.0},
      {0.005, nu300, {1.6, 2.4, 3.2}, 8.0, 3.0},        {0.02, nu4000, {3.2, 4.0, 5.0, 6.0}, 10.0, 4.0},
      {0.01, nu4000, {1.6, 2.4, 3.2, 4.0}, 10.0, 4.0}, {0.005, nu4000, {1.6, 2.4, 3.2}, 8.0, 3.0},
  };
  std::map<std::pair<double, double>, TowedStudy> study;
  const auto start = std::chrono::steady_clock::now();
  for (const Run& r : runs) {
    const TowedStudy one = towed_study(r.frequencies, r.dx, r.viscosity, speed, {4.0, 1.0, 0.6}, r.seconds, Backend::Cuda,
                                       omp_get_max_threads(), "gpu", {}, r.window);
    for (const TowedPoint& p : one.points) ASSERT_TRUE(p.finite) << "dx " << r.dx << " f " << p.frequency;
    study[std::make_pair(r.dx, r.viscosity)] = one;
  }
  const auto st = [&](double dx, double nu) { return study.at({dx, nu}).st_star; };
  std::printf("towed St*: Re 300: dx 2 / 1 / 0.5 cm %.3f / %.3f / %.3f; Re 4000: %.3f / %.3f / %.3f (%.1f s)\n", st(0.02, nu300),
              st(0.01, nu300), st(0.005, nu300), st(0.02, nu4000), st(0.01, nu4000), st(0.005, nu4000),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  for (const auto& [key, s] : study) EXPECT_TRUE(std::isfinite(s.st_star)) << "no drag -> thrust crossing at dx " << key.first << ", nu " << key.second;
  EXPECT_LT(st(0.01, nu300), st(0.02, nu300));
  EXPECT_LT(st(0.005, nu300), st(0.01, nu300));
  for (double dx : {0.02, 0.01, 0.005}) EXPECT_LT(st(dx, nu4000), st(dx, nu300)) << "dx " << dx;
  EXPECT_GT(st(0.005, nu300), 0.25);
}

// The per-joint PD (papers_grid_per_joint_pd_case: gains from each joint's inertia, README
// session 5) on the paper's grid, 12 s, last 2 s. Run A (H100, 168a8ac) measured 0.116 / 0.257
// BL/s at 2 / 3 Hz (the 2 s before: 0.117 / 0.249), joints 0-2 within 12% of their commanded
// stroke; kp 1 for all joints gave 0.176 / 0.162 with joint 2 at 0.27 of its stroke at 3 Hz.
// Asserted: the joints track (0.8-1.25 of the commanded peak-to-peak for joints 0-2; joint 3 sits
// near its 1.04 rad stop in every variant, so it is reported only), 3 Hz faster than 2 Hz (the
// acceptance's order), 3 Hz inside 0.2-2 BL/s (measured 0.257: the bound has 22% margin), steady
// (the two windows within 10%). Not asserted, not met on this grid: 2 Hz in the band, St 0.2-1.
TEST(Gpu, SwimmingPapersGridPerJointPd) {
  SKIP_WITHOUT_GPU();
  SwimResult r[2];
  for (int k = 0; k < 2; ++k) {
    SwimCase c = papers_grid_per_joint_pd_case(k == 0 ? 2.0 : 3.0);
    c.backend = Backend::Cuda;
    c.threads = omp_get_max_threads();
    r[k] = swim_case(c);
  }
  expect_per_joint_pd_tracks_and_orders(r, "on lbm_cuda");
}

// The resolution study as a test (README session 5): the kp-1 fish at 2 Hz and water's viscosity
// in a 4 x 1 x 0.6 m tank at dx 2, 1 and 0.5 cm (resolution_swim_case), 12 s, last 2 s. Run B
// (H200) measured at 1 / 0.5 cm: 0.352 / 0.411 BL/s, St 1.36 / 1.10 (the paper grid at 2 cm: 0.221,
// St 2.48). Asserted: St falls and the speed rises at each halving of dx (the differences were
// 1.1 and 0.26 in St, far above the run-to-run rounding of a few 1e-3); St at 0.5 cm below 0.6x its
// 2 cm value (measured 0.44x); the 0.5 cm speed inside 0.2-2 BL/s. Not asserted: St <= 1 (1.10).
TEST(Gpu, SwimmingConvergesWithResolution) {
  SKIP_WITHOUT_GPU();
  const double dxs[3] = {0.02, 0.01, 0.005};
  SwimResult r[3];
  for (int k = 0; k < 3; ++k) {
    SwimCase c = resolution_swim_case(2.0, dxs[k]);
    c.backend = Backend::Cuda;
    c.threads = omp_get_max_threads();
    r[k] = swim_case(c);
    std::printf("resolution study, 2 Hz, water, dx %.3f m: %.3f BL/s (before %.3f), tail %.4f m, St %.2f, yaw pp %.3f rad\n", dxs[k],
                r[k].speed_bl, r[k].speed_previous_bl, r[k].tail_pp, r[k].strouhal, r[k].heading_pp);
    ASSERT_TRUE(r[k].finite);
  }
  for (int k = 1; k < 3; ++k) {
    EXPECT_LT(r[k].strouhal, r[k - 1].strouhal) << "dx " << dxs[k];
    EXPECT_GT(r[k].speed_bl, r[k - 1].speed_bl) << "dx " << dxs[k];
  }
  EXPECT_LT(r[2].strouhal, 0.6 * r[0].strouhal);
  EXPECT_GT(r[2].speed_bl, 0.2);
  EXPECT_LT(r[2].speed_bl, 2.0);
}
