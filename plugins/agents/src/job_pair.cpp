#include "rheo_agents/job_pair.hpp"

#include <torch/torch.h>

#include <chrono>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace rheo::agents {

namespace {
constexpr std::uint64_t pack(std::uint32_t epoch, std::uint32_t claimed) { return (std::uint64_t(epoch) << 32) | claimed; }
std::uint32_t epoch_of(std::uint64_t s) { return static_cast<std::uint32_t>(s >> 32); }
std::uint32_t claimed_of(std::uint64_t s) { return static_cast<std::uint32_t>(s & 0xFFFFFFFFu); }
// After a job the helper keeps looking for the next pair this long before it sleeps: long enough
// to bridge the short serial steps between the pairs of one SAC update, short enough not to burn
// a core between updates (a coupled run's fluid step wants it).
constexpr auto spin_before_sleep = std::chrono::microseconds(300);
}  // namespace

JobPair::JobPair() : helper_([this] { helper_loop(); }) {}

JobPair::~JobPair() {
  stop_.store(true);
  {
    std::lock_guard lock(mutex_);
    state_.fetch_add(pack(1, 0));  // a new "pair" the helper sees, then stops
  }
  wake_helper_.notify_one();
  helper_.join();
}

int JobPair::claim(std::uint32_t epoch) {
  std::uint64_t s = state_.load(std::memory_order_acquire);
  while (epoch_of(s) == epoch && claimed_of(s) < 2)
    if (state_.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel, std::memory_order_acquire))
      return static_cast<int>(claimed_of(s));
  return -1;
}

void JobPair::run(const std::function<void(int)>& job) {
  job_ = &job;
  error_[0] = error_[1] = nullptr;
  done_.store(0, std::memory_order_relaxed);
  const std::uint32_t epoch = epoch_of(state_.load(std::memory_order_relaxed)) + 1;
  state_.store(pack(epoch, 0));  // publishes job_ as well
  if (helper_sleeping_.load()) {
    std::lock_guard lock(mutex_);
    wake_helper_.notify_one();
  }
  for (int k; (k = claim(epoch)) >= 0;) {
    try {
      job(k);
    } catch (...) {
      error_[k] = std::current_exception();
    }
    done_.fetch_add(1, std::memory_order_acq_rel);
  }
  // Both claimed: wait for the helper's job, if it took one.
  if (done_.load() < 2) {
    std::unique_lock lock(mutex_);
    caller_waiting_.store(true);
    wake_caller_.wait(lock, [this] { return done_.load() == 2; });
    caller_waiting_.store(false);
  }
  for (const auto& e : error_)
    if (e) std::rethrow_exception(e);
}

void JobPair::helper_loop() {
#ifdef _OPENMP
  omp_set_num_threads(1);  // a oneDNN GEMM called from here must not open a team of its own
#endif
  torch::NoGradGuard no_grad;  // grad mode is per thread
  std::uint64_t seen = state_.load(std::memory_order_acquire);
  while (true) {
    // Wait for a new pair: spin a little, then sleep on the state word.
    auto until = std::chrono::steady_clock::now() + spin_before_sleep;
    std::uint64_t s;
    while ((s = state_.load(std::memory_order_acquire)) == seen) {
#if defined(__x86_64__)
      __builtin_ia32_pause();
#endif
      if (std::chrono::steady_clock::now() > until) {
        std::unique_lock lock(mutex_);
        helper_sleeping_.store(true);
        wake_helper_.wait(lock, [&] { return state_.load() != seen; });
        helper_sleeping_.store(false);
        until = std::chrono::steady_clock::now() + spin_before_sleep;
      }
    }
    seen = s;
    if (stop_.load()) return;
    const std::uint32_t epoch = epoch_of(s);
    for (int k; (k = claim(epoch)) >= 0;) {
      try {
        (*job_)(k);
      } catch (...) {
        error_[k] = std::current_exception();
      }
      helper_jobs_.fetch_add(1, std::memory_order_relaxed);
      done_.fetch_add(1);
      if (caller_waiting_.load()) {
        std::lock_guard lock(mutex_);
        wake_caller_.notify_one();
      }
    }
    seen = state_.load(std::memory_order_acquire);
    if (epoch_of(seen) != epoch) seen = pack(epoch, 2);  // a newer pair is already out: take it next
  }
}

}  // namespace rheo::agents
