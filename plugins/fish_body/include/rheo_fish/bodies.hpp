// The two body plugins: `fish_body` (articulated fish) and `rigid_shape` (sphere, box, cylinder).
#pragma once

#include "rheo_fish/articulated.hpp"
#include "rheo_fish/geometry.hpp"
#include "rheo_fish/sampling.hpp"

#include <rheo/body.hpp>
#include <rheo/config.hpp>
#include <rheo/context.hpp>
#include <rheo/params.hpp>
#include <rheo/registry.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

namespace rheo::fish {

Schema fish_body_schema();
Schema rigid_shape_schema();
// Adds fish_body and rigid_shape (the library entry point; tests call it directly).
void register_fish_body_plugins(Registry& r);

// Skinned surface markers: rest positions in the shape frame, up to two link weights each.
struct SkinnedMarkers {
  std::vector<Vec3> rest;
  std::vector<std::array<std::int32_t, 2>> links;  // links[i][1] < 0: one link only
  std::vector<std::array<double, 2>> weights;
  std::vector<double> area;
  std::vector<std::int32_t> main_link;  // the link with the larger weight: receives the marker's force
  // World-frame output, structure of arrays.
  std::vector<double> x, y, z, vx, vy, vz;
  void resize_output();
  MarkerView view() const;
};

class FishBody final : public Body {
 public:
  FishBody(const Config& config, const Context& context);

  void reset(std::uint64_t seed) override;
  void set_root_pose(const Eigen::Vector3d& position, double heading) override;
  BodyState state() const override;
  std::size_t num_links() const override { return links_; }
  std::size_t num_joints() const override { return actuated_.size(); }
  std::vector<double> effort_limits() const override { return effort_; }
  void set_joint_torques(std::span<const double> torques) override;
  void apply_wrenches(std::span<const Wrench> wrenches) override;
  void step(double dt) override;
  void update_markers() override;
  MarkerView markers() const override {
    if (markers_stale_) refresh_markers();
    return markers_.view();
  }
  double volume() const override { return volume_; }
  double mass() const override { return mass_; }
  double length() const override { return length_; }
  std::vector<double> link_masses() const override {
    std::vector<double> m;
    for (const auto& p : props_) m.push_back(p.mass);
    return m;
  }
  std::vector<double> joint_arclengths() const override;
  void write_surface(const std::filesystem::path& file) const override;
  bool implicit_coupling() const override { return true; }
  void solve_coupled_step(double dt, std::span<const double> mu, std::span<const double> u_star,
                          std::span<double> marker_velocity) override;
  // Markers moved by a coupler (GPU): the rig, link frames and the reduced coupled step
  // (reduced_coupling.cpp; the same step as solve_coupled_step from per-link sums).
  SkinningRig skinning_rig() const override;
  void link_frames(std::span<double> frames) const override;
  void solve_coupled_step_reduced(double dt, std::span<const double> attached, std::span<double> end_frames) override;

  // For tests: the dynamics model and its generalized state.
  const Model& model() const { return model_; }
  const VecX& q() const { return q_; }
  const VecX& v() const { return v_; }
  void set_generalized_state(const VecX& q, const VecX& v) { q_ = q; v_ = v; }
  int link_body(std::size_t link) const { return first_link_body_ + int(link); }
  double energy() const;  // kinetic + passive-spring potential, J
  const std::vector<MassProperties>& link_properties() const { return props_; }
  const TriMesh& mesh() const { return mesh_; }

  // Prescribed motion of some generalized coordinates (measurements: a tethered or towed fish, a
  // fish whose joints follow a gait exactly, a body oscillated through still water). `dofs` are
  // velocity indices (planar root: 0 = x, 1 = y of the nose, 2 = yaw; actuated joint j: joint_dof(j));
  // `motion(t, q, v, a)` fills their positions, rates and accelerations at body time t (s since
  // reset). The other coordinates follow the dynamics under these constraints (joint-space
  // mass-matrix solve instead of ABA); torques on prescribed joints have no effect. Root
  // coordinates can be prescribed only with the planar root. An empty `dofs` removes it.
  using PrescribedMotion = std::function<void(double t, double* q, double* v, double* a)>;
  void prescribe(std::vector<int> dofs, PrescribedMotion motion);
  int joint_dof(std::size_t actuated_joint) const { return joint_v_[actuated_[actuated_joint]]; }
  double time() const { return time_; }

 private:
  VecX generalized_forces() const;
  std::vector<Vec6> external_forces(const VecX& q) const;
  VecX acceleration(const VecX& q, const VecX& v, double t) const;
  int q_of_v(int iv) const { return iv + (planar_ || iv < 6 ? 0 : 1); }  // free root: 7 vs 6 root coordinates
  // Mass matrix with the prescribed rows and columns replaced by the identity (solves give the
  // free coordinates' response with the prescribed ones held).
  MatX constrained(MatX M) const;
  void snap_prescribed(double t);  // set the prescribed coordinates of q_, v_ to their motion at t
  bool enforce_joint_limits(double h, const VecX& accel);
  void integrate(double dt);  // RK4 substeps of q_, v_ from time_ with the held torques and wrenches
  void link_kinematics(std::vector<Mat3>& R, std::vector<Vec3>& origin, std::vector<Vec3>& omega,
                       std::vector<Vec3>& v_origin) const {
    link_kinematics(q_, v_, R, origin, omega, v_origin);
  }
  void link_kinematics(const VecX& q, const VecX& v, std::vector<Mat3>& R, std::vector<Vec3>& origin,
                       std::vector<Vec3>& omega, std::vector<Vec3>& v_origin) const;
  // The coupled step from the attached masses' per-link sums (fish_body.cpp).
  void solve_attached(double dt, const std::vector<double>& m_sum, const std::vector<Vec3>& m_c, const std::vector<Mat3>& m_cc,
                      const std::vector<Vec6>& momentum);
  // Link frames (skinning::kFrameDoubles each) of the state (q, v); skinning reads them.
  void pack_frames(const VecX& q, const VecX& v, std::span<double> frames) const;
  void refresh_markers() const;  // skin the markers at the current state (update_markers() defers it)
  // Skinned marker positions (when x is non-null) and velocities for the state (q, v).
  void skin(const VecX& q, const VecX& v, double* x, double* y, double* z, double* vx, double* vy, double* vz) const;

  bool planar_ = true;
  double length_ = 0, volume_ = 0, mass_ = 0;
  std::size_t links_ = 0;
  int first_link_body_ = 0;
  int substeps_ = 1;
  Model model_;
  VecX q_, v_;
  std::vector<double> cuts_;       // joint planes x (shape frame), descending
  std::vector<Vec3> link_origin_;  // joint k's location in the shape frame (link 0: the nose)
  std::vector<MassProperties> props_;
  std::vector<int> joint_v_;       // velocity index of joint k (k = 1..links-1) at [k-1]
  std::vector<std::size_t> actuated_;  // joint numbers (0-based over all joints) that are actuated
  std::vector<double> limit_, stiffness_, damping_;  // per joint
  std::vector<double> effort_, torque_;              // per actuated joint
  std::vector<Wrench> wrench_;
  // The step solved by solve_coupled_step(), committed by the next step(dt).
  bool coupled_pending_ = false;
  double coupled_dt_ = 0;
  VecX coupled_q_, coupled_v_;
  double time_ = 0;  // since reset (prescribed motion's clock)
  std::vector<int> prescribed_;
  PrescribedMotion motion_;
  Eigen::Vector3d initial_position_ = Eigen::Vector3d::Zero();
  double initial_heading_ = 0;
  std::vector<double> initial_joint_velocity_;
  TriMesh mesh_;
  std::vector<std::array<std::int32_t, 2>> vertex_links_;
  std::vector<std::array<double, 2>> vertex_weights_;
  mutable SkinnedMarkers markers_;
  mutable bool markers_stale_ = true;
  mutable std::vector<double> rig_offset_, rig_weight_;  // skinning_rig(), built on first use
  mutable std::vector<std::int32_t> rig_link_;
};

class RigidShape final : public Body {
 public:
  RigidShape(const Config& config, const Context& context);

  void reset(std::uint64_t seed) override;
  void set_root_pose(const Eigen::Vector3d& position, double heading) override;
  BodyState state() const override;
  std::size_t num_links() const override { return 1; }
  std::size_t num_joints() const override { return 0; }
  std::vector<double> effort_limits() const override { return {}; }
  void set_joint_torques(std::span<const double> torques) override;
  void apply_wrenches(std::span<const Wrench> wrenches) override;
  void step(double dt) override;
  void update_markers() override;
  MarkerView markers() const override { return markers_.view(); }
  double volume() const override { return volume_; }
  double mass() const override { return mass_; }
  double length() const override { return extent_x_; }
  std::vector<double> joint_arclengths() const override { return {}; }
  void write_surface(const std::filesystem::path& file) const override;

  bool dynamic() const override { return motion_ == Motion::Free; }

  enum class Motion { Fixed, Prescribed, Free };
  Motion motion() const { return motion_; }

 private:
  Motion motion_ = Motion::Fixed;
  double volume_ = 0, mass_ = 0, extent_x_ = 0;
  Mat3 inertia_body_ = Mat3::Zero();  // about the centre
  Model model_;                       // one free body: its q, v (used for free motion)
  VecX q_, v_;
  Vec3 initial_position_ = Vec3::Zero();
  double initial_heading_ = 0;
  Vec3 initial_velocity_ = Vec3::Zero();
  Vec3 prescribed_velocity_ = Vec3::Zero(), oscillation_amplitude_ = Vec3::Zero();
  double oscillation_frequency_ = 0, time_ = 0;
  bool planar_ = false;
  Wrench wrench_;
  TriMesh mesh_;
  SkinnedMarkers markers_;
};

void write_vtp(const std::filesystem::path& file, const SkinnedMarkers& markers, const std::vector<Vec3>& mesh_points,
               const std::vector<std::array<int, 3>>& triangles);

}  // namespace rheo::fish
