#include "fakes.hpp"
#include "runner.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace rheo::host {
namespace {

class BenchFluid : public testing::FakeFluid {
 public:
  explicit BenchFluid(testing::CallLog& log) : FakeFluid(log, 0.004) {}
  BenchInfo bench_info() override { return {152.0, 27.0}; }
};

class QuietLogger : public Logger {
 public:
  void info(const std::string&) override {}
  void warn(const std::string&) override {}
};

double json_field(const std::string& json, const std::string& key) {
  const auto at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return std::nan("");
  return std::stod(json.substr(at + key.size() + 3));
}

TEST(BenchFluid, ReportsMlupsAndRooflineAsJsonLastLine) {
  static testing::CallLog calls;
  PluginInfo info{"fake_fluid", "", Schema{}, FactoryOf<FluidSolver>([](const Config&, const Context&) {
                    return std::make_unique<BenchFluid>(calls);
                  }),
                  {}};
  FluidBenchOptions o;
  o.plugin = &info;
  o.steps = 50;
  o.json = true;
  QuietLogger log;
  calls.clear();
  ::testing::internal::CaptureStdout();
  ASSERT_EQ(bench_fluid(o, log), 0);
  const std::string out = ::testing::internal::GetCapturedStdout();
  std::string last, line;
  std::istringstream in(out);
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  ASSERT_EQ(last.front(), '{') << out;
  EXPECT_NE(last.find("\"plugin\":\"fake_fluid\""), std::string::npos) << last;
  EXPECT_EQ(json_field(last, "steps"), 50);
  EXPECT_EQ(json_field(last, "bytes_per_cell"), 152);
  EXPECT_EQ(json_field(last, "copy_gbps"), 27);
  // The fake's 2x2x2 grid: MLUPS = 8 * 50 / seconds / 1e6; the roofline fraction follows from
  // it by the stated formula (to the 6 digits printed).
  const double mlups = json_field(last, "mlups"), seconds = json_field(last, "seconds");
  EXPECT_NEAR(mlups, 8 * 50 / seconds / 1e6, 1e-5 * mlups);
  EXPECT_NEAR(json_field(last, "roofline_fraction"), mlups * 1e6 * 152 / 27e9,
              1e-5 * json_field(last, "roofline_fraction"));
  // Reset once, warm-up (min(20, steps / 5) = 10) and the 50 timed steps.
  EXPECT_EQ(std::count(calls.begin(), calls.end(), "fluid.step"), 60);
}

// --force-field / --fields-every-step: the bench asks the fluid for its force field and its
// fields before timing (what makes a backend read the force and write the fields every step, as in
// a coupled run) and says so in the JSON; without them it asks for neither.
class FieldsProbe : public BenchFluid {
 public:
  explicit FieldsProbe(testing::CallLog& log) : BenchFluid(log), log_(log) {}
  FieldView force() override { log_.push_back("fluid.force"); return {}; }
  FieldView velocity() override { log_.push_back("fluid.velocity"); return {}; }

 private:
  testing::CallLog& log_;
};

TEST(BenchFluid, ForceFieldAndFieldsEveryStepAreRequestedAndReported) {
  static testing::CallLog calls;
  PluginInfo info{"fake_fluid", "", Schema{}, FactoryOf<FluidSolver>([](const Config&, const Context&) {
                    return std::make_unique<FieldsProbe>(calls);
                  }),
                  {}};
  QuietLogger log;
  for (const bool on : {false, true}) {
    FluidBenchOptions o;
    o.plugin = &info;
    o.steps = 5;
    o.json = true;
    o.force_field = on;
    o.fields_every_step = on;
    calls.clear();
    ::testing::internal::CaptureStdout();
    ASSERT_EQ(bench_fluid(o, log), 0);
    const std::string out = ::testing::internal::GetCapturedStdout();
    EXPECT_EQ(std::count(calls.begin(), calls.end(), "fluid.force"), on ? 1 : 0);
    EXPECT_EQ(std::count(calls.begin(), calls.end(), "fluid.velocity"), on ? 1 : 0);
    // Asked for before the first (warm-up) step, after the reset (which may clear the field).
    if (on) {
      const auto force_at = std::find(calls.begin(), calls.end(), "fluid.force");
      EXPECT_LT(std::find(calls.begin(), calls.end(), "fluid.reset"), force_at);
      EXPECT_LT(force_at, std::find(calls.begin(), calls.end(), "fluid.step"));
    }
    const std::string flag = on ? "true" : "false";
    EXPECT_NE(out.find("\"force_field\":" + flag), std::string::npos) << out;
    EXPECT_NE(out.find("\"fields_every_step\":" + flag), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace rheo::host
