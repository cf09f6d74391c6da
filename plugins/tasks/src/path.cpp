#include "rheo_tasks/path.hpp"

#include "rheo_tasks/math.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace rheo::tasks {

Path Path::circle(const Eigen::Vector2d& centre, double radius, bool clockwise, double start_angle) {
  if (!(radius > 0)) throw Error("pfc: the circle's radius must be positive");
  Path p;
  p.circle_ = true;
  p.centre_ = centre;
  p.radius_ = radius;
  p.sense_ = clockwise ? -1.0 : 1.0;
  p.start_angle_ = start_angle;
  p.length_ = 2 * std::numbers::pi * radius;
  return p;
}

Path Path::polyline(std::vector<Eigen::Vector2d> points) {
  if (points.size() < 2) throw Error("pfc: a polyline needs at least 2 points");
  Path p;
  p.points_ = std::move(points);
  p.cumulative_.assign(p.points_.size(), 0.0);
  for (std::size_t i = 1; i < p.points_.size(); ++i) {
    const double seg = (p.points_[i] - p.points_[i - 1]).norm();
    if (!(seg > 0)) throw Error("pfc: polyline points " + std::to_string(i - 1) + " and " + std::to_string(i) +
                                " coincide");
    p.cumulative_[i] = p.cumulative_[i - 1] + seg;
  }
  p.length_ = p.cumulative_.back();
  return p;
}

PathPoint Path::at(double s) const {
  PathPoint r;
  if (circle_) {
    s = std::fmod(s, length_);
    if (s < 0) s += length_;
    const double a = start_angle_ + sense_ * s / radius_;
    r.point = centre_ + radius_ * Eigen::Vector2d(std::cos(a), std::sin(a));
    r.tangent = sense_ * Eigen::Vector2d(-std::sin(a), std::cos(a));
    r.s = s;
    return r;
  }
  s = std::clamp(s, 0.0, length_);
  std::size_t i = 1;
  while (i + 1 < points_.size() && cumulative_[i] < s) ++i;
  const Eigen::Vector2d a = points_[i - 1], b = points_[i];
  const double seg = cumulative_[i] - cumulative_[i - 1];
  r.tangent = (b - a) / seg;
  r.point = a + (s - cumulative_[i - 1]) * r.tangent;
  r.s = s;
  return r;
}

PathPoint Path::closest(const Eigen::Vector2d& p) const {
  if (circle_) {
    const Eigen::Vector2d rel = p - centre_;
    // At the centre every point is closest: take the start.
    const double a = rel.norm() > 0 ? std::atan2(rel.y(), rel.x()) : start_angle_;
    const double s = radius_ * wrap_angle(sense_ * (a - start_angle_));
    PathPoint r = at(s);
    r.distance = (r.point - p).norm();
    return r;
  }
  PathPoint best;
  best.distance = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < points_.size(); ++i) {
    const Eigen::Vector2d a = points_[i - 1], b = points_[i];
    const double seg = cumulative_[i] - cumulative_[i - 1];
    const Eigen::Vector2d t = (b - a) / seg;
    const double u = std::clamp((p - a).dot(t), 0.0, seg);
    const Eigen::Vector2d q = a + u * t;
    const double dist = (q - p).norm();
    if (dist < best.distance) {
      best.point = q;
      best.tangent = t;
      best.s = cumulative_[i - 1] + u;
      best.distance = dist;
    }
  }
  return best;
}

PathPoint Path::look_ahead(const Eigen::Vector2d& p, double range) const {
  const PathPoint base = closest(p);
  auto finish = [&](PathPoint q) {
    q.distance = (q.point - p).norm();
    return q;
  };
  if (base.distance >= range) return base;
  if (circle_) {
    const double r = (p - centre_).norm();
    if (r == 0) return finish(at(base.s + std::numbers::pi * radius_));  // the whole circle is in range
    // Points of the circle at distance `range` from p: |p - c(phi)|^2 = r^2 + R^2 - 2 r R cos(dphi).
    const double c = (r * r + radius_ * radius_ - range * range) / (2 * r * radius_);
    const double dphi = c <= -1 ? std::numbers::pi : std::acos(std::min(1.0, c));
    return finish(at(base.s + dphi * radius_));
  }
  // Polyline: walk the segments ahead of P(k); the exit point is the larger root of
  // |a + u t - p| = range on the first segment whose far end lies outside the disc.
  std::size_t i = 1;
  while (i + 1 < points_.size() && cumulative_[i] <= base.s) ++i;
  for (; i < points_.size(); ++i) {
    const Eigen::Vector2d a = points_[i - 1], b = points_[i];
    if ((b - p).norm() <= range) continue;
    const double seg = cumulative_[i] - cumulative_[i - 1];
    const Eigen::Vector2d t = (b - a) / seg;
    const Eigen::Vector2d w = a - p;
    const double half_b = w.dot(t), cc = w.squaredNorm() - range * range;
    const double disc = std::max(0.0, half_b * half_b - cc);
    const double u = std::clamp(-half_b + std::sqrt(disc), 0.0, seg);
    return finish(at(cumulative_[i - 1] + u));
  }
  return finish(at(length_));
}

double Path::arc_between(double s0, double s1) const {
  double d = s1 - s0;
  if (circle_) {
    d = std::fmod(d, length_);
    if (d > 0.5 * length_) d -= length_;
    if (d < -0.5 * length_) d += length_;
  }
  return d;
}

}  // namespace rheo::tasks
