#include "rheo_fish/bodies.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>

namespace rheo::fish {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

Schema rigid_shape_schema() {
  Schema s;
  s.string("shape", "sphere", "the solid").choices({"sphere", "box", "cylinder"});
  s.real("radius", "m", 0.05, "sphere or cylinder radius").range(1e-5, 100.0);
  s.reals("size", "m", {0.1, 0.1, 0.1}, "box edge lengths (x, y, z)").range(1e-5, 100.0).length(3);
  s.real("cylinder_length", "m", 0.1, "cylinder length along its axis").range(1e-5, 100.0);
  s.string("cylinder_axis", "z", "cylinder axis").choices({"x", "y", "z"});
  s.string("motion", "fixed", "fixed in place, prescribed (velocity + oscillation), or free (6-DOF under the fluid's wrench)")
      .choices({"fixed", "prescribed", "free"});
  s.real("density", "kg/m^3", 1000.0, "density of a free body").range(1.0, 1e6);
  s.reals("position", "m", {0.0, 0.0, 0.0}, "initial centre (x, y, z)").length(3);
  s.real("heading", "rad", 0.0, "initial yaw about z").range(-7.0, 7.0);
  s.reals("velocity", "m/s", {0.0, 0.0, 0.0}, "prescribed: constant velocity; free: initial velocity").length(3);
  s.reals("oscillation_amplitude", "m", {0.0, 0.0, 0.0}, "prescribed: amplitude of a sinusoidal displacement").length(3);
  s.real("oscillation_frequency", "Hz", 0.0, "prescribed: frequency of the displacement").range(0.0, 1e4);
  s.boolean("planar", false, "free: move only in x, y and yaw (other components of the wrench ignored)");
  s.integer("markers", "1", 2000, "surface markers (Poisson-disk samples) for the coupler").range(10, 2000000);
  s.real("marker_inset", "m", 0.0,
         "markers placed this far inside the surface (a diffuse-interface coupler makes the body act larger; "
         "see plugins/ibm/README.md for the measured value)")
      .range(0.0, 100.0);
  s.integer("marker_seed", "1", 1, "seed of the marker sampling").min(0);
  s.real("candidate_factor", "1", 20.0, "candidates per marker for weighted sample elimination").range(2.0, 50.0);
  return s;
}

namespace {
Vec3 vec3(const Config& c, const std::string& key) {
  const auto v = c.get<std::vector<double>>(key);
  if (v.size() != 3) c.fail(key, "needs 3 numbers (x, y, z)");
  return Vec3(v[0], v[1], v[2]);
}
}  // namespace

RigidShape::RigidShape(const Config& config, const Context&) {
  const std::string shape = config.get<std::string>("shape");
  const std::string motion = config.get<std::string>("motion");
  motion_ = motion == "fixed" ? Motion::Fixed : motion == "prescribed" ? Motion::Prescribed : Motion::Free;
  const double density = config.get<double>("density");
  if (shape == "sphere") {
    const double r = config.get<double>("radius");
    mesh_ = make_sphere_mesh(r, 5);
    volume_ = 4.0 / 3.0 * kPi * r * r * r;
    mass_ = density * volume_;
    inertia_body_ = 0.4 * mass_ * r * r * Mat3::Identity();
    extent_x_ = 2 * r;
  } else if (shape == "box") {
    const Vec3 a = vec3(config, "size");
    mesh_ = make_box_mesh(a);
    volume_ = a.prod();
    mass_ = density * volume_;
    inertia_body_ = (mass_ / 12.0) * Vec3(a.y() * a.y() + a.z() * a.z(), a.x() * a.x() + a.z() * a.z(), a.x() * a.x() + a.y() * a.y()).asDiagonal();
    extent_x_ = a.x();
  } else {
    const double r = config.get<double>("radius"), len = config.get<double>("cylinder_length");
    mesh_ = make_cylinder_mesh(r, len);
    volume_ = kPi * r * r * len;
    mass_ = density * volume_;
    const double axial = 0.5 * mass_ * r * r, transverse = mass_ * (3 * r * r + len * len) / 12.0;
    inertia_body_ = Vec3(transverse, transverse, axial).asDiagonal();
    const std::string axis = config.get<std::string>("cylinder_axis");
    Mat3 turn = Mat3::Identity();  // z -> the chosen axis
    if (axis == "x") turn = Eigen::AngleAxisd(kPi / 2, Vec3::UnitY()).toRotationMatrix();
    if (axis == "y") turn = Eigen::AngleAxisd(-kPi / 2, Vec3::UnitX()).toRotationMatrix();
    for (auto& p : mesh_.vertices) p = turn * p;
    inertia_body_ = turn * inertia_body_ * turn.transpose();
    extent_x_ = mesh_.bbox_max().x() - mesh_.bbox_min().x();
  }
  initial_position_ = vec3(config, "position");
  initial_heading_ = config.get<double>("heading");
  initial_velocity_ = vec3(config, "velocity");
  prescribed_velocity_ = initial_velocity_;
  oscillation_amplitude_ = vec3(config, "oscillation_amplitude");
  oscillation_frequency_ = config.get<double>("oscillation_frequency");
  planar_ = config.get<bool>("planar");
  if (motion_ != Motion::Free && planar_) config.fail("planar", "only a free body can be planar");

  model_.add_body({-1, JointType::Free, Transform{}, spatial_inertia(mass_, Vec3::Zero(), inertia_body_)});

  auto samples = sample_surface(mesh_, std::size_t(config.get<int>("markers")), std::uint64_t(config.get<std::int64_t>("marker_seed")),
                                config.get<double>("candidate_factor"));
  if (shape == "sphere")  // samples lie on the facets: put them on the sphere itself
    for (auto& p : samples.points) p = p.normalized() * config.get<double>("radius");
  // Inset: the markers lie on the surface moved inward by `marker_inset` (sphere: a smaller
  // sphere; box: every coordinate clamped into the smaller box; cylinder: radius and half-length
  // clamped), each standing for its share of that inner surface's area.
  const double inset = config.get<double>("marker_inset");
  double true_area = samples.mesh_area, inner_area = samples.mesh_area;
  if (shape == "sphere") {
    const double r = config.get<double>("radius");
    if (inset >= r) config.fail("marker_inset", "must be smaller than the radius (" + std::to_string(r) + " m)");
    for (auto& p : samples.points) p *= (r - inset) / r;
    true_area = 4 * kPi * r * r;  // the exact area, not the facets'
    inner_area = 4 * kPi * (r - inset) * (r - inset);
  } else if (shape == "box" && inset > 0) {
    const Vec3 half = 0.5 * vec3(config, "size");
    if (inset >= half.minCoeff()) config.fail("marker_inset", "must be smaller than half the shortest box edge");
    const Vec3 inner = half - Vec3::Constant(inset);
    for (auto& p : samples.points) p = p.cwiseMax(-inner).cwiseMin(inner);
    true_area = 8 * (half.x() * half.y() + half.y() * half.z() + half.x() * half.z());
    inner_area = 8 * (inner.x() * inner.y() + inner.y() * inner.z() + inner.x() * inner.z());
  } else if (shape == "cylinder" && inset > 0) {
    const double r = config.get<double>("radius"), half_len = 0.5 * config.get<double>("cylinder_length");
    if (inset >= std::min(r, half_len)) config.fail("marker_inset", "must be smaller than the radius and half the cylinder length");
    const std::string axis_name = config.get<std::string>("cylinder_axis");
    const Vec3 axis = axis_name == "x" ? Vec3::UnitX() : axis_name == "y" ? Vec3::UnitY() : Vec3::UnitZ();
    for (auto& p : samples.points) {
      const double along = p.dot(axis);
      const Vec3 radial = p - along * axis;
      const double rr = radial.norm();
      const Vec3 radial_in = rr > 0 ? radial * (std::min(rr, r - inset) / rr) : radial;
      p = radial_in + std::clamp(along, -(half_len - inset), half_len - inset) * axis;
    }
    true_area = 2 * kPi * r * r + 2 * kPi * r * 2 * half_len;
    inner_area = 2 * kPi * (r - inset) * (r - inset) + 2 * kPi * (r - inset) * 2 * (half_len - inset);
  }
  markers_.rest = samples.points;
  markers_.area = samples.area;
  for (auto& a : markers_.area) a *= (true_area / samples.mesh_area) * (inner_area / true_area);
  markers_.links.assign(markers_.rest.size(), {0, -1});
  markers_.weights.assign(markers_.rest.size(), {1.0, 0.0});
  markers_.main_link.assign(markers_.rest.size(), 0);
  markers_.resize_output();
  reset(0);
}

void RigidShape::reset(std::uint64_t) {
  q_ = model_.neutral_configuration();
  v_ = VecX::Zero(6);
  time_ = 0;
  wrench_ = Wrench{};
  set_root_pose(initial_position_, initial_heading_);
}

void RigidShape::set_root_pose(const Eigen::Vector3d& position, double heading) {
  q_.segment<3>(0) = position;
  const Eigen::Quaterniond rot(Eigen::AngleAxisd(heading, Vec3::UnitZ()));
  q_.segment<4>(3) << rot.w(), rot.x(), rot.y(), rot.z();
  initial_position_ = position;
  initial_heading_ = heading;
  time_ = 0;
  v_.setZero();
  const Mat3 R = rot.toRotationMatrix();
  if (motion_ == Motion::Free) v_.tail<3>() = R.transpose() * initial_velocity_;
  if (motion_ == Motion::Prescribed) {
    v_.tail<3>() = R.transpose() * (prescribed_velocity_ + 2 * kPi * oscillation_frequency_ * oscillation_amplitude_);
  }
  update_markers();
}

BodyState RigidShape::state() const {
  BodyState st;
  const Eigen::Quaterniond rot(q_[3], q_[4], q_[5], q_[6]);
  const Mat3 R = rot.normalized().toRotationMatrix();
  st.root.position = q_.segment<3>(0);
  st.root.orientation = rot.normalized();
  st.root.velocity = R * v_.tail<3>();
  st.root.angular_velocity = R * v_.head<3>();
  st.heading = std::atan2(R(1, 0), R(0, 0));
  st.links = {st.root};
  return st;
}

void RigidShape::set_joint_torques(std::span<const double> torques) {
  if (!torques.empty()) throw Error("rigid_shape has no joints; got " + std::to_string(torques.size()) + " torques");
}

void RigidShape::apply_wrenches(std::span<const Wrench> wrenches) {
  if (wrenches.size() != 1) throw Error("rigid_shape has 1 link; got " + std::to_string(wrenches.size()) + " wrenches");
  wrench_ = wrenches[0];
}

void RigidShape::step(double dt) {
  if (!(dt > 0)) throw Error("rigid_shape: step needs dt > 0");
  if (motion_ == Motion::Fixed) return;
  if (motion_ == Motion::Prescribed) {
    time_ += dt;
    const double w = 2 * kPi * oscillation_frequency_;
    q_.segment<3>(0) = initial_position_ + prescribed_velocity_ * time_ + oscillation_amplitude_ * std::sin(w * time_);
    const Eigen::Quaterniond rot(q_[3], q_[4], q_[5], q_[6]);
    v_.tail<3>() = rot.toRotationMatrix().transpose() * (prescribed_velocity_ + w * oscillation_amplitude_ * std::cos(w * time_));
    return;
  }
  Wrench applied = wrench_;
  if (planar_) {
    applied.force.z() = 0;
    applied.torque.x() = applied.torque.y() = 0;
  }
  // Free: Newton-Euler of one free body, RK4 with the world-frame wrench held over the step.
  auto accel = [&](const VecX& q, const VecX& v) {
    const Mat3 E = Eigen::Quaterniond(q[3], q[4], q[5], q[6]).normalized().toRotationMatrix().transpose();
    std::vector<Vec6> f(1);
    f[0] << E * applied.torque, E * applied.force;  // the frame origin is the centre of mass
    return model_.forward_dynamics(q, v, VecX::Zero(6), f);
  };
  const VecX a1 = accel(q_, v_), r1 = model_.configuration_rate(q_, v_);
  const VecX q2 = q_ + 0.5 * dt * r1, v2 = v_ + 0.5 * dt * a1;
  const VecX a2 = accel(q2, v2), r2 = model_.configuration_rate(q2, v2);
  const VecX q3 = q_ + 0.5 * dt * r2, v3 = v_ + 0.5 * dt * a2;
  const VecX a3 = accel(q3, v3), r3 = model_.configuration_rate(q3, v3);
  const VecX q4 = q_ + dt * r3, v4 = v_ + dt * a3;
  const VecX a4 = accel(q4, v4), r4 = model_.configuration_rate(q4, v4);
  q_ += (dt / 6.0) * (r1 + 2 * r2 + 2 * r3 + r4);
  v_ += (dt / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4);
  model_.normalize(q_);
  if (!q_.allFinite() || !v_.allFinite()) throw DivergenceError("rigid_shape: the body state became non-finite");
}

void RigidShape::update_markers() {
  const Eigen::Quaterniond rot(q_[3], q_[4], q_[5], q_[6]);
  const Mat3 R = rot.normalized().toRotationMatrix();
  const Vec3 c = q_.segment<3>(0), vel = R * v_.tail<3>(), omega = R * v_.head<3>();
  const std::ptrdiff_t n = std::ptrdiff_t(markers_.rest.size());
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const Vec3 arm = R * markers_.rest[i];
    const Vec3 x = c + arm, v = vel + omega.cross(arm);
    markers_.x[i] = x.x();
    markers_.y[i] = x.y();
    markers_.z[i] = x.z();
    markers_.vx[i] = v.x();
    markers_.vy[i] = v.y();
    markers_.vz[i] = v.z();
  }
}

void RigidShape::write_surface(const std::filesystem::path& file) const {
  const Eigen::Quaterniond rot(q_[3], q_[4], q_[5], q_[6]);
  const Mat3 R = rot.normalized().toRotationMatrix();
  std::vector<Vec3> pts;
  for (const auto& p : mesh_.vertices) pts.push_back(q_.segment<3>(0) + R * p);
  write_vtp(file, markers_, pts, mesh_.triangles);
}

void write_vtp(const std::filesystem::path& file, const SkinnedMarkers& m, const std::vector<Vec3>& mesh_points,
               const std::vector<std::array<int, 3>>& triangles) {
  std::ofstream out(file);
  if (!out) throw Error("cannot write '" + file.string() + "'");
  out.precision(9);
  out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n";
  // Piece 1: the markers as vertices, with area and link.
  const std::size_t n = m.x.size();
  out << "<Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
  out << "<PointData Scalars=\"area\">\n<DataArray type=\"Float64\" Name=\"area\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << m.area[i] << '\n';
  out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"link\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << m.main_link[i] << '\n';
  out << "</DataArray>\n<DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << m.vx[i] << ' ' << m.vy[i] << ' ' << m.vz[i] << '\n';
  out << "</DataArray>\n</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << m.x[i] << ' ' << m.y[i] << ' ' << m.z[i] << '\n';
  out << "</DataArray>\n</Points>\n<Verts>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << i << '\n';
  out << "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < n; ++i) out << i + 1 << '\n';
  out << "</DataArray>\n</Verts>\n</Piece>\n";
  // Piece 2: the surface mesh.
  out << "<Piece NumberOfPoints=\"" << mesh_points.size() << "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\""
      << triangles.size() << "\">\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (const auto& p : mesh_points) out << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  out << "</DataArray>\n</Points>\n<Polys>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (const auto& t : triangles) out << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  out << "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < triangles.size(); ++i) out << 3 * (i + 1) << '\n';
  out << "</DataArray>\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n";
  if (!out) throw Error("error writing '" + file.string() + "'");
}

}  // namespace rheo::fish
