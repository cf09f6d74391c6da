#include "rheo_fish/bodies.hpp"

#include <rheo/errors.hpp>

#include <Eigen/Cholesky>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <tuple>

namespace rheo::fish {

void SkinnedMarkers::resize_output() {
  const std::size_t n = rest.size();
  x.assign(n, 0.0);
  y.assign(n, 0.0);
  z.assign(n, 0.0);
  vx.assign(n, 0.0);
  vy.assign(n, 0.0);
  vz.assign(n, 0.0);
}

MarkerView SkinnedMarkers::view() const {
  MarkerView m;
  m.count = rest.size();
  m.x = x.data();
  m.y = y.data();
  m.z = z.data();
  m.vx = vx.data();
  m.vy = vy.data();
  m.vz = vz.data();
  m.area = area.data();
  m.link = main_link.data();
  return m;
}

Schema fish_body_schema() {
  Schema s;
  s.string("root", "planar", "root joint of the head: planar (x, y, yaw; z fixed) or free (6 DOF)").choices({"planar", "free"});
  s.real("length", "m", 0.32, "body length of the built-in fish (nose to tail tip)").range(0.01, 10.0);
  s.real("width", "m", 0.05, "largest width of the built-in fish").range(0.001, 10.0);
  s.real("height", "m", 0.08, "largest height of the built-in fish (body and caudal fin)").range(0.001, 10.0);
  s.string("mesh", "", "OBJ surface mesh instead of the built-in fish (nose toward +x, z up); empty: built-in");
  s.real("mesh_scale", "1", 1.0, "factor applied to the OBJ mesh coordinates (to metres)").range(1e-6, 1e6);
  s.real("density", "kg/m^3", 1000.0, "body density (1000: neutrally buoyant in the default fluid)").range(1.0, 1e5);
  s.reals("joint_positions", "1", {0.3, 0.45, 0.6, 0.75}, "actuated joints' distances from the nose, fractions of the length, increasing").range(0.01, 0.99);
  s.reals("joint_limits", "rad", {0.13, 0.52, 0.52, 0.52}, "symmetric limit of each actuated joint (one value: all)").range(0.0, 3.1);
  s.real("effort_limit", "N m", 2.0, "largest torque of each actuated joint (FishGym koi: 2)").range(0.0, 1e4);
  s.real("joint_stiffness", "N m/rad", 0.0, "passive spring of each actuated joint toward zero").range(0.0, 1e4);
  s.real("joint_damping", "N m s/rad", 0.0, "passive damping of each actuated joint").range(0.0, 1e4);
  s.reals("passive_joint_positions", "1", {}, "unactuated (tail) joints' distances from the nose, fractions of the length").range(0.01, 0.99);
  s.real("passive_joint_limit", "rad", 0.52, "symmetric limit of the passive joints").range(0.0, 3.1);
  s.real("passive_stiffness", "N m/rad", 0.02, "spring of each passive joint toward zero").range(0.0, 1e4);
  s.real("passive_damping", "N m s/rad", 0.0005, "damping of each passive joint").range(0.0, 1e4);
  s.integer("markers", "1", 10000, "surface markers (Poisson-disk samples) for the coupler").range(10, 2000000);
  s.integer("marker_seed", "1", 1, "seed of the marker sampling (same seed, same markers)").min(0);
  s.real("candidate_factor", "1", 20.0, "candidates per marker for weighted sample elimination").range(2.0, 50.0);
  s.real("marker_inset", "m", 0.0,
         "built-in fish: markers this far inside the surface, each cross-section's half-width and half-height reduced "
         "(at least to 0: thin parts collapse onto the mid-plane); with the ibm coupler try 0.5 dx (README, swimming)")
      .range(0.0, 1.0);
  s.real("marker_inset_floor", "m", 0.0,
         "built-in fish, with marker_inset: a cross-section moves in only by as much as its smaller half-extent exceeds "
         "this (at most marker_inset), so parts thinner than the floor (caudal fin, peduncle) keep their markers on the "
         "surface; 0: the full inset everywhere (Breugem 2012's retraction is for bodies thicker than the kernel)")
      .range(0.0, 1.0);
  s.real("skin_blend", "1", 0.02, "half-width of the skinning blend across each joint, fraction of the length").range(0.0, 0.2);
  s.integer("substeps", "1", 4, "RK4 substeps per step (body time step = step / substeps)").range(1, 1000);
  s.real("mass_resolution", "m", 0.0005, "grid spacing of the mass-property integration").range(1e-6, 0.1);
  s.reals("position", "m", {0.0, 0.0, 0.0}, "initial centre of mass of the head link (x, y, z)").length(3);
  s.real("heading", "rad", 0.0, "initial yaw of the head's forward (+x) axis").range(-7.0, 7.0);
  s.reals("initial_joint_velocities", "rad/s", {}, "initial velocity of each actuated joint (empty: at rest)");
  return s;
}

namespace {

struct JointDef {
  double s;
  bool actuated;
  double limit, stiffness, damping;
};

// The last few results of a pure function of a mesh and parameters (a std::tuple), the mesh and
// the parameters compared exactly, so a hit is bitwise what a fresh computation gives.
template <class Params, class Result>
class MeshMemo {
 public:
  template <class Compute>
  Result get(const TriMesh& mesh, const Params& params, Compute&& compute) {
    {
      const std::lock_guard<std::mutex> guard(lock_);
      for (const Entry& e : entries_)
        if (e.params == params && e.triangles == mesh.triangles && e.vertices == mesh.vertices) return e.result;
    }
    Result result = compute();
    const std::lock_guard<std::mutex> guard(lock_);
    entries_.push_back(Entry{mesh.vertices, mesh.triangles, params, result});
    if (entries_.size() > 4) entries_.pop_front();
    return result;
  }

 private:
  struct Entry {
    std::vector<Vec3> vertices;
    std::vector<std::array<int, 3>> triangles;
    Params params;
    Result result;
  };
  std::mutex lock_;
  std::deque<Entry> entries_;
};

// sample_surface is a pure function of (mesh, count, seed, candidate factor) and costs ~8 s per
// 10000 markers on the 2-core machine (~3 s per case on the GPU host: most of a 1 cm swim case's
// wall time there); studies that build the same fish many times in one process (the towed-force
// and resolution sweeps: one body per case) pay it once.
SurfaceSamples sample_surface_memo(const TriMesh& mesh, std::size_t count, std::uint64_t seed, double candidate_factor) {
  static MeshMemo<std::tuple<std::size_t, std::uint64_t, double>, SurfaceSamples> memo;
  return memo.get(mesh, {count, seed, candidate_factor}, [&] { return sample_surface(mesh, count, seed, candidate_factor); });
}

// link_mass_properties (a voxel integration at mass_resolution: ~20% of a small CI swim case's
// time) is as pure; kept for the same reason.
std::vector<MassProperties> link_mass_properties_memo(const TriMesh& mesh, const std::vector<double>& cuts, double density,
                                                      double resolution) {
  static MeshMemo<std::tuple<std::vector<double>, double, double>, std::vector<MassProperties>> memo;
  return memo.get(mesh, {cuts, density, resolution}, [&] { return link_mass_properties(mesh, cuts, density, resolution); });
}

Mat3 yaw_matrix(double heading) { return Eigen::AngleAxisd(heading, Vec3::UnitZ()).toRotationMatrix(); }

// The top two links of a skinning weight vector.
void top_two(const std::vector<double>& w, std::array<std::int32_t, 2>& links, std::array<double, 2>& weights) {
  std::vector<std::size_t> order(w.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return w[a] > w[b]; });
  links = {std::int32_t(order[0]), -1};
  weights = {1.0, 0.0};
  if (w.size() > 1 && w[order[1]] > 0) {
    links[1] = std::int32_t(order[1]);
    const double sum = w[order[0]] + w[order[1]];
    weights = {w[order[0]] / sum, w[order[1]] / sum};
  }
}

}  // namespace

FishBody::FishBody(const Config& config, const Context& context) {
  planar_ = config.get<std::string>("root") == "planar";
  substeps_ = config.get<int>("substeps");
  const std::string mesh_file = config.get<std::string>("mesh");
  if (mesh_file.empty()) {
    length_ = config.get<double>("length");
    mesh_ = make_fish_mesh(length_, config.get<double>("width"), config.get<double>("height"));
  } else {
    try {
      mesh_ = load_obj_mesh(mesh_file, config.get<double>("mesh_scale"));
    } catch (const std::exception& e) {
      config.fail("mesh", e.what());
    }
    length_ = mesh_.bbox_max().x() - mesh_.bbox_min().x();
  }

  const auto positions = config.get<std::vector<double>>("joint_positions");
  auto limits = config.get<std::vector<double>>("joint_limits");
  if (limits.size() == 1) limits.assign(positions.size(), limits[0]);
  if (limits.size() != positions.size())
    config.fail("joint_limits", "needs one value or one per actuated joint (" + std::to_string(positions.size()) + "), got " +
                                    std::to_string(limits.size()));
  for (std::size_t k = 1; k < positions.size(); ++k)
    if (positions[k] <= positions[k - 1]) config.fail("joint_positions", "must be increasing (nose to tail)");
  std::vector<JointDef> joints;
  for (std::size_t k = 0; k < positions.size(); ++k)
    joints.push_back({positions[k], true, limits[k], config.get<double>("joint_stiffness"), config.get<double>("joint_damping")});
  for (double s : config.get<std::vector<double>>("passive_joint_positions"))
    joints.push_back({s, false, config.get<double>("passive_joint_limit"), config.get<double>("passive_stiffness"),
                      config.get<double>("passive_damping")});
  std::stable_sort(joints.begin(), joints.end(), [](const JointDef& a, const JointDef& b) { return a.s < b.s; });
  const double blend = config.get<double>("skin_blend");
  for (std::size_t k = 0; k < joints.size(); ++k) {
    const double gap = k == 0 ? joints[0].s : joints[k].s - joints[k - 1].s;
    if (gap < 2.0 * blend + 1e-9)
      config.fail(joints[k].actuated ? "joint_positions" : "passive_joint_positions",
                  "joints must be increasing and at least 2 x skin_blend (" + std::to_string(2 * blend) + ") apart from each other and the nose");
  }
  if (!joints.empty() && 1.0 - joints.back().s < 2.0 * blend)
    config.fail("skin_blend", "the last joint is closer than 2 x skin_blend to the tail");

  links_ = joints.size() + 1;
  link_origin_.assign(links_, Vec3::Zero());
  for (std::size_t k = 0; k < joints.size(); ++k) {
    cuts_.push_back(-joints[k].s * length_);
    link_origin_[k + 1] = Vec3(cuts_.back(), 0, 0);
    limit_.push_back(joints[k].limit);
    stiffness_.push_back(joints[k].stiffness);
    damping_.push_back(joints[k].damping);
    if (joints[k].actuated) actuated_.push_back(k);
  }
  effort_.assign(actuated_.size(), config.get<double>("effort_limit"));
  torque_.assign(actuated_.size(), 0.0);
  wrench_.assign(links_, Wrench{});

  const double density = config.get<double>("density");
  props_ = link_mass_properties_memo(mesh_, cuts_, density, config.get<double>("mass_resolution"));
  for (std::size_t k = 0; k < links_; ++k)
    if (props_[k].mass <= 0)
      config.fail("mass_resolution", "link " + std::to_string(k) + " has no volume at this resolution (joints too close, or mesh too thin)");
  volume_ = mass_ = 0;
  for (const auto& p : props_) {
    volume_ += p.volume;
    mass_ += p.mass;
  }

  // Dynamics model: planar root = x and y slides and a yaw hinge through two massless connectors;
  // free root = one 6-DOF joint. Links hinge about their z axis at each joint.
  auto link_inertia = [&](std::size_t k) {
    return spatial_inertia(props_[k].mass, props_[k].com - link_origin_[k], props_[k].inertia);
  };
  if (planar_) {
    model_.add_body({-1, JointType::Px, Transform{}, Mat6::Zero()});
    model_.add_body({0, JointType::Py, Transform{}, Mat6::Zero()});
    model_.add_body({1, JointType::Rz, Transform{}, link_inertia(0)});
    first_link_body_ = 2;
  } else {
    model_.add_body({-1, JointType::Free, Transform{}, link_inertia(0)});
    first_link_body_ = 0;
  }
  for (std::size_t k = 1; k < links_; ++k) {
    Transform tree;
    tree.r = link_origin_[k] - link_origin_[k - 1];
    model_.add_body({first_link_body_ + int(k) - 1, JointType::Rz, tree, link_inertia(k)});
    joint_v_.push_back(model_.v_index(first_link_body_ + int(k)));
  }

  auto p = config.get<std::vector<double>>("position");
  if (p.size() != 3) config.fail("position", "needs 3 numbers (x, y, z)");
  initial_position_ = Eigen::Vector3d(p[0], p[1], p[2]);
  initial_heading_ = config.get<double>("heading");
  initial_joint_velocity_ = config.get<std::vector<double>>("initial_joint_velocities");
  if (!initial_joint_velocity_.empty() && initial_joint_velocity_.size() != actuated_.size())
    config.fail("initial_joint_velocities", "needs one value per actuated joint (" + std::to_string(actuated_.size()) + ")");

  // Markers: Poisson-disk samples of the rest surface, skinned to the links.
  const auto samples = sample_surface_memo(mesh_, std::size_t(config.get<int>("markers")),
                                      std::uint64_t(config.get<std::int64_t>("marker_seed")), config.get<double>("candidate_factor"));
  markers_.rest = samples.points;
  markers_.area = samples.area;
  const double inset = config.get<double>("marker_inset");
  if (inset > 0) {
    if (!mesh_file.empty()) config.fail("marker_inset", "works with the built-in fish only (mesh is set)");
    const double width = config.get<double>("width"), height = config.get<double>("height");
    if (inset >= 0.5 * std::max(width, height)) config.fail("marker_inset", "must be below half the fish's width and height");
    // Each marker keeps its angle on its elliptic cross-section; the ellipse shrinks by `inset`,
    // or with a floor by as much as its smaller half-extent exceeds the floor (at most `inset`).
    const double floor = config.get<double>("marker_inset_floor");
    for (auto& pt : markers_.rest) {
      const auto [a, b] = fish_half_extents(std::clamp(-pt.x() / length_, 0.0, 1.0), width, height);
      const double here = floor > 0 ? std::clamp(std::min(a, b) - floor, 0.0, inset) : inset;
      if (a > 0) pt.y() *= std::max(a - here, 0.0) / a;
      if (b > 0) pt.z() *= std::max(b - here, 0.0) / b;
    }
  }
  for (const auto& pt : markers_.rest) {
    std::array<std::int32_t, 2> l;
    std::array<double, 2> w;
    top_two(skinning_weights(pt.x(), cuts_, blend * length_), l, w);
    markers_.links.push_back(l);
    markers_.weights.push_back(w);
    markers_.main_link.push_back(l[0]);
  }
  markers_.resize_output();
  for (const auto& pt : mesh_.vertices) {
    std::array<std::int32_t, 2> l;
    std::array<double, 2> w;
    top_two(skinning_weights(pt.x(), cuts_, blend * length_), l, w);
    vertex_links_.push_back(l);
    vertex_weights_.push_back(w);
  }
  if (context.log)
    context.log->info("fish_body: " + std::to_string(links_) + " links, mass " + std::to_string(mass_) + " kg, volume " +
                      std::to_string(volume_) + " m^3, " + std::to_string(markers_.rest.size()) + " markers, surface " +
                      std::to_string(samples.mesh_area) + " m^2");
  reset(0);
}

void FishBody::reset(std::uint64_t) {
  time_ = 0;
  q_ = model_.neutral_configuration();
  v_ = VecX::Zero(model_.nv());
  set_root_pose(initial_position_, initial_heading_);
  for (std::size_t a = 0; a < initial_joint_velocity_.size(); ++a) v_[joint_v_[actuated_[a]]] = initial_joint_velocity_[a];
  std::fill(torque_.begin(), torque_.end(), 0.0);
  wrench_.assign(links_, Wrench{});
  snap_prescribed(0.0);
  update_markers();
}

void FishBody::set_root_pose(const Eigen::Vector3d& position, double heading) {
  const Vec3 nose = position - yaw_matrix(heading) * props_[0].com;
  if (planar_) {
    q_[0] = nose.x();
    q_[1] = nose.y();
    q_[2] = heading;
    model_.body(0).tree.r = Vec3(0, 0, nose.z());
  } else {
    q_.segment<3>(0) = nose;
    const Eigen::Quaterniond rot(Eigen::AngleAxisd(heading, Vec3::UnitZ()));
    q_[3] = rot.w();
    q_[4] = rot.x();
    q_[5] = rot.y();
    q_[6] = rot.z();
  }
  v_.setZero();
  coupled_pending_ = false;
  update_markers();
}

void FishBody::set_joint_torques(std::span<const double> torques) {
  if (torques.size() != actuated_.size())
    throw Error("fish_body: set_joint_torques got " + std::to_string(torques.size()) + " torques for " +
                std::to_string(actuated_.size()) + " actuated joints");
  for (std::size_t a = 0; a < torques.size(); ++a) {
    if (!std::isfinite(torques[a])) throw Error("fish_body: non-finite joint torque");
    torque_[a] = std::clamp(torques[a], -effort_[a], effort_[a]);
  }
}

void FishBody::apply_wrenches(std::span<const Wrench> wrenches) {
  if (wrenches.size() != links_)
    throw Error("fish_body: apply_wrenches got " + std::to_string(wrenches.size()) + " wrenches for " + std::to_string(links_) + " links");
  wrench_.assign(wrenches.begin(), wrenches.end());
}

std::vector<Vec6> FishBody::external_forces(const VecX& q) const {
  // No wrench (the implicit coupling's step holds none): no forces, the dynamics skip them.
  if (std::all_of(wrench_.begin(), wrench_.end(), [](const Wrench& w) { return w.force.isZero(0.0) && w.torque.isZero(0.0); })) return {};
  std::vector<Vec6> f(model_.num_bodies(), Vec6::Zero());
  const auto X0 = model_.kinematics(q);
  for (std::size_t k = 0; k < links_; ++k) {
    const int b = link_body(k);
    const Mat3& E = X0[b].E;  // world -> link rotation
    const Vec3 com_offset = E.transpose() * (props_[k].com - link_origin_[k]);
    const Vec3 moment = wrench_[k].torque + com_offset.cross(wrench_[k].force);  // about the link origin
    f[b].head<3>() = E * moment;
    f[b].tail<3>() = E * wrench_[k].force;
  }
  return f;
}

VecX FishBody::acceleration(const VecX& q, const VecX& v, double t) const {
  VecX tau = VecX::Zero(model_.nv());
  for (std::size_t j = 0; j < joint_v_.size(); ++j) {
    const int iv = joint_v_[j];
    const int iq = q_of_v(iv);
    tau[iv] = -stiffness_[j] * q[iq] - damping_[j] * v[iv];
  }
  for (std::size_t a = 0; a < actuated_.size(); ++a) tau[joint_v_[actuated_[a]]] += torque_[a];
  if (prescribed_.empty()) return model_.forward_dynamics(q, v, tau, external_forces(q));
  // Constrained: M a = tau - C with the prescribed accelerations given; the free rows solved.
  const std::size_t np = prescribed_.size();
  std::vector<double> qp(np), vp(np), ap(np);
  motion_(t, qp.data(), vp.data(), ap.data());
  const MatX M = model_.mass_matrix(q);
  VecX rhs = tau - model_.bias_forces(q, v, external_forces(q));
  for (std::size_t k = 0; k < np; ++k) rhs -= M.col(prescribed_[k]) * ap[k];
  for (std::size_t k = 0; k < np; ++k) rhs[prescribed_[k]] = ap[k];
  return constrained(M).ldlt().solve(rhs);
}

MatX FishBody::constrained(MatX M) const {
  for (int d : prescribed_) {
    M.row(d).setZero();
    M.col(d).setZero();
    M(d, d) = 1.0;
  }
  return M;
}

void FishBody::snap_prescribed(double t) {
  if (prescribed_.empty()) return;
  const std::size_t np = prescribed_.size();
  std::vector<double> qp(np), vp(np), ap(np);
  motion_(t, qp.data(), vp.data(), ap.data());
  for (std::size_t k = 0; k < np; ++k) {
    q_[q_of_v(prescribed_[k])] = qp[k];
    v_[prescribed_[k]] = vp[k];
  }
}

void FishBody::prescribe(std::vector<int> dofs, PrescribedMotion motion) {
  for (int d : dofs) {
    if (d < 0 || d >= model_.nv()) throw Error("fish_body: prescribe got coordinate " + std::to_string(d) + " of " + std::to_string(model_.nv()));
    if (!planar_ && d < 6) throw Error("fish_body: root coordinates can be prescribed only with the planar root");
  }
  if (!dofs.empty() && !motion) throw Error("fish_body: prescribe needs a motion");
  prescribed_ = std::move(dofs);
  motion_ = std::move(motion);
  coupled_pending_ = false;
  snap_prescribed(time_);
  update_markers();
}

bool FishBody::enforce_joint_limits(double h, const VecX& accel) {
  // Speculative joint stops: a joint whose predicted angle at the end of the substep,
  // q + h v + h^2 a / 2, passes its limit gets an inelastic joint-space impulse that makes it
  // arrive at the limit instead. Joint-space impulses are internal: linear and angular momentum are
  // unchanged. Gauss-Seidel sweeps handle joints coupled through the mass matrix.
  auto qi = [&](std::size_t j) { return joint_v_[j] + (planar_ ? 0 : 1); };
  auto predicted = [&](std::size_t j) {
    const int iv = joint_v_[j];
    return q_[qi(j)] + h * v_[iv] + 0.5 * h * h * accel[iv];
  };
  std::vector<std::size_t> active;
  for (std::size_t j = 0; j < joint_v_.size(); ++j)
    if (std::abs(predicted(j)) > limit_[j] * (1 + 1e-12) + 1e-12 &&
        std::find(prescribed_.begin(), prescribed_.end(), joint_v_[j]) == prescribed_.end())
      active.push_back(j);
  if (active.empty()) return false;
  const auto M = constrained(model_.mass_matrix(q_)).ldlt();
  std::vector<VecX> column(active.size());
  for (std::size_t a = 0; a < active.size(); ++a) column[a] = M.solve(VecX::Unit(model_.nv(), joint_v_[active[a]]));
  for (int sweep = 0; sweep < 8; ++sweep)
    for (std::size_t a = 0; a < active.size(); ++a) {
      const std::size_t j = active[a];
      const int iv = joint_v_[j];
      const double end = predicted(j);
      if (std::abs(end) <= limit_[j]) continue;
      const double stop = end > 0 ? limit_[j] : -limit_[j];
      const double target = (stop - q_[qi(j)] - 0.5 * h * h * accel[iv]) / h;
      v_ += ((target - v_[iv]) / column[a][iv]) * column[a];
    }
  return true;
}

void FishBody::integrate(double dt) {
  const double h = dt / substeps_, t0 = time_;
  for (int s = 0; s < substeps_; ++s) {
    // Classical RK4 on (q, v); torques and world-frame wrenches held over the step.
    const double t = t0 + s * h;
    VecX a1 = acceleration(q_, v_, t);
    for (int pass = 0; pass < 4 && enforce_joint_limits(h, a1); ++pass) a1 = acceleration(q_, v_, t);
    const VecX r1 = model_.configuration_rate(q_, v_);
    const VecX q2 = q_ + 0.5 * h * r1, v2 = v_ + 0.5 * h * a1;
    const VecX a2 = acceleration(q2, v2, t + 0.5 * h), r2 = model_.configuration_rate(q2, v2);
    const VecX q3 = q_ + 0.5 * h * r2, v3 = v_ + 0.5 * h * a2;
    const VecX a3 = acceleration(q3, v3, t + 0.5 * h), r3 = model_.configuration_rate(q3, v3);
    const VecX q4 = q_ + h * r3, v4 = v_ + h * a3;
    const VecX a4 = acceleration(q4, v4, t + h), r4 = model_.configuration_rate(q4, v4);
    q_ += (h / 6.0) * (r1 + 2 * r2 + 2 * r3 + r4);
    v_ += (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4);
    model_.normalize(q_);
    snap_prescribed(t + h);  // removes RK4's error on the prescribed coordinates
  }
}

void FishBody::step(double dt) {
  if (!(dt > 0)) throw Error("fish_body: step needs dt > 0");
  if (coupled_pending_) {
    if (std::abs(dt - coupled_dt_) > 1e-12 * coupled_dt_)
      throw Error("fish_body: step(" + std::to_string(dt) + ") after solve_coupled_step(" + std::to_string(coupled_dt_) +
                  "): the coupled step was solved for another time step");
    q_ = coupled_q_;
    v_ = coupled_v_;
    coupled_pending_ = false;
  } else {
    integrate(dt);
  }
  time_ += dt;
  if (!q_.allFinite() || !v_.allFinite()) throw DivergenceError("fish_body: the body state became non-finite");
}

// Implicit added-mass coupling (rheo::Body::solve_coupled_step). Full direct forcing makes the
// fluid at each marker move with the marker; so for one step the fluid mass mu_i the forcing
// accelerates is treated as attached to the marker's link(s) (split by the skinning weights):
//  1. it merges with the body at the step's start, inelastically: (M + A) v+ = M v + b, with
//     A = sum_i mu_i J_i^T J_i (the attached masses' joint-space inertia) and b = sum_i mu_i J_i^T u*_i
//     (their momentum, the fluid's velocity u*_i);
//  2. the body with the attached masses (link inertias + their point-mass inertia) runs its own
//     dynamics over dt (torques, springs, joint stops: RK4, as step() does): (q_end, v_end);
//  3. the masses detach moving with the markers, U_i = J_i(q_end) v_end: the forcing's targets.
// Body + attached fluid conserve momentum through 2 (to RK4's accuracy) and 1 is exact, so the body
// loses exactly the momentum sum mu_i (U_i - u*_i) the fluid gains, at any mass ratio; and a light
// tail moves during the step as heavily as the fluid it drags.
void FishBody::solve_coupled_step(double dt, std::span<const double> mu, std::span<const double> u_star,
                                  std::span<double> marker_velocity) {
  if (!(dt > 0)) throw Error("fish_body: solve_coupled_step needs dt > 0");
  const std::size_t n = markers_.rest.size();
  if (mu.size() != n || u_star.size() != 3 * n || marker_velocity.size() != 3 * n)
    throw Error("fish_body: solve_coupled_step got " + std::to_string(mu.size()) + " masses and " + std::to_string(u_star.size()) +
                " / " + std::to_string(marker_velocity.size()) + " velocity values for " + std::to_string(n) + " markers");
  const VecX q_start = q_, v_start = v_;

  // Per link: the attached masses' inertia about the link origin in link coordinates (moments of
  // the rest offsets c = rest - origin, constant in the link frame) and their momentum in world
  // coordinates about the link origin, [sum m a x u*; sum m u*], a = R c.
  std::vector<Mat3> R;
  std::vector<Vec3> origin, omega, v_origin;
  link_kinematics(q_start, v_start, R, origin, omega, v_origin);
  std::vector<double> m_sum(links_, 0.0);
  std::vector<Vec3> m_c(links_, Vec3::Zero());
  std::vector<Mat3> m_cc(links_, Mat3::Zero());
  std::vector<Vec6> momentum(links_, Vec6::Zero());
  for (std::size_t i = 0; i < n; ++i) {
    if (!(mu[i] >= 0)) throw Error("fish_body: solve_coupled_step got a negative or non-finite fluid mass");
    if (mu[i] == 0) continue;
    const Vec3 u(u_star[i], u_star[n + i], u_star[2 * n + i]);
    for (int s = 0; s < 2; ++s) {
      const std::int32_t k = markers_.links[i][s];
      if (k < 0) continue;
      const double m = mu[i] * markers_.weights[i][s];
      const Vec3 c = markers_.rest[i] - link_origin_[k];
      m_sum[k] += m;
      m_c[k] += m * c;
      m_cc[k] += m * c * c.transpose();
      momentum[k].head<3>() += m * (R[k] * c).cross(u);
      momentum[k].tail<3>() += m * u;
    }
  }
  solve_attached(dt, m_sum, m_c, m_cc, momentum);
  skin(coupled_q_, coupled_v_, nullptr, nullptr, nullptr, marker_velocity.data(), marker_velocity.data() + n,
       marker_velocity.data() + 2 * n);
}

// The coupled step from the attached masses' per-link sums (both solve_coupled_step forms).
void FishBody::solve_attached(double dt, const std::vector<double>& m_sum, const std::vector<Vec3>& m_c,
                              const std::vector<Mat3>& m_cc, const std::vector<Vec6>& momentum) {
  const VecX q_start = q_, v_start = v_;
  const int nv = model_.nv();
  // Generalized momentum of the attached masses: sum_k J_k^T momentum_k, J_k the link's world
  // [omega; velocity of its origin] per unit v. One pass: momentum_k in link coordinates is a
  // spatial force about the link origin, and RNEA at v = 0 with only these external forces gives
  // -sum_k J_k^T f_k (instead of one kinematics pass per generalized velocity).
  VecX b;
  {
    const auto X0 = model_.kinematics(q_start);
    std::vector<Vec6> f(std::size_t(model_.num_bodies()), Vec6::Zero());
    for (std::size_t k = 0; k < links_; ++k) {
      const int body = link_body(k);
      const Mat3& E = X0[std::size_t(body)].E;  // world -> link rotation
      f[std::size_t(body)].head<3>() = E * momentum[k].head<3>();
      f[std::size_t(body)].tail<3>() = E * momentum[k].tail<3>();
    }
    b = -model_.bias_forces(q_start, VecX::Zero(nv), f);
  }

  // Attach (point-mass spatial inertia, Featherstone 2.63 summed), merge, integrate, detach.
  const MatX M_body = model_.mass_matrix(q_start);
  std::vector<Mat6> own_inertia(links_);
  for (std::size_t k = 0; k < links_; ++k) {
    Mat6 A;
    A.topLeftCorner<3, 3>() = m_cc[k].trace() * Mat3::Identity() - m_cc[k];  // sum m C C^T, C = [c]x
    A.topRightCorner<3, 3>() = skew(m_c[k]);
    A.bottomLeftCorner<3, 3>() = skew(m_c[k]).transpose();
    A.bottomRightCorner<3, 3>() = m_sum[k] * Mat3::Identity();
    own_inertia[k] = model_.body(link_body(k)).inertia;
    model_.body(link_body(k)).inertia += A;
  }
  const std::vector<Wrench> held = wrench_;
  std::fill(wrench_.begin(), wrench_.end(), Wrench{});
  auto detach = [&] {
    for (std::size_t k = 0; k < links_; ++k) model_.body(link_body(k)).inertia = own_inertia[k];
    wrench_ = held;
    q_ = q_start;
    v_ = v_start;
  };
  try {
    const MatX M_attached = model_.mass_matrix(q_start);
    VecX rhs = M_body * v_start + b;
    if (!prescribed_.empty()) {
      // Prescribed coordinates keep their motion through the merge; the others take the momentum.
      VecX v_held = v_start;
      snap_prescribed(time_);
      for (int d : prescribed_) v_held[d] = v_[d];
      for (int d : prescribed_) rhs -= M_attached.col(d) * v_held[d];
      for (int d : prescribed_) rhs[d] = v_held[d];
    }
    v_ = constrained(M_attached).ldlt().solve(rhs);
    integrate(dt);
  } catch (...) {
    detach();
    throw;
  }
  coupled_q_ = q_;
  coupled_v_ = v_;
  detach();
  coupled_dt_ = dt;
  coupled_pending_ = true;
}

double FishBody::energy() const {
  double e = model_.kinetic_energy(q_, v_);
  for (std::size_t j = 0; j < joint_v_.size(); ++j) {
    const double q = q_[joint_v_[j] + (planar_ ? 0 : 1)];
    e += 0.5 * stiffness_[j] * q * q;
  }
  return e;
}

void FishBody::link_kinematics(const VecX& q, const VecX& v, std::vector<Mat3>& R, std::vector<Vec3>& origin,
                               std::vector<Vec3>& omega, std::vector<Vec3>& v_origin) const {
  const auto X0 = model_.kinematics(q);
  const auto vel = model_.velocities(q, v);
  R.resize(links_);
  origin.resize(links_);
  omega.resize(links_);
  v_origin.resize(links_);
  for (std::size_t k = 0; k < links_; ++k) {
    const int b = link_body(k);
    R[k] = X0[b].E.transpose();
    origin[k] = X0[b].r;
    omega[k] = R[k] * vel[b].head<3>();
    v_origin[k] = R[k] * vel[b].tail<3>();
  }
}

BodyState FishBody::state() const {
  std::vector<Mat3> R;
  std::vector<Vec3> o, w, vo;
  link_kinematics(R, o, w, vo);
  BodyState st;
  for (std::size_t k = 0; k < links_; ++k) {
    LinkState l;
    const Vec3 c = R[k] * (props_[k].com - link_origin_[k]);
    l.position = o[k] + c;
    l.orientation = Eigen::Quaterniond(R[k]);
    l.velocity = vo[k] + w[k].cross(c);
    l.angular_velocity = w[k];
    st.links.push_back(l);
  }
  st.root = st.links[0];
  st.heading = std::atan2(R[0](1, 0), R[0](0, 0));
  for (std::size_t a = 0; a < actuated_.size(); ++a) {
    const int iv = joint_v_[actuated_[a]];
    st.joint_positions.push_back(q_[iv + (planar_ ? 0 : 1)]);
    st.joint_velocities.push_back(v_[iv]);
  }
  return st;
}

void FishBody::skin(const VecX& q, const VecX& v, double* px, double* py, double* pz, double* pvx, double* pvy,
                    double* pvz) const {
  std::vector<double> frames(links_ * std::size_t(skinning::kFrameDoubles));
  pack_frames(q, v, frames);
  const std::ptrdiff_t n = std::ptrdiff_t(markers_.rest.size());
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    double x[3] = {0, 0, 0}, u[3] = {0, 0, 0};
    for (int s = 0; s < 2; ++s) {
      const std::int32_t k = markers_.links[i][s];
      if (k < 0) continue;
      const Vec3 c = markers_.rest[i] - link_origin_[k];
      skinning::add_point(&frames[std::size_t(k) * skinning::kFrameDoubles], c.data(), markers_.weights[i][s], x, u);
    }
    if (px) {
      px[i] = x[0];
      py[i] = x[1];
      pz[i] = x[2];
    }
    pvx[i] = u[0];
    pvy[i] = u[1];
    pvz[i] = u[2];
  }
}

void FishBody::update_markers() { markers_stale_ = true; }  // skinned on the next markers() (refresh_markers)

std::vector<double> FishBody::joint_arclengths() const {
  std::vector<double> s;
  for (std::size_t j : actuated_) s.push_back(-cuts_[j]);
  return s;
}

void FishBody::write_surface(const std::filesystem::path& file) const {
  std::vector<Mat3> R;
  std::vector<Vec3> o, w, vo;
  link_kinematics(R, o, w, vo);
  std::vector<Vec3> pts(mesh_.vertices.size(), Vec3::Zero());
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (int s = 0; s < 2; ++s) {
      const std::int32_t k = vertex_links_[i][s];
      if (k >= 0) pts[i] += vertex_weights_[i][s] * (o[k] + R[k] * (mesh_.vertices[i] - link_origin_[k]));
    }
  if (markers_stale_) refresh_markers();
  write_vtp(file, markers_, pts, mesh_.triangles);
}

}  // namespace rheo::fish
