// Paths for path following (PFC): a circle or a polyline in the x-y plane, parameterised by arc
// length s from its start in the direction of travel.
#pragma once

#include <Eigen/Core>

#include <vector>

namespace rheo::tasks {

struct PathPoint {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  Eigen::Vector2d tangent = Eigen::Vector2d::UnitX();  // unit, in the direction of travel
  double s = 0;                                        // arc length from the start, m
  double distance = 0;                                 // from the query point, m
};

class Path {
 public:
  // Circle of `radius` about `centre`, travelled clockwise (the paper) or counter-clockwise,
  // starting at polar angle `start_angle`.
  static Path circle(const Eigen::Vector2d& centre, double radius, bool clockwise, double start_angle);
  // Open polyline through `points` (at least 2, consecutive points distinct).
  static Path polyline(std::vector<Eigen::Vector2d> points);

  double length() const { return length_; }
  bool closed() const { return circle_; }

  PathPoint at(double s) const;  // s wrapped on a circle, clamped on a polyline

  // P(k): the path point closest to p (distance = the cross-track error d(k)).
  PathPoint closest(const Eigen::Vector2d& p) const;

  // q: walking forward along the path from P(k) = closest(p), the last point before the path first
  // leaves the disc of radius `range` (R_E) about p: the farthest point ahead the robot can see.
  // P(k) itself when d(k) >= range; the path's end on a polyline; at most half a circle ahead.
  PathPoint look_ahead(const Eigen::Vector2d& p, double range) const;

  // Signed arc distance from s0 to s1 along the direction of travel (on a circle the shorter way).
  double arc_between(double s0, double s1) const;

 private:
  bool circle_ = false;
  Eigen::Vector2d centre_ = Eigen::Vector2d::Zero();
  double radius_ = 0, start_angle_ = 0, sense_ = -1;  // sense: -1 clockwise, +1 counter-clockwise
  std::vector<Eigen::Vector2d> points_;
  std::vector<double> cumulative_;  // arc length at each vertex
  double length_ = 0;
};

}  // namespace rheo::tasks
