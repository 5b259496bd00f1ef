// run_periodic's bookkeeping against what the deadline grid predicts: which ticks run under
// each overrun policy when a tick takes two periods, the stop flag, the warnings for requests
// that cannot be honoured, and no heap use once the loop runs. No test asserts a latency bound:
// these machines run no real-time kernel (docs/realtime.md).
#include <catch2/catch.hpp>

#include <pthread.h>
#include <sched.h>
#include <sys/time.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <string>
#include <vector>

#include "periodic_loop.hpp"
#include "support/ident_allocations.hpp"

namespace {

volatile std::sig_atomic_t stop_flag = 0;
extern "C" void on_signal(int) { stop_flag = 1; }

void busy_wait_ns(std::int64_t ns) noexcept {
  const std::int64_t until = magctl::rt::detail::monotonic_ns() + ns;
  while (magctl::rt::detail::monotonic_ns() < until) {
  }
}

bool any_warning_contains(const magctl::rt::LoopStats& s, const std::string& text) {
  return std::any_of(s.warnings.begin(), s.warnings.end(),
                     [&](const std::string& w) { return w.find(text) != std::string::npos; });
}

// The overrun scenario: 100 Hz (T = 10 ms), 250 deadlines, ticks 50 and 150 busy for 2T, the
// others return at once. SCHED_FIFO is asked for to keep the scheduler's delay well under the
// margin the predictions need (a wake-up later than T); without it the test still runs.
magctl::rt::LoopConfig slow_tick_config(magctl::rt::OverrunPolicy policy) {
  magctl::rt::LoopConfig c;
  c.rate_hz = 100;
  c.ticks = 250;
  c.fifo_priority = 20;
  c.overrun = policy;
  return c;
}
constexpr bool is_slow(long k) { return k % 100 == 50; }

}  // namespace

TEST_CASE("run_periodic: an invalid config is an error and runs no tick", "[rt][periodic_loop]") {
  long calls = 0;
  auto count = [&](long) noexcept { ++calls; return true; };
  for (double rate : {0.0, -4000.0, std::nan(""), 1e9}) {
    magctl::rt::LoopConfig c;
    c.rate_hz = rate;
    c.ticks = 3;
    const auto s = magctl::rt::run_periodic(c, count);
    REQUIRE(s.error.has_value());
    CHECK(std::string(s.error->what()).find("rate_hz") != std::string::npos);
  }
  magctl::rt::LoopConfig c;
  c.ticks = -1;
  CHECK(std::string(magctl::rt::run_periodic(c, count).error->what()).find("ticks") != std::string::npos);
  c = {};
  c.fifo_priority = -5;
  CHECK(std::string(magctl::rt::run_periodic(c, count).error->what()).find("fifo_priority") != std::string::npos);
  CHECK(calls == 0);
}

TEST_CASE("run_periodic: back-to-back ticks, indices in order, the tick stops the loop", "[rt][periodic_loop]") {
  std::vector<long> seen;
  seen.reserve(100);
  magctl::rt::LoopConfig c;
  c.ticks = 37;
  c.sleep = false;
  auto s = rt::run_periodic(c, [&](long k) noexcept { seen.push_back(k); return true; });
  REQUIRE_FALSE(s.error);
  CHECK(s.ticks == 37);
  CHECK(s.compute_ns.count() == 37);
  CHECK(s.wakeup_ns.count() == 0);
  CHECK_FALSE(s.stopped);
  REQUIRE(seen.size() == 37);
  for (long k = 0; k < 37; ++k) CHECK(seen[static_cast<std::size_t>(k)] == k);

  c.ticks = 0;  // unbounded: only the tick ends it
  s = rt::run_periodic(c, [](long k) noexcept { return k < 9; });
  CHECK(s.ticks == 10);
  CHECK(s.stopped);
}

TEST_CASE("run_periodic: the sleeping loop records one latency and one compute time per tick", "[rt][periodic_loop]") {
  magctl::rt::LoopConfig c;  // 4 kHz
  c.ticks = 200;
  std::int64_t first = 0, last = 0;
  long last_k = 0;
  const auto s = rt::run_periodic(c, [&](long k) noexcept {
    const std::int64_t now = magctl::rt::detail::monotonic_ns();
    if (k == 0) first = now;
    last = now;
    last_k = k;
    return true;
  });
  CHECK(s.period_ns == 250'000);
  CHECK(s.ticks + s.skipped == 200);
  CHECK(s.wakeup_ns.count() == s.ticks);
  CHECK(s.compute_ns.count() == s.ticks);
  CHECK(s.wakeup_ns.min() >= 0);  // clock_nanosleep(TIMER_ABSTIME) never returns early
  // Absolute deadlines: tick j cannot start before d_0 + j T; tick 0 started at most the
  // largest latency after d_0.
  CHECK(last_k >= 150);
  CHECK(last - first >= last_k * 250'000 - s.wakeup_ns.max());
}

TEST_CASE("run_periodic, skip: a tick of two periods skips the two deadlines it covered", "[rt][periodic_loop]") {
  // Tick k starts at d_k + L (L < T) and ends at d_k + L + 2T + ε, after d_{k+1} and d_{k+2}:
  // one overrun, m = ⌊(L + 2T + ε − T) / T⌋ + 1 = 2 deadlines skipped, the next tick is k + 3.
  std::vector<long> seen;
  seen.reserve(300);
  const auto c = slow_tick_config(magctl::rt::OverrunPolicy::skip);
  const std::int64_t period = 10'000'000;
  const auto s = rt::run_periodic(c, [&](long k) noexcept {
    seen.push_back(k);
    if (is_slow(k)) busy_wait_ns(2 * period);
    return true;
  });
  INFO("wake-up latency max " << s.wakeup_ns.max() << " ns, warnings " << s.warnings.size());
  CHECK(s.overruns == 2);
  CHECK(s.skipped == 4);
  CHECK(s.ticks == 246);
  std::vector<long> expected;
  for (long k = 0; k < 250; ++k)
    if (k != 51 && k != 52 && k != 151 && k != 152) expected.push_back(k);
  CHECK(seen == expected);
}

TEST_CASE("run_periodic, catch_up: every tick runs, the missed ones back-to-back", "[rt][periodic_loop]") {
  // Tick k ends at d_k + L + 2T + ε: an overrun. Tick k+1 then starts at once, past d_{k+1},
  // and ends after d_{k+2}: an overrun too. Tick k+2 starts after d_{k+2} and ends within
  // microseconds, long before d_{k+3}: the loop is back on the grid. Two overruns per slow tick.
  std::vector<long> seen;
  seen.reserve(300);
  std::vector<std::int64_t> start(250, 0);
  const auto c = slow_tick_config(magctl::rt::OverrunPolicy::catch_up);
  const std::int64_t period = 10'000'000;
  const auto s = rt::run_periodic(c, [&](long k) noexcept {
    seen.push_back(k);
    start[static_cast<std::size_t>(k)] = magctl::rt::detail::monotonic_ns();
    if (is_slow(k)) busy_wait_ns(2 * period);
    return true;
  });
  INFO("wake-up latency max " << s.wakeup_ns.max() << " ns");
  CHECK(s.ticks == 250);
  CHECK(s.skipped == 0);
  CHECK(s.overruns == 4);
  std::vector<long> expected(250);
  for (long k = 0; k < 250; ++k) expected[static_cast<std::size_t>(k)] = k;
  CHECK(seen == expected);
  // The caught-up ticks ran back-to-back: k+1 and k+2 start within a period of each other,
  // where ticks on the grid are a period apart.
  for (long k : {50L, 150L}) {
    const auto i = static_cast<std::size_t>(k);
    CHECK(start[i + 1] - start[i] >= 2 * period);
    CHECK(start[i + 2] - start[i + 1] < period);
  }
  // The latency histogram saw the late starts: tick k+1 woke at least a period after d_{k+1}.
  CHECK(s.wakeup_ns.max() >= period);
}

TEST_CASE("run_periodic: the stop flag ends the loop within one tick", "[rt][periodic_loop]") {
  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  struct sigaction old_usr1 {}, old_alrm {};
  REQUIRE(sigaction(SIGUSR1, &action, &old_usr1) == 0);
  REQUIRE(sigaction(SIGALRM, &action, &old_alrm) == 0);

  SECTION("set before the run: no tick") {
    stop_flag = 1;
    magctl::rt::LoopConfig c;
    const auto s = rt::run_periodic(c, [](long) noexcept { return true; }, &stop_flag);
    CHECK(s.ticks == 0);
    CHECK(s.stopped);
  }
  SECTION("a signal raised in a tick: that tick is the last") {
    stop_flag = 0;
    magctl::rt::LoopConfig c;  // unbounded
    c.rate_hz = 1000;
    long last = -1, raised_at = -1, calls = 0;
    const auto s = rt::run_periodic(c, [&](long k) noexcept {
      last = k;
      ++calls;
      if (k >= 10 && raised_at < 0) {
        raised_at = k;
        std::raise(SIGUSR1);
      }
      return true;
    }, &stop_flag);
    CHECK(s.stopped);
    CHECK(last == raised_at);
    CHECK(s.ticks == calls);
    // Deadlines up to raised_at were run or skipped; an overrun of the last tick may add
    // skipped deadlines after it, but no tick ran there.
    CHECK(s.ticks + s.skipped >= raised_at + 1);
  }
  SECTION("a signal during the sleep: the loop does not wait for the next deadline") {
    // 10 Hz: tick 0 at ≈ 100 ms, the timer fires at 150 ms while the loop sleeps toward 200 ms.
    // Ending only at the next deadline would run tick 1.
    stop_flag = 0;
    magctl::rt::LoopConfig c;
    c.rate_hz = 10;
    itimerval timer{};
    timer.it_value.tv_usec = 150'000;
    REQUIRE(setitimer(ITIMER_REAL, &timer, nullptr) == 0);
    const auto s = rt::run_periodic(c, [](long) noexcept { return true; }, &stop_flag);
    CHECK(s.stopped);
    CHECK(s.ticks == 1);
  }
  sigaction(SIGUSR1, &old_usr1, nullptr);
  sigaction(SIGALRM, &old_alrm, nullptr);
}

TEST_CASE("run_periodic: requests that cannot be honoured are warnings, not failures", "[rt][periodic_loop]") {
  int policy_before = 0;
  sched_param param_before{};
  REQUIRE(pthread_getschedparam(pthread_self(), &policy_before, &param_before) == 0);
  auto tick = [](long) noexcept { return true; };
  magctl::rt::LoopConfig c;
  c.ticks = 20;

  SECTION("priority 100 is beyond SCHED_FIFO's range (1..99), even for root") {
    c.fifo_priority = 100;
    const auto s = rt::run_periodic(c, tick);
    CHECK_FALSE(s.error);
    CHECK(s.ticks + s.skipped == 20);
    CHECK_FALSE(s.fifo);
    CHECK(any_warning_contains(s, "fifo_priority 100"));
  }
  SECTION("a CPU that does not exist") {
    for (int cpu : {CPU_SETSIZE - 1, CPU_SETSIZE + 7}) {
      c.cpu = cpu;
      const auto s = rt::run_periodic(c, tick);
      CHECK(s.ticks + s.skipped == 20);
      CHECK_FALSE(s.pinned);
      CHECK(any_warning_contains(s, "cpu " + std::to_string(cpu)));
    }
  }
  SECTION("a permitted-or-not request: honoured, or a warning naming it — never neither nor both") {
    c.fifo_priority = 10;
    c.lock_memory = true;
    c.cpu = 0;
    const auto s = rt::run_periodic(c, tick);
    CHECK(s.ticks + s.skipped == 20);
    CHECK(s.fifo != any_warning_contains(s, "fifo_priority 10"));
    CHECK(s.memory_locked != any_warning_contains(s, "lock_memory"));
    CHECK(s.pinned != any_warning_contains(s, "cpu 0"));
  }
  // Whatever took effect was undone.
  int policy_after = 0;
  sched_param param_after{};
  REQUIRE(pthread_getschedparam(pthread_self(), &policy_after, &param_after) == 0);
  CHECK(policy_after == policy_before);
  CHECK(param_after.sched_priority == param_before.sched_priority);
}

TEST_CASE("run_periodic: no heap allocation once the loop runs", "[rt][periodic_loop]") {
#if MAGCTL_TEST_COUNT_MALLOC
  for (auto policy : {magctl::rt::OverrunPolicy::skip, magctl::rt::OverrunPolicy::catch_up}) {
    for (bool sleep : {true, false}) {
      magctl::rt::LoopConfig c;
      c.ticks = 400;
      c.overrun = policy;
      c.sleep = sleep;
      c.fifo_priority = 20;  // fewer stalls that skip the ticks counting starts and stops in
      long allocations = -1;
      bool counting = false;
      // Counted from inside the first tick after tick 0 to inside the first tick from 300 on
      // (under skip, a stall may skip any given index): every sleep, clock read, histogram
      // record and overrun decision in between, including the overrun of tick 200.
      const auto s = rt::run_periodic(c, [&](long k) noexcept {
        if (k >= 1 && !counting && allocations < 0) {
          magctl::test::start_counting_allocations();
          counting = true;
        }
        if (k == 200) busy_wait_ns(2 * 250'000);
        if (k >= 300 && counting) {
          allocations = magctl::test::stop_counting_allocations();
          counting = false;
        }
        return true;
      });
      if (counting) magctl::test::stop_counting_allocations();
      INFO("sleep " << sleep << ", catch_up " << (policy == magctl::rt::OverrunPolicy::catch_up));
      CHECK(allocations == 0);
      if (sleep) CHECK(s.overruns >= 1);
    }
  }
#else
  SUCCEED("allocation counting is off under AddressSanitizer");
#endif
}

namespace docs_example {
// docs/realtime.md "Use it", with stand-ins for the rig and 400 deadlines instead of 80 000.
volatile std::sig_atomic_t stop = 0;
struct {
  double step(double r, double y) noexcept { return 0.5 * (r - y); }
} controller;
double sensor = 0.0;
double reference(long k) noexcept { return k % 2 ? 1.0 : -1.0; }
double read_sensor() noexcept { return sensor; }
void write_actuator(double u) noexcept { sensor += 0.1 * u; }
}  // namespace docs_example

TEST_CASE("run_periodic: the docs example", "[rt][periodic_loop]") {
  using namespace docs_example;
  rt::LoopConfig config;
  config.rate_hz = 4000;
  config.ticks = 400;
  config.fifo_priority = 80;
  config.lock_memory = true;
  config.cpu = 1;
  config.overrun = rt::OverrunPolicy::skip;

  const rt::LoopStats stats = rt::run_periodic(config, [&](long k) noexcept {
    const double u = controller.step(reference(k), read_sensor());
    write_actuator(u);
    return true;
  }, &stop);

  CHECK_FALSE(stats.error);
  CHECK(stats.ticks + stats.skipped == 400);
  CHECK(stats.wakeup_ns.count() == stats.ticks);
  CHECK(std::isfinite(sensor));
}
