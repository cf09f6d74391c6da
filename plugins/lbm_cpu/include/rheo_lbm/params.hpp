// Parameters, schema, SI <-> lattice units, stability checks and boundary setup shared by the
// lattice-Boltzmann fluid plugins (lbm_cpu, lbm_cuda): one schema, one struct, so that a scene
// switches backend by its `plugin =` line only. Host code only (library rheo_lbm_common).
#pragma once

#include <rheo/config.hpp>
#include <rheo/fluid.hpp>
#include <rheo/params.hpp>
#include <rheo_lbm/lattice.hpp>

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace rheo::lbm {

// A face as the scene writes it; Auto becomes Inlet where the flow enters the box and Outflow
// elsewhere (the paper's setup: equilibrium inlet, Neumann on all other faces).
enum class FaceSetting { Auto, Inlet, Outflow, Periodic, Wall };
enum class Precision { FP32, FP16 };

inline constexpr const char* kFaceKeys[6] = {"boundary_x_min", "boundary_x_max", "boundary_y_min",
                                             "boundary_y_max", "boundary_z_min", "boundary_z_max"};

struct LbmParams {
  std::array<int, 3> cells{200, 200, 50};
  double dx = 0.02;          // m
  double dt = 0.004;         // s
  double viscosity = 1e-6;   // m^2/s, kinematic
  double density = 1000.0;   // kg/m^3
  VelocitySetKind velocity_set = VelocitySetKind::D3Q19;
  CollisionModel collision = CollisionModel::BGK;
  LesModel les = LesModel::Smagorinsky;
  double smagorinsky_constant = 0.1;
  double trt_magic = 3.0 / 16.0;
  int sponge_cells = 8;      // absorbing layer at open faces (cells); 0: off
  double sponge_tau = 0.05;  // tau increase on the open faces themselves
  std::array<FaceSetting, 6> boundary{FaceSetting::Auto, FaceSetting::Auto, FaceSetting::Auto,
                                      FaceSetting::Auto, FaceSetting::Auto, FaceSetting::Auto};
  Precision precision = Precision::FP32;
  std::array<double, 3> domain_center{0.0, 0.0, 0.0};  // m, world position of the box centre
  double max_speed = 0.6;         // m/s, largest background flow the run will set
  double reference_length = 0.0;  // m, for the Reynolds number; 0: the box length along x
  double watchdog_speed = 0.4;    // lattice units; |u| above this is divergence

  std::size_t cell_count() const {
    return std::size_t(cells[0]) * std::size_t(cells[1]) * std::size_t(cells[2]);
  }
  int q() const { return velocity_set == VelocitySetKind::D3Q27 ? 27 : 19; }
};

// Limits used by the checks (documented in the lbm_cpu README).
inline constexpr double kMaxLatticeSpeed = 0.3;    // Mach ~0.52: beyond, compressibility errors and instability
inline constexpr double kMinTauWithoutLes = 0.505; // below, BGK/TRT/regularized blow up in any shear layer at u ~ 0.1

// The schema both fluid plugins register.
Schema lbm_schema();

// A fluid section built in code (tests, benchmarks): the schema's defaults with `overrides`
// applied. Throws rheo::Error for a key the schema does not declare.
Config make_lbm_config(const std::vector<std::pair<std::string, Value>>& overrides = {});

// Reads a validated section and refuses, via config.fail (FILE:LINE of the key), every
// combination that cannot work or cannot be stable.
LbmParams parse_lbm_params(const Config& config);

struct Units {
  double tau = 0;               // molecular relaxation time
  double nu_lattice = 0;        // nu dt / dx^2
  double velocity_scale = 0;    // m/s per lattice velocity
  double max_speed_lattice = 0; // max_speed in lattice units
  double mach = 0;              // max_speed_lattice / c_s
  double reference_length = 0;  // m
  double reynolds = 0;          // max_speed L / nu
};
Units derive_units(const LbmParams& p);

Grid make_grid(const LbmParams& p);
CollisionParams collision_params(const LbmParams& p);

// The inflow velocity in lattice units (x, y, z) of a background flow.
std::array<float, 3> inflow_lattice_velocity(const LbmParams& p, const Flow& flow);

// Face kinds with Auto resolved against the flow: a face is an inlet when the flow enters through
// it (u . inward normal > 1e-12 m/s), so an oblique flow has two inlet faces; no flow: all outflow.
BoxBoundary resolve_boundary(const LbmParams& p, const Flow& flow);

// Throws rheo::Error when the flow's lattice speed exceeds kMaxLatticeSpeed.
void check_flow(const LbmParams& p, const Flow& flow);

// One log line: backend, grid, model, tau, lattice velocity, Mach, Re, faces.
std::string summary_line(const std::string& backend, const LbmParams& p, const Flow& flow);

const char* to_string(VelocitySetKind v);
const char* to_string(CollisionModel m);
const char* to_string(LesModel m);
const char* to_string(FaceKind k);

}  // namespace rheo::lbm
