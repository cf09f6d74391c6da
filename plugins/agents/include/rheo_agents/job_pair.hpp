// Two independent jobs on two threads without a barrier: the caller and one helper thread each
// claim jobs of the pair until none is left, and the caller waits only for a job the helper has
// actually started. A helper that is asleep or descheduled (a loaded machine) costs nothing: the
// caller then runs both jobs itself. (An OpenMP team waits at every region's end for all its
// threads; measured on the loaded 2-core machine that cost ~7 ms per region.)
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace rheo::agents {

class JobPair {
 public:
  JobPair();
  ~JobPair();
  JobPair(const JobPair&) = delete;
  JobPair& operator=(const JobPair&) = delete;

  // Runs job(0) and job(1), each exactly once, on whichever thread claims it first; returns when
  // both are done; rethrows the first exception of either.
  void run(const std::function<void(int)>& job);
  // How many jobs the helper has run so far (for the benchmark).
  std::int64_t helper_jobs() const { return helper_jobs_.load(std::memory_order_relaxed); }

 private:
  void helper_loop();
  // Claims the next job of pair `epoch`: its index (0 or 1), or -1 when none is left.
  int claim(std::uint32_t epoch);

  // High 32 bits: the pair's number; low bits: jobs claimed so far.
  std::atomic<std::uint64_t> state_{0};
  std::atomic<int> done_{0};
  // Sleeping (mutex + condition variable; flags seq_cst so that a wake-up is never lost).
  std::mutex mutex_;
  std::condition_variable wake_helper_, wake_caller_;
  std::atomic<bool> helper_sleeping_{false}, caller_waiting_{false};
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> helper_jobs_{0};
  const std::function<void(int)>* job_ = nullptr;
  std::exception_ptr error_[2];
  std::thread helper_;
};

}  // namespace rheo::agents
