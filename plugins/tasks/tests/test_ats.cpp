#include "rheo_tasks/ats.hpp"
#include "rheo_tasks/math.hpp"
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

struct Fixture {
  KinematicBody body;
  TestWorld world;
  AtsParams params;
  Fixture() {
    world.body_ptr = &body;
    params.random_start = false;
  }
};

// Place the body's centroid at target + offset with the heading, via a fixed start.
std::vector<double> start_at(Fixture& f, Ats*& task, Eigen::Vector2d offset, double heading) {
  f.params.start_offset = offset;
  f.params.start_heading = heading;
  static std::unique_ptr<Ats> keep;
  keep = std::make_unique<Ats>(f.params);
  task = keep.get();
  return task->reset(1, f.world);
}

// Indices into the 15-number observation for 4 joints.
enum { kTheta = 0, kVf = 1, kVl = 2, kQ0 = 3, kW0 = 7, kD = 11, kEta = 12, kDTheta = 13, kDv = 14 };

TEST(Ats, ObservationHas15NumbersFor4Joints) {
  Ats task{AtsParams{}};
  const TaskSpec s = task.spec();
  ASSERT_EQ(s.observation.size(), 15u);
  EXPECT_EQ(s.observation.names[kD], "d");
  EXPECT_EQ(s.observation.names[kEta], "eta");
  EXPECT_EQ(s.observation.names[kDv], "dv_flow");
  ASSERT_EQ(s.action.size(), 4u);
  EXPECT_EQ(s.action.low[0], -1.0);
  EXPECT_EQ(s.max_steps, 100);
  EXPECT_TRUE(s.needs_body && s.needs_fluid);
}

TEST(Ats, TargetAheadBehindBeside) {
  // Hand computation: centroid at target + offset; d = |offset|; eta = angle of -offset minus heading.
  struct Case {
    const char* what;
    Eigen::Vector2d offset;
    double heading, d, eta;
  };
  const Case cases[] = {
      {"ahead", {-0.3, 0.0}, 0.0, 0.3, 0.0},             // target straight ahead on +x
      {"behind", {-0.3, 0.0}, pi, 0.3, -pi},             // facing away: eta = -pi (wrapped from pi)
      {"left", {0.0, -0.2}, 0.0, 0.2, pi / 2},           // target to the left (+y) of a +x heading
      {"right", {0.0, 0.2}, 0.0, 0.2, -pi / 2},          // and to the right
      {"ahead, rotated", {0.1, 0.1}, -3 * pi / 4, std::sqrt(0.02), 0.0},
  };
  for (const auto& c : cases) {
    Fixture f;
    Ats* task = nullptr;
    const auto obs = start_at(f, task, c.offset, c.heading);
    EXPECT_NEAR((f.body.centroid() - f.params.target.head<2>() - c.offset).norm(), 0.0, 1e-12) << c.what;
    EXPECT_NEAR(obs[kD], c.d, 1e-12) << c.what;
    EXPECT_NEAR(obs[kEta], c.eta, 1e-12) << c.what;
    EXPECT_NEAR(obs[kTheta], wrap_angle(c.heading), 1e-12) << c.what;
    // Reward with d: 1 / (1 + 18 d).
    const StepOutcome o = task->observe(f.world);
    EXPECT_NEAR(o.reward, 1.0 / (1.0 + 18.0 * c.d), 1e-12) << c.what;
    EXPECT_FALSE(o.terminated) << c.what;
  }
}

TEST(Ats, FlowWithAndAgainstTheHeading) {
  // Body heading +x moving at 0.1 m/s forward; flow 0.3 m/s.
  for (double flow_dir : {0.0, pi}) {
    Fixture f;
    f.world.flow_value = Flow{flow_dir, 0.3};
    Ats* task = nullptr;
    start_at(f, task, {-0.2, 0.0}, 0.0);
    f.body.set_velocity({0.1, 0.0});
    const StepOutcome o = task->observe(f.world);
    EXPECT_NEAR(o.observation[kVf], 0.1, 1e-12);
    EXPECT_NEAR(o.observation[kVl], 0.0, 1e-12);
    EXPECT_NEAR(o.observation[kDTheta], flow_dir == 0 ? 0.0 : -pi, 1e-12) << "flow toward " << flow_dir;
    EXPECT_NEAR(o.observation[kDv], 0.3 - 0.1, 1e-12);
  }
  // Heading +y, the body drifting sideways toward -x at 0.2 m/s: body-frame velocity
  // forward 0, lateral +0.2 (to the left of a +y heading is -x).
  Fixture f;
  f.world.flow_value = Flow{pi, 0.2};
  Ats* task = nullptr;
  start_at(f, task, {0.0, -0.2}, pi / 2);
  f.body.set_velocity({-0.2, 0.0});
  const StepOutcome o = task->observe(f.world);
  EXPECT_NEAR(o.observation[kVf], 0.0, 1e-12);
  EXPECT_NEAR(o.observation[kVl], 0.2, 1e-12);
  EXPECT_NEAR(o.observation[kDTheta], pi / 2, 1e-12);
  EXPECT_NEAR(o.observation[kDv], 0.0, 1e-12);
}

TEST(Ats, FlowStateNoneAndEstimatedWriteZeros) {
  for (FlowState fs : {FlowState::None, FlowState::Estimated}) {
    Fixture f;
    f.params.flow_state = fs;
    f.world.flow_value = Flow{1.0, 0.3};
    Ats* task = nullptr;
    const auto obs = start_at(f, task, {-0.2, 0.0}, 0.0);
    EXPECT_EQ(obs[kDTheta], 0.0);
    EXPECT_EQ(obs[kDv], 0.0);
    EXPECT_NEAR(obs[kD], 0.2, 1e-12);
  }
}

TEST(Ats, JointStateAndWrappedAngles) {
  Fixture f;
  Ats* task = nullptr;
  start_at(f, task, {-0.2, 0.0}, 0.0);
  f.body.raw().joint_positions = {0.1, -0.2, 0.3, 2 * pi + 0.05};
  f.body.raw().joint_velocities = {1, 2, 3, 4};
  f.body.raw().heading = 3 * pi / 2;
  const StepOutcome o = task->observe(f.world);
  EXPECT_NEAR(o.observation[kTheta], -pi / 2, 1e-12);
  EXPECT_NEAR(o.observation[kQ0 + 3], 0.05, 1e-12);
  EXPECT_NEAR(o.observation[kQ0 + 1], -0.2, 1e-15);
  EXPECT_EQ(o.observation[kW0 + 2], 3.0);
}

TEST(Ats, TerminationAndTruncation) {
  Fixture f;
  f.params.max_steps = 3;
  Ats* task = nullptr;
  start_at(f, task, {-0.2, 0.0}, 0.0);
  EXPECT_FALSE(task->observe(f.world).truncated);
  EXPECT_FALSE(task->observe(f.world).truncated);
  StepOutcome o = task->observe(f.world);
  EXPECT_TRUE(o.truncated);
  EXPECT_FALSE(o.terminated);
  // Leaving the disc: d just beyond R_B = 0.5 terminates, d just inside does not.
  start_at(f, task, {-0.2, 0.0}, 0.0);
  f.body.set_root_pose({f.params.target.x() + 0.5001 + 0.12, f.params.target.y(), 0.5}, 0.0);  // centroid 0.12 behind the root
  o = task->observe(f.world);
  EXPECT_NEAR(o.info.at("d"), 0.5001, 1e-12);
  EXPECT_TRUE(o.terminated);
  EXPECT_FALSE(o.truncated);
  f.body.set_root_pose({f.params.target.x() + 0.499 + 0.12, f.params.target.y(), 0.5}, 0.0);
  EXPECT_FALSE(task->observe(f.world).terminated);
}

TEST(Ats, ActionsAreScaledByEffortLimits) {
  Fixture f;
  Ats* task = nullptr;
  start_at(f, task, {-0.2, 0.0}, 0.0);
  const double a[] = {1.0, -0.5, 0.25, 0.0};
  task->apply_action(a, f.world);
  ASSERT_EQ(f.body.torques.size(), 4u);
  EXPECT_EQ(f.body.torques[0], 2.0);
  EXPECT_EQ(f.body.torques[1], -1.0);
  EXPECT_EQ(f.body.torques[2], 0.5);
}

TEST(Ats, RandomResetIsUniformInTheDisc) {
  // Uniform in a disc of radius R: P(r < R/2) = 1/4, mean radius 2R/3. n = 4000 draws: the
  // binomial sd of the fraction is sqrt(3/16/n) = 0.0068; 0.03 is 4.4 sd. Heading mean 0 with
  // sd pi/sqrt(3 n) = 0.029; 0.13 is 4.5 sd.
  KinematicBody body;
  TestWorld world;
  world.body_ptr = &body;
  Ats task{AtsParams{}};
  const int n = 4000;
  int inner = 0;
  double sum_r = 0, sum_h = 0;
  for (int i = 0; i < n; ++i) {
    const auto obs = task.reset(std::uint64_t(i), world);
    const double r = obs[kD];
    ASSERT_LT(r, 0.5);
    inner += r < 0.25;
    sum_r += r;
    sum_h += obs[kTheta];
  }
  EXPECT_NEAR(double(inner) / n, 0.25, 0.03);
  EXPECT_NEAR(sum_r / n, 2.0 * 0.5 / 3.0, 0.01);  // sd of the mean: 0.5 * 0.2357 / sqrt(n) = 0.0019
  EXPECT_NEAR(sum_h / n, 0.0, 0.13);
  // Same seed, same start.
  EXPECT_EQ(task.reset(9, world), task.reset(9, world));
}

TEST(Ats, RefusesABodyWithOtherJoints) {
  KinematicBody body(3);
  TestWorld world;
  world.body_ptr = &body;
  Ats task{AtsParams{}};
  EXPECT_THROW(task.reset(1, world), Error);
  TestWorld empty;
  EXPECT_THROW(task.reset(1, empty), Error);
}

}  // namespace
}  // namespace rheo::tasks

#include "rheo_tasks/flow_state.hpp"

namespace rheo::tasks {
namespace {

TEST(Ats, FlowStateHeaderMatchesTheObservation) {
  KinematicBody body;
  testing::TestWorld world;
  world.body_ptr = &body;
  world.flow_value = Flow{2.5, 0.25};
  AtsParams p;
  p.random_start = false;
  p.start_heading = -2.0;
  Ats task(p);
  task.reset(1, world);
  body.set_velocity({0.03, -0.04});
  const auto obs = task.observe(world).observation;
  const auto s = flow_state(obs, world.flow_value);
  const std::size_t i = flow_state_index(obs.size());
  EXPECT_EQ(i, 13u);
  EXPECT_EQ(s[0], obs[i]);
  EXPECT_EQ(s[1], obs[i + 1]);
  EXPECT_NEAR(s[0], wrap_angle(2.5 + 2.0), 1e-12);
  EXPECT_NEAR(s[1], 0.25 - 0.05, 1e-12);
}

}  // namespace
}  // namespace rheo::tasks
