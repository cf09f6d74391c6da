// A scripted, non-learning agent: sinusoidal normalised actions per control step, joint j
// lagging joint j-1 by `phase_lag` (a travelling wave from head to tail). For end-to-end tests
// and for showing a fish swim before any policy is trained.
#pragma once

#include <rheo/agent.hpp>
#include <rheo/config.hpp>

#include <cstdint>
#include <vector>

namespace rheo::agents {

struct OpenLoopParams {
  double amplitude = 0.8;                 // fraction of each action's half range
  std::vector<double> joint_amplitudes;   // per action; empty: `amplitude` for all
  double period_steps = 5.0;              // control steps per cycle (1 Hz at control_dt 0.2 s)
  double phase_lag = 1.0471975511965976;  // rad between successive actions (pi/3)
  double offset = 0.0;                    // normalised bias added to every action (turning)
};

Schema open_loop_schema();
OpenLoopParams open_loop_params(const Config& config);

class OpenLoop : public Agent {
 public:
  explicit OpenLoop(OpenLoopParams p) : p_(std::move(p)) {}
  void setup(const TaskSpec& spec) override;
  void reset(std::uint64_t seed) override;
  void begin_episode(std::span<const double> observation) override;
  // a_j(k) = mid_j + half_j clamp(offset + A_j sin(2 pi k / period - j phase_lag), -1, 1), k the
  // act() calls since begin_episode. The observation is ignored (open loop); explore is ignored.
  std::vector<double> act(std::span<const double> observation, bool explore) override;
  std::map<std::string, double> observe(const Transition&) override { return {}; }
  void save(const std::filesystem::path& dir) const override;
  void load(const std::filesystem::path& dir) override;

 private:
  OpenLoopParams p_;
  TaskSpec spec_;
  bool is_setup_ = false;
  std::int64_t step_ = 0;
};

}  // namespace rheo::agents
