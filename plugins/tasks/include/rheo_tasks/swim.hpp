// swim: no actions; the carangiform gait of gait.hpp drives the joints (PD on the torque interface,
// at every simulation step). The scene for the swimming validation and the quickstart.
// Metrics over the last `measure_cycles` tail beats: mean forward speed (body lengths per second),
// tail-beat frequency, tail peak-to-peak amplitude, Strouhal number St = f A / U.
#pragma once

#include "rheo_tasks/gait.hpp"

#include <rheo/config.hpp>
#include <rheo/params.hpp>
#include <rheo/task.hpp>

#include <Eigen/Core>

#include <optional>
#include <vector>

namespace rheo::tasks {

struct SwimParams {
  gait::GaitParams gait;
  Eigen::Vector3d start{-1.0, 0.0, 0.0};  // centroid start (x, y) and swimming plane z, m
  double start_heading = 0;              // rad
  int max_steps = 50;                    // control steps (10 s at 0.2 s)
  double measure_cycles = 3;             // tail beats at the end over which metrics are taken
};

// One sample per simulation step.
struct SwimSample {
  double t;
  Eigen::Vector2d centroid;
  Eigen::Vector2d tail;
  double heading;
};

// Metrics from samples (also used by tests on synthetic motion). `window` s at the end.
std::map<std::string, double> swim_metrics(const std::vector<SwimSample>& samples, double window, double length);

class Swim : public Task {
 public:
  static Schema schema();
  explicit Swim(const Config& config);
  explicit Swim(SwimParams params) : p_(std::move(params)) {}

  TaskSpec spec() const override;
  std::vector<double> reset(std::uint64_t seed, World& world) override;
  void apply_action(std::span<const double> action, World& world) override;
  void substep(World& world) override;
  StepOutcome observe(World& world) override;
  std::map<std::string, double> episode_metrics() const override;

  const std::vector<SwimSample>& samples() const { return samples_; }

 private:
  SwimParams p_;
  double length_ = 0;
  std::vector<double> joint_s_;
  std::vector<SwimSample> samples_;
  std::optional<std::size_t> tail_marker_;
  Eigen::Vector2d last_centroid_ = Eigen::Vector2d::Zero();
  int steps_ = 0;
};

}  // namespace rheo::tasks
