// sim/metrics.hpp: known answers, each derived here.
//   e = A sin(ωt) over whole periods      → RMS A/√2 (Σ sin² = n/2 exactly), max A (a sample at the peak)
//   y = g r(t − τ), r a sinusoid           → gain g, phase −2πfτ (exact for any window: least squares)
//   u a square wave ±A                     → total variation 2A per jump, 4A per period
//   u = clamp(B sin, ±L)                   → saturated a fraction 1 − (2/π) asin(L/B) of the time
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/sim/metrics.hpp"
#include "magctl/sim/quantiser.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;

namespace {

constexpr double pi = std::numbers::pi;
constexpr double dt = 1.0 / 4000;

template <class S, class F>
std::vector<S> sampled(std::size_t n, F f) {
  std::vector<S> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = S(f(double(i) * dt));
  return x;
}

template <class S>
std::span<const S> cspan(const std::vector<S>& v) {
  return {v.data(), v.size()};
}

template <class S>
double tolerance(double dbl, double flt) {
  return double(magctl::test::tol<S>(dbl, flt));
}

}  // namespace

TEMPLATE_TEST_CASE("tracking_metrics: e = A sin gives RMS A/√2 and max A; percentages of the amplitude",
                   "[sim][metrics]", float, double) {
  using S = TestType;
  const double a = 3, c = 20, f = 50;  // 80 samples a period, one at each peak
  const std::size_t n = 4000;          // 50 whole periods
  const auto r = sampled<S>(n, [&](double t) { return c + 10 * std::sin(2 * pi * f * t); });
  const auto y = sampled<S>(n, [&](double t) { return c + 10 * std::sin(2 * pi * f * t) - a * std::sin(2 * pi * f * t); });
  MetricOptions<S> o;
  const auto m = made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o));
  CHECK(m.samples == std::int64_t(n));
  CHECK(double(m.rms_error) == Approx(a / std::sqrt(2.0)).epsilon(tolerance<S>(1e-12, 1e-5)));
  CHECK(double(m.max_error) == Approx(a).epsilon(tolerance<S>(1e-12, 1e-5)));
  // A from the reference: (max r − min r)/2 = 10.
  CHECK(double(m.rms_percent) == Approx(100 * a / std::sqrt(2.0) / 10).epsilon(tolerance<S>(1e-12, 1e-5)));
  CHECK(double(m.max_percent) == Approx(100 * a / 10).epsilon(tolerance<S>(1e-12, 1e-5)));
  // A given: percentages of it.
  o.amplitude = S(30);
  const auto m30 = made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o));
  CHECK(double(m30.max_percent) == Approx(10).epsilon(tolerance<S>(1e-12, 1e-5)));
  // No u: control figures undefined. No fundamental: gain and phase undefined.
  CHECK(std::isnan(m.control_rms));
  CHECK(std::isnan(m.saturated_percent));
  CHECK(std::isnan(m.control_total_variation));
  CHECK(std::isnan(m.gain));
  CHECK(std::isnan(m.phase_rad));
}

TEMPLATE_TEST_CASE("tracking_metrics: y = g r(t − τ) gives gain g and phase −2πfτ", "[sim][metrics]", float, double) {
  using S = TestType;
  const double g = 0.8, tau = 0.3e-3, f = 50;
  const std::size_t n = 4000;
  const auto r = sampled<S>(n, [&](double t) { return 5 + 30 * std::sin(2 * pi * f * t + 0.2); });
  const auto y = sampled<S>(n, [&](double t) { return -2 + g * 30 * std::sin(2 * pi * f * (t - tau) + 0.2); });
  MetricOptions<S> o;
  o.fundamental_hz = S(f);
  // Whole periods (from 0.1 s: 45 periods) and an arbitrary window (0.0123 … 0.7777 s).
  for (const auto w : {from(S(0.1)), Window<S>{S(0.0123), S(0.7777)}}) {
    o.window = w;
    const auto m = made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o));
    CHECK(double(m.gain) == Approx(g).epsilon(tolerance<S>(1e-10, 1e-4)));
    CHECK(double(m.phase_rad) == Approx(-2 * pi * f * tau).epsilon(tolerance<S>(1e-9, 1e-3)));
  }
  // Over whole periods a harmonic in y is rejected: the fundamental's gain is unchanged.
  const auto y3 = sampled<S>(n, [&](double t) {
    return g * 30 * std::sin(2 * pi * f * (t - tau) + 0.2) + 4 * std::sin(2 * pi * 3 * f * t);
  });
  o.window = from(S(0.1));
  const auto m3 = made(tracking_metrics<S>(cspan(r), cspan(y3), {}, S(dt), o));
  CHECK(double(m3.gain) == Approx(g).epsilon(tolerance<S>(1e-10, 1e-4)));
  CHECK(double(m3.phase_rad) == Approx(-2 * pi * f * tau).epsilon(tolerance<S>(1e-9, 1e-3)));
  // A lead is positive, and the phase wraps into (−π, π]: τ = −0.3 ms (+5.4°), and τ = 12.5 ms
  // (−225°, reported as +135°).
  for (const double t_shift : {-0.3e-3, 12.5e-3}) {
    const auto yl = sampled<S>(n, [&](double t) { return std::sin(2 * pi * f * (t - t_shift) + 0.2); });
    const auto ml = made(tracking_metrics<S>(cspan(r), cspan(yl), {}, S(dt), o));
    double expected = -2 * pi * f * t_shift;
    while (expected <= -pi) expected += 2 * pi;
    CHECK(double(ml.phase_rad) == Approx(expected).epsilon(tolerance<S>(1e-9, 1e-3)));
    CHECK(double(ml.gain) == Approx(1.0 / 30).epsilon(tolerance<S>(1e-10, 1e-4)));
  }
}

TEMPLATE_TEST_CASE("tracking_metrics: a square u has total variation 4A per period", "[sim][metrics]", float, double) {
  using S = TestType;
  const double a = 1.5, f = 50, period = 1 / f;
  const std::size_t n = 4000;
  // Phase offset 0.1 rad: no sample falls on a switching instant.
  const auto u = sampled<S>(n, [&](double t) { return std::sin(2 * pi * f * t + 0.1) >= 0 ? a : -a; });
  const auto zero = std::vector<S>(n, S(0));
  MetricOptions<S> o;
  // 20 whole periods starting a quarter period in: exactly 40 jumps inside the window.
  o.window = {S(period / 4), S(period / 4 + 20 * period)};
  const auto m = made(tracking_metrics<S>(cspan(zero), cspan(zero), cspan(u), S(dt), o));
  CHECK(double(m.control_total_variation) == Approx(4 * a * 20).epsilon(1e-6));
  CHECK(double(m.control_rms) == Approx(a).epsilon(1e-6));
  CHECK(m.saturated_percent == S(0));  // no u_limit
  CHECK(std::isnan(m.rms_percent));    // r ≡ 0: no amplitude
}

TEMPLATE_TEST_CASE("tracking_metrics: % saturated of a clipped sine is 100 (1 − (2/π) asin(L/B))", "[sim][metrics]",
                   float, double) {
  using S = TestType;
  const double b = 5, limit = 4, f = 1;  // 4000 samples a period
  const std::size_t n = 40000;           // 10 periods
  const auto u = sampled<S>(n, [&](double t) {
    const double v = b * std::sin(2 * pi * f * t + 0.01234);
    return v > limit ? limit : (v < -limit ? -limit : v);
  });
  const auto zero = std::vector<S>(n, S(0));
  MetricOptions<S> o;
  o.u_limit = S(limit);
  const double expected = 100 * (1 - 2 / pi * std::asin(limit / b));  // 40.966 %
  // Each of the 4 crossings a period can be off by one sample: ±4/4000 of the time.
  const auto m = made(tracking_metrics<S>(cspan(zero), cspan(zero), cspan(u), S(dt), o));
  CHECK(double(m.saturated_percent) == Approx(expected).margin(100 * 4.0 / 4000));
  // Through the thesis's D/A the clamped 4 V reads 13107 codes = 3.99994 V < 4: counted only
  // with a tolerance of one LSB.
  const auto dac = mou2002_dac<S>();
  std::vector<S> uq(n);
  for (std::size_t i = 0; i < n; ++i) uq[i] = dac(u[i]);
  const auto mq = made(tracking_metrics<S>(cspan(zero), cspan(zero), cspan(uq), S(dt), o));
  CHECK(mq.saturated_percent == S(0));
  o.saturation_tolerance = dac.lsb();
  const auto mt = made(tracking_metrics<S>(cspan(zero), cspan(zero), cspan(uq), S(dt), o));
  CHECK(double(mt.saturated_percent) == Approx(expected).margin(100 * 4.0 / 4000 + 0.1));
}

TEMPLATE_TEST_CASE("Windows: from(t0) and last(T, duration) select the samples they name", "[sim][metrics]", float,
                   double) {
  using S = TestType;
  const std::size_t n = 4000;  // 1 s
  const auto r = sampled<S>(n, [](double t) { return t; });
  const auto y = std::vector<S>(n, S(0));
  MetricOptions<S> o;
  o.window = from(S(0.1));
  CHECK(made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o)).samples == 3600);
  o.window = last(S(0.25), S(1.0));
  const auto m = made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o));
  CHECK(m.samples == 1000);
  CHECK(double(m.max_error) == Approx(0.99975).epsilon(1e-6));  // the last sample, t = 3999 T
  o.window = {S(0.5), S(0.5 + 10 * dt)};
  const auto w = made(tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o));
  CHECK(w.samples == 10);  // samples 2000 … 2009: from included, to excluded
  CHECK(double(w.max_error) == Approx(2009 * dt).epsilon(1e-6));
}

TEMPLATE_TEST_CASE("MetricAccumulator: the same figures sample by sample, as a loop sink, after reset",
                   "[sim][metrics]", float, double) {
  using S = TestType;
  const std::size_t n = 3000;
  const auto r = sampled<S>(n, [](double t) { return 10 * std::sin(2 * pi * 50 * t); });
  const auto y = sampled<S>(n, [](double t) { return 9 * std::sin(2 * pi * 50 * t - 0.3) + 0.1 * std::sin(2 * pi * 700 * t); });
  const auto u = sampled<S>(n, [](double t) { return 2 * std::sin(2 * pi * 50 * t + 1); });
  MetricOptions<S> o;
  o.window = from(S(0.05));
  o.fundamental_hz = S(50);
  o.u_limit = S(1.9);
  const auto spans = made(tracking_metrics<S>(cspan(r), cspan(y), cspan(u), S(dt), o));
  auto acc = made(MetricAccumulator<S>::make(o, S(dt)));
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t i = 0; i < n; ++i) acc(LoopSample<S>{S(double(i) * dt), r[i], S(0), y[i], u[i], Fault::none});
    const auto m = acc.result();
    CHECK(m.samples == spans.samples);
    CHECK(m.rms_error == spans.rms_error);
    CHECK(m.max_error == spans.max_error);
    CHECK(m.control_rms == spans.control_rms);
    CHECK(m.saturated_percent == spans.saturated_percent);
    CHECK(m.control_total_variation == spans.control_total_variation);
    CHECK(m.gain == spans.gain);
    CHECK(m.phase_rad == spans.phase_rad);
    acc.reset();
    CHECK(acc.result().samples == 0);
  }
  CHECK(double(spans.gain) == Approx(0.9).epsilon(tolerance<S>(1e-9, 1e-4)));
  CHECK(double(spans.phase_rad) == Approx(-0.3).epsilon(tolerance<S>(1e-9, 1e-3)));
  // A sample flagged saturated counts whatever its u; non-finite samples are skipped and counted.
  auto flagged = made(MetricAccumulator<S>::make({}, S(dt)));
  flagged.add(LoopSample<S>{0, S(1), S(0), S(0), S(0), Fault::saturated});
  flagged.add(LoopSample<S>{0, std::numeric_limits<S>::quiet_NaN(), S(0), S(0), S(0), Fault::none});
  flagged.add(LoopSample<S>{0, S(1), S(0), S(0), S(0), Fault::none});
  CHECK(flagged.result().samples == 2);
  CHECK(flagged.skipped() == 1);
  CHECK(double(flagged.result().saturated_percent) == Approx(50));
  // No sample yet: everything NaN but the count.
  const auto empty = made(MetricAccumulator<S>::make({}, S(dt))).result();
  CHECK(empty.samples == 0);
  CHECK(std::isnan(empty.rms_error));
}

TEMPLATE_TEST_CASE("tracking_metrics / MetricAccumulator: bad input is refused, naming it", "[sim][metrics]", float,
                   double) {
  using S = TestType;
  const std::vector<S> r(100, S(1)), y(100, S(0)), short_y(99, S(0));
  std::vector<S> bad_y(100, S(0));
  bad_y[42] = std::numeric_limits<S>::infinity();
  const auto refused = [](const auto& result, const char* what) {
    REQUIRE_FALSE(result.ok());
    INFO(result.error().what());
    CHECK(mentions(result.error(), what));
  };
  MetricOptions<S> o;
  refused(tracking_metrics<S>(cspan(r), cspan(short_y), {}, S(dt), o), "y has 99");
  refused(tracking_metrics<S>(cspan(r), cspan(y), cspan(short_y), S(dt), o), "u has 99");
  refused(tracking_metrics<S>(cspan(r), cspan(bad_y), {}, S(dt), o), "sample 42");
  refused(tracking_metrics<S>(cspan(r), cspan(y), {}, S(0), o), "sample_time");
  o.window = from(S(1));  // 100 samples last 25 ms
  const auto none = tracking_metrics<S>(cspan(r), cspan(y), {}, S(dt), o);
  refused(none, "window");
  CHECK(none.error().code == ErrorCode::insufficient_data);
  const auto bad = [&](auto change, const char* what) {
    MetricOptions<S> b;
    change(b);
    refused(MetricAccumulator<S>::make(b, S(dt)), what);
  };
  bad([](auto& b) { b.window = {S(0.5), S(0.5)}; }, "window.to_s");
  bad([](auto& b) { b.window.from_s = std::numeric_limits<S>::quiet_NaN(); }, "window.from_s");
  bad([](auto& b) { b.amplitude = S(-1); }, "amplitude");
  bad([](auto& b) { b.fundamental_hz = S(2001); }, "fundamental_hz");
  bad([](auto& b) { b.u_limit = S(0); }, "u_limit");
  bad([](auto& b) { b.saturation_tolerance = S(-1); }, "saturation_tolerance");
}
