// Bodies: sizes consistent, reset(seed) twice gives the identical state after N steps with fixed
// joint torques, the state stays finite, markers and the surface file exist.
#include "conformance.hpp"

#include <cmath>
#include <map>
#include <numbers>

namespace rheo::conformance {
namespace {

constexpr int kSteps = 50;
constexpr double kDt = 1e-3;  // s; small enough for any explicit articulated-body integrator

std::vector<double> flatten(const BodyState& s) {
  std::vector<double> out;
  auto add_link = [&](const LinkState& l) {
    const double values[] = {l.position.x(), l.position.y(), l.position.z(), l.orientation.w(), l.orientation.x(),
                             l.orientation.y(), l.orientation.z(), l.velocity.x(), l.velocity.y(), l.velocity.z(),
                             l.angular_velocity.x(), l.angular_velocity.y(), l.angular_velocity.z()};
    for (double v : values) out.push_back(v);
  };
  add_link(s.root);
  out.push_back(s.heading);
  out.insert(out.end(), s.joint_positions.begin(), s.joint_positions.end());
  out.insert(out.end(), s.joint_velocities.begin(), s.joint_velocities.end());
  for (const auto& l : s.links) add_link(l);
  return out;
}

class BodyConformance : public ::testing::TestWithParam<std::string> {
 protected:
  // One instance per plugin for the whole suite (bodies may take seconds to build their
  // surface); every test starts with reset(seed), which is what makes sharing it sound.
  void SetUp() override {
    static std::map<std::string, std::unique_ptr<Body>> instances;
    auto& instance = instances[GetParam()];
    if (!instance) {
      std::string why;
      const auto config = default_config(plugin(GetParam()), {}, why);
      if (!config) GTEST_SKIP() << why;
      instance = plugin(GetParam()).make<Body>(*config, test_context());
      ASSERT_NE(instance, nullptr);
    }
    body_ = instance.get();
  }

  // Half the effort limit, alternating in sign along the body, and no hydrodynamic wrench.
  std::vector<double> run(std::uint64_t seed) {
    body_->reset(seed);
    const auto limits = body_->effort_limits();
    std::vector<double> torques(limits.size());
    for (std::size_t j = 0; j < limits.size(); ++j) torques[j] = (j % 2 ? -0.5 : 0.5) * limits[j];
    const std::vector<Wrench> wrenches(body_->num_links());
    for (int i = 0; i < kSteps; ++i) {
      body_->set_joint_torques(torques);
      body_->apply_wrenches(wrenches);
      body_->step(kDt);
    }
    body_->update_markers();
    return flatten(body_->state());
  }

  Body* body_ = nullptr;
};

TEST_P(BodyConformance, SizesAreConsistent) {
  body_->reset(1);
  const BodyState s = body_->state();
  EXPECT_GE(body_->num_links(), 1u);
  EXPECT_EQ(s.links.size(), body_->num_links());
  EXPECT_EQ(s.joint_positions.size(), body_->num_joints());
  EXPECT_EQ(s.joint_velocities.size(), body_->num_joints());
  const auto limits = body_->effort_limits();
  ASSERT_EQ(limits.size(), body_->num_joints());
  for (double l : limits) EXPECT_GT(l, 0);
  EXPECT_EQ(body_->joint_arclengths().size(), body_->num_joints());
  for (double a : body_->joint_arclengths()) {
    EXPECT_GT(a, 0);
    EXPECT_LT(a, body_->length());
  }
  EXPECT_GT(body_->mass(), 0);
  EXPECT_GT(body_->volume(), 0);
  EXPECT_GT(body_->length(), 0);
  EXPECT_GT(s.heading, -std::numbers::pi - 1e-12);
  EXPECT_LE(s.heading, std::numbers::pi + 1e-12);
}

TEST_P(BodyConformance, MarkersCoverTheSurface) {
  body_->reset(1);
  body_->update_markers();
  const MarkerView m = body_->markers();
  ASSERT_GT(m.count, 0u);
  ASSERT_NE(m.x, nullptr);
  ASSERT_NE(m.area, nullptr);
  ASSERT_NE(m.link, nullptr);
  double area = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    EXPECT_TRUE(std::isfinite(m.x[i]) && std::isfinite(m.y[i]) && std::isfinite(m.z[i])) << "marker " << i;
    EXPECT_GE(m.link[i], 0);
    EXPECT_LT(std::size_t(m.link[i]), body_->num_links());
    area += m.area[i];
  }
  EXPECT_GT(area, 0);
}

TEST_P(BodyConformance, ResetTwiceGivesIdenticalStateAfterSteps) {
  const auto first = run(11);
  const auto second = run(11);
  ASSERT_EQ(first.size(), second.size());
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(first[i], second[i]) << "state element " << i;
}

TEST_P(BodyConformance, StepsStayFinite) {
  for (double v : run(5)) EXPECT_TRUE(std::isfinite(v));
}

TEST_P(BodyConformance, SetRootPoseSetsHeading) {
  body_->reset(1);
  body_->set_root_pose(Eigen::Vector3d(0.1, -0.2, 0.05), 0.7);
  EXPECT_NEAR(body_->state().heading, 0.7, 1e-9);
  for (double v : body_->state().joint_velocities) EXPECT_EQ(v, 0.0);
}

TEST_P(BodyConformance, WritesSurface) {
  TempDir dir("body");
  body_->reset(1);
  body_->update_markers();
  const auto file = dir.path() / "body.vtp";
  body_->write_surface(file);
  ASSERT_TRUE(std::filesystem::exists(file));
  EXPECT_GT(std::filesystem::file_size(file), 0u);
}

INSTANTIATE_TEST_SUITE_P(Plugins, BodyConformance, ::testing::ValuesIn(selection().bodies), param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(BodyConformance);

}  // namespace
}  // namespace rheo::conformance
