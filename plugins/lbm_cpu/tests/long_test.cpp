// Too long for CI (label long): run by hand, results recorded in the README.
#include "lbm_cpu.hpp"

#include <rheo_lbm/validation.hpp>

#include <gtest/gtest.h>

#include <chrono>

using namespace rheo::lbm;
namespace val = rheo::lbm::validation;

TEST(LbmCpuLong, PaperStabilityFull) {
  const auto b = val::host_backend("lbm_cpu", [](const rheo::Config& c) {
    rheo::Context ctx;
    ctx.threads = 0;  // all cores
    return std::unique_ptr<rheo::FluidSolver>(LbmCpu::create(c, ctx));
  });
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = val::paper_stability(b, {200, 200, 50}, 5000);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("paper setup 200x200x50, %lld steps in %.0f s: diverged %d, max |u| %.4f lattice %s\n",
              static_cast<long long>(r.steps), s, int(r.diverged), r.max_speed, r.message.c_str());
  EXPECT_FALSE(r.diverged) << r.message;
  EXPECT_EQ(r.steps, 5000);
}
