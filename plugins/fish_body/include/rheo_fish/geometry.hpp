// Body geometry: closed triangle meshes (a built-in parametric fish, rigid primitives, OBJ files),
// their mass properties cut into links, and linear-blend skinning weights along the body.
#pragma once

#include "rheo_fish/articulated.hpp"

#include <array>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace rheo::fish {

// Closed, outward-oriented triangle mesh.
struct TriMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;

  double area() const;
  double volume() const;  // divergence theorem; positive for an outward-oriented closed mesh
  Vec3 bbox_min() const;
  Vec3 bbox_max() const;
};

// Parametric fish in its shape frame: nose at the origin, body along -x (tail at x = -length),
// y to the left, z up. Elliptic cross-sections; the half-width and half-height follow a NACA
// 00xx thickness law scaled to `width` and `height`, the height widening into a caudal fin over
// the last 15% of the length. `stations` rings of `around` vertices.
TriMesh make_fish_mesh(double length, double width, double height, int stations = 96, int around = 40);
// The built-in fish's cross-section half-width and half-height at s = distance from the nose / length.
std::pair<double, double> fish_half_extents(double s, double width, double height);

// An OBJ mesh, scaled by `scale`, moved so its nose (largest x) is at x = 0 and its y-z bounding
// box is centred on the axis. Throws std::runtime_error with the reason if it cannot be read.
TriMesh load_obj_mesh(const std::filesystem::path& file, double scale);

TriMesh make_sphere_mesh(double radius, int subdivisions = 4);         // icosphere, centred
TriMesh make_box_mesh(const Vec3& size);                               // centred
TriMesh make_cylinder_mesh(double radius, double length, int around = 64);  // axis z, centred

struct MassProperties {
  double volume = 0;           // m^3
  double mass = 0;             // kg
  Vec3 com = Vec3::Zero();     // m, shape frame
  Mat3 inertia = Mat3::Zero(); // about the com, shape-frame axes, kg m^2
};

// Mass properties of the solid enclosed by `mesh`, cut by the planes x = cuts[k] (descending:
// link 0 is x > cuts[0], link k is cuts[k] < x <= cuts[k-1], the last is x <= cuts.back()).
// Integrated exactly along x on a grid of lines parallel to x with spacing `resolution` in y, z.
std::vector<MassProperties> link_mass_properties(const TriMesh& mesh, const std::vector<double>& cuts,
                                                 double density, double resolution);

// Linear-blend skinning weights along the body: a point at shape-frame x belongs to the link
// behind a joint at x = cuts[k] with weight rising linearly from 0 to 1 across [cuts[k] + blend,
// cuts[k] - blend]. Weights are non-negative and sum to 1 when blends do not overlap.
std::vector<double> skinning_weights(double x, const std::vector<double>& cuts, double blend);

}  // namespace rheo::fish
