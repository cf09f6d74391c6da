#include "rheo_agents/open_loop.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

using namespace rheo::agents;

namespace {
rheo::TaskSpec two_joint_spec() {
  rheo::TaskSpec s;
  s.observation.low = {-1};
  s.observation.high = {1};
  s.action.low = {-2, 0};
  s.action.high = {2, 1};
  return s;
}
}  // namespace

TEST(OpenLoop, TravellingSineByHand) {
  OpenLoopParams p;
  p.amplitude = 1.0;
  p.period_steps = 4;
  p.phase_lag = std::numbers::pi / 2;
  OpenLoop agent(p);
  agent.setup(two_joint_spec());
  agent.reset(1);
  const std::vector<double> obs{0.0};
  agent.begin_episode(obs);
  // a_j(k) = mid + half sin(2 pi k / 4 - j pi / 2); joint 0 in [-2, 2], joint 1 in [0, 1].
  const double expected[4][2] = {{0.0, 0.0}, {2.0, 0.5}, {0.0, 1.0}, {-2.0, 0.5}};
  for (int k = 0; k < 4; ++k) {
    const auto a = agent.act(obs, true);
    EXPECT_NEAR(a[0], expected[k][0], 1e-12) << k;
    EXPECT_NEAR(a[1], expected[k][1], 1e-12) << k;
  }
  agent.begin_episode(obs);  // a new episode restarts the wave
  EXPECT_NEAR(agent.act(obs, false)[0], 0.0, 1e-12);
}

TEST(OpenLoop, OffsetClampsToBoundsAndSaveLoadResumesThePhase) {
  OpenLoopParams p;
  p.amplitude = 0.9;
  p.offset = 0.5;
  p.period_steps = 7;
  OpenLoop agent(p), other(p);
  agent.setup(two_joint_spec());
  other.setup(two_joint_spec());
  const std::vector<double> obs{0.0};
  agent.begin_episode(obs);
  for (int k = 0; k < 10; ++k) {
    const auto a = agent.act(obs, true);
    EXPECT_LE(a[0], 2.0);
    EXPECT_GE(a[0], -2.0);
    EXPECT_LE(a[1], 1.0);
    EXPECT_GE(a[1], 0.0);
  }
  const auto dir = std::filesystem::temp_directory_path() / ("rheo_open_loop_" + std::to_string(::getpid()));
  agent.save(dir);
  other.load(dir);
  EXPECT_EQ(agent.act(obs, true), other.act(obs, true));
  std::filesystem::remove_all(dir);
}

TEST(OpenLoop, RefusesMismatchedJointAmplitudes) {
  OpenLoopParams p;
  p.joint_amplitudes = {0.5, 0.5, 0.5};
  OpenLoop agent(p);
  EXPECT_THROW(agent.setup(two_joint_spec()), rheo::Error);
}
