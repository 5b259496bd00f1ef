// The commissioned controller's step (control/learning_controller.hpp) beside its equation
// written bare: the same 2H + 2 = 34 memory taps and 32 learning taps, the same rings, without
// the measurement-range test, the clamps, the anti-windup, the held-out-sample counter, the
// guard's energy sums and the flags; and the controller with the gain adaptation
// (control/adaptive_learning.hpp). All run in a loop with a first-order plant, float and double. `bench_learning --benchmark_filter=.` ; callgrind counts in docs/benchmarks.md.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>

#include "magctl/control/adaptive_learning.hpp"
#include "magctl/control/learning_controller.hpp"

namespace {

constexpr std::size_t max_period = 512, taps_l = 32, q_half = 16;

template <class S>
using Ctl = magctl::LearningController<S, max_period, taps_l, q_half>;

template <class S>
typename Ctl<S>::Params params(bool memory) {
  typename Ctl<S>::Params p;
  p.sample_time = S(2.5e-4);
  p.u_min = S(-4);
  p.u_max = S(4);
  p.y_min = S(-200);
  p.y_max = S(200);
  p.kp = S(0.02);
  p.memory = memory;
  p.period = S(80);
  p.lead = 15;
  p.filter_taps = static_cast<int>(taps_l);
  for (std::size_t i = 0; i < taps_l; ++i) p.filter[i] = S(0.4) * std::pow(S(0.8), S(i)) * S(0.05);
  p.q[0] = S(0.5);
  p.q[1] = S(0.25);
  return p;
}

/// The equation bare: u = u0 + kp e + Σ h_j s(k − N0 − H − 1 + j); s(k − m) += Σ l_i e(k − i).
template <class S>
struct Bare {
  static constexpr std::uint64_t cap = 1024, mask = cap - 1, ecap = 32, emask = ecap - 1;
  std::array<S, 2 * q_half + 2> h{};
  std::array<S, taps_l> lrev{};
  std::array<S, 2 * cap> ring{};
  std::array<S, 2 * ecap> err{};
  std::uint64_t k = 0, read_offset = 80 + q_half + 1, lead = 15;
  S u0 = 0, kp = S(0.02);

  explicit Bare(const typename Ctl<S>::Params& p) {
    h[q_half] = p.q[1];
    h[q_half + 1] = p.q[0];
    h[q_half + 2] = p.q[1];
    for (std::size_t i = 0; i < taps_l; ++i) lrev[i] = p.filter[taps_l - 1 - i];
  }
  S step(S r, S y) noexcept {
    const S e = r - y;
    const S* base = ring.data() + ((k - read_offset) & mask);
    S u_rc = 0;
    for (std::size_t j = 0; j < h.size(); ++j) u_rc += h[j] * base[j];
    ring[k & mask] = u_rc;
    ring[(k & mask) + cap] = u_rc;
    err[k & emask] = e;
    err[(k & emask) + ecap] = e;
    const S* eb = err.data() + ((k - (taps_l - 1)) & emask);
    S le = 0;
    for (std::size_t i = 0; i < taps_l; ++i) le += lrev[i] * eb[i];
    const std::uint64_t slot = (k - lead) & mask;
    const S v = ring[slot] + le;
    ring[slot] = v;
    ring[slot + cap] = v;
    ++k;
    return u0 + kp * e + u_rc;
  }
};

template <class S, class C>
void loop(benchmark::State& state, C& c) {
  S y = 0;
  std::size_t k = 0;
  std::array<S, 80> table{};  // one period of a 20 um sine: no sin() in the timed loop
  for (std::size_t i = 0; i < table.size(); ++i) table[i] = S(20) * std::sin(S(2 * std::numbers::pi) * S(i) / S(80));
  for (auto _ : state) {
    const S r = table[k];
    k = k + 1 == table.size() ? 0 : k + 1;
    const S u = c.step(r, y);
    y = S(0.9) * y + S(1.0) * u;  // y(k+1): a first-order actuator, 10 um/V at DC
    benchmark::DoNotOptimize(u);
  }
  state.SetItemsProcessed(state.iterations());
}

template <class S>
void BM_LearningController(benchmark::State& state) {
  auto c = Ctl<S>::make_unique(params<S>(true)).value();
  loop<S>(state, *c);
}

template <class S>
void BM_LearningFeedbackOnly(benchmark::State& state) {
  auto c = Ctl<S>::make_unique(params<S>(false)).value();
  loop<S>(state, *c);
}

template <class S>
void BM_BareLearning(benchmark::State& state) {
  auto c = std::make_unique<Bare<S>>(params<S>(true));
  loop<S>(state, *c);
}

/// The same controller with the gain adaptation: the loop's first-order actuator as the design
/// model, with nb = 3 (the commissioned ARX's B), a re-scaling check every 200 samples inside the
/// timed loop (the actuator equals the model: the scale stays near 1, the check runs).
template <class S>
void BM_AdaptiveLearning(benchmark::State& state) {
  typename magctl::AdaptiveLearningController<S, max_period, taps_l, q_half>::Adaptation a;
  a.na = 1;
  a.a[1] = S(-0.9);
  a.nb = 3;
  a.b = {S(1.0), S(0), S(0)};
  a.nk = 1;
  a.forgetting = S(0.9995);
  a.update_every = 200;
  a.warmup = 400;
  a.max_step = S(0.05);
  a.min_power = S(1e-3);
  a.reference_gain = 1;
  auto c = magctl::AdaptiveLearningController<S, max_period, taps_l, q_half>::make_unique(params<S>(true), a).value();
  loop<S>(state, *c);
  benchmark::DoNotOptimize(c->state().rescalings);
}

/// The re-scaling alone (`set_gain_scale`: kp, ki and the 32 learning taps), the adaptation's
/// re-design step, alternating between two scales so that every call does the work.
template <class S>
void BM_SetGainScale(benchmark::State& state) {
  auto c = Ctl<S>::make_unique(params<S>(true)).value();
  bool flip = false;
  for (auto _ : state) {
    flip = !flip;
    benchmark::DoNotOptimize(c->set_gain_scale(flip ? S(0.9) : S(1.1)));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_TEMPLATE(BM_BareLearning, double);
BENCHMARK_TEMPLATE(BM_LearningController, double);
BENCHMARK_TEMPLATE(BM_LearningFeedbackOnly, double);
BENCHMARK_TEMPLATE(BM_AdaptiveLearning, double);
BENCHMARK_TEMPLATE(BM_SetGainScale, double);
BENCHMARK_TEMPLATE(BM_BareLearning, float);
BENCHMARK_TEMPLATE(BM_LearningController, float);
BENCHMARK_TEMPLATE(BM_LearningFeedbackOnly, float);
BENCHMARK_TEMPLATE(BM_AdaptiveLearning, float);
BENCHMARK_TEMPLATE(BM_SetGainScale, float);

}  // namespace

BENCHMARK_MAIN();
