// Delta kernels, interpolation and spreading on synthetic fields (no fluid solver).
#include "rheo_ibm/ibm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace rheo::ibm;

TEST(Kernels, PartitionOfUnityAndFirstMoment) {
  // Both kernels are built to satisfy these discrete moment conditions exactly (Peskin 2002;
  // Roma, Peskin & Berger 1999); 1e-14 is rounding.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  for (int trial = 0; trial < 1000; ++trial) {
    const double X = u(rng);
    double s4 = 0, m4 = 0, s3 = 0, m3 = 0;
    for (int i = int(std::floor(X)) - 3; i <= int(std::floor(X)) + 3; ++i) {
      s4 += peskin4(X - i);
      m4 += (X - i) * peskin4(X - i);
      s3 += roma3(X - i);
      m3 += (X - i) * roma3(X - i);
    }
    EXPECT_NEAR(s4, 1.0, 1e-14);
    EXPECT_NEAR(m4, 0.0, 1e-14);
    EXPECT_NEAR(s3, 1.0, 1e-14);
    EXPECT_NEAR(m3, 0.0, 1e-14);
  }
  EXPECT_EQ(peskin4(2.0), 0.0);
  EXPECT_EQ(roma3(1.5), 0.0);
}

TEST(Kernels, LinearHatMomentConditionsAndSupport) {
  // The 2-point hat phi(r) = 1 - |r| satisfies the zeroth and first moment conditions exactly for
  // any offset (a linear interpolant reproduces constants and linear functions); 1e-14 is rounding.
  // It does not satisfy Peskin's constant square sum: sum phi^2 = 1 - 2 a (1 - a) for fractional
  // offset a, 1 at a cell and 1/2 midway (this is why the overlap normalisation matters for it).
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  for (int trial = 0; trial < 1000; ++trial) {
    const double X = u(rng);
    double s = 0, m = 0, sq = 0;
    int nonzero = 0;
    for (int i = int(std::floor(X)) - 3; i <= int(std::floor(X)) + 3; ++i) {
      const double w = hat2(X - i);
      s += w;
      m += (X - i) * w;
      sq += w * w;
      nonzero += w > 0.0;
    }
    const double a = X - std::floor(X);
    EXPECT_NEAR(s, 1.0, 1e-14);
    EXPECT_NEAR(m, 0.0, 1e-14);
    EXPECT_NEAR(sq, 1.0 - 2.0 * a * (1.0 - a), 1e-14);
    EXPECT_LE(nonzero, 2);  // support: two cells per axis
    EXPECT_GE(hat2(X - std::floor(X)), 0.0);
  }
  EXPECT_EQ(hat2(1.0), 0.0);
  EXPECT_EQ(hat2(-1.0), 0.0);
  EXPECT_EQ(hat2(0.0), 1.0);
  EXPECT_DOUBLE_EQ(hat2(0.25), 0.75);
  EXPECT_EQ(kernel_support(Kernel::Hat2), 2);
}

namespace {
struct Field {
  GridShape g{24, 20, 16};
  std::vector<float> data;
  std::size_t cells() const { return std::size_t(g.nx) * std::size_t(g.ny) * std::size_t(g.nz); }
  std::size_t index(int x, int y, int z) const { return std::size_t(x) + std::size_t(g.nx) * (std::size_t(y) + std::size_t(g.ny) * std::size_t(z)); }
};
}  // namespace

TEST(Kernels, InterpolationIsExactForLinearFields) {
  Field f;
  f.data.resize(3 * f.cells());
  for (int z = 0; z < f.g.nz; ++z)
    for (int y = 0; y < f.g.ny; ++y)
      for (int x = 0; x < f.g.nx; ++x) {
        f.data[f.index(x, y, z)] = float(0.01 * x - 0.02 * y + 0.03 * z);
        f.data[f.cells() + f.index(x, y, z)] = float(0.5);
        f.data[2 * f.cells() + f.index(x, y, z)] = float(0.001 * x * 1.0);
      }
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(3.0, 12.0);
  const std::size_t n = 200;
  std::vector<double> X(n), Y(n), Z(n), a(n), b(n), c(n);
  for (std::size_t i = 0; i < n; ++i) {
    X[i] = u(rng);
    Y[i] = u(rng);
    Z[i] = u(rng);
  }
  for (Kernel k : {Kernel::Peskin4, Kernel::Roma3, Kernel::Hat2}) {
    double* out[3] = {a.data(), b.data(), c.data()};
    interpolate(k, f.g, f.data.data(), f.cells(), 3, X.data(), Y.data(), Z.data(), n, out);
    for (std::size_t i = 0; i < n; ++i) {
      // float32 field values: 1e-6 absolute.
      EXPECT_NEAR(a[i], 0.01 * X[i] - 0.02 * Y[i] + 0.03 * Z[i], 1e-6);
      EXPECT_NEAR(b[i], 0.5, 1e-6);
      EXPECT_NEAR(c[i], 0.001 * X[i], 1e-6);
    }
  }
}

TEST(Kernels, SpreadingConservesForceAndMomentAndIsThreadIndependent) {
  Field f;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(3.0, 12.0), v(-1.0, 1.0);
  const std::size_t n = 3000;
  std::vector<double> X(n), Y(n), Z(n), fx(n), fy(n), fz(n), w(n);
  for (std::size_t i = 0; i < n; ++i) {
    X[i] = u(rng);
    Y[i] = u(rng);
    Z[i] = u(rng);
    fx[i] = v(rng);
    fy[i] = v(rng);
    fz[i] = v(rng);
    w[i] = 0.5 + 0.5 * v(rng);
  }
  const double* vals[3] = {fx.data(), fy.data(), fz.data()};
  for (Kernel k : {Kernel::Peskin4, Kernel::Roma3, Kernel::Hat2}) {
    SCOPED_TRACE(kernel_support(k));
    std::vector<float> one(3 * f.cells(), 0.0f), two(3 * f.cells(), 0.0f);
    spread(k, f.g, one.data(), f.cells(), 3, X.data(), Y.data(), Z.data(), n, vals, w.data(), 1);
    spread(k, f.g, two.data(), f.cells(), 3, X.data(), Y.data(), Z.data(), n, vals, w.data(), 2);
    EXPECT_EQ(one, two);  // bitwise: the summation order does not depend on the thread count
    double total[3] = {0, 0, 0}, expect[3] = {0, 0, 0}, moment = 0, expect_moment = 0;
    for (std::size_t i = 0; i < n; ++i) {
      expect[0] += w[i] * fx[i];
      expect[1] += w[i] * fy[i];
      expect[2] += w[i] * fz[i];
      expect_moment += w[i] * (X[i] * fy[i] - Y[i] * fx[i]);
    }
    for (int z = 0; z < f.g.nz; ++z)
      for (int y = 0; y < f.g.ny; ++y)
        for (int x = 0; x < f.g.nx; ++x) {
          const std::size_t i = f.index(x, y, z);
          for (int d = 0; d < 3; ++d) total[d] += one[std::size_t(d) * f.cells() + i];
          moment += x * double(one[f.cells() + i]) - y * double(one[i]);
        }
    // Float32 accumulation of ~3000 values of size ~1 into ~4000 cells: 1e-3 absolute.
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(total[d], expect[d], 1e-3);
    EXPECT_NEAR(moment, expect_moment, 1e-2);
  }
}
