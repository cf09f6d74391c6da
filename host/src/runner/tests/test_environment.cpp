#include "environment.hpp"
#include "fakes.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#ifdef RHEO_HAVE_TASKS
#include "rheo_tasks/pendulum.hpp"
#endif

#include <cmath>
#include <set>

namespace rheo::host {
namespace {

using namespace testing;

TEST(Environment, OneControlStepRunsTheSimulationStepsInOrder) {
  CallLog log;
  FakeBody body(log);
  FakeFluid fluid(log, 0.004);
  FakeCoupler coupler(log);
  FakeTask task(log, true, true, 100);
  Environment env(task, &body, &fluid, &coupler, 0.2);
  EXPECT_EQ(env.substeps(), 50);  // 0.2 s / 0.004 s, the paper's 50 simulation steps per action
  EXPECT_EQ(coupler.attached, 1u);

  log.clear();
  env.reset(7, Flow{1.5, 0.2});
  EXPECT_EQ(fluid.flow().speed, 0.2);
  EXPECT_EQ(env.flow().direction, 1.5);
  const CallLog expected_reset = {"fluid.set_flow", "fluid.reset", "body.reset", "coupler.reset",
                                  "task.reset", "body.set_root_pose", "body.update_markers"};
  EXPECT_EQ(log, expected_reset);

  log.clear();
  const double a[] = {0.5};
  const StepOutcome out = env.step(a);
  ASSERT_EQ(log.size(), 1u + 50u * 5u + 2u);
  EXPECT_EQ(log.front(), "task.apply_action");
  for (int k = 0; k < 50; ++k) {
    const CallLog one(log.begin() + 1 + 5 * k, log.begin() + 6 + 5 * k);
    const CallLog want = {"task.substep", "body.update_markers", "coupler.exchange", "fluid.step", "body.step"};
    EXPECT_EQ(one, want) << "simulation step " << k;
  }
  EXPECT_EQ(log[log.size() - 2], "fluid.check_health");
  EXPECT_EQ(log.back(), "task.observe");
  EXPECT_DOUBLE_EQ(body.last_dt, 0.004);
  EXPECT_NEAR(out.observation[1], 0.2, 1e-12);  // the task saw t after 50 steps of 4 ms
  EXPECT_NEAR(env.time(), 0.2, 1e-12);
}

TEST(Environment, ClipsActionsAndTruncatesAtMaxSteps) {
  CallLog log;
  FakeTask task(log, false, false, 3);
  Environment env(task, nullptr, nullptr, nullptr, 0.1);
  EXPECT_EQ(env.substeps(), 1);
  env.reset(1, {});
  const double big[] = {5.0};
  StepOutcome o = env.step(big);
  EXPECT_EQ(o.observation[0], 1.0);  // clipped to the action bound
  EXPECT_FALSE(o.truncated);
  o = env.step(big);
  EXPECT_FALSE(o.truncated);
  o = env.step(big);
  EXPECT_TRUE(o.truncated);  // the task did not say so; the environment enforces max_steps
  EXPECT_TRUE(env.episode_over());
  EXPECT_THROW(env.step(big), Error);  // Gymnasium: reset before stepping again
  env.reset(2, {});
  EXPECT_NO_THROW(env.step(big));
}

TEST(Environment, TerminationIsNotTruncation) {
  CallLog log;
  FakeTask task(log, false, false, 1);
  task.terminate_when_positive = true;
  Environment env(task, nullptr, nullptr, nullptr, 0.1);
  env.reset(1, {});
  const double a[] = {0.5};
  const StepOutcome o = env.step(a);
  EXPECT_TRUE(o.terminated);
  EXPECT_FALSE(o.truncated);  // terminated at the last step: not also truncated
}

TEST(Environment, RefusesBadActionsAndReportsDivergence) {
  CallLog log;
  FakeBody body(log);
  FakeFluid fluid(log, 0.004);
  FakeCoupler coupler(log);
  FakeTask task(log, true, true, 100);
  Environment env(task, &body, &fluid, &coupler, 0.2);
  env.reset(1, {});
  const double two[] = {0.1, 0.2};
  EXPECT_THROW(env.step(two), Error);
  const double nan[] = {std::nan("")};
  EXPECT_THROW(env.step(nan), Error);
  fluid.fail_health = true;
  const double ok[] = {0.1};
  EXPECT_THROW(env.step(ok), DivergenceError);
  fluid.fail_health = false;
  task.nan_reward = true;
  EXPECT_THROW(env.step(ok), DivergenceError);
}

TEST(Environment, RefusesInconsistentScenes) {
  CallLog log;
  FakeBody body(log);
  FakeFluid fluid(log, 0.004);
  FakeCoupler coupler(log);
  FakeTask needs_body(log, true, false, 10), needs_fluid(log, true, true, 10);
  EXPECT_THROW(Environment(needs_body, nullptr, nullptr, nullptr, 0.2), Error);
  EXPECT_THROW(Environment(needs_fluid, &body, nullptr, nullptr, 0.2), Error);
  EXPECT_THROW(Environment(needs_fluid, &body, &fluid, nullptr, 0.2), Error);  // no coupler
  try {
    Environment(needs_fluid, &body, &fluid, &coupler, 0.201);
    FAIL() << "a control_dt that is not a multiple of the fluid's dt was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a whole multiple"), std::string::npos) << e.what();
  }
}

TEST(Environment, SeedsAreDerivedDeterministicallyAndDistinct) {
  CallLog log;
  FakeBody body(log);
  FakeFluid fluid(log, 0.004);
  FakeCoupler coupler(log);
  FakeTask task(log, true, true, 100);
  Environment env(task, &body, &fluid, &coupler, 0.2);
  env.reset(11, {});
  const std::set<std::uint64_t> seeds = {fluid.seed_, body.seed_, task.seed_};
  EXPECT_EQ(seeds.size(), 3u);
  const auto t = task.seed_;
  env.reset(11, {});
  EXPECT_EQ(task.seed_, t);
  env.reset(12, {});
  EXPECT_NE(task.seed_, t);
  EXPECT_EQ(derive_seed(1, 2), derive_seed(1, 2));
  EXPECT_NE(derive_seed(1, 2), derive_seed(2, 1));
  EXPECT_EQ(substeps_for(0.2, 0.004), 50);
  EXPECT_FALSE(substeps_for(0.2, 0.003).has_value());
}

#ifdef RHEO_HAVE_TASKS
TEST(Environment, PendulumRunsOnItsOwnTimeStep) {
  tasks::Pendulum task{tasks::PendulumParams{}};
  Environment env(task, nullptr, nullptr, nullptr, 0.2);
  EXPECT_DOUBLE_EQ(env.control_dt(), 0.05);  // the task's dt, not [run].control_dt
  env.reset(5, {});
  const double u[] = {1.0};
  int steps = 0;
  StepOutcome o;
  do {
    o = env.step(u);
    ++steps;
  } while (!o.truncated && !o.terminated);
  EXPECT_EQ(steps, 200);
  EXPECT_NEAR(env.time(), 10.0, 1e-9);
}
#endif

}  // namespace
}  // namespace rheo::host
