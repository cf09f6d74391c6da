#include <rheo_lbm/validation.hpp>

#include <rheo/errors.hpp>
#include <rheo_lbm/params.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace rheo::lbm::validation {

namespace {

constexpr double kPi = 3.14159265358979323846;

Value cells_value(int nx, int ny, int nz) { return std::vector<std::int64_t>{nx, ny, nz}; }

Overrides periodic_faces() {
  Overrides o;
  for (const char* k : kFaceKeys) o.push_back({k, std::string("periodic")});
  return o;
}

std::unique_ptr<FluidSolver> make(const Backend& b, Overrides o) {
  return b.make(make_lbm_config(o));
}

std::vector<float> download(const Backend& b, const FieldView& v, std::size_t cells) {
  std::vector<float> h(cells * std::size_t(v.components));
  b.download(v, h.data(), h.size());
  return h;
}

void require_set_equilibrium(const Backend& b, FluidSolver& f, const float* rho, const float* u) {
  if (!f.set_equilibrium(rho, u))
    throw Error("validation: backend " + b.name + " does not implement set_equilibrium()");
}

}  // namespace

Backend host_backend(std::string name, std::function<std::unique_ptr<FluidSolver>(const Config&)> make_fn) {
  Backend b;
  b.name = std::move(name);
  b.make = std::move(make_fn);
  b.download = [](const FieldView& v, float* host, std::size_t n) {
    if (v.space != MemorySpace::Host) throw Error("host_backend: field view lives on the device");
    std::memcpy(host, v.data, n * sizeof(float));
  };
  b.upload = [](const FieldView& v, const float* host, std::size_t n) {
    if (v.space != MemorySpace::Host) throw Error("host_backend: field view lives on the device");
    std::memcpy(v.data, host, n * sizeof(float));
  };
  return b;
}

double poiseuille_l2_error(const Backend& b, int H, const std::string& collision) {
  const double tau = 0.8, nu = (tau - 0.5) / 3.0, umax = 0.01;
  const double force = 8.0 * nu * umax / (double(H) * double(H));
  Overrides o = periodic_faces();
  o.push_back({"boundary_y_min", std::string("wall")});
  o.push_back({"boundary_y_max", std::string("wall")});
  o.push_back({"cells", cells_value(4, H, 4)});
  o.push_back({"dx", 1.0});
  o.push_back({"dt", 1.0});
  o.push_back({"density", 1.0});
  o.push_back({"viscosity", nu});
  o.push_back({"collision", collision});
  o.push_back({"les", std::string("none")});
  o.push_back({"max_speed", 0.05});
  auto f = make(b, o);
  f->reset(1);
  const std::size_t n = f->grid().cells();
  std::vector<float> F(3 * n, 0.0f);
  for (std::size_t k = 0; k < n; ++k) F[k] = float(force);
  b.upload(f->force(), F.data(), F.size());
  const int steps = int(std::ceil(12.0 * H * H / (kPi * kPi * nu)));
  for (int s = 0; s < steps; ++s) f->step();
  f->check_health();
  const auto u = download(b, f->velocity(), n);
  double err2 = 0, ref2 = 0;
  for (int y = 0; y < H; ++y) {
    const double yc = y + 0.5 - 0.5 * H;
    const double exact = force / (2.0 * nu) * (0.25 * H * H - yc * yc);
    const double num = u[f->grid().index(1, y, 1)];
    err2 += (num - exact) * (num - exact);
    ref2 += exact * exact;
  }
  return std::sqrt(err2 / ref2);
}

namespace {

// Taylor-Green field (lattice units) on an N x N x nz grid, with its pressure in the density.
void taylor_green_field(const Grid& g, double U, std::vector<float>& rho, std::vector<float>& u) {
  const std::size_t n = g.cells();
  rho.assign(n, 1.0f);
  u.assign(3 * n, 0.0f);
  const double kx = 2 * kPi / g.nx, ky = 2 * kPi / g.ny;
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        const std::size_t k = g.index(x, y, z);
        u[k] = float(-U * std::sqrt(ky / kx) * std::cos(kx * x) * std::sin(ky * y));
        u[n + k] = float(U * std::sqrt(kx / ky) * std::sin(kx * x) * std::cos(ky * y));
        // p = -rho0 U^2/4 (cos 2kx x + cos 2ky y) (kx = ky); rho = 1 + p / c_s^2.
        rho[k] = float(1.0 - 3.0 * U * U / 4.0 * (std::cos(2 * kx * x) + std::cos(2 * ky * y)));
      }
}

double kinetic_energy(const std::vector<float>& u, std::size_t n) {
  double e = 0;
  for (std::size_t k = 0; k < 3 * n; ++k) e += double(u[k]) * double(u[k]);
  (void)n;
  return e;
}

}  // namespace

double taylor_green_rate_error(const Backend& b, double tau, const std::string& collision) {
  const int N = 32;
  const double nu = (tau - 0.5) / 3.0, U = 0.02;
  Overrides o = periodic_faces();
  o.push_back({"cells", cells_value(N, N, 4)});
  o.push_back({"dx", 1.0});
  o.push_back({"dt", 1.0});
  o.push_back({"density", 1.0});
  o.push_back({"viscosity", nu});
  o.push_back({"collision", collision});
  o.push_back({"les", std::string("none")});
  o.push_back({"max_speed", 0.05});
  auto f = make(b, o);
  std::vector<float> rho, u;
  taylor_green_field(f->grid(), U, rho, u);
  require_set_equilibrium(b, *f, rho.data(), u.data());
  const std::size_t n = f->grid().cells();
  const double k2 = 2.0 * (2 * kPi / N) * (2 * kPi / N);
  const double td = 1.0 / (nu * k2);
  const int t1 = 20, t2 = t1 + int(std::lround(td / 2));
  for (int s = 0; s < t1; ++s) f->step();
  const double e1 = kinetic_energy(download(b, f->velocity(), n), n);
  for (int s = t1; s < t2; ++s) f->step();
  f->check_health();
  const double e2 = kinetic_energy(download(b, f->velocity(), n), n);
  const double rate = std::log(e1 / e2) / double(t2 - t1);
  return rate / (2.0 / td) - 1.0;
}

double periodic_mass_drift(const Backend& b, int steps) {
  Overrides o = periodic_faces();
  o.push_back({"cells", cells_value(24, 24, 24)});
  auto f = make(b, o);
  std::vector<float> rho, u;
  const double U = 0.3 * f->grid().dt / f->grid().dx;  // 0.3 m/s in lattice units
  taylor_green_field(f->grid(), U, rho, u);
  require_set_equilibrium(b, *f, rho.data(), u.data());
  const std::size_t n = f->grid().cells();
  auto mass = [&] {
    const auto r = download(b, f->density(), n);
    double m = 0;
    for (float v : r) m += double(v);
    return m;
  };
  const double m0 = mass();
  double worst = 0;
  for (int s = 1; s <= steps; ++s) {
    f->step();
    if (s % 100 == 0 || s == steps) worst = std::max(worst, std::abs(mass() - m0) / m0);
  }
  f->check_health();
  return worst;
}

std::string uniform_inflow_failure(const InflowResult& r) {
  if (!(r.max_deviation < kInflowMaxDeviation))
    return "deviation " + std::to_string(r.max_deviation) + " >= " + std::to_string(kInflowMaxDeviation);
  if (r.pulse_energy.size() != 6) return std::to_string(r.pulse_energy.size()) + " pulse samples, expected 6";
  for (std::size_t k = 1; k < r.pulse_energy.size(); ++k)
    if (!(r.pulse_energy[k] < r.pulse_energy[k - 1]))
      return "pulse energy grew at half-crossing " + std::to_string(k + 1) + ": " + std::to_string(r.pulse_energy[k]) +
             " after " + std::to_string(r.pulse_energy[k - 1]);
  if (!(r.pulse_energy.back() < 0.01 * r.pulse_energy.front()))
    return "pulse energy kept " + std::to_string(r.pulse_energy.back() / r.pulse_energy.front()) +
           " of its first sample after three crossings (>= 0.01)";
  return {};
}

InflowResult uniform_inflow(const Backend& b, double direction, double speed) {
  Overrides o;
  o.push_back({"cells", cells_value(32, 32, 8)});
  o.push_back({"dx", 0.125});
  o.push_back({"dt", 0.025});
  auto f = make(b, o);
  const Grid& g = f->grid();
  const std::size_t n = g.cells();
  f->set_flow(Flow{direction, speed});
  const double U = speed * g.dt / g.dx;
  const double ux = U * std::cos(direction), uy = U * std::sin(direction);
  InflowResult r;
  r.crossing_steps = int(std::ceil(std::max(g.nx, g.ny) / U));

  auto deviation = [&](const std::vector<float>& u, bool interior_only, double& energy) {
    double worst = 0;
    energy = 0;
    for (int z = 0; z < g.nz; ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          const std::size_t k = g.index(x, y, z);
          const double dx_ = u[k] - ux, dy_ = u[n + k] - uy, dz_ = u[2 * n + k];
          const double d2 = dx_ * dx_ + dy_ * dy_ + dz_ * dz_;
          energy += d2;
          const bool inner = x > 0 && y > 0 && z > 0 && x < g.nx - 1 && y < g.ny - 1 && z < g.nz - 1;
          if (!interior_only || inner) worst = std::max(worst, std::sqrt(d2) / U);
        }
    return worst;
  };

  // A: uniform start, one crossing.
  f->reset(1);
  for (int s = 0; s < r.crossing_steps; ++s) f->step();
  f->check_health();
  double energy = 0;
  r.max_deviation = deviation(download(b, f->velocity(), n), true, energy);

  // B: a 20-step force pulse in a sphere of radius 3 cells at the centre, across the flow, then
  // free outflow: the disturbance must leave and nothing may grow back.
  f->reset(2);
  std::vector<float> F(3 * n, 0.0f);
  const double cx = 0.5 * (g.nx - 1), cy = 0.5 * (g.ny - 1), cz = 0.5 * (g.nz - 1);
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz);
        if (d2 > 9.0) continue;
        // Across the flow, opposite on the two sides of the centre along the flow: a pair of
        // counter-rotating eddies and no net momentum (net momentum would leave a uniform
        // sideways drift, which zero-gradient side faces rightly keep).
        const double along = (x - cx) * std::cos(direction) + (y - cy) * std::sin(direction);
        const double w = 0.5 * (1 + std::cos(kPi * std::sqrt(d2) / 3.0)) * (along >= 0 ? 1.0 : -1.0);
        const std::size_t k = g.index(x, y, z);
        F[k] = float(-1e-3 * w * std::sin(direction));
        F[n + k] = float(1e-3 * w * std::cos(direction));
      }
  b.upload(f->force(), F.data(), F.size());
  for (int s = 0; s < 20; ++s) f->step();
  f->clear_force();
  const int half = r.crossing_steps / 2;
  for (int k = 1; k <= 6; ++k) {
    for (int s = 0; s < half; ++s) f->step();
    f->check_health();
    deviation(download(b, f->velocity(), n), false, energy);
    r.pulse_energy.push_back(energy);
  }
  return r;
}

// Blob force densities, lattice units (x 1.25e6 N/m^3 at the paper's units): over the blob's
// ~100 cells (0.67 litre) a steady drag of 0.8 N against the flow and a lateral force of 1.7 N
// peak at 2 Hz, about ten times what a swimming 0.33 m koi exerts, so the case errs on the hard side.
constexpr double kBlobDrag = -1e-3;
constexpr double kBlobLateral = 2e-3;

StabilityResult paper_stability(const Backend& b, std::array<int, 3> cells, int steps, const Overrides& extra) {
  Overrides o;
  o.push_back({"cells", cells_value(cells[0], cells[1], cells[2])});
  o.push_back({"dx", 0.02});
  o.push_back({"dt", 0.004});
  o.push_back({"viscosity", 1e-6});
  for (const auto& e : extra) o.push_back(e);
  auto f = make(b, o);
  const Grid& g = f->grid();
  const std::size_t n = g.cells();
  f->set_flow(Flow{0.0, 0.59});
  f->reset(1);
  // Blob: semi-axes in cells; centre at 40% of the box along x (wake room), mid y and z.
  const double ax = 0.16 / g.dx, ay = 0.025 / g.dx, az = 0.04 / g.dx;
  const double x0 = 0.4 * (g.nx - 1), y0 = 0.5 * (g.ny - 1), z0 = 0.5 * (g.nz - 1);
  const double amp = 0.05 / g.dx, omega = 2 * kPi * 2.0 * g.dt;  // cells, rad per step
  const int bx0 = std::max(0, int(x0 - ax - 2)), bx1 = std::min(g.nx - 1, int(x0 + ax + 2));
  const int by0 = std::max(0, int(y0 - ay - amp - 2)), by1 = std::min(g.ny - 1, int(y0 + ay + amp + 2));
  const int bz0 = std::max(0, int(z0 - az - 2)), bz1 = std::min(g.nz - 1, int(z0 + az + 2));
  std::vector<float> F(3 * n, 0.0f), u(3 * n);
  StabilityResult r;
  try {
    for (int s = 0; s < steps; ++s) {
      b.download(f->velocity(), u.data(), u.size());
      const double t = double(s);
      const double yc = y0 + amp * std::sin(omega * t);
      for (int z = bz0; z <= bz1; ++z)
        for (int y = by0; y <= by1; ++y)
          for (int x = bx0; x <= bx1; ++x) {
            const std::size_t k = g.index(x, y, z);
            const double q = (x - x0) * (x - x0) / (ax * ax) + (y - yc) * (y - yc) / (ay * ay) +
                             (z - z0) * (z - z0) / (az * az);
            // Smooth indicator: 1 inside, cosine ramp over the outer part, 0 outside.
            const double w = q < 0.5 ? 1.0 : (q < 1.5 ? 0.5 * (1 + std::cos(kPi * (q - 0.5))) : 0.0);
            F[k] = float(kBlobDrag * w);
            F[n + k] = float(kBlobLateral * w * std::cos(omega * t));
            F[2 * n + k] = 0.0f;
          }
      b.upload(f->force(), F.data(), F.size());
      f->step();
      if ((s + 1) % 50 == 0 || s + 1 == steps) {
        f->check_health();
        b.download(f->velocity(), u.data(), u.size());
        for (std::size_t k = 0; k < n; ++k) {
          const double s2 = double(u[k]) * u[k] + double(u[n + k]) * u[n + k] + double(u[2 * n + k]) * u[2 * n + k];
          r.max_speed = std::max(r.max_speed, std::sqrt(s2));
        }
      }
    }
  } catch (const DivergenceError& e) {
    r.diverged = true;
    r.message = e.what();
  }
  r.steps = f->steps_done();
  return r;
}

}  // namespace rheo::lbm::validation
