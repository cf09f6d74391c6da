// A kinematic test body: a straight chain of `links` links spaced `spacing` m behind the head,
// with `joints` actuated joints. set_root_pose moves it rigidly; tests set velocities and joint
// values directly. Records the torques it is given.
#pragma once

#include <rheo/body.hpp>

#include <cmath>

namespace rheo::tasks::testing {

class KinematicBody : public Body {
 public:
  KinematicBody(int joints = 4, int links = 5, double spacing = 0.06) : joints_(joints), links_(links), spacing_(spacing) {
    reset(0);
  }
  void reset(std::uint64_t) override {
    s_ = BodyState{};
    s_.joint_positions.assign(joints_, 0.0);
    s_.joint_velocities.assign(joints_, 0.0);
    torques.clear();
    place({0, 0, 0}, 0);
  }
  void set_root_pose(const Eigen::Vector3d& p, double heading) override { place(p, heading); }
  BodyState state() const override { return s_; }
  std::size_t num_links() const override { return std::size_t(links_); }
  std::size_t num_joints() const override { return std::size_t(joints_); }
  std::vector<double> effort_limits() const override { return std::vector<double>(joints_, 2.0); }
  void set_joint_torques(std::span<const double> t) override { torques.assign(t.begin(), t.end()); }
  void apply_wrenches(std::span<const Wrench>) override {}
  void step(double) override {}
  void update_markers() override {}
  MarkerView markers() const override { return {}; }
  double volume() const override { return 1e-3; }
  double mass() const override { return 1.0; }
  double length() const override { return spacing_ * links_; }
  std::vector<double> joint_arclengths() const override {
    std::vector<double> s;
    for (int j = 0; j < joints_; ++j) s.push_back(spacing_ * (j + 1));
    return s;
  }
  void write_surface(const std::filesystem::path&) const override {}

  // The centroid of the link centres (what the tasks call the robot's position).
  Eigen::Vector2d centroid() const {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& l : s_.links) c += l.position.head<2>();
    return c / double(s_.links.size());
  }
  // Give every link the same world velocity.
  void set_velocity(const Eigen::Vector2d& v) {
    s_.root.velocity = {v.x(), v.y(), 0};
    for (auto& l : s_.links) l.velocity = s_.root.velocity;
  }
  BodyState& raw() { return s_; }

  std::vector<double> torques;

 private:
  void place(const Eigen::Vector3d& p, double heading) {
    s_.heading = heading;
    s_.root.position = p;
    s_.root.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()));
    s_.root.velocity.setZero();
    s_.links.assign(links_, s_.root);
    const Eigen::Vector3d back(-std::cos(heading), -std::sin(heading), 0);
    for (int i = 0; i < links_; ++i) s_.links[i].position = p + spacing_ * i * back;
  }

  int joints_, links_;
  double spacing_;
  BodyState s_;
};

}  // namespace rheo::tasks::testing
