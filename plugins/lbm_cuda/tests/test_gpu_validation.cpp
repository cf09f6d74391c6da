// Every lbm_cpu validation case (issue 3; rheo_lbm_validation, the same functions and thresholds
// lbm_cpu's tests use) run on lbm_cuda, FP32 storage; and the FP16 storage error on the same cases,
// measured and bounded (label gpu).
#include "fp16_model.hpp"
#include "gpu_backend.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace rheo::lbm_cuda::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(LbmCudaValidation, PoiseuilleBgkSecondOrder) {
  RHEO_REQUIRE_GPU();
  const auto b = cuda_backend();
  const double e16 = val::poiseuille_l2_error(b, 16, "bgk");
  const double e32 = val::poiseuille_l2_error(b, 32, "bgk");
  const double order = std::log(e16 / e32) / std::log(2.0);
  std::printf("Poiseuille BGK tau 0.8 on lbm_cuda: L2(16) = %.3e, L2(32) = %.3e, order %.3f\n", e16, e32, order);
  EXPECT_LT(e32, val::kPoiseuilleMaxL2);
  EXPECT_GE(order, val::kPoiseuilleMinOrder);
}

TEST(LbmCudaValidation, PoiseuilleTrtAndRegularized) {
  RHEO_REQUIRE_GPU();
  const auto b = cuda_backend();
  for (const char* model : {"trt", "regularized"}) {
    const double e32 = val::poiseuille_l2_error(b, 32, model);
    std::printf("Poiseuille %s tau 0.8 on lbm_cuda: L2(32) = %.3e\n", model, e32);
    EXPECT_LT(e32, val::kPoiseuilleMaxL2) << model;
  }
}

TEST(LbmCudaValidation, TaylorGreenDecayRate) {
  RHEO_REQUIRE_GPU();
  const auto b = cuda_backend();
  for (const char* model : {"bgk", "trt"})
    for (double tau : {0.6, 1.0}) {
      const double err = val::taylor_green_rate_error(b, tau, model);
      std::printf("Taylor-Green %s tau %.2f on lbm_cuda: rate error %+.4f\n", model, tau, err);
      EXPECT_LT(std::abs(err), val::kTaylorGreenMaxRateError) << model << " tau " << tau;
    }
}

TEST(LbmCudaValidation, PeriodicMassDrift) {
  RHEO_REQUIRE_GPU();
  const double drift = val::periodic_mass_drift(cuda_backend(), 2000);
  std::printf("periodic box, 2000 steps on lbm_cuda: max relative mass drift %.3e\n", drift);
  EXPECT_LT(drift, val::kMaxMassDrift);
}

TEST(LbmCudaValidation, UniformInflowFromFourDirectionsAndOblique) {
  RHEO_REQUIRE_GPU();
  const auto b = cuda_backend();
  for (double dir : {0.0, 0.5 * kPi, kPi, 1.5 * kPi, 0.25 * kPi}) {
    const auto r = val::uniform_inflow(b, dir);
    std::printf("inflow 0.3 m/s toward %.3f rad on lbm_cuda: deviation %.2e; pulse energy", dir, r.max_deviation);
    for (double e : r.pulse_energy) std::printf(" %.3e", e);
    std::printf("\n");
    EXPECT_EQ(val::uniform_inflow_failure(r), "") << dir;  // the criteria lbm_cpu's test asserts
  }
}

// On the GPU the full case is fast (2M cells x 5000 steps in about a second): no coarsening.
TEST(LbmCudaValidation, PaperStabilityFull) {
  RHEO_REQUIRE_GPU();
  const auto r = val::paper_stability(cuda_backend(), {200, 200, 50}, 5000);
  std::printf("paper setup 200x200x50 on lbm_cuda, %lld steps: diverged %d, max |u| %.4f lattice %s\n",
              static_cast<long long>(r.steps), int(r.diverged), r.max_speed, r.message.c_str());
  EXPECT_FALSE(r.diverged) << r.message;
  EXPECT_EQ(r.steps, 5000);
}

// FP16 storage on the same cases. Half precision rounds every stored population to 11 significant
// bits, so the thresholds made for float32 are not all reachable; what the format costs is measured
// here and recorded in the README. Asserted:
//  * Poiseuille (a slow, diffusion-dominated steady flow, tau 0.8, umax 0.01): the flow stagnates
//    once the per-step change of the populations falls below half an ulp (test_fp16_storage.cpp
//    shows the mechanism on the host, with the same numbers); the error must stay below that
//    stagnation estimate, fp16_stagnation_error(H, tau) = 2^-11 H^2 / (pi^2 nu): 0.13 at H 16,
//    0.51 at H 32 (measured ~0.25 of it). The FP32 thresholds do not apply to FP16 here.
//  * the driven cases (Taylor-Green decay, oblique inflow, the paper setup) meet the issue-3
//    thresholds; the mass drift stays below 1e-3 (the rounding of ~1e-4 relative per population
//    cannot accumulate coherently into more; a wrong scale or layout gives O(1)).
TEST(LbmCudaValidationFp16, SameCasesWithHalfStorage) {
  RHEO_REQUIRE_GPU();
  const auto b = cuda_backend("fp16");
  const double e16 = val::poiseuille_l2_error(b, 16, "bgk");
  const double e32 = val::poiseuille_l2_error(b, 32, "bgk");
  std::printf("fp16: Poiseuille BGK L2(16) = %.3e (stagnation estimate %.3e), L2(32) = %.3e (estimate %.3e)\n", e16,
              fp16_stagnation_error(16, 0.8), e32, fp16_stagnation_error(32, 0.8));
  EXPECT_LT(e16, fp16_stagnation_error(16, 0.8));
  EXPECT_LT(e32, fp16_stagnation_error(32, 0.8));
  const double tg = val::taylor_green_rate_error(b, 0.6, "bgk");
  std::printf("fp16: Taylor-Green bgk tau 0.6 rate error %+.4f\n", tg);
  EXPECT_LT(std::abs(tg), val::kTaylorGreenMaxRateError);
  const double drift = val::periodic_mass_drift(b, 2000);
  std::printf("fp16: periodic mass drift over 2000 steps %.3e\n", drift);
  EXPECT_LT(drift, 1e-3);
  const auto r = val::uniform_inflow(b, 0.25 * kPi);
  std::printf("fp16: oblique inflow deviation %.2e\n", r.max_deviation);
  EXPECT_LT(r.max_deviation, val::kInflowMaxDeviation);
  const auto s = val::paper_stability(b, {200, 200, 50}, 5000);
  std::printf("fp16: paper setup 200x200x50: diverged %d, max |u| %.4f %s\n", int(s.diverged), s.max_speed,
              s.message.c_str());
  EXPECT_FALSE(s.diverged) << s.message;
}

}  // namespace
}  // namespace rheo::lbm_cuda::test
