#include "rheo_agents/replay_buffer.hpp"

#include <rheo/errors.hpp>

namespace rheo::agents {

ReplayBuffer::ReplayBuffer(std::size_t capacity, std::size_t obs_dim, std::size_t act_dim)
    : capacity_(capacity), obs_dim_(obs_dim), act_dim_(act_dim) {
  if (capacity_ == 0) throw Error("replay buffer capacity must be positive");
  obs_.resize(capacity_ * obs_dim_);
  next_obs_.resize(capacity_ * obs_dim_);
  act_.resize(capacity_ * act_dim_);
  reward_.resize(capacity_);
  terminated_.resize(capacity_);
  truncated_.resize(capacity_);
  flow_direction_.resize(capacity_);
  flow_speed_.resize(capacity_);
  episode_step_.resize(capacity_);
}

void ReplayBuffer::add(const double* obs, const double* action, double reward, const double* next_obs,
                       bool terminated, bool truncated, double flow_direction, double flow_speed,
                       std::int64_t episode_step) {
  const std::size_t s = next_;
  for (std::size_t i = 0; i < obs_dim_; ++i) {
    obs_[s * obs_dim_ + i] = static_cast<float>(obs[i]);
    next_obs_[s * obs_dim_ + i] = static_cast<float>(next_obs[i]);
  }
  for (std::size_t i = 0; i < act_dim_; ++i) act_[s * act_dim_ + i] = static_cast<float>(action[i]);
  reward_[s] = static_cast<float>(reward);
  terminated_[s] = terminated ? 1.0f : 0.0f;
  truncated_[s] = truncated ? 1.0f : 0.0f;
  flow_direction_[s] = static_cast<float>(flow_direction);
  flow_speed_[s] = static_cast<float>(flow_speed);
  episode_step_[s] = episode_step;
  next_ = (next_ + 1) % capacity_;
  if (size_ < capacity_) ++size_;
}

std::size_t ReplayBuffer::slot(std::size_t chronological) const {
  const std::size_t oldest = size_ < capacity_ ? 0 : next_;
  return (oldest + chronological) % capacity_;
}

namespace {
template <class T>
std::vector<T> gather(const std::vector<T>& src, std::size_t width, const ReplayBuffer& b) {
  std::vector<T> out(b.size() * width);
  for (std::size_t i = 0; i < b.size(); ++i) {
    const std::size_t s = b.slot(i);
    for (std::size_t j = 0; j < width; ++j) out[i * width + j] = src[s * width + j];
  }
  return out;
}
}  // namespace

void ReplayBuffer::save(NpzArchive& out, const std::string& prefix) const {
  const auto n = static_cast<std::int64_t>(size_);
  const auto od = static_cast<std::int64_t>(obs_dim_), ad = static_cast<std::int64_t>(act_dim_);
  out[prefix + ".obs"] = NpyArray::from_floats(gather(obs_, obs_dim_, *this), {n, od});
  out[prefix + ".next_obs"] = NpyArray::from_floats(gather(next_obs_, obs_dim_, *this), {n, od});
  out[prefix + ".action"] = NpyArray::from_floats(gather(act_, act_dim_, *this), {n, ad});
  out[prefix + ".reward"] = NpyArray::from_floats(gather(reward_, 1, *this), {n});
  out[prefix + ".terminated"] = NpyArray::from_floats(gather(terminated_, 1, *this), {n});
  out[prefix + ".truncated"] = NpyArray::from_floats(gather(truncated_, 1, *this), {n});
  out[prefix + ".flow_direction"] = NpyArray::from_floats(gather(flow_direction_, 1, *this), {n});
  out[prefix + ".flow_speed"] = NpyArray::from_floats(gather(flow_speed_, 1, *this), {n});
  out[prefix + ".episode_step"] = NpyArray::from_int64s(gather(episode_step_, 1, *this), {n});
  out[prefix + ".capacity"] = NpyArray::from_int64s({static_cast<std::int64_t>(capacity_)}, {1});
}

void ReplayBuffer::load(const NpzArchive& in, const std::string& prefix, const std::string& file, bool adopt_capacity) {
  const auto& obs = require(in, prefix + ".obs", file);
  const auto& act = require(in, prefix + ".action", file);
  if (obs.shape.size() != 2 || act.shape.size() != 2)
    throw Error(file + ": replay arrays have the wrong rank");
  const auto n = static_cast<std::size_t>(obs.shape[0]);
  const auto od = static_cast<std::size_t>(obs.shape[1]), ad = static_cast<std::size_t>(act.shape[1]);
  const auto cap = static_cast<std::size_t>(require(in, prefix + ".capacity", file).int64s().at(0));
  if (adopt_capacity) {
    *this = ReplayBuffer(std::max<std::size_t>(cap, 1), od, ad);
  } else if (cap != capacity_ || od != obs_dim_ || ad != act_dim_) {
    throw Error(file + ": replay buffer of capacity " + std::to_string(cap) + " for " + std::to_string(od) +
                " observations and " + std::to_string(ad) + " actions does not match this agent (capacity " +
                std::to_string(capacity_) + ", " + std::to_string(obs_dim_) + ", " + std::to_string(act_dim_) + ")");
  }
  if (n > capacity_) throw Error(file + ": replay buffer holds more transitions than its capacity");
  auto o = obs.floats(), no = require(in, prefix + ".next_obs", file).floats(), a = act.floats();
  auto r = require(in, prefix + ".reward", file).floats();
  auto te = require(in, prefix + ".terminated", file).floats();
  auto tr = require(in, prefix + ".truncated", file).floats();
  auto fd = require(in, prefix + ".flow_direction", file).floats();
  auto fs = require(in, prefix + ".flow_speed", file).floats();
  auto es = require(in, prefix + ".episode_step", file).int64s();
  if (no.size() != n * od || a.size() != n * ad || r.size() != n || te.size() != n || tr.size() != n ||
      fd.size() != n || fs.size() != n || es.size() != n)
    throw Error(file + ": replay arrays disagree in length");
  // Chronological order maps onto slots 0..n-1, the next write at n (mod capacity): the same
  // chronological sequence as before, which is all that sampling and the estimator look at.
  std::copy(o.begin(), o.end(), obs_.begin());
  std::copy(no.begin(), no.end(), next_obs_.begin());
  std::copy(a.begin(), a.end(), act_.begin());
  std::copy(r.begin(), r.end(), reward_.begin());
  std::copy(te.begin(), te.end(), terminated_.begin());
  std::copy(tr.begin(), tr.end(), truncated_.begin());
  std::copy(fd.begin(), fd.end(), flow_direction_.begin());
  std::copy(fs.begin(), fs.end(), flow_speed_.begin());
  std::copy(es.begin(), es.end(), episode_step_.begin());
  size_ = n;
  next_ = n % capacity_;
}

}  // namespace rheo::agents
