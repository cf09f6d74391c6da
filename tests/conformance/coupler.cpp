// Couplers: attached to the default fluid and body, exchanges give finite diagnostics, and
// reset(seed) of all three twice gives identical diagnostics. Wall-clock timings are not state:
// diagnostics named *_ms, *_seconds or wall_* are left out of the comparison.
#include "conformance.hpp"

#include <cmath>
#include <iostream>

namespace rheo::conformance {
namespace {

constexpr int kExchanges = 3;

bool is_timing(const std::string& name) {
  return name.ends_with("_ms") || name.ends_with("_seconds") || name.starts_with("wall_");
}

std::map<std::string, double> without_timings(std::map<std::string, double> d) {
  std::erase_if(d, [](const auto& entry) { return is_timing(entry.first); });
  return d;
}

class CouplerConformance : public ::testing::TestWithParam<std::string> {};

TEST_P(CouplerConformance, ResetTwiceGivesIdenticalDiagnostics) {
  std::string why;
  auto kit = make_kit(true, GetParam(), true, why);
  if (!kit) GTEST_SKIP() << why;
  std::cout << "[ physics  ] " << kit->description << "\n";
  Body* bodies[] = {kit->body.get()};
  kit->coupler->attach(*kit->fluid, bodies);
  std::vector<std::map<std::string, double>> runs[2];
  for (auto& run : runs) {
    kit->fluid->set_flow(Flow{0.0, 0.02 * kit->fluid->grid().velocity_scale()});
    kit->fluid->reset(21);
    kit->body->reset(21);
    kit->coupler->reset(21);
    for (int i = 0; i < kExchanges; ++i) {
      kit->body->update_markers();
      kit->coupler->exchange();
      kit->fluid->step();
      kit->body->step(kit->fluid->grid().dt);
      run.push_back(without_timings(kit->coupler->diagnostics()));
    }
    EXPECT_NO_THROW(kit->fluid->check_health());
  }
  ASSERT_FALSE(runs[0].back().empty()) << "diagnostics() is empty";
  for (int i = 0; i < kExchanges; ++i) {
    EXPECT_EQ(runs[0][std::size_t(i)], runs[1][std::size_t(i)]) << "exchange " << i;
    for (const auto& [name, value] : runs[0][std::size_t(i)]) EXPECT_TRUE(std::isfinite(value)) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Plugins, CouplerConformance, ::testing::ValuesIn(selection().couplers), param_name);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(CouplerConformance);

}  // namespace
}  // namespace rheo::conformance
