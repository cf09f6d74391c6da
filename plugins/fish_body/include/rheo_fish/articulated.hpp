// Articulated rigid multi-body dynamics (Featherstone, "Rigid Body Dynamics Algorithms", 2008):
// spatial vectors [angular; linear], Plücker transforms, the articulated-body algorithm (ABA,
// O(n)) for forward dynamics, and, as an independent check, the composite-rigid-body algorithm
// (CRBA) for the joint-space mass matrix with the recursive Newton-Euler bias (RNEA).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace rheo::fish {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;

Mat3 skew(const Vec3& v);

// Plücker transform from frame A to frame B: E rotates A coordinates into B coordinates,
// r is B's origin in A coordinates (Featherstone's X = rot(E) xlt(r)).
struct Transform {
  Mat3 E = Mat3::Identity();
  Vec3 r = Vec3::Zero();

  Mat6 motion() const;                 // 6x6 motion-vector transform
  Transform operator*(const Transform& b) const;  // (this: B->C) * (b: A->B) = A->C
  Transform inverse() const;
  Vec3 point_to_parent(const Vec3& p_b) const { return r + E.transpose() * p_b; }  // B coords -> A coords
};

// X m and X^T f without forming 6x6 matrices (X: the motion transform of `X`), and X^T A X for a
// spatial inertia A in B coordinates, in 3x3 blocks.
Vec6 transform_motion(const Transform& X, const Vec6& m);
Vec6 transform_force_transpose(const Transform& X, const Vec6& f);
Mat6 transform_inertia_transpose(const Transform& X, const Mat6& A);
Vec6 motion_cross_times(const Vec6& v, const Vec6& m);  // (v x) m
Vec6 force_cross_times(const Vec6& v, const Vec6& f);   // (v x*) f
Mat6 motion_cross(const Vec6& v);  // v x  (on motion vectors)
Mat6 force_cross(const Vec6& v);   // v x* (on force vectors) = -(v x)^T
// Spatial inertia of a rigid body about its frame origin: mass m, centre of mass c, inertia Ic about c.
Mat6 spatial_inertia(double m, const Vec3& c, const Mat3& Ic);

enum class JointType { Px, Py, Pz, Rx, Ry, Rz, Free };
struct PlanarTransform;  // articulated.cpp: the planar fast path's transform

struct BodySpec {
  int parent = -1;                 // -1: the world
  JointType joint = JointType::Rz;
  Transform tree;                  // parent frame -> joint frame at q = 0
  Mat6 inertia = Mat6::Zero();     // spatial inertia in the body frame (zero: a massless connector)
};

// A tree of rigid bodies; bodies are listed parents first. Free joints store q = (p, quaternion
// w x y z): p and the rotation of the body in the parent frame; their velocity is the body's spatial
// velocity relative to the parent in body coordinates, so the 6 velocity components are not
// derivatives of the 7 position components.
class Model {
 public:
  void add_body(const BodySpec& body);
  int num_bodies() const { return int(bodies_.size()); }
  int nq() const { return nq_; }
  int nv() const { return nv_; }
  int q_index(int body) const { return iq_[body]; }
  int v_index(int body) const { return iv_[body]; }
  int dofs(int body) const;
  const BodySpec& body(int i) const { return bodies_[i]; }
  BodySpec& body(int i) { return bodies_[i]; }
  VecX neutral_configuration() const;  // zeros, identity quaternions

  // World -> body transforms for configuration q.
  std::vector<Transform> kinematics(const VecX& q) const;
  // Spatial velocities of every body (body coordinates).
  std::vector<Vec6> velocities(const VecX& q, const VecX& v) const;

  // Forward dynamics by ABA. f_ext: spatial force on each body in body coordinates (may be empty).
  VecX forward_dynamics(const VecX& q, const VecX& v, const VecX& tau, const std::vector<Vec6>& f_ext) const;
  // Joint-space inertia by CRBA, and bias C(q, v, f_ext) by RNEA (tau needed for zero acceleration).
  MatX mass_matrix(const VecX& q) const;
  VecX bias_forces(const VecX& q, const VecX& v, const std::vector<Vec6>& f_ext) const;
  // Same forward dynamics through M^-1 (tau - C): the independent check of ABA.
  VecX forward_dynamics_crba(const VecX& q, const VecX& v, const VecX& tau, const std::vector<Vec6>& f_ext) const;

  double kinetic_energy(const VecX& q, const VecX& v) const;
  // Total spatial momentum in world coordinates about the world origin: [angular; linear].
  Vec6 momentum(const VecX& q, const VecX& v) const;

  // dq/dt for velocity v (quaternion rates for free joints).
  VecX configuration_rate(const VecX& q, const VecX& v) const;
  void normalize(VecX& q) const;  // renormalize free-joint quaternions

  // Trees of x/y slides and z hinges (tree rotations about z) move in the plane: forward dynamics,
  // mass matrix and bias forces then run on the planar coordinates (omega_z, v_x, v_y), the same
  // equations in 3x3 blocks. On by default; off forces the general path (tests compare the two).
  void set_planar_path(bool on) { planar_path_ = on; }
  bool planar() const;  // the planar path applies (and is on)

 private:
  struct JointKinematics {
    Transform XJ;
    Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 6> S;  // at most 6 columns: no heap memory
  };
  JointKinematics joint_kinematics(int i, const VecX& q) const;
  // Parent -> body transform of body i at q (joint transform times tree transform).
  Transform parent_transform(int i, const VecX& q) const;
  // Body i's joint velocity S_i v_i in body coordinates.
  Vec6 joint_velocity(int i, const VecX& v) const;
  // Single-axis joints: the motion subspace is unit vector `axis` (0-2 rotation, 3-5 translation);
  // -1 for a free joint (S = identity).
  std::vector<int> axis_;
  bool planar_path_ = true;
  void planar_velocities(const VecX& q, const VecX& v) const;  // into the planar workspace
  // Body i's planar parent transform (articulated.cpp's PlanarTransform); cache: its sin/cos cache.
  PlanarTransform planar_parent(int i, const VecX& q, void* cache) const;
  VecX planar_forward_dynamics(const VecX& q, const VecX& v, const VecX& tau, const std::vector<Vec6>& f_ext) const;
  MatX planar_mass_matrix(const VecX& q) const;
  VecX planar_bias_forces(const VecX& q, const VecX& v, const std::vector<Vec6>& f_ext) const;

  std::vector<BodySpec> bodies_;
  std::vector<int> iq_, iv_;
  int nq_ = 0, nv_ = 0;
};

}  // namespace rheo::fish
