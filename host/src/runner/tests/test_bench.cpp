#include "fakes.hpp"
#include "runner.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace rheo::host
