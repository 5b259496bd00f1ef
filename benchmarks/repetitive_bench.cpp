// Per-sample cost of the plug-in repetitive memory (control/repetitive.hpp): `Repetitive<Pid>`
// beside the same `Pid` alone, measured in the same run, float and double, with Q of 3 taps
// (QHalf = 1) and 5 taps (QHalf = 2), an integer period (80: 50 Hz at 4 kHz) and a fractional
// one (4000/47). Target: the memory adds ≤ 5 ns and ≤ 30 instructions per step. The
// `bare` row is the memory's equation without its guards (bare_repetitive.hpp), the floor.
//
// Both objects live for the whole run and their address escapes (the state goes through
// memory each sample, as in a control task); each step reads a varying (r, y) sample from a
// 960-sample table (12 periods of a 20 µm 50 Hz reference and an output lagging it) and
// passes its output through DoNotOptimize.
//
// Rows: <case><scalar>/<variant>, time per iteration = ns per step. The `memory` rows also
// carry counters from an interleaved measurement (blocks of 2048 steps of the Pid alone and
// of the Repetitive, alternated 25 times, the fastest block of each), so that load on the
// machine hits both alike:
//   pid_ns, repetitive_ns   ns per step in that measurement
//   added_ns                repetitive_ns − pid_ns
//
// Build (see docs/benchmarks.md):
//   cmake -S . -B build-bench-ctl -DCMAKE_BUILD_TYPE=Release
//     -DCMAKE_CXX_FLAGS_RELEASE="-O3 -DNDEBUG -march=x86-64-v3" -DMAGCTL_BUILD_TESTS=OFF
//     -DMAGCTL_BUILD_BENCHMARKS=ON
//   cmake --build build-bench-ctl --target bench_repetitive -j2

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>
#include <type_traits>

#include "bare_repetitive.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/repetitive.hpp"
#include "magctl/model/presets/mou2002.hpp"

namespace {

using namespace magctl;

constexpr std::size_t table_size = 960;

template <class S>
struct Table {
  std::array<S, table_size> r{}, y{};
  Table() {
    for (std::size_t k = 0; k < table_size; ++k) {
      const double th = 2 * std::numbers::pi * static_cast<double>(k) / 80.0;
      r[k] = S(20 * std::sin(th));
      y[k] = S(19.8 * std::sin(th - 0.05) + 0.01 * std::cos(7 * th));
    }
  }
};

template <class S>
const Table<S>& table() {
  static const Table<S> t;
  return t;
}

template <class S>
PidParams<S> pid_params() {
  return {.kp = S(0.01), .ki = S(20), .sample_time = S(1) / S(4000), .limits = presets::mou2002::command_limits<S>()};
}

inline void escape(void* p) { asm volatile("" : : "r"(p) : "memory"); }

template <class S>
struct PidAlone {
  Pid<S> c = Pid<S>::make(pid_params<S>()).value();
  S step(S r, S y) noexcept { return c.step(r, y); }
};

template <class S, std::size_t QHalf, int PeriodTimes47>
struct WithMemory {
  static RepetitiveParams<S, QHalf> params() {
    RepetitiveParams<S, QHalf> p{};
    p.period = PeriodTimes47 == 0 ? S(80) : S(4000) / S(47);
    p.gain = S(0.05);
    p.lead = 2;
    p.limit = S(2);
    if constexpr (QHalf == 2) p.q = {S(0.375), S(0.25), S(0.0625)};  // binomial [1 4 6 4 1]/16
    return p;
  }
  Repetitive<Pid<S>, S, 128, QHalf> c =
      Repetitive<Pid<S>, S, 128, QHalf>::make(Pid<S>::make(pid_params<S>()).value(), params()).value();
  S step(S r, S y) noexcept { return c.step(r, y); }
};

/// The same memory equation written bare (bare_repetitive.hpp): no guards.
template <class S>
struct BareMemory {
  bench::BareRepetitive<Pid<S>, S> c{Pid<S>::make(pid_params<S>()).value()};
  S step(S r, S y) noexcept { return c.step(r, y); }
};

template <class V, class S>
inline void one_step(V& v, const Table<S>& t, std::size_t& i) {
  S u = v.step(t.r[i], t.y[i]);
  benchmark::DoNotOptimize(u);
  i = i + 1 == table_size ? 0 : i + 1;
}

template <class V, class S>
void time_variant(benchmark::State& state) {
  V v;
  escape(&v);
  const Table<S>& t = table<S>();
  std::size_t i = 0;
  for (auto _ : state) one_step<V, S>(v, t, i);
  escape(&v);
  state.SetItemsProcessed(state.iterations());
}

template <class V, class S>
double block_ns(V& v, const Table<S>& t, std::size_t& i, int n) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) one_step<V, S>(v, t, i);
  const auto t1 = std::chrono::steady_clock::now();
  return std::chrono::duration<double, std::nano>(t1 - t0).count() / n;
}

/// The Repetitive timed by the framework, plus the interleaved comparison as counters.
template <class V, class S>
void time_memory(benchmark::State& state) {
  time_variant<V, S>(state);
  PidAlone<S> a;
  V b;
  escape(&a);
  escape(&b);
  const Table<S>& t = table<S>();
  std::size_t ia = 0, ib = 0;
  double best_a = 1e30, best_b = 1e30;
  for (int rep = 0; rep < 25; ++rep) {
    best_a = std::min(best_a, block_ns<PidAlone<S>, S>(a, t, ia, 2048));
    best_b = std::min(best_b, block_ns<V, S>(b, t, ib, 2048));
  }
  escape(&a);
  escape(&b);
  state.counters["pid_ns"] = best_a;
  state.counters["repetitive_ns"] = best_b;
  state.counters["added_ns"] = best_b - best_a;
}

template <class S>
const char* scalar_name() {
  return std::is_same_v<S, float> ? "<float>" : "<double>";
}

template <class S>
void register_scalar() {
  const std::string s = scalar_name<S>();
  benchmark::RegisterBenchmark(("Pid" + s + "/alone").c_str(), time_variant<PidAlone<S>, S>);
  benchmark::RegisterBenchmark(("RepetitivePid" + s + "/memory_q3_n80").c_str(), time_memory<WithMemory<S, 1, 0>, S>);
  benchmark::RegisterBenchmark(("RepetitivePid" + s + "/memory_q3_n85.1").c_str(), time_memory<WithMemory<S, 1, 1>, S>);
  benchmark::RegisterBenchmark(("RepetitivePid" + s + "/memory_q5_n80").c_str(), time_memory<WithMemory<S, 2, 0>, S>);
  benchmark::RegisterBenchmark(("BareMemoryPid" + s + "/bare_q3_n80").c_str(), time_memory<BareMemory<S>, S>);
}

}  // namespace

int main(int argc, char** argv) {
  register_scalar<double>();
  register_scalar<float>();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
