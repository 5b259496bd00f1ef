// sim/prandtl_ishlinskii.hpp: the play operator, the classical and modified PI, the analytic
// inverse and PiActuator. Expectations: the worked example of Al Janaideh (IEEE Control Systems
// Magazine 2023) evaluated by hand below, the closed-form step responses of first- and
// second-order systems, and round trips (a model against its inverse).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/core/concepts.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

static_assert(Plant<PiActuator<double, 8>>);
static_assert(Plant<PiActuator<float, 16>>);

namespace {

// The example: v = 4 sin 2πt, r_j = 0.45 j (j = 0…6), p = 0.72, 0.6, …, 0.012, z0 = 0.
template <class S>
PrandtlIshlinskiiParams<S, 8> janaideh() {
  return {.thresholds = {S(0), S(0.45), S(0.9), S(1.35), S(1.8), S(2.25), S(2.7)},
          .weights = {S(0.72), S(0.6), S(0.48), S(0.36), S(0.24), S(0.12), S(0.012)},
          .operators = 7};
}

// The same model with the threshold-0 play written as the linear weight p0.
template <class S>
PrandtlIshlinskiiParams<S, 8> janaideh_linear_form() {
  return {.thresholds = {S(0.45), S(0.9), S(1.35), S(1.8), S(2.25), S(2.7)},
          .weights = {S(0.6), S(0.48), S(0.36), S(0.24), S(0.12), S(0.012)},
          .operators = 6,
          .linear_weight = S(0.72)};
}

double pi_v() { return std::numbers::pi; }

}  // namespace

TEMPLATE_TEST_CASE("PI: the play operator is the backlash max(v - r, min(v + r, z))", "[sim][pi]", float, double) {
  using S = TestType;
  // Hand cases: inside the band the output holds; outside it follows v ∓ r.
  CHECK(sim::detail::play(S(0.2), S(0.5), S(0)) == S(0));
  CHECK(sim::detail::play(S(1), S(0.5), S(0)) == S(0.5));
  CHECK(sim::detail::play(S(-1), S(0.5), S(0.5)) == S(-0.5));
  CHECK(sim::detail::play(S(0.4), S(0.5), S(0.5)) == S(0.5));
  CHECK(sim::detail::play(S(3), S(0), S(-7)) == S(3));  // threshold 0: the identity
}

TEMPLATE_TEST_CASE("PI: Al Janaideh's loading curve at the thresholds, by hand", "[sim][pi]", float, double) {
  using S = TestType;
  // φ(r_i) = Σ_{j≤i} p_j (r_i − r_j) = 0.45 Σ_{j≤i} p_j (i − j):
  //   i = 1: 0.45 · 0.72                                          = 0.324
  //   i = 2: 0.45 · (1.44 + 0.6)                                  = 0.918
  //   i = 3: 0.45 · (2.16 + 1.2 + 0.48)                           = 1.728
  //   i = 4: 0.45 · (2.88 + 1.8 + 0.96 + 0.36)                    = 2.7
  //   i = 5: 0.45 · (3.6 + 2.4 + 1.44 + 0.72 + 0.24)              = 3.78
  //   i = 6: 0.45 · (4.32 + 3.0 + 1.92 + 1.08 + 0.48 + 0.12)      = 4.914
  const std::array<double, 7> phi{0, 0.324, 0.918, 1.728, 2.7, 3.78, 4.914};
  for (const auto& params : {janaideh<S>(), janaideh_linear_form<S>()}) {
    auto pi = made(PrandtlIshlinskii<S, 8>::make(params));
    for (int i = 0; i < 7; ++i) {
      // A rising input from the virgin state stays on the loading curve.
      const S y = pi.step(S(0.45) * S(i));
      CHECK(y == Approx(phi[std::size_t(i)]).margin(tol<S>(1e-13, 2e-6)));
      CHECK(pi.loading_curve(S(0.45) * S(i)) == Approx(phi[std::size_t(i)]).margin(tol<S>(1e-13, 2e-6)));
      CHECK(pi.loading_curve(-S(0.45) * S(i)) == Approx(-phi[std::size_t(i)]).margin(tol<S>(1e-13, 2e-6)));
    }
  }
}

TEMPLATE_TEST_CASE("PI: Al Janaideh's loop: peak, remanence and symmetry by hand", "[sim][pi]", float, double) {
  using S = TestType;
  // Peak at v = 4: every play at 4 − r_j, y = 4 Σp − Σ p_j r_j
  //   Σp = 2.532, Σ p_j r_j = 0.45 (0.6 + 0.96 + 1.08 + 0.96 + 0.6 + 0.072) = 1.9224, y = 8.2056.
  // At v = 0 descending from 4: z_j = min(r_j, 4 − r_j) = 0, .45, .9, 1.35, 1.8, 1.75, 1.3,
  //   y = .6·.45 + .48·.9 + .36·1.35 + .24·1.8 + .12·1.75 + .012·1.3 = 1.8456.
  auto pi = made(PrandtlIshlinskii<S, 8>::make(janaideh<S>()));
  const int per_period = 400;  // t = k/400: the peaks fall on samples
  for (int cycle = 0; cycle < 3; ++cycle) {
    for (int k = 1; k <= per_period; ++k) {
      const int kk = cycle * per_period + k;
      const S v = S(4 * std::sin(2 * pi_v() * kk / per_period));
      const S y = pi.step(v);
      const auto at = [&](int q) { return k == q; };
      if (at(100)) CHECK(y == Approx(8.2056).margin(tol<S>(1e-12, 4e-6)));
      if (at(200)) CHECK(y == Approx(1.8456).margin(tol<S>(1e-12, 4e-6)));
      if (at(300)) CHECK(y == Approx(-8.2056).margin(tol<S>(1e-12, 4e-6)));
      if (at(400)) CHECK(y == Approx(-1.8456).margin(tol<S>(1e-12, 4e-6)));
    }
  }
}

TEMPLATE_TEST_CASE("PI inverse: thresholds and weights of Al Janaideh's inverse by hand", "[sim][pi]", float, double) {
  using S = TestType;
  for (const auto& params : {janaideh<S>(), janaideh_linear_form<S>()}) {
    auto inv = made(PrandtlIshlinskiiInverse<S, 8>::make(params));
    // r'_i = φ(r_i) (the loading values above), p'_0 = 1/0.72,
    // p'_i = −p_i / (P_i P_{i−1}) with P = 0.72, 1.32, 1.80, 2.16, 2.40, 2.52, 2.532.
    const std::array<double, 6> r{0.324, 0.918, 1.728, 2.7, 3.78, 4.914};
    const std::array<double, 7> cum{0.72, 1.32, 1.80, 2.16, 2.40, 2.52, 2.532};
    const std::array<double, 6> p{0.6, 0.48, 0.36, 0.24, 0.12, 0.012};
    REQUIRE(inv.operators() == 6);
    CHECK(inv.linear_weight() == Approx(1 / 0.72).epsilon(tol<S>(1e-14, 1e-6)));
    for (std::size_t i = 0; i < 6; ++i) {
      CHECK(inv.thresholds()[i] == Approx(r[i]).margin(tol<S>(1e-13, 2e-6)));
      CHECK(inv.weights()[i] == Approx(-p[i] / (cum[i + 1] * cum[i])).epsilon(tol<S>(1e-13, 2e-6)));
    }
  }
}

TEMPLATE_TEST_CASE("PI inverse: PI⁻¹∘PI and PI∘PI⁻¹ are the identity on major and nested minor loops", "[sim][pi]",
                   float, double) {
  using S = TestType;
  const S bound = tol<S>(1e-12, 1e-5);  // float: ≈ 20 ulp of the amplitude 4 (9.5e-7 measured)
  auto pi = made(PrandtlIshlinskii<S, 8>::make(janaideh<S>()));
  auto inv = made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>()));
  SECTION("major loop: three periods of 4 sin 2πt") {
    S worst = 0;
    for (int k = 0; k < 1200; ++k) {
      const S v = S(4 * std::sin(2 * pi_v() * k / 400));
      worst = std::max(worst, std::abs(inv.step(pi.step(v)) - v));
    }
    CHECK(worst <= bound);
  }
  SECTION("nested minor loops: a decaying sine") {
    S worst = 0;
    for (int k = 0; k < 4000; ++k) {
      const S v = S(4 * std::exp(-k / 1000.0) * std::sin(2 * pi_v() * k / 200));
      worst = std::max(worst, std::abs(inv.step(pi.step(v)) - v));
    }
    CHECK(worst <= bound);
  }
  SECTION("PI∘PI⁻¹: the desired output is reproduced (peaks 8, decaying, plus an offset sine)") {
    S worst = 0;
    for (int k = 0; k < 4000; ++k) {
      const S yd = S(8 * std::exp(-k / 1500.0) * std::sin(2 * pi_v() * k / 250) + 0.5 * std::sin(2 * pi_v() * k / 37));
      worst = std::max(worst, std::abs(pi.step(inv.step(yd)) - yd));
    }
    CHECK(worst <= S(2.5) * bound);  // outputs twice the size of the inputs above
  }
  SECTION("reset() returns both to the virgin state") {
    for (int k = 0; k < 77; ++k) (void)inv.step(pi.step(S(3 * std::sin(k * 0.3))));
    pi.reset();
    inv.reset();
    CHECK(pi.output() == S(0));
    CHECK(inv.output() == S(0));
    CHECK(pi.step(S(0.45)) == Approx(0.324).margin(tol<S>(1e-14, 1e-6)));
  }
}

TEMPLATE_TEST_CASE("PI: the modified PI (polynomial output, input offset) and its inverse", "[sim][pi]", float, double) {
  using S = TestType;
  auto p = janaideh<S>();
  p.output_polynomial = {S(-0.3), S(1), S(0.04), S(0.001)};  // g' = 1 + 0.08 x + 0.003 x² > 0 everywhere
  p.input_offset = S(1.1);
  p.domain_lo = S(-20);
  p.domain_hi = S(20);
  auto pi = made(PrandtlIshlinskii<S, 8>::make(p));
  auto inv = made(PrandtlIshlinskiiInverse<S, 8>::make(p));
  // At rest: the plays loaded from 0 to b = 1.1, x = φ(1.1) = 0.72·1.1 + 0.6·0.65 + 0.48·0.2 = 1.278,
  // y = g(1.278) = −0.3 + 1.278 + 0.04·1.278² + 0.001·1.278³.
  const double x_rest = 0.72 * 1.1 + 0.6 * 0.65 + 0.48 * 0.2;
  CHECK(pi.pi_output() == Approx(x_rest).margin(tol<S>(1e-14, 1e-6)));
  CHECK(pi.output() ==
        Approx(-0.3 + x_rest + 0.04 * x_rest * x_rest + 0.001 * x_rest * x_rest * x_rest).margin(tol<S>(1e-14, 1e-6)));
  // The loop around the bias is asymmetric: y(+2) − y(0) ≠ y(0) − y(−2).
  {
    auto probe = pi;
    const S y0 = probe.output();
    const S up = probe.step(S(2)) - y0;
    probe.reset();
    const S down = y0 - probe.step(S(-2));
    CHECK(std::abs(up - down) > S(0.1) * std::abs(up));
  }
  S worst = 0, worst_back = 0;
  auto pi2 = pi;
  auto inv2 = inv;
  for (int k = 0; k < 4000; ++k) {
    const S v = S(2.5 * std::exp(-k / 1500.0) * std::sin(2 * pi_v() * k / 200));
    worst = std::max(worst, std::abs(inv.step(pi.step(v)) - v));
    const S yd = S(3 * std::sin(2 * pi_v() * k / 300));
    worst_back = std::max(worst_back, std::abs(pi2.step(inv2.step(yd)) - yd));
    CHECK(inv.faults() == Fault::none);
  }
  CHECK(worst <= tol<S>(1e-12, 2e-5));
  CHECK(worst_back <= tol<S>(1e-12, 2e-5));
  // Beyond g's range on the domain: clamped and flagged.
  (void)inv.step(S(1e6));
  CHECK(inv.faults() == Fault::saturated);
  CHECK(inv.pi_output() == S(20));
}

TEMPLATE_TEST_CASE("PI: bad parameters are refused naming the rule", "[sim][pi]", float, double) {
  using S = TestType;
  SECTION("thresholds not ascending") {
    auto p = janaideh<S>();
    p.thresholds[3] = S(0.8);
    auto r = PrandtlIshlinskii<S, 8>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "thresholds[3]"));
    CHECK(mentions(r.error(), "ascending"));
  }
  SECTION("a NaN weight, a negative threshold, too many operators") {
    auto p = janaideh<S>();
    p.weights[2] = std::numeric_limits<S>::quiet_NaN();
    auto r = PrandtlIshlinskii<S, 8>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK(mentions(r.error(), "weights[2]"));
    p = janaideh<S>();
    p.thresholds[0] = S(-0.1);
    CHECK(mentions(PrandtlIshlinskii<S, 8>::make(p).error(), "thresholds[0]"));
    p = janaideh<S>();
    p.operators = 9;
    CHECK(mentions(PrandtlIshlinskii<S, 8>::make(p).error(), "operators = 9"));
  }
  SECTION("a loading curve that turns down has no inverse: the index is named") {
    // Slopes 0.5, 0.5 − 0.2 = 0.3, 0.3 − 0.4 = −0.1 beyond thresholds[2] = 2.
    PrandtlIshlinskiiParams<S, 8> p{.thresholds = {S(0), S(1), S(2)}, .weights = {S(0.5), S(-0.2), S(-0.4)}, .operators = 3};
    CHECK(PrandtlIshlinskii<S, 8>::make(p).ok());  // a valid model, just not invertible
    auto r = PrandtlIshlinskiiInverse<S, 8>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "thresholds[2]"));
    CHECK(mentions(r.error(), "no inverse"));
    p.weights[0] = S(0);
    CHECK(mentions(PrandtlIshlinskiiInverse<S, 8>::make(p).error(), "weights[0]"));
  }
  SECTION("an output polynomial that is not increasing on its domain") {
    auto p = janaideh<S>();
    p.output_polynomial = {S(0), S(1), S(-0.25)};  // g' = 1 − 0.5 x < 0 for x > 2
    auto r = PrandtlIshlinskiiInverse<S, 8>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "finite domain"));
    p.domain_lo = S(-1);
    p.domain_hi = S(3);
    r = PrandtlIshlinskiiInverse<S, 8>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "not increasing"));
    p.domain_hi = S(1.9);
    CHECK(PrandtlIshlinskiiInverse<S, 8>::make(p).ok());
  }
}

TEMPLATE_TEST_CASE("PI: a non-finite input holds the output and leaves the plays alone", "[sim][pi]", float, double) {
  using S = TestType;
  auto pi = made(PrandtlIshlinskii<S, 8>::make(janaideh<S>()));
  auto inv = made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>()));
  (void)pi.step(S(2));
  (void)inv.step(S(2));
  const auto twin = pi;
  const S held = pi.step(std::numeric_limits<S>::quiet_NaN());
  CHECK(held == twin.output());
  CHECK(pi.faults() == Fault::non_finite_input);
  CHECK(inv.step(std::numeric_limits<S>::infinity()) == inv.output());
  CHECK(inv.faults() == Fault::non_finite_input);
  auto ref = twin;
  CHECK(pi.step(S(-1)) == ref.step(S(-1)));
  CHECK(pi.faults() == Fault::none);
}

TEMPLATE_TEST_CASE("PiActuator: the linear stage against closed-form step responses", "[sim][pi]", float, double) {
  using S = TestType;
  const double T = 1e-4, g = 2.5;
  PrandtlIshlinskiiParams<S, 8> linear{.operators = 0, .linear_weight = S(g)};  // H(u) = 2.5 u
  SECTION("second order, ζ = 0.3, 500 Hz: g (1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t))") {
    auto act = made(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(T), .natural_frequency_hz = 500,
                                            .damping = S(0.3)}));
    const double wn = 2 * std::numbers::pi * 500, z = 0.3, wd = wn * std::sqrt(1 - z * z);
    for (int k = 0; k < 200; ++k) {
      const double t = (k + 1) * T;  // y at the END of the period
      const double expect = g * (1 - std::exp(-z * wn * t) * (std::cos(wd * t) + z / std::sqrt(1 - z * z) * std::sin(wd * t)));
      CHECK(act.step(S(1)) == Approx(expect).margin(tol<S>(1e-11, 2e-5)));
    }
  }
  SECTION("second order, critically damped: g (1 − (1 + ωt) e^{−ωt})") {
    auto act = made(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(T), .natural_frequency_hz = 300,
                                            .damping = S(1)}));
    const double wn = 2 * std::numbers::pi * 300;
    for (int k = 0; k < 200; ++k) {
      const double t = (k + 1) * T;
      CHECK(act.step(S(1)) == Approx(g * (1 - (1 + wn * t) * std::exp(-wn * t))).margin(tol<S>(1e-11, 2e-5)));
    }
  }
  SECTION("first order, τ = 2 ms: g (1 − e^{−t/τ}), then unity DC gain") {
    auto act = made(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(T), .time_constant = S(2e-3)}));
    for (int k = 0; k < 100; ++k)
      CHECK(act.step(S(1)) == Approx(g * (1 - std::exp(-(k + 1) * T / 2e-3))).margin(tol<S>(1e-12, 2e-6)));
    for (int k = 0; k < 2000; ++k) (void)act.step(S(1));
    CHECK(act.output() == Approx(g).margin(tol<S>(1e-9, 1e-5)));
  }
  SECTION("no stage: the hysteresis itself; reset restores the start") {
    auto act = made(PiActuator<S, 8>::make({.hysteresis = janaideh<S>(), .sample_time = S(T)}));
    auto pi = made(PrandtlIshlinskii<S, 8>::make(janaideh<S>()));
    for (int k = 0; k < 500; ++k) {
      const S u = S(4 * std::sin(k * 0.05));
      CHECK(act.step(u) == pi.step(u));
    }
    act.reset();
    pi.reset();
    CHECK(act.step(S(1)) == pi.step(S(1)));
  }
  SECTION("refusals") {
    CHECK(mentions(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(0)}).error(), "sample_time"));
    CHECK(mentions(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(T), .natural_frequency_hz = 100,
                                           .time_constant = S(1e-3)})
                       .error(),
                   "both set"));
    CHECK(mentions(PiActuator<S, 8>::make({.hysteresis = linear, .sample_time = S(T), .natural_frequency_hz = 100,
                                           .damping = S(0)})
                       .error(),
                   "damping"));
    auto bad = linear;
    bad.operators = -1;
    CHECK(mentions(PiActuator<S, 8>::make({.hysteresis = bad, .sample_time = S(T)}).error(), "operators"));
  }
}

TEST_CASE("PI: step() of the model, the inverse and the actuator never allocate", "[sim][pi]") {
  auto p = janaideh<double>();
  p.output_polynomial = {0, 1, 0.03};
  p.domain_lo = -15;
  p.domain_hi = 15;
  auto pi = made(PrandtlIshlinskii<double, 8>::make(p));
  auto inv = made(PrandtlIshlinskiiInverse<double, 8>::make(p));
  auto act = made(PiActuator<double, 8>::make({.hysteresis = p, .sample_time = 1e-4, .natural_frequency_hz = 800,
                                               .damping = 0.5}));
  double sink = 0;
  magctl::test::start_counting_allocations();
  for (int k = 0; k < 1000; ++k) {
    const double v = k % 97 == 0 ? std::numeric_limits<double>::quiet_NaN() : 4 * std::sin(k * 0.02);
    sink += pi.step(v) + inv.step(v) + act.step(v);
  }
  pi.reset();
  inv.reset();
  act.reset();
  const long counted = magctl::test::stop_counting_allocations();
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(counted == 0);
  // The counter does count (a positive control).
  magctl::test::start_counting_allocations();
  auto* probe = new std::vector<double>(100, sink);
  // Keep the probe's allocation: clang elides an unused new/delete pair (allowed since C++14).
  asm volatile("" : : "g"(probe) : "memory");
  const long control = magctl::test::stop_counting_allocations();
  CHECK(control > 0);
  delete probe;
#else
  (void)counted;
  (void)sink;
#endif
}
