// Guarantee: a NaN or infinite reference or measurement never escapes a controller.
// For every controller the component tests do not already cover (tests/control/*: Pid,
// IncrementalPid, ErrorFeedbackController<Pid>, OutputLimiter, SlidingSurface, and an
// ObserverController with pure Ueq and with a boundary-layer SMC are covered there):
//   - the output stays finite and inside the ±4 V limits at every sample,
//   - Fault::non_finite_input is raised exactly on the bad samples,
//   - the internal state (observer estimate, surface, adaptive gain, layer, integral states)
//     stays finite,
//   - the controller recovers once the inputs are finite again.
// "Recovers" for the observer-based controllers (closed loop on the thesis's plant, perfect
// model, 30 µm 50 Hz at 4 kHz): 1500 samples after each fault window the tracking error is
// back within 1.5× the error of a window before any fault, or has decayed below 30 % of the
// error peak the fault caused (plus the rounding level). The first holds for laws that
// chatter at a fixed level; the second for boundary-layer laws, whose error decays from the
// fault with the sliding dynamics. For the error-feedback controllers, whose state simply holds on a bad sample,
// recovery is exact: the output equals that of a twin that never saw the bad samples.

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <type_traits>

#include "magctl/control/error_feedback.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"

using namespace magctl;
namespace mou = magctl::presets::mou2002;

namespace {

double reference(long k) { return 30 * std::sin(2 * std::numbers::pi * 50 * double(k) / 4000); }

/// Boundary-layer width for K = 1 V on the thesis's model: twice φ* = D K (2 f_s + 2λ), the
/// narrowest layer that the discrete loop stays inside (tests/control/observer_controller_test.cpp).
constexpr double phi = 2 * 7.56088 * 1.0 * (2 * 4000 + 20);

template <class S>
const char* scalar_name() {
  return std::is_same_v<S, float> ? "float" : "double";
}

/// What one faulty closed-loop run showed.
struct LoopReport {
  bool outputs_finite_and_limited = true;
  bool flags_exact = true;
  bool state_finite = true;
  double baseline = 0;  // max |e| over [1000, 2000): before any fault
  double peak_r = 0;    // max |e| over [2000, 2300): the bad-reference window and after
  double late_r = 0;    // max |e| over [3500, 4000)
  double peak_y = 0;    // max |e| over [4000, 4300): the bad-measurement window and after
  double late_y = 0;    // max |e| over [5500, 6000)
};

constexpr long n_samples = 6000;
constexpr long bad_r_begin = 2000, bad_r_end = 2010;  // NaN, +inf, −inf in turn
constexpr long bad_y_begin = 4000, bad_y_end = 4050;

template <class S>
S bad_value(long k) {
  switch (k % 3) {
    case 0: return std::numeric_limits<S>::quiet_NaN();
    case 1: return std::numeric_limits<S>::infinity();
    default: return -std::numeric_limits<S>::infinity();
  }
}

/// u = c.step(r(k + h), y); y = plant.step(u) with bad r and bad y windows. `state_ok(c)`
/// checks the controller's internal state after every sample.
template <class C, class P, class F>
LoopReport run_faulty_loop(C& c, P& plant, F&& state_ok) {
  using S = typename C::scalar_type;
  LoopReport rep;
  const int h = c.horizon();
  S y = plant.output();
  for (long k = 0; k < n_samples; ++k) {
    const bool bad_r = k >= bad_r_begin && k < bad_r_end;
    const bool bad_y = k >= bad_y_begin && k < bad_y_end;
    const S r_in = bad_r ? bad_value<S>(k) : S(reference(k + h));
    const S y_in = bad_y ? bad_value<S>(k + 1) : y;
    const S u = c.step(r_in, y_in);
    if (!(std::isfinite(u) && std::abs(u) <= S(4))) rep.outputs_finite_and_limited = false;
    if (has(c.faults(), Fault::non_finite_input) != (bad_r || bad_y)) rep.flags_exact = false;
    if (!state_ok(c)) rep.state_finite = false;
    y = plant.step(u);
    const double e = std::abs(reference(k) - double(y));
    if (k >= 1000 && k < 2000) rep.baseline = std::max(rep.baseline, e);
    if (k >= 2000 && k < 2300) rep.peak_r = std::max(rep.peak_r, e);
    if (k >= 3500 && k < 4000) rep.late_r = std::max(rep.late_r, e);
    if (k >= 4000 && k < 4300) rep.peak_y = std::max(rep.peak_y, e);
    if (k >= 5500) rep.late_y = std::max(rep.late_y, e);
  }
  return rep;
}

/// Tracking errors below this are rounding: the thesis's slow observer (z = 0.99875) amplifies
/// the per-sample rounding of the estimate by Σ‖(A − LC)^k‖ ≈ 1/(1 − z)², and
/// tests/control/observer_controller_test.cpp bounds pure-Ueq tracking on it by 1e5 ulp × 30 µm.
template <class S>
constexpr double rounding_level = 1e5 * double(std::numeric_limits<S>::epsilon()) * 30;

template <class S>
void check_report(const char* what, const LoopReport& r) {
  const char* scalar = scalar_name<S>();
  std::printf("non_finite_test (%s) %-58s baseline %.3g um, after bad r: peak %.3g late %.3g, after bad y: peak %.3g "
              "late %.3g\n",
              scalar, what, r.baseline, r.peak_r, r.late_r, r.peak_y, r.late_y);
  INFO(what << " (" << scalar << ")");
  CHECK(r.outputs_finite_and_limited);
  CHECK(r.flags_exact);
  CHECK(r.state_finite);
  CHECK(std::isfinite(r.baseline));
  // Recovered: back at the pre-fault level, or decayed well below the fault's peak, give or
  // take rounding.
  CHECK(r.late_r <= 1.5 * r.baseline + 0.3 * r.peak_r + rounding_level<S>);
  CHECK(r.late_y <= 1.5 * r.baseline + 0.3 * r.peak_y + rounding_level<S>);
}

/// The thesis's observer gain (§4.3, s = −5, −5 mapped to z = e^{sT}).
template <class S>
Vec<S, 2> thesis_gain(const DiscreteStateSpace<S, 2>& m) {
  const std::array<std::complex<S>, 2> s{std::complex<S>(S(-5), S(0)), std::complex<S>(S(-5), S(0))};
  auto g = place_observer_poles_from_s<S, 2>(m, s);
  REQUIRE(g.ok());
  return *g;
}

/// Real z-plane poles 0.4, 0.45, … designed in double and rounded to S (float refuses the
/// weakly observable 5-state model's design); the observer's make() re-checks them in S.
template <class S, int N>
Vec<S, N> fast_gain(const DiscreteStateSpace<S, N, 1, 1>& m, ObserverForm form = ObserverForm::predictor) {
  std::array<std::complex<double>, N> z{};
  for (int i = 0; i < N; ++i) z[static_cast<std::size_t>(i)] = std::complex<double>(0.4 + 0.05 * i, 0);
  auto md = DiscreteStateSpace<double, N, 1, 1>::make(m.A().template cast<double>(), m.B().template cast<double>(),
                                                      m.C().template cast<double>(), m.D().template cast<double>(),
                                                      double(m.sample_time()));
  REQUIRE(md.ok());
  auto g = place_observer_poles<double, N>(*md, z, form);
  REQUIRE(g.ok());
  return g->template cast<S>();
}

/// Observer estimate and surface finite: what every sliding-mode composition must keep.
template <class C>
bool common_state_finite(const C& c) {
  return is_finite(c.observer().prediction()) && is_finite(c.observer().estimate()) &&
         std::isfinite(c.law().surface().value()) && std::isfinite(c.law().surface().integral()) &&
         std::isfinite(c.law().surface().error_rate()) && std::isfinite(c.request());
}

/// The controller with ±4 V limits; `MaxHorizon` (the reference preview it can hold) is needed
/// by D = 0 models only.
template <int MaxHorizon = 0, class Obs, class Law>
auto compose(Obs obs, Law law) {
  auto c = make_observer_controller<Sampling::command_first, MaxHorizon>(
      std::move(obs), std::move(law), mou::command_limits<typename Obs::scalar_type>());
  REQUIRE(c.ok());
  return std::move(c).value();
}

}  // namespace

TEMPLATE_TEST_CASE("Fixed-gain SMC compositions not covered elsewhere (thesis sgn K = 9.5, tanh) survive NaN/inf",
                   "[guarantees][non_finite][control]", float, double) {
  using S = TestType;
  const auto model = mou::delay_free_state_space<S>();
  // The switching function is the law's type: sgn with K = 9.5, tanh(S/φ) with K = 1.
  auto variant_run = [&](auto psi, int variant, SwitchingParams<S> switching) {
    using Psi = typename decltype(psi)::type;
    SlidingModeParams<S> p;
    p.surface.lambda = S(10);
    p.switching = switching;
    auto law = SlidingModeLaw<S, 2, Psi>::make(model, p);
    REQUIRE(law.ok());
    auto obs = LuenbergerObserver<S, 2>::make(model, thesis_gain(model));
    REQUIRE(obs.ok());
    auto c = compose(*obs, *law);
    auto plant = DiscretePlant<S, 2>::make(model).value();
    const auto rep = run_faulty_loop(c, plant, [](const auto& cc) { return common_state_finite(cc); });
    check_report<S>(variant == 0 ? "observer + SMC sgn K = 9.5 (thesis experiment)" : "observer + SMC tanh(S/phi)",
                    rep);
  };
  variant_run(std::type_identity<Sign>{}, 0, {S(9.5), S(1)});
  variant_run(std::type_identity<Tanh>{}, 1, {S(1), S(phi)});
}

TEMPLATE_TEST_CASE("Variable-gain SMC compositions survive NaN/inf: gain, layer and nominal model stay finite",
                   "[guarantees][non_finite][control]", float, double) {
  using S = TestType;
  const auto model = mou::delay_free_state_space<S>();
  // The layer and the nominal control are the law's types.
  auto variant_run = [&]<class Layer, class Nominal>(const char* name, std::type_identity<Layer>,
                                                      std::type_identity<Nominal>) {
    VariableGainSmcParams<S> p;
    p.surface.lambda = S(10);
    p.switching.a = S(1.2);
    p.switching.gain_min = S(0.05);
    p.switching.gain_max = S(2);
    p.switching.boundary_layer = S(phi);
    p.switching.boundary_layer_min = S(phi / 10);
    auto law = VariableGainSlidingModeLaw<S, 2, Layer, Nominal>::make(model, p);
    REQUIRE(law.ok());
    auto obs = LuenbergerObserver<S, 2>::make(model, thesis_gain(model));
    REQUIRE(obs.ok());
    auto c = compose(*obs, *law);
    auto plant = DiscretePlant<S, 2>::make(model).value();
    const auto rep = run_faulty_loop(c, plant, [](const auto& cc) {
      const auto& l = cc.law();
      const S k = l.switching().gain(), layer = l.switching().boundary_layer();
      return common_state_finite(cc) && is_finite(l.nominal_state()) && std::isfinite(l.last_nominal_control()) &&
             std::isfinite(k) && k >= S(0.05) && k <= S(2) && std::isfinite(layer) && layer > S(0);
    });
    check_report<S>(name, rep);
  };
  variant_run("observer + VG-SMC eq. 4.27 (sgn, nominal model)", std::type_identity<Sign>{},
              std::type_identity<NominalModel>{});
  variant_run("observer + VG-SMC (fixed layer, nominal model)", std::type_identity<Saturation>{},
              std::type_identity<NominalModel>{});
  variant_run("observer + VG-SMC (time-varying layer, observer Um)", std::type_identity<TimeVaryingLayer>{},
              std::type_identity<NominalObserver>{});
}

TEMPLATE_TEST_CASE("Super-twisting composition survives NaN/inf: its integral state stays finite and bounded",
                   "[guarantees][non_finite][control]", float, double) {
  using S = TestType;
  const auto model = mou::delay_free_state_space<S>();
  SuperTwistingLawParams<S> p;
  p.surface.lambda = S(10);
  p.switching.k1 = S(1e-3);
  p.switching.k2 = S(100);
  p.switching.integrator_limit = S(1);
  auto law = SuperTwistingLaw<S, 2>::make(model, p);
  REQUIRE(law.ok());
  auto obs = LuenbergerObserver<S, 2>::make(model, thesis_gain(model));
  REQUIRE(obs.ok());
  auto c = compose(*obs, *law);
  auto plant = DiscretePlant<S, 2>::make(model).value();
  const auto rep = run_faulty_loop(c, plant, [](const auto& cc) {
    const S v = cc.law().twisting().integral_state();
    return common_state_finite(cc) && std::isfinite(v) && std::abs(v) <= S(1);
  });
  check_report<S>("observer + super-twisting", rep);
}

TEMPLATE_TEST_CASE("Dead-time (horizon 3) and measure_first compositions survive NaN/inf",
                   "[guarantees][non_finite][control]", float, double) {
  using S = TestType;
  SlidingModeParams<S> p;
  p.surface.lambda = S(10);
  p.switching = {S(1), S(phi)};  // sat(S/φ)

  SECTION("the faithful 5-state model (D = 0, 3-sample dead time), reference previewed 3 samples") {
    const auto model = mou::faithful_state_space<S>();
    auto law = SlidingModeLaw<S, 5, Saturation>::make(model, p);
    REQUIRE(law.ok());
    auto obs = LuenbergerObserver<S, 5>::make(model, fast_gain(model));
    REQUIRE(obs.ok());
    auto c = compose<8>(*obs, *law);
    REQUIRE(c.horizon() == 3);
    auto plant = DiscretePlant<S, 5>::make(model).value();
    check_report<S>("observer<5> + SMC, horizon 3",
                    run_faulty_loop(c, plant, [](const auto& cc) { return common_state_finite(cc); }));
  }
  SECTION("measure_first: D = 0 model, current-form observer") {
    const auto full = mou::delay_free_state_space<S>();
    const auto model =
        DiscreteStateSpace<S, 2>::make(full.A(), full.B(), full.C(), Mat<S, 1, 1>::Zero(), full.sample_time()).value();
    auto law = SlidingModeLaw<S, 2, Saturation>::make(model, p);
    REQUIRE(law.ok());
    auto obs = LuenbergerObserver<S, 2, ObserverForm::current>::make(model, fast_gain(model, ObserverForm::current));
    REQUIRE(obs.ok());
    auto c = make_observer_controller<Sampling::measure_first, 8>(*obs, *law, mou::command_limits<S>());
    REQUIRE(c.ok());
    REQUIRE(c->horizon() == 1);
    auto plant = DiscretePlant<S, 2>::make(model).value();
    // measure_first reads y(k) = C x(k) before computing u(k): the plant's state, not its last output.
    LoopReport rep;
    S u = S(0);
    for (long k = 0; k < n_samples; ++k) {
      const bool bad_r = k >= bad_r_begin && k < bad_r_end;
      const bool bad_y = k >= bad_y_begin && k < bad_y_end;
      const S y_now = model.C().row(0).dot(plant.state());
      u = c->step(bad_r ? bad_value<S>(k) : S(reference(k + 1)), bad_y ? bad_value<S>(k + 1) : y_now);
      if (!(std::isfinite(u) && std::abs(u) <= S(4))) rep.outputs_finite_and_limited = false;
      if (has(c->faults(), Fault::non_finite_input) != (bad_r || bad_y)) rep.flags_exact = false;
      if (!common_state_finite(*c)) rep.state_finite = false;
      const double e = std::abs(reference(k) - double(plant.step(u)));
      if (k >= 1000 && k < 2000) rep.baseline = std::max(rep.baseline, e);
      if (k >= 2000 && k < 2300) rep.peak_r = std::max(rep.peak_r, e);
      if (k >= 3500 && k < 4000) rep.late_r = std::max(rep.late_r, e);
      if (k >= 4000 && k < 4300) rep.peak_y = std::max(rep.peak_y, e);
      if (k >= 5500) rep.late_y = std::max(rep.late_y, e);
    }
    check_report<S>("measure_first: current observer + SMC", rep);
  }
}

TEMPLATE_TEST_CASE("The thesis's PID controller and a back-calculating, rate-limited PID hold on NaN/inf and "
                   "continue exactly as if the bad samples had never come",
                   "[guarantees][non_finite][control]", float, double) {
  using S = TestType;
  constexpr S T = S(1) / S(4000);
  auto thesis = make_error_feedback(IncrementalPid<S>::make({.kp = S(0.45), .kd = S(1e-5), .sample_time = T}),
                                    mou::command_limits<S>());
  auto aw = make_error_feedback(Pid<S, AntiWindup::back_calculation>::make({.kp = S(0.2),
                                                                          .ki = S(300),
                                                                          .kd = S(1e-5),
                                                                          .sample_time = T,
                                                                          .filter_tf = T,
                                                                          .kt = S(1000)}),
                                mou::command_limits<S>(), S(0.05));
  REQUIRE(thesis.ok());
  REQUIRE(aw.ok());
  auto check = [](const char* what, auto c) {
    auto twin = c;  // sees only the finite samples
    INFO(what);
    const auto y_of = [](long k) { return S(0.8 * reference(k - 7) + 2 * std::sin(0.01 * double(k))); };
    bool finite_limited = true, flags = true, same = true;
    for (long k = 0; k < 3000; ++k) {
      const bool bad_r = k % 300 == 17, bad_y = k % 250 == 101;
      const S r = bad_r ? bad_value<S>(k) : S(reference(k));
      const S y = bad_y ? bad_value<S>(k + 2) : y_of(k);
      const S u = c.step(r, y);
      finite_limited = finite_limited && std::isfinite(u) && std::abs(u) <= S(4);
      flags = flags && has(c.faults(), Fault::non_finite_input) == (bad_r || bad_y);
      if (bad_r || bad_y) {
        same = same && u == twin.output();  // held: the last output, exactly
      } else {
        const S u_twin = twin.step(r, y);
        same = same && u == u_twin;
      }
    }
    CHECK(finite_limited);
    CHECK(flags);
    CHECK(same);
  };
  check("ErrorFeedbackController<IncrementalPid>, thesis gains, +-4 V", *thesis);
  check("ErrorFeedbackController<Pid>, back-calculation, rate limit 0.05 V/sample", *aw);
}
