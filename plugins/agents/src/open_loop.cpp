#include "rheo_agents/open_loop.hpp"

#include "rheo_agents/npz.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace rheo::agents {

Schema open_loop_schema() {
  const OpenLoopParams d;
  Schema s;
  s.real("amplitude", "1", d.amplitude, "sine amplitude as a fraction of each action's half range").range(0.0, 1.0);
  s.reals("joint_amplitudes", "1", {}, "per-action amplitudes (empty: `amplitude` for every action)").range(0.0, 1.0);
  s.real("period_steps", "control steps", d.period_steps, "control steps per cycle (frequency = 1 / (period_steps x control_dt))").range(2.0, 1e6);
  s.real("phase_lag", "rad", d.phase_lag, "phase by which action j lags action j-1 (head-to-tail wave)").range(-2 * std::numbers::pi, 2 * std::numbers::pi);
  s.real("offset", "1", d.offset, "normalised bias added before clamping (a constant turn)").range(-1.0, 1.0);
  return s;
}

OpenLoopParams open_loop_params(const Config& c) {
  OpenLoopParams p;
  p.amplitude = c.get<double>("amplitude");
  p.joint_amplitudes = c.get<std::vector<double>>("joint_amplitudes");
  p.period_steps = c.get<double>("period_steps");
  p.phase_lag = c.get<double>("phase_lag");
  p.offset = c.get<double>("offset");
  return p;
}

void OpenLoop::setup(const TaskSpec& spec) {
  if (spec.action.size() == 0) throw Error("open_loop: the task has no actions");
  if (!p_.joint_amplitudes.empty() && p_.joint_amplitudes.size() != spec.action.size())
    throw Error("open_loop: joint_amplitudes has " + std::to_string(p_.joint_amplitudes.size()) +
                " entries, the task has " + std::to_string(spec.action.size()) + " actions");
  for (std::size_t i = 0; i < spec.action.size(); ++i)
    if (!std::isfinite(spec.action.low[i]) || !std::isfinite(spec.action.high[i]))
      throw Error("open_loop: action " + std::to_string(i) + " needs finite bounds");
  spec_ = spec;
  is_setup_ = true;
  step_ = 0;
}

void OpenLoop::reset(std::uint64_t /*seed*/) { step_ = 0; }  // deterministic: nothing to seed

void OpenLoop::begin_episode(std::span<const double>) { step_ = 0; }

std::vector<double> OpenLoop::act(std::span<const double>, bool) {
  if (!is_setup_) throw Error("open_loop: act() before setup()");
  std::vector<double> a(spec_.action.size());
  const double phase = 2.0 * std::numbers::pi * double(step_) / p_.period_steps;
  for (std::size_t j = 0; j < a.size(); ++j) {
    const double amp = p_.joint_amplitudes.empty() ? p_.amplitude : p_.joint_amplitudes[j];
    const double n = std::clamp(p_.offset + amp * std::sin(phase - double(j) * p_.phase_lag), -1.0, 1.0);
    const double lo = spec_.action.low[j], hi = spec_.action.high[j];
    a[j] = 0.5 * (lo + hi) + 0.5 * (hi - lo) * n;
  }
  ++step_;
  return a;
}

void OpenLoop::save(const std::filesystem::path& dir) const {
  std::filesystem::create_directories(dir);
  write_npz(dir / "open_loop.npz", {{"step", NpyArray::from_int64s({step_}, {1})}});
}

void OpenLoop::load(const std::filesystem::path& dir) {
  const auto file = dir / "open_loop.npz";
  step_ = require(read_npz(file), "step", file).int64s().at(0);
}

}  // namespace rheo::agents
