#pragma once
// A periodic loop on absolute deadlines, measured (docs/realtime.md):
//
//   d_0 = t_start + T,   d_{k+1} = d_k + T,   T = round(10⁹ / rate_hz) ns   (CLOCK_MONOTONIC)
//   each tick k: clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, d_k); t_wake = now;
//                tick(k); t_end = now
//   wake-up latency  = t_wake − d_k          (the scheduler's lateness; what cyclictest measures)
//   compute time     = t_end − t_wake        (the tick callback)
//   overrun          = t_end > d_{k+1}       (the tick finished after the next deadline)
//
// Deadlines are absolute, so the period does not drift with the tick's duration or the wake-up
// latency (a relative sleep of T after each tick would run slow by both).
//
// Overrun policies (OverrunPolicy):
//   skip      the next deadline is the first grid deadline after t_end: the m = ⌊(t_end −
//             d_{k+1}) / T⌋ + 1 deadlines already passed are not run (`skipped += m`), tick
//             indices keep counting time (the next tick is k + 1 + m), the grid never shifts.
//   catch_up  the missed ticks run back-to-back, each with its own index, until the loop is
//             back on the grid; every tick runs. A late tick whose own deadline has passed
//             counts as an overrun too when it ends after its next deadline.
//
// Optional real-time setup, each degrading to a warning in LoopStats::warnings (never failing
// the run) when not permitted or impossible: SCHED_FIFO at `fifo_priority` (1..99 on Linux;
// needs root, CAP_SYS_NICE or RLIMIT_RTPRIO), mlockall(MCL_CURRENT | MCL_FUTURE) with the stack
// prefaulted, pinning to `cpu`. All three are undone when run_periodic returns.
//
// Guarantees: the histograms are allocated before the first tick; the loop itself (sleep,
// clock reads, recording, policy) never touches the heap and is O(1) per tick (catch_up: O(1)
// per missed tick). `stop`, when given, is read before every tick and when a signal interrupts
// the sleep: setting it from a signal handler ends the loop within one tick.
//
// These are not real-time kernels: the latencies are distributions, never a hard maximum.
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "latency_stats.hpp"
#include "magctl/core/result.hpp"

namespace magctl::rt {

enum class OverrunPolicy { skip, catch_up };

struct LoopConfig {
  double rate_hz = 4000;      ///< ticks per second; the period is rounded to whole nanoseconds
  long ticks = 0;             ///< deadlines to run (indices 0 .. ticks−1); 0: until stopped
  int fifo_priority = 0;      ///< SCHED_FIFO priority; 0 keeps the thread's policy
  bool lock_memory = false;   ///< mlockall(MCL_CURRENT | MCL_FUTURE) and prefault the stack
  int cpu = -1;               ///< pin the calling thread to this CPU; −1: leave it
  OverrunPolicy overrun = OverrunPolicy::skip;
  bool sleep = true;          ///< false: back-to-back ticks, for tests and fast simulation
};

/// What a run did. Latencies and compute times in nanoseconds.
struct LoopStats {
  long ticks = 0;     ///< tick callbacks run
  long overruns = 0;  ///< ticks that finished after the next deadline
  long skipped = 0;   ///< deadlines not run (policy skip); ticks + skipped = deadlines passed
  /// t_wake − d_k: 1 µs bins up to 10 ms (empty when `sleep` is false).
  Histogram wakeup_ns{1000, 10000};
  /// t_end − t_wake: 100 ns bins up to 2 ms.
  Histogram compute_ns{100, 20000};
  std::vector<std::string> warnings;  ///< real-time requests that could not be honoured
  std::optional<Error> error;         ///< an invalid LoopConfig: then no tick ran
  std::int64_t period_ns = 0;
  bool stopped = false;               ///< ended by the stop flag or the tick returning false
  // What was in effect during the run.
  bool fifo = false;
  bool memory_locked = false;
  bool pinned = false;
};

/// The first thing wrong with `config`, or nothing.
[[nodiscard]] inline std::optional<Error> check(const LoopConfig& config) noexcept {
  if (!std::isfinite(config.rate_hz) || config.rate_hz <= 0.0)
    return make_error(ErrorCode::invalid_argument, "LoopConfig::rate_hz must be finite and > 0, got ",
                      config.rate_hz);
  if (config.rate_hz > 1e6)
    return make_error(ErrorCode::invalid_argument,
                      "LoopConfig::rate_hz above 1 MHz (a period under 1 us) is not a periodic loop, got ",
                      config.rate_hz);
  if (config.rate_hz < 1e-3)
    return make_error(ErrorCode::invalid_argument, "LoopConfig::rate_hz below 0.001 Hz, got ", config.rate_hz);
  if (config.ticks < 0)
    return make_error(ErrorCode::invalid_argument, "LoopConfig::ticks must be >= 0 (0: until stopped), got ",
                      config.ticks);
  if (config.fifo_priority < 0)
    return make_error(ErrorCode::invalid_argument, "LoopConfig::fifo_priority must be >= 0 (0: no SCHED_FIFO), got ",
                      config.fifo_priority);
  if (config.cpu < -1)
    return make_error(ErrorCode::invalid_argument, "LoopConfig::cpu must be >= 0, or -1 for no pinning, got ",
                      config.cpu);
  return std::nullopt;
}

namespace detail {

[[nodiscard]] inline std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

[[nodiscard]] inline timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return ts;
}

[[nodiscard]] inline bool is_set(const volatile std::sig_atomic_t* stop) noexcept {
  return stop != nullptr && *stop != 0;
}

/// Sleeps until the absolute time `deadline_ns`; false when `stop` was set while asleep.
[[nodiscard]] inline bool sleep_until(std::int64_t deadline_ns, const volatile std::sig_atomic_t* stop) noexcept {
  const timespec ts = to_timespec(deadline_ns);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    if (is_set(stop)) return false;
  }
  return true;
}

inline std::string errno_text(int code) { return std::string(std::strerror(code)); }

/// Applies the optional real-time requests of a LoopConfig for the calling thread, noting in
/// `stats` what took effect and why not; undoes them on destruction.
class RealtimeScope {
 public:
  RealtimeScope(const LoopConfig& config, LoopStats& stats) {
    if (config.cpu >= 0) pin(config.cpu, stats);
    if (config.lock_memory) lock(stats);
    if (config.fifo_priority > 0) set_fifo(config.fifo_priority, stats);
  }
  RealtimeScope(const RealtimeScope&) = delete;
  RealtimeScope& operator=(const RealtimeScope&) = delete;
  ~RealtimeScope() {
    if (fifo_set_) pthread_setschedparam(pthread_self(), old_policy_, &old_param_);
    if (locked_) munlockall();
    if (pinned_) pthread_setaffinity_np(pthread_self(), sizeof(old_cpus_), &old_cpus_);
  }

 private:
  void pin(int cpu, LoopStats& stats) {
    if (cpu >= CPU_SETSIZE) {
      stats.warnings.push_back("cpu " + std::to_string(cpu) + ": beyond CPU_SETSIZE; running unpinned");
      return;
    }
    if (const int rc = pthread_getaffinity_np(pthread_self(), sizeof(old_cpus_), &old_cpus_); rc != 0) {
      stats.warnings.push_back("cpu " + std::to_string(cpu) + ": pthread_getaffinity_np: " + errno_text(rc) +
                               "; running unpinned");
      return;
    }
    cpu_set_t want;
    CPU_ZERO(&want);
    CPU_SET(cpu, &want);
    if (const int rc = pthread_setaffinity_np(pthread_self(), sizeof(want), &want); rc != 0) {
      stats.warnings.push_back("cpu " + std::to_string(cpu) + ": pthread_setaffinity_np: " + errno_text(rc) +
                               (rc == EINVAL ? " (no such CPU online)" : "") + "; running unpinned");
      return;
    }
    pinned_ = stats.pinned = true;
  }

  void lock(LoopStats& stats) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
      const int e = errno;
      stats.warnings.push_back("lock_memory: mlockall: " + errno_text(e) +
                               (e == EPERM || e == ENOMEM ? " (needs root, CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)" : "") +
                               "; running with pageable memory");
      return;
    }
    locked_ = stats.memory_locked = true;
    prefault_stack();
  }

  // Touches the stack the loop will use, so its first deep call does not page-fault.
  static void prefault_stack() noexcept {
    constexpr std::size_t bytes = 64 * 1024;
    unsigned char block[bytes];
    std::memset(block, 0, bytes);
    __asm__ __volatile__("" : : "r"(block) : "memory");  // keeps the stores
  }

  void set_fifo(int priority, LoopStats& stats) {
    const int lo = sched_get_priority_min(SCHED_FIFO);
    const int hi = sched_get_priority_max(SCHED_FIFO);
    const std::string what = "fifo_priority " + std::to_string(priority) + ": ";
    if (priority < lo || priority > hi) {
      stats.warnings.push_back(what + "outside SCHED_FIFO's range " + std::to_string(lo) + ".." +
                               std::to_string(hi) + "; running at the thread's policy");
      return;
    }
    if (const int rc = pthread_getschedparam(pthread_self(), &old_policy_, &old_param_); rc != 0) {
      stats.warnings.push_back(what + "pthread_getschedparam: " + errno_text(rc) + "; running at the thread's policy");
      return;
    }
    sched_param param{};
    param.sched_priority = priority;
    if (const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param); rc != 0) {
      stats.warnings.push_back(what + "SCHED_FIFO: " + errno_text(rc) +
                               (rc == EPERM ? " (needs root, CAP_SYS_NICE or RLIMIT_RTPRIO)" : "") +
                               "; running at the thread's policy");
      return;
    }
    fifo_set_ = stats.fifo = true;
  }

  bool pinned_ = false;
  bool locked_ = false;
  bool fifo_set_ = false;
  cpu_set_t old_cpus_{};
  int old_policy_ = SCHED_OTHER;
  sched_param old_param_{};
};

}  // namespace detail

/// Runs `tick(k)` for k = 0, 1, ... on the deadlines of `config` (see the header comment) until
/// `config.ticks` deadlines have passed, `tick` returns false, or `*stop` becomes non-zero.
/// `tick` is `bool(long k) noexcept`; k is the deadline index (time k·T after the first deadline).
template <class Tick>
[[nodiscard]] LoopStats run_periodic(const LoopConfig& config, Tick&& tick,
                                     const volatile std::sig_atomic_t* stop = nullptr) {
  static_assert(std::is_nothrow_invocable_r_v<bool, Tick&, long>,
                "run_periodic: the tick must be callable as bool(long k) noexcept");
  LoopStats stats;
  if (auto e = check(config)) {
    stats.error = *e;
    return stats;
  }
  const auto period = static_cast<std::int64_t>(std::llround(1e9 / config.rate_hz));
  stats.period_ns = period;
  const long last = config.ticks;  // 0: unbounded
  const detail::RealtimeScope scope(config, stats);

  if (!config.sleep) {
    for (long k = 0; last == 0 || k < last; ++k) {
      if (detail::is_set(stop)) { stats.stopped = true; break; }
      const std::int64_t start = detail::monotonic_ns();
      const bool go = tick(k);
      stats.compute_ns.record(detail::monotonic_ns() - start);
      ++stats.ticks;
      if (!go) { stats.stopped = true; break; }
    }
    return stats;
  }

  std::int64_t deadline = detail::monotonic_ns() + period;
  long k = 0;
  while (last == 0 || k < last) {
    if (detail::is_set(stop) || !detail::sleep_until(deadline, stop)) { stats.stopped = true; break; }
    const std::int64_t wake = detail::monotonic_ns();
    const bool go = tick(k);
    const std::int64_t end = detail::monotonic_ns();
    stats.wakeup_ns.record(wake - deadline);
    stats.compute_ns.record(end - wake);
    ++stats.ticks;
    if (!go) { stats.stopped = true; break; }
    deadline += period;
    ++k;
    if (end > deadline) {
      ++stats.overruns;
      if (config.overrun == OverrunPolicy::skip) {
        long missed = static_cast<long>((end - deadline) / period) + 1;
        if (last != 0) missed = std::min(missed, last - k);
        stats.skipped += missed;
        k += missed;
        deadline += missed * period;
      }
    }
  }
  return stats;
}

}  // namespace magctl::rt

/// The loop's namespace, also as plain `rt::` (code outside namespace magctl).
namespace rt = magctl::rt;  // NOLINT(misc-unused-alias-decls)
