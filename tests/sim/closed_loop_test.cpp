// sim/closed_loop.hpp: the runners against a loop written out here, tick by tick, in the order
// the header's table states; delay, preview, saturation, quantisation, noise, divergence,
// refused options, and no heap per sample.
//
// The heap check counts every global operator new (support/counting_new.hpp) around the runs.
// The runners use inline storage only (the plant is a fixed-size DiscretePlant, the sinks write
// into spans allocated beforehand), so the count must be 0; a positive control proves the
// counter fires.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>
#include <numbers>
#include <vector>

#include "magctl/control/pid.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/sim/closed_loop.hpp"
#include "magctl/sim/metrics.hpp"
#include "support/check.hpp"
#include "support/counting_new.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;

namespace {

using Armed = magctl::test::CountingNew;
void* volatile escaped = nullptr;  // the positive control's pointer: no optimiser may elide it

constexpr double dt = 1.0 / 4000;

/// The thesis's plant, delay-free realisation (D = 7.56): in the runner its step result is the
/// next tick's output, i.e. one sample of delay in the loop.
template <class S>
DiscretePlant<S, 2> thesis_plant() {
  return made(DiscretePlant<S, 2>::make(presets::mou2002::delay_free_state_space<S>()));
}

template <class S>
Pid<S> small_pid() {
  PidParams<S> p;
  p.kp = S(0.05);  // below the 1-sample-delay stability limit ≈ 0.17 (docs/thesis.md)
  p.ki = S(20);
  p.sample_time = S(dt);
  return made(Pid<S>::make(p));
}

/// A controller whose output is its reference, r(k + preview) (y ignored), optionally NaN at one tick.
template <class S>
struct EchoController {
  using scalar_type = S;
  std::int64_t nan_at = -1;
  std::int64_t k = 0;
  S step(S r, S) noexcept { return k++ == nan_at ? std::numeric_limits<S>::quiet_NaN() : r; }
  Fault faults() const noexcept { return Fault::none; }
  void reset() noexcept { k = 0; }
};

/// y(k+1) = a y(k) + u(k), y(0) = 1: unstable for a > 1.
template <class S>
struct GrowingPlant {
  using scalar_type = S;
  S a = S(1.5);
  S y = S(1);
  S step(S u) noexcept { return y = a * y + u; }
  S output() const noexcept { return y; }
  void reset() noexcept { y = S(1); }
};

/// Outputs k at tick k until `bad_at`, then `bad` (NaN or inf).
template <class S>
struct BrokenPlant {
  using scalar_type = S;
  std::int64_t bad_at = 10;
  S bad = std::numeric_limits<S>::quiet_NaN();
  std::int64_t k = 0;
  S step(S) noexcept {
    ++k;
    return k == bad_at ? bad : S(k);
  }
  S output() const noexcept { return S(0); }
  void reset() noexcept { k = 0; }
};

static_assert(Plant<GrowingPlant<double>> && Plant<BrokenPlant<float>> && Controller<EchoController<float>>);

template <class S>
struct Record {
  std::vector<S> t, r, m, y, u;
  std::vector<Fault> f;
  explicit Record(std::int64_t n)
      : t(std::size_t(n)), r(std::size_t(n)), m(std::size_t(n)), y(std::size_t(n)), u(std::size_t(n)), f(std::size_t(n)) {}
  Recorder<S> recorder() { return Recorder<S>{t, r, m, y, u, f}; }
};

}  // namespace

TEMPLATE_TEST_CASE("run_closed_loop: identical samples to the loop written out by hand", "[sim][closed_loop]", float,
                   double) {
  using S = TestType;
  constexpr std::int64_t n = 4000;
  constexpr int delay = 2, preview = 1;
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.preview = preview;
  o.delay = delay;
  o.noise_std = S(0.05);
  o.seed = 11;
  o.adc = mou2002_adc<S>();
  o.dac = mou2002_dac<S>();
  o.u_limit = S(1.5);  // the 30 µm reference needs more at its start: some samples saturate
  auto plant = thesis_plant<S>();
  auto pid = small_pid<S>();
  auto ref = made(Sine<S>::make({S(30), S(50), S(dt)}));
  Record<S> rec(n);
  const auto summary = made(run_closed_loop(plant, pid, ref, o, rec.recorder()));
  CHECK(summary.samples_run == n);
  CHECK_FALSE(summary.diverged);

  // By hand: fresh objects, the reference precomputed by another Sine, the delay as an array.
  auto plant2 = thesis_plant<S>();
  auto pid2 = small_pid<S>();
  auto ref2 = made(Sine<S>::make({S(30), S(50), S(dt)}));
  std::vector<S> r(n + preview);
  for (auto& v : r) v = ref2.step();
  const auto noise = made(GaussianNoise<S>::make({S(0.05), 11, 0}));
  const auto adc = mou2002_adc<S>();
  const auto dac = mou2002_dac<S>();
  std::vector<S> c(n);
  S y = plant2.output();
  std::int64_t saturated = 0, mismatches = 0;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto i = std::size_t(k);
    const S m = adc(y + noise.at(std::uint64_t(k)));
    c[i] = pid2.step(r[i + preview], m);
    S u = 0;
    bool sat = false;
    if (k >= delay) {
      const S v = c[i - delay];
      sat = std::abs(v) > S(1.5);
      u = dac(sat ? (v > 0 ? S(1.5) : S(-1.5)) : v);
    }
    saturated += sat;
    const S y_next = plant2.step(u);
    const Fault f = pid2.faults() | (sat ? Fault::saturated : Fault::none);
    if (!(rec.t[i] == S(k) * S(dt) && rec.r[i] == r[i] && rec.m[i] == m && rec.y[i] == y && rec.u[i] == u &&
          rec.f[i] == f)) {
      if (mismatches++ < 5)
        FAIL_CHECK("k = " << k << ": runner (r, m, y, u) = (" << rec.r[i] << ", " << rec.m[i] << ", " << rec.y[i]
                          << ", " << rec.u[i] << "), by hand (" << r[i] << ", " << m << ", " << y << ", " << u << ")");
    }
    y = y_next;
  }
  CHECK(mismatches == 0);
  CHECK(saturated > 0);
  CHECK(summary.saturated == saturated);
  CHECK(summary.faulted == 0);
  // A stable loop: the tracking error after 0.5 s is well below the amplitude.
  double worst = 0;
  for (std::size_t i = 2000; i < std::size_t(n); ++i) worst = std::max(worst, std::abs(double(rec.r[i] - rec.y[i])));
  CHECK(worst < 30);
}

TEMPLATE_TEST_CASE("run_closed_loop: delay d shifts u by exactly d samples; preview p shows r(k + p)",
                   "[sim][closed_loop]", float, double) {
  using S = TestType;
  constexpr std::int64_t n = 500;
  auto plant = thesis_plant<S>();
  EchoController<S> echo;
  auto ref = made(Sine<S>::make({S(1), S(170), S(dt), S(0.4)}));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  Record<S> base(n);
  REQUIRE(run_closed_loop(plant, echo, ref, o, base.recorder()).ok());
  for (std::size_t i = 0; i < std::size_t(n); ++i) REQUIRE(base.u[i] == base.r[i]);  // echo, no delay

  for (int d : {1, 3, 16}) {
    o.delay = d;
    Record<S> shifted(n);
    REQUIRE(run_closed_loop(plant, echo, ref, o, shifted.recorder()).ok());
    for (std::size_t i = 0; i < std::size_t(n); ++i) {
      INFO("d = " << d << ", k = " << i);
      REQUIRE(shifted.u[i] == (i < std::size_t(d) ? S(0) : base.u[i - std::size_t(d)]));
      REQUIRE(shifted.r[i] == base.r[i]);  // the record's r is r(k) whatever the delay
    }
  }
  o.delay = 0;
  for (int p : {1, 5, 16}) {
    o.preview = p;
    Record<S> ahead(n);
    REQUIRE(run_closed_loop(plant, echo, ref, o, ahead.recorder()).ok());
    for (std::size_t i = 0; i + std::size_t(p) < std::size_t(n); ++i) {
      INFO("p = " << p << ", k = " << i);
      REQUIRE(ahead.r[i] == base.r[i]);
      REQUIRE(ahead.u[i] == base.r[i + std::size_t(p)]);
    }
  }
  // Delay and preview together cancel: u(k) = r(k + p − d).
  o.preview = 4;
  o.delay = 4;
  Record<S> both(n);
  REQUIRE(run_closed_loop(plant, echo, ref, o, both.recorder()).ok());
  for (std::size_t i = 4; i < std::size_t(n); ++i) REQUIRE(both.u[i] == base.r[i]);
  // A larger capacity admits a longer delay.
  o.preview = 0;
  o.delay = 40;
  CHECK_FALSE(run_closed_loop(plant, echo, ref, o, [](const LoopSample<S>&) noexcept {}).ok());
  Record<S> long_delay(n);
  REQUIRE(run_closed_loop<64>(plant, echo, ref, o, long_delay.recorder()).ok());
  for (std::size_t i = 40; i < std::size_t(n); ++i) REQUIRE(long_delay.u[i] == base.u[i - 40]);
}

TEMPLATE_TEST_CASE("run_closed_loop: saturation clamps, flags and counts; the ADC and DAC quantise", "[sim][closed_loop]",
                   float, double) {
  using S = TestType;
  constexpr std::int64_t n = 4000;
  const double amplitude = 3, limit = 2;
  auto plant = thesis_plant<S>();
  EchoController<S> echo;
  auto ref = made(Sine<S>::make({S(amplitude), S(50), S(dt), S(0.1)}));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.u_limit = S(limit);
  o.adc = mou2002_adc<S>();
  o.dac = mou2002_dac<S>();
  Record<S> rec(n);
  const auto summary = made(run_closed_loop(plant, echo, ref, o, rec.recorder()));
  std::int64_t expected_saturated = 0;
  const auto dac = mou2002_dac<S>();
  const auto adc = mou2002_adc<S>();
  for (std::size_t i = 0; i < std::size_t(n); ++i) {
    const bool sat = std::abs(rec.r[i]) > S(limit);
    expected_saturated += sat;
    CHECK(has(rec.f[i], Fault::saturated) == sat);
    const S clamped = sat ? (rec.r[i] > 0 ? S(limit) : S(-limit)) : rec.r[i];
    CHECK(rec.u[i] == dac(clamped));
    CHECK(rec.m[i] == adc(rec.y[i]));  // no noise: m = adc(y_true)
    // On the converters' grids.
    CHECK(double(rec.u[i] / dac.lsb()) == Approx(std::round(double(rec.u[i] / dac.lsb()))).margin(1e-3));
    CHECK(double(rec.m[i] / adc.lsb()) == Approx(std::round(double(rec.m[i] / adc.lsb()))).margin(1e-3));
  }
  CHECK(summary.saturated == expected_saturated);
  // 50 periods of 80 samples; |3 sin| > 2 on a fraction 1 − (2/π) asin(2/3) = 0.4646 of the time,
  // up to one sample at each of the 4 crossings a period (4/80).
  CHECK(double(expected_saturated) / double(n) == Approx(1 - 2 / std::numbers::pi * std::asin(2.0 / 3)).margin(0.05));
}

TEMPLATE_TEST_CASE("run_closed_loop: noise is reproducible by seed and has the σ asked for", "[sim][closed_loop]", float,
                   double) {
  using S = TestType;
  constexpr std::int64_t n = 20000;
  auto plant = thesis_plant<S>();
  auto pid = small_pid<S>();
  auto ref = made(Sine<S>::make({S(20), S(50), S(dt)}));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.noise_std = S(0.2);
  o.seed = 3;
  Record<S> a(n), b(n), c(n);
  REQUIRE(run_closed_loop(plant, pid, ref, o, a.recorder()).ok());
  REQUIRE(run_closed_loop(plant, pid, ref, o, b.recorder()).ok());  // the runner resets everything
  o.seed = 4;
  REQUIRE(run_closed_loop(plant, pid, ref, o, c.recorder()).ok());
  CHECK(a.m == b.m);
  CHECK(a.u == b.u);
  CHECK(a.m != c.m);
  // m − y_true is the noise: mean 0 ± 5σ/√n, variance σ² ± 5σ²√(2/n).
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < std::size_t(n); ++i) {
    const double e = double(a.m[i]) - double(a.y[i]);
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / double(n), var = sum2 / double(n) - mean * mean;
  CHECK(std::abs(mean) < 5 * 0.2 / std::sqrt(double(n)));
  CHECK(std::abs(var - 0.04) < 5 * 0.04 * std::sqrt(2.0 / double(n)) + 1e-6);
}

TEMPLATE_TEST_CASE("run_closed_loop: a diverging loop stops, says so, and leaves a finite record", "[sim][closed_loop]",
                   float, double) {
  using S = TestType;
  constexpr std::int64_t n = 1000;
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.divergence_bound = S(1e6);
  {
    // y(k) = 1.5ᵏ (u = 0 with a zero reference): exceeds 10⁶ first at k = 35 (1.5³⁵ = 1.47·10⁶).
    GrowingPlant<S> plant;
    EchoController<S> zero;
    auto ref = made(Sine<S>::make({S(0), S(0), S(dt)}));
    Record<S> rec(n);
    const auto s = made(run_closed_loop(plant, zero, ref, o, rec.recorder()));
    CHECK(s.diverged);
    CHECK(s.samples_run == 35);  // ticks 0 … 34 recorded: y_true(34) = 1.5³⁴ ≤ 10⁶ < y_true(35)
    for (std::size_t i = 0; i < std::size_t(s.samples_run); ++i) {
      CHECK(std::isfinite(rec.y[i]));
      CHECK(std::abs(rec.y[i]) <= S(1e6));
      CHECK(double(rec.y[i]) == Approx(std::pow(1.5, double(i))).epsilon(1e-5));
    }
  }
  for (S bad : {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity()}) {
    // Non-finite output at the 10th step (y_true(10)): ticks 0 … 9 recorded, all finite.
    BrokenPlant<S> plant;
    plant.bad = bad;
    EchoController<S> zero;
    auto ref = made(Sine<S>::make({S(0), S(0), S(dt)}));
    LoopOptions<S> inf_bound = o;
    inf_bound.divergence_bound = std::numeric_limits<S>::infinity();  // only non-finite stops
    Record<S> rec(n);
    std::int64_t calls = 0;
    Recorder<S> inner = rec.recorder();
    const auto s = made(run_closed_loop(plant, zero, ref, inf_bound, [&](const LoopSample<S>& x) noexcept {
      ++calls;
      inner(x);
    }));
    CHECK(s.diverged);
    CHECK(s.samples_run == 10);
    CHECK(calls == 10);
    for (std::size_t i = 0; i < 10; ++i) CHECK(rec.y[i] == S(i));
  }
}

TEMPLATE_TEST_CASE("run_closed_loop: a non-finite command is held and flagged", "[sim][closed_loop]", float, double) {
  using S = TestType;
  auto plant = thesis_plant<S>();
  EchoController<S> echo;
  echo.nan_at = 7;
  auto ref = made(Sine<S>::make({S(1), S(100), S(dt), S(1)}));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = 20;
  o.delay = 2;
  Record<S> rec(20);
  const auto s = made(run_closed_loop(plant, echo, ref, o, rec.recorder()));
  CHECK(s.faulted == 1);
  CHECK(rec.u[9] == rec.u[8]);  // c(7) reaches the plant at 9: held
  CHECK(has(rec.f[9], Fault::non_finite_input));
  CHECK(rec.u[10] == rec.r[8]);
  for (std::size_t i = 0; i < 20; ++i) CHECK(std::isfinite(rec.u[i]));
}

TEMPLATE_TEST_CASE("run_closed_loop / run_open_loop: bad options are refused, naming the option, before any sample",
                   "[sim][closed_loop]", float, double) {
  using S = TestType;
  auto plant = thesis_plant<S>();
  EchoController<S> echo;
  auto ref = made(Sine<S>::make({S(1), S(50), S(dt)}));
  LoopOptions<S> good;
  good.sample_time = S(dt);
  good.samples = 100;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  struct Case {
    LoopOptions<S> o;
    const char* name;
  };
  std::vector<Case> cases;
  const auto with = [&](auto change, const char* name) {
    LoopOptions<S> o = good;
    change(o);
    cases.push_back({o, name});
  };
  with([](auto& o) { o.sample_time = 0; }, "sample_time");
  with([&](auto& o) { o.sample_time = nan; }, "sample_time");
  with([](auto& o) { o.samples = 0; }, "samples");
  with([](auto& o) { o.samples = -5; }, "samples");
  with([](auto& o) { o.delay = -1; }, "delay");
  with([](auto& o) { o.delay = 17; }, "delay");
  with([](auto& o) { o.preview = -1; }, "preview");
  with([](auto& o) { o.preview = 17; }, "preview");
  with([](auto& o) { o.noise_std = -1; }, "noise_std");
  with([&](auto& o) { o.noise_std = nan; }, "noise_std");
  with([](auto& o) { o.u_limit = 0; }, "u_limit");
  with([&](auto& o) { o.u_limit = nan; }, "u_limit");
  with([](auto& o) { o.divergence_bound = -1; }, "divergence_bound");
  for (const auto& c : cases) {
    std::int64_t calls = 0;
    const auto r = run_closed_loop(plant, echo, ref, c.o, [&](const LoopSample<S>&) noexcept { ++calls; });
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(mentions(r.error(), c.name));
    CHECK(calls == 0);
  }
  // Recorder spans shorter than samples: refused, naming the span.
  std::vector<S> short_y(99), long_t(100);
  const auto r = run_closed_loop(plant, echo, ref, good, Recorder<S>{.t = long_t, .y_true = short_y});
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "y_true"));
  CHECK(mentions(r.error(), "samples"));
  // Open loop: preview and delay must be 0.
  LoopOptions<S> delayed = good;
  delayed.delay = 1;
  const auto ol = run_open_loop(plant, ref, delayed, [](const LoopSample<S>&) noexcept {});
  REQUIRE_FALSE(ol.ok());
  CHECK(mentions(ol.error(), "delay"));
}

TEMPLATE_TEST_CASE("run_open_loop: the identification record, same as by hand", "[sim][closed_loop]", float, double) {
  using S = TestType;
  constexpr std::int64_t n = 2000;
  auto plant = thesis_plant<S>();
  auto input = made(TwoSine<S>::make(thesis_excitation<S>(S(dt))));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.noise_std = S(0.1);
  o.seed = 9;
  o.adc = mou2002_adc<S>();
  o.u_limit = S(2.5);  // the 3 V peaks of eq. 3.7 clip
  Record<S> rec(n);
  const auto s = made(run_open_loop(plant, input, o, rec.recorder()));
  CHECK(s.samples_run == n);

  auto plant2 = thesis_plant<S>();
  auto input2 = made(TwoSine<S>::make(thesis_excitation<S>(S(dt))));
  const auto noise = made(GaussianNoise<S>::make({S(0.1), 9, 0}));
  const auto adc = mou2002_adc<S>();
  S y = plant2.output();
  std::int64_t saturated = 0, mismatches = 0;
  for (std::int64_t k = 0; k < n; ++k) {
    const auto i = std::size_t(k);
    const S v = input2.step();
    const bool sat = std::abs(v) > S(2.5);
    saturated += sat;
    const S u = sat ? (v > 0 ? S(2.5) : S(-2.5)) : v;
    const S m = adc(y + noise.at(std::uint64_t(k)));
    mismatches += !(rec.r[i] == v && rec.u[i] == u && rec.m[i] == m && rec.y[i] == y);
    y = plant2.step(u);
  }
  CHECK(mismatches == 0);
  CHECK(saturated > 0);
  CHECK(s.saturated == saturated);
}

TEMPLATE_TEST_CASE("run_closed_loop: no heap allocation per sample (Recorder and MetricAccumulator sinks)",
                   "[sim][closed_loop][guarantee]", float, double) {
  using S = TestType;
  constexpr std::int64_t n = 5000;
  auto plant = thesis_plant<S>();
  auto pid = small_pid<S>();
  auto ref = made(Sine<S>::make({S(30), S(50), S(dt)}));
  LoopOptions<S> o;
  o.sample_time = S(dt);
  o.samples = n;
  o.noise_std = S(0.1);
  o.adc = mou2002_adc<S>();
  o.dac = mou2002_dac<S>();
  o.u_limit = S(4);
  o.delay = 3;
  o.preview = 2;
  Record<S> rec(n);
  MetricOptions<S> mo;
  mo.window = from(S(0.5));
  mo.fundamental_hz = S(50);
  mo.u_limit = S(4);
  auto metrics = made(MetricAccumulator<S>::make(mo, S(dt)));
  auto recorder = rec.recorder();
  auto open_input = made(TwoSine<S>::make(thesis_excitation<S>(S(dt))));
  LoopOptions<S> open = o;
  open.delay = open.preview = 0;
  bool ok1 = false, ok2 = false, ok3 = false;
  {
    Armed guard;
    ok1 = run_closed_loop(plant, pid, ref, o, recorder).ok();
    ok2 = run_closed_loop(plant, pid, ref, o, metrics).ok();
    ok3 = run_open_loop(plant, open_input, open, recorder).ok();
  }
  CHECK(ok1);
  CHECK(ok2);
  CHECK(ok3);
  CHECK(magctl::test::counted_allocations() == 0);
  CHECK(metrics.result().samples == n - 2000);
  // Positive control: the counter sees an allocation made while armed (the pointer escapes
  // into a volatile, so no optimiser may elide the new/delete pair).
  {
    Armed guard;
    std::vector<S> v(10);
    escaped = v.data();
  }
  CHECK(magctl::test::counted_allocations() == 1);
}
