// magctl-rt-latency: runs rt::run_periodic with a dummy compute load and prints the wake-up
// latency and compute-time distributions, as text or as JSON (docs/realtime.md;
// benchmarks/realtime-latency.sh compares it with cyclictest).
//
//   magctl-rt-latency [--rate HZ] [--duration S | --ticks N] [--priority P] [--lock] [--cpu N]
//                     [--load-us US] [--overrun skip|catch_up] [--json]
//
// SIGINT / SIGTERM end the run early; the statistics of the ticks run are still printed.
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <system_error>

#include "periodic_loop.hpp"

namespace {

volatile std::sig_atomic_t stop_requested = 0;
extern "C" void on_stop(int) { stop_requested = 1; }

struct Options {
  magctl::rt::LoopConfig loop;
  double duration_s = 10.0;
  bool duration_given = false;
  bool ticks_given = false;
  double load_us = 0.0;
  bool json = false;
};

constexpr const char* usage =
    "usage: magctl-rt-latency [--rate HZ] [--duration S | --ticks N] [--priority P] [--lock]\n"
    "                         [--cpu N] [--load-us US] [--overrun skip|catch_up] [--json]\n"
    "  --rate HZ        loop rate (default 4000)\n"
    "  --duration S     run time in seconds (default 10; at most 1e12 deadlines)\n"
    "  --ticks N        N deadlines instead of --duration\n"
    "  --priority P     SCHED_FIFO priority 1..99 (default 0: the normal scheduler)\n"
    "  --lock           mlockall(MCL_CURRENT | MCL_FUTURE)\n"
    "  --cpu N          pin the loop to CPU N\n"
    "  --load-us US     busy work per tick, in microseconds (default 0)\n"
    "  --overrun P      skip (default) or catch_up\n"
    "  --json           print the statistics as one JSON object\n";

// The longest run --duration may ask for: 1e12 deadlines (about 8 years at 4 kHz).
constexpr double max_ticks = 1e12;

template <class T>
bool parse_number(std::string_view text, T& out) {
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, out);
  return ec == std::errc{} && ptr == end;
}

// Returns an exit status > 0 on a bad command line (after printing why), 0 to run, -1 for --help.
int parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    auto value = [&](std::string_view& v) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "magctl-rt-latency: %s needs a value\n%s", argv[i], usage);
        return false;
      }
      v = argv[++i];
      return true;
    };
    auto bad = [&](std::string_view v, const char* what) {
      std::fprintf(stderr, "magctl-rt-latency: %.*s: '%.*s' is not %s\n", static_cast<int>(arg.size()), arg.data(),
                   static_cast<int>(v.size()), v.data(), what);
      return 2;
    };
    std::string_view v;
    if (arg == "--help" || arg == "-h") {
      std::fputs(usage, stdout);
      return -1;
    } else if (arg == "--lock") {
      o.loop.lock_memory = true;
    } else if (arg == "--json") {
      o.json = true;
    } else if (arg == "--rate") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.loop.rate_hz)) return bad(v, "a number");
    } else if (arg == "--duration") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.duration_s) || !std::isfinite(o.duration_s) || o.duration_s <= 0)
        return bad(v, "a positive number of seconds");
      o.duration_given = true;
    } else if (arg == "--ticks") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.loop.ticks) || o.loop.ticks <= 0) return bad(v, "a positive integer");
      o.ticks_given = true;
    } else if (arg == "--priority") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.loop.fifo_priority)) return bad(v, "an integer");
    } else if (arg == "--cpu") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.loop.cpu)) return bad(v, "an integer");
    } else if (arg == "--load-us") {
      if (!value(v)) return 2;
      if (!parse_number(v, o.load_us) || !std::isfinite(o.load_us) || o.load_us < 0)
        return bad(v, "a number of microseconds >= 0");
    } else if (arg == "--overrun") {
      if (!value(v)) return 2;
      if (v == "skip") o.loop.overrun = magctl::rt::OverrunPolicy::skip;
      else if (v == "catch_up") o.loop.overrun = magctl::rt::OverrunPolicy::catch_up;
      else return bad(v, "skip or catch_up");
    } else {
      std::fprintf(stderr, "magctl-rt-latency: unknown option '%s'\n%s", argv[i], usage);
      return 2;
    }
  }
  if (o.duration_given && o.ticks_given) {
    std::fprintf(stderr, "magctl-rt-latency: --duration and --ticks both given: use one\n%s", usage);
    return 2;
  }
  if (!o.ticks_given && std::isfinite(o.loop.rate_hz) && o.loop.rate_hz > 0) {
    // The deadlines are counted in a long: a duration that overflows it is refused, not wrapped.
    const double ticks = std::round(o.duration_s * o.loop.rate_hz);
    if (!(ticks <= max_ticks)) {
      std::fprintf(stderr, "magctl-rt-latency: --duration %.6g: more than %.0e deadlines at %.6g Hz\n%s", o.duration_s,
                   max_ticks, o.loop.rate_hz, usage);
      return 2;
    }
    o.loop.ticks = std::max(1L, static_cast<long>(ticks));
  }
  return 0;
}

void print_json_string(const std::string& s) {
  std::putchar('"');
  for (char c : s) {
    if (c == '"' || c == '\\') std::printf("\\%c", c);
    else if (static_cast<unsigned char>(c) < 0x20) std::printf("\\u%04x", c);
    else std::putchar(c);
  }
  std::putchar('"');
}

void print_json_histogram(const char* name, const magctl::rt::Histogram& h) {
  std::printf("  \"%s\": {\"count\": %ld, \"mean\": %.1f, \"min\": %lld, \"p50\": %lld, \"p99\": %lld, "
              "\"max\": %lld, \"bin_ns\": %lld, \"overflow\": %ld}",
              name, h.count(), h.mean(), static_cast<long long>(h.min()), static_cast<long long>(h.p50()),
              static_cast<long long>(h.p99()), static_cast<long long>(h.max()),
              static_cast<long long>(h.bin_ns()), h.overflow());
}

void print_json(const Options& o, const magctl::rt::LoopStats& s) {
  std::printf("{\n  \"rate_hz\": %.6g,\n  \"period_ns\": %lld,\n  \"deadlines\": %ld,\n  \"ticks\": %ld,\n"
              "  \"overruns\": %ld,\n  \"skipped\": %ld,\n  \"overrun_policy\": \"%s\",\n  \"load_us\": %.6g,\n"
              "  \"fifo_priority\": %d,\n  \"fifo\": %s,\n  \"memory_locked\": %s,\n  \"pinned\": %s,\n"
              "  \"stopped\": %s,\n",
              o.loop.rate_hz, static_cast<long long>(s.period_ns), o.loop.ticks, s.ticks, s.overruns, s.skipped,
              o.loop.overrun == magctl::rt::OverrunPolicy::skip ? "skip" : "catch_up", o.load_us,
              o.loop.fifo_priority, s.fifo ? "true" : "false", s.memory_locked ? "true" : "false",
              s.pinned ? "true" : "false", s.stopped ? "true" : "false");
  print_json_histogram("wakeup_ns", s.wakeup_ns);
  std::printf(",\n");
  print_json_histogram("compute_ns", s.compute_ns);
  std::printf(",\n  \"warnings\": [");
  for (std::size_t i = 0; i < s.warnings.size(); ++i) {
    if (i) std::printf(", ");
    print_json_string(s.warnings[i]);
  }
  std::printf("]\n}\n");
}

void print_text(const Options& o, const magctl::rt::LoopStats& s) {
  std::printf("magctl-rt-latency: %ld ticks of %ld deadlines at %.6g Hz (period %lld ns), %s, %s, %s, load %.6g us\n",
              s.ticks, o.loop.ticks, o.loop.rate_hz, static_cast<long long>(s.period_ns),
              s.fifo ? ("SCHED_FIFO " + std::to_string(o.loop.fifo_priority)).c_str() : "normal scheduler",
              s.memory_locked ? "memory locked" : "memory not locked",
              s.pinned ? ("cpu " + std::to_string(o.loop.cpu)).c_str() : "not pinned", o.load_us);
  auto row = [](const char* name, const magctl::rt::Histogram& h) {
    std::printf("  %-16s mean %9.2f  p50 %8.1f  p99 %8.1f  max %9.2f  (us; %ld samples, %ld beyond %lld us)\n", name,
                h.mean() / 1e3, static_cast<double>(h.p50()) / 1e3, static_cast<double>(h.p99()) / 1e3,
                static_cast<double>(h.max()) / 1e3, h.count(), h.overflow(),
                static_cast<long long>(h.bin_ns() * static_cast<std::int64_t>(h.bins()) / 1000));
  };
  row("wake-up latency", s.wakeup_ns);
  row("compute time", s.compute_ns);
  std::printf("  overruns %ld, skipped %ld (policy %s)%s\n", s.overruns, s.skipped,
              o.loop.overrun == magctl::rt::OverrunPolicy::skip ? "skip" : "catch_up",
              s.stopped ? ", stopped early" : "");
  for (const auto& w : s.warnings) std::printf("  warning: %s\n", w.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int rc = parse(argc, argv, o); rc != 0) return rc < 0 ? 0 : rc;

  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  const auto load_ns = static_cast<std::int64_t>(std::llround(o.load_us * 1e3));
  const auto stats = magctl::rt::run_periodic(
      o.loop,
      [load_ns](long) noexcept {
        if (load_ns > 0) {
          const std::int64_t until = magctl::rt::detail::monotonic_ns() + load_ns;
          while (magctl::rt::detail::monotonic_ns() < until) {
          }
        }
        return true;
      },
      &stop_requested);
  if (stats.error) {
    std::fprintf(stderr, "magctl-rt-latency: %.*s\n", static_cast<int>(stats.error->what().size()),
                 stats.error->what().data());
    return 2;
  }
  if (o.json) print_json(o, stats);
  else print_text(o, stats);
  return 0;
}
