// Weighted sample elimination: exact count, Poisson-disk spacing, determinism.
#include "rheo_fish/sampling.hpp"

#include <gtest/gtest.h>

#include <numeric>

using namespace rheo::fish;

TEST(Sampling, FishSurfaceTenThousandMarkers) {
  const TriMesh fish = make_fish_mesh(0.32, 0.05, 0.08);
  const std::size_t M = 10000;
  const auto a = sample_surface(fish, M, 42);
  ASSERT_EQ(a.points.size(), M);
  ASSERT_EQ(a.area.size(), M);
  EXPECT_NEAR(std::accumulate(a.area.begin(), a.area.end(), 0.0), fish.area(), 1e-12 * fish.area());
  const double ideal = ideal_poisson_distance(fish.area(), M);
  const double dmin = min_pairwise_distance(a.points);
  std::printf("fish: area %.5g m^2, ideal distance %.4g m, min distance %.4g m (ratio %.3f)\n", fish.area(), ideal, dmin,
              dmin / ideal);
  EXPECT_GE(dmin, 0.75 * ideal);
}

TEST(Sampling, SameSeedSameSamples) {
  const TriMesh fish = make_fish_mesh(0.32, 0.05, 0.08);
  const auto a = sample_surface(fish, 1500, 42), b = sample_surface(fish, 1500, 42), c = sample_surface(fish, 1500, 43);
  EXPECT_EQ(a.points, b.points);
  EXPECT_NE(a.points, c.points);
}

TEST(Sampling, SphereSpacing) {
  const TriMesh sphere = make_sphere_mesh(0.05, 4);
  for (std::size_t M : {500u, 3000u}) {
    const auto s = sample_surface(sphere, M, 1);
    ASSERT_EQ(s.points.size(), M);
    const double ratio = min_pairwise_distance(s.points) / ideal_poisson_distance(sphere.area(), M);
    std::printf("sphere M=%zu: min distance / ideal = %.3f\n", M, ratio);
    EXPECT_GE(ratio, 0.75);
    EXPECT_NEAR(std::accumulate(s.area.begin(), s.area.end(), 0.0), sphere.area(), 1e-12 * sphere.area());
  }
}
