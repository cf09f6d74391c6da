#include "rheo_tasks/gait.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace rheo::tasks::gait {
namespace {

GaitParams no_ramp() {
  GaitParams p;
  p.ramp_time = 0;
  return p;
}

TEST(Gait, EnvelopeIsTheReferencePolynomial) {
  // REFERENCES.md §5: A(0)/L = 0.02, A(L)/L = 0.1 (tail amplitude 0.1 L), minimum at s/L = 0.2538.
  EXPECT_NEAR(envelope(0.0), 0.02, 1e-15);
  EXPECT_NEAR(envelope(1.0), 0.1, 1e-15);
  EXPECT_NEAR(envelope(0.5), 0.02 - 0.04125 + 0.040625, 1e-15);
}

TEST(Gait, MidlineIsATravellingWave) {
  const GaitParams p = no_ramp();
  const double L = 0.32;
  // Tail at t = 0: y = 0.1 L sin(2 pi / lambda) = 0 for lambda = 1; a quarter period later
  // y = 0.1 L sin(2 pi - pi/2) = -0.1 L.
  EXPECT_NEAR(midline(p, L, L, 0.0).y, 0.0, 1e-15);
  EXPECT_NEAR(midline(p, L, L, 0.25 / p.frequency).y, -0.1 * L, 1e-15);
  // The wave moves tailward at lambda L f: the crest at s, t is at s + lambda L f dt at t + dt
  // (up to the envelope ratio).
  const double s = 0.6 * L, dt = 0.01;
  const double ratio = envelope(0.6) / envelope(0.6 + p.wavelength * p.frequency * dt);
  EXPECT_NEAR(midline(p, L, s, 0.1).y,
              ratio * midline(p, L, s + p.wavelength * L * p.frequency * dt, 0.1 + dt).y, 1e-14);
  // y_dot against a central difference (truncation error ~ h^2 y''' ~ 1e-10).
  const double h = 1e-5, t = 0.37;
  EXPECT_NEAR(midline(p, L, s, t).y_dot,
              (midline(p, L, s, t + h).y - midline(p, L, s, t - h).y) / (2 * h), 1e-8);
}

TEST(Gait, ChordJointAnglesByHand) {
  // Two joints of a 1 m body at s = 0.4 and 0.7; t chosen so that the phases are simple.
  GaitParams p = no_ramp();
  p.frequency = 1.0;
  const double L = 1.0;
  const std::vector<double> s = {0.4, 0.7};
  const double t = 0.1;
  auto y = [&](double x) {
    return envelope(x) * std::sin(2 * std::numbers::pi * (x - t));
  };
  const double d0 = std::atan2(-(y(0.4) - y(0.0)), 0.4);
  const double d1 = std::atan2(-(y(0.7) - y(0.4)), 0.3);
  const double d2 = std::atan2(-(y(1.0) - y(0.7)), 0.3);
  const JointTargets q = joint_targets(p, L, s, t);
  ASSERT_EQ(q.angle.size(), 2u);
  EXPECT_NEAR(q.angle[0], d1 - d0, 1e-14);
  EXPECT_NEAR(q.angle[1], d2 - d1, 1e-14);
  // Rates against central differences of the angles (error ~ h^2 q''' ~ 1e-9).
  const double h = 1e-5;
  const JointTargets qp = joint_targets(p, L, s, t + h), qm = joint_targets(p, L, s, t - h);
  for (int j = 0; j < 2; ++j)
    EXPECT_NEAR(q.rate[j], (qp.angle[j] - qm.angle[j]) / (2 * h), 1e-8) << "joint " << j;
}

TEST(Gait, SlopeModeAndRates) {
  GaitParams p = no_ramp();
  p.segment_angle = SegmentAngle::Slope;
  const double L = 0.33;
  const std::vector<double> s = {0.08, 0.14, 0.2, 0.26};
  const double t = 0.73, h = 1e-6;
  const JointTargets q = joint_targets(p, L, s, t);
  const JointTargets qp = joint_targets(p, L, s, t + h), qm = joint_targets(p, L, s, t - h);
  for (std::size_t j = 0; j < s.size(); ++j) {
    EXPECT_NEAR(q.rate[j], (qp.angle[j] - qm.angle[j]) / (2 * h), 1e-6) << "joint " << j;
    // Both modes approximate the same curve: for these short segments they agree to a few mrad.
    GaitParams chord = p;
    chord.segment_angle = SegmentAngle::Chord;
    EXPECT_NEAR(q.angle[j], joint_targets(chord, L, s, t).angle[j], 0.05) << "joint " << j;
  }
}

TEST(Gait, AmplitudeScaleAndRamp) {
  GaitParams p;
  p.ramp_time = 0.5;
  const double L = 0.32;
  const std::vector<double> s = {0.1, 0.16, 0.22, 0.27};
  // Before the ramp starts: no motion at all.
  for (double a : joint_targets(p, L, s, 0.0).angle) EXPECT_EQ(a, 0.0);
  // Half way through the ramp the amplitude factor is sin^2(pi/4) = 0.5.
  EXPECT_NEAR(amplitude_factor(p, 0.25), 0.5, 1e-15);
  // Doubling amplitude_scale doubles the midline (after the ramp).
  GaitParams p2 = p;
  p2.amplitude_scale = 2.0;
  EXPECT_NEAR(midline(p2, L, 0.3, 1.3).y, 2 * midline(p, L, 0.3, 1.3).y, 1e-15);
  // A doubled frequency gives the same targets at half the time.
  GaitParams fast = p;
  fast.frequency = 2 * p.frequency;
  fast.ramp_time = 0;
  GaitParams slow = p;
  slow.ramp_time = 0;
  const auto a = joint_targets(fast, L, s, 0.3), b = joint_targets(slow, L, s, 0.6);
  for (std::size_t j = 0; j < s.size(); ++j) EXPECT_NEAR(a.angle[j], b.angle[j], 1e-14);
}

TEST(Gait, PdTorquesClampToEffortLimits) {
  GaitParams p;
  p.kp = 10;
  p.kd = 1;
  JointTargets target{{0.1, -0.5, 0.0}, {0.0, 0.0, 2.0}};
  const std::vector<double> q = {0.0, 0.0, 0.0}, qd = {0.0, 0.0, 0.0}, limit = {2.0, 2.0, 2.0};
  const auto tau = pd_torques(p, target, q, qd, limit);
  EXPECT_NEAR(tau[0], 1.0, 1e-15);   // 10 * 0.1
  EXPECT_NEAR(tau[1], -2.0, 1e-15);  // 10 * -0.5 = -5, clamped
  EXPECT_NEAR(tau[2], 2.0, 1e-15);   // 1 * 2
  EXPECT_THROW(pd_torques(p, target, std::vector<double>{0.0}, qd, limit), std::invalid_argument);
}

TEST(Gait, PerJointGainsAndRateFeedForward) {
  GaitParams p;
  p.kp = 2;
  p.kp_scale = {1.0, 0.5, 3.0};
  p.rate_feedforward = 0.1;
  JointTargets target{{0.1, 0.2, -0.1}, {1.0, 0.0, -2.0}};
  const std::vector<double> q = {0.0, 0.0, 0.0}, qd = {5.0, 5.0, 5.0}, limit = {2.0, 2.0, 2.0};
  const auto tau = pd_torques(p, target, q, qd, limit);
  EXPECT_NEAR(tau[0], 2 * 1.0 * 0.1 + 0.1 * 1.0, 1e-15);   // the feed-forward ignores the joint's own rate
  EXPECT_NEAR(tau[1], 2 * 0.5 * 0.2, 1e-15);
  EXPECT_NEAR(tau[2], 2 * 3.0 * -0.1 + 0.1 * -2.0, 1e-15);
  p.kp_scale = {1.0};
  EXPECT_THROW(pd_torques(p, target, q, qd, limit), std::invalid_argument);  // one scale per joint
}

TEST(Gait, RefusesBadJointPlacement) {
  const GaitParams p;
  EXPECT_THROW(joint_targets(p, 0.3, std::vector<double>{0.2, 0.1}, 0), std::invalid_argument);
  EXPECT_THROW(joint_targets(p, 0.3, std::vector<double>{0.3}, 0), std::invalid_argument);
  EXPECT_THROW(joint_targets(p, 0.0, std::vector<double>{}, 0), std::invalid_argument);
}

}  // namespace
}  // namespace rheo::tasks::gait
