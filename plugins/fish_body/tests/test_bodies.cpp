// The two body plugins through their registration and the Body interface.
#include "rheo_fish/bodies.hpp"
#include "test_config.hpp"

#include <rheo/registry.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

using namespace rheo;
using namespace rheo::fish;

namespace {
std::unique_ptr<Body> make(const std::string& name, const std::map<std::string, Value>& overrides = {}) {
  Registry r;
  register_fish_body_plugins(r);
  const PluginInfo* p = r.find(name);
  if (!p) throw std::runtime_error("not registered: " + name);
  return p->make<Body>(test::make_config(p->schema, "body", overrides), Context{});
}
constexpr double kPi = 3.14159265358979323846;
}  // namespace

TEST(FishBodyPlugin, DefaultsDescribeThePapersFish) {
  auto fish = make("fish_body", {{"markers", std::int64_t(2000)}});
  EXPECT_EQ(fish->num_joints(), 4u);
  EXPECT_EQ(fish->num_links(), 5u);
  EXPECT_EQ(fish->markers().count, 2000u);
  EXPECT_NEAR(fish->length(), 0.32, 1e-12);
  EXPECT_NEAR(fish->mass() / (1000.0 * fish->volume()), 1.0, 1e-12);  // neutrally buoyant
  for (double e : fish->effort_limits()) EXPECT_EQ(e, 2.0);
  const auto s = fish->joint_arclengths();
  ASSERT_EQ(s.size(), 4u);
  EXPECT_NEAR(s[0], 0.3 * 0.32, 1e-12);
  EXPECT_NEAR(s[3], 0.75 * 0.32, 1e-12);
}

TEST(FishBodyPlugin, RootPoseAndMarkersFollowTheBody) {
  auto fish = make("fish_body", {{"markers", std::int64_t(500)}});
  fish->set_root_pose(Eigen::Vector3d(1.0, 2.0, 0.5), kPi / 2);
  auto st = fish->state();
  EXPECT_LT((st.root.position - Eigen::Vector3d(1.0, 2.0, 0.5)).norm(), 1e-12);
  EXPECT_NEAR(st.heading, kPi / 2, 1e-12);
  // Facing +y: every marker is behind the nose, i.e. at smaller y than the head's centre + L.
  const MarkerView m = fish->markers();
  for (std::size_t i = 0; i < m.count; ++i) EXPECT_LT(m.y[i], 2.0 + 0.32);

  // Marker velocities are the time derivative of marker positions (central difference).
  fish->set_joint_torques(std::vector<double>{0.0005, -0.0005, 0.0005, -0.0005});
  for (int i = 0; i < 20; ++i) fish->step(0.004);
  fish->update_markers();
  std::vector<double> x0(m.count), vx(m.count);
  const MarkerView a = fish->markers();
  for (std::size_t i = 0; i < m.count; ++i) {
    x0[i] = a.x[i];
    vx[i] = a.vx[i];
  }
  const double h = 1e-5;
  fish->step(h);
  fish->update_markers();
  const MarkerView b = fish->markers();
  double worst = 0, vmax = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    worst = std::max(worst, std::abs((b.x[i] - x0[i]) / h - vx[i]));
    vmax = std::max(vmax, std::abs(vx[i]));
  }
  ASSERT_GT(vmax, 1e-3);
  EXPECT_LT(worst, 1e-3 * vmax);  // forward difference over 1e-5 s: O(h * acceleration)
}

TEST(FishBodyPlugin, RefusesImpossibleJointLayouts) {
  // (Every layout here is refused before the markers are sampled.)
  EXPECT_THROW(make("fish_body", {{"joint_positions", std::vector<double>{0.5, 0.4}}, {"joint_limits", std::vector<double>{0.5}}}), ConfigError);
  EXPECT_THROW(make("fish_body", {{"joint_limits", std::vector<double>{0.1, 0.2}}}), ConfigError);
  EXPECT_THROW(make("fish_body", {{"initial_joint_velocities", std::vector<double>{1.0}}, {"markers", std::int64_t(100)}}), ConfigError);
  EXPECT_THROW(make("fish_body", {{"mesh", std::string("/nonexistent/fish.obj")}}), ConfigError);
  try {
    make("fish_body", {{"joint_positions", std::vector<double>{0.5, 0.4}}, {"joint_limits", std::vector<double>{0.5}}});
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("test.toml:"), std::string::npos);
    EXPECT_EQ(e.key(), "body.joint_positions");
  }
}

TEST(FishBodyPlugin, LoadsAnObjMeshAndPassiveTailJoint) {
  const auto file = std::filesystem::temp_directory_path() / "rheo_fish_test_box.obj";
  {
    std::ofstream out(file);
    const TriMesh box = make_box_mesh(Vec3(0.3, 0.04, 0.06));
    for (const auto& v : box.vertices) out << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
    for (const auto& t : box.triangles) out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
  }
  auto fish = make("fish_body", {{"mesh", file.string()}, {"markers", std::int64_t(300)},
                                 {"passive_joint_positions", std::vector<double>{0.9}}});
  EXPECT_NEAR(fish->length(), 0.3, 1e-6);
  EXPECT_NEAR(fish->volume(), 0.3 * 0.04 * 0.06, 0.03 * 0.3 * 0.04 * 0.06);
  EXPECT_EQ(fish->num_joints(), 4u);
  EXPECT_EQ(fish->num_links(), 6u);
  std::filesystem::remove(file);
}

TEST(FishBodyPlugin, WritesAVtpFile) {
  auto fish = make("fish_body", {{"markers", std::int64_t(100)}});
  const auto file = std::filesystem::temp_directory_path() / "rheo_fish_test.vtp";
  fish->write_surface(file);
  std::ifstream in(file);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(all.find("<VTKFile type=\"PolyData\""), std::string::npos);
  EXPECT_NE(all.find("NumberOfPoints=\"100\""), std::string::npos);
  std::filesystem::remove(file);
}

TEST(RigidShapePlugin, ShapesHaveClosedFormMassAndArea) {
  auto sphere = make("rigid_shape", {{"radius", 0.1}, {"markers", std::int64_t(800)}});
  EXPECT_NEAR(sphere->volume(), 4.0 / 3.0 * kPi * 1e-3, 1e-15);
  const MarkerView m = sphere->markers();
  double area = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    area += m.area[i];
    EXPECT_NEAR(std::sqrt(m.x[i] * m.x[i] + m.y[i] * m.y[i] + m.z[i] * m.z[i]), 0.1, 1e-12);
  }
  EXPECT_NEAR(area, 4 * kPi * 0.01, 1e-12);
  auto box = make("rigid_shape", {{"shape", std::string("box")}, {"size", std::vector<double>{0.1, 0.2, 0.3}}});
  EXPECT_NEAR(box->mass(), 6.0, 1e-12);
  auto cyl = make("rigid_shape", {{"shape", std::string("cylinder")}, {"cylinder_axis", std::string("x")},
                                  {"cylinder_length", 0.4}});
  EXPECT_NEAR(cyl->length(), 0.4, 1e-12);
}

TEST(RigidShapePlugin, MotionModes) {
  auto fixed = make("rigid_shape", {{"position", std::vector<double>{1, 2, 3}}});
  fixed->apply_wrenches(std::vector<Wrench>{Wrench{Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::Zero()}});
  fixed->step(0.1);
  EXPECT_LT((fixed->state().root.position - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);

  auto moving = make("rigid_shape", {{"motion", std::string("prescribed")}, {"velocity", std::vector<double>{0.1, 0, 0}},
                                     {"oscillation_amplitude", std::vector<double>{0, 0.02, 0}}, {"oscillation_frequency", 2.0}});
  for (int i = 0; i < 100; ++i) moving->step(0.001);
  const auto st = moving->state();
  EXPECT_NEAR(st.root.position.x(), 0.01, 1e-12);
  EXPECT_NEAR(st.root.position.y(), 0.02 * std::sin(2 * kPi * 2 * 0.1), 1e-12);
  EXPECT_NEAR(st.root.velocity.y(), 0.02 * 2 * kPi * 2 * std::cos(2 * kPi * 2 * 0.1), 1e-12);

  // Free: a constant force gives x = F t^2 / (2 m) (RK4 exact for constant acceleration).
  auto free_body = make("rigid_shape", {{"motion", std::string("free")}, {"radius", 0.05}});
  const double mass = free_body->mass();
  free_body->apply_wrenches(std::vector<Wrench>{Wrench{Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(0, 0, 1e-4)}});
  for (int i = 0; i < 100; ++i) free_body->step(0.01);
  EXPECT_NEAR(free_body->state().root.position.x() / (0.5 / (2 * mass)), 1.0, 1e-10);  // rounding over 100 steps
  EXPECT_NEAR(free_body->state().root.angular_velocity.z(), 1e-4 / (0.4 * mass * 0.0025), 1e-9);
  EXPECT_THROW(make("rigid_shape", {{"planar", true}}), ConfigError);
}
