// The fluid validation cases of issue 3 (REFERENCES.md section 3), written once for any
// FluidSolver backend: lbm_cpu's tests run them on the CPU, lbm_cuda's gpu tests on the GPU.
// Each case returns the measured numbers; the thresholds below are what the tests assert.
#pragma once

#include <rheo/config.hpp>
#include <rheo/fluid.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace rheo::lbm::validation {

// Acceptance thresholds (issue 3).
inline constexpr double kPoiseuilleMaxL2 = 0.01;        // relative L2 error at 32 cells across
inline constexpr double kPoiseuilleMinOrder = 1.8;      // observed order between 16 and 32 cells
inline constexpr double kTaylorGreenMaxRateError = 0.02;
inline constexpr double kMaxMassDrift = 1e-6;           // relative, periodic box, 2000 steps
inline constexpr double kInflowMaxDeviation = 1e-3;     // relative, interior, after one crossing

// How the cases reach a backend: construction from a fluid section, and field transfers
// (device backends copy with cudaMemcpy; host backends with memcpy).
struct Backend {
  std::string name;
  std::function<std::unique_ptr<FluidSolver>(const Config&)> make;
  std::function<void(const FieldView&, float* host, std::size_t floats)> download;
  std::function<void(const FieldView&, const float* host, std::size_t floats)> upload;
};
// A Backend whose fields live in host memory (download/upload refuse device views).
Backend host_backend(std::string name, std::function<std::unique_ptr<FluidSolver>(const Config&)> make);

using Overrides = std::vector<std::pair<std::string, Value>>;

// Force-driven channel between half-way bounce-back walls (y), periodic in x and z; lattice
// units (dx = dt = 1), tau 0.8, centre-line speed 0.01. Runs 12 diffusive time constants
// H^2 / (pi^2 nu) and returns the relative L2 error of u_x(y) against
// u = F / (2 nu) (H^2/4 - y^2), the walls half a cell outside the last nodes.
double poiseuille_l2_error(const Backend& b, int cells_across, const std::string& collision);

// 2D Taylor-Green vortex (uniform in z, periodic), N = 32, U = 0.02, lattice units. Returns
// measured kinetic-energy decay rate / analytic 2 / td - 1, td = 1 / (nu (kx^2 + ky^2)),
// measured between step 20 and step 20 + td / 2.
double taylor_green_rate_error(const Backend& b, double tau, const std::string& collision);

// Periodic 24^3 box at the paper's dx, dt and water viscosity (default collision: regularized +
// Smagorinsky) with a Taylor-Green field of 0.3 m/s. Returns the largest relative deviation of
// the total mass from its initial value over `steps` steps (sampled every 100).
double periodic_mass_drift(const Backend& b, int steps);

// The paper's 4 m x 4 m x 1 m domain coarsened to 32 x 32 x 8 cells (dx 0.125 m, dt 0.025 s: the
// paper's lattice inflow speed 0.06 at 0.3 m/s), water viscosity, default collision, faces auto.
struct InflowResult {
  double max_deviation = 0;          // after one crossing from the uniform start: max |u - U| / |U| over the interior
  std::vector<double> pulse_energy;  // after a force pulse: sum |u - U|^2 at 1, 2, 3, 4, 5, 6 half-crossings
  int crossing_steps = 0;
};
InflowResult uniform_inflow(const Backend& b, double direction, double speed = 0.3);
// Empty when the result passes, else why not: the deviation below kInflowMaxDeviation, and a
// pulse carried out rather than kept: its energy falls from each half-crossing to the next and
// ends below 1% of the first sample (an outflow reflecting a fraction R of the energy per
// passage would keep >= R). Both backends' tests assert this one verdict.
std::string uniform_inflow_failure(const InflowResult& r);

// The paper's setup (dx 0.02, dt 0.004, nu 1e-6, inflow 0.59 m/s toward +x, default collision)
// with a stand-in for a swimming fish: a force blob of fish size (ellipsoid 0.32 x 0.05 x 0.08 m,
// smooth edge) held in the stream at 40% of the box length, its centre oscillating sideways
// (amplitude 0.05 m, 2 Hz), pushing the fluid with a steady drag against the flow and a lateral
// force at 2 Hz. check_health() every 50 steps (one control step).
struct StabilityResult {
  bool diverged = false;
  std::string message;
  std::int64_t steps = 0;
  double max_speed = 0;  // lattice units, largest |u| seen at the checks
};
StabilityResult paper_stability(const Backend& b, std::array<int, 3> cells, int steps, const Overrides& extra = {});

}  // namespace rheo::lbm::validation
