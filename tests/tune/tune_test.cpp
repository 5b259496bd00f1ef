// tune/tune.hpp: the generic search over scenarios. The scenarios here are built so that the
// cost has a closed form: a static plant y(k+1) = g u(k) driven by a feed-forward controller
// u(k) = x r(k+1) (preview 1) tracks r with e(k) = (1 − g x) r(k), so over whole periods of a
// sine of amplitude A
//
//     RMS(e)/A = |1 − g x|/√2,   RMS(u) = |x| A/√2,
//
// and the optimum is x* = 1/g. Nothing here needs a model or a PID (tune/controllers.hpp has
// its own test).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <tuple>
#include <vector>

#include "magctl/sim/reference.hpp"
#include "magctl/tune/tune.hpp"
#include "support/check.hpp"

namespace {

using namespace magctl;

/// y(k+1) = g u(k), a Plant.
template <class S>
struct StaticGain {
  using scalar_type = S;
  S g = S(2);
  S y = S(0);
  S step(S u) noexcept { return y = g * u; }
  [[nodiscard]] S output() const noexcept { return y; }
  void reset() noexcept { y = S(0); }
};

/// y(k+1) = a y(k) + u(k) with a = 1.5: unstable open loop, diverges under feed-forward.
template <class S>
struct UnstablePlant {
  using scalar_type = S;
  S y = S(0);
  S step(S u) noexcept { return y = S(1.5) * y + u; }
  [[nodiscard]] S output() const noexcept { return y; }
  void reset() noexcept { y = S(0); }
};

/// u(k) = x r (the reference it is given, r(k + preview)).
template <class S>
struct Feedforward {
  using scalar_type = S;
  S x = S(0);
  S step(S r, S) noexcept { return x * r; }
  [[nodiscard]] Fault faults() const noexcept { return Fault::none; }
  void reset() noexcept {}
};

/// make_controller: refuses x < 0 (so that a refused candidate can be provoked).
template <class S>
magctl::Result<Feedforward<S>> make_feedforward(std::span<const double> x) {
  if (x[0] < 0) return make_error(ErrorCode::invalid_argument, "Feedforward: x = ", x[0], " must be >= 0");
  return Feedforward<S>{S(x[0])};
}

constexpr double fs = 4000, f0 = 50, amplitude = 20;  // 80 samples per period

/// A 20 µm 50 Hz sine sampled at 4 kHz.
template <class S>
magctl::Result<sim::Sine<S>> sine() {
  typename sim::Sine<S>::Params p;
  p.amplitude = S(amplitude);
  p.frequency_hz = S(f0);
  p.sample_time = S(1 / fs);
  return sim::Sine<S>::make(p);
}

/// The static-gain scenario: 420 samples, measured over samples 100 … 419 (4 whole periods).
template <class S>
auto gain_scenario(double g, double weight = 1.0, S u_limit = std::numeric_limits<S>::infinity()) {
  sim::LoopOptions<S> loop;
  loop.sample_time = S(1 / fs);
  loop.samples = 420;
  loop.preview = 1;
  loop.u_limit = u_limit;
  sim::MetricOptions<S> metrics;
  metrics.window.from_s = S(0.025) - S(0.25 / fs);  // from sample 100, robust to rounding of kT
  metrics.amplitude = S(amplitude);
  return tune::make_scenario(
      [g] { return StaticGain<S>{S(g), S(0)}; }, [] { return sine<S>(); }, loop, metrics, weight);
}

std::vector<double> v(double a) { return {a}; }

static_assert(Plant<StaticGain<double>> && Plant<UnstablePlant<float>>);
static_assert(Controller<Feedforward<double>> && Controller<Feedforward<float>>);

}  // namespace

TEMPLATE_TEST_CASE("evaluate: the cost of the static-gain loop is |1 - g x|/sqrt2 + effort and saturation terms",
                   "[tune]", float, double) {
  using S = TestType;
  const double tol = std::is_same_v<S, float> ? 2e-5 : 1e-10;
  const double g = 2;
  const auto sc = gain_scenario<S>(g);
  for (const double x : {0.0, 0.25, 0.5, 0.8}) {
    const std::vector<double> xv{x};
    auto ev = tune::evaluate(std::span<const double>(xv), make_feedforward<S>, sc);
    REQUIRE(ev.ok());
    REQUIRE(ev->scenarios.size() == 1);
    CHECK(ev->scenarios[0].samples == 320);
    CHECK(ev->cost == Approx(std::abs(1 - g * x) / std::numbers::sqrt2).margin(tol));
    CHECK(ev->scenarios[0].control_rms == Approx(x * amplitude / std::numbers::sqrt2).epsilon(1e-5).margin(tol));
  }
  // Effort and saturation: u = x r clamped at L; the fraction of samples with |x r(k)| > L is
  // counted here from the sine itself, RMS(u) from the clamped values.
  const double x = 0.5, limit = 7, rho_u = 0.01, rho_sat = 0.3;
  const auto sat = gain_scenario<S>(g, 1.0, S(limit));
  tune::Options o;
  o.effort_weight = rho_u;
  o.saturation_penalty = rho_sat;
  const std::vector<double> xv{x};
  auto ev = tune::evaluate(std::span<const double>(xv), make_feedforward<S>, sat, o);
  REQUIRE(ev.ok());
  double se = 0, su = 0;
  int clipped = 0;
  for (int k = 100; k < 420; ++k) {  // y(k) = g u(k−1), u(k−1) = clamp(x r(k)); u(k) = clamp(x r(k+1))
    const double r = amplitude * std::sin(2 * std::numbers::pi * f0 * k / fs);
    const double u_prev = std::clamp(x * amplitude * std::sin(2 * std::numbers::pi * f0 * k / fs), -limit, limit);
    const double u_now = std::clamp(x * amplitude * std::sin(2 * std::numbers::pi * f0 * (k + 1) / fs), -limit, limit);
    se += (r - g * u_prev) * (r - g * u_prev);
    su += u_now * u_now;
    if (std::abs(x * amplitude * std::sin(2 * std::numbers::pi * f0 * (k + 1) / fs)) > limit) ++clipped;
  }
  const double expected = std::sqrt(se / 320) / amplitude + rho_u * std::sqrt(su / 320) + rho_sat * clipped / 320.0;
  CHECK(clipped > 0);
  CHECK(ev->scenarios[0].saturated_fraction == Approx(clipped / 320.0).margin(1e-12));
  CHECK(ev->cost == Approx(expected).epsilon(std::is_same_v<S, float> ? 1e-5 : 1e-10));
}

TEST_CASE("evaluate: several scenarios cost the weighted sum of their single runs", "[tune]") {
  const auto a = gain_scenario<double>(2, 1.0), b = gain_scenario<double>(0.5, 1.0);
  const auto a3 = gain_scenario<double>(2, 3.0), b_half = gain_scenario<double>(0.5, 0.5);
  const std::vector<double> x{0.7};
  tune::Options o;
  o.effort_weight = 0.02;
  const auto ja = tune::evaluate(std::span<const double>(x), make_feedforward<double>, a, o);
  const auto jb = tune::evaluate(std::span<const double>(x), make_feedforward<double>, b, o);
  const auto both = tune::evaluate(std::span<const double>(x), make_feedforward<double>, std::tuple(a3, b_half), o);
  REQUIRE((ja.ok() && jb.ok() && both.ok()));
  CHECK(both->scenarios.size() == 2);
  CHECK(both->cost == Approx(3 * ja->cost + 0.5 * jb->cost).epsilon(1e-14));
  // A range of scenarios of one type: the same sum.
  const std::vector<std::remove_const_t<decltype(a)>> range{a3, gain_scenario<double>(2, 0.25)};
  const auto r = tune::evaluate(std::span<const double>(x), make_feedforward<double>, range, o);
  REQUIRE(r.ok());
  CHECK(r->cost == Approx(3.25 * ja->cost).epsilon(1e-14));
}

TEST_CASE("evaluate: a refused or diverging candidate costs the failure cost, never NaN", "[tune]") {
  tune::Options o;
  o.failure_cost = 1e4;
  const auto a = gain_scenario<double>(2, 2.0), b = gain_scenario<double>(1, 0.5);
  auto refused = tune::evaluate(std::span<const double>(v(-1)), make_feedforward<double>, std::tuple(a, b), o);
  REQUIRE(refused.ok());
  CHECK_FALSE(refused->valid);
  CHECK(refused->cost == 1e4 * 2.5);

  sim::LoopOptions<double> loop;
  loop.sample_time = 1 / fs;
  loop.samples = 420;
  loop.divergence_bound = 1e3;
  const auto unstable = tune::make_scenario([] { return UnstablePlant<double>{}; }, [] { return sine<double>(); }, loop,
                                            sim::MetricOptions<double>{}, 3.0);
  auto diverged = tune::evaluate(std::span<const double>(v(1)), make_feedforward<double>, std::tuple(a, unstable), o);
  REQUIRE(diverged.ok());
  REQUIRE(diverged->scenarios.size() == 2);
  CHECK(diverged->scenarios[1].diverged);
  CHECK(diverged->scenarios[1].cost == 3e4);
  CHECK(std::isfinite(diverged->cost));
  CHECK(diverged->cost == Approx(3e4 + 2 * std::abs(1 - 2 * 1.0) / std::numbers::sqrt2));
}

TEST_CASE("tune: finds x* = 1/g, every evaluation inside the bounds, history is best-so-far", "[tune]") {
  const double g = 2.5;
  const auto sc = gain_scenario<double>(g);
  std::vector<double> seen;
  for (const auto alg : {tune::Algorithm::sbplx, tune::Algorithm::bobyqa, tune::Algorithm::cobyla}) {
    INFO("algorithm " << static_cast<int>(alg));
    seen.clear();
    tune::Options o;
    o.algorithm = alg;
    o.max_evaluations = 150;
    o.xtol_rel = 1e-7;
    o.progress = [&seen](const tune::Progress& p) {
      seen.push_back(p.x[0]);
      return true;
    };
    const std::vector<double> x0{0.05}, lo{0.0}, hi{2.0};
    auto r = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
    REQUIRE(r.ok());
    CHECK(r->x[0] == Approx(1 / g).margin(1e-4));
    CHECK(r->start_cost == Approx((1 - g * 0.05) / std::numbers::sqrt2).epsilon(1e-12));
    CHECK(r->cost < 1e-4);
    REQUIRE(r->evaluations >= 2);
    CHECK(r->evaluations <= 150);
    CHECK(r->history.size() == std::size_t(r->evaluations));
    CHECK(seen.size() == std::size_t(r->evaluations));
    for (const double x : seen) {
      CHECK(x >= 0.0);
      CHECK(x <= 2.0);
    }
    for (std::size_t i = 1; i < r->history.size(); ++i) CHECK(r->history[i] <= r->history[i - 1]);
    CHECK(r->history.back() == r->cost);
    CHECK(r->history.front() <= r->start_cost);
  }
}

TEST_CASE("tune: bit-identical results for the same inputs and seed", "[tune]") {
  const auto sc = gain_scenario<double>(1.7);
  tune::Options o;
  o.max_evaluations = 60;
  o.effort_weight = 0.003;
  o.seed = 42;
  const std::vector<double> x0{0.1}, lo{0.0}, hi{3.0};
  auto r1 = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
  auto r2 = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
  REQUIRE((r1.ok() && r2.ok()));
  CHECK(r1->x == r2->x);
  CHECK(r1->history == r2->history);
  CHECK(r1->cost == r2->cost);
  CHECK(r1->evaluations == r2->evaluations);
}

TEST_CASE("tune: stops at max_evaluations, or when the progress callback says so", "[tune]") {
  const auto sc = gain_scenario<double>(2);
  const std::vector<double> x0{0.1}, lo{0.0}, hi{3.0};
  tune::Options o;
  o.max_evaluations = 7;
  o.xtol_rel = 1e-12;
  auto r = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
  REQUIRE(r.ok());
  CHECK(r->evaluations == 7);
  CHECK(r->stop == tune::Stop::max_evaluations);
  // A loose step tolerance ends the 1-D search long before 1000 evaluations.
  o.max_evaluations = 1000;
  o.xtol_rel = 1e-3;
  for (const auto alg : {tune::Algorithm::sbplx, tune::Algorithm::bobyqa, tune::Algorithm::cobyla}) {
    o.algorithm = alg;
    r = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
    REQUIRE(r.ok());
    INFO("algorithm " << static_cast<int>(alg) << ": " << r->evaluations << " evaluations");
    CHECK(r->stop == tune::Stop::xtol_reached);
    CHECK(r->evaluations < 200);
    CHECK(r->x[0] == Approx(0.5).margin(3 * 1e-3 * 3.0));  // x* = 1/g, within a few tolerances of the range 3
  }
  o.algorithm = tune::Algorithm::sbplx;
  o.max_evaluations = 100;
  o.progress = [](const tune::Progress& p) { return p.evaluation < 4; };
  r = tune::tune(x0, lo, hi, make_feedforward<double>, sc, o);
  REQUIRE(r.ok());
  CHECK(r->evaluations == 4);
  CHECK(r->stop == tune::Stop::stopped_by_callback);
}

TEST_CASE("tune: bad bounds, starts and options are refused, naming the index", "[tune]") {
  const auto sc = gain_scenario<double>(2);
  const auto run = [&](std::vector<double> x0, std::vector<double> lo, std::vector<double> hi) {
    return tune::tune(x0, lo, hi, make_feedforward<double>, sc);
  };
  auto r = run({0.1, 0.2}, {0.0, 0.3}, {1.0, 0.3});
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::invalid_argument);
  CHECK_THAT(std::string(r.error().what()), Catch::Contains("parameter 1") && Catch::Contains("lower < upper"));
  r = run({0.1}, {0.0}, {std::numeric_limits<double>::infinity()});
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
  CHECK_THAT(std::string(r.error().what()), Catch::Contains("parameter 0"));
  r = run({0.1, 5.0}, {0.0, 0.0}, {1.0, 1.0});
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(std::string(r.error().what()), Catch::Contains("x0[1] = 5") && Catch::Contains("outside"));
  r = run({0.1}, {0.0, 0.0}, {1.0});
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::size_mismatch);
  r = run({}, {}, {});
  CHECK(r.error().code == ErrorCode::size_mismatch);
  // make_controller refuses the start (x < 0 inside bounds that allow it).
  r = run({-0.5}, {-1.0}, {1.0});
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(std::string(r.error().what()), Catch::Contains("refused the start") && Catch::Contains("must be >= 0"));
  tune::Options o;
  const std::vector<double> x0{0.1}, lo{0.0}, hi{1.0};
  // Scenario weights: finite, >= 0, not all 0.
  auto w = tune::tune(x0, lo, hi, make_feedforward<double>, std::tuple(sc, gain_scenario<double>(2, -1.0)), o);
  REQUIRE_FALSE(w.ok());
  CHECK_THAT(std::string(w.error().what()), Catch::Contains("scenario 1's weight"));
  w = tune::tune(x0, lo, hi, make_feedforward<double>, gain_scenario<double>(2, 0.0), o);
  REQUIRE_FALSE(w.ok());
  CHECK_THAT(std::string(w.error().what()), Catch::Contains("total weight 0"));
  using Sc = std::remove_const_t<decltype(sc)>;
  w = tune::tune(x0, lo, hi, make_feedforward<double>, std::vector<Sc>{}, o);
  CHECK_FALSE(w.ok());
  o.max_evaluations = 0;
  CHECK_THAT(std::string(tune::tune(x0, lo, hi, make_feedforward<double>, sc, o).error().what()),
             Catch::Contains("max_evaluations"));
}

TEST_CASE("tune: the stability check refuses an unstable start and fences candidates off", "[tune]") {
  const auto sc = gain_scenario<double>(2);  // optimum x* = 0.5
  const std::vector<double> lo{0.0}, hi{2.0};
  // "Closed-loop radius" 2x: stable for x < 0.5 only, so the search must stay below x*.
  const auto radius = [](std::span<const double> x) { return 2 * x[0]; };
  const std::vector<double> bad{0.6};
  auto r = tune::tune(bad, lo, hi, make_feedforward<double>, sc, {}, radius);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  CHECK_THAT(std::string(r.error().what()), Catch::Contains("spectral radius 1.2"));
  std::vector<double> seen;
  tune::Options o;
  o.max_evaluations = 80;
  const std::vector<double> good{0.1};
  auto ok = tune::tune(good, lo, hi, make_feedforward<double>, sc, o, radius);
  REQUIRE(ok.ok());
  CHECK(ok->x[0] < 0.5);
  CHECK(ok->x[0] > 0.45);
  const std::vector<double> beyond{0.7};
  auto ev = tune::evaluate(std::span<const double>(beyond), make_feedforward<double>, sc, o, radius);
  REQUIRE(ev.ok());
  CHECK_FALSE(ev->stable);
  CHECK(ev->closed_loop_radius == 1.4);
  CHECK(ev->cost == o.failure_cost);
}
