// run_scene end to end on in-process plugins: the pendulum task, a deterministic learning test
// agent, and a task that diverges. The scene is assembled by hand (no TOML, no plugin loading).
#include "environment.hpp"
#include "runner.hpp"
#include "scene.hpp"

#include "rheo_tasks/pendulum.hpp"

#include <rheo/errors.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include <unistd.h>

namespace fs = std::filesystem;

namespace rheo::host {
namespace {

Config defaults(const std::string& section, const Schema& schema, const std::map<std::string, Value>& overrides = {}) {
  Config c(section, SourceLocation{"test.toml", 1, 1});
  for (const auto& p : schema.params())
    if (p.default_value) c.set(p.name, *p.default_value, SourceLocation{"test.toml", 1, 1});
  for (const auto& [k, v] : overrides) c.set(k, v, SourceLocation{"test.toml", 2, 1});
  return c;
}

// A deterministic "learner": its action is a sine whose phase it shifts with every reward, plus
// exploration noise from its own RNG. Its whole state (phase, counter, RNG) is checkpointed.
int g_crash_after_observes = -1;  // >= 0: throw (a simulated crash) after that many observe() calls

class SineAgent : public Agent {
 public:
  void setup(const TaskSpec& spec) override { high_ = spec.action.high.at(0); }
  void reset(std::uint64_t seed) override {
    rng_.seed(seed);
    phase_ = 0;
    count_ = 0;
  }
  std::vector<double> act(std::span<const double> obs, bool explore) override {
    double a = high_ * std::sin(phase_ + 0.3 * obs[2]);
    if (explore) a += 0.1 * (double(rng_() >> 11) * 0x1.0p-53 - 0.5);
    return {a};
  }
  std::map<std::string, double> observe(const Transition& t) override {
    if (g_crash_after_observes >= 0 && count_ >= g_crash_after_observes) throw std::runtime_error("simulated crash");
    phase_ += 1e-3 * t.reward;
    ++count_;
    return {{"phase", phase_}};
  }
  std::map<std::string, double> train_offline() override { return {{"held_out_error", 0.25}}; }
  void save(const fs::path& dir) const override {
    std::ofstream out(dir / "state.txt");
    out.precision(17);
    out << phase_ << ' ' << count_ << '\n' << rng_;
  }
  void load(const fs::path& dir) override {
    std::ifstream in(dir / "state.txt");
    if (!in) throw Error("SineAgent: no state in " + dir.string());
    in >> phase_ >> count_ >> rng_;
  }
  double phase_ = 0;
  int count_ = 0;

 private:
  double high_ = 1;
  std::mt19937_64 rng_;
};

// A pendulum that diverges at control step 3 of every second episode (the 2nd, 4th, ...).
class DivergingPendulum : public tasks::Pendulum {
 public:
  DivergingPendulum() : Pendulum(tasks::PendulumParams{}) {}
  std::vector<double> reset(std::uint64_t seed, World& w) override {
    odd_ = resets_++ % 2 == 1;
    steps_ = 0;
    return Pendulum::reset(seed, w);
  }
  StepOutcome observe(World& w) override {
    if (odd_ && ++steps_ == 3) throw DivergenceError("test: diverged on purpose");
    return Pendulum::observe(w);
  }

 private:
  bool odd_ = false;
  int steps_ = 0;
  int resets_ = 0;
};

class NullLogger : public Logger {
 public:
  void info(const std::string& m) override { lines.push_back(m); }
  void warn(const std::string& m) override { lines.push_back("warning: " + m); }
  std::vector<std::string> lines;
};

struct TestScene {
  PluginInfo task_info, agent_info;
  ResolvedScene scene;

  explicit TestScene(std::map<std::string, Value> run, bool with_agent = true, bool diverging = false) {
    task_info = PluginInfo{"pendulum", "", tasks::Pendulum::schema(), Factory{}, {}};
    if (diverging)
      task_info.factory = FactoryOf<Task>([](const Config&, const Context&) { return std::make_unique<DivergingPendulum>(); });
    else
      task_info.factory = FactoryOf<Task>([](const Config& c, const Context&) { return std::make_unique<tasks::Pendulum>(c); });
    agent_info = PluginInfo{"sine", "", Schema{}, FactoryOf<Agent>([](const Config&, const Context&) {
                              return std::make_unique<SineAgent>();
                            }),
                            {}};
    scene.file = "test.toml";
    for (const auto& h : host_sections()) {
      std::map<std::string, Value> over;
      if (h.name == "run") over = run;
      if (h.name == "output") over = {{"plots", Value{false}}, {"trajectory_episodes", Value{std::int64_t{0}}}};
      if (h.name == "flow") over = {{"speeds", Value{std::vector<double>{0.0, 0.1}}}};
      scene.sections[h.name] = Section{h.name, nullptr, defaults(h.name, h.schema, over)};
    }
    scene.sections["task"] = Section{"task", &task_info, defaults("task", task_info.schema)};
    if (with_agent) scene.sections["agent"] = Section{"agent", &agent_info, defaults("agent", agent_info.schema)};
  }
};

// Run directories below the system temp folder, removed when the test program ends.
std::vector<fs::path>& made_dirs() {
  static std::vector<fs::path> dirs;
  return dirs;
}
struct RemoveRunDirs : ::testing::Environment {
  void TearDown() override {
    for (const auto& d : made_dirs()) fs::remove_all(d);
  }
};
const auto* const kRemoveRunDirs = ::testing::AddGlobalTestEnvironment(new RemoveRunDirs);

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rheo-runner-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  made_dirs().push_back(d);
  return d;
}

std::vector<std::string> lines(const fs::path& f) {
  std::ifstream in(f);
  std::vector<std::string> out;
  std::string l;
  while (std::getline(in, l)) out.push_back(l);
  return out;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string c;
  while (std::getline(ss, c, ',')) out.push_back(c);
  return out;
}

// episodes.csv without the wall_time column (the only one that differs between identical runs).
std::vector<std::string> episodes_without_wall_time(const fs::path& run_dir) {
  std::vector<std::string> out;
  for (const auto& l : lines(run_dir / "episodes.csv")) {
    auto cells = split(l);
    cells.erase(cells.begin() + 11);
    std::string joined;
    for (const auto& c : cells) joined += c + ",";
    out.push_back(joined);
  }
  return out;
}

int run(const TestScene& t, const fs::path& dir, bool resume = false) {
  RunOptions o;
  o.run_dir = dir;
  o.resume = resume;
  o.quiet = true;
  NullLogger log;
  return run_scene(t.scene, o, log);
}

TEST(RunScene, SimulateWritesEpisodesAndTrajectories) {
  TestScene t({{"mode", Value{std::string("simulate")}}, {"episodes", Value{std::int64_t{3}}}});
  const fs::path dir = fresh_dir("simulate");
  ASSERT_EQ(run(t, dir), 0);
  const auto ep = lines(dir / "episodes.csv");
  ASSERT_EQ(ep.size(), 4u);
  EXPECT_EQ(ep[0].rfind("index,phase,episode,seed,flow_direction,flow_speed,return,length,terminated,truncated,diverged,wall_time", 0), 0u);
  const auto row = split(ep[1]);
  EXPECT_EQ(row[1], "simulate");
  EXPECT_EQ(row[7], "200");  // Pendulum-v1: 200 steps
  EXPECT_EQ(row[9], "1");    // truncated
  EXPECT_TRUE(std::isfinite(std::stod(row[6])));
  // One trajectory per episode: header, the reset row, 200 steps.
  const auto traj = lines(dir / "trajectories" / "episode-0002.csv");
  ASSERT_EQ(traj.size(), 202u);
  EXPECT_EQ(traj[0].rfind("t,action_torque,reward,flow_direction,flow_speed,info_", 0), 0u) << traj[0];
  EXPECT_NEAR(std::stod(split(traj.back())[0]), 10.0, 1e-9);  // 200 x 0.05 s
}

TEST(RunScene, SameSeedSameResults) {
  TestScene t({{"mode", Value{std::string("simulate")}}, {"episodes", Value{std::int64_t{2}}}});
  const fs::path a = fresh_dir("seed-a"), b = fresh_dir("seed-b");
  ASSERT_EQ(run(t, a), 0);
  ASSERT_EQ(run(t, b), 0);
  EXPECT_EQ(episodes_without_wall_time(a), episodes_without_wall_time(b));
  EXPECT_EQ(lines(a / "trajectories" / "episode-0001.csv"), lines(b / "trajectories" / "episode-0001.csv"));
}

TEST(RunScene, TrainEvaluatesAndCheckpoints) {
  TestScene t({{"mode", Value{std::string("train")}}, {"episodes", Value{std::int64_t{4}}},
               {"eval_interval", Value{std::int64_t{2}}}, {"eval_episodes", Value{std::int64_t{2}}},
               {"checkpoint_interval", Value{std::int64_t{2}}}});
  const fs::path dir = fresh_dir("train");
  ASSERT_EQ(run(t, dir), 0);
  EXPECT_EQ(lines(dir / "episodes.csv").size(), 1u + 4u + 2u * 2u);
  const auto curve = lines(dir / "learning_curve.csv");
  ASSERT_EQ(curve.size(), 5u);
  EXPECT_EQ(split(curve[2]).size(), 6u);  // evaluated after episode 1 (0-based): mean and sd present
  EXPECT_EQ(split(curve[4])[1], "800");   // environment steps after 4 episodes of 200
  EXPECT_TRUE(fs::exists(dir / "checkpoints" / "latest" / "agent" / "state.txt"));
  EXPECT_TRUE(fs::exists(dir / "checkpoints" / "latest" / "runner.txt"));
  EXPECT_FALSE(fs::exists(dir / "checkpoints" / "previous"));
  EXPECT_GT(lines(dir / "agent_metrics.csv").size(), 4u);

  // evaluate: deterministic episodes of the trained agent, from the run directory.
  TestScene e({{"mode", Value{std::string("evaluate")}}, {"episodes", Value{std::int64_t{2}}},
               {"checkpoint", Value{dir.string()}}});
  const fs::path eval_dir = fresh_dir("evaluate");
  ASSERT_EQ(run(e, eval_dir), 0);
  const auto ep = lines(eval_dir / "episodes.csv");
  ASSERT_EQ(ep.size(), 3u);
  EXPECT_EQ(split(ep[1])[1], "eval");
  // The first evaluation episode of the training run used the same seed: same flow, same start;
  // the agent differs (it learned since), so only the seed is compared.
  EXPECT_EQ(split(ep[1])[3], split(lines(dir / "episodes.csv")[3])[3]);
}

TEST(RunScene, ResumeAfterACrashContinuesTheSameCurve) {
  const std::map<std::string, Value> run_keys = {{"mode", Value{std::string("train")}},
                                                 {"episodes", Value{std::int64_t{6}}},
                                                 {"eval_interval", Value{std::int64_t{3}}},
                                                 {"eval_episodes", Value{std::int64_t{1}}},
                                                 {"checkpoint_interval", Value{std::int64_t{2}}}};
  TestScene t(run_keys);
  const fs::path whole = fresh_dir("whole"), crashed = fresh_dir("crashed");
  g_crash_after_observes = -1;
  ASSERT_EQ(run(t, whole), 0);
  // Crash inside training episode 4 (after 4 x 200 + 50 transitions): the checkpoint after
  // episode 3 (0-based 3 done: 4 episodes) is the latest.
  g_crash_after_observes = 4 * 200 + 50;
  EXPECT_EQ(run(t, crashed), 1);
  g_crash_after_observes = -1;
  EXPECT_LT(lines(crashed / "learning_curve.csv").size(), lines(whole / "learning_curve.csv").size());
  ASSERT_EQ(run(t, crashed, true), 0);
  EXPECT_EQ(lines(crashed / "learning_curve.csv"), lines(whole / "learning_curve.csv"));
  EXPECT_EQ(lines(crashed / "agent_metrics.csv"), lines(whole / "agent_metrics.csv"));
  EXPECT_EQ(episodes_without_wall_time(crashed), episodes_without_wall_time(whole));
  EXPECT_EQ(lines(crashed / "checkpoints" / "latest" / "agent" / "state.txt"),
            lines(whole / "checkpoints" / "latest" / "agent" / "state.txt"));
}

TEST(RunScene, DivergedEpisodesAreFlaggedAndTheRunGoesOn) {
  TestScene t({{"mode", Value{std::string("simulate")}}, {"episodes", Value{std::int64_t{6}}}}, true, true);
  const fs::path dir = fresh_dir("diverge");
  ASSERT_EQ(run(t, dir), 0);
  const auto ep = lines(dir / "episodes.csv");
  ASSERT_EQ(ep.size(), 7u);
  for (std::size_t i = 1; i < ep.size(); ++i) {
    const auto c = split(ep[i]);
    // Episodes 1, 3, 5 diverge at step 3: length 2, flagged, not truncated; the others run on.
    const bool odd = (i - 1) % 2 == 1;
    EXPECT_EQ(c[10], odd ? "1" : "0") << ep[i];
    EXPECT_EQ(c[7], odd ? "2" : "200") << ep[i];
    EXPECT_EQ(c[9], odd ? "0" : "1") << ep[i];
  }
}

TEST(RunScene, TrainEstimatorWritesMetricsAndTheAgent) {
  TestScene t({{"mode", Value{std::string("train_estimator")}}});
  const fs::path dir = fresh_dir("estimator");
  ASSERT_EQ(run(t, dir), 0);
  const auto m = lines(dir / "estimator_metrics.csv");
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[1], "held_out_error,0.25");
  EXPECT_TRUE(fs::exists(dir / "checkpoints" / "latest" / "agent" / "state.txt"));
}

TEST(RunScene, ATaskWithActionsNeedsAnAgent) {
  TestScene t({{"mode", Value{std::string("simulate")}}}, false);
  const fs::path dir = fresh_dir("no-agent");
  testing::internal::CaptureStderr();
  EXPECT_EQ(run(t, dir), 1);
  const std::string err = testing::internal::GetCapturedStderr();
  // The located message as it is, without a second "error: " in front of the location.
  EXPECT_EQ(err.rfind("test.toml:1:1: error: ", 0), 0u) << err;
  EXPECT_NE(err.find("add an [agent] section"), std::string::npos) << err;
}

TEST(RunScene, FlowIsDrawnFromTheSets) {
  // Two speeds, one direction: both speeds appear among 20 random episodes (each has
  // probability 2^-19 of missing), and cycle alternates them.
  for (const std::string sampling : {"random", "cycle"}) {
    TestScene t({{"mode", Value{std::string("simulate")}}, {"episodes", Value{std::int64_t{20}}}});
    t.scene.sections["flow"].config.set("sampling", Value{sampling}, {});
    t.scene.sections["output"].config.set("trajectories", Value{false}, {});
    const fs::path dir = fresh_dir("flow-" + sampling);
    ASSERT_EQ(run(t, dir), 0);
    std::set<std::string> speeds;
    const auto ep = lines(dir / "episodes.csv");
    for (std::size_t i = 1; i < ep.size(); ++i) {
      speeds.insert(split(ep[i])[5]);
      if (sampling == "cycle") {
        EXPECT_EQ(split(ep[i])[5], (i - 1) % 2 == 0 ? "0" : "0.1");
      }
    }
    EXPECT_EQ(speeds.size(), 2u) << sampling;
  }
}

}  // namespace
}  // namespace rheo::host
