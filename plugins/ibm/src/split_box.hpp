// The box of the split step (ibm_cuda.cu; rheo::FluidSolver::step_outside): every cell the
// coupling of one step may touch through the markers' stencils, bounded on the host from the link
// frames alone (the markers live on the GPU; no download, no per-marker work). Host code, shared
// with the host test DeviceCouplingHost.SplitBoxCoversEveryStencil.
#pragma once

#include <rheo/fluid.hpp>
#include <rheo/skinning.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace rheo::ibm::split {

// Per link, the bounds of its markers' offsets (link frame, m; lo > hi: no marker), and whether
// every marker is a convex blend of points on its links (weights >= 0 summing to 1 over the links
// it names): only then does stencil_box() bound the skinned positions.
struct LinkBounds {
  std::vector<double> lo, hi;  // 3 per link
  bool convex = false;
};

// From a rig in any marker order: link (2 per marker, -1: none), weight (2), offset (6: 3 per slot).
inline LinkBounds link_bounds(std::size_t markers, int links, const int* link, const double* weight, const double* offset) {
  LinkBounds b;
  b.lo.assign(3 * std::size_t(links), 1e300);
  b.hi.assign(3 * std::size_t(links), -1e300);
  b.convex = true;
  for (std::size_t i = 0; i < markers; ++i) {
    double sum = 0;
    for (std::size_t s = 0; s < 2; ++s) {
      const int k = link[2 * i + s];
      if (k < 0) continue;
      if (k >= links) {
        b.convex = false;
        continue;
      }
      const double w = weight[2 * i + s];
      sum += w;
      b.convex = b.convex && w >= 0.0;
      for (std::size_t d = 0; d < 3; ++d) {
        const double c = offset[6 * i + 3 * s + d];
        b.lo[3 * std::size_t(k) + d] = std::min(b.lo[3 * std::size_t(k) + d], c);
        b.hi[3 * std::size_t(k) + d] = std::max(b.hi[3 * std::size_t(k) + d], c);
      }
    }
    b.convex = b.convex && std::abs(sum - 1.0) < 1e-9;
  }
  return b;
}

// The cells every stencil of the markers skinned from `frames` (skinning::kFrameDoubles per
// link) can touch, clipped to the grid: per link the box of its offsets turned by the link's
// rotation (|R| times the half extents) and moved to its origin; a convex blend of points in
// those boxes lies in their union. Stencil reach: a marker at lattice coordinate P touches cells
// floor(P) - 1 .. floor(P) + 2 at most (all three kernels: tile::first_cell + support); one more
// cell each side covers the rounding of this bound against the device's skinning.
inline CellBox stencil_box(const double* frames, const LinkBounds& b, const Grid& grid) {
  double bmin[3] = {1e300, 1e300, 1e300}, bmax[3] = {-1e300, -1e300, -1e300};
  const std::size_t links = b.lo.size() / 3;
  for (std::size_t k = 0; k < links; ++k) {
    if (b.lo[3 * k] > b.hi[3 * k]) continue;  // no marker on this link
    const double* R = frames + k * skinning::kFrameDoubles + skinning::kRotation;
    const double* o = frames + k * skinning::kFrameDoubles + skinning::kOrigin;
    for (std::size_t d = 0; d < 3; ++d) {
      double c = o[d], e = 0;
      for (std::size_t j = 0; j < 3; ++j) {
        c += R[3 * d + j] * 0.5 * (b.lo[3 * k + j] + b.hi[3 * k + j]);
        e += std::abs(R[3 * d + j]) * 0.5 * (b.hi[3 * k + j] - b.lo[3 * k + j]);
      }
      bmin[d] = std::min(bmin[d], c - e);
      bmax[d] = std::max(bmax[d], c + e);
    }
  }
  CellBox box;
  if (bmin[0] > bmax[0]) return box;  // empty
  const int n[3] = {grid.nx, grid.ny, grid.nz};
  for (int d = 0; d < 3; ++d) {
    const double p0 = std::floor((bmin[d] - grid.origin[d]) / grid.dx) - 2.0;
    const double p1 = std::floor((bmax[d] - grid.origin[d]) / grid.dx) + 4.0;  // exclusive
    box.lo[d] = int(std::clamp(p0, 0.0, double(n[d])));
    box.hi[d] = int(std::clamp(p1, 0.0, double(n[d])));
  }
  return box;
}

inline CellBox union_box(const CellBox& a, const CellBox& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  CellBox u;
  for (int d = 0; d < 3; ++d) {
    u.lo[d] = std::min(a.lo[d], b.lo[d]);
    u.hi[d] = std::max(a.hi[d], b.hi[d]);
  }
  return u;
}

inline double cells_of(const CellBox& b) {
  return b.empty() ? 0.0 : double(b.hi[0] - b.lo[0]) * double(b.hi[1] - b.lo[1]) * double(b.hi[2] - b.lo[2]);
}

}  // namespace rheo::ibm::split
