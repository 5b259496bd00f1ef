#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "control/smc_fixture.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/concepts.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_constant;
using magctl::test::mentions;
using smc_test::reference;

namespace {

/// A law that wants x̂(k|k): u = (r − C x̂(k|k) ...) — used to exercise the construction checks.
template <class S, int N>
struct CurrentEstimateLaw {
  using scalar_type = S;
  static constexpr int state_dim = N;
  static constexpr bool needs_current_estimate = true;
  S step(const LawContext<S, N>& ctx) noexcept { return ctx.estimate.sum() * S(0); }
  [[nodiscard]] int horizon() const noexcept { return 0; }
  void reset() noexcept {}
};

template <class S>
using Obs2 = LuenbergerObserver<S, 2>;

static_assert(ControlLaw<SlidingModeLaw<float, 2>>);
static_assert(ControlLaw<VariableGainSlidingModeLaw<double, 2>>);
static_assert(ControlLaw<SuperTwistingLaw<float, 5>>);
static_assert(Controller<ObserverController<Obs2<double>, SlidingModeLaw<double, 2>>>);
static_assert(Controller<ObserverController<Obs2<float>, SlidingModeLaw<float, 2>>>);
static_assert(Controller<ObserverController<Obs2<float>, VariableGainSlidingModeLaw<float, 2>>>);
static_assert(Controller<ObserverController<Obs2<double>, SuperTwistingLaw<double, 2>>>);
static_assert(Controller<ObserverController<Obs2<double>, CurrentEstimateLaw<double, 2>, Sampling::measure_first>>);
// The limiter is part of the type: amplitude only unless a rate is given.
static_assert(std::is_same_v<ObserverController<Obs2<float>, SlidingModeLaw<float, 2>>::limiter_type,
                             AmplitudeLimiter<float>>);
static_assert(ObserverController<Obs2<float>, SlidingModeLaw<float, 2>>::max_horizon == 0);

template <class S>
S eps() {
  return std::numeric_limits<S>::epsilon();
}

/// Pure equivalent control: the sliding-mode law with K = 0.
template <class S, int N>
SlidingModeLaw<S, N> pure_ueq(const DiscreteStateSpace<S, N, 1, 1>& model) {
  SlidingModeParams<S> p;
  p.switching.gain = S(0);
  return SlidingModeLaw<S, N>::make(model, p).value();
}

/// Σ_k ‖(A − L C)^k‖∞ (k < 200000): how much the estimation error amplifies rounding.
template <class S>
double error_gain(const DiscreteStateSpace<S, 2>& m, const Vec<S, 2>& L) {
  const Mat<double, 2, 2> F = m.A().template cast<double>() - L.template cast<double>() * m.C().template cast<double>();
  Mat<double, 2, 2> P = Mat<double, 2, 2>::Identity();
  double sum = 0;
  for (int k = 0; k < 200000; ++k) {
    sum += P.cwiseAbs().rowwise().sum().maxCoeff();
    P = (P * F).eval();
  }
  return sum;
}

}  // namespace

TEMPLATE_TEST_CASE("Pure equivalent control on the perfect model tracks to rounding once the observer has converged",
                   "[control][observer_controller][thesis]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const double amp = smc_test::amplitude_um;
  const double ulp = double(eps<S>()) * amp;

  SECTION("fast observer, plant started away from the estimate") {
    auto obs = Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value();
    auto c = make_observer_controller(obs, pure_ueq(model), smc_test::mou::command_limits<S>()).value();
    auto plant = DiscretePlant<S, 2>::make(model, Vec<S, 2>(S(0.8), S(-0.5))).value();
    double early = 0, late = 0;
    smc_test::run_command_first(c, plant, 4000, [&](const smc_test::Sample<S>& sm) {
      const double e = std::abs(double(sm.r) - double(sm.y));
      if (sm.k < 5) early = std::max(early, e);
      if (sm.k >= 200) late = std::max(late, e);  // (0.6)^200: the initial error is gone
      CHECK(std::abs(double(sm.u)) <= 4.0);
    });
    std::printf("observer_controller_test: pure Ueq, fast observer: max |e| = %.3g um = %.1f ulp x amplitude (%s)\n",
                late, late / ulp, std::is_same_v<S, float> ? "float" : "double");
    CHECK(early > 1e3 * ulp);  // the plant's initial state is seen before the observer converges
    CHECK(late <= 300 * ulp);
  }

  SECTION("the thesis's observer (s = -5, -5), plant and observer at rest") {
    const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
    auto obs = Obs2<S>::make(model, L).value();
    auto c = make_observer_controller(obs, pure_ueq(model), smc_test::mou::command_limits<S>()).value();
    auto plant = DiscretePlant<S, 2>::make(model).value();
    double worst = 0, xmax = 0;
    smc_test::run_command_first(c, plant, 8000, [&](const smc_test::Sample<S>& sm) {
      worst = std::max(worst, std::abs(double(sm.r) - double(sm.y)));
      xmax = std::max(xmax, double(plant.state().cwiseAbs().maxCoeff()));
    });
    // The estimation error is driven only by rounding (≈ a few ε‖x‖ per step) and amplified by
    // Σ‖(A − LC)^k‖ ≈ 1/(1 − z)² with z = e^{−5T} = 0.99875: a bound, not an estimate.
    const double bound = 4 * double(eps<S>()) * xmax * error_gain(model, L) * double(model.C().cwiseAbs().sum());
    std::printf("observer_controller_test: pure Ueq, thesis observer: max |e| = %.3g um = %.0f ulp x amplitude, "
                "rounding bound %.3g (%s)\n",
                worst, worst / ulp, bound, std::is_same_v<S, float> ? "float" : "double");
    CHECK(worst <= bound);
    CHECK(worst <= 1e5 * ulp);
  }
}

TEMPLATE_TEST_CASE("D = 0 with dead time: the rho-step-ahead inverse tracks with a rho-sample preview",
                   "[control][observer_controller][thesis]", float, double) {
  using S = TestType;
  const auto model = smc_test::mou::faithful_state_space<S>();  // 5 states, D = 0, ρ = 3
  // The 5-state observability matrix is too ill-conditioned for a design in float (κ > 1/√ε):
  // design in double, as an offline step would, and run the observer in S.
  std::array<std::complex<double>, 5> z{};
  for (int i = 0; i < 5; ++i) z[static_cast<std::size_t>(i)] = std::complex<double>(0.4 + 0.05 * i, 0);
  const Vec<S, 5> gain =
      place_observer_poles<double, 5>(smc_test::mou::faithful_state_space<double>(), z).value().template cast<S>();
  auto obs = LuenbergerObserver<S, 5>::make(model, gain).value();
  auto c = make_observer_controller<Sampling::command_first, 8>(obs, pure_ueq(model), smc_test::mou::command_limits<S>())
               .value();
  REQUIRE(c.horizon() == 3);
  Vec<S, 5> x0;
  x0 << S(1), S(-1), S(0.2), S(0.1), S(-0.1);
  auto plant = DiscretePlant<S, 5>::make(model, x0).value();
  double late = 0;
  smc_test::run_command_first(c, plant, 4000, [&](const smc_test::Sample<S>& sm) {
    if (sm.k >= 400) late = std::max(late, std::abs(double(sm.r) - double(sm.y)));
  });
  CHECK(late <= 300 * double(eps<S>()) * smc_test::amplitude_um);

  // Too small a MaxHorizon is refused at construction.
  auto small = make_observer_controller<Sampling::command_first, 2>(obs, pure_ueq(model));
  REQUIRE_FALSE(small.ok());
  CHECK(mentions(small.error(), "horizon h = 3"));
  // H = h is enough (the ring holds h + 2 references).
  CHECK(make_observer_controller<Sampling::command_first, 3>(obs, pure_ueq(model)).ok());
}

TEMPLATE_TEST_CASE("A D = 0 model with the default MaxHorizon = 0 is refused, and the message says how to raise it",
                   "[control][observer_controller]", float, double) {
  using S = TestType;
  // D = 0 makes the equivalent control a ρ-step-ahead inverse: h = ρ ≥ 1 samples of preview,
  // which the default controller (MaxHorizon = 0: no reference ring) cannot hold.
  const auto full = smc_test::thesis_model<S>();
  const auto model = DiscreteStateSpace<S, 2>::make(full.A(), full.B(), full.C(), Mat<S, 1, 1>::Zero(),
                                                    full.sample_time())
                         .value();  // relative degree 1
  const auto faithful = smc_test::mou::faithful_state_space<S>();  // relative degree 3
  auto obs = Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value();
  std::array<std::complex<double>, 5> z{};
  for (int i = 0; i < 5; ++i) z[static_cast<std::size_t>(i)] = std::complex<double>(0.4 + 0.05 * i, 0);
  auto obs5 = LuenbergerObserver<S, 5>::make(
                  faithful, place_observer_poles<double, 5>(smc_test::mou::faithful_state_space<double>(), z)
                                .value()
                                .template cast<S>())
                  .value();

  auto refused = [](auto made, int h) {
    REQUIRE_FALSE(made.ok());
    const Error& e = made.error();
    INFO(e.what());
    CHECK(e.code == ErrorCode::invalid_argument);
    CHECK(mentions(e, "horizon h = " + std::to_string(h)));
    CHECK(mentions(e, "exceeds MaxHorizon = 0"));
    CHECK(mentions(e, "make_observer_controller<Sampling::command_first, H>"));  // how to raise it
    CHECK(mentions(e, "H >= h"));
  };
  refused(make_observer_controller(obs, pure_ueq(model)), 1);
  refused(make_observer_controller(obs, pure_ueq(model), smc_test::mou::command_limits<S>()), 1);
  refused(make_observer_controller(obs, pure_ueq(model), smc_test::mou::command_limits<S>(), S(0.5)), 1);
  refused(make_observer_controller(obs5, pure_ueq(faithful), smc_test::mou::command_limits<S>()), 3);
  refused(make_observer_controller<Sampling::measure_first>(obs, pure_ueq(model)), 1);
  // Raised as the message says, the same parts compose.
  CHECK(make_observer_controller<Sampling::command_first, 1>(obs, pure_ueq(model)).ok());
  CHECK(make_observer_controller<Sampling::measure_first, 1>(obs, pure_ueq(model)).ok());
  CHECK(make_observer_controller<Sampling::command_first, 3>(obs5, pure_ueq(faithful)).ok());
  // A D ≠ 0 model (h = 0) needs no preview: the default composes.
  CHECK(make_observer_controller(Obs2<S>::make(full, smc_test::fast_observer_gain(full)).value(), pure_ueq(full)).ok());
}

TEMPLATE_TEST_CASE("measure_first with D = 0 and a current-form observer", "[control][observer_controller]", float,
                   double) {
  using S = TestType;
  // The thesis model without its feedthrough: y = C x, C B = 2.15 ≠ 0 (relative degree 1).
  const auto full = smc_test::thesis_model<S>();
  const Mat<S, 1, 1> zero = Mat<S, 1, 1>::Zero();
  const auto model = DiscreteStateSpace<S, 2>::make(full.A(), full.B(), full.C(), zero, full.sample_time()).value();
  const std::array<std::complex<S>, 2> z{std::complex<S>(S(0.5), S(0)), std::complex<S>(S(0.6), S(0))};
  for_each_constant<ObserverForm::current, ObserverForm::predictor>([&](auto observer_form) {
    constexpr ObserverForm form = decltype(observer_form)::value;
    auto obs = LuenbergerObserver<S, 2, form>::make(model, place_observer_poles<S, 2>(model, z, form).value()).value();
    // Without its feedthrough the model has far less gain at 50 Hz: the 30 µm sine needs
    // ≈ 5.7 V, so this protocol test runs without the ±4 V limits. Relative degree 1: h = 1.
    auto c = make_observer_controller<Sampling::measure_first, 1>(obs, pure_ueq(model)).value();
    REQUIRE(c.horizon() == 1);
    auto plant = DiscretePlant<S, 2>::make(model, Vec<S, 2>(S(0.3), S(0.1))).value();
    double late = 0;
    for (long k = 0; k < 3000; ++k) {
      const S y = model.C().row(0).dot(plant.state());  // y(k) = C x(k), read before u(k)
      const S u = c.step(S(reference(k + 1)), y);
      const S y_out = plant.step(u);
      if (k >= 200) late = std::max(late, std::abs(reference(k) - double(y_out)));
    }
    INFO("form = " << to_string(form));
    CHECK(late <= 300 * double(eps<S>()) * smc_test::amplitude_um);
  });

  // measure_first refuses D ≠ 0 (an algebraic loop), a current-estimate law needs a current form.
  auto obs_full = Obs2<S>::make(full, smc_test::fast_observer_gain(full)).value();
  auto loop = make_observer_controller<Sampling::measure_first>(obs_full, pure_ueq(full));
  REQUIRE_FALSE(loop.ok());
  CHECK(loop.error().code == ErrorCode::invalid_argument);
  CHECK(mentions(loop.error(), "algebraic loop"));
  auto pred = Obs2<S>::make(model, place_observer_poles<S, 2>(model, z).value()).value();
  auto need = make_observer_controller<Sampling::measure_first>(pred, CurrentEstimateLaw<S, 2>{});
  REQUIRE_FALSE(need.ok());
  CHECK(mentions(need.error(), "ObserverForm::current"));
  auto cur = LuenbergerObserver<S, 2, ObserverForm::current>::make(
                 model, place_observer_poles<S, 2>(model, z, ObserverForm::current).value())
                 .value();
  CHECK(make_observer_controller<Sampling::measure_first>(cur, CurrentEstimateLaw<S, 2>{}).ok());
}

TEMPLATE_TEST_CASE("The observer is advanced with the limited command actually applied", "[control][observer_controller]",
                   float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
  SlidingModeParams<S> p;
  p.switching.gain = S(9.5);  // the thesis's experimental gain: clips at ±4 V most of the time
  auto c = make_observer_controller(Obs2<S>::make(model, L).value(), SlidingModeLaw<S, 2>::make(model, p).value(),
                                    smc_test::mou::command_limits<S>())
               .value();
  auto twin = Obs2<S>::make(model, L).value();  // fed by hand with what the plant saw
  auto plant = DiscretePlant<S, 2>::make(model).value();
  S y = plant.output();
  S u_prev = S(0);
  int clipped = 0;
  for (long k = 0; k < 2000; ++k) {
    const S u = c.step(S(reference(k)), y);
    if (k > 0) twin.step(u_prev, y);
    REQUIRE(c.observer().prediction() == twin.prediction());
    CHECK(std::abs(u) <= S(4));
    if (has(c.faults(), Fault::saturated)) {
      ++clipped;
      CHECK(std::abs(c.request()) > S(4));
    }
    y = plant.step(u);
    u_prev = u;
  }
  CHECK(clipped > 100);
}

TEMPLATE_TEST_CASE("Controller accessors; the switching term is request() - law().last_equivalent_control()",
                   "[control][observer_controller]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  SlidingModeParams<S> p;
  p.switching.gain = S(1);  // the relay term ±1 V: it alone moves u by 2 V a sample
  auto c = make_observer_controller(Obs2<S>::make(model, smc_test::thesis_observer_gain(model)).value(),
                                    SlidingModeLaw<S, 2>::make(model, p).value(), smc_test::mou::command_limits<S>(),
                                    S(0.5))
               .value();
  STATIC_REQUIRE(std::is_same_v<typename decltype(c)::limiter_type, OutputLimiter<S>>);
  CHECK(c.limiter().max_rate() == S(0.5));
  CHECK_FALSE(c.state().started);
  auto plant = DiscretePlant<S, 2>::make(model).value();
  S y = plant.output();
  S u_prev = S(0);
  int rate_limited = 0;
  for (long k = 0; k < 1000; ++k) {
    const S u = c.step(S(reference(k)), y);
    CHECK(c.output() == u);
    CHECK(c.limiter().output() == u);
    CHECK(c.state().request == c.request());
    CHECK(c.state().faults == c.faults());
    CHECK(c.state().started);
    // U = Ueq + K sgn S (d > 0): the term is what the request adds to the equivalent control.
    const S ueq = c.law().last_equivalent_control();
    const S s_used = c.law().surface().value();
    const double w = double(c.request()) - double(ueq);
    const double expect = s_used > 0 ? 1.0 : (s_used < 0 ? -1.0 : 0.0);
    CHECK(w == Approx(expect).margin(4 * double(std::numeric_limits<S>::epsilon()) * (4 + std::abs(double(ueq)))));
    if (k == 0) CHECK(w == 0);  // no error yet: S = 0
    if (has(c.faults(), Fault::rate_limited)) {
      ++rate_limited;
      CHECK(double(std::abs(u - u_prev)) == Approx(0.5).epsilon(1e-5));
    } else {
      CHECK(std::abs(u - u_prev) <= S(0.5) * (1 + 4 * std::numeric_limits<S>::epsilon()));
    }
    y = plant.step(u);
    u_prev = u;
  }
  CHECK(rate_limited > 100);
}

TEMPLATE_TEST_CASE("Integrators hold while the output is clipped (option)", "[control][observer_controller]", float,
                   double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
  for (bool hold : {true, false}) {
    SlidingModeParams<S> p;
    p.switching.gain = S(9.5);
    auto c = make_observer_controller(Obs2<S>::make(model, L).value(), SlidingModeLaw<S, 2>::make(model, p).value(),
                                      smc_test::mou::command_limits<S>(), ObserverControllerOptions{hold})
                 .value();
    auto plant = DiscretePlant<S, 2>::make(model).value();
    S y = plant.output();
    int moved_while_clipped = 0;
    bool was_clipped = false;
    for (long k = 0; k < 2000; ++k) {
      const S before = c.law().surface().integral();
      const S u = c.step(S(reference(k)), y);
      if (was_clipped && c.law().surface().integral() != before) ++moved_while_clipped;
      was_clipped = has(c.faults(), Fault::saturated);
      y = plant.step(u);
    }
    INFO("hold = " << hold);
    if (hold) {
      CHECK(moved_while_clipped == 0);
    } else {
      CHECK(moved_while_clipped > 100);
    }
  }
}

TEMPLATE_TEST_CASE("Non-finite reference or measurement: finite, limited output, fault flag, no poisoning, recovery",
                   "[control][observer_controller]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  const double ulp = double(eps<S>()) * smc_test::amplitude_um;
  const double phi_star = 7.56088 * 1.0 * (2 * 4000 + 20);

  // Pure Ueq (exact tracking to show recovery to rounding) and a boundary-layer SMC.
  SlidingModeParams<S> pure, layer;
  pure.switching = {S(0), S(1)};
  layer.switching = {S(1), S(2 * phi_star)};
  auto run = [&](const char* variant, auto law) {
    auto c = make_observer_controller(Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value(), law,
                                      smc_test::mou::command_limits<S>())
                 .value();
    auto plant = DiscretePlant<S, 2>::make(model).value();
    S y = plant.output();
    double after = 0;
    for (long k = 0; k < 3000; ++k) {
      S r = S(reference(k));
      S y_in = y;
      const bool bad_r = k >= 1000 && k < 1010;
      const bool bad_y = k >= 2000 && k < 2050;
      if (bad_r) r = (k % 2) ? nan : -inf;
      if (bad_y) y_in = (k % 2) ? inf : nan;
      const S u = c.step(r, y_in);
      REQUIRE(std::isfinite(u));
      REQUIRE(std::abs(u) <= S(4));
      CHECK(has(c.faults(), Fault::non_finite_input) == (bad_r || bad_y));
      REQUIRE(is_finite(c.observer().prediction()));
      REQUIRE(std::isfinite(c.law().surface().value()));
      y = plant.step(u);
      if ((k >= 1020 && k < 2000) || k >= 2060) after = std::max(after, std::abs(reference(k) - double(y)));
    }
    INFO("variant " << variant);
    // Recovered: back to rounding level within 10 samples of the last bad sample.
    CHECK(after <= 300 * ulp);
  };
  run("pure Ueq", SlidingModeLaw<S, 2>::make(model, pure).value());
  run("boundary layer", SlidingModeLaw<S, 2, Saturation>::make(model, layer).value());
}

TEMPLATE_TEST_CASE("reset() replays the same run; the thesis controller is a few lines", "[control][observer_controller]",
                   float, double) {
  using S = TestType;
  namespace mou = smc_test::mou;
  // §4.3–4.4: observer poles −5, −5 (mapped to 4 kHz), λ = 10, K = 9.5, ±4 V.
  const auto model = mou::delay_free_state_space<S>();
  const std::array<std::complex<S>, 2> poles{std::complex<S>(S(-5), S(0)), std::complex<S>(S(-5), S(0))};
  auto obs = LuenbergerObserver<S, 2>::make(model, place_observer_poles_from_s<S, 2>(model, poles).value()).value();
  auto law = SlidingModeLaw<S, 2>::make(model, {.surface = {.lambda = 10}, .switching = {.gain = 9.5}}).value();
  auto smc = make_observer_controller(obs, law, mou::command_limits<S>()).value();
  REQUIRE(law.params().surface.lambda == S(10));
  REQUIRE(law.params().switching.gain == S(9.5));

  auto plant = DiscretePlant<S, 2>::make(model).value();
  std::vector<S> first;
  smc_test::run_command_first(smc, plant, 500, [&](const smc_test::Sample<S>& sm) { first.push_back(sm.u); });
  smc.reset();
  plant.reset();
  std::size_t i = 0;
  smc_test::run_command_first(smc, plant, 500, [&](const smc_test::Sample<S>& sm) {
    CHECK(sm.u == first[i++]);
    CHECK(std::abs(sm.u) <= S(4));
  });
}

TEMPLATE_TEST_CASE("Model-gain mismatch: the equivalent-control loop's error is (1 - g)/(1 + g H) r",
                   "[control][observer_controller][thesis]", double) {
  using S = TestType;
  // Plant g·G with model G = D + C(zI − A)⁻¹B. The law makes the model's output C x̂ + D u equal
  // r, so the innovation is y − r = −e and the observer is x̂(k+1) = A x̂ + B u − L e. Hence
  // G u = r + H e with H(z) = C (zI − A)⁻¹ L, and y = g G u gives
  //     e = (1 − g) / (1 + g H(z)) · r,
  // with characteristic polynomial (1 − g) det(zI − A) + g det(zI − A + L C): for g = 1 the
  // observer's poles, for g ≠ 1 a blend of the plant's and the observer's.
  const auto model = smc_test::thesis_model<S>();
  const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
  const std::complex<double> z = std::polar(1.0, 2 * std::numbers::pi * 50 / 4000);
  const Eigen::Matrix<std::complex<double>, 2, 2> zi_a =
      z * Eigen::Matrix<std::complex<double>, 2, 2>::Identity() - model.A().template cast<std::complex<double>>();
  const std::complex<double> H =
      (model.C().template cast<std::complex<double>>() * zi_a.inverse() * L.template cast<std::complex<double>>())(0, 0);
  for (double g : {0.8, 0.95, 0.99}) {
    const double predicted = smc_test::amplitude_um * std::abs((1 - g) / (1.0 + g * H));
    auto obs = Obs2<S>::make(model, L).value();
    auto c = make_observer_controller(obs, pure_ueq(model)).value();  // unlimited: a linear loop
    const auto pm =
        DiscreteStateSpace<S, 2>::make(model.A(), model.B(), g * model.C(), g * model.D(), model.sample_time()).value();
    auto plant = DiscretePlant<S, 2>::make(pm).value();
    double amp = 0;
    smc_test::run_command_first(c, plant, 20000, [&](const smc_test::Sample<S>& sm) {
      if (sm.k >= 16000) amp = std::max(amp, std::abs(double(sm.r) - double(sm.y)));
    });
    std::printf("observer_controller_test: plant gain x%.2f: error amplitude %.4g um, predicted %.4g um\n", g, amp,
                predicted);
    CHECK(amp == Approx(predicted).epsilon(2e-3));
  }
  // Above g* = F(1) / (F(1) − O(1)) (F, O the plant's and the observer's characteristic
  // polynomials at z = 1) a real root passes z = 1: with the thesis's observer, slower than
  // the plant, g* = 1.00015 — a 0.015 % stronger actuator than modelled destabilises the loop.
  const double F1 = 1 - 1.2872 + 0.29768;
  const double zo = std::exp(-5.0 / 4000);
  const double O1 = (1 - zo) * (1 - zo);
  const double g_star = F1 / (F1 - O1);
  CHECK(g_star == Approx(1.00015).epsilon(1e-5));
  for (double g : {0.999 * g_star, 1.001 * g_star}) {
    const Mat<S, 2, 2> Acl_obs = model.A() - L * model.C();
    const Mat<S, 2, 2> A = model.A();
    // (1 − g) det(zI − A) + g det(zI − A + LC) as coefficients of z², z, 1.
    const double c1 = (1 - g) * -A.trace() + g * -Acl_obs.trace();
    const double c0 = (1 - g) * A.determinant() + g * Acl_obs.determinant();
    const double disc = c1 * c1 - 4 * c0;
    const double root = disc >= 0 ? (-c1 + std::sqrt(disc)) / 2 : std::sqrt(c0);
    INFO("g = " << g);
    CHECK((root < 1) == (g < g_star));
  }
}

TEMPLATE_TEST_CASE("Sample times agree to a relative tolerance; an observer and a law at different rates are refused",
                   "[control][observer_controller][errors]", float, double) {
  using S = TestType;
  const S T = S(0.00025);
  // 1/4000 computed, 0.00025 parsed, and one ulp either side: the same clock.
  CHECK(same_sample_time(S(1) / S(4000), T));
  CHECK(same_sample_time(std::nextafter(T, S(1)), T));
  CHECK(same_sample_time(std::nextafter(T, S(0)), T));
  CHECK(same_sample_time(T * (S(1) + S(4) * eps<S>()), T));
  // Beyond the tolerance (1e-9 relative in double, 8 ε in float), and a different rate.
  CHECK_FALSE(same_sample_time(T * (S(1) + S(2) * sample_time_tolerance<S>()), T));
  CHECK_FALSE(same_sample_time(S(1) / S(1000), T));
  if constexpr (std::is_same_v<S, double>) CHECK_FALSE(same_sample_time(0.00025 * (1 + 1e-8), 0.00025));

  const auto model = smc_test::thesis_model<S>();  // T = 1/4000
  REQUIRE(same_sample_time(model.sample_time(), S(1) / S(4000)));
  // A law whose surface is sampled one ulp away from the model's T is accepted.
  SlidingModeParams<S> p;
  p.surface.sample_time = std::nextafter(model.sample_time(), S(1));
  REQUIRE(SlidingModeLaw<S, 2>::make(model, p).ok());
  // 1/1000 against 1/4000: refused, with both numbers printed so that they differ.
  p.surface.sample_time = S(1) / S(1000);
  auto bad = SlidingModeLaw<S, 2>::make(model, p);
  REQUIRE_FALSE(bad.ok());
  INFO(bad.error().what());
  CHECK(mentions(bad.error(), "surface.sample_time = 0.001"));
  CHECK(mentions(bad.error(), "differs from the model's sample_time = 0.00025"));
  CHECK(mentions(bad.error(), "relative difference 0.75 >"));  // |0.001 − 0.00025| / 0.001

  // Observer at 1/4000, law made for the same plant sampled at 1/1000.
  const auto slow = DiscreteStateSpace<S, 2>::make(model.A(), model.B(), model.C(), model.D(), S(1) / S(1000)).value();
  auto obs = Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value();
  SlidingModeParams<S> ps;
  ps.surface.sample_time = S(1) / S(1000);
  auto law = SlidingModeLaw<S, 2>::make(slow, ps).value();
  auto c = make_observer_controller(obs, law, Limits<S>{S(-4), S(4)});
  REQUIRE_FALSE(c.ok());
  CHECK(c.error().code == ErrorCode::invalid_argument);
  INFO(c.error().what());
  CHECK(mentions(c.error(), "the observer's sample_time = 0.00025"));
  CHECK(mentions(c.error(), "differs from the law's sample_time = 0.001"));
  // The same law made for the observer's model composes.
  SlidingModeParams<S> pf;
  pf.surface.sample_time = model.sample_time();
  CHECK(make_observer_controller(obs, SlidingModeLaw<S, 2>::make(model, pf).value(), Limits<S>{S(-4), S(4)}).ok());
}

TEMPLATE_TEST_CASE("An observer-based controller of run-time order equals the fixed-size one",
                   "[control][observer_controller][capacity]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const auto cap = DiscreteStateSpace<S, up_to<6>>::make(model.A(), model.B(), model.C(), model.D(), model.sample_time())
                       .value();
  const Vec<S, 2> L = smc_test::fast_observer_gain(model);
  Vec<S, up_to<6>> Lc(2);
  Lc << L(0), L(1);
  SlidingModeParams<S> p;
  p.switching = {S(0.5), S(20)};
  auto fixed = make_observer_controller(Obs2<S>::make(model, L).value(),
                                        SlidingModeLaw<S, 2, Saturation>::make(model, p).value(), Limits<S>{S(-4), S(4)})
                   .value();
  auto run_time = make_observer_controller(LuenbergerObserver<S, up_to<6>>::make(cap, Lc).value(),
                                           SlidingModeLaw<S, up_to<6>, Saturation>::make(cap, p).value(),
                                           Limits<S>{S(-4), S(4)})
                      .value();
  static_assert(Controller<decltype(run_time)>);
  auto plant = DiscretePlant<S, 2>::make(model).value();
  S y = plant.output();
  for (int k = 0; k < 400; ++k) {
    const S r = S(reference(k));
    const S uf = fixed.step(r, y);
    const S uc = run_time.step(r, y);
    INFO("k = " << k);
    REQUIRE(double(uc) == Approx(double(uf)).epsilon(std::is_same_v<S, float> ? 1e-3 : 1e-9).margin(1e-5));
    y = plant.step(uf);
  }
  CHECK(run_time.observer().estimate().size() == 2);
}

TEMPLATE_TEST_CASE("measurement_range: a sample outside it is held out exactly like a NaN, flagged out_of_range",
                   "[control][observer_controller]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const double phi_star = 7.56088 * 1.0 * (2 * 4000 + 20);
  SlidingModeParams<S> layer;
  layer.switching = {S(1), S(2 * phi_star)};
  const auto law = SlidingModeLaw<S, 2, Saturation>::make(model, layer).value();
  const auto obs = Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value();
  ObserverControllerOptions ranged;
  ranged.measurement_range = {-100, 100};
  auto c = make_observer_controller(obs, law, smc_test::mou::command_limits<S>(), ranged).value();
  auto twin = make_observer_controller(obs, law, smc_test::mou::command_limits<S>()).value();
  CHECK(c.measurement_range().lo == S(-100));
  CHECK(c.measurement_range().hi == S(100));
  // The range bounds the surface's integral: |I| ≤ 2 · 200 / λ (λ = 10); the twin's default
  // range (±inf, taken as ±safe_magnitude) bounds it only far beyond any error.
  CHECK(c.law().surface().integral_bound() == Approx(40.0));
  CHECK(twin.law().surface().integral_bound() > S(1e18));
  auto plant = DiscretePlant<S, 2>::make(model).value();
  auto plant_twin = plant;
  S y = plant.output(), y_twin = y;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  for (long k = 0; k < 1000; ++k) {
    S r = S(reference(k)), r_twin = r, y_in = y, y_in_twin = y_twin;
    const bool glitch_r = k == 300 || k == 301, glitch_y = k == 600 || k == 700;
    if (glitch_r) {
      r = k == 300 ? S(1e3) : S(-100.5);
      r_twin = nan;
    }
    if (glitch_y) {
      y_in = k == 600 ? S(-1e8) : S(1e30);
      y_in_twin = nan;
    }
    const S u = c.step(r, y_in), u_twin = twin.step(r_twin, y_in_twin);
    REQUIRE(u == u_twin);  // bit for bit: out of range is held out as a NaN is
    CHECK(has(c.faults(), Fault::out_of_range) == (glitch_r || glitch_y));
    CHECK(has(twin.faults(), Fault::non_finite_input) == (glitch_r || glitch_y));
    y = plant.step(u);
    y_twin = plant_twin.step(u_twin);
  }
  // A range with lo > hi, or NaN, is refused, naming it.
  ObserverControllerOptions bad;
  bad.measurement_range = {1, -1};
  auto refused = make_observer_controller(obs, law, smc_test::mou::command_limits<S>(), bad);
  REQUIRE_FALSE(refused.ok());
  CHECK(mentions(refused.error(), "measurement_range"));
  bad.measurement_range = {std::numeric_limits<double>::quiet_NaN(), 1};
  CHECK_FALSE(make_observer_controller(obs, law, smc_test::mou::command_limits<S>(), bad).ok());
}

TEMPLATE_TEST_CASE("bound_states: the super-twisting integral is bounded by twice the command span",
                   "[control][observer_controller]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  SuperTwistingLawParams<S> p;
  p.switching.k1 = S(1e-3);
  p.switching.k2 = S(100);
  auto c = make_observer_controller(Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value(),
                                    SuperTwistingLaw<S, 2>::make(model, p).value(), smc_test::mou::command_limits<S>())
               .value();
  CHECK(c.law().twisting().integrator_bound() == S(16));  // 2 · (4 − (−4)) V
  p.switching.integrator_limit = S(1);                     // a tighter own limit stays
  auto tight = make_observer_controller(Obs2<S>::make(model, smc_test::fast_observer_gain(model)).value(),
                                        SuperTwistingLaw<S, 2>::make(model, p).value(),
                                        smc_test::mou::command_limits<S>())
                   .value();
  CHECK(tight.law().twisting().integrator_bound() == S(1));
}
