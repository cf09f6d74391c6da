#include "rheo_fish/geometry.hpp"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

namespace rheo::fish {

double TriMesh::area() const {
  double a = 0;
  for (const auto& t : triangles)
    a += 0.5 * (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]).norm();
  return a;
}

double TriMesh::volume() const {
  double v = 0;
  for (const auto& t : triangles) v += vertices[t[0]].dot(vertices[t[1]].cross(vertices[t[2]])) / 6.0;
  return v;
}

Vec3 TriMesh::bbox_min() const {
  Vec3 m = Vec3::Constant(1e300);
  for (const auto& p : vertices) m = m.cwiseMin(p);
  return m;
}
Vec3 TriMesh::bbox_max() const {
  Vec3 m = Vec3::Constant(-1e300);
  for (const auto& p : vertices) m = m.cwiseMax(p);
  return m;
}

namespace {

constexpr double kPi = 3.14159265358979323846;

// NACA 00xx half-thickness with a closed trailing edge, normalised to a maximum of 1 (at s ~ 0.3).
double naca_profile(double s) {
  s = std::clamp(s, 0.0, 1.0);
  const double t = 2.969 * std::sqrt(s) - 1.260 * s - 3.516 * s * s + 2.843 * s * s * s - 1.036 * s * s * s * s;
  return t / 1.0012;  // maximum of the polynomial above (at s = 0.2998)
}

}  // namespace

std::pair<double, double> fish_half_extents(double s, double width, double height) {
  const double min_half = 0.01 * width;  // the tail stays a thin plate, never a zero-thickness sheet
  const double half_width = std::max(0.5 * width * naca_profile(s), s > 0.5 ? min_half : 0.0);
  double half_height = 0.5 * height * naca_profile(s);
  if (s > 0.85) {  // caudal fin: the height grows back to 0.9 of the maximum at the tail
    const double fin = 0.5 * height * 0.9 * (s - 0.85) / 0.15;
    half_height = std::max(half_height, fin);
  }
  return {half_width, half_height};
}

TriMesh make_fish_mesh(double length, double width, double height, int stations, int around) {
  TriMesh m;
  // Stations clustered toward the nose and the tail (cosine spacing); the nose and tail tips are
  // single vertices closing the surface.
  m.vertices.push_back(Vec3::Zero());  // nose
  for (int k = 1; k < stations; ++k) {
    const double s = 0.5 * (1.0 - std::cos(kPi * double(k) / double(stations)));
    const auto [half_width, half_height] = fish_half_extents(s, width, height);
    for (int j = 0; j < around; ++j) {
      const double phi = 2.0 * kPi * double(j) / double(around);
      m.vertices.emplace_back(-s * length, half_width * std::cos(phi), half_height * std::sin(phi));
    }
  }
  const int tail = int(m.vertices.size());
  m.vertices.emplace_back(-length, 0.0, 0.0);
  auto ring = [&](int k, int j) { return 1 + (k - 1) * around + ((j % around) + around) % around; };
  // Outward orientation: looking from the nose (+x) the ring runs counter-clockwise in (y, z).
  for (int j = 0; j < around; ++j) m.triangles.push_back({0, ring(1, j + 1), ring(1, j)});
  for (int k = 1; k < stations - 1; ++k)
    for (int j = 0; j < around; ++j) {
      m.triangles.push_back({ring(k, j), ring(k, j + 1), ring(k + 1, j + 1)});
      m.triangles.push_back({ring(k, j), ring(k + 1, j + 1), ring(k + 1, j)});
    }
  for (int j = 0; j < around; ++j) m.triangles.push_back({tail, ring(stations - 1, j), ring(stations - 1, j + 1)});
  if (m.volume() < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

TriMesh load_obj_mesh(const std::filesystem::path& file, double scale) {
  tinyobj::ObjReader reader;
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  if (!reader.ParseFromFile(file.string(), config))
    throw std::runtime_error("cannot read OBJ mesh '" + file.string() + "': " + reader.Error());
  TriMesh m;
  const auto& v = reader.GetAttrib().vertices;
  for (std::size_t i = 0; i + 2 < v.size(); i += 3) m.vertices.emplace_back(scale * v[i], scale * v[i + 1], scale * v[i + 2]);
  for (const auto& shape : reader.GetShapes()) {
    const auto& idx = shape.mesh.indices;
    for (std::size_t i = 0; i + 2 < idx.size(); i += 3)
      m.triangles.push_back({idx[i].vertex_index, idx[i + 1].vertex_index, idx[i + 2].vertex_index});
  }
  if (m.triangles.empty()) throw std::runtime_error("OBJ mesh '" + file.string() + "' has no faces");
  const Vec3 lo = m.bbox_min(), hi = m.bbox_max();
  const Vec3 shift(-hi.x(), -0.5 * (lo.y() + hi.y()), -0.5 * (lo.z() + hi.z()));
  for (auto& p : m.vertices) p += shift;
  const double vol = m.volume();
  if (std::abs(vol) < 1e-12) throw std::runtime_error("OBJ mesh '" + file.string() + "' encloses no volume (not closed?)");
  if (vol < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

TriMesh make_sphere_mesh(double radius, int subdivisions) {
  TriMesh m;
  const double g = (1.0 + std::sqrt(5.0)) / 2.0;
  m.vertices = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& p : m.vertices) p.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
      return mid[key] = int(m.vertices.size()) - 1;
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& t : m.triangles) {
      const int a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      next.push_back({t[0], a, c});
      next.push_back({t[1], b, a});
      next.push_back({t[2], c, b});
      next.push_back({a, b, c});
    }
    m.triangles = std::move(next);
  }
  for (auto& p : m.vertices) p *= radius;
  if (m.volume() < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

TriMesh make_box_mesh(const Vec3& size) {
  TriMesh m;
  const Vec3 h = 0.5 * size;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
  }
  if (m.volume() < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

TriMesh make_cylinder_mesh(double radius, double length, int around) {
  TriMesh m;
  // Rings at several heights so that surface sampling sees triangles of similar size.
  const int rings = std::max(2, int(std::ceil(length / (2.0 * kPi * radius / around))) + 1);
  for (int k = 0; k < rings; ++k)
    for (int j = 0; j < around; ++j) {
      const double phi = 2.0 * kPi * j / around;
      m.vertices.emplace_back(radius * std::cos(phi), radius * std::sin(phi), -0.5 * length + length * k / (rings - 1));
    }
  const int bottom = int(m.vertices.size());
  m.vertices.emplace_back(0, 0, -0.5 * length);
  const int top = bottom + 1;
  m.vertices.emplace_back(0, 0, 0.5 * length);
  auto v = [&](int k, int j) { return k * around + (j % around); };
  for (int k = 0; k + 1 < rings; ++k)
    for (int j = 0; j < around; ++j) {
      m.triangles.push_back({v(k, j), v(k, j + 1), v(k + 1, j + 1)});
      m.triangles.push_back({v(k, j), v(k + 1, j + 1), v(k + 1, j)});
    }
  for (int j = 0; j < around; ++j) {
    m.triangles.push_back({bottom, v(0, j + 1), v(0, j)});
    m.triangles.push_back({top, v(rings - 1, j), v(rings - 1, j + 1)});
  }
  if (m.volume() < 0)
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  return m;
}

std::vector<MassProperties> link_mass_properties(const TriMesh& mesh, const std::vector<double>& cuts,
                                                 double density, double resolution) {
  const std::size_t links = cuts.size() + 1;
  // Accumulate volume, first and second moments per link in the shape frame.
  std::vector<double> vol(links, 0.0);
  std::vector<Vec3> first(links, Vec3::Zero());
  std::vector<Mat3> second(links, Mat3::Zero());  // integral of r r^T
  const Vec3 lo = mesh.bbox_min(), hi = mesh.bbox_max();
  const double h = resolution;
  // An irrational offset keeps the lines off mesh vertices and edges of regular meshes.
  const double offset = 0.5 * h * (std::sqrt(2.0) - 1.0);
  const int ny = int(std::ceil((hi.y() - lo.y()) / h)) + 1;
  const int nz = int(std::ceil((hi.z() - lo.z()) / h)) + 1;
  auto link_of = [&](double x) {
    std::size_t k = 0;
    while (k < cuts.size() && x <= cuts[k]) ++k;
    return k;
  };
  auto add_segment = [&](std::size_t k, double x0, double x1, double y, double z) {
    // Exact along x; midpoint in y and z with the column's own second moment h^2/12 added.
    const double A = h * h;
    const double len = x1 - x0;
    const double mx = 0.5 * (x1 * x1 - x0 * x0), mxx = (x1 * x1 * x1 - x0 * x0 * x0) / 3.0;
    vol[k] += A * len;
    first[k] += A * Vec3(mx, y * len, z * len);
    Mat3& S = second[k];
    S(0, 0) += A * mxx;
    S(1, 1) += A * len * (y * y + h * h / 12.0);
    S(2, 2) += A * len * (z * z + h * h / 12.0);
    S(0, 1) += A * mx * y;
    S(0, 2) += A * mx * z;
    S(1, 2) += A * len * y * z;
  };
  std::vector<double> hits;
  for (int iy = 0; iy < ny; ++iy)
    for (int iz = 0; iz < nz; ++iz) {
      const double y = lo.y() + offset + (iy + 0.5) * h - 0.5 * h;
      const double z = lo.z() + offset + (iz + 0.5) * h - 0.5 * h;
      hits.clear();
      for (const auto& t : mesh.triangles) {
        const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
        // Barycentric coordinates of (y, z) in the triangle's y-z projection.
        const double d = (b.y() - a.y()) * (c.z() - a.z()) - (c.y() - a.y()) * (b.z() - a.z());
        if (std::abs(d) < 1e-300) continue;
        const double u = ((y - a.y()) * (c.z() - a.z()) - (c.y() - a.y()) * (z - a.z())) / d;
        const double w = ((b.y() - a.y()) * (z - a.z()) - (y - a.y()) * (b.z() - a.z())) / d;
        if (u < 0 || w < 0 || u + w > 1) continue;
        hits.push_back(a.x() + u * (b.x() - a.x()) + w * (c.x() - a.x()));
      }
      if (hits.size() < 2) continue;
      std::sort(hits.begin(), hits.end());
      for (std::size_t i = 0; i + 1 < hits.size(); i += 2) {
        double x0 = hits[i];
        const double x1 = hits[i + 1];
        // Split [x0, x1] at the cuts (ascending order of x = descending link index).
        std::size_t k = link_of(x0);
        while (x0 < x1) {
          const double next = (k > 0) ? std::min(x1, cuts[k - 1]) : x1;
          if (next > x0) add_segment(k, x0, next, y, z);
          x0 = next;
          if (k == 0) break;
          --k;
        }
      }
    }
  std::vector<MassProperties> out(links);
  for (std::size_t k = 0; k < links; ++k) {
    MassProperties& p = out[k];
    p.volume = vol[k];
    p.mass = density * vol[k];
    if (vol[k] <= 0) continue;
    p.com = first[k] / vol[k];
    Mat3 S = second[k];
    S(1, 0) = S(0, 1);
    S(2, 0) = S(0, 2);
    S(2, 1) = S(1, 2);
    const Mat3 Sc = density * S - p.mass * p.com * p.com.transpose();  // second moment about the com
    p.inertia = Sc.trace() * Mat3::Identity() - Sc;
  }
  return out;
}

std::vector<double> skinning_weights(double x, const std::vector<double>& cuts, double blend) {
  const std::size_t links = cuts.size() + 1;
  std::vector<double> behind(links + 1, 0.0);  // behind[k]: how far the point is past joint k (0..1)
  behind[0] = 1.0;
  for (std::size_t k = 0; k < cuts.size(); ++k) {
    const double t = blend > 0 ? (cuts[k] + blend - x) / (2.0 * blend) : (x <= cuts[k] ? 1.0 : 0.0);
    behind[k + 1] = std::clamp(t, 0.0, 1.0);
  }
  std::vector<double> w(links);
  for (std::size_t k = 0; k < links; ++k) w[k] = behind[k] - behind[k + 1];
  return w;
}

}  // namespace rheo::fish
