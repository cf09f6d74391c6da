// Discrete delta kernels shared by the host and the CUDA code (no std:: containers, no exceptions).
#pragma once

#include <math.h>

#if defined(__CUDACC__)
#define RHEO_IBM_HD __host__ __device__
#else
#define RHEO_IBM_HD
#endif

namespace rheo::ibm::delta {

// Peskin's 4-point kernel (Peskin 2002, eq. 6.27): support |r| < 2.
RHEO_IBM_HD inline double peskin4(double r) {
  const double a = fabs(r);
  if (a < 1.0) return (3.0 - 2.0 * a + sqrt(fmax(0.0, 1.0 + 4.0 * a - 4.0 * a * a))) / 8.0;
  if (a < 2.0) return (5.0 - 2.0 * a - sqrt(fmax(0.0, -7.0 + 12.0 * a - 4.0 * a * a))) / 8.0;
  return 0.0;
}

// Roma, Peskin & Berger's 3-point kernel (1999): support |r| <= 1.5.
RHEO_IBM_HD inline double roma3(double r) {
  const double a = fabs(r);
  if (a <= 0.5) return (1.0 + sqrt(fmax(0.0, 1.0 - 3.0 * a * a))) / 3.0;
  if (a <= 1.5) return (5.0 - 3.0 * a - sqrt(fmax(0.0, 1.0 - 3.0 * (1.0 - a) * (1.0 - a)))) / 6.0;
  return 0.0;
}

// Linear hat ("2-point", the trilinear kernel of e.g. Uhlmann-style IB at coarse resolution):
// phi(r) = 1 - |r|, support |r| < 1. It satisfies the zeroth and first moment conditions
// (sum phi = 1, sum r phi = 0) but not Peskin's even-odd or constant-square-sum conditions, so
// its spread-then-interpolate overlap varies with the marker's offset (the overlap normalisation
// divides that out). Spreads a marker over 2 cells per axis instead of 3-4: a narrower smear of
// a body only a few cells thick.
RHEO_IBM_HD inline double hat2(double r) {
  const double a = fabs(r);
  return a < 1.0 ? 1.0 - a : 0.0;
}

// Which kernel a stencil uses. The values are chosen so that the older `bool peskin` argument
// (true: Peskin 4-point, false: Roma 3-point) converts to the same kernel.
inline constexpr int kRoma3 = 0, kPeskin4 = 1, kHat2 = 2;
RHEO_IBM_HD inline int support_of(int kind) { return kind == kPeskin4 ? 4 : kind == kHat2 ? 2 : 3; }

// The stencil of a marker at lattice coordinate X along one axis: first cell and weights.
struct Stencil1 {
  int first;
  double w[4];
};

// kind: kPeskin4 (cells floor(X)-1 .. floor(X)+2), kRoma3 (cells round(X)-1 .. round(X)+1) or
// kHat2 (cells floor(X), floor(X)+1); unused weights are 0.
RHEO_IBM_HD inline Stencil1 stencil(int kind, double X) {
  Stencil1 s;
  s.w[0] = s.w[1] = s.w[2] = s.w[3] = 0.0;
  if (kind == kPeskin4) {
    s.first = int(floor(X)) - 1;
    for (int i = 0; i < 4; ++i) s.w[i] = peskin4(X - double(s.first + i));
  } else if (kind == kHat2) {
    s.first = int(floor(X));
    s.w[1] = X - double(s.first);
    s.w[0] = 1.0 - s.w[1];
  } else {
    s.first = int(floor(X + 0.5)) - 1;
    for (int i = 0; i < 3; ++i) s.w[i] = roma3(X - double(s.first + i));
  }
  return s;
}

// Calls visit(index, weight) for every lattice cell of the marker's stencil inside an nx x ny x nz
// box (x fastest; cells outside are skipped), z-y-x order: the one loop behind every interpolation
// and spreading, host and device, so both sum in the same order.
template <class Visit>
RHEO_IBM_HD inline void for_each_stencil_cell(int kind, int nx, int ny, int nz, double X, double Y, double Z, Visit&& visit) {
  const Stencil1 sx = stencil(kind, X), sy = stencil(kind, Y), sz = stencil(kind, Z);
  const int support = support_of(kind);
  for (int c = 0; c < support; ++c) {
    const int z = sz.first + c;
    if (z < 0 || z >= nz) continue;
    for (int b = 0; b < support; ++b) {
      const int y = sy.first + b;
      if (y < 0 || y >= ny) continue;
      const double wyz = sy.w[b] * sz.w[c];
      for (int a = 0; a < support; ++a) {
        const int x = sx.first + a;
        if (x < 0 || x >= nx) continue;
        const unsigned long long idx =
            (unsigned long long)x + (unsigned long long)nx * ((unsigned long long)y + (unsigned long long)ny * (unsigned long long)z);
        visit(idx, sx.w[a] * wyz);
      }
    }
  }
}

}  // namespace rheo::ibm::delta
