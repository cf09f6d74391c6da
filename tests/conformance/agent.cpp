// Agents: setup on a task spec, actions within bounds and finite, reset(seed) twice giving the
// identical actions (deterministic and exploring), observe() metrics finite, and a save/load
// round trip that reproduces the deterministic actions.
#include "conformance.hpp"

#include <cmath>
#include <fstream>
#include <iostream>

namespace rheo::conformance {
namespace {

// Two task shapes agents meet: a Pendulum-like one (3 observations, 1 action in [-2, 2]) and an
// ATS-like one (15 observations, 4 normalised actions). An agent that refuses the first (e.g.
// one sized for the swimming tasks) is tried on the second.
std::vector<TaskSpec> candidate_specs() {
  TaskSpec pendulum;
  pendulum.observation = Box{{-1, -1, -8}, {1, 1, 8}, {"cos", "sin", "omega"}};
  pendulum.action = Box{{-2}, {2}, {"torque"}};
  pendulum.max_steps = 200;
  TaskSpec ats;
  ats.observation.low.assign(15, -10.0);
  ats.observation.high.assign(15, 10.0);
  ats.action = Box{{-1, -1, -1, -1}, {1, 1, 1, 1}, {}};
  ats.needs_body = ats.needs_fluid = true;
  ats.max_steps = 100;
  return {pendulum, ats};
}

std::vector<double> observation_for(const TaskSpec& spec, int k) {
  std::vector<double> o(spec.observation.size());
  for (std::size_t i = 0; i < o.size(); ++i) {
    const double lo = spec.observation.low[i], hi = spec.observation.high[i];
    o[i] = lo + (hi - lo) * (0.5 + 0.3 * std::cos(0.9 * k + 0.4 * double(i)));
  }
  return o;
}

class AgentConformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string why;
    config_ = default_config(plugin(GetParam()), {}, why);
    if (!config_) GTEST_SKIP() << why;
    std::string refusals;
    for (const auto& spec : candidate_specs()) {
      auto agent = make();
      try {
        agent->setup(spec);
      } catch (const Error& e) {
        refusals += std::string("\n  ") + e.what();
        continue;
      }
      agent_ = std::move(agent);
      spec_ = spec;
      break;
    }
    ASSERT_NE(agent_, nullptr) << "the agent accepted none of the test task specs:" << refusals;
  }

  std::unique_ptr<Agent> make() { return plugin(GetParam()).make<Agent>(*config_, test_context()); }

  // reset(seed), an episode of kSteps transitions; returns every action taken, in order.
  std::vector<double> episode(Agent& agent, std::uint64_t seed, bool with_observe) {
    std::vector<double> actions;
    agent.reset(seed);
    auto observation = observation_for(spec_, 0);
    agent.begin_episode(observation);
    for (int k = 0; k < kSteps; ++k) {
      for (bool explore : {false, true}) {
        const auto a = agent.act(observation, explore);
        EXPECT_EQ(a.size(), spec_.action.size());
        for (std::size_t j = 0; j < a.size() && j < spec_.action.size(); ++j) {
          EXPECT_TRUE(std::isfinite(a[j]));
          EXPECT_GE(a[j], spec_.action.low[j]) << "action " << j << " below its bound";
          EXPECT_LE(a[j], spec_.action.high[j]) << "action " << j << " above its bound";
        }
        actions.insert(actions.end(), a.begin(), a.end());
      }
      if (!with_observe) continue;
      const auto next = observation_for(spec_, k + 1);
      const auto a = agent.act(observation, true);
      Transition t{observation, a, 0.1 * k, next, false, k + 1 == kSteps, Flow{0.2, 0.05}};
      for (const auto& [name, value] : agent.observe(t)) EXPECT_TRUE(std::isfinite(value)) << "metric " << name;
      observation = next;
    }
    return actions;
  }

  static constexpr int kSteps = 5;
  std::optional<Config> config_;
  std::unique_ptr<Agent> agent_;
  TaskSpec spec_;
};

TEST_P(AgentConformance, ResetTwiceGivesIdenticalActions) {
  if (!agent_->has_policy()) GTEST_SKIP() << "'" << GetParam() << "' has no policy (has_policy() is false): no actions to check";
  const auto first = episode(*agent_, 99, true);
  const auto second = episode(*agent_, 99, true);
  ASSERT_EQ(first.size(), second.size());
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(first[i], second[i]) << "action element " << i;
}

TEST_P(AgentConformance, SaveLoadRoundTripReproducesActions) {
  TempDir dir("agent");
  const auto checkpoint = dir.path() / "checkpoint";
  std::filesystem::create_directories(checkpoint);
  if (agent_->has_policy()) (void)episode(*agent_, 5, true);
  else agent_->reset(5);
  agent_->save(checkpoint);
  auto restored = make();
  restored->setup(spec_);
  restored->reset(1234);  // a different seed: load must replace every piece of state
  restored->load(checkpoint);
  if (!agent_->has_policy()) {
    // No actions to compare: the reloaded agent saves again and the checkpoint has the same files.
    const auto again = dir.path() / "again";
    std::filesystem::create_directories(again);
    restored->save(again);
    std::size_t files = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(checkpoint)) {
      if (!e.is_regular_file()) continue;
      ++files;
      EXPECT_TRUE(std::filesystem::exists(again / std::filesystem::relative(e.path(), checkpoint))) << e.path();
    }
    EXPECT_GT(files, 0u) << "save() wrote nothing";
    return;
  }
  for (int k = 0; k < 3; ++k) {
    const auto o = observation_for(spec_, 10 + k);
    EXPECT_EQ(agent_->act(o, false), restored->act(o, false)) << "deterministic action " << k << " after load()";
  }
}

INSTANTIATE_TEST_SUITE_P(Plugins, AgentConformance, ::testing::ValuesIn(selection().agents), param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(AgentConformance);

}  // namespace
}  // namespace rheo::conformance
