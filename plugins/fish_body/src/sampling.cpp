#include "rheo_fish/sampling.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

namespace rheo::fish {

namespace {

struct PointCloud {
  const std::vector<Vec3>* pts;
  std::size_t kdtree_get_point_count() const { return pts->size(); }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*pts)[i][int(d)]; }
  template <class B>
  bool kdtree_get_bbox(B&) const { return false; }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud, 3, std::size_t>;

// SplitMix64: a portable, seedable generator (std:: distributions differ between libraries).
struct SplitMix {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }
};

}  // namespace

double ideal_poisson_distance(double area, std::size_t count) {
  return std::sqrt(2.0 * area / (std::sqrt(3.0) * double(count)));
}

SurfaceSamples sample_surface(const TriMesh& mesh, std::size_t count, std::uint64_t seed, double candidate_factor) {
  if (count == 0) throw std::invalid_argument("sample_surface: count must be positive");
  const std::size_t n = std::max<std::size_t>(count, std::size_t(std::ceil(candidate_factor * double(count))));
  // Uniform candidates: triangle by area (binary search in the cumulative areas), then a uniform
  // point in it (square-root warp of two uniforms).
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    total += 0.5 * (mesh.vertices[tri[1]] - mesh.vertices[tri[0]]).cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]).norm();
    cumulative[t] = total;
  }
  SplitMix rng{seed * 0x2545F4914F6CDD1Dull + 1};
  std::vector<Vec3> cand(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double pick = rng.uniform() * total;
    const std::size_t t = std::min<std::size_t>(
        std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin()),
        mesh.triangles.size() - 1);
    const auto& tri = mesh.triangles[t];
    const double r1 = std::sqrt(rng.uniform()), r2 = rng.uniform();
    cand[i] = (1 - r1) * mesh.vertices[tri[0]] + r1 * (1 - r2) * mesh.vertices[tri[1]] + r1 * r2 * mesh.vertices[tri[2]];
  }

  const double d_max = ideal_poisson_distance(total, count);
  const double d_min = d_max * (1.0 - std::pow(double(count) / double(n), 1.5)) * 0.65;
  PointCloud cloud{&cand};
  KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(12));
  tree.buildIndex();

  // Neighbours within d_max are found again when needed rather than stored (with 20 candidates
  // per sample the lists would take ~100 bytes x 70 per candidate). Lists are sorted by index so
  // sums are the same for any thread count.
  auto neighbours = [&](std::size_t i, std::vector<std::pair<std::size_t, double>>& found) {
    found.clear();
    tree.radiusSearch(cand[i].data(), d_max * d_max, found, nanoflann::SearchParams(32, 0.f, false));
    std::sort(found.begin(), found.end());
  };
  auto pair_weight = [&](double d2) {
    const double x = 1.0 - std::max(std::sqrt(d2), d_min) / d_max;  // alpha = 8
    const double x2 = x * x, x4 = x2 * x2;
    return x4 * x4;
  };
  std::vector<double> weight(n, 0.0);
#pragma omp parallel
  {
    std::vector<std::pair<std::size_t, double>> found;
#pragma omp for schedule(static)
    for (std::ptrdiff_t ii = 0; ii < std::ptrdiff_t(n); ++ii) {
      const std::size_t i = std::size_t(ii);
      neighbours(i, found);
      double w = 0;
      for (const auto& [j, d2] : found)
        if (j != i) w += pair_weight(d2);
      weight[i] = w;
    }
  }

  // Eliminate the heaviest sample until `count` remain: an indexed binary max-heap (ties broken by
  // the smaller index), so a neighbour's weight can be lowered in place.
  std::vector<std::size_t> heap(n), slot(n);
  std::iota(heap.begin(), heap.end(), std::size_t(0));
  auto before = [&](std::size_t a, std::size_t b) { return weight[a] > weight[b] || (weight[a] == weight[b] && a < b); };
  auto place = [&](std::size_t pos, std::size_t item) { heap[pos] = item; slot[item] = pos; };
  std::size_t heap_size = n;
  auto sift_down = [&](std::size_t pos) {
    const std::size_t item = heap[pos];
    for (;;) {
      std::size_t child = 2 * pos + 1;
      if (child >= heap_size) break;
      if (child + 1 < heap_size && before(heap[child + 1], heap[child])) ++child;
      if (!before(heap[child], item)) break;
      place(pos, heap[child]);
      pos = child;
    }
    place(pos, item);
  };
  for (std::size_t i = 0; i < n; ++i) slot[i] = i;
  for (std::size_t p = n / 2; p-- > 0;) sift_down(p);
  std::vector<char> alive(n, 1);
  std::vector<std::pair<std::size_t, double>> found;
  while (heap_size > count) {
    const std::size_t i = heap[0];
    alive[i] = 0;
    place(0, heap[--heap_size]);
    sift_down(0);
    neighbours(i, found);
    for (const auto& [j, d2] : found) {
      if (j == i || !alive[j]) continue;
      weight[j] -= pair_weight(d2);  // lighter: can only move down
      sift_down(slot[j]);
    }
  }

  // Refinement: elimination leaves a few close pairs. A sample closer than 0.85 d_max to its
  // nearest neighbour is swapped for the eliminated candidate near it (within d_max) that lies
  // farthest from every other sample, when that is farther. The count stays exact and samples stay
  // on the surface; fixed visiting order keeps it deterministic.
  std::unordered_map<std::int64_t, std::vector<std::size_t>> grid;
  auto cell_key = [&](const Vec3& p) {
    const auto c = [&](int d) { return std::int64_t(std::floor(p[d] / d_max)) & 0x1FFFFF; };
    return (c(0) << 42) | (c(1) << 21) | c(2);
  };
  auto nearest = [&](const Vec3& p, std::size_t skip) {
    double best = 1e300;
    const auto c = [&](int d) { return std::int64_t(std::floor(p[d] / d_max)); };
    const std::int64_t cx = c(0), cy = c(1), cz = c(2);
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          const std::int64_t key = (((cx + dx) & 0x1FFFFF) << 42) | (((cy + dy) & 0x1FFFFF) << 21) | ((cz + dz) & 0x1FFFFF);
          auto it = grid.find(key);
          if (it == grid.end()) continue;
          for (std::size_t j : it->second)
            if (j != skip) best = std::min(best, (cand[j] - p).squaredNorm());
        }
    return std::sqrt(best);
  };
  std::vector<std::size_t> kept;
  kept.reserve(count);
  for (std::size_t i = 0; i < n; ++i)
    if (alive[i]) {
      kept.push_back(i);
      grid[cell_key(cand[i])].push_back(i);
    }
  for (int pass = 0; pass < 6; ++pass) {
    bool changed = false;
    for (std::size_t& i : kept) {
      const double di = nearest(cand[i], i);
      if (di >= 0.85 * d_max) continue;
      std::size_t best = i;
      double best_d = di;
      neighbours(i, found);
      for (const auto& [j, d2] : found) {
        if (alive[j]) continue;
        const double dj = nearest(cand[j], i);
        if (dj > best_d) {
          best_d = dj;
          best = j;
        }
      }
      if (best == i) continue;
      auto& bucket = grid[cell_key(cand[i])];
      bucket.erase(std::find(bucket.begin(), bucket.end(), i));
      grid[cell_key(cand[best])].push_back(best);
      alive[i] = 0;
      alive[best] = 1;
      i = best;
      changed = true;
    }
    if (!changed) break;
  }

  SurfaceSamples out;
  out.mesh_area = total;
  out.points.reserve(count);
  for (std::size_t i : kept) out.points.push_back(cand[i]);
  // Poisson-disk samples are near-uniform: each stands for an equal share of the area. (A discrete
  // Voronoi count over the candidates was tried: with 5 candidates per sample it is noisy, +-45%.)
  out.area.assign(count, total / double(count));
  return out;
}

double min_pairwise_distance(const std::vector<Vec3>& points) {
  PointCloud cloud{&points};
  KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(12));
  tree.buildIndex();
  double best = 1e300;
#pragma omp parallel for reduction(min : best) schedule(static)
  for (std::ptrdiff_t ii = 0; ii < std::ptrdiff_t(points.size()); ++ii) {
    std::size_t idx[2];
    double d2[2];
    tree.knnSearch(points[std::size_t(ii)].data(), 2, idx, d2);
    best = std::min(best, std::sqrt(d2[1]));
  }
  return best;
}

}  // namespace rheo::fish
