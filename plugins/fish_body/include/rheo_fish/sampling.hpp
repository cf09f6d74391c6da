// Poisson-disk surface samples by weighted sample elimination (C. Yuksel, "Sample Elimination
// for Generating Poisson Disk Sample Sets", Computer Graphics Forum 34(2), 2015).
#pragma once

#include "rheo_fish/geometry.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rheo::fish {

struct SurfaceSamples {
  std::vector<Vec3> points;   // exactly the requested count
  std::vector<double> area;   // area each sample stands for (A / count; sums to the mesh area)
  double mesh_area = 0;
};

// The largest possible minimum distance of M points on area A (hexagonal packing):
// d_max = sqrt(2 A / (sqrt(3) M)) = 2 r_max of Yuksel's paper.
double ideal_poisson_distance(double area, std::size_t count);

// `count` samples eliminated from `candidate_factor` x count uniform candidates (seeded, so the
// same seed gives the same samples for any thread count). Weights w_ij = (1 - d_ij / d_max)^8
// with Yuksel's weight limiting (gamma 1.5, beta 0.65), then a local swap refinement of the few
// close pairs left. Areas: A / count each.
SurfaceSamples sample_surface(const TriMesh& mesh, std::size_t count, std::uint64_t seed,
                              double candidate_factor = 20.0);

// Smallest distance between any two points (k-d tree).
double min_pairwise_distance(const std::vector<Vec3>& points);

}  // namespace rheo::fish
