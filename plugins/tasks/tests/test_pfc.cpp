#include "rheo_tasks/ats.hpp"
#include "rheo_tasks/math.hpp"
#include "rheo_tasks/pfc.hpp"
#include "test_body.hpp"
#include "test_world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace rheo::tasks {
namespace {

using testing::KinematicBody;
using testing::TestWorld;
constexpr double pi = std::numbers::pi;

// The paper's circle (radius 1, clockwise), here about (2, 2), starting at the leftmost point.
Path paper_circle() { return Path::circle({2, 2}, 1.0, true, pi); }

TEST(Path, CircleClosestPoint) {
  const Path c = paper_circle();
  EXPECT_NEAR(c.length(), 2 * pi, 1e-15);
  // Outside, left of the start: P = (1, 2), d = 0.2, s = 0; clockwise from the left goes up.
  PathPoint p = c.closest({0.8, 2.0});
  EXPECT_NEAR((p.point - Eigen::Vector2d(1, 2)).norm(), 0, 1e-12);
  EXPECT_NEAR(p.distance, 0.2, 1e-12);
  EXPECT_NEAR(p.s, 0.0, 1e-12);
  EXPECT_NEAR((p.tangent - Eigen::Vector2d(0, 1)).norm(), 0, 1e-12);
  // Inside, below the centre: P = (2, 1), a quarter... three quarters clockwise from the left.
  p = c.closest({2.0, 1.5});
  EXPECT_NEAR((p.point - Eigen::Vector2d(2, 1)).norm(), 0, 1e-12);
  EXPECT_NEAR(p.distance, 0.5, 1e-12);
  EXPECT_NEAR(p.s, 1.5 * pi, 1e-12);
  EXPECT_NEAR((p.tangent - Eigen::Vector2d(-1, 0)).norm(), 0, 1e-12);  // clockwise at the bottom: -x
  // Counter-clockwise: the same point is a quarter turn along, tangent +x.
  const Path ccw = Path::circle({2, 2}, 1.0, false, pi);
  p = ccw.closest({2.0, 1.5});
  EXPECT_NEAR(p.s, 0.5 * pi, 1e-12);
  EXPECT_NEAR((p.tangent - Eigen::Vector2d(1, 0)).norm(), 0, 1e-12);
}

TEST(Path, CircleLookAhead) {
  const Path c = paper_circle();
  const double re = 0.3;
  // p at distance r = 1.2 from the centre: the points at distance R_E satisfy
  // cos(dphi) = (r^2 + R^2 - R_E^2) / (2 r R) = 2.35 / 2.4; q is dphi clockwise from P.
  PathPoint q = c.look_ahead({0.8, 2.0}, re);
  const double dphi = std::acos(2.35 / 2.4);
  EXPECT_NEAR((q.point - Eigen::Vector2d(2 - std::cos(dphi), 2 + std::sin(dphi))).norm(), 0, 1e-12);
  EXPECT_NEAR(q.distance, re, 1e-12);
  EXPECT_NEAR(q.s, dphi, 1e-12);
  // On the path at the top (2, 3): the chord of length R_E ahead, clockwise (toward +x).
  q = c.look_ahead({2.0, 3.0}, re);
  const double a = std::acos(1 - re * re / 2);
  EXPECT_NEAR((q.point - Eigen::Vector2d(2 + std::sin(a), 2 + std::cos(a))).norm(), 0, 1e-12);
  EXPECT_NEAR(q.distance, re, 1e-12);
  // Farther than R_E from the path: q = P.
  q = c.look_ahead({2.0, 2.0 + 0.5}, re);
  EXPECT_NEAR((q.point - Eigen::Vector2d(2, 3)).norm(), 0, 1e-12);
  // R_E larger than the whole circle seen from p: half a circle ahead.
  q = c.look_ahead({2.0, 2.9}, 3.0);
  EXPECT_NEAR((q.point - Eigen::Vector2d(2, 1)).norm(), 0, 1e-12);
}

TEST(Path, PolylineClosestAndLookAhead) {
  const Path l = Path::polyline({{0, 0}, {1, 0}, {1, 1}});
  EXPECT_NEAR(l.length(), 2.0, 1e-15);
  PathPoint p = l.closest({0.5, 0.1});
  EXPECT_NEAR((p.point - Eigen::Vector2d(0.5, 0)).norm(), 0, 1e-15);
  EXPECT_NEAR(p.distance, 0.1, 1e-15);
  // Exit of the R_E disc on the first segment: (x - 0.5)^2 + 0.1^2 = 0.3^2.
  PathPoint q = l.look_ahead({0.5, 0.1}, 0.3);
  EXPECT_NEAR(q.point.x(), 0.5 + std::sqrt(0.08), 1e-12);
  EXPECT_NEAR(q.point.y(), 0.0, 1e-15);
  // Around the corner: the first segment's end is inside the disc, the exit is on the second.
  q = l.look_ahead({0.9, 0.1}, 0.3);
  EXPECT_NEAR(q.point.x(), 1.0, 1e-15);
  EXPECT_NEAR(q.point.y(), 0.1 + std::sqrt(0.08), 1e-12);
  EXPECT_NEAR(q.s, 1.1 + std::sqrt(0.08), 1e-12);
  // Near the end: q is the end point.
  q = l.look_ahead({1.0, 1.1}, 0.3);
  EXPECT_NEAR((q.point - Eigen::Vector2d(1, 1)).norm(), 0, 1e-15);
  EXPECT_THROW(Path::polyline({{0, 0}}), Error);
  EXPECT_THROW(Path::polyline({{0, 0}, {0, 0}}), Error);
}

struct Fixture {
  KinematicBody body;
  TestWorld world;
  Fixture() { world.body_ptr = &body; }
};

// Put the centroid at c with heading h.
void put(KinematicBody& b, Eigen::Vector2d c, double h) {
  b.set_root_pose({c.x(), c.y(), 0.5}, h);
  const Eigen::Vector2d off = b.centroid() - c;
  b.set_root_pose({c.x() - off.x(), c.y() - off.y(), 0.5}, h);
}

TEST(Pfc, ObservationIsTheAtsObservationTowardQ) {
  Fixture f;
  f.world.flow_value = Flow{0.0, 0.2};
  PfcParams pp;
  pp.path = paper_circle();
  pp.plane_z = 0.5;
  Pfc pfc(pp);
  pfc.reset(1, f.world);
  EXPECT_NEAR((f.body.centroid() - Eigen::Vector2d(1, 2)).norm(), 0, 1e-12);  // starts on the path
  put(f.body, {0.8, 2.0}, 0.3);
  f.body.set_velocity({0.05, 0.02});
  const StepOutcome o = pfc.observe(f.world);
  EXPECT_NEAR(o.info.at("cross_track"), 0.2, 1e-12);
  EXPECT_NEAR(o.reward, 1.0 / (1.0 + 18 * 0.2), 1e-12);
  // The same state through ATS with q as its target gives the same 15 numbers.
  AtsParams ap;
  ap.target = {o.info.at("q_x"), o.info.at("q_y"), 0.5};
  Ats ats(ap);
  const StepOutcome a = ats.observe(f.world);
  ASSERT_EQ(a.observation.size(), 15u);
  for (std::size_t i = 0; i < 15; ++i) EXPECT_NEAR(o.observation[i], a.observation[i], 1e-12) << i;
  EXPECT_NEAR(o.observation[11], 0.3, 1e-12);  // d to q is R_E: q is on the R_E circle
  EXPECT_EQ(pfc.spec().observation.names, ats.spec().observation.names);
  EXPECT_EQ(pfc.spec().action.low, ats.spec().action.low);
}

// An ATS policy: steer toward the target with the first joint by eta (index 12), nothing else.
struct AtsSteeringPolicy {
  std::vector<double> act(std::span<const double> obs) const {
    return {std::clamp(obs[12], -1.0, 1.0), 0.0, 0.0, 0.0};
  }
};

TEST(Pfc, AnAtsPolicyPlugsInUnchanged) {
  Fixture f;
  AtsSteeringPolicy policy;
  for (int which = 0; which < 2; ++which) {
    std::unique_ptr<Task> task;
    if (which == 0) task = std::make_unique<Ats>(AtsParams{});
    else task = std::make_unique<Pfc>(PfcParams{});
    const TaskSpec spec = task->spec();
    auto obs = task->reset(3, f.world);
    ASSERT_EQ(obs.size(), spec.observation.size());
    const auto a = policy.act(obs);
    ASSERT_EQ(a.size(), spec.action.size());
    task->apply_action(a, f.world);
    EXPECT_NEAR(f.body.torques[0], 2.0 * std::clamp(obs[12], -1.0, 1.0), 1e-12);
    EXPECT_EQ(task->observe(f.world).observation.size(), 15u);
  }
}

TEST(Pfc, MetricsCrossTrackCoverageRheotaxis) {
  Fixture f;
  f.world.flow_value = Flow{0.0, 0.2};  // flow toward +x: upstream is -x (pi)
  PfcParams p;
  p.path = paper_circle();
  p.max_steps = 1000;
  p.rheotaxis_window = 1.0;
  Pfc pfc(p);
  pfc.reset(1, f.world);
  // Swim half the circle clockwise from the start, 0.05 m outside it, every 5 degrees, 0.2 s apart,
  // then hold still facing upstream for 1 s.
  int k = 0;
  for (int deg = 5; deg <= 180; deg += 5, ++k) {
    const double a = pi - deg * pi / 180;
    f.world.time_value = 0.2 * (k + 1);
    put(f.body, Eigen::Vector2d(2, 2) + 1.05 * Eigen::Vector2d(std::cos(a), std::sin(a)), a - pi / 2);
    const StepOutcome o = pfc.observe(f.world);
    ASSERT_NEAR(o.info.at("cross_track"), 0.05, 1e-12);
    ASSERT_FALSE(o.terminated);
  }
  for (int i = 0; i < 5; ++i, ++k) {
    f.world.time_value = 0.2 * (k + 1);
    put(f.body, {3.05, 2.0}, pi);
    pfc.observe(f.world);
  }
  const auto m = pfc.episode_metrics();
  EXPECT_NEAR(m.at("mean_cross_track"), 0.05, 1e-12);
  EXPECT_NEAR(m.at("max_cross_track"), 0.05, 1e-12);
  // Half the path, to the resolution of the 1000 coverage bins (plus the end bins).
  EXPECT_NEAR(m.at("path_covered"), 0.5, 0.003);
  // The last second: the 5 held steps facing upstream (0) and the step at t_end - 1 s, the last
  // of the half circle, heading -pi/2 + ... = pi/2 - pi = -pi/2: |angle to upstream| = pi/2.
  EXPECT_NEAR(m.at("rheotaxis_angle"), (pi / 2) / 6, 1e-9);
  // Too far off the path terminates.
  put(f.body, {2.0, 2.0 + 2.5}, 0);
  EXPECT_TRUE(pfc.observe(f.world).terminated);
}

TEST(Pfc, RefusesBadPolylines) {
  EXPECT_THROW(Path::polyline({{0, 0}, {1, 1}, {1, 1}}), Error);
}

}  // namespace
}  // namespace rheo::tasks
