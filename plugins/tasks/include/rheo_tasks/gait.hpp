// Carangiform swimming gait (REFERENCES.md §5): the midline wave
//   y(s, t) = A(s) sin(2 pi (s / (lambda L) - f t)),   A(s) / L = 0.02 - 0.0825 s/L + 0.1625 (s/L)^2
// (s from the nose, tail amplitude 0.1 L), turned into joint angle targets for a body whose
// actuated joints sit at given arclengths, and a PD law that tracks them through the torque
// interface within the effort limits. Header-only; used by the `swim` task and the fish/ibm tests.
//
// Conventions. The body frame has x forward (toward the nose), y to the left, z up; the midline
// is x_b = -s, y_b = y(s, t). The body is cut at the joints into segments
// [0, s_1], [s_1, s_2], ..., [s_N, L]. A segment's direction is the angle of its forward-pointing
// axis in the body frame; joint j's angle is the direction of the segment behind it minus the
// direction of the segment in front of it: a revolute joint about +z, positive counter-clockwise
// (a positive angle swings the part behind the joint toward -y).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace rheo::tasks::gait {

// How a segment's direction is taken from the midline.
enum class SegmentAngle {
  Chord,  // the chord between the segment's end points on the midline (exact for a chain of rigid links)
  Slope,  // the midline's tangent at the segment's midpoint
};

struct GaitParams {
  double frequency = 2.0;        // tail-beat frequency f = 1/T, Hz
  double wavelength = 1.0;       // lambda, in body lengths
  double amplitude_scale = 1.0;  // multiplies A(s); 1 gives the reference envelope (tail 0.1 L)
  double ramp_time = 0.5;        // s over which the amplitude grows from 0 (smooth start); 0: none
  // The torque is held over each simulation step (4 ms). A held damping term kd (v* - v) is
  // unstable on a light tail link once kd dt / I > 2, so the default PD is P-only and damping
  // belongs in the body (fish_body joint_damping, integrated inside its own substeps). With the
  // implicit coupling the tail drags ~20x its mass of fluid: kp = 1 reaches the commanded tail
  // amplitude at 2 Hz (0.063-0.068 m against 0.064; kp = 0.3 gave 0.027). The ibm swimming tests
  // use the same.
  double kp = 1.0;               // PD stiffness, N m / rad
  double kd = 0.0;               // PD damping, N m s / rad
  // Per-joint multipliers of kp (empty: 1 for every joint), e.g. in proportion to each joint's
  // distal inertia so that every joint has the same natural frequency.
  std::vector<double> kp_scale;
  // rate_feedforward * (target rate) added to the torque, N m s / rad. With the body's
  // joint_damping set to the same value the pair is a PD with damping toward the target rate
  // whose -kd v part is integrated inside the body's substeps (stable for any kd) and whose
  // +kd v* part is a held feed-forward (no state in it, so it cannot go unstable).
  double rate_feedforward = 0.0;
  SegmentAngle segment_angle = SegmentAngle::Chord;
};

// The reference amplitude envelope A(s)/L for s/L in [0, 1].
inline double envelope(double s_over_l) {
  return 0.02 - 0.0825 * s_over_l + 0.1625 * s_over_l * s_over_l;
}

// Amplitude factor at time t: amplitude_scale times a smooth ramp 0 -> 1 over ramp_time
// (sin^2, so the targets start with zero slope and no torque jump).
inline double amplitude_factor(const GaitParams& p, double t, double* rate = nullptr) {
  if (p.ramp_time <= 0 || t >= p.ramp_time) {
    if (rate) *rate = 0;
    return p.amplitude_scale;
  }
  if (t <= 0) {
    if (rate) *rate = 0;
    return 0;
  }
  const double a = 0.5 * std::numbers::pi * t / p.ramp_time;
  if (rate) *rate = p.amplitude_scale * std::sin(2 * a) * 0.5 * std::numbers::pi / p.ramp_time;
  return p.amplitude_scale * std::sin(a) * std::sin(a);
}

// Lateral midline displacement y(s, t) (m) and its time derivative (m/s) for a body of length L.
struct MidlinePoint {
  double y, y_dot;
};
inline MidlinePoint midline(const GaitParams& p, double length, double s, double t) {
  double ramp_rate = 0;
  const double ramp = amplitude_factor(p, t, &ramp_rate);
  const double a = length * envelope(s / length);
  const double omega = 2 * std::numbers::pi * p.frequency;
  const double phase = 2 * std::numbers::pi * s / (p.wavelength * length) - omega * t;
  return {ramp * a * std::sin(phase),
          ramp_rate * a * std::sin(phase) - ramp * a * omega * std::cos(phase)};
}

// Midline slope dy/ds and its time derivative at (s, t).
inline MidlinePoint midline_slope(const GaitParams& p, double length, double s, double t) {
  double ramp_rate = 0;
  const double ramp = amplitude_factor(p, t, &ramp_rate);
  const double x = s / length;
  const double a = length * envelope(x);
  const double da = -0.0825 + 2 * 0.1625 * x;  // dA/ds (dimensionless)
  const double k = 2 * std::numbers::pi / (p.wavelength * length);
  const double omega = 2 * std::numbers::pi * p.frequency;
  const double phase = k * s - omega * t;
  const double slope = da * std::sin(phase) + a * k * std::cos(phase);
  const double slope_t = -da * omega * std::cos(phase) + a * k * omega * std::sin(phase);
  return {ramp * slope, ramp_rate * slope + ramp * slope_t};
}

struct JointTargets {
  std::vector<double> angle;  // rad
  std::vector<double> rate;   // rad/s
};

// Joint angle targets (and their rates) at time t for joints at arclengths `joint_s` (m from the
// nose, strictly increasing, inside (0, L)).
inline JointTargets joint_targets(const GaitParams& p, double length, std::span<const double> joint_s,
                                  double t) {
  if (!(length > 0)) throw std::invalid_argument("gait: the body length must be positive");
  for (std::size_t j = 0; j < joint_s.size(); ++j) {
    if (!(joint_s[j] > 0 && joint_s[j] < length) || (j > 0 && !(joint_s[j] > joint_s[j - 1])))
      throw std::invalid_argument("gait: joint arclengths must increase strictly inside (0, " +
                                  std::to_string(length) + ") m");
  }
  const std::size_t n = joint_s.size();
  // Segment directions: segment i spans [b_i, b_{i+1}], b = {0, s_1, ..., s_N, L}.
  std::vector<double> b(n + 2);
  b[0] = 0;
  for (std::size_t j = 0; j < n; ++j) b[j + 1] = joint_s[j];
  b[n + 1] = length;
  std::vector<double> dir(n + 1), dir_rate(n + 1);
  for (std::size_t i = 0; i <= n; ++i) {
    if (p.segment_angle == SegmentAngle::Chord) {
      const MidlinePoint front = midline(p, length, b[i], t);
      const MidlinePoint back = midline(p, length, b[i + 1], t);
      const double ds = b[i + 1] - b[i];
      const double dy = back.y - front.y, dy_t = back.y_dot - front.y_dot;
      // Forward axis from the back end to the front end: (ds, -dy) in the body frame.
      dir[i] = std::atan2(-dy, ds);
      dir_rate[i] = -ds * dy_t / (ds * ds + dy * dy);
    } else {
      const MidlinePoint m = midline_slope(p, length, 0.5 * (b[i] + b[i + 1]), t);
      dir[i] = -std::atan(m.y);
      dir_rate[i] = -m.y_dot / (1 + m.y * m.y);
    }
  }
  JointTargets out;
  out.angle.resize(n);
  out.rate.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    out.angle[j] = dir[j + 1] - dir[j];
    out.rate[j] = dir_rate[j + 1] - dir_rate[j];
  }
  return out;
}

// PD torques tracking the targets, each clamped to +-effort_limits[j].
inline std::vector<double> pd_torques(const GaitParams& p, const JointTargets& target,
                                      std::span<const double> q, std::span<const double> q_dot,
                                      std::span<const double> effort_limits) {
  const std::size_t n = target.angle.size();
  if (q.size() != n || q_dot.size() != n || effort_limits.size() != n)
    throw std::invalid_argument("gait: " + std::to_string(n) + " joint targets but " +
                                std::to_string(q.size()) + " joint angles, " +
                                std::to_string(q_dot.size()) + " joint rates and " +
                                std::to_string(effort_limits.size()) + " effort limits");
  if (!p.kp_scale.empty() && p.kp_scale.size() != n)
    throw std::invalid_argument("gait: " + std::to_string(p.kp_scale.size()) + " kp scales for " +
                                std::to_string(n) + " joints");
  std::vector<double> tau(n);
  for (std::size_t j = 0; j < n; ++j) {
    const double kp = p.kp * (p.kp_scale.empty() ? 1.0 : p.kp_scale[j]);
    const double raw = kp * (target.angle[j] - q[j]) + p.kd * (target.rate[j] - q_dot[j]) +
                       p.rate_feedforward * target.rate[j];
    tau[j] = std::clamp(raw, -effort_limits[j], effort_limits[j]);
  }
  return tau;
}

}  // namespace rheo::tasks::gait
