#include "environment.hpp"

#include <rheo/errors.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace rheo::host {

namespace {

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Streams of one episode seed, one per plugin role.
enum Stream : std::uint64_t { kFluid = 1, kBody = 2, kCoupler = 3, kTask = 4 };

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

bool all_finite(std::span<const double> v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  return splitmix64(splitmix64(seed) ^ splitmix64(~stream));
}

std::optional<int> substeps_for(double control_dt, double dt) {
  if (!(dt > 0) || !(control_dt > 0)) return std::nullopt;
  const double ratio = control_dt / dt;
  const double n = std::round(ratio);
  if (n < 1 || std::abs(ratio - n) > 1e-9 * std::max(1.0, n)) return std::nullopt;
  return static_cast<int>(n);
}

Environment::Environment(Task& task, Body* body, FluidSolver* fluid, Coupler* coupler,
                         double control_dt, double simulation_dt)
    : task_(task), body_(body), fluid_(fluid), coupler_(coupler), spec_(task.spec()) {
  if (spec_.needs_body && !body_)
    throw Error("the task needs a body: add a [body] section (e.g. plugin = \"fish_body\")");
  if (spec_.needs_fluid && !fluid_)
    throw Error("the task needs a fluid: add a [fluid] section (e.g. plugin = \"lbm_cpu\") and a [coupler]");
  if (fluid_ && body_ && !coupler_)
    throw Error("a scene with a fluid and a body needs a [coupler] (e.g. plugin = \"ibm\")");
  if (coupler_ && !(fluid_ && body_))
    throw Error("a [coupler] needs both a [fluid] and a [body]");
  if (spec_.observation.low.size() != spec_.observation.high.size() ||
      spec_.action.low.size() != spec_.action.high.size())
    throw Error("the task's spec has low and high bounds of different sizes");

  if (fluid_) {
    simulation_dt_ = fluid_->grid().dt;
    const auto n = substeps_for(control_dt, simulation_dt_);
    if (!n)
      throw Error("[run] control_dt = " + num(control_dt) + " s is not a whole multiple of the fluid's dt = " +
                  num(simulation_dt_) + " s (nearest: " +
                  num(std::max(1.0, std::round(control_dt / simulation_dt_)) * simulation_dt_) + " s)");
    substeps_ = *n;
    control_dt_ = control_dt;
  } else {
    control_dt_ = spec_.control_dt > 0 ? spec_.control_dt : control_dt;
    if (!(control_dt_ > 0)) throw Error("control_dt must be positive");
    if (body_ && simulation_dt > 0) {
      const auto n = substeps_for(control_dt_, simulation_dt);
      if (!n)
        throw Error("[run] control_dt = " + num(control_dt_) + " s is not a whole multiple of simulation_dt = " +
                    num(simulation_dt) + " s");
      substeps_ = *n;
      simulation_dt_ = simulation_dt;
    } else {
      substeps_ = 1;
      simulation_dt_ = control_dt_;
    }
  }
  if (coupler_) {
    Body* const bodies[] = {body_};
    coupler_->attach(*fluid_, bodies);
  }
}

std::vector<double> Environment::reset(std::uint64_t seed, const Flow& flow) {
  flow_ = flow;
  control_steps_ = 0;
  simulation_steps_ = 0;
  if (fluid_) {
    fluid_->set_flow(flow);
    fluid_->reset(derive_seed(seed, kFluid));
  }
  if (body_) body_->reset(derive_seed(seed, kBody));
  if (coupler_) coupler_->reset(derive_seed(seed, kCoupler));
  std::vector<double> obs = task_.reset(derive_seed(seed, kTask), *this);
  if (body_) body_->update_markers();  // the task placed the body
  if (obs.size() != spec_.observation.size())
    throw Error("the task's reset returned " + std::to_string(obs.size()) + " observations, its spec says " +
                std::to_string(spec_.observation.size()));
  if (!all_finite(obs)) throw DivergenceError("the task's first observation is not finite");
  last_action_.assign(spec_.action.size(), 0.0);
  done_ = false;
  return obs;
}

StepOutcome Environment::step(std::span<const double> action) {
  if (done_) throw Error("step() after the episode ended (or before the first reset): call reset()");
  if (action.size() != spec_.action.size())
    throw Error("an action of size " + std::to_string(action.size()) + " for a task whose action space has " +
                std::to_string(spec_.action.size()));
  if (!all_finite(action)) throw Error("the action is not finite");
  for (std::size_t i = 0; i < action.size(); ++i)
    last_action_[i] = std::clamp(action[i], spec_.action.low[i], spec_.action.high[i]);

  task_.apply_action(last_action_, *this);
  for (int k = 0; k < substeps_; ++k) {
    task_.substep(*this);
    if (body_) body_->update_markers();
    if (coupler_) coupler_->exchange();
    if (fluid_) fluid_->step();
    if (body_) body_->step(simulation_dt_);
    ++simulation_steps_;
  }
  ++control_steps_;
  if (fluid_) fluid_->check_health();

  StepOutcome out = task_.observe(*this);
  if (out.observation.size() != spec_.observation.size())
    throw Error("the task returned " + std::to_string(out.observation.size()) + " observations, its spec says " +
                std::to_string(spec_.observation.size()));
  if (!all_finite(out.observation) || !std::isfinite(out.reward))
    throw DivergenceError("non-finite observation or reward at control step " + std::to_string(control_steps_) +
                          " (t = " + num(time()) + " s)");
  if (spec_.max_steps > 0 && control_steps_ >= spec_.max_steps && !out.terminated) out.truncated = true;
  done_ = out.terminated || out.truncated;
  return out;
}

}  // namespace rheo::host
