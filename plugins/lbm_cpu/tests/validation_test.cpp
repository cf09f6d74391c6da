// Physics of lbm_cpu against analytic solutions and the acceptance list of issue 3
// (REFERENCES.md section 3). Thresholds come from the issue (validation.hpp); each case prints
// its measured numbers.
#include "lbm_cpu.hpp"

#include <rheo_lbm/validation.hpp>

#include <gtest/gtest.h>

#include <cmath>

using namespace rheo::lbm;
namespace val = rheo::lbm::validation;

namespace {

val::Backend cpu_backend() {
  return val::host_backend("lbm_cpu", [](const rheo::Config& c) {
    rheo::Context ctx;
    ctx.threads = 2;
    return std::unique_ptr<rheo::FluidSolver>(LbmCpu::create(c, ctx));
  });
}

}  // namespace

TEST(LbmCpuValidation, PoiseuilleBgkSecondOrder) {
  const auto b = cpu_backend();
  const double e16 = val::poiseuille_l2_error(b, 16, "bgk");
  const double e32 = val::poiseuille_l2_error(b, 32, "bgk");
  const double order = std::log(e16 / e32) / std::log(2.0);
  std::printf("Poiseuille BGK tau 0.8: L2(16) = %.3e, L2(32) = %.3e, order %.3f\n", e16, e32, order);
  EXPECT_LT(e32, val::kPoiseuilleMaxL2);
  EXPECT_GE(order, val::kPoiseuilleMinOrder);
}

TEST(LbmCpuValidation, PoiseuilleTrtAndRegularized) {
  const auto b = cpu_backend();
  for (const char* model : {"trt", "regularized"}) {
    const double e32 = val::poiseuille_l2_error(b, 32, model);
    std::printf("Poiseuille %s tau 0.8: L2(32) = %.3e\n", model, e32);
    EXPECT_LT(e32, val::kPoiseuilleMaxL2) << model;
  }
}

TEST(LbmCpuValidation, TaylorGreenDecayRate) {
  const auto b = cpu_backend();
  for (const char* model : {"bgk", "trt"})
    for (double tau : {0.6, 1.0}) {
      const double err = val::taylor_green_rate_error(b, tau, model);
      std::printf("Taylor-Green %s tau %.2f: rate error %+.4f\n", model, tau, err);
      EXPECT_LT(std::abs(err), val::kTaylorGreenMaxRateError) << model << " tau " << tau;
    }
}

TEST(LbmCpuValidation, PeriodicMassDrift) {
  const double drift = val::periodic_mass_drift(cpu_backend(), 2000);
  std::printf("periodic box, 2000 steps: max relative mass drift %.3e\n", drift);
  EXPECT_LT(drift, val::kMaxMassDrift);
}

TEST(LbmCpuValidation, UniformInflowFromFourDirectionsAndOblique) {
  const auto b = cpu_backend();
  const double pi = 3.14159265358979323846;
  for (double dir : {0.0, 0.5 * pi, pi, 1.5 * pi, 0.25 * pi}) {
    const auto r = val::uniform_inflow(b, dir);
    std::printf("inflow 0.3 m/s toward %.3f rad: deviation after one crossing %.2e; pulse energy", dir, r.max_deviation);
    for (double e : r.pulse_energy) std::printf(" %.3e", e);
    std::printf("\n");
    EXPECT_EQ(val::uniform_inflow_failure(r), "") << dir;
  }
}

// CI variant of the paper's stability case: the same dx, dt, viscosity and inflow (hence the
// same tau = 0.50003, lattice speed 0.118 and Smagorinsky setting, which decide stability) and
// the full 5000 steps, on a box cut down to 48 x 24 x 12 cells around the fish-size blob
// (the full 200 x 200 x 50 case is LbmCpuLong.PaperStabilityFull, label long).
TEST(LbmCpuValidation, PaperStabilityCoarsenedBox) {
  const auto r = val::paper_stability(cpu_backend(), {48, 24, 12}, 5000);
  std::printf("paper setup 48x24x12, %lld steps: diverged %d, max |u| %.4f lattice %s\n",
              static_cast<long long>(r.steps), int(r.diverged), r.max_speed, r.message.c_str());
  EXPECT_FALSE(r.diverged) << r.message;
  EXPECT_EQ(r.steps, 5000);
}
