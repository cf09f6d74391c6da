// Meshes and mass properties against closed-form values.
#include "rheo_fish/geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace rheo::fish;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TEST(Geometry, PrimitiveMeshesEncloseTheRightVolume) {
  // Box: exact. Icosphere (level 5, 20480 faces): inscribed polyhedron, volume short by ~3 x the
  // sagitta fraction (edge ~0.03 r -> ~1.5e-4 r) -> within 1e-3. Cylinder of 64 sides: inscribed
  // polygon area ratio sin(2pi/64)/(2pi/64) -> 1.6e-3 short.
  EXPECT_NEAR(make_box_mesh(Vec3(0.1, 0.2, 0.3)).volume(), 0.006, 1e-15);
  EXPECT_NEAR(make_box_mesh(Vec3(0.1, 0.2, 0.3)).area(), 2 * (0.02 + 0.03 + 0.06), 1e-15);
  const double r = 0.05;
  EXPECT_NEAR(make_sphere_mesh(r, 5).volume() / (4.0 / 3.0 * kPi * r * r * r), 1.0, 1e-3);
  EXPECT_NEAR(make_sphere_mesh(r, 5).area() / (4 * kPi * r * r), 1.0, 1e-3);
  const double polygon = std::sin(2 * kPi / 64) / (2 * kPi / 64);
  EXPECT_NEAR(make_cylinder_mesh(r, 0.2).volume() / (kPi * r * r * 0.2), polygon, 1e-12);
}

TEST(Geometry, BuiltInFishHasThePapersDimensions) {
  const TriMesh fish = make_fish_mesh(0.32, 0.05, 0.08);
  const Vec3 lo = fish.bbox_min(), hi = fish.bbox_max();
  EXPECT_NEAR(hi.x() - lo.x(), 0.32, 1e-12);
  EXPECT_NEAR(hi.y() - lo.y(), 0.05, 0.05 * 0.01);  // ring vertices sample the ellipse: within 1%
  EXPECT_NEAR(hi.z() - lo.z(), 0.08, 0.08 * 0.01);
  EXPECT_GT(fish.volume(), 0.0);
  // Volume below the enclosing ellipsoid-free bound pi/4 W H L and above a third of it.
  EXPECT_LT(fish.volume(), kPi / 4 * 0.05 * 0.08 * 0.32);
  EXPECT_GT(fish.volume(), kPi / 12 * 0.05 * 0.08 * 0.32);
}

// The column integration of mass properties against a box and a sphere (exact formulas).
TEST(Geometry, MassPropertiesMatchClosedForms) {
  const TriMesh box = make_box_mesh(Vec3(0.3, 0.1, 0.05));
  const auto whole = link_mass_properties(box, {}, 1000.0, 0.001);
  ASSERT_EQ(whole.size(), 1u);
  const double m = 1000.0 * 0.3 * 0.1 * 0.05;
  // Exact along x; the y-z grid (1 mm) covers the box's 0.1 x 0.05 face to within a column.
  EXPECT_NEAR(whole[0].mass / m, 1.0, 0.03);
  EXPECT_NEAR(whole[0].inertia(0, 0) / (whole[0].mass / 12 * (0.01 + 0.0025)), 1.0, 0.05);
  EXPECT_NEAR(whole[0].inertia(2, 2) / (whole[0].mass / 12 * (0.09 + 0.01)), 1.0, 0.02);
  EXPECT_LT(whole[0].com.norm(), 1e-3);
  // Cut at x = 0.05 (link 0 is x > cut): volumes 1/3 and 2/3, centres at 0.1 and -0.05.
  const auto halves = link_mass_properties(box, {0.05}, 1000.0, 0.001);
  EXPECT_NEAR(halves[0].mass / whole[0].mass, 1.0 / 3.0, 1e-9);
  EXPECT_NEAR(halves[1].mass / whole[0].mass, 2.0 / 3.0, 1e-9);
  EXPECT_NEAR(halves[0].com.x(), 0.1, 1e-9);
  EXPECT_NEAR(halves[1].com.x(), -0.05, 1e-9);

  const double r = 0.05;
  const auto sphere = link_mass_properties(make_sphere_mesh(r, 5), {}, 1000.0, 0.0005);
  const double ms = 1000.0 * 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(sphere[0].mass / ms, 1.0, 5e-3);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(sphere[0].inertia(k, k) / (0.4 * ms * r * r), 1.0, 1e-2);
}

TEST(Geometry, SkinningWeightsPartitionUnity) {
  const std::vector<double> cuts = {-0.1, -0.15, -0.2};
  for (double x = 0.0; x >= -0.32; x -= 0.001) {
    const auto w = skinning_weights(x, cuts, 0.01);
    double sum = 0;
    for (double wi : w) {
      EXPECT_GE(wi, 0.0);
      sum += wi;
    }
    EXPECT_NEAR(sum, 1.0, 1e-14);
  }
  EXPECT_DOUBLE_EQ(skinning_weights(-0.05, cuts, 0.01)[0], 1.0);
  EXPECT_NEAR(skinning_weights(-0.1, cuts, 0.01)[1], 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(skinning_weights(-0.3, cuts, 0.01)[3], 1.0);
}
