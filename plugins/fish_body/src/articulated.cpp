#include "rheo_fish/articulated.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace rheo::fish {

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Mat6 Transform::motion() const {
  Mat6 X = Mat6::Zero();
  X.topLeftCorner<3, 3>() = E;
  X.bottomRightCorner<3, 3>() = E;
  X.bottomLeftCorner<3, 3>() = -E * skew(r);
  return X;
}

Transform Transform::operator*(const Transform& b) const {
  return Transform{E * b.E, b.r + b.E.transpose() * r};
}

Transform Transform::inverse() const { return Transform{E.transpose(), -E * r}; }

Mat6 motion_cross(const Vec6& v) {
  Mat6 m = Mat6::Zero();
  const Mat3 w = skew(v.head<3>());
  m.topLeftCorner<3, 3>() = w;
  m.bottomRightCorner<3, 3>() = w;
  m.bottomLeftCorner<3, 3>() = skew(v.tail<3>());
  return m;
}

Mat6 force_cross(const Vec6& v) { return -motion_cross(v).transpose(); }

Vec6 transform_motion(const Transform& X, const Vec6& m) {
  Vec6 out;
  const Vec3 w = m.head<3>();
  out.head<3>() = X.E * w;
  out.tail<3>() = X.E * (Vec3(m.tail<3>()) - X.r.cross(w));
  return out;
}

Vec6 transform_force_transpose(const Transform& X, const Vec6& f) {
  Vec6 out;
  const Vec3 lin = X.E.transpose() * f.tail<3>();
  out.head<3>() = X.E.transpose() * f.head<3>() + X.r.cross(lin);
  out.tail<3>() = lin;
  return out;
}

Mat6 transform_inertia_transpose(const Transform& X, const Mat6& A) {
  // X = rot(E) xlt(r): X^T A X = xlt^T B xlt with B = rot^T A rot (blocks E^T A_ij E); A symmetric.
  const Mat3 Et = X.E.transpose();
  const Mat3 B11 = Et * A.topLeftCorner<3, 3>() * X.E, B12 = Et * A.topRightCorner<3, 3>() * X.E,
             B22 = Et * A.bottomRightCorner<3, 3>() * X.E;
  const Mat3 Rx = skew(X.r);
  const Mat3 P = B12 * Rx, Q = Rx * B22;
  Mat6 out;
  out.topLeftCorner<3, 3>() = B11 - P - P.transpose() - Q * Rx;
  out.topRightCorner<3, 3>() = B12 + Q;
  out.bottomLeftCorner<3, 3>() = (B12 + Q).transpose();
  out.bottomRightCorner<3, 3>() = B22;
  return out;
}

Vec6 motion_cross_times(const Vec6& v, const Vec6& m) {
  const Vec3 w = v.head<3>(), vl = v.tail<3>(), mw = m.head<3>(), mv = m.tail<3>();
  Vec6 out;
  out.head<3>() = w.cross(mw);
  out.tail<3>() = vl.cross(mw) + w.cross(mv);
  return out;
}

Vec6 force_cross_times(const Vec6& v, const Vec6& f) {
  const Vec3 w = v.head<3>(), vl = v.tail<3>(), n = f.head<3>(), fl = f.tail<3>();
  Vec6 out;
  out.head<3>() = w.cross(n) + vl.cross(fl);
  out.tail<3>() = w.cross(fl);
  return out;
}

Mat6 spatial_inertia(double m, const Vec3& c, const Mat3& Ic) {
  const Mat3 C = skew(c);
  Mat6 I;
  I.topLeftCorner<3, 3>() = Ic + m * C * C.transpose();
  I.topRightCorner<3, 3>() = m * C;
  I.bottomLeftCorner<3, 3>() = m * C.transpose();
  I.bottomRightCorner<3, 3>() = m * Mat3::Identity();
  return I;
}

namespace {
int joint_nq(JointType t) { return t == JointType::Free ? 7 : 1; }
int joint_nv(JointType t) { return t == JointType::Free ? 6 : 1; }
Mat3 rotation_about(int axis, double angle) {
  return Eigen::AngleAxisd(angle, Vec3::Unit(axis)).toRotationMatrix();
}
}  // namespace

namespace {
// Per-thread scratch of the recursions (sized once per model size: no heap traffic per call).
struct Workspace {
  std::vector<Transform> Xup;
  std::vector<Mat6> IA, Dinv6;
  std::vector<Vec6> vel, c, pA, a, U, u6;
  std::vector<double> D, u;
  void resize(int n) {
    const std::size_t m = std::size_t(n);
    if (Xup.size() >= m) return;
    Xup.resize(m);
    IA.resize(m);
    Dinv6.resize(m);
    vel.resize(m);
    c.resize(m);
    pA.resize(m);
    a.resize(m);
    U.resize(m);
    u6.resize(m);
    D.resize(m);
    u.resize(m);
  }
};
thread_local Workspace workspace;

// sin and cos of the last angle of each hinge (per thread, per model): kinematics at one
// configuration is asked for many times per step (the coupled solve's Jacobian columns, the mass
// matrices); the same input gives the same bits.
struct AngleCache {
  const void* owner = nullptr;
  std::vector<double> angle, c, s;
};
thread_local AngleCache angle_cache;
void cached_sincos(AngleCache& a, const void* owner, int i, int n, double angle, double& c, double& s) {
  if (a.owner != owner || a.angle.size() != std::size_t(n)) {
    a.owner = owner;
    a.angle.assign(std::size_t(n), std::numeric_limits<double>::quiet_NaN());  // NaN never equals
    a.c.assign(std::size_t(n), 1.0);
    a.s.assign(std::size_t(n), 0.0);
  }
  const std::size_t k = std::size_t(i);
  if (a.angle[k] != angle) {
    a.angle[k] = angle;
    a.c[k] = std::cos(angle);
    a.s[k] = std::sin(angle);
  }
  c = a.c[k];
  s = a.s[k];
}

int joint_axis(JointType t) {
  switch (t) {
    case JointType::Px: return 3;
    case JointType::Py: return 4;
    case JointType::Pz: return 5;
    case JointType::Rx: return 0;
    case JointType::Ry: return 1;
    case JointType::Rz: return 2;
    case JointType::Free: return -1;
  }
  return -1;
}
}  // namespace

Transform Model::parent_transform(int i, const VecX& q) const {
  const JointType t = bodies_[i].joint;
  const int iq = iq_[i];
  const Transform& tree = bodies_[i].tree;
  if (t != JointType::Free && tree.E == Mat3::Identity()) {
    // The common case (every joint of the fish): XJ * tree without the 3x3 products.
    Transform X;
    X.r = tree.r;
    if (t == JointType::Px || t == JointType::Py || t == JointType::Pz) {
      X.r[int(t) - int(JointType::Px)] += q[iq];
    } else {
      const int axis = int(t) - int(JointType::Rx), a = axis == 2 ? 0 : axis + 1, b = axis == 0 ? 2 : axis - 1;
      double c, s;
      cached_sincos(angle_cache, this, i, num_bodies(), q[iq], c, s);
      X.E(a, a) = c;  // rotation_about(axis, q)^T
      X.E(a, b) = s;
      X.E(b, a) = -s;
      X.E(b, b) = c;
    }
    return X;
  }
  Transform XJ;
  switch (t) {
    case JointType::Px:
    case JointType::Py:
    case JointType::Pz:
      XJ.r = Vec3::Unit(int(t) - int(JointType::Px)) * q[iq];
      break;
    case JointType::Rx:
    case JointType::Ry:
    case JointType::Rz:
      XJ.E = rotation_about(int(t) - int(JointType::Rx), q[iq]).transpose();
      break;
    case JointType::Free: {
      const Eigen::Quaterniond rot(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]);
      XJ.E = rot.normalized().toRotationMatrix().transpose();
      XJ.r = q.segment<3>(iq);
      break;
    }
  }
  return XJ * bodies_[i].tree;
}

void Model::add_body(const BodySpec& b) {
  if (b.parent >= int(bodies_.size())) throw std::invalid_argument("body parent must come first");
  bodies_.push_back(b);
  axis_.push_back(joint_axis(b.joint));
  iq_.push_back(nq_);
  iv_.push_back(nv_);
  nq_ += joint_nq(b.joint);
  nv_ += joint_nv(b.joint);
}

int Model::dofs(int i) const { return joint_nv(bodies_[i].joint); }

VecX Model::neutral_configuration() const {
  VecX q = VecX::Zero(nq_);
  for (int i = 0; i < num_bodies(); ++i)
    if (bodies_[i].joint == JointType::Free) q[iq_[i] + 3] = 1.0;
  return q;
}

Model::JointKinematics Model::joint_kinematics(int i, const VecX& q) const {
  JointKinematics k;
  const JointType t = bodies_[i].joint;
  const int iq = iq_[i];
  k.S = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, joint_nv(t));
  switch (t) {
    case JointType::Px:
    case JointType::Py:
    case JointType::Pz: {
      const int axis = int(t) - int(JointType::Px);
      k.XJ.r = Vec3::Unit(axis) * q[iq];
      k.S(3 + axis, 0) = 1.0;
      break;
    }
    case JointType::Rx:
    case JointType::Ry:
    case JointType::Rz: {
      const int axis = int(t) - int(JointType::Rx);
      k.XJ.E = rotation_about(axis, q[iq]).transpose();
      k.S(axis, 0) = 1.0;
      break;
    }
    case JointType::Free: {
      const Eigen::Quaterniond rot(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]);
      k.XJ.E = rot.normalized().toRotationMatrix().transpose();
      k.XJ.r = q.segment<3>(iq);
      k.S.setIdentity();
      break;
    }
  }
  return k;
}

std::vector<Transform> Model::kinematics(const VecX& q) const {
  std::vector<Transform> X0(bodies_.size());
  for (int i = 0; i < num_bodies(); ++i) {
    const Transform up = parent_transform(i, q);
    X0[i] = bodies_[i].parent < 0 ? up : up * X0[bodies_[i].parent];
  }
  return X0;
}

Vec6 Model::joint_velocity(int i, const VecX& v) const {
  if (axis_[i] < 0) return v.segment<6>(iv_[i]);
  Vec6 vJ = Vec6::Zero();
  vJ[axis_[i]] = v[iv_[i]];
  return vJ;
}

std::vector<Vec6> Model::velocities(const VecX& q, const VecX& v) const {
  std::vector<Vec6> vel(bodies_.size());
  for (int i = 0; i < num_bodies(); ++i) {
    const Vec6 vJ = joint_velocity(i, v);
    const int p = bodies_[i].parent;
    vel[i] = p < 0 ? vJ : Vec6(transform_motion(parent_transform(i, q), vel[p]) + vJ);
  }
  return vel;
}

// ABA (Featherstone 2008, table 7.1) for single-axis and free joints: motion subspaces are unit
// vectors or the identity, so U = IA S is a column, D a scalar; transforms applied in 3x3 blocks.
VecX Model::forward_dynamics(const VecX& q, const VecX& v, const VecX& tau,
                             const std::vector<Vec6>& f_ext) const {
  if (planar()) return planar_forward_dynamics(q, v, tau, f_ext);
  const int n = num_bodies();
  Workspace& w = workspace;
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    w.Xup[i] = parent_transform(i, q);
    const Vec6 vJ = joint_velocity(i, v);
    const int p = bodies_[i].parent;
    w.vel[i] = p < 0 ? vJ : Vec6(transform_motion(w.Xup[i], w.vel[p]) + vJ);
    w.c[i] = motion_cross_times(w.vel[i], vJ);  // joint motion subspaces are constant in body coordinates
    w.IA[i] = bodies_[i].inertia;
    w.pA[i] = force_cross_times(w.vel[i], bodies_[i].inertia * w.vel[i]);
    if (!f_ext.empty()) w.pA[i] -= f_ext[i];
  }
  for (int i = n - 1; i >= 0; --i) {
    const int p = bodies_[i].parent, ax = axis_[i];
    Mat6 Ia;
    Vec6 pa;
    if (ax >= 0) {
      w.U[i] = w.IA[i].col(ax);
      w.D[i] = w.U[i][ax];
      w.u[i] = tau[iv_[i]] - w.pA[i][ax];
      if (p < 0) continue;
      Ia = w.IA[i] - w.U[i] * (w.U[i].transpose() / w.D[i]);
      pa = w.pA[i] + Ia * w.c[i] + w.U[i] * (w.u[i] / w.D[i]);
    } else {
      w.Dinv6[i] = w.IA[i].inverse();
      w.u6[i] = tau.segment<6>(iv_[i]) - w.pA[i];
      if (p < 0) continue;
      Ia = w.IA[i] - w.IA[i] * w.Dinv6[i] * w.IA[i];
      pa = w.pA[i] + Ia * w.c[i] + w.IA[i] * (w.Dinv6[i] * w.u6[i]);
    }
    w.IA[p] += transform_inertia_transpose(w.Xup[i], Ia);
    w.pA[p] += transform_force_transpose(w.Xup[i], pa);
  }
  VecX qdd(nv_);
  for (int i = 0; i < n; ++i) {
    const int p = bodies_[i].parent, ax = axis_[i];
    const Vec6 a_prime = p < 0 ? w.c[i] : Vec6(transform_motion(w.Xup[i], w.a[p]) + w.c[i]);
    w.a[i] = a_prime;
    if (ax >= 0) {
      const double qdd_i = (w.u[i] - w.U[i].dot(a_prime)) / w.D[i];
      qdd[iv_[i]] = qdd_i;
      w.a[i][ax] += qdd_i;
    } else {
      const Vec6 qdd_i = w.Dinv6[i] * (w.u6[i] - w.IA[i] * a_prime);
      qdd.segment<6>(iv_[i]) = qdd_i;
      w.a[i] += qdd_i;
    }
  }
  return qdd;
}

MatX Model::mass_matrix(const VecX& q) const {
  if (planar()) return planar_mass_matrix(q);
  const int n = num_bodies();
  Workspace& w = workspace;
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    w.Xup[i] = parent_transform(i, q);
    w.IA[i] = bodies_[i].inertia;  // composite inertias below
  }
  for (int i = n - 1; i >= 0; --i)
    if (bodies_[i].parent >= 0) w.IA[bodies_[i].parent] += transform_inertia_transpose(w.Xup[i], w.IA[i]);
  MatX M = MatX::Zero(nv_, nv_);
  using Block = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 6>;
  auto project = [&](int j, const Block& F) {  // S_j^T F
    return axis_[j] >= 0 ? Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>(F.row(axis_[j]))
                         : Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>(F);
  };
  for (int i = 0; i < n; ++i) {
    Block F = axis_[i] >= 0 ? Block(w.IA[i].col(axis_[i])) : Block(w.IA[i]);
    M.block(iv_[i], iv_[i], dofs(i), dofs(i)) = project(i, F);
    int j = i;
    while (bodies_[j].parent >= 0) {
      for (int col = 0; col < F.cols(); ++col) F.col(col) = transform_force_transpose(w.Xup[j], F.col(col));
      j = bodies_[j].parent;
      M.block(iv_[j], iv_[i], dofs(j), dofs(i)) = project(j, F);
      M.block(iv_[i], iv_[j], dofs(i), dofs(j)) = M.block(iv_[j], iv_[i], dofs(j), dofs(i)).transpose();
    }
  }
  return M;
}

VecX Model::bias_forces(const VecX& q, const VecX& v, const std::vector<Vec6>& f_ext) const {
  if (planar()) return planar_bias_forces(q, v, f_ext);
  const int n = num_bodies();
  Workspace& w = workspace;
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    w.Xup[i] = parent_transform(i, q);
    const Vec6 vJ = joint_velocity(i, v);
    const int p = bodies_[i].parent;
    w.vel[i] = p < 0 ? vJ : Vec6(transform_motion(w.Xup[i], w.vel[p]) + vJ);
    w.a[i] = (p < 0 ? Vec6(Vec6::Zero()) : transform_motion(w.Xup[i], w.a[p])) + motion_cross_times(w.vel[i], vJ);
    const Mat6& I = bodies_[i].inertia;
    w.pA[i] = I * w.a[i] + force_cross_times(w.vel[i], I * w.vel[i]);
    if (!f_ext.empty()) w.pA[i] -= f_ext[i];
  }
  VecX C(nv_);
  for (int i = n - 1; i >= 0; --i) {
    if (axis_[i] >= 0)
      C[iv_[i]] = w.pA[i][axis_[i]];
    else
      C.segment<6>(iv_[i]) = w.pA[i];
    if (bodies_[i].parent >= 0) w.pA[bodies_[i].parent] += transform_force_transpose(w.Xup[i], w.pA[i]);
  }
  return C;
}

// ---- Planar fast path --------------------------------------------------------------------------
// A tree whose joints are all x/y slides and z hinges, with tree rotations about z, moves in the
// plane: its motion vectors stay in span(omega_z, v_x, v_y), which every transform and cross
// product maps into itself, and the joint-space equations only see the 3x3 block of each spatial
// inertia on those coordinates (the out-of-plane moments are taken by the joints). ABA, CRBA and
// RNEA then run on 3-vectors and 3x3 inertias: the same equations, ~8x fewer operations.
// Planar motion transform: omega' = omega, v' = E v + omega d.
struct PlanarTransform {
  Eigen::Matrix2d E;
  Eigen::Vector2d d;
};

namespace {
using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;
PlanarTransform planar_of(const Transform& X) {
  PlanarTransform P;
  P.E = X.E.topLeftCorner<2, 2>();
  P.d = P.E * Vec2(-X.r.y(), X.r.x());
  return P;
}
Vec3 planar_motion(const PlanarTransform& X, const Vec3& m) {
  Vec3 out;
  out[0] = m[0];
  out.tail<2>() = X.E * m.tail<2>() + m[0] * X.d;
  return out;
}
Vec3 planar_force_transpose(const PlanarTransform& X, const Vec3& f) {
  Vec3 out;
  out[0] = f[0] + X.d.dot(f.tail<2>());
  out.tail<2>() = X.E.transpose() * f.tail<2>();
  return out;
}
// Xp^T A Xp for Xp = [1 0 0; d0 E00 E01; d1 E10 E11] (the planar motion transform) and a
// symmetric A, without the products by Xp's zeros and ones; the result is symmetric.
Mat3 planar_inertia_transpose(const PlanarTransform& X, const Mat3& A) {
  const double d0 = X.d[0], d1 = X.d[1], e00 = X.E(0, 0), e01 = X.E(0, 1), e10 = X.E(1, 0), e11 = X.E(1, 1);
  // B = A Xp, by columns.
  double B[3][3];
  for (int r = 0; r < 3; ++r) {
    B[r][0] = A(r, 0) + d0 * A(r, 1) + d1 * A(r, 2);
    B[r][1] = e00 * A(r, 1) + e10 * A(r, 2);
    B[r][2] = e01 * A(r, 1) + e11 * A(r, 2);
  }
  // Xp^T B, upper triangle, mirrored.
  Mat3 out;
  out(0, 0) = B[0][0] + d0 * B[1][0] + d1 * B[2][0];
  out(0, 1) = B[0][1] + d0 * B[1][1] + d1 * B[2][1];
  out(0, 2) = B[0][2] + d0 * B[1][2] + d1 * B[2][2];
  out(1, 1) = e00 * B[1][1] + e10 * B[2][1];
  out(1, 2) = e00 * B[1][2] + e10 * B[2][2];
  out(2, 2) = e01 * B[1][2] + e11 * B[2][2];
  out(1, 0) = out(0, 1);
  out(2, 0) = out(0, 2);
  out(2, 1) = out(1, 2);
  return out;
}
Vec3 planar_motion_cross(const Vec3& v, const Vec3& m) { return Vec3(0, v[2] * m[0] - v[0] * m[2], -v[1] * m[0] + v[0] * m[1]); }
Vec3 planar_force_cross(const Vec3& v, const Vec3& f) { return Vec3(v[1] * f[2] - v[2] * f[1], -v[0] * f[2], v[0] * f[1]); }
// The planar coordinates of a spatial motion/force vector and inertia: indices 2 (z rotation), 3, 4.
Vec3 planar_part(const Vec6& v) { return Vec3(v[2], v[3], v[4]); }
Mat3 planar_part(const Mat6& I) { return I.block<3, 3>(2, 2); }

struct PlanarWorkspace {
  std::vector<PlanarTransform> X;
  std::vector<Mat3> IA;
  std::vector<Vec3> vel, c, pA, a, U;
  std::vector<double> D, u;
  void resize(int n) {
    const std::size_t m = std::size_t(n);
    if (X.size() >= m) return;
    X.resize(m);
    IA.resize(m);
    vel.resize(m);
    c.resize(m);
    pA.resize(m);
    a.resize(m);
    U.resize(m);
    D.resize(m);
    u.resize(m);
  }
};
thread_local PlanarWorkspace planar_workspace;

int planar_axis(JointType t) { return t == JointType::Rz ? 0 : t == JointType::Px ? 1 : 2; }
}  // namespace

bool Model::planar() const {
  if (!planar_path_ || bodies_.empty()) return false;
  for (const BodySpec& b : bodies_) {
    if (b.joint != JointType::Px && b.joint != JointType::Py && b.joint != JointType::Rz) return false;
    const Mat3& E = b.tree.E;
    if (E(2, 2) != 1.0 || E(0, 2) != 0.0 || E(1, 2) != 0.0 || E(2, 0) != 0.0 || E(2, 1) != 0.0) return false;
  }
  return true;
}

PlanarTransform Model::planar_parent(int i, const VecX& q, void* cache) const {
  const BodySpec& b = bodies_[std::size_t(i)];
  if (b.tree.E != Mat3::Identity()) return planar_of(parent_transform(i, q));
  PlanarTransform P;
  double rx = b.tree.r.x(), ry = b.tree.r.y();
  const double qi = q[iq_[std::size_t(i)]];
  if (b.joint == JointType::Rz) {
    double c, s;
    cached_sincos(*static_cast<AngleCache*>(cache), this, i, num_bodies(), qi, c, s);
    P.E << c, s, -s, c;  // rotation_about(z, q)^T, top-left block
  } else {
    P.E.setIdentity();
    (b.joint == JointType::Px ? rx : ry) += qi;
  }
  P.d = P.E * Vec2(-ry, rx);
  return P;
}

void Model::planar_velocities(const VecX& q, const VecX& v) const {
  PlanarWorkspace& w = planar_workspace;
  AngleCache& cache = angle_cache;
  const int n = num_bodies();
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    w.X[i] = planar_parent(i, q, &cache);
    Vec3 vJ = Vec3::Zero();
    vJ[planar_axis(bodies_[i].joint)] = v[iv_[i]];
    const int p = bodies_[i].parent;
    w.vel[i] = p < 0 ? vJ : Vec3(planar_motion(w.X[i], w.vel[p]) + vJ);
    w.c[i] = planar_motion_cross(w.vel[i], vJ);
  }
}

VecX Model::planar_forward_dynamics(const VecX& q, const VecX& v, const VecX& tau, const std::vector<Vec6>& f_ext) const {
  PlanarWorkspace& w = planar_workspace;
  const int n = num_bodies();
  planar_velocities(q, v);
  for (int i = 0; i < n; ++i) {
    const Mat3 I = planar_part(bodies_[i].inertia);
    w.IA[i] = I;
    w.pA[i] = planar_force_cross(w.vel[i], I * w.vel[i]);
    if (!f_ext.empty()) w.pA[i] -= planar_part(f_ext[i]);
  }
  for (int i = n - 1; i >= 0; --i) {
    const int ax = planar_axis(bodies_[i].joint), p = bodies_[i].parent;
    w.U[i] = w.IA[i].col(ax);
    w.D[i] = w.U[i][ax];
    w.u[i] = tau[iv_[i]] - w.pA[i][ax];
    if (p < 0) continue;
    const Mat3 Ia = w.IA[i] - w.U[i] * (w.U[i].transpose() / w.D[i]);
    const Vec3 pa = w.pA[i] + Ia * w.c[i] + w.U[i] * (w.u[i] / w.D[i]);
    w.IA[p] += planar_inertia_transpose(w.X[i], Ia);
    w.pA[p] += planar_force_transpose(w.X[i], pa);
  }
  VecX qdd(nv_);
  for (int i = 0; i < n; ++i) {
    const int ax = planar_axis(bodies_[i].joint), p = bodies_[i].parent;
    const Vec3 a_prime = p < 0 ? w.c[i] : Vec3(planar_motion(w.X[i], w.a[p]) + w.c[i]);
    const double qdd_i = (w.u[i] - w.U[i].dot(a_prime)) / w.D[i];
    qdd[iv_[i]] = qdd_i;
    w.a[i] = a_prime;
    w.a[i][ax] += qdd_i;
  }
  return qdd;
}

MatX Model::planar_mass_matrix(const VecX& q) const {
  PlanarWorkspace& w = planar_workspace;
  AngleCache& cache = angle_cache;
  const int n = num_bodies();
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    w.X[i] = planar_parent(i, q, &cache);
    w.IA[i] = planar_part(bodies_[i].inertia);
  }
  for (int i = n - 1; i >= 0; --i)
    if (bodies_[i].parent >= 0) w.IA[bodies_[i].parent] += planar_inertia_transpose(w.X[i], w.IA[i]);
  MatX M = MatX::Zero(nv_, nv_);
  for (int i = 0; i < n; ++i) {
    Vec3 F = w.IA[i].col(planar_axis(bodies_[i].joint));
    M(iv_[i], iv_[i]) = F[planar_axis(bodies_[i].joint)];
    int j = i;
    while (bodies_[j].parent >= 0) {
      F = planar_force_transpose(w.X[j], F);
      j = bodies_[j].parent;
      M(iv_[j], iv_[i]) = M(iv_[i], iv_[j]) = F[planar_axis(bodies_[j].joint)];
    }
  }
  return M;
}

VecX Model::planar_bias_forces(const VecX& q, const VecX& v, const std::vector<Vec6>& f_ext) const {
  PlanarWorkspace& w = planar_workspace;
  const int n = num_bodies();
  planar_velocities(q, v);
  for (int i = 0; i < n; ++i) {
    const int p = bodies_[i].parent;
    w.a[i] = (p < 0 ? Vec3(Vec3::Zero()) : planar_motion(w.X[i], w.a[p])) + w.c[i];
    const Mat3 I = planar_part(bodies_[i].inertia);
    w.pA[i] = I * w.a[i] + planar_force_cross(w.vel[i], I * w.vel[i]);
    if (!f_ext.empty()) w.pA[i] -= planar_part(f_ext[i]);
  }
  VecX C(nv_);
  for (int i = n - 1; i >= 0; --i) {
    C[iv_[i]] = w.pA[i][planar_axis(bodies_[i].joint)];
    if (bodies_[i].parent >= 0) w.pA[bodies_[i].parent] += planar_force_transpose(w.X[i], w.pA[i]);
  }
  return C;
}

VecX Model::forward_dynamics_crba(const VecX& q, const VecX& v, const VecX& tau,
                                  const std::vector<Vec6>& f_ext) const {
  return mass_matrix(q).ldlt().solve(tau - bias_forces(q, v, f_ext));
}

double Model::kinetic_energy(const VecX& q, const VecX& v) const {
  const auto vel = velocities(q, v);
  double T = 0;
  for (int i = 0; i < num_bodies(); ++i) T += 0.5 * vel[i].dot(bodies_[i].inertia * vel[i]);
  return T;
}

Vec6 Model::momentum(const VecX& q, const VecX& v) const {
  const auto X0 = kinematics(q);
  const auto vel = velocities(q, v);
  Vec6 h = Vec6::Zero();
  for (int i = 0; i < num_bodies(); ++i)
    h += X0[i].motion().transpose() * (bodies_[i].inertia * vel[i]);
  return h;
}

VecX Model::configuration_rate(const VecX& q, const VecX& v) const {
  VecX qd(nq_);
  for (int i = 0; i < num_bodies(); ++i) {
    const int iq = iq_[i], iv = iv_[i];
    if (bodies_[i].joint != JointType::Free) {
      qd[iq] = v[iv];
      continue;
    }
    const Eigen::Quaterniond rot(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]);
    qd.segment<3>(iq) = rot.normalized().toRotationMatrix() * v.segment<3>(iv + 3);
    const Eigen::Quaterniond w(0.0, v[iv], v[iv + 1], v[iv + 2]);
    const Eigen::Quaterniond dq = rot * w;  // dq/dt = q (x) (0, w_body) / 2
    qd[iq + 3] = 0.5 * dq.w();
    qd[iq + 4] = 0.5 * dq.x();
    qd[iq + 5] = 0.5 * dq.y();
    qd[iq + 6] = 0.5 * dq.z();
  }
  return qd;
}

void Model::normalize(VecX& q) const {
  for (int i = 0; i < num_bodies(); ++i)
    if (bodies_[i].joint == JointType::Free) q.segment<4>(iq_[i] + 3).normalize();
}

}  // namespace rheo::fish
