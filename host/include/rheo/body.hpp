// Role interface: a body in the fluid (fish_body, rigid_shape).
// All quantities SI, world frame. z is up; planar bodies move in x, y and yaw.
#pragma once

#include <rheo/errors.hpp>
#include <rheo/plugin_base.hpp>
#include <rheo/skinning.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace rheo {

// Force and torque on one link; torque about the link's centre of mass.
struct Wrench {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   // N
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  // N m
};

struct LinkState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // centre of mass, m
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // of the centre of mass, m/s
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();  // rad/s
};

struct BodyState {
  LinkState root;                       // the head link
  double heading = 0;                   // yaw of the root's forward (+x body) axis, rad, wrapped to (-pi, pi]
  std::vector<double> joint_positions;  // rad
  std::vector<double> joint_velocities; // rad/s
  std::vector<LinkState> links;         // every link, root first
};

// Surface markers, structure of arrays in host memory, world frame; valid until the next
// update_markers() or step(). `link[i]` is the link marker i moves with.
struct MarkerView {
  std::size_t count = 0;
  const double* x = nullptr;   // m
  const double* y = nullptr;
  const double* z = nullptr;
  const double* vx = nullptr;  // m/s
  const double* vy = nullptr;
  const double* vz = nullptr;
  const double* area = nullptr;  // m^2, sums to the surface area
  const std::int32_t* link = nullptr;
};

class RHEO_EXPORT Body : public Plugin {
 public:
  static constexpr Kind kind = Kind::Body;

  // Back to the scene's initial state (at rest, joints at zero unless configured).
  virtual void reset(std::uint64_t seed) = 0;

  // Place the root (tasks do this at episode start); joints keep their values, velocities zero.
  virtual void set_root_pose(const Eigen::Vector3d& position, double heading) = 0;

  virtual BodyState state() const = 0;
  virtual std::size_t num_links() const = 0;
  virtual std::size_t num_joints() const = 0;     // actuated joints
  virtual std::vector<double> effort_limits() const = 0;  // N m, per actuated joint

  // Joint torques (N m) held until the next call; clamped to the effort limits.
  virtual void set_joint_torques(std::span<const double> torques) = 0;

  // Hydrodynamic wrench on each link (num_links() of them) for the next step().
  virtual void apply_wrenches(std::span<const Wrench> wrenches) = 0;

  // Advance the dynamics by dt seconds.
  virtual void step(double dt) = 0;

  // Move the markers to the current pose (skinning). Cheap to call once per step.
  virtual void update_markers() = 0;
  virtual MarkerView markers() const = 0;

  // Volume (m^3) and mass (kg) of the whole body: couplers use them for the enclosed-fluid terms.
  virtual double volume() const = 0;
  virtual double mass() const = 0;

  // Length along the body's forward axis (m) and each actuated joint's distance from the
  // nose (m): what a gait needs to turn a midline wave into joint angles. Empty for rigid bodies.
  virtual double length() const = 0;
  virtual std::vector<double> joint_arclengths() const = 0;

  // VTK XML PolyData (.vtp) of the markers (and the surface where there is one).
  virtual void write_surface(const std::filesystem::path& file) const = 0;

  // False when the body ignores apply_wrenches() (fixed or prescribed motion): a coupler may then
  // force its markers at full strength, since no body dynamics feed back into the fluid.
  virtual bool dynamic() const { return true; }

  // Mass of each link (kg, num_links() of them, root first). The default suits one-link bodies.
  virtual std::vector<double> link_masses() const { return std::vector<double>(num_links(), mass() / double(num_links())); }

  // Implicit (added-mass) coupling, optional. An explicit exchange hands the body a wrench computed
  // from the slip before the step; when the fluid the forcing accelerates outweighs the body (a
  // neutrally buoyant fish under a 4-cell kernel: ~4x, its tail ~20x) that is unstable or must be
  // damped until the no-slip is lost. Instead the coupler gives, per marker i (markers() order),
  // the fluid mass mu_i (kg) its forcing pass accelerates and the fluid velocity u*_i (m/s) there
  // before forcing; the body solves its next step with the hydrodynamic impulse
  //   sum_i J_i^T mu_i (u*_i - U_i),   U_i = J_i v_end  (the marker's velocity at the step's end),
  // writes U_i to `marker_velocity`, and the coupler then forces the fluid toward exactly those U_i:
  // both sides exchange the same momentum whatever the mass ratio. The next step(dt) commits that
  // solution; apply_wrenches() is not used for it. Arrays are structure of arrays: x[0..n), y, z.
  virtual bool implicit_coupling() const { return false; }
  virtual void solve_coupled_step(double /*dt*/, std::span<const double> /*mu*/, std::span<const double> /*u_star*/,
                                  std::span<double> /*marker_velocity*/) {
    throw Error("this body does not support implicit coupling (implicit_coupling() is false)");
  }

  // Markers that a coupler may move itself (e.g. on a GPU, uploading this once per shape and only
  // link_frames() per step). Marker i (markers() order) blends at most two links: with the link
  // frames F of rheo/skinning.hpp,
  //   x_i = sum_s weight[2i+s] (o_k + R_k c_is),  v_i = sum_s weight[2i+s] (v_k + omega_k x R_k c_is),
  //   k = link[2i+s] (link[2i+1] < 0: one link), c_is = offset[6i+3s ..] (link frame, m):
  // exactly what update_markers() computes (skinning::add_point). count == 0: not supported.
  struct SkinningRig {
    std::size_t count = 0;
    const double* offset = nullptr;       // 6 per marker
    const std::int32_t* link = nullptr;   // 2 per marker
    const double* weight = nullptr;       // 2 per marker
  };
  virtual SkinningRig skinning_rig() const { return {}; }
  // The current pose and twist of every link: num_links() x skinning::kFrameDoubles.
  virtual void link_frames(std::span<double> /*frames*/) const {
    throw Error("this body has no skinning rig (skinning_rig().count is 0)");
  }
  // solve_coupled_step() from its per-link reduction: `attached` holds num_links() x
  // skinning::kAttachedDoubles (the sums of skinning::add_attached over every marker's pieces,
  // mass mu_i x weight, offsets and velocities u*_i as in the rig, rotations of link_frames() at
  // the step's start); the body writes its link frames at the step's end to `end_frames`, from
  // which the markers' end-of-step velocities U_i follow by skinning. Same step as
  // solve_coupled_step() with the same masses; the next step(dt) commits it.
  virtual void solve_coupled_step_reduced(double /*dt*/, std::span<const double> /*attached*/, std::span<double> /*end_frames*/) {
    throw Error("this body does not support the reduced implicit coupling");
  }
};

}  // namespace rheo
