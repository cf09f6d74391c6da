// Small numeric helpers shared by the tasks: angle wrapping and a portable seeded uniform draw.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace rheo::tasks {

// Floor-mod wrap into [-pi, pi): ((x + pi) mod 2pi) - pi, as Gymnasium's angle_normalize.
// std::fmod would keep the sign of x and leave e.g. -4 outside the range.
inline double wrap_angle(double x) {
  constexpr double two_pi = 2.0 * std::numbers::pi;
  double r = std::fmod(x + std::numbers::pi, two_pi);
  if (r < 0) r += two_pi;
  return r - std::numbers::pi;
}

// A seeded random stream whose draws are the same on every platform: std::mt19937_64 is fully
// specified by the standard, the distributions of <random> are not, so the uniform draw is ours.
class Random {
 public:
  explicit Random(std::uint64_t seed = 0) : engine_(seed) {}
  // Uniform in [0, 1) from the top 53 bits.
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // A point uniform in the disc of `radius` about the origin: radius R sqrt(u) (the area element
  // is r dr), then the angle; two draws in that order.
  std::array<double, 2> in_disc(double radius) {
    const double r = radius * std::sqrt(uniform());
    const double phi = uniform(-std::numbers::pi, std::numbers::pi);
    return {r * std::cos(phi), r * std::sin(phi)};
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace rheo::tasks
