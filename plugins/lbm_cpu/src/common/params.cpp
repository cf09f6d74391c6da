#include <rheo_lbm/params.hpp>

#include <rheo/errors.hpp>

#include <cmath>
#include <cstdio>
#include <sstream>

namespace rheo::lbm {

namespace {

std::string fmt(double v, int digits = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

FaceSetting parse_face(const std::string& s) {
  if (s == "inlet") return FaceSetting::Inlet;
  if (s == "outflow") return FaceSetting::Outflow;
  if (s == "periodic") return FaceSetting::Periodic;
  if (s == "wall") return FaceSetting::Wall;
  return FaceSetting::Auto;
}

}  // namespace

const char* to_string(VelocitySetKind v) { return v == VelocitySetKind::D3Q27 ? "D3Q27" : "D3Q19"; }
const char* to_string(CollisionModel m) {
  switch (m) {
    case CollisionModel::BGK: return "bgk";
    case CollisionModel::TRT: return "trt";
    case CollisionModel::Regularized: return "regularized";
  }
  return "?";
}
const char* to_string(LesModel m) { return m == LesModel::Smagorinsky ? "smagorinsky" : "none"; }
const char* to_string(FaceKind k) {
  switch (k) {
    case FaceKind::Periodic: return "periodic";
    case FaceKind::Inlet: return "inlet";
    case FaceKind::Outflow: return "outflow";
    case FaceKind::Wall: return "wall";
  }
  return "?";
}

Schema lbm_schema() {
  Schema s;
  s.integers("cells", "1", {200, 200, 50}, "cells along x, y, z; domain size = cells * dx")
      .range(4, 4096)
      .length(3);
  s.real("dx", "m", 0.02, "lattice spacing").range(1e-6, 100.0);
  s.real("dt", "s", 0.004, "time step").range(1e-9, 100.0);
  s.real("viscosity", "m^2/s", 1e-6, "kinematic viscosity of the fluid (water: 1e-6)").range(1e-12, 100.0);
  s.real("density", "kg/m^3", 1000.0, "fluid density (lattice density 1)").range(1e-6, 1e6);
  s.string("velocity_set", "D3Q19", "lattice velocity set").choices({"D3Q19", "D3Q27"});
  s.string("collision", "bgk",
           "collision model (with les = smagorinsky at water viscosity); trt / regularized for validation")
      .choices({"bgk", "trt", "regularized"});
  s.string("les", "smagorinsky", "eddy-viscosity model; needed at water-like viscosity")
      .choices({"none", "smagorinsky"});
  s.real("smagorinsky_constant", "1", 0.1, "Smagorinsky constant C_s (filter width = dx)").range(0.0, 0.5);
  s.real("trt_magic", "1", 3.0 / 16.0,
         "TRT magic parameter Lambda; 3/16 puts bounce-back walls exactly half-way")
      .range(1e-4, 10.0);
  s.integer("sponge_cells", "cells", 8,
            "absorbing layer at the inlet and outflow faces: tau rises over this many cells (0: off)")
      .range(0, kMaxSpongeCells);
  s.real("sponge_tau", "1", 0.05, "tau increase on the open faces (quadratic ramp over sponge_cells)")
      .range(0.0, 2.0);
  for (const char* key : kFaceKeys)
    s.string(key, "auto",
             "face rule: auto = inlet where the flow enters, outflow elsewhere; inlet = equilibrium "
             "at the flow; outflow = zero gradient; periodic (both faces of the axis); wall = "
             "no-slip bounce-back")
        .choices({"auto", "inlet", "outflow", "periodic", "wall"});
  s.string("precision", "fp32", "population storage (lbm_cpu: fp32 only; lbm_cuda: fp32 or fp16)")
      .choices({"fp32", "fp16"});
  s.reals("domain_center", "m", {0.0, 0.0, 0.0}, "world position of the centre of the box (x, y, z)")
      .range(-1e6, 1e6)
      .length(3);
  s.real("max_speed", "m/s", 0.6,
         "largest background flow speed the run will set: checked for stability, used in the units report")
      .range(0.0, 1e3);
  s.real("reference_length", "m", 0.0, "length for the reported Reynolds number; 0: the box length along x")
      .range(0.0, 1e6);
  s.real("watchdog_speed", "1", 0.4,
         "lattice speed above which the state counts as diverged (c_s = 0.577)")
      .range(0.01, 1.0);
  return s;
}

Config make_lbm_config(const std::vector<std::pair<std::string, Value>>& overrides) {
  const Schema schema = lbm_schema();
  Config c("fluid", SourceLocation{"<code>", 0, 0});
  for (const auto& spec : schema.params()) c.set(spec.name, *spec.default_value, SourceLocation{"<default>", 0, 0});
  for (const auto& [key, value] : overrides) {
    if (!schema.find(key)) throw Error("make_lbm_config: the fluid schema has no key '" + key + "'");
    c.set(key, value, SourceLocation{"<code>", 0, 0});
  }
  return c;
}

LbmParams parse_lbm_params(const Config& c) {
  LbmParams p;
  const auto cells = c.get<std::vector<std::int64_t>>("cells");
  if (cells.size() != 3)
    c.fail("cells", "needs 3 numbers [nx, ny, nz], got " + std::to_string(cells.size()));
  for (int a = 0; a < 3; ++a) p.cells[a] = int(cells[a]);
  p.dx = c.get<double>("dx");
  p.dt = c.get<double>("dt");
  p.viscosity = c.get<double>("viscosity");
  p.density = c.get<double>("density");
  const auto vs = c.get<std::string>("velocity_set");
  if (vs != "D3Q19" && vs != "D3Q27") c.fail("velocity_set", "must be D3Q19 or D3Q27, got '" + vs + "'");
  p.velocity_set = vs == "D3Q27" ? VelocitySetKind::D3Q27 : VelocitySetKind::D3Q19;
  const auto col = c.get<std::string>("collision");
  if (col == "bgk") p.collision = CollisionModel::BGK;
  else if (col == "trt") p.collision = CollisionModel::TRT;
  else if (col == "regularized") p.collision = CollisionModel::Regularized;
  else c.fail("collision", "must be one of bgk, trt, regularized, got '" + col + "'");
  const auto les = c.get<std::string>("les");
  if (les != "none" && les != "smagorinsky")
    c.fail("les", "must be none or smagorinsky, got '" + les + "'");
  p.les = les == "smagorinsky" ? LesModel::Smagorinsky : LesModel::None;
  p.smagorinsky_constant = c.get<double>("smagorinsky_constant");
  p.trt_magic = c.get<double>("trt_magic");
  p.sponge_cells = c.get<int>("sponge_cells");
  p.sponge_tau = c.get<double>("sponge_tau");
  for (int f = 0; f < 6; ++f) p.boundary[f] = parse_face(c.get<std::string>(kFaceKeys[f]));
  p.precision = c.get<std::string>("precision") == "fp16" ? Precision::FP16 : Precision::FP32;
  const auto centre = c.get<std::vector<double>>("domain_center");
  if (centre.size() != 3)
    c.fail("domain_center", "needs 3 numbers [x, y, z] in m, got " + std::to_string(centre.size()));
  for (int a = 0; a < 3; ++a) p.domain_center[a] = centre[a];
  p.max_speed = c.get<double>("max_speed");
  p.reference_length = c.get<double>("reference_length");
  p.watchdog_speed = c.get<double>("watchdog_speed");

  // Combinations the schema cannot see.
  for (int a = 0; a < 3; ++a) {
    const bool lo = p.boundary[2 * a] == FaceSetting::Periodic;
    const bool hi = p.boundary[2 * a + 1] == FaceSetting::Periodic;
    if (lo != hi)
      c.fail(kFaceKeys[2 * a + (lo ? 1 : 0)],
             std::string("periodic needs both faces of the axis: set ") + kFaceKeys[2 * a] + " and " +
                 kFaceKeys[2 * a + 1] + " to \"periodic\"");
  }
  const Units u = derive_units(p);
  if (!(u.tau > 0.5))
    c.fail("viscosity", "gives tau = 0.5 + 3 nu dt / dx^2 = " + fmt(u.tau, 8) +
                            " <= 0.5: negative viscosity; raise viscosity or dt, or lower dx");
  if (p.les == LesModel::None && u.tau < kMinTauWithoutLes)
    c.fail("les", "is none but tau = " + fmt(u.tau, 8) + " < " + fmt(kMinTauWithoutLes) +
                      " (viscosity " + fmt(p.viscosity) + " m^2/s at dx " + fmt(p.dx) + " m, dt " +
                      fmt(p.dt) + " s) cannot be stable without an eddy viscosity: set les = "
                      "\"smagorinsky\" or raise the viscosity");
  if (u.max_speed_lattice > kMaxLatticeSpeed)
    c.fail("max_speed", "is " + fmt(u.max_speed_lattice) + " in lattice units (max_speed * dt / dx), above " +
                            fmt(kMaxLatticeSpeed) + " (Mach " + fmt(u.mach, 3) +
                            "): lower dt or raise dx");
  if (p.watchdog_speed <= u.max_speed_lattice)
    c.fail("watchdog_speed", "(" + fmt(p.watchdog_speed) + ") must exceed the lattice max_speed " +
                                 fmt(u.max_speed_lattice) + ", or every run would count as diverged");
  return p;
}

Units derive_units(const LbmParams& p) {
  Units u;
  u.nu_lattice = p.viscosity * p.dt / (p.dx * p.dx);
  u.tau = 0.5 + 3.0 * u.nu_lattice;
  u.velocity_scale = p.dx / p.dt;
  u.max_speed_lattice = p.max_speed / u.velocity_scale;
  u.mach = u.max_speed_lattice * std::sqrt(3.0);
  u.reference_length = p.reference_length > 0 ? p.reference_length : p.cells[0] * p.dx;
  u.reynolds = p.max_speed * u.reference_length / p.viscosity;
  return u;
}

Grid make_grid(const LbmParams& p) {
  Grid g;
  g.nx = p.cells[0];
  g.ny = p.cells[1];
  g.nz = p.cells[2];
  g.dx = p.dx;
  g.dt = p.dt;
  g.density = p.density;
  // Cell (0,0,0) centre: half a cell inside the box's lower corner.
  for (int a = 0; a < 3; ++a)
    g.origin[a] = p.domain_center[a] - 0.5 * p.cells[a] * p.dx + 0.5 * p.dx;
  return g;
}

CollisionParams collision_params(const LbmParams& p) {
  const Units u = derive_units(p);
  CollisionParams c = make_collision_params(float(u.tau), float(p.trt_magic),
                                            p.les == LesModel::Smagorinsky ? float(p.smagorinsky_constant) : 0.0f);
  c.sponge_cells = p.sponge_tau > 0 ? p.sponge_cells : 0;
  c.sponge_tau = float(p.sponge_tau);
  return c;
}

std::array<float, 3> inflow_lattice_velocity(const LbmParams& p, const Flow& flow) {
  const double s = flow.speed * p.dt / p.dx;
  return {float(s * std::cos(flow.direction)), float(s * std::sin(flow.direction)), 0.0f};
}

BoxBoundary resolve_boundary(const LbmParams& p, const Flow& flow) {
  BoxBoundary b;
  for (int a = 0; a < 3; ++a) b.n[a] = p.cells[a];
  const double u[3] = {flow.speed * std::cos(flow.direction), flow.speed * std::sin(flow.direction), 0.0};
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    const double inward = (f % 2 == 0) ? u[axis] : -u[axis];  // inward normal is +e at min, -e at max
    switch (p.boundary[f]) {
      case FaceSetting::Auto: b.face[f] = inward > 1e-12 ? FaceKind::Inlet : FaceKind::Outflow; break;
      case FaceSetting::Inlet: b.face[f] = FaceKind::Inlet; break;
      case FaceSetting::Outflow: b.face[f] = FaceKind::Outflow; break;
      case FaceSetting::Periodic: b.face[f] = FaceKind::Periodic; break;
      case FaceSetting::Wall: b.face[f] = FaceKind::Wall; break;
    }
  }
  return b;
}

void check_flow(const LbmParams& p, const Flow& flow) {
  const double s = flow.speed * p.dt / p.dx;
  if (!(s <= kMaxLatticeSpeed) || !std::isfinite(flow.direction))
    throw Error("fluid: flow " + fmt(flow.speed) + " m/s toward " + fmt(flow.direction) +
                " rad is " + fmt(s) + " in lattice units (speed * dt / dx), above the stable " +
                fmt(kMaxLatticeSpeed) + ": lower dt or raise dx");
}

std::string summary_line(const std::string& backend, const LbmParams& p, const Flow& flow) {
  const Units u = derive_units(p);
  const double s = flow.speed * p.dt / p.dx;
  const BoxBoundary b = resolve_boundary(p, flow);
  std::ostringstream o;
  o << backend << " " << to_string(p.velocity_set) << " " << p.cells[0] << "x" << p.cells[1] << "x"
    << p.cells[2] << " dx=" << fmt(p.dx) << " m dt=" << fmt(p.dt) << " s; collision "
    << to_string(p.collision);
  if (p.les == LesModel::Smagorinsky) o << " + smagorinsky(C_s=" << fmt(p.smagorinsky_constant) << ")";
  if (p.sponge_cells > 0 && p.sponge_tau > 0)
    o << "; sponge " << p.sponge_cells << " cells +" << fmt(p.sponge_tau) << " tau at open faces";
  o << "; tau=" << fmt(u.tau, 7) << " nu_lattice=" << fmt(u.nu_lattice) << "; flow " << fmt(flow.speed)
    << " m/s toward " << fmt(flow.direction) << " rad = u_lattice " << fmt(s) << " (Mach "
    << fmt(s * std::sqrt(3.0), 3) << "); max_speed " << fmt(p.max_speed) << " m/s = u_lattice "
    << fmt(u.max_speed_lattice) << " (Mach " << fmt(u.mach, 3) << "), Re=" << fmt(u.reynolds, 4)
    << " over L=" << fmt(u.reference_length) << " m; faces";
  static const char* names[6] = {"x-", "x+", "y-", "y+", "z-", "z+"};
  for (int f = 0; f < 6; ++f) o << " " << names[f] << ":" << to_string(b.face[f]);
  o << "; storage " << (p.precision == Precision::FP16 ? "fp16" : "fp32") << " shifted (f - w)";
  return o.str();
}

}  // namespace rheo::lbm
