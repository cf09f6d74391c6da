// Unit tests of the lbm_cpu solver: configuration refusals, units report, boundaries and flow
// changes, determinism, watchdog, VTK output, benchmark numbers.
#include "lbm_cpu.hpp"

#include <rheo/errors.hpp>
#include <rheo_lbm/params.hpp>
#include <rheo_lbm/vti.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

using namespace rheo::lbm;
using rheo::Value;

namespace {

struct CaptureLog : rheo::Logger {
  std::vector<std::string> lines;
  void info(const std::string& m) override { lines.push_back(m); }
  void warn(const std::string& m) override { lines.push_back("warn: " + m); }
};

std::unique_ptr<LbmCpu> make(const std::vector<std::pair<std::string, Value>>& o, int threads = 1,
                             rheo::Logger* log = nullptr) {
  rheo::Context ctx;
  ctx.threads = threads;
  ctx.log = log;
  return LbmCpu::create(make_lbm_config(o), ctx);
}

Value cells(int x, int y, int z) { return std::vector<std::int64_t>{x, y, z}; }

// The ConfigError of `o`, naming `key`, with `text` in its message.
void expect_refused(const std::vector<std::pair<std::string, Value>>& o, const std::string& key,
                    const std::string& text) {
  try {
    make(o);
    ADD_FAILURE() << "accepted; expected refusal of " << key;
  } catch (const rheo::ConfigError& e) {
    EXPECT_EQ(e.key(), "fluid." + key) << e.what();
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(LbmCpu, RefusesSettingsThatCannotBeStable) {
  expect_refused({{"cells", cells(8, 8, 8)}, {"les", std::string("none")}}, "les", "smagorinsky");
  expect_refused({{"cells", cells(8, 8, 8)}, {"max_speed", 2.0}}, "max_speed", "above 0.3");
  expect_refused({{"cells", cells(8, 8, 8)}, {"boundary_x_min", std::string("periodic")}}, "boundary_x_max",
                 "both faces");
  expect_refused({{"cells", cells(8, 8, 8)}, {"precision", std::string("fp16")}}, "precision", "lbm_cuda");
  expect_refused({{"cells", std::vector<std::int64_t>{8, 8}}}, "cells", "3 numbers");
  expect_refused({{"cells", cells(8, 8, 8)}, {"watchdog_speed", 0.05}}, "watchdog_speed", "must exceed");
}

TEST(LbmCpu, ReportsUnitsAtConstruction) {
  CaptureLog log;
  auto f = make({{"cells", cells(8, 8, 8)}, {"max_speed", 0.59}}, 1, &log);
  ASSERT_FALSE(log.lines.empty());
  const std::string& s = log.lines.front();
  // Paper units: tau = 0.5 + 3 * 1e-6 * 0.004 / 0.02^2 = 0.50003; 0.59 m/s -> 0.118 lattice,
  // Mach 0.118 * sqrt(3) = 0.204; Re = 0.59 * (8 * 0.02) / 1e-6 = 94400.
  EXPECT_NE(s.find("tau=0.50003"), std::string::npos) << s;
  EXPECT_NE(s.find("u_lattice 0.118"), std::string::npos) << s;
  EXPECT_NE(s.find("Mach 0.204"), std::string::npos) << s;
  EXPECT_NE(s.find("Re=9.44e+04"), std::string::npos) << s;
  EXPECT_EQ(f->summary().substr(0, 7), "lbm_cpu");
}

TEST(LbmCpu, GridFromCellsAndCentre) {
  auto f = make({{"cells", cells(200, 10, 50)}, {"domain_center", std::vector<double>{1.0, 0.0, 0.5}}});
  const auto& g = f->grid();
  EXPECT_EQ(g.nx, 200);
  EXPECT_DOUBLE_EQ(g.dx, 0.02);
  // Box x from 1 - 2 = -1 m; centre of cell 0 half a cell inside.
  EXPECT_NEAR(g.origin[0], -1.0 + 0.01, 1e-12);
  EXPECT_NEAR(g.origin[2], 0.0 + 0.01, 1e-12);
}

TEST(LbmCpu, ObliqueFlowHasTwoInletFaces) {
  LbmParams p;
  const double pi = 3.14159265358979323846;
  auto b = resolve_boundary(p, rheo::Flow{0.25 * pi, 0.3});
  EXPECT_EQ(b.face[0], FaceKind::Inlet);
  EXPECT_EQ(b.face[2], FaceKind::Inlet);
  EXPECT_EQ(b.face[1], FaceKind::Outflow);
  EXPECT_EQ(b.face[3], FaceKind::Outflow);
  EXPECT_EQ(b.face[4], FaceKind::Outflow);
  b = resolve_boundary(p, rheo::Flow{pi, 0.3});  // toward -x: enters through x_max
  EXPECT_EQ(b.face[1], FaceKind::Inlet);
  EXPECT_EQ(b.face[0], FaceKind::Outflow);
  EXPECT_EQ(b.face[2], FaceKind::Outflow);  // sin(pi) ~ 1e-16: no inflow through y
}

TEST(LbmCpu, SetFlowKeepsBuffersAndResetStartsUniform) {
  auto f = make({{"cells", cells(16, 12, 8)}});
  const float* v0 = f->velocity().data;
  const float* f0 = f->force().data;
  f->set_flow(rheo::Flow{0.5 * 3.14159265358979323846, 0.2});
  f->reset(3);
  EXPECT_EQ(f->velocity().data, v0);
  EXPECT_EQ(f->force().data, f0);
  EXPECT_EQ(f->steps_done(), 0);
  const auto v = f->velocity();
  const double u = 0.2 * 0.004 / 0.02;
  for (std::size_t k = 0; k < f->grid().cells(); ++k) {
    ASSERT_NEAR(v.data[k], 0.0, 1e-7);
    ASSERT_NEAR(v.data[v.component_stride + k], u, 1e-7);
  }
  EXPECT_THROW(f->set_flow(rheo::Flow{0, 2.0}), rheo::Error);  // 0.4 lattice: above 0.3
}

TEST(LbmCpu, InletChangesAtOnceInteriorAtReset) {
  auto f = make({{"cells", cells(16, 8, 8)}});
  f->set_flow(rheo::Flow{0.0, 0.0});
  f->reset(1);
  f->set_flow(rheo::Flow{0.0, 0.3});  // no reset: only the x_min inlet sees it
  for (int s = 0; s < 3; ++s) f->step();
  const auto v = f->velocity();
  const auto& g = f->grid();
  EXPECT_GT(v.data[g.index(0, 4, 4)], 1e-3);        // next to the inlet: pushed
  EXPECT_NEAR(v.data[g.index(12, 4, 4)], 0.0, 1e-9); // three steps of streaming cannot reach x = 12
}

TEST(LbmCpu, IdenticalResultsForAGivenThreadCountAndAcrossCounts) {
  auto run = [](int threads) {
    auto f = make({{"cells", cells(24, 20, 10)}}, threads);
    f->set_flow(rheo::Flow{0.3, 0.4});
    f->reset(7);
    auto F = f->force();
    for (int z = 3; z < 7; ++z)
      for (int y = 6; y < 14; ++y)
        for (int x = 5; x < 12; ++x) F.data[F.component_stride + f->grid().index(x, y, z)] = 2e-3f;
    for (int s = 0; s < 60; ++s) f->step();
    const auto v = f->velocity();
    return std::vector<float>(v.data, v.data + 3 * f->grid().cells());
  };
  const auto a = run(2), b = run(2), c = run(1);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(a.data(), c.data(), a.size() * sizeof(float)), 0);
  // And the force did something (the test would be empty otherwise).
  double dev = 0;
  for (float x : a) dev = std::max(dev, double(std::abs(x)));
  EXPECT_GT(dev, 0.1 * 0.004 / 0.02);
}

TEST(LbmCpu, WatchdogNamesStepCellAndValue) {
  auto f = make({{"cells", cells(8, 8, 8)}});
  const std::size_t n = f->grid().cells();
  std::vector<float> u(3 * n, 0.0f);
  u[f->grid().index(3, 4, 5)] = 0.45f;  // above watchdog_speed 0.4
  ASSERT_TRUE(f->set_equilibrium(nullptr, u.data()));
  try {
    f->check_health();
    FAIL() << "no DivergenceError";
  } catch (const rheo::DivergenceError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("step 0"), std::string::npos) << m;
    EXPECT_NE(m.find("(3, 4, 5)"), std::string::npos) << m;
    EXPECT_NE(m.find("0.45"), std::string::npos) << m;
  }
  u[f->grid().index(3, 4, 5)] = std::nanf("");
  ASSERT_TRUE(f->set_equilibrium(nullptr, u.data()));
  EXPECT_THROW(f->check_health(), rheo::DivergenceError);
  u[f->grid().index(3, 4, 5)] = 0.0f;
  ASSERT_TRUE(f->set_equilibrium(nullptr, u.data()));
  EXPECT_NO_THROW(f->check_health());
}

TEST(LbmCpu, RunawayForceIsCaughtWithinAControlStep) {
  auto f = make({{"cells", cells(12, 12, 12)}});
  auto F = f->force();
  for (std::size_t k = 0; k < f->grid().cells(); ++k) F.data[k] = 0.05f;  // gains 0.05 per step
  bool caught = false;
  for (int s = 1; s <= 50 && !caught; ++s) {
    f->step();
    try {
      f->check_health();
    } catch (const rheo::DivergenceError&) {
      caught = true;
      EXPECT_LE(s, 10);  // |u| = 0.05 s passes 0.4 at step 8
    }
  }
  EXPECT_TRUE(caught);
}

TEST(LbmCpu, VtiRoundTripHasSiValuesAndVorticity) {
  auto f = make({{"cells", cells(10, 8, 6)}});
  const auto& g = f->grid();
  const std::size_t n = g.cells();
  // Linear shear u_x = a y (lattice) and density 1 + 0.001 x: central and one-sided differences
  // are exact for it, so |vorticity| = a / dt everywhere.
  const float a = 0.002f;
  std::vector<float> u(3 * n, 0.0f), rho(n);
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        u[g.index(x, y, z)] = a * float(y);
        rho[g.index(x, y, z)] = 1.0f + 0.001f * float(x);
      }
  ASSERT_TRUE(f->set_equilibrium(rho.data(), u.data()));
  const auto file = std::filesystem::temp_directory_path() / "rheo_lbm_cpu_test.vti";
  f->write_fields(file);
  const VtiImage im = read_vti(file);
  std::filesystem::remove(file);
  EXPECT_EQ(im.n[0], 10);
  EXPECT_EQ(im.n[2], 6);
  EXPECT_NEAR(im.spacing[1], 0.02, 1e-12);
  EXPECT_NEAR(im.origin[0], g.origin[0], 1e-12);
  const auto* vel = im.find("velocity");
  const auto* den = im.find("density");
  const auto* vor = im.find("vorticity_magnitude");
  ASSERT_TRUE(vel && den && vor);
  ASSERT_EQ(vel->components, 3);
  const std::size_t k = g.index(4, 5, 3);
  // float32 storage: relative 1e-6.
  EXPECT_NEAR(vel->data[3 * k], a * 5 * (0.02 / 0.004), 1e-6);
  EXPECT_NEAR(vel->data[3 * k + 1], 0.0, 1e-6);
  EXPECT_NEAR(den->data[k], 1000.0 * (1.0 + 0.004), 1e-3);
  for (std::size_t c = 0; c < n; ++c) ASSERT_NEAR(vor->data[c], a / 0.004, 1e-3 * a / 0.004) << c;
}

TEST(LbmCpu, BenchInfoCountsBytesAndMeasuresCopy) {
  auto f = make({{"cells", cells(32, 32, 32)}}, 2);
  auto b = f->bench_info();
  EXPECT_DOUBLE_EQ(b.bytes_per_cell, 19 * 8 + 12);
  EXPECT_GT(b.copy_gbps, 0.1);
  f->force();
  EXPECT_DOUBLE_EQ(f->bench_info().bytes_per_cell, 19 * 8 + 24);
  f->clear_force();
  auto g = make({{"cells", cells(16, 16, 16)}, {"velocity_set", std::string("D3Q27")}}, 2);
  EXPECT_DOUBLE_EQ(g->bench_info().bytes_per_cell, 27 * 8 + 12);
}
