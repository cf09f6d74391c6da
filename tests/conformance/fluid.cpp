// Fluid solvers: grid and views consistent, reset(seed) twice gives the identical velocity field
// after N forced steps, the state stays finite and healthy, fields can be written.
#include "conformance.hpp"

#include <cmath>
#include <fstream>
#include <iterator>

namespace rheo::conformance {
namespace {

constexpr int kSteps = 10;

class FluidConformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    const PluginInfo& p = plugin(GetParam());
    std::string why;
    const auto config = default_config(p, small_fluid_overrides(p), why);
    if (!config) GTEST_SKIP() << why;
    fluid_ = p.make<FluidSolver>(*config, test_context());
    ASSERT_NE(fluid_, nullptr);
  }

  // A flow of lattice speed 0.02 (Mach ~0.03, stable for any LBM) and a small body force in
  // the middle third of the domain, so the field has something to evolve.
  void start(std::uint64_t seed) {
    const Grid& g = fluid_->grid();
    fluid_->set_flow(Flow{0.3, 0.02 * g.velocity_scale()});
    fluid_->reset(seed);
    FieldView f = fluid_->force();
    if (f.space == MemorySpace::Host && f.data) {
      for (int z = g.nz / 3; z < 2 * g.nz / 3; ++z)
        for (int y = g.ny / 3; y < 2 * g.ny / 3; ++y)
          for (int x = g.nx / 3; x < 2 * g.nx / 3; ++x) {
            f.data[0 * f.component_stride + g.index(x, y, z)] = 1e-5f;
            f.data[1 * f.component_stride + g.index(x, y, z)] = -5e-6f;
          }
    }
    for (int i = 0; i < kSteps; ++i) fluid_->step();
    fluid_->synchronize();
  }

  // The velocity field as bytes: host memory directly, device memory through write_fields().
  std::vector<char> velocity_bytes(const TempDir& dir, const std::string& name) {
    FieldView v = fluid_->velocity();
    if (v.space == MemorySpace::Host) {
      const std::size_t n = std::size_t(v.components) * v.component_stride;
      const char* begin = reinterpret_cast<const char*>(v.data);
      return std::vector<char>(begin, begin + n * sizeof(float));
    }
    const auto file = dir.path() / name;
    fluid_->write_fields(file);
    std::ifstream in(file, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(in), {});
  }

  std::unique_ptr<FluidSolver> fluid_;
};

TEST_P(FluidConformance, GridAndViewsAreConsistent) {
  const Grid& g = fluid_->grid();
  EXPECT_GT(g.nx, 0);
  EXPECT_GT(g.ny, 0);
  EXPECT_GT(g.nz, 0);
  EXPECT_GT(g.dx, 0);
  EXPECT_GT(g.dt, 0);
  EXPECT_GT(g.density, 0);
  const FieldView v = fluid_->velocity(), r = fluid_->density(), f = fluid_->force();
  EXPECT_EQ(v.components, 3);
  EXPECT_EQ(r.components, 1);
  EXPECT_EQ(f.components, 3);
  EXPECT_GE(v.component_stride, g.cells());
  EXPECT_GE(f.component_stride, g.cells());
  EXPECT_NE(v.data, nullptr);
  EXPECT_NE(f.data, nullptr);
  EXPECT_FALSE(fluid_->summary().empty());
  EXPECT_GT(fluid_->bench_info().bytes_per_cell, 0);
}

TEST_P(FluidConformance, ResetTwiceGivesIdenticalVelocityField) {
  TempDir dir("fluid");
  start(42);
  EXPECT_EQ(fluid_->steps_done(), kSteps);
  const auto first = velocity_bytes(dir, "first.vti");
  start(42);
  const auto second = velocity_bytes(dir, "second.vti");
  ASSERT_FALSE(first.empty());
  EXPECT_TRUE(first == second) << "the velocity field after reset(42) + " << kSteps << " steps differs between runs";
  fluid_->reset(42);
  EXPECT_EQ(fluid_->steps_done(), 0);
}

TEST_P(FluidConformance, StepsStayFiniteAndHealthy) {
  start(7);
  EXPECT_NO_THROW(fluid_->check_health());
  FieldView v = fluid_->velocity();
  if (v.space != MemorySpace::Host) GTEST_SKIP() << "device fields: finiteness checked by check_health() only";
  const Grid& g = fluid_->grid();
  std::size_t non_finite = 0, moving = 0;
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < g.cells(); ++i) {
      const float u = v.data[std::size_t(c) * v.component_stride + i];
      non_finite += std::isfinite(u) ? 0 : 1;
      moving += std::abs(u) > 0 ? 1 : 0;
    }
  EXPECT_EQ(non_finite, 0u);
  EXPECT_GT(moving, 0u) << "a flow was set and a force applied, yet the velocity field is zero";
}

TEST_P(FluidConformance, WritesFields) {
  TempDir dir("fluid-vti");
  start(3);
  const auto file = dir.path() / "fields.vti";
  fluid_->write_fields(file);
  ASSERT_TRUE(std::filesystem::exists(file));
  std::ifstream in(file);
  std::string head(64, '\0');
  in.read(head.data(), 64);
  EXPECT_NE(head.find("<?xml"), std::string::npos) << "VTK XML expected";
}

INSTANTIATE_TEST_SUITE_P(Plugins, FluidConformance, ::testing::ValuesIn(selection().fluids), param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(FluidConformance);

}  // namespace
}  // namespace rheo::conformance
