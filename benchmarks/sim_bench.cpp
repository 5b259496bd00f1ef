// Samples per second of the simulated plants, alone and in a closed loop with the thesis
// controller (examples/firmware/thesis_controller.hpp: observer + sliding mode, ±4 V), each
// plant beside the others in the same run:
//   ja_plant<S>/N       the Jiles–Atherton Terfenol-D preset (sim/presets/terfenol.hpp) with N
//                       substeps, driven open loop by a 3 V, 50 Hz sine
//   ja_loop<S>/N        the same plant + the thesis controller tracking 20 µm at 50 Hz
//   linear_loop<S>      the thesis's linear model (DiscretePlant of delay_free_state_space) + controller
//   pi_loop<S>          a 10-operator Prandtl–Ishlinskii plant with a 1 kHz second-order stage + controller
//   controller<S>       the controller alone on a recorded (r, y) table (the loop's floor)
// Time per iteration = ns per sample; items_per_second = samples/s. Target: ja_loop ≥ 2·10⁶
// samples/s (≤ 500 ns) on one core with the preset's 4 substeps.
//
// Build (see docs/benchmarks.md):
//   cmake -S . -B build-bench-sim -DCMAKE_BUILD_TYPE=Release
//     -DCMAKE_CXX_FLAGS_RELEASE="-O3 -DNDEBUG -march=x86-64-v3" -DMAGCTL_BUILD_TESTS=OFF
//   cmake --build build-bench-sim --target bench_sim -j2
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

#include "../examples/firmware/thesis_controller.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "magctl/sim/presets/terfenol.hpp"

namespace {

constexpr int period = 80;  // 50 Hz at 4 kHz
constexpr double sample_time = 1.0 / 4000.0;

template <class S>
std::array<S, period> sine_table(double amplitude) {
  std::array<S, period> t{};
  for (int k = 0; k < period; ++k) t[static_cast<std::size_t>(k)] = S(amplitude * std::sin(2 * std::numbers::pi * k / period));
  return t;
}

/// Keeps a value alive without claiming to change it: the input-only DoNotOptimize. The
/// read-write overload (GCC: an asm with "+m,r") corrupted the float loop's y when y is fed
/// back to the controller (GCC 12 at -O1 and -O3: the plant output 0 or 109 µm and a 38 ns
/// "sample"; -O2, clang and "+m" alone were right).
template <class S>
inline void keep(const S& v) {
  benchmark::DoNotOptimize(v);
}

template <class T>
T made_or_exit(magctl::Result<T> r, const char* what) {
  if (!r.ok()) {
    std::fprintf(stderr, "bench_sim: %s: %s\n", what, r.error().what().data());
    std::exit(1);
  }
  return std::move(r).value();
}

template <class S>
magctl::sim::JilesAthertonActuator<S> ja_plant(int substeps) {
  auto p = magctl::sim::terfenol_actuator(S(sample_time));
  p.substeps = substeps;
  return made_or_exit(magctl::sim::JilesAthertonActuator<S>::make(p), "JilesAthertonActuator");
}

template <class S>
magctl::sim::PiActuator<S, 16> pi_plant() {
  magctl::sim::PiActuatorParams<S, 16> p{};
  p.hysteresis.operators = 10;
  for (int j = 0; j < 10; ++j) {
    p.hysteresis.thresholds[static_cast<std::size_t>(j)] = S(0.4 * j);
    p.hysteresis.weights[static_cast<std::size_t>(j)] = S(j == 0 ? 6.0 : 2.0 / j);
  }
  p.sample_time = S(sample_time);
  p.natural_frequency_hz = S(1000);
  p.damping = S(0.7);
  return made_or_exit(magctl::sim::PiActuator<S, 16>::make(p), "PiActuator");
}

template <class S>
auto controller() {
  return made_or_exit(firmware::make_thesis_controller<S>(), "thesis controller");
}

template <class Plant, class S>
void run_loop(benchmark::State& state, Plant& plant) {
  auto ctrl = controller<S>();
  const auto r = sine_table<S>(20.0);
  S y = plant.output();
  std::size_t i = 0;
  for (auto _ : state) {
    const S u = ctrl.step(r[i], y);
    y = plant.step(u);
    keep(y);
    i = i + 1 == period ? 0 : i + 1;
  }
  state.SetItemsProcessed(state.iterations());
}

template <class S>
void ja_plant_bench(benchmark::State& state) {
  auto plant = ja_plant<S>(static_cast<int>(state.range(0)));
  const auto u = sine_table<S>(3.0);
  std::size_t i = 0;
  for (auto _ : state) {
    S y = plant.step(u[i]);
    keep(y);
    i = i + 1 == period ? 0 : i + 1;
  }
  state.SetItemsProcessed(state.iterations());
}

template <class S>
void ja_loop_bench(benchmark::State& state) {
  auto plant = ja_plant<S>(static_cast<int>(state.range(0)));
  run_loop<decltype(plant), S>(state, plant);
}

template <class S>
void linear_loop_bench(benchmark::State& state) {
  auto plant = made_or_exit(
      magctl::DiscretePlant<S, 2>::make(magctl::presets::mou2002::delay_free_state_space<S>()), "DiscretePlant");
  run_loop<decltype(plant), S>(state, plant);
}

template <class S>
void pi_loop_bench(benchmark::State& state) {
  auto plant = pi_plant<S>();
  run_loop<decltype(plant), S>(state, plant);
}

template <class S>
void controller_bench(benchmark::State& state) {
  auto ctrl = controller<S>();
  const auto r = sine_table<S>(20.0);
  const auto y = sine_table<S>(19.0);
  std::size_t i = 0;
  for (auto _ : state) {
    S u = ctrl.step(r[i], y[(i + 3) % period]);
    keep(u);
    i = i + 1 == period ? 0 : i + 1;
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK_TEMPLATE(ja_plant_bench, double)->Name("ja_plant<double>")->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Arg(16);
BENCHMARK_TEMPLATE(ja_plant_bench, float)->Name("ja_plant<float>")->Arg(4);
BENCHMARK_TEMPLATE(ja_loop_bench, double)->Name("ja_loop<double>")->Arg(1)->Arg(2)->Arg(4)->Arg(8);
BENCHMARK_TEMPLATE(ja_loop_bench, float)->Name("ja_loop<float>")->Arg(4);
BENCHMARK_TEMPLATE(linear_loop_bench, double)->Name("linear_loop<double>");
BENCHMARK_TEMPLATE(linear_loop_bench, float)->Name("linear_loop<float>");
BENCHMARK_TEMPLATE(pi_loop_bench, double)->Name("pi_loop<double>");
BENCHMARK_TEMPLATE(pi_loop_bench, float)->Name("pi_loop<float>");
BENCHMARK_TEMPLATE(controller_bench, double)->Name("controller<double>");
BENCHMARK_TEMPLATE(controller_bench, float)->Name("controller<float>");

BENCHMARK_MAIN();
