// Role interface: an agent (sac, flow_estimator, estimated_flow_controller, scripted controllers).
#pragma once

#include <rheo/fluid.hpp>
#include <rheo/plugin_base.hpp>
#include <rheo/task.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace rheo {

struct Transition {
  std::span<const double> observation;
  std::span<const double> action;
  double reward = 0;
  std::span<const double> next_observation;
  bool terminated = false;
  bool truncated = false;
  Flow flow;  // the episode's background flow (mu), kept for the flow estimator
};

class RHEO_EXPORT Agent : public Plugin {
 public:
  static constexpr Kind kind = Kind::Agent;

  // Once, before the first reset: the task's spaces fix the network sizes.
  virtual void setup(const TaskSpec& spec) = 0;

  // Seed every random stream (weights, exploration, sampling).
  virtual void reset(std::uint64_t seed) = 0;

  // Start of an episode (clears per-episode history, e.g. the estimator's window).
  virtual void begin_episode(std::span<const double> /*observation*/) {}

  // An action within spec.action. explore=false: the deterministic (evaluation) action.
  virtual std::vector<double> act(std::span<const double> observation, bool explore) = 0;

  // False for agents that learn something other than a policy (the flow estimator): their act()
  // throws Error, so runners refuse them in simulate/train/evaluate and conformance suites skip
  // the action checks.
  virtual bool has_policy() const { return true; }

  // Every environment transition, in order. Learning agents store it and may update;
  // the returned metrics (losses, alpha...) are logged when not empty.
  virtual std::map<std::string, double> observe(const Transition& t) = 0;

  // Offline learning from data the agent loads itself (the FCE from an FIC's replay buffer).
  // Returns metrics (held-out errors). Agents without offline learning return an empty map.
  virtual std::map<std::string, double> train_offline() { return {}; }

  // Checkpoint: everything needed to continue bit-exactly (weights, optimisers, buffer, RNG,
  // counters), written atomically into `dir` (temp file, then rename).
  virtual void save(const std::filesystem::path& dir) const = 0;
  virtual void load(const std::filesystem::path& dir) = 0;
};

}  // namespace rheo
