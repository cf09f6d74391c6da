// A fish driven by the carangiform gait (plugins/tasks gait.hpp) in an lbm_cpu fluid: speed and
// Strouhal number measured as the swim task does.
#pragma once

#include "ibm_test_support.hpp"

#include <rheo_tasks/gait.hpp>

#include <algorithm>
#include <numbers>
#include <cstdio>

namespace rheo::ibm::test {

struct SwimResult {
  double speed_bl = 0;      // mean forward speed over the last window (along its mean heading), body lengths / s
  double speed_previous_bl = 0;  // the same over the window before it (steadiness: equal when the speed is steady)
  double tail_pp = 0;       // tail peak-to-peak excursion across the window's mean heading, m
  double strouhal = 0;      // f A / U
  double final_x = 0;
  double heading_pp = 0;    // peak-to-peak yaw of the head over the last second, rad
  double force_x = 0;       // mean fluid force on the body over the last second, N (+x: forward)
  double force_y_rms = 0;   // rms lateral fluid force on the body over the last second, N
  double slip_rms = 0;      // mean of the coupler's slip_rms over the last second, m/s
  double tail_slip_rms = 0;   // rms slip after forcing on the tail link's markers (the caudal fin) over the window, m/s
  double tail_speed_rms = 0;  // rms velocity of the same markers (the body's), m/s: the scale of that slip
  double body_mass = 0;     // kg
  double heave_mass = 0;    // heave: fluid force in phase with -acceleration / acceleration, kg
  std::vector<double> joint_pp;         // achieved joint peak-to-peak over the last second, rad
  std::vector<double> joint_target_pp;  // commanded, rad
  bool finite = true;
};

// How the fish is held and driven (measurements: README "Why the fish did not swim").
enum class Root { Free, Fixed, Towed, Heave };  // towed: forward (+x) at tow_speed; heave: y = heave_amplitude sin(2 pi f t); others held
enum class Joints { Pd, Prescribed, Straight };

struct SwimCase {
  double frequency = 2.0;
  std::vector<std::int64_t> cells = {100, 32, 16};
  int markers = 2000;
  double seconds = 3.0;
  double window = 1.0;  // s, averaging window at the end
  bool verbose = false;
  int verbose_every = 50;  // steps between printed lines
  bool profile = false;    // print flow profiles through the head at the end
  Backend backend = Backend::Cpu;
  int threads = 2;
  double kp = 1.0, kd = 0.0, joint_damping = 0.005, amplitude = 1.0;
  double dx = 0.02, dt = 0.004;
  std::map<std::string, Value> coupler;
  std::vector<std::pair<std::string, Value>> fluid_extra;
  std::map<std::string, Value> body_extra;
  Root root = Root::Free;
  Joints joints = Joints::Pd;
  double tow_speed = 0.0;  // m/s
  double heave_amplitude = 0.0;  // m
};

// The swim scenes' set-up on the paper's grid (200 x 200 x 50, 10000 markers, kernel hat2) for
// 12 s, speeds over the last 2 s: the free fish needs ~10 s to reach its speed (README, session 4).
inline SwimCase papers_grid_swim_case(double frequency) {
  SwimCase c;
  c.frequency = frequency;
  c.cells = {200, 200, 50};
  c.markers = 10000;
  c.seconds = 12.0;
  c.window = 2.0;
  c.coupler = {{"kernel", std::string("hat2")}};
  return c;
}

inline SwimResult swim_case(const SwimCase& c) {
  Scene s;
  std::vector<std::pair<std::string, Value>> fluid = {{"cells", c.cells}, {"dx", c.dx}, {"dt", c.dt}, {"viscosity", 1e-4}, {"max_speed", 0.6}};
  for (const auto& kv : c.fluid_extra) {  // later keys replace earlier ones
    auto same = std::find_if(fluid.begin(), fluid.end(), [&](const auto& f) { return f.first == kv.first; });
    if (same != fluid.end()) same->second = kv.second;
    else fluid.push_back(kv);
  }
  s.fluid = make_fluid(fluid, c.threads, c.backend);
  const double x0 = s.fluid->grid().origin[0] + 0.25 * double(c.cells[0]) * c.dx + 0.32;
  std::map<std::string, Value> body_keys = {
      {"markers", std::int64_t(c.markers)}, {"position", std::vector<double>{x0, 0.0, 0.0}}, {"joint_damping", c.joint_damping}};
  for (const auto& [k, v] : c.body_extra) body_keys[k] = v;
  auto fish = std::make_unique<fish::FishBody>(rheo::test::make_config(fish::fish_body_schema(), "body", body_keys), Context{});
  fish::FishBody* body = fish.get();
  s.bodies.push_back(std::move(fish));
  s.coupler = make_coupler(c.coupler, c.threads);
  attach(s);
  s.fluid->set_flow(Flow{0, 0});
  s.fluid->reset(1);

  tasks::gait::GaitParams gp;
  gp.frequency = c.frequency;
  // The PD torque is held over each step (the torque interface); a held damping term kd (v* - v)
  // is unstable on the light tail links, so the damping lives in the body (joint_damping,
  // evaluated inside its RK4) and the PD is P-only by default.
  gp.kp = c.kp;
  gp.kd = c.kd;
  gp.amplitude_scale = c.amplitude;
  const auto joints = body->joint_arclengths();
  const auto effort = body->effort_limits();
  const double length = body->length();

  // Prescribed coordinates: root (x, y, yaw of the nose) and/or the actuated joints.
  std::vector<int> dofs;
  const fish::VecX q_root = body->q();
  if (c.root != Root::Free) dofs = {0, 1, 2};
  const std::size_t nroot = dofs.size();
  if (c.joints != Joints::Pd)
    for (std::size_t j = 0; j < joints.size(); ++j) dofs.push_back(body->joint_dof(j));
  if (!dofs.empty()) {
    const Joints jm = c.joints;
    const Root rm = c.root;
    const double tow = c.tow_speed, heave = c.heave_amplitude, omega = 2 * std::numbers::pi * c.frequency;
    body->prescribe(dofs, [=](double t, double* q, double* v, double* a) {
      for (std::size_t k = 0; k < nroot; ++k) {
        q[k] = q_root[int(k)];
        v[k] = a[k] = 0;
      }
      if (rm == Root::Towed) {
        q[0] = q_root[0] + tow * t;
        v[0] = tow;
      }
      if (rm == Root::Heave) {
        q[1] = q_root[1] + heave * std::sin(omega * t);
        v[1] = heave * omega * std::cos(omega * t);
        a[1] = -heave * omega * omega * std::sin(omega * t);
      }
      if (jm == Joints::Prescribed) {
        // Angle, rate and (central-difference) acceleration of the gait's joint targets.
        const double h = 1e-5;
        const auto g0 = tasks::gait::joint_targets(gp, length, joints, t);
        const auto gm = tasks::gait::joint_targets(gp, length, joints, t - h);
        const auto gpl = tasks::gait::joint_targets(gp, length, joints, t + h);
        for (std::size_t j = 0; j < joints.size(); ++j) {
          q[nroot + j] = g0.angle[j];
          v[nroot + j] = g0.rate[j];
          a[nroot + j] = (gpl.rate[j] - gm.rate[j]) / (2 * h);
        }
      } else if (jm == Joints::Straight) {
        for (std::size_t j = 0; j < joints.size(); ++j) q[nroot + j] = v[nroot + j] = a[nroot + j] = 0;
      }
    });
  }
  // The tail-most marker at rest (heading +x): its lateral excursion is the tail amplitude.
  const MarkerView m0 = body->markers();
  std::size_t tail = 0;
  for (std::size_t i = 0; i < m0.count; ++i)
    if (m0.x[i] < m0.x[tail]) tail = i;

  const int steps = int(c.seconds / c.dt + 0.5), window = int(c.window / c.dt + 0.5);
  double fa = 0, aa = 0;  // heave: sums of F_y a and a^2
  double tail_slip2 = 0, tail_speed2 = 0;
  std::size_t tail_samples = 0;
  std::int32_t tail_link = 0;
  for (std::size_t i = 0; i < m0.count; ++i) tail_link = std::max(tail_link, m0.link[i]);
  double fx = 0, fy2 = 0, slip = 0, hmin = 1e9, hmax = -1e9;
  // Root positions at the windows' starts and the tail marker / heading over the last window:
  // speed and tail stroke are taken along and across the window's mean heading, so a fish that
  // veers slowly over a long run is measured on its own swimming line (as the swim task does).
  Eigen::Vector2d p_previous = Eigen::Vector2d::Zero(), p_start = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> tail_xy;
  double heading_sum = 0;
  const std::size_t nj = joints.size();
  std::vector<double> jmin(nj, 1e9), jmax(nj, -1e9), tmin(nj, 1e9), tmax(nj, -1e9);
  SwimResult r;
  for (int i = 0; i < steps; ++i) {
    const double t = i * c.dt;
    const BodyState st = body->state();
    const auto target = tasks::gait::joint_targets(gp, length, joints, t);
    body->set_joint_torques(tasks::gait::pd_torques(gp, target, st.joint_positions, st.joint_velocities, effort));
    if (i == steps - window) p_start = body->state().root.position.head<2>();
    if (i == steps - 2 * window) p_previous = body->state().root.position.head<2>();
    s.step();
    if (i >= steps - window) {
      const MarkerView m = body->markers();
      const BodyState now = body->state();
      tail_xy.emplace_back(m.x[tail], m.y[tail]);
      heading_sum += now.heading;
      hmin = std::min(hmin, now.heading);
      hmax = std::max(hmax, now.heading);
      const auto d = s.coupler->diagnostics();
      {
        // Slip left after the step's forcing on the tail link's markers (host path: the coupler's
        // markers keep the body velocity U, the prediction us and the interpolated force t).
        const Markers& mk = s.coupler->markers();
        const double vs = s.fluid->grid().velocity_scale();
        for (std::size_t k = 0; k < mk.size(); ++k) {
          if (mk.link[k] != tail_link) continue;
          const double e[3] = {mk.U[k] - mk.us[k] - mk.tx[k], mk.V[k] - mk.vs[k] - mk.ty[k], mk.W[k] - mk.ws[k] - mk.tz[k]};
          tail_slip2 += vs * vs * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
          tail_speed2 += vs * vs * (mk.U[k] * mk.U[k] + mk.V[k] * mk.V[k] + mk.W[k] * mk.W[k]);
          ++tail_samples;
        }
      }
      fx += d.at("force_x") / window;
      fy2 += d.at("force_y") * d.at("force_y") / window;
      slip += d.at("slip_rms") / window;
      if (c.root == Root::Heave) {
        // The exchange before this step acted over [t, t + dt]: the acceleration at its middle.
        const double w = 2 * std::numbers::pi * c.frequency, acc = -c.heave_amplitude * w * w * std::sin(w * (t + 0.5 * c.dt));
        fa += d.at("force_y") * acc;
        aa += acc * acc;
      }
      for (std::size_t j = 0; j < nj; ++j) {
        jmin[j] = std::min(jmin[j], now.joint_positions[j]);
        jmax[j] = std::max(jmax[j], now.joint_positions[j]);
        tmin[j] = std::min(tmin[j], target.angle[j]);
        tmax[j] = std::max(tmax[j], target.angle[j]);
      }
    }
    if (c.verbose && (i % c.verbose_every == 0))
      std::printf("  f=%.1f t=%.3f x=%.4f vx=%.4f heading=%.3f force_x=%.4f force_y=%.4f slip=%.4f\n", c.frequency, t,
                  body->state().root.position.x(), body->state().root.velocity.x(), body->state().heading,
                  s.coupler->diagnostics().at("force_x"), s.coupler->diagnostics().at("force_y"), s.coupler->diagnostics().at("slip_rms"));
  }
  if (c.profile) {
    // Lateral and axial profiles through the head's centre of mass (z at its height): density
    // deviation, u_x, u_y (lattice units).
    const Grid& g = s.fluid->grid();
    const FieldView u = s.fluid->velocity(), rho = s.fluid->density();
    const Eigen::Vector3d p = body->state().root.position;
    const int cx = int(std::lround((p.x() - g.origin[0]) / g.dx)), cy = int(std::lround((p.y() - g.origin[1]) / g.dx)),
              cz = int(std::lround((p.z() - g.origin[2]) / g.dx));
    std::printf("profile across y at x cell %d, z cell %d (rho-1, ux, uy) lattice:\n", cx, cz);
    for (int y = 0; y < g.ny; ++y) {
      const std::size_t i = g.index(cx, y, cz);
      std::printf("  y %3d  %+.5f %+.5f %+.5f\n", y, rho.data[i] - 1.0, u.data[i], u.data[u.component_stride + i]);
    }
    std::printf("profile along x at y cell %d, z cell %d (rho-1, ux, uy):\n", cy, cz);
    for (int x = 0; x < g.nx; x += 2) {
      const std::size_t i = g.index(x, cy, cz);
      std::printf("  x %3d  %+.5f %+.5f %+.5f\n", x, rho.data[i] - 1.0, u.data[i], u.data[u.component_stride + i]);
    }
    float rmin = 1e9f, rmax = -1e9f;
    for (std::size_t i = 0; i < g.cells(); ++i) {
      rmin = std::min(rmin, rho.data[i]);
      rmax = std::max(rmax, rho.data[i]);
    }
    std::printf("density range %.5f .. %.5f\n", double(rmin), double(rmax));
  }
  const BodyState end = body->state();
  r.final_x = end.root.position.x();
  r.finite = std::isfinite(r.final_x);
  const double mean_heading = tail_xy.empty() ? 0.0 : heading_sum / double(tail_xy.size());
  const Eigen::Vector2d along(std::cos(mean_heading), std::sin(mean_heading)), across(-along.y(), along.x());
  const Eigen::Vector2d p_end = end.root.position.head<2>();
  const double U = (p_end - p_start).dot(along) / c.window;
  double ymin = 1e9, ymax = -1e9;
  for (const auto& q : tail_xy) {
    ymin = std::min(ymin, q.dot(across));
    ymax = std::max(ymax, q.dot(across));
  }
  r.speed_bl = U / length;
  r.speed_previous_bl = steps >= 2 * window ? (p_start - p_previous).dot(along) / c.window / length : 0.0;
  r.tail_pp = ymax - ymin;
  r.heading_pp = hmax - hmin;
  r.strouhal = U > 0 ? c.frequency * r.tail_pp / U : 0.0;
  r.force_x = fx;
  r.force_y_rms = std::sqrt(fy2);
  r.slip_rms = slip;
  r.tail_slip_rms = tail_samples ? std::sqrt(tail_slip2 / double(tail_samples)) : 0.0;
  r.tail_speed_rms = tail_samples ? std::sqrt(tail_speed2 / double(tail_samples)) : 0.0;
  r.body_mass = body->mass();
  r.heave_mass = aa > 0 ? -fa / aa : 0.0;
  for (std::size_t j = 0; j < nj; ++j) {
    r.joint_pp.push_back(jmax[j] - jmin[j]);
    r.joint_target_pp.push_back(tmax[j] - tmin[j]);
  }
  return r;
}

inline SwimResult swim(double frequency, std::vector<std::int64_t> cells, int markers, double seconds, bool verbose = true,
                       Backend backend = Backend::Cpu, int threads = 2, double kp = 1.0, double joint_damping = 0.005,
                       const std::map<std::string, Value>& coupler = {}, double amplitude = 1.0, double kd = 0.0,
                       const std::vector<std::pair<std::string, Value>>& fluid_extra = {}) {
  SwimCase c;
  c.frequency = frequency;
  c.cells = std::move(cells);
  c.markers = markers;
  c.seconds = seconds;
  c.verbose = verbose;
  c.backend = backend;
  c.threads = threads;
  c.kp = kp;
  c.joint_damping = joint_damping;
  c.coupler = coupler;
  c.amplitude = amplitude;
  c.kd = kd;
  c.fluid_extra = fluid_extra;
  return swim_case(c);
}

}  // namespace rheo::ibm::test
