#include "rheo_tasks/swim.hpp"
#include "test_body.hpp"
#include "test_world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace rheo::tasks {
namespace {

constexpr double pi = std::numbers::pi;

TEST(Swim, MetricsOfASyntheticSwimmer) {
  // Centroid moving at U = 0.16 m/s along +x (0.5 BL/s for L = 0.32), tail 0.2 m behind it
  // oscillating laterally with f = 2 Hz and peak-to-peak A = 0.064 m: St = f A / U = 0.8.
  const double U = 0.16, f = 2.0, A = 0.064, L = 0.32, dt = 0.004;
  std::vector<SwimSample> s;
  for (int k = 0; k <= 2500; ++k) {
    const double t = k * dt;
    const Eigen::Vector2d c(U * t, 1.0);
    s.push_back({t, c, c + Eigen::Vector2d(-0.2, 0.5 * A * std::sin(2 * pi * f * t + 0.3)), 0.0});
  }
  const auto m = swim_metrics(s, 3 / f, L);
  EXPECT_NEAR(m.at("speed"), U, 1e-12);
  EXPECT_NEAR(m.at("speed_body_lengths_per_s"), U / L, 1e-12);
  // Zero crossings by linear interpolation on 4 ms samples of a 2 Hz sine: phase error ~ (w dt)^2,
  // far below 1e-4 relative over 3 cycles.
  EXPECT_NEAR(m.at("tail_beat_frequency"), f, 1e-4 * f);
  // A sample lies within dt/2 of each peak: each peak is missed by at most
  // 0.5 A (1 - cos(w dt / 2)), both together by A (1 - cos(w dt / 2)) = 3.16e-4 A.
  EXPECT_NEAR(m.at("tail_amplitude"), A, A * (1 - std::cos(2 * pi * f * dt / 2)));
  EXPECT_NEAR(m.at("strouhal"), f * A / U, 1e-3);
  EXPECT_NEAR(m.at("measured_time"), 1.5, dt);
}

TEST(Swim, DrivesTheJointsWithTheGait) {
  testing::KinematicBody body(4, 5, 0.064);
  testing::TestWorld world;
  world.body_ptr = &body;
  SwimParams p;
  p.gait.ramp_time = 0;
  p.gait.kp = 3;
  p.gait.kd = 0;
  Swim task(p);
  EXPECT_EQ(task.spec().action.size(), 0u);
  const auto obs = task.reset(1, world);
  EXPECT_NEAR(obs[0], -1.0, 1e-12);
  EXPECT_NEAR(obs[1], 0.0, 1e-12);
  world.time_value = 0.1;
  task.substep(world);
  // Joints at zero: torque = kp * target, targets from gait.hpp for this body (L = 0.32 m).
  const auto target = gait::joint_targets(p.gait, 0.32, body.joint_arclengths(), 0.1);
  ASSERT_EQ(body.torques.size(), 4u);
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(body.torques[j], std::clamp(3 * target.angle[j], -2.0, 2.0), 1e-12);
  const double none[] = {1.0};
  EXPECT_THROW(task.apply_action(none, world), Error);
  EXPECT_NO_THROW(task.apply_action(std::span<const double>(), world));
}

TEST(Swim, NeedsABody) {
  testing::TestWorld world;
  Swim task{SwimParams{}};
  EXPECT_THROW(task.reset(1, world), Error);
}

}  // namespace
}  // namespace rheo::tasks
