// The SAC replay buffer: a ring of the latest `capacity` transitions, float32, in arrival order.
// Besides (s, a, r, s', terminated) it keeps what the flow estimator trains on: each transition's
// background flow mu and its step index within its episode (to cut histories at episode starts).
#pragma once

#include "rheo_agents/npz.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace rheo::agents {

class ReplayBuffer {
 public:
  ReplayBuffer() = default;
  ReplayBuffer(std::size_t capacity, std::size_t obs_dim, std::size_t act_dim);

  // `action` normalised to [-1, 1]; `episode_step` 0 for an episode's first transition.
  void add(const double* obs, const double* action, double reward, const double* next_obs,
           bool terminated, bool truncated, double flow_direction, double flow_speed,
           std::int64_t episode_step);

  std::size_t size() const { return size_; }
  std::size_t capacity() const { return capacity_; }
  std::size_t obs_dim() const { return obs_dim_; }
  std::size_t act_dim() const { return act_dim_; }

  // Physical slot of the i-th oldest stored transition (i in [0, size)). Samplers draw the
  // chronological index, so a buffer reloaded from a checkpoint (stored oldest first) samples
  // the same transitions as the one that was saved.
  std::size_t slot(std::size_t chronological) const;

  const float* obs(std::size_t s) const { return &obs_[s * obs_dim_]; }
  const float* action(std::size_t s) const { return &act_[s * act_dim_]; }
  const float* next_obs(std::size_t s) const { return &next_obs_[s * obs_dim_]; }
  float reward(std::size_t s) const { return reward_[s]; }
  float terminated(std::size_t s) const { return terminated_[s]; }
  float truncated(std::size_t s) const { return truncated_[s]; }
  float flow_direction(std::size_t s) const { return flow_direction_[s]; }
  float flow_speed(std::size_t s) const { return flow_speed_[s]; }
  std::int64_t episode_step(std::size_t s) const { return episode_step_[s]; }

  // Stored in chronological order (oldest first), so a reader needs no ring arithmetic:
  // "<prefix>.obs" [n, obs_dim], ".action", ".reward", ".next_obs", ".terminated", ".truncated",
  // ".flow_direction", ".flow_speed" (float32), ".episode_step" (int64), ".capacity".
  void save(NpzArchive& out, const std::string& prefix) const;
  // Loads into this buffer (its capacity and sizes must match unless `adopt_capacity`).
  void load(const NpzArchive& in, const std::string& prefix, const std::string& file, bool adopt_capacity = false);

 private:
  std::size_t capacity_ = 0, obs_dim_ = 0, act_dim_ = 0;
  std::size_t size_ = 0, next_ = 0;
  std::vector<float> obs_, act_, next_obs_, reward_, terminated_, truncated_, flow_direction_, flow_speed_;
  std::vector<std::int64_t> episode_step_;
};

}  // namespace rheo::agents
