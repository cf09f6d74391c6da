#include "rheo_agents/estimated_flow_controller.hpp"

#include <rheo_tasks/fish_observation.hpp>

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

namespace fs = std::filesystem;
using namespace rheo::agents;

namespace {

constexpr double kPi = std::numbers::pi;

// A sac checkpoint for the fish observation (15 numbers, 4 joints) and a flow estimator trained
// briefly on its replay buffer: what the controller loads. Quality is irrelevant here.
struct Fixture {
  fs::path dir = fs::temp_directory_path() / ("rheo_efc_" + std::to_string(::getpid()));
  rheo::TaskSpec spec;
  Fixture() {
    fs::remove_all(dir);
    spec.observation = rheo::tasks::fish_observation_box(4);
    spec.action = rheo::tasks::fish_action_box(4);
    SacParams sp;
    sp.hidden_sizes = {16};
    sp.replay_size = 2000;
    sp.warmup_steps = 1 << 30;
    rheo::Context ctx;
    Sac sac(sp, ctx);
    sac.setup(spec);
    sac.reset(2);
    Rng rng(6);
    for (int e = 0; e < 10; ++e)
      for (int k = 0; k < 20; ++k) {
        std::vector<double> o(15), n(15);
        for (auto& x : o) x = rng.uniform(-1, 1);
        for (auto& x : n) x = rng.uniform(-1, 1);
        const auto a = sac.act(o, true);
        sac.observe(rheo::Transition{o, a, 0.0, n, false, k == 19, rheo::Flow{rng.uniform(-3, 3), 0.2}});
      }
    sac.save(dir / "fic");
    FlowEstimatorParams fp;
    fp.checkpoint = (dir / "fic").string();
    fp.hidden_sizes = {16};
    fp.epochs = 2;
    FlowEstimator fce(fp, rheo::Config("agent", {}), ctx);
    fce.train_offline();
    fce.save(dir / "fce");
  }
  ~Fixture() { fs::remove_all(dir); }
  EstimatedFlowControllerParams params() const {
    EstimatedFlowControllerParams p;
    p.controller = (dir / "fic").string();
    p.estimator = (dir / "fce").string();
    p.prior = rheo::Flow{0.3, 0.05};
    return p;
  }
};

std::vector<double> observation(Rng& rng) {
  std::vector<double> o(15);
  for (auto& x : o) x = rng.uniform(-1, 1);
  o[13] = o[14] = 0;  // flow_state = "estimated": s_flow slots zero
  return o;
}

}  // namespace

TEST(EstimatedFlowController, FlowStateIsTheTasksFormula) {
  // Against plugins/tasks' own observation code for constructed states: flow with, against and
  // across the heading, at rest and moving.
  const double headings[] = {0.0, kPi / 2, -2.5, 3.0};
  const Eigen::Vector2d velocities[] = {{0, 0}, {0.2, 0.0}, {-0.1, 0.3}};
  const rheo::Flow flows[] = {{0.0, 0.3}, {kPi, 0.2}, {-kPi / 2, 0.1}, {2.9, 0.0}};
  for (double h : headings)
    for (const auto& v : velocities)
      for (const auto& f : flows) {
        rheo::tasks::RobotState r;
        r.heading = h;
        r.velocity = v;
        r.joint_positions.assign(4, 0.1);
        r.joint_velocities.assign(4, 0.0);
        const auto oracle = rheo::tasks::fish_observation(r, {1, 1}, f, rheo::tasks::FlowState::Oracle).values;
        const auto mine = fish_flow_state(oracle, f);
        EXPECT_NEAR(mine[0], oracle[13], 1e-12);
        EXPECT_NEAR(mine[1], oracle[14], 1e-12);
      }
}

TEST(EstimatedFlowController, UsesThePriorUntilHistoryExistsThenTheEstimate) {
  Fixture fx;
  EstimatedFlowController c(fx.params(), rheo::Config("agent", {}));
  c.setup(fx.spec);
  c.reset(1);
  const auto actor = load_sac_actor(fx.dir / "fic");
  const auto fce = FlowEstimatorModel::load(fx.dir / "fce" / "estimator.npz");
  Rng rng(9), unused(0);
  std::vector<std::vector<double>> obs, acts;
  auto fed = [&](const std::vector<double>& o, const rheo::Flow& mu) {
    auto x = o;
    const auto s = fish_flow_state(o, mu);
    x[13] = s[0];
    x[14] = s[1];
    return actor.act(x, false, unused);
  };
  obs.push_back(observation(rng));
  c.begin_episode(obs.back());
  for (int k = 0; k < 8; ++k) {
    if (k > 0) obs.push_back(observation(rng));
    const rheo::Flow previous = c.last_estimate();
    const auto a = c.act(obs[std::size_t(k)], false);
    if (k < 4) {  // fewer than n = 4 earlier steps: the prior flow
      EXPECT_EQ(c.last_estimate().direction, 0.3);
      EXPECT_EQ(c.last_estimate().speed, 0.05);
      EXPECT_EQ(a, fed(obs.back(), rheo::Flow{0.3, 0.05}));
    } else {
      // Eq. (6): window (s_{k-4}, a_{k-4}) .. (s_{k-1}, a_{k-1}) without s_flow, then the
      // tentative a_k taken with the previous estimate; the final action uses the new estimate.
      std::vector<float> row;
      for (std::size_t m = std::size_t(k) - 4; m < std::size_t(k); ++m) {
        row.insert(row.end(), obs[m].begin(), obs[m].begin() + 13);
        for (double v : acts[m]) row.push_back(float(v));  // fish actions are already in [-1, 1]
      }
      for (double v : fed(obs.back(), previous)) row.push_back(float(v));
      const auto mu = fce.estimate(row);
      EXPECT_EQ(c.last_estimate().direction, mu.direction) << k;
      EXPECT_EQ(c.last_estimate().speed, mu.speed) << k;
      EXPECT_EQ(a, fed(obs.back(), mu)) << k;
    }
    acts.push_back(a);
  }
}

TEST(EstimatedFlowController, SaveLoadMidEpisodeContinuesExactly) {
  Fixture fx;
  EstimatedFlowController a(fx.params(), rheo::Config("agent", {})), b(fx.params(), rheo::Config("agent", {}));
  a.setup(fx.spec);
  b.setup(fx.spec);
  a.reset(5);
  b.reset(6);
  Rng rng(10);
  std::vector<std::vector<double>> obs;
  for (int k = 0; k < 12; ++k) obs.push_back(observation(rng));
  a.begin_episode(obs[0]);
  for (int k = 0; k < 6; ++k) a.act(obs[std::size_t(k)], true);
  a.save(fx.dir / "efc");
  b.load(fx.dir / "efc");
  for (int k = 6; k < 12; ++k) EXPECT_EQ(a.act(obs[std::size_t(k)], true), b.act(obs[std::size_t(k)], true)) << k;
}

TEST(EstimatedFlowController, MissingCheckpointsNameTheKey) {
  rheo::Config c("agent", {"scene.toml", 7, 1});
  c.set("controller", std::string("/nonexistent/fic"), {"scene.toml", 8, 14});
  EstimatedFlowControllerParams p;
  p.controller = "/nonexistent/fic";
  p.estimator = "/nonexistent/fce";
  try {
    EstimatedFlowController ctl(p, c);
    FAIL();
  } catch (const rheo::ConfigError& e) {
    EXPECT_EQ(e.key(), "agent.controller");
    EXPECT_NE(std::string(e.what()).find("scene.toml:8:14"), std::string::npos) << e.what();
  }
}
