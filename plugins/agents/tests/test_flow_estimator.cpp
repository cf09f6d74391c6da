#include "rheo_agents/flow_estimator.hpp"
#include "rheo_agents/sac.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <numbers>

namespace fs = std::filesystem;
using namespace rheo::agents;

namespace {

constexpr double kPi = std::numbers::pi;

// A synthetic swimmer with a known flow relation: the velocity it observes after an action is
// v_{k+1} = 0.2 a_k + u_flow + noise (sigma 0.005 m/s per component), u_flow = v (cos theta, sin theta).
// Observation: [theta_robot (0), vx, vy, s_flow(2) = oracle values that must NOT be used].
// With history n = 4 the window holds three (a_{j-1}, v_j) pairs, so the flow is recoverable.
ReplayBuffer synthetic_replay(int episodes, int steps, bool discrete_directions, std::uint64_t seed) {
  ReplayBuffer r(static_cast<std::size_t>(episodes * steps), 5, 2);
  Rng rng(seed);
  for (int e = 0; e < episodes; ++e) {
    double dir, speed;
    if (discrete_directions) {  // the paper's training set
      dir = double(rng.index(4)) * kPi / 2;
      speed = 0.1 * double(1 + rng.index(3));
    } else {
      dir = rng.uniform(-kPi, kPi);
      speed = rng.uniform(0.1, 0.3);
    }
    const double fx = speed * std::cos(dir), fy = speed * std::sin(dir);
    std::vector<double> obs{0, 0, 0, 0, 0};
    for (int k = 0; k < steps; ++k) {
      std::vector<double> a{rng.uniform(-1, 1), rng.uniform(-1, 1)};
      std::vector<double> next{0, 0.2 * a[0] + fx + 0.005 * rng.normal(), 0.2 * a[1] + fy + 0.005 * rng.normal(),
                               dir - 0.0, speed};
      obs[3] = dir;
      obs[4] = speed;  // oracle s_flow: left out by flow_entries = 2
      r.add(obs.data(), a.data(), 0.0, next.data(), false, k + 1 == steps, dir, speed, k);
      obs = next;
    }
  }
  return r;
}

FlowEstimatorParams test_params(FlowOutput out) {
  FlowEstimatorParams p;
  p.output = out;
  p.epochs = 40;  // enough for a smooth relation; keeps the test at a few seconds
  return p;
}

}  // namespace

TEST(FlowEstimator, DatasetWindowsFollowEquationSix) {
  ReplayBuffer r(100, 3, 1);
  for (int k = 0; k < 6; ++k) {  // one episode: obs = [k, 10k, flow], action = [-k]
    std::vector<double> o{double(k), 10.0 * k, 9.0}, a{-double(k)};
    r.add(o.data(), a.data(), 0, o.data(), false, false, 1.0, 0.2, k);
  }
  const auto d = make_flow_dataset(r, 2, 2, 100);
  // Windows exist for k = 2..5; each row: (s_{k-2}, a_{k-2}), (s_{k-1}, a_{k-1}), a_k.
  ASSERT_EQ(d.rows, 4);
  ASSERT_EQ(d.width, 2 * (2 + 1) + 1);
  const std::vector<float> first{0, 0, 0, 1, 10, -1, -2};
  EXPECT_EQ(std::vector<float>(d.inputs.begin(), d.inputs.begin() + 7), first);
  EXPECT_FLOAT_EQ(d.flow_direction[0], 1.0f);
  EXPECT_FLOAT_EQ(d.flow_speed[0], 0.2f);
  // K = 3 keeps the latest three transitions only: windows at k = 3, 4, 5.
  EXPECT_EQ(make_flow_dataset(r, 2, 2, 3).rows, 3);
}

TEST(FlowEstimator, RecoversAKnownRelationFromASacCheckpoint) {
  // The path of the paper: a sac checkpoint's replay buffer -> train_offline() -> held-out error.
  // 120 episodes x 100 steps; the estimator sees the latest K = 10000 transitions.
  const auto replay = synthetic_replay(120, 100, false, 17);
  const auto dir = fs::temp_directory_path() / ("rheo_fce_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  {
    SacParams sp;
    sp.hidden_sizes = {8};
    sp.replay_size = 12000;
    sp.warmup_steps = 1 << 30;
    rheo::Context ctx;
    Sac sac(sp, ctx);
    rheo::TaskSpec spec;
    spec.observation.low.assign(5, -1);
    spec.observation.high.assign(5, 1);
    spec.action.low.assign(2, -1);
    spec.action.high.assign(2, 1);
    sac.setup(spec);
    for (std::size_t i = 0; i < replay.size(); ++i) {
      const std::size_t s = replay.slot(i);
      std::vector<double> o(replay.obs(s), replay.obs(s) + 5), n(replay.next_obs(s), replay.next_obs(s) + 5);
      std::vector<double> a(replay.action(s), replay.action(s) + 2);
      sac.observe(rheo::Transition{o, a, 0.0, n, false, replay.truncated(s) > 0,
                                   rheo::Flow{replay.flow_direction(s), replay.flow_speed(s)}});
    }
    sac.save(dir / "fic");
  }
  FlowEstimatorParams p = test_params(FlowOutput::Cartesian);
  p.checkpoint = (dir / "fic").string();
  rheo::Context ctx;
  FlowEstimator fce(p, rheo::Config("agent", {}), ctx);
  fce.reset(3);
  const auto m = fce.train_offline();
  for (const auto& [k, v] : m) std::cout << "  " << k << " = " << v << "\n";
  // Noise floor: three velocity samples of sigma 0.005 per component -> ~0.003 m/s; the bounds
  // allow 3x that for fitting error. 0.01 m/s at speeds 0.1-0.3 m/s is at most ~6 degrees; the
  // mean angle error stays well under 4 degrees.
  EXPECT_LT(m.at("heldout_speed_error_mps"), 0.01);
  EXPECT_LT(m.at("heldout_direction_error_deg"), 4.0);
  EXPECT_GT(m.at("heldout_samples"), 1000);
  EXPECT_LE(m.at("train_samples") + m.at("heldout_samples"), 10000);

  // Saved and reloaded, the model gives the same estimates.
  fce.save(dir / "fce");
  FlowEstimator again(p, rheo::Config("agent", {}), ctx);
  again.load(dir / "fce");
  const auto d = make_flow_dataset(replay, 4, 3, 50);
  const auto x = torch::from_blob(const_cast<float*>(d.inputs.data()), {d.rows, d.width}, torch::kFloat32);
  const auto e1 = fce.model().estimate(x), e2 = again.model().estimate(x);
  for (std::size_t i = 0; i < e1.size(); ++i) {
    EXPECT_EQ(e1[i].direction, e2[i].direction);
    EXPECT_EQ(e1[i].speed, e2[i].speed);
  }
  fs::remove_all(dir);
}

TEST(FlowEstimator, AngleSpeedOutputOnThePapersFlowSet) {
  // Directions {0, pi/2, pi, 3pi/2}, speeds {0.1, 0.2, 0.3}: the paper's [theta, v] output.
  // Same noise floor as above; the direction classes are 90 degrees apart, 5 degrees is tight.
  const auto replay = synthetic_replay(120, 100, true, 23);
  rheo::Context ctx;
  FlowEstimator fce(test_params(FlowOutput::AngleSpeed), rheo::Config("agent", {}), ctx);
  fce.reset(4);
  const auto m = fce.train_on(replay);
  for (const auto& [k, v] : m) std::cout << "  " << k << " = " << v << "\n";
  EXPECT_LT(m.at("heldout_speed_error_mps"), 0.01);
  EXPECT_LT(m.at("heldout_direction_error_deg"), 5.0);
}

TEST(FlowEstimator, HasNoPolicyAndNeedsACheckpoint) {
  rheo::Context ctx;
  FlowEstimator fce(FlowEstimatorParams{}, rheo::Config("agent", {}), ctx);
  EXPECT_FALSE(fce.has_policy());
  const std::vector<double> obs{0.0};
  EXPECT_THROW(fce.act(obs, false), rheo::Error);
  EXPECT_THROW(fce.train_offline(), rheo::ConfigError);
  const auto dir = fs::temp_directory_path() / ("rheo_fce_untrained_" + std::to_string(::getpid()));
  fce.save(dir);  // untrained: a marker, loadable, and refused by the controller
  FlowEstimator other(FlowEstimatorParams{}, rheo::Config("agent", {}), ctx);
  other.load(dir);
  EXPECT_FALSE(other.trained());
  fs::remove_all(dir);
}
