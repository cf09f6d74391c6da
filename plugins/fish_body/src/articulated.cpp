#include "rheo_fish/articulated.hpp"

#include <Eigen/Cholesky>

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

void Model::add_body(const BodySpec& b) {
  if (b.parent >= int(bodies_.size())) throw std::invalid_argument("body parent must come first");
  bodies_.push_back(b);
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
    const Transform up = joint_kinematics(i, q).XJ * bodies_[i].tree;
    X0[i] = bodies_[i].parent < 0 ? up : up * X0[bodies_[i].parent];
  }
  return X0;
}

std::vector<Vec6> Model::velocities(const VecX& q, const VecX& v) const {
  std::vector<Vec6> vel(bodies_.size());
  for (int i = 0; i < num_bodies(); ++i) {
    const auto k = joint_kinematics(i, q);
    const Mat6 Xup = (k.XJ * bodies_[i].tree).motion();
    const Vec6 vJ = k.S * v.segment(iv_[i], dofs(i));
    vel[i] = bodies_[i].parent < 0 ? vJ : Vec6(Xup * vel[bodies_[i].parent] + vJ);
  }
  return vel;
}

VecX Model::forward_dynamics(const VecX& q, const VecX& v, const VecX& tau,
                             const std::vector<Vec6>& f_ext) const {
  const int n = num_bodies();
  std::vector<Mat6> Xup(n), IA(n);
  std::vector<Vec6> vel(n), c(n), pA(n), a(n);
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> S(n), U(n);
  std::vector<MatX> Dinv(n);
  std::vector<VecX> u(n);
  for (int i = 0; i < n; ++i) {
    const auto k = joint_kinematics(i, q);
    S[i] = k.S;
    Xup[i] = (k.XJ * bodies_[i].tree).motion();
    const Vec6 vJ = S[i] * v.segment(iv_[i], dofs(i));
    const int p = bodies_[i].parent;
    vel[i] = p < 0 ? vJ : Vec6(Xup[i] * vel[p] + vJ);
    c[i] = motion_cross(vel[i]) * vJ;  // joint motion subspaces are constant in body coordinates
    IA[i] = bodies_[i].inertia;
    pA[i] = force_cross(vel[i]) * (bodies_[i].inertia * vel[i]);
    if (!f_ext.empty()) pA[i] -= f_ext[i];
  }
  for (int i = n - 1; i >= 0; --i) {
    U[i] = IA[i] * S[i];
    const MatX D = S[i].transpose() * U[i];
    Dinv[i] = D.inverse();
    u[i] = tau.segment(iv_[i], dofs(i)) - S[i].transpose() * pA[i];
    const int p = bodies_[i].parent;
    if (p >= 0) {
      const Mat6 Ia = IA[i] - U[i] * Dinv[i] * U[i].transpose();
      const Vec6 pa = pA[i] + Ia * c[i] + U[i] * (Dinv[i] * u[i]);
      IA[p] += Xup[i].transpose() * Ia * Xup[i];
      pA[p] += Xup[i].transpose() * pa;
    }
  }
  VecX qdd(nv_);
  for (int i = 0; i < n; ++i) {
    const int p = bodies_[i].parent;
    const Vec6 a_parent = p < 0 ? Vec6(Vec6::Zero()) : Vec6(Xup[i] * a[p]);
    const Vec6 a_prime = a_parent + c[i];
    const VecX qdd_i = Dinv[i] * (u[i] - U[i].transpose() * a_prime);
    qdd.segment(iv_[i], dofs(i)) = qdd_i;
    a[i] = a_prime + S[i] * qdd_i;
  }
  return qdd;
}

MatX Model::mass_matrix(const VecX& q) const {
  const int n = num_bodies();
  std::vector<Mat6> Xup(n), Ic(n);
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> S(n);
  for (int i = 0; i < n; ++i) {
    const auto k = joint_kinematics(i, q);
    S[i] = k.S;
    Xup[i] = (k.XJ * bodies_[i].tree).motion();
    Ic[i] = bodies_[i].inertia;
  }
  for (int i = n - 1; i >= 0; --i)
    if (bodies_[i].parent >= 0) Ic[bodies_[i].parent] += Xup[i].transpose() * Ic[i] * Xup[i];
  MatX M = MatX::Zero(nv_, nv_);
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix<double, 6, Eigen::Dynamic> F = Ic[i] * S[i];
    M.block(iv_[i], iv_[i], dofs(i), dofs(i)) = S[i].transpose() * F;
    int j = i;
    while (bodies_[j].parent >= 0) {
      F = Xup[j].transpose() * F;
      j = bodies_[j].parent;
      M.block(iv_[j], iv_[i], dofs(j), dofs(i)) = S[j].transpose() * F;
      M.block(iv_[i], iv_[j], dofs(i), dofs(j)) = M.block(iv_[j], iv_[i], dofs(j), dofs(i)).transpose();
    }
  }
  return M;
}

VecX Model::bias_forces(const VecX& q, const VecX& v, const std::vector<Vec6>& f_ext) const {
  const int n = num_bodies();
  std::vector<Mat6> Xup(n);
  std::vector<Vec6> vel(n), acc(n), f(n);
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> S(n);
  for (int i = 0; i < n; ++i) {
    const auto k = joint_kinematics(i, q);
    S[i] = k.S;
    Xup[i] = (k.XJ * bodies_[i].tree).motion();
    const Vec6 vJ = S[i] * v.segment(iv_[i], dofs(i));
    const int p = bodies_[i].parent;
    vel[i] = p < 0 ? vJ : Vec6(Xup[i] * vel[p] + vJ);
    acc[i] = (p < 0 ? Vec6(Vec6::Zero()) : Vec6(Xup[i] * acc[p])) + motion_cross(vel[i]) * vJ;
    const Mat6& I = bodies_[i].inertia;
    f[i] = I * acc[i] + force_cross(vel[i]) * (I * vel[i]);
    if (!f_ext.empty()) f[i] -= f_ext[i];
  }
  VecX C(nv_);
  for (int i = n - 1; i >= 0; --i) {
    C.segment(iv_[i], dofs(i)) = S[i].transpose() * f[i];
    if (bodies_[i].parent >= 0) f[bodies_[i].parent] += Xup[i].transpose() * f[i];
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
