// Tasks: a consistent spec, and reset(seed) + N scripted actions twice giving identical
// observations, rewards and flags, all finite. Fluid-free tasks run in a minimal World; tasks
// that need a body (and fluid) run in the runner's Environment with the default physics.
#include "conformance.hpp"

#ifdef RHEO_HAVE_RUNNER
#include "environment.hpp"
#endif

#include <cmath>

namespace rheo::conformance {
namespace {

constexpr int kActions = 5;

// A World with nothing in it but time, for tasks that integrate their own dynamics.
class MinimalWorld : public World {
 public:
  explicit MinimalWorld(double control_dt) : control_dt_(control_dt) {}
  Body* body() override { return nullptr; }
  FluidSolver* fluid() override { return nullptr; }
  Flow flow() const override { return {}; }
  double time() const override { return double(steps_) * control_dt_; }
  double control_dt() const override { return control_dt_; }
  double simulation_dt() const override { return control_dt_; }
  void reset() { steps_ = 0; }
  void advance() { ++steps_; }

 private:
  double control_dt_;
  long steps_ = 0;
};

// Deterministic actions that sweep the action box without touching its bounds.
std::vector<double> scripted_action(const Box& box, int k) {
  std::vector<double> a(box.size());
  for (std::size_t j = 0; j < a.size(); ++j)
    a[j] = box.low[j] + (box.high[j] - box.low[j]) * (0.5 + 0.4 * std::sin(1.3 * k + 0.7 * double(j)));
  return a;
}

void append(std::vector<double>& trace, const StepOutcome& o) {
  trace.insert(trace.end(), o.observation.begin(), o.observation.end());
  trace.push_back(o.reward);
  trace.push_back(o.terminated);
  trace.push_back(o.truncated);
}

class TaskConformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string why;
    const auto config = default_config(plugin(GetParam()), {}, why);
    if (!config) GTEST_SKIP() << why;
    task_ = plugin(GetParam()).make<Task>(*config, test_context());
    ASSERT_NE(task_, nullptr);
    spec_ = task_->spec();
  }

  std::unique_ptr<Task> task_;
  TaskSpec spec_;
};

void check_box(const Box& box, const std::string& what) {
  ASSERT_EQ(box.low.size(), box.high.size()) << what;
  if (!box.names.empty()) { EXPECT_EQ(box.names.size(), box.size()) << what << ": one name per element"; }
  for (std::size_t i = 0; i < box.size(); ++i) {
    EXPECT_LE(box.low[i], box.high[i]) << what << " element " << i;
    EXPECT_FALSE(std::isnan(box.low[i]) || std::isnan(box.high[i])) << what << " element " << i;
  }
}

TEST_P(TaskConformance, SpecIsConsistent) {
  check_box(spec_.observation, "observation");
  check_box(spec_.action, "action");
  EXPECT_GT(spec_.observation.size(), 0u);
  EXPECT_GT(spec_.max_steps, 0);
  EXPECT_GE(spec_.control_dt, 0);
  if (spec_.needs_fluid) { EXPECT_TRUE(spec_.needs_body) << "a fluid is only needed around a body"; }
  for (std::size_t i = 0; i < spec_.action.size(); ++i)
    EXPECT_TRUE(std::isfinite(spec_.action.low[i]) && std::isfinite(spec_.action.high[i]))
        << "agents need finite action bounds (element " << i << ")";
}

TEST_P(TaskConformance, ResetTwiceGivesIdenticalEpisodes) {
  std::vector<double> traces[2];
  if (!spec_.needs_body && !spec_.needs_fluid) {
    MinimalWorld world(spec_.control_dt > 0 ? spec_.control_dt : 0.2);
    for (auto& trace : traces) {
      world.reset();
      const auto first = task_->reset(123, world);
      ASSERT_EQ(first.size(), spec_.observation.size());
      trace = first;
      for (int k = 0; k < kActions; ++k) {
        task_->apply_action(scripted_action(spec_.action, k), world);
        task_->substep(world);
        world.advance();
        const StepOutcome o = task_->observe(world);
        ASSERT_EQ(o.observation.size(), spec_.observation.size());
        append(trace, o);
        if (o.terminated || o.truncated) break;
      }
    }
  } else {
#ifdef RHEO_HAVE_RUNNER
    std::string why;
    auto kit = make_kit(spec_.needs_fluid, "", false, why);
    if (!kit) GTEST_SKIP() << "task '" << GetParam() << "' needs a body" << (spec_.needs_fluid ? " and a fluid" : "")
                           << ": " << why;
    // Two simulation steps per control step: enough to exercise the loop, cheap on a default grid.
    const double dt = kit->fluid ? kit->fluid->grid().dt : 1e-3;
    host::Environment env(*task_, kit->body.get(), kit->fluid.get(), kit->coupler.get(), 2 * dt, dt);
    for (auto& trace : traces) {
      const auto first = env.reset(123, Flow{0.5, 0.0});
      ASSERT_EQ(first.size(), spec_.observation.size());
      trace = first;
      for (int k = 0; k < 3; ++k) {
        const StepOutcome o = env.step(scripted_action(spec_.action, k));
        ASSERT_EQ(o.observation.size(), spec_.observation.size());
        append(trace, o);
        if (o.terminated || o.truncated) break;
      }
    }
    std::cout << "[ physics  ] " << kit->description << "\n";
#else
    GTEST_SKIP() << "task '" << GetParam() << "' needs a body; this rheo-conformance was built without the runner's "
                 << "Environment";
#endif
  }
  ASSERT_EQ(traces[0].size(), traces[1].size());
  for (std::size_t i = 0; i < traces[0].size(); ++i) {
    EXPECT_TRUE(std::isfinite(traces[0][i])) << "trace element " << i;
    EXPECT_EQ(traces[0][i], traces[1][i]) << "trace element " << i << " differs between two reset(123) episodes";
  }
}

INSTANTIATE_TEST_SUITE_P(Plugins, TaskConformance, ::testing::ValuesIn(selection().tasks), param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(TaskConformance);

}  // namespace
}  // namespace rheo::conformance
