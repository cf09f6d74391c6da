#include "rheo_ibm/ibm.hpp"
#include "rheo_ibm/delta.hpp"

#include <rheo/errors.hpp>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

namespace rheo::ibm {

double peskin4(double r) { return delta::peskin4(r); }
double roma3(double r) { return delta::roma3(r); }
double hat2(double r) { return delta::hat2(r); }

namespace {


int kind_of(Kernel k) { return k == Kernel::Peskin4 ? delta::kPeskin4 : k == Kernel::Hat2 ? delta::kHat2 : delta::kRoma3; }

// Slab key of a marker: its stencil's second cell (floor(X) for Peskin's kernel, round(X) for
// Roma's, as before the hat was added: same slabs, same summation order).
inline int base_cell(Kernel k, double X) { return delta::stencil(kind_of(k), X).first + 1; }

int team(int threads) { return threads > 0 ? threads : omp_get_max_threads(); }

}  // namespace

void interpolate(Kernel k, const GridShape& g, const float* field, std::size_t stride, int components, const double* X,
                 const double* Y, const double* Z, std::size_t n, double* const* out, int threads) {
#pragma omp parallel for schedule(static) num_threads(team(threads))
  for (std::ptrdiff_t mi = 0; mi < std::ptrdiff_t(n); ++mi) {
    const std::size_t m = std::size_t(mi);
    double acc[3] = {0, 0, 0};
    delta::for_each_stencil_cell(kind_of(k), g.nx, g.ny, g.nz, X[m], Y[m], Z[m], [&](unsigned long long idx, double w) {
      for (int d = 0; d < components; ++d) acc[d] += w * double(field[std::size_t(d) * stride + idx]);
    });
    for (int d = 0; d < components; ++d) out[d][m] = acc[d];
  }
}

void spread(Kernel k, const GridShape& g, float* field, std::size_t stride, int components, const double* X, const double* Y,
            const double* Z, std::size_t n, const double* const* values, const double* weight, int threads) {
  if (n == 0) return;
  const double* coord[3] = {X, Y, Z};
  // The axis along which the markers spread most gives the most slabs.
  int axis = 0;
  double best = -1;
  for (int a = 0; a < 3; ++a) {
    const auto [lo, hi] = std::minmax_element(coord[a], coord[a] + n);
    if (*hi - *lo > best) {
      best = *hi - *lo;
      axis = a;
    }
  }
  auto slab_of = [&](std::size_t m) {
    const int b = base_cell(k, coord[axis][m]);
    return b >= 0 ? b / 4 : -((-b + 3) / 4);  // floor division
  };
  int smin = slab_of(0), smax = smin;
  std::vector<int> slab(n);
  for (std::size_t m = 0; m < n; ++m) {
    slab[m] = slab_of(m);
    smin = std::min(smin, slab[m]);
    smax = std::max(smax, slab[m]);
  }
  const int slabs = smax - smin + 1;
  std::vector<std::size_t> start(std::size_t(slabs) + 1, 0), order(n);
  for (std::size_t m = 0; m < n; ++m) ++start[std::size_t(slab[m] - smin) + 1];
  for (int s = 0; s < slabs; ++s) start[std::size_t(s) + 1] += start[std::size_t(s)];
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t m = 0; m < n; ++m) order[fill[std::size_t(slab[m] - smin)]++] = m;  // stable: index order
  }
  for (int colour = 0; colour < 2; ++colour) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(team(threads))
    for (int s = 0; s < slabs; ++s) {
      if (((s + smin) % 2 + 2) % 2 != colour) continue;
      for (std::size_t o = start[std::size_t(s)]; o < start[std::size_t(s) + 1]; ++o) {
        const std::size_t m = order[o];
        const double scale = weight ? weight[m] : 1.0;
        double v[3];
        for (int d = 0; d < components; ++d) v[d] = values[d][m] * scale;
        delta::for_each_stencil_cell(kind_of(k), g.nx, g.ny, g.nz, X[m], Y[m], Z[m], [&](unsigned long long idx, double w) {
          for (int d = 0; d < components; ++d) field[std::size_t(d) * stride + idx] += float(w * v[d]);
        });
      }
    }
  }
}

void Markers::resize(std::size_t n) {
  for (auto* v : {&X, &Y, &Z, &U, &V, &W, &dV, &us, &vs, &ws, &S, &Fx, &Fy, &Fz, &tx, &ty, &tz}) v->assign(n, 0.0);
  body.assign(n, 0);
  link.assign(n, 0);
}

Schema ibm_schema() {
  Schema s;
  s.string("kernel", "peskin4",
           "discrete delta kernel: Peskin's 4-point, Roma's 3-point or the 2-point linear hat")
      .choices({"peskin4", "roma3", "hat2"});
  s.integer("iterations", "1", 1, "direct-forcing passes per step (more than 1: multi-direct forcing)").range(1, 50);
  s.boolean("normalize", true,
            "divide each marker's forcing by its kernel overlap with all markers (needed when markers are denser than the lattice)");
  s.real("thickness", "cells", 1.0, "shell thickness a marker's area stands for: volume = area * thickness * dx").range(0.01, 10.0);
  s.real("relaxation", "1", 0.5,
         "fraction of the slip removed per forcing pass (1: full direct forcing; above ~0.6 the lattice's response overshoots)")
      .range(0.05, 1.0);
  s.string("coupling", "implicit",
           "free bodies: implicit (added-mass solve with the body, full no-slip; bodies that support it) or explicit "
           "(wrench from the slip, forcing damped by free_body_gain / (1 + forced fluid mass / link mass))")
      .choices({"implicit", "explicit"});
  s.real("free_body_gain", "1", 1.0,
         "free bodies: forcing scaled by gain / (1 + forced fluid mass / body mass) for a stable explicit coupling (< 2 is stable)")
      .range(0.01, 1.9);
  s.boolean("two_step_prediction", true,
            "predict the fluid momentum at a marker as the mean of the last two steps' (removes the period-2 instability "
            "of the lagged forcing at tau near 1/2; false: the last step's alone)");
  return s;
}

Ibm::Ibm(const Config& config, const Context& context) {
  const std::string kernel = config.get<std::string>("kernel");
  kernel_ = kernel == "roma3" ? Kernel::Roma3 : kernel == "hat2" ? Kernel::Hat2 : Kernel::Peskin4;
  iterations_ = config.get<int>("iterations");
  normalize_ = config.get<bool>("normalize");
  thickness_ = config.get<double>("thickness");
  gain_ = config.get<double>("free_body_gain");
  relaxation_ = config.get<double>("relaxation");
  coupling_ = config.get<std::string>("coupling") == "explicit" ? Coupling::Explicit : Coupling::Implicit;
  two_step_ = config.get<bool>("two_step_prediction");
  threads_ = context.threads;
}

void Ibm::attach(FluidSolver& fluid, std::span<Body* const> bodies) {
  fluid_ = &fluid;
  prev_us_.clear();
  bodies_.assign(bodies.begin(), bodies.end());
  for (Body* b : bodies_)
    if (!b) throw Error("ibm: attach got a null body");
  wrenches_.assign(bodies_.size(), {});
  implicit_.assign(bodies_.size(), false);
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    wrenches_[b].assign(bodies_[b]->num_links(), Wrench{});
    implicit_[b] = coupling_ == Coupling::Implicit && bodies_[b]->dynamic() && bodies_[b]->implicit_coupling();
  }
}

void Ibm::reset(std::uint64_t) {
  prev_us_.clear();
  for (auto& w : wrenches_) std::fill(w.begin(), w.end(), Wrench{});
  diagnostics_.clear();
}

void Ibm::gather_markers() {
  const Grid& g = fluid_->grid();
  std::size_t n = 0;
  for (Body* b : bodies_) n += b->markers().count;
  if (m_.size() != n) m_.resize(n);
  implicit_marker_.assign(n, 0);
  const double vs = g.velocity_scale();
  std::size_t o = 0;
  for (std::size_t bi = 0; bi < bodies_.size(); ++bi) {
    const MarkerView mv = bodies_[bi]->markers();
    for (std::size_t i = 0; i < mv.count; ++i, ++o) {
      m_.X[o] = (mv.x[i] - g.origin[0]) / g.dx;
      m_.Y[o] = (mv.y[i] - g.origin[1]) / g.dx;
      m_.Z[o] = (mv.z[i] - g.origin[2]) / g.dx;
      m_.U[o] = mv.vx[i] / vs;
      m_.V[o] = mv.vy[i] / vs;
      m_.W[o] = mv.vz[i] / vs;
      m_.dV[o] = mv.area[i] / (g.dx * g.dx) * thickness_;
      m_.body[o] = std::int32_t(bi);
      m_.link[o] = mv.link[i];
      implicit_marker_[o] = implicit_[bi];
    }
  }
}

void Ibm::exchange() {
  if (!fluid_) throw Error("ibm: exchange() before attach()");
  const auto t0 = std::chrono::steady_clock::now();
  const bool device = fluid_->velocity().space == MemorySpace::Device;
  if (device) {
    exchange_device();  // ibm_cuda.cu: gathers the markers (skinned on the device where bodies allow) and the wrenches
  } else {
    gather_markers();
    exchange_host();
    reduce_wrenches();
  }
  // 1 where the two-step prediction ran (host and both device paths have it).
  diagnostics_["two_step_prediction"] = two_step_ ? 1.0 : 0.0;
  seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  diagnostics_["exchange_ms"] = 1e3 * seconds_;
}

void Ibm::exchange_host() {
  const Grid& g = fluid_->grid();
  const GridShape shape{g.nx, g.ny, g.nz};
  const std::size_t n = m_.size();
  const FieldView u = fluid_->velocity();
  FieldView f = fluid_->force();
  const std::size_t cells = g.cells();
  double* us[3] = {m_.us.data(), m_.vs.data(), m_.ws.data()};
  double* tmp[3] = {m_.tx.data(), m_.ty.data(), m_.tz.data()};
  // Predicted momentum at the markers for the next step without a new force: the last step's
  // force-corrected velocity (m + F/2) plus the other half of its force: Guo forcing leaves the
  // post-collision momentum at m + F (lattice units, rho ~ 1).
  interpolate(kernel_, shape, u.data, u.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, us, threads_);
  interpolate(kernel_, shape, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, tmp, threads_);
  for (std::size_t m = 0; m < n; ++m)
    for (int d = 0; d < 3; ++d) us[d][m] += 0.5 * tmp[d][m];
  if (two_step_) {
    // The prediction is one step old (the post-collision momentum before streaming). At tau near
    // 1/2 (water-like viscosity) BGK's non-equilibrium flips sign every step, and the lagged
    // forcing answers that flip in phase: a period-2 mode grows (measured: a straight fish towed at
    // 0.1 m/s, tau 0.503: the marker force alternating sign each step, +5% per step, until a
    // lateral force of 11 N and a slip of 0.1 m/s; README). The mean of the last two predictions has
    // no period-2 part; for the body's motion (2-3 Hz against the 125 Hz step) it adds half a step of lag.
    if (prev_us_.size() != 3 * n) {
      prev_us_.resize(3 * n);
      for (int d = 0; d < 3; ++d) std::copy(us[d], us[d] + n, prev_us_.begin() + std::ptrdiff_t(std::size_t(d) * n));
    }
    for (int d = 0; d < 3; ++d)
      for (std::size_t m = 0; m < n; ++m) {
        const double now = us[d][m];
        us[d][m] = 0.5 * (now + prev_us_[std::size_t(d) * n + m]);
        prev_us_[std::size_t(d) * n + m] = now;
      }
  }
  fluid_->clear_force();
  f = fluid_->force();

  // Overlap S_m = sum_n dV_n sum_x delta(x - X_m) delta(x - X_n): what one unit of forcing on
  // every marker adds at marker m.
  if (normalize_) {
    if (scratch_.size() != cells) scratch_.assign(cells, 0.0f);
    const double* dv[1] = {m_.dV.data()};
    spread(kernel_, shape, scratch_.data(), cells, 1, m_.X.data(), m_.Y.data(), m_.Z.data(), n, dv, nullptr, threads_);
    double* s[1] = {m_.S.data()};
    interpolate(kernel_, shape, scratch_.data(), cells, 1, m_.X.data(), m_.Y.data(), m_.Z.data(), n, s, threads_);
    // Clear what we touched (the markers' bounding box plus the kernel support).
    const auto clamp_box = [](double lo, double hi, int nmax) {
      return std::pair<int, int>{std::max(0, int(std::floor(lo)) - 2), std::min(nmax - 1, int(std::floor(hi)) + 3)};
    };
    if (n > 0) {
      const auto [xl, xh] = std::minmax_element(m_.X.begin(), m_.X.end());
      const auto [yl, yh] = std::minmax_element(m_.Y.begin(), m_.Y.end());
      const auto [zl, zh] = std::minmax_element(m_.Z.begin(), m_.Z.end());
      const auto bx = clamp_box(*xl, *xh, g.nx), by = clamp_box(*yl, *yh, g.ny), bz = clamp_box(*zl, *zh, g.nz);
      for (int z = bz.first; z <= bz.second; ++z)
        for (int y = by.first; y <= by.second; ++y)
          if (bx.second >= bx.first)
            std::memset(&scratch_[g.index(bx.first, y, z)], 0, sizeof(float) * std::size_t(bx.second - bx.first + 1));
    }
  } else {
    std::fill(m_.S.begin(), m_.S.end(), 1.0);
  }

  solve_implicit_bodies();
  double* F[3] = {m_.Fx.data(), m_.Fy.data(), m_.Fz.data()};
  const double* target[3] = {m_.U.data(), m_.V.data(), m_.W.data()};
  // Direct forcing (Uhlmann 2005), divided by the overlap: the force that takes the predicted
  // momentum to the body's velocity over this step, F = (U - m) / S. (The velocity-corrected form
  // F = 2 (U - m) makes the half-step velocity U but leaves the momentum at 2U - m: an undamped
  // +-(m - U) oscillation, which with a thick kernel over a whole body interior diverges.)
  // With one pass, free bodies' fractions apply here directly (the same result as forcing in
  // full and re-spreading the scaled force, at half the cost).
  const std::vector<double> gains = iterations_ == 1 ? body_gains() : std::vector<double>(n, 1.0);
  for (std::size_t m = 0; m < n; ++m) {
    const double s = m_.S[m] > 1e-12 ? m_.S[m] : 1.0;
    for (int d = 0; d < 3; ++d) F[d][m] = gains[m] * relaxation_ * (target[d][m] - us[d][m]) / s;
  }
  const double* Fc[3] = {F[0], F[1], F[2]};
  spread(kernel_, shape, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, Fc, m_.dV.data(), threads_);
  // Multi-direct forcing: correct with what the spread force actually does at each marker.
  for (int it = 1; it < iterations_; ++it) {
    interpolate(kernel_, shape, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, tmp, threads_);
    for (std::size_t m = 0; m < n; ++m) {
      const double s = m_.S[m] > 1e-12 ? m_.S[m] : 1.0;
      for (int d = 0; d < 3; ++d) {
        // Implicitly coupled bodies were solved for the first pass alone.
        const double dF = implicit_marker_[m] ? 0.0 : relaxation_ * (target[d][m] - (us[d][m] + tmp[d][m])) / s;
        F[d][m] += dF;
        tmp[d][m] = dF;
      }
    }
    const double* dF[3] = {tmp[0], tmp[1], tmp[2]};
    spread(kernel_, shape, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, dF, m_.dV.data(), threads_);
  }
  if (iterations_ > 1) relax_free_bodies(f);
  // Slip left after forcing (diagnostic, end-of-step momentum vs body velocity), m/s.
  interpolate(kernel_, shape, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), n, tmp, threads_);
  double slip2 = 0;
  for (std::size_t m = 0; m < n; ++m)
    for (int d = 0; d < 3; ++d) {
      const double e = target[d][m] - (us[d][m] + tmp[d][m]);
      slip2 += e * e;
    }
  diagnostics_["slip_rms"] = n ? std::sqrt(slip2 / double(n)) * g.velocity_scale() : 0.0;
}

void Ibm::solve_implicit_bodies() {
  // Implicit coupling (rheo::Body::solve_coupled_step): each marker's forcing pass moves the fluid
  // mass mu = relaxation * rho dx^3 dV / S from u* toward the body's velocity; the body solves its
  // step with that added mass and returns its markers' end-of-step velocities, the targets of the
  // forcing below. Fluid and body then exchange exactly the same momentum.
  const Grid& g = fluid_->grid();
  const double vs = g.velocity_scale();
  const double cell_mass = g.density * g.dx * g.dx * g.dx;
  std::size_t offset = 0;
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const std::size_t count = bodies_[b]->markers().count;
    if (implicit_[b]) {
      mu_.resize(count);
      u_star_.resize(3 * count);
      u_end_.resize(3 * count);
      for (std::size_t i = 0; i < count; ++i) {
        const std::size_t m = offset + i;
        const double s = m_.S[m] > 1e-12 ? m_.S[m] : 1.0;
        mu_[i] = relaxation_ * cell_mass * m_.dV[m] / s;
        u_star_[i] = m_.us[m] * vs;
        u_star_[count + i] = m_.vs[m] * vs;
        u_star_[2 * count + i] = m_.ws[m] * vs;
      }
      bodies_[b]->solve_coupled_step(g.dt, mu_, u_star_, u_end_);
      for (std::size_t i = 0; i < count; ++i) {
        const std::size_t m = offset + i;
        m_.U[m] = u_end_[i] / vs;
        m_.V[m] = u_end_[count + i] / vs;
        m_.W[m] = u_end_[2 * count + i] / vs;
      }
    }
    offset += count;
  }
}

std::vector<double> Ibm::body_gains() {
  // Explicit coupling of a free body: per step the forcing removes the slip e from the fluid and
  // hands the body the reaction, so e' = e (1 - k (1 + M_f / m)), with k the fraction of the
  // full direct-forcing force applied and M_f = sum(dV / S) rho dx^3 the fluid mass that full
  // forcing accelerates in one step. With the delta kernel's width M_f exceeds a body's own mass
  // (a 2.5-cell-thick fish: ~4x, its tail link ~20x), and full forcing oscillates and diverges.
  // So each link's markers get k = gain / (1 + M_f,link / m_link) (gain 1: that link's slip mode
  // is damped in one step; whole-body modes then are too, since sum k M_f <= m); fixed and
  // prescribed bodies get full forcing. The price: a free body's no-slip is enforced over
  // ~1 + M_f / m steps instead of one. Returns one factor per marker.
  const Grid& g = fluid_->grid();
  const double cell_mass = g.density * g.dx * g.dx * g.dx;
  std::vector<std::vector<double>> mf(bodies_.size()), k(bodies_.size());
  for (std::size_t b = 0; b < bodies_.size(); ++b) mf[b].assign(bodies_[b]->num_links(), 0.0);
  for (std::size_t m = 0; m < m_.size(); ++m)
    mf[std::size_t(m_.body[m])][std::size_t(m_.link[m])] += m_.dV[m] / std::max(m_.S[m], 1e-12) * cell_mass;
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const auto masses = bodies_[b]->link_masses();
    k[b].assign(mf[b].size(), 1.0);
    double kmin = 1.0, total = 0;
    for (std::size_t l = 0; l < mf[b].size(); ++l) {
      if (bodies_[b]->dynamic() && !implicit_[b] && l < masses.size() && masses[l] > 0)
        k[b][l] = std::min(1.0, gain_ / (1.0 + mf[b][l] / masses[l]));
      kmin = std::min(kmin, k[b][l]);
      total += mf[b][l];
    }
    const std::string p = b == 0 ? "" : "body" + std::to_string(b) + ".";
    diagnostics_[p + "forcing_fraction_min"] = kmin;
    diagnostics_[p + "forced_fluid_mass"] = total;
  }
  std::vector<double> per_marker(m_.size());
  for (std::size_t m = 0; m < m_.size(); ++m) per_marker[m] = k[std::size_t(m_.body[m])][std::size_t(m_.link[m])];
  return per_marker;
}

void Ibm::relax_free_bodies(FieldView& f) {
  const auto k = body_gains();
  if (std::all_of(k.begin(), k.end(), [](double x) { return x == 1.0; })) return;
  for (std::size_t m = 0; m < m_.size(); ++m) {
    const double km = k[m];
    m_.Fx[m] *= km;
    m_.Fy[m] *= km;
    m_.Fz[m] *= km;
  }
  const Grid& g = fluid_->grid();
  fluid_->clear_force();
  f = fluid_->force();
  const double* Fc[3] = {m_.Fx.data(), m_.Fy.data(), m_.Fz.data()};
  spread(kernel_, GridShape{g.nx, g.ny, g.nz}, f.data, f.component_stride, 3, m_.X.data(), m_.Y.data(), m_.Z.data(), m_.size(), Fc,
         m_.dV.data(), threads_);
}

void Ibm::reduce_wrenches() {
  const Grid& g = fluid_->grid();
  // Lattice force density x lattice volume -> newtons.
  const double to_newton = g.force_density_scale() * g.dx * g.dx * g.dx;
  std::vector<std::vector<Eigen::Vector3d>> com(bodies_.size());
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const BodyState st = bodies_[b]->state();
    for (const auto& l : st.links) com[b].push_back(l.position);
    std::fill(wrenches_[b].begin(), wrenches_[b].end(), Wrench{});
  }
  double smin = 1e300, smax = 0;
  for (std::size_t m = 0; m < m_.size(); ++m) {
    const std::size_t b = std::size_t(m_.body[m]);
    const std::size_t k = std::size_t(m_.link[m]);
    // The body receives minus what the fluid receives.
    const Eigen::Vector3d on_body = -to_newton * m_.dV[m] * Eigen::Vector3d(m_.Fx[m], m_.Fy[m], m_.Fz[m]);
    const Eigen::Vector3d x(g.origin[0] + m_.X[m] * g.dx, g.origin[1] + m_.Y[m] * g.dx, g.origin[2] + m_.Z[m] * g.dx);
    wrenches_[b][k].force += on_body;
    wrenches_[b][k].torque += (x - com[b][k]).cross(on_body);
    smin = std::min(smin, m_.S[m]);
    smax = std::max(smax, m_.S[m]);
  }
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    if (!implicit_[b]) bodies_[b]->apply_wrenches(wrenches_[b]);  // implicit: solved with the fluid
    Eigen::Vector3d F = Eigen::Vector3d::Zero(), T = Eigen::Vector3d::Zero();
    for (const auto& w : wrenches_[b]) F += w.force;
    const std::string p = b == 0 ? "" : "body" + std::to_string(b) + ".";
    diagnostics_[p + "force_x"] = F.x();
    diagnostics_[p + "force_y"] = F.y();
    diagnostics_[p + "force_z"] = F.z();
    for (std::size_t k = 0; k < wrenches_[b].size(); ++k) T += wrenches_[b][k].torque + (com[b][k] - com[b][0]).cross(wrenches_[b][k].force);
    diagnostics_[p + "torque_z"] = T.z();  // about the root link's centre of mass
  }
  diagnostics_["markers"] = double(m_.size());
  diagnostics_["overlap_min"] = m_.size() ? smin : 0.0;
  diagnostics_["overlap_max"] = smax;
}

#ifndef RHEO_IBM_CUDA
struct Ibm::Device {};
void Ibm::exchange_device() {
  throw Error("ibm: the fluid's fields are on the GPU but this ibm plugin was built without CUDA (RHEO_HAVE_CUDA off)");
}
#endif

// With CUDA, ibm_cuda.cu (where Device is complete) defines the destructor.
#ifndef RHEO_IBM_CUDA
Ibm::~Ibm() { delete device_; }
#endif

void register_ibm_plugins(Registry& r) {
  r.add<Coupler>("ibm", "immersed-boundary coupling: direct forcing with a Peskin/Roma delta kernel (OpenMP or CUDA)", ibm_schema(),
                 [](const Config& c, const Context& x) { return std::make_unique<Ibm>(c, x); });
}

}  // namespace rheo::ibm
