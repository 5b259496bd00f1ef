// sim/dead_zone_pi.hpp and fit_dead_zone_pi (sim/pi_fit.hpp): the PI with dead-zone output
// (Kuhnen 2003), its closed-form inverse, and its fit. Oracles: a hand-computed inverse of a
// three-segment output map; round trips of a model against its inverse; a synthetic
// shape-memory-alloy-like record from an independent formula (a continuum of plays through a
// smooth dead zone that saturates, written out below), against which the classical and the
// modified PI are measured too.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "magctl/control/compensated.hpp"
#include "magctl/sim/dead_zone_pi.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/pi_fit.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

static_assert(HysteresisInverse<DeadZonePiInverse<double, 8, 4>>);
static_assert(HysteresisInverse<DeadZonePiInverse<float, 16, 24>>);

namespace {

// Al Janaideh's seven plays (docs/hysteresis.md) and an output map of three segments: slope 1
// on [−1, 2], 1 + 3 = 4 beyond 2, 1 + 0.5 = 1.5 below −1; output offset 0.25.
template <class S>
DeadZonePiParams<S, 8, 4> example() {
  DeadZonePiParams<S, 8, 4> p{};
  p.pi = {.thresholds = {S(0), S(0.45), S(0.9), S(1.35), S(1.8), S(2.25), S(2.7)},
          .weights = {S(0.72), S(0.6), S(0.48), S(0.36), S(0.24), S(0.12), S(0.012)},
          .operators = 7};
  p.dead_zone_thresholds = {S(-1), S(2)};
  p.dead_zone_weights = {S(0.5), S(3)};
  p.dead_zones = 2;
  p.dead_zone_linear_weight = S(1);
  p.output_offset = S(0.25);
  return p;
}

// ---- The synthetic shape-memory-alloy-like record --------------------------------------------
// Input (normalised drive, −1 … 1), piecewise linear at 1/400 per sample: the virgin ramp
// 0 → 1, two major loops 1 → −1 → 1, then 8 first-order reversal curves 1 → a_k → 1,
// a_k = 1 − 2k/9 (k = 1 … 8).
std::vector<double> sma_input() {
  std::vector<double> v;
  double at = 0;
  const auto sweep = [&](double to) {
    const int n = int(std::lround(std::abs(to - at) * 400));
    for (int i = 1; i <= n; ++i) v.push_back(at + (to - at) * double(i) / double(n));
    at = to;
  };
  sweep(1);
  for (int k = 0; k < 2; ++k) {
    sweep(-1);
    sweep(1);
  }
  for (int k = 1; k <= 8; ++k) {
    sweep(1 - 2.0 * k / 9);
    sweep(1);
  }
  return v;
}

// Hysteresis: a continuum of plays, ξ = Σ_{i=1}^{120} ρ_i F_{r_i}[v] / Σ_i ρ_i (1 − r_i),
// r_i = (i − ½) · 0.005 (0 … 0.6), ρ_i = e^{−r_i/0.2}: the major loop's ξ reaches ±1 (a density
// no finite threshold list of the fit reproduces). Output: the smooth dead zone
//     y = Y tanh(softplus_κ(ξ − ξ0) / a),   softplus_κ(u) = κ ln(1 + e^{u/κ}),
// Y = 40 µm, ξ0 = 0.2, κ = 0.02, a = 0.45: flat (≈ 0) below ξ0, slope Y/a just above it,
// saturating towards Y. Starts virgin (every play at 0).
class SmaShape {
 public:
  SmaShape() {
    for (int i = 0; i < plays; ++i) {
      r_[std::size_t(i)] = (i + 0.5) * 0.005;
      rho_[std::size_t(i)] = std::exp(-r_[std::size_t(i)] / 0.2);
      norm_ += rho_[std::size_t(i)] * (1 - r_[std::size_t(i)]);  // ξ at v = 1 on the major loop
    }
  }
  double step(double v) {
    double xi = 0;
    for (int i = 0; i < plays; ++i) {
      auto& z = z_[std::size_t(i)];
      z = std::max(v - r_[std::size_t(i)], std::min(v + r_[std::size_t(i)], z));
      xi += rho_[std::size_t(i)] * z;
    }
    const double u = xi / norm_ - 0.2, kappa = 0.02;
    const double softplus = u > 0 ? u + kappa * std::log1p(std::exp(-u / kappa)) : kappa * std::log1p(std::exp(u / kappa));
    return 40 * std::tanh(softplus / 0.45);
  }

 private:
  static constexpr int plays = 120;
  std::array<double, plays> r_{}, rho_{}, z_{};
  double norm_ = 0;
};

std::vector<double> sma_output(const std::vector<double>& v) {
  SmaShape shape;
  std::vector<double> y;
  y.reserve(v.size());
  for (const double vk : v) y.push_back(shape.step(vk));
  return y;
}

std::vector<double> sma_thresholds() {
  std::vector<double> th;
  for (int j = 0; j < 10; ++j) th.push_back(0.06 * j);
  return th;
}

}  // namespace

TEMPLATE_TEST_CASE("Dead-zone PI: the output map and its inverse's weights by hand", "[sim][dead_zone_pi]", float,
                   double) {
  using S = TestType;
  auto model = made(DeadZonePi<S, 8, 4>::make(example<S>()));
  // s(x) = x + 0.5 min(x + 1, 0) + 3 max(x − 2, 0), plus 0.25.
  CHECK(model.output_map(S(0)) == S(0.25));
  CHECK(model.output_map(S(1.5)) == S(1.75));
  CHECK(model.output_map(S(3)) == S(0.25 + 3 + 3));
  CHECK(model.output_map(S(-3)) == S(0.25 - 3 - 1));
  CHECK(sim::detail::dead_zone(S(5), S(2)) == S(3));
  CHECK(sim::detail::dead_zone(S(1), S(2)) == S(0));
  CHECK(sim::detail::dead_zone(S(-5), S(-2)) == S(-3));
  CHECK(sim::detail::dead_zone(S(-1), S(-2)) == S(0));
  // Inverse: z' = s(z) = −1, 2; d'_0 = 1; d'(2) = −3/(4 · 1); d'(−1) = −0.5/(1.5 · 1).
  auto inv = made(DeadZonePiInverse<S, 8, 4>::make(example<S>()));
  REQUIRE(inv.dead_zone_thresholds().size() == 2);
  CHECK(inv.dead_zone_thresholds()[0] == S(-1));
  CHECK(inv.dead_zone_thresholds()[1] == S(2));
  CHECK(inv.dead_zone_linear_weight() == S(1));
  CHECK(inv.dead_zone_weights()[0] == Approx(-1.0 / 3).epsilon(tol<S>(1e-15, 1e-7)));
  CHECK(inv.dead_zone_weights()[1] == S(-0.75));
  // The PI part is Al Janaideh's inverse: p'_0 = 1/0.72.
  CHECK(inv.pi_inverse().linear_weight() == Approx(1 / 0.72).epsilon(tol<S>(1e-15, 1e-7)));
}

TEMPLATE_TEST_CASE("Dead-zone PI: model and inverse are exact round trips", "[sim][dead_zone_pi]", float, double) {
  using S = TestType;
  auto p = example<S>();
  p.pi.input_offset = S(0.3);
  auto model = made(DeadZonePi<S, 8, 4>::make(p));
  auto inv = made(DeadZonePiInverse<S, 8, 4>::make(p));
  double worst_v = 0, worst_y = 0, y_span = 0;
  for (int k = 0; k < 4000; ++k) {  // nested minor loops through all three segments
    const S v = S(4 * std::exp(-k / 1500.0) * std::sin(2 * std::numbers::pi * k / 200));
    const S y = model.step(v);
    y_span = std::max(y_span, std::abs(double(y)));
    worst_v = std::max(worst_v, std::abs(double(inv.step(y)) - double(v)));
  }
  model.reset();
  inv.reset();
  const S y0 = model.output();
  for (int k = 0; k < 4000; ++k) {
    const S yd = S(double(y0) + 12 * std::exp(-k / 2000.0) * std::sin(2 * std::numbers::pi * k / 250));
    worst_y = std::max(worst_y, std::abs(double(model.step(inv.step(yd))) - double(yd)));
    CHECK(inv.faults() == Fault::none);
  }
  INFO("max |H^-1(H(v)) - v| " << worst_v << ", max |H(H^-1(y)) - y| " << worst_y << " (|y| up to " << y_span << ")");
  CHECK(worst_v <= tol<S>(1e-12, 2e-5));
  CHECK(worst_y <= tol<S>(1e-12, 5e-5));
}

TEMPLATE_TEST_CASE("Dead-zone PI: bad parameters are refused naming the rule", "[sim][dead_zone_pi]", float, double) {
  using S = TestType;
  SECTION("an output map that turns down has no inverse") {
    auto p = example<S>();
    p.dead_zone_weights[1] = S(-1.5);  // slope beyond 2: 1 − 1.5
    CHECK(DeadZonePi<S, 8, 4>::make(p).ok());
    const auto r = DeadZonePiInverse<S, 8, 4>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "beyond dead_zone_thresholds[1] = 2"));
    p = example<S>();
    p.dead_zone_weights[0] = S(-1);  // slope below −1: 0
    CHECK(mentions(DeadZonePiInverse<S, 8, 4>::make(p).error(), "below dead_zone_thresholds[0] = -1"));
    p = example<S>();
    p.dead_zone_linear_weight = S(0);
    CHECK(mentions(DeadZonePiInverse<S, 8, 4>::make(p).error(), "dead_zone_linear_weight = 0"));
  }
  SECTION("the PI part's own rule") {
    auto p = example<S>();
    p.pi.weights[6] = S(-3);
    CHECK(mentions(DeadZonePiInverse<S, 8, 4>::make(p).error(), "the PI part: PrandtlIshlinskiiInverse"));
  }
  SECTION("thresholds: 0, out of order, too many; a polynomial on the PI") {
    auto p = example<S>();
    p.dead_zone_thresholds[0] = S(0);
    CHECK(mentions(DeadZonePi<S, 8, 4>::make(p).error(), "dead_zone_thresholds[0] = 0"));
    p = example<S>();
    p.dead_zone_thresholds = {S(2), S(-1)};
    CHECK(mentions(DeadZonePi<S, 8, 4>::make(p).error(), "strictly ascending"));
    p = example<S>();
    p.dead_zones = 5;
    CHECK(mentions(DeadZonePi<S, 8, 4>::make(p).error(), "MaxDeadZones"));
    p = example<S>();
    p.pi.output_polynomial[2] = S(0.1);
    CHECK(mentions(DeadZonePi<S, 8, 4>::make(p).error(), "pi.output_polynomial[2]"));
  }
}

TEMPLATE_TEST_CASE("Dead-zone PI: a non-finite input holds the output", "[sim][dead_zone_pi]", float, double) {
  using S = TestType;
  auto model = made(DeadZonePi<S, 8, 4>::make(example<S>()));
  auto inv = made(DeadZonePiInverse<S, 8, 4>::make(example<S>()));
  const S y = model.step(S(2.5));
  const S v = inv.step(y);
  CHECK(model.step(std::numeric_limits<S>::quiet_NaN()) == y);
  CHECK(model.faults() == Fault::non_finite_input);
  CHECK(inv.step(std::numeric_limits<S>::infinity()) == v);
  CHECK(inv.faults() == Fault::non_finite_input);
  CHECK(model.step(S(2.5)) == y);  // the state was left alone
  CHECK(inv.step(y) == v);
}

TEST_CASE("Dead-zone PI fit: the shape-memory-alloy-like record", "[sim][dead_zone_pi][pi_fit]") {
  const auto v = sma_input();
  const auto y = sma_output(v);
  const auto th = sma_thresholds();
  const std::span<const double> ths(th);
  const double ymin = *std::min_element(y.begin(), y.end()), ymax = *std::max_element(y.begin(), y.end());
  // The PI models the page compares: the classical one leaves a third of the half range; the
  // modified one's least-squares polynomial turns down over the PI's range at every degree.
  const auto classical = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths));
  const auto offset = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.output_offset = true}));
  CHECK(classical.rms_percent > 25);
  CHECK(offset.rms_percent > 25);
  for (int d = 2; d <= 5; ++d) {
    const auto modified = fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.polynomial_degree = d});
    INFO("degree " << d);
    REQUIRE_FALSE(modified.ok());
    CHECK(modified.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(modified.error(), "modified PI, degree-" + std::to_string(d) + " output polynomial"));
    CHECK(mentions(modified.error(), "does not increase over the PI's output range"));
  }
  const auto fit = made(fit_dead_zone_pi<double, 16, 24>(v, y, ths, {.dead_zones = 16}));
  const auto coarse = made(fit_dead_zone_pi<double, 16, 24>(v, y, ths, {.dead_zones = 8}));
  std::printf("dead_zone_pi_test (SMA-like record, %zu samples, y %.2f ... %.2f um): classical PI %.1f %%, + constant "
              "%.1f %%, dead-zone PI with 16 dead zones %.2f %% (%d alternations), with 8 %.2f %% RMS of the half range\n",
              v.size(), ymin, ymax, classical.rms_percent, offset.rms_percent, fit.rms_percent, fit.iterations,
              coarse.rms_percent);
  CHECK(fit.rms_percent <= 1.0);
  CHECK(coarse.rms_percent <= 4.0);
  CHECK(fit.first_stage_percent == Approx(offset.rms_percent).epsilon(1e-6));

  // The fitted model's inverse is exact: H(H⁻¹(y_d)) = y_d over the recorded range and beyond,
  // H⁻¹(H(v)) = v over the record.
  auto model = made(DeadZonePi<double, 16, 24>::make(fit.params));
  auto inverse = made(DeadZonePiInverse<double, 16, 24>::make(fit.params));
  double worst_y = 0, worst_v = 0;
  for (int k = 0; k < 8000; ++k) {  // −10 % … 110 % of the range, with decaying minor loops
    const double yd = ymin + (ymax - ymin) * (0.5 - 0.6 * std::exp(-k / 4000.0) * std::cos(2 * std::numbers::pi * k / 800));
    worst_y = std::max(worst_y, std::abs(model.step(inverse.step(yd)) - yd));
  }
  model.reset();
  inverse.reset();
  for (const double vk : v) worst_v = std::max(worst_v, std::abs(inverse.step(model.step(vk)) - vk));
  std::printf("dead_zone_pi_test (SMA-like record): max |H(H^-1(y_d)) - y_d| = %.1e um, max |H^-1(H(v)) - v| = %.1e\n",
              worst_y, worst_v);
  CHECK(worst_y <= 1e-9);
  CHECK(worst_v <= 1e-9);

  // Open loop on the generator itself: y_d from 5 % to 95 % of the range and back, then minor
  // loops (10 s at 400 samples per s; the first 1 s, the virgin rise, is not counted).
  SmaShape plant;
  inverse.reset();
  double se = 0, worst = 0;
  int counted = 0;
  for (int k = 0; k < 4000; ++k) {
    const double t = k / 400.0;
    const double yd =
        ymin + (ymax - ymin) * (0.5 - 0.45 * std::exp(-std::max(t - 4, 0.0) / 3) * std::cos(2 * std::numbers::pi * t / 2));
    const double e = plant.step(inverse.step(yd)) - yd;
    if (t >= 1) {
      se += e * e;
      worst = std::max(worst, std::abs(e));
      ++counted;
    }
  }
  const double open_loop = std::sqrt(se / counted);
  std::printf("dead_zone_pi_test (SMA-like generator, open loop through the fitted inverse): RMS %.3f um (%.2f %% of the "
              "half range), max %.3f um\n",
              open_loop, 100 * open_loop / (0.5 * (ymax - ymin)), worst);
  CHECK(open_loop <= 0.02 * 0.5 * (ymax - ymin));
}

TEST_CASE("Dead-zone PI fit: refusals name the model and the cause", "[sim][dead_zone_pi][pi_fit]") {
  const auto v = sma_input();
  auto y = sma_output(v);
  const auto th = sma_thresholds();
  const std::span<const double> ths(th);
  CHECK(mentions(fit_dead_zone_pi<double, 16, 8>(v, y, ths, {.dead_zones = 9}).error(), "MaxDeadZones"));
  CHECK(mentions(fit_dead_zone_pi<double, 16, 8>(v, y, ths, {.dead_zones = 8, .min_slope = 0}).error(), "min_slope"));
  // Output falling with the input: the first stage's weights are all 0.
  for (auto& yk : y) yk = -yk;
  const auto falling = fit_dead_zone_pi<double, 16, 8>(v, y, ths, {.dead_zones = 8});
  REQUIRE_FALSE(falling.ok());
  CHECK(mentions(falling.error(), "classical PI + constant"));
  CHECK(mentions(falling.error(), "all weights 0"));
  // A play that never moves: as fit_prandtl_ishlinskii, under this fit's name.
  std::vector<double> wide = th;
  wide.push_back(1.5);
  const auto still = fit_dead_zone_pi<double, 16, 8>(v, y, std::span<const double>(wide), {.dead_zones = 8});
  REQUIRE_FALSE(still.ok());
  CHECK(mentions(still.error(), "fit_dead_zone_pi: rank deficient: thresholds[10] = 1.5 never moves"));
}

// The Terfenol-D record of tests/sim/pi_fit_test.cpp (docs/hysteresis.md, "On the
// Jiles–Atherton Terfenol-D plant"): the dead-zone PI against the modified PI's figures there.
TEST_CASE("Dead-zone PI fit on the Jiles-Atherton plant", "[sim][dead_zone_pi][pi_fit][ja]") {
  const double T = 1.0 / 4000;
  auto ja = made(JilesAthertonActuator<double>::make(terfenol_actuator<double>(T)));
  const int n = 4 * 4000;
  std::vector<double> v(static_cast<std::size_t>(n)), y(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double t = k * T;
    v[std::size_t(k)] = 2 * (t < 2 ? 1.0 : std::exp(-(t - 2))) * std::sin(2 * std::numbers::pi * t);
    y[std::size_t(k)] = ja.step(v[std::size_t(k)]);
  }
  std::vector<double> th;
  for (int j = 0; j < 10; ++j) th.push_back(0.2 * j);
  const auto fit = made(fit_dead_zone_pi<double, 16, 24>(v, y, std::span<const double>(th)));
  // Open loop as there: y_d = A sin 2πt about the rest point, error from t = 1 s.
  const double A = 0.8 * std::min(*std::max_element(y.begin(), y.end()), -*std::min_element(y.begin(), y.end()));
  auto plant = made(JilesAthertonActuator<double>::make(terfenol_actuator<double>(T)));
  auto inverse = made(DeadZonePiInverse<double, 16, 24>::make(fit.params));
  double se = 0;
  int m = 0;
  for (int k = 0; k < n; ++k) {
    const double yd = A * std::sin(2 * std::numbers::pi * (k + 1) * T);
    const double e = plant.step(inverse.step(yd)) - yd;
    if (k >= 4000) {
      se += e * e;
      ++m;
    }
  }
  const double open_loop = std::sqrt(se / m);
  std::printf("dead_zone_pi_test (JA plant, +-2 V at 1 Hz): dead-zone PI with 16 dead zones %.1f %% RMS of the half "
              "range; open loop %.1f um at 1 Hz: %.2f um RMS\n",
              fit.rms_percent, A, open_loop);
  CHECK(fit.rms_percent < 6);
  CHECK(open_loop < 0.1 * A);
}
