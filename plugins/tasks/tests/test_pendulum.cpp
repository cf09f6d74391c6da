#include "rheo_tasks/math.hpp"
#include "rheo_tasks/pendulum.hpp"
#include "test_world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace rheo::tasks {
namespace {

using testing::TestWorld;

// REFERENCES.md §4 test vectors, computed from Gymnasium's Pendulum-v1. The tolerance 1e-9 is
// the precision the reference values are written to (10 digits after the point).
struct Vector {
  double th, thdot, u, th1, thdot1, r;
};
const Vector kVectors[] = {
    {1.0, 0.5, 1.5, 1.0678051619, 1.3561032386, -1.02725},
    {std::numbers::pi, 0.0, -3.0, 3.1265926536, -0.3, -9.8736044011},
    {-3.0, 7.9, 2.0, -2.6, 8.0, -15.245},
};

TEST(Pendulum, MatchesGymnasiumVectors) {
  for (const auto& v : kVectors) {
    Pendulum task{PendulumParams{}};
    TestWorld world;
    task.reset(1, world);
    task.set_state(v.th, v.thdot);
    const double action[] = {v.u};
    task.apply_action(action, world);
    const StepOutcome out = task.observe(world);
    EXPECT_NEAR(task.theta(), v.th1, 1e-9) << "th=" << v.th;
    EXPECT_NEAR(task.theta_dot(), v.thdot1, 1e-9) << "th=" << v.th;
    EXPECT_NEAR(out.reward, v.r, 1e-9) << "th=" << v.th;
    EXPECT_NEAR(out.observation[0], std::cos(v.th1), 1e-9);
    EXPECT_NEAR(out.observation[1], std::sin(v.th1), 1e-9);
    EXPECT_NEAR(out.observation[2], v.thdot1, 1e-9);
    EXPECT_FALSE(out.terminated);
    EXPECT_FALSE(out.truncated);
  }
}

TEST(Pendulum, AngleNormalizeIsFloorMod) {
  // std::fmod(-4 + pi, 2pi) - pi = -4 (outside the range); the floor-mod gives 2pi - 4.
  EXPECT_NEAR(wrap_angle(-4.0), 2.0 * std::numbers::pi - 4.0, 1e-15);
  EXPECT_NEAR(wrap_angle(std::numbers::pi), -std::numbers::pi, 1e-15);
  EXPECT_NEAR(wrap_angle(7.0), 7.0 - 2.0 * std::numbers::pi, 1e-15);
  EXPECT_NEAR(wrap_angle(0.5), 0.5, 1e-15);
}

TEST(Pendulum, TruncatesAfterMaxStepsAndNeverTerminates) {
  Pendulum task{PendulumParams{}};
  TestWorld world;
  task.reset(3, world);
  const double action[] = {0.3};
  for (int k = 1; k <= 200; ++k) {
    task.apply_action(action, world);
    const StepOutcome out = task.observe(world);
    EXPECT_FALSE(out.terminated);
    EXPECT_EQ(out.truncated, k == 200) << "step " << k;
    ASSERT_LE(std::abs(out.observation[2]), 8.0);
  }
  EXPECT_EQ(task.spec().max_steps, 200);
  EXPECT_DOUBLE_EQ(task.spec().control_dt, 0.05);
}

TEST(Pendulum, ResetDrawsFromTheStatedDistribution) {
  // th ~ U[-pi, pi], thdot ~ U[-1, 1]. Over n = 20000 seeds the sample mean of a U[a, b] draw has
  // standard deviation (b - a) / sqrt(12 n); 5 of those (a 1-in-10^6 miss) is the tolerance.
  // The variance of U[a, b] is (b - a)^2 / 12; its sample estimate has relative sd ~ sqrt(0.8 / n)
  // (kurtosis 1.8), 0.05 is about 8 of those.
  Pendulum task{PendulumParams{}};
  TestWorld world;
  const int n = 20000;
  double sum_th = 0, sum_th2 = 0, sum_w = 0, sum_w2 = 0;
  for (int i = 0; i < n; ++i) {
    task.reset(std::uint64_t(i) * 7919u + 11u, world);
    const double th = task.theta(), w = task.theta_dot();
    ASSERT_GE(th, -std::numbers::pi);
    ASSERT_LT(th, std::numbers::pi);
    ASSERT_GE(w, -1.0);
    ASSERT_LT(w, 1.0);
    sum_th += th; sum_th2 += th * th; sum_w += w; sum_w2 += w * w;
  }
  const double pi = std::numbers::pi;
  EXPECT_NEAR(sum_th / n, 0.0, 5 * 2 * pi / std::sqrt(12.0 * n));
  EXPECT_NEAR(sum_w / n, 0.0, 5 * 2 / std::sqrt(12.0 * n));
  EXPECT_NEAR(sum_th2 / n / (4 * pi * pi / 12), 1.0, 0.05);
  EXPECT_NEAR(sum_w2 / n / (4.0 / 12), 1.0, 0.05);
}

TEST(Pendulum, SameSeedSameEpisode) {
  Pendulum a{PendulumParams{}}, b{PendulumParams{}};
  TestWorld world;
  EXPECT_EQ(a.reset(42, world), b.reset(42, world));
  EXPECT_NE(a.reset(42, world), b.reset(43, world));
}

TEST(Pendulum, RefusesBadActions) {
  Pendulum task{PendulumParams{}};
  TestWorld world;
  task.reset(1, world);
  const double two[] = {0.0, 1.0};
  EXPECT_THROW(task.apply_action(two, world), Error);
  const double nan[] = {std::nan("")};
  EXPECT_THROW(task.apply_action(nan, world), Error);
}

}  // namespace
}  // namespace rheo::tasks
