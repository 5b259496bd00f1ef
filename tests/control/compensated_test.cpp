// control/compensated.hpp: inverse compensation and hysteresis feed-forward composed with PID,
// the sliding-mode family and ObserverController. Oracle: the same controller on the linear
// part of the plant alone — with the exact inverse, the compensated hysteretic loop must be
// that linear loop, sample for sample, up to rounding.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "control/smc_fixture.hpp"
#include "magctl/control/compensated.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace magctl;
using magctl::sim::PiActuator;
using magctl::sim::PrandtlIshlinskii;
using magctl::sim::PrandtlIshlinskiiInverse;
using magctl::sim::PrandtlIshlinskiiParams;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

static_assert(Controller<InverseCompensated<Pid<double>, PrandtlIshlinskiiInverse<double, 8>>>);
static_assert(Controller<InverseCompensated<Pid<float>, PrandtlIshlinskiiInverse<float, 16>>>);
static_assert(Controller<HysteresisFeedforward<Pid<double>, PrandtlIshlinskiiInverse<double, 8>>>);
static_assert(HysteresisInverse<PrandtlIshlinskiiInverse<float, 4>>);

namespace {

// Al Janaideh's example PI (IEEE CSM 2023), weights scaled by `scale`: 8.2 µm · scale at 4 V.
template <class S>
PrandtlIshlinskiiParams<S, 8> janaideh(double scale = 1) {
  const double r[] = {0, 0.45, 0.9, 1.35, 1.8, 2.25, 2.7};
  const double p[] = {0.72, 0.6, 0.48, 0.36, 0.24, 0.12, 0.012};
  PrandtlIshlinskiiParams<S, 8> out{};
  out.operators = 7;
  for (std::size_t j = 0; j < 7; ++j) {
    out.thresholds[j] = S(r[j]);
    out.weights[j] = S(p[j] * scale);
  }
  return out;
}

// Hysteresis H (volts → µm), scaled by 1/g, into a linear plant L: y = L(H(u)/g). The
// controller is designed on L (the thesis's model, input gain g); with u = H⁻¹(g v) the plant
// sees L(v) — the linear loop, which is c on L alone.
template <class S, class Linear>
struct HystereticPlant {
  using scalar_type = S;
  PrandtlIshlinskii<S, 8> h;
  Linear linear;
  S g;
  S step(S u) noexcept { return linear.step(h.step(u) / g); }
  [[nodiscard]] S output() const noexcept { return linear.output(); }
  void reset() noexcept {
    h.reset();
    linear.reset();
  }
};

// u = c.step(r(k + h), y); y = plant.step(u); returns the outputs.
template <class C, class P, class R>
std::vector<double> run(C& c, P& plant, int n, R&& reference, int horizon = 0, Fault* seen = nullptr) {
  using S = typename C::scalar_type;
  std::vector<double> ys;
  S y = plant.output();
  for (int k = 0; k < n; ++k) {
    const S u = c.step(S(reference(k + horizon)), y);
    if (seen) *seen |= c.faults();
    y = plant.step(u);
    ys.push_back(double(y));
  }
  return ys;
}

double max_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (std::size_t k = 0; k < a.size(); ++k) m = std::max(m, std::abs(a[k] - b[k]));
  return m;
}

}  // namespace

TEMPLATE_TEST_CASE("InverseCompensated + Pid on a PiActuator behaves as Pid on the linear stage alone",
                   "[control][compensated]", float, double) {
  using S = TestType;
  const S T = S(1e-4), g = S(2);  // design model: g µm/V times the unity-DC-gain stage
  const auto stage = [&](PrandtlIshlinskiiParams<S, 8> h) {
    return made(PiActuator<S, 8>::make({.hysteresis = h, .sample_time = T, .natural_frequency_hz = 500, .damping = S(0.5)}));
  };
  PrandtlIshlinskiiParams<S, 8> linear{.operators = 0, .linear_weight = g};
  const auto pid = made(Pid<S>::make({.kp = S(0.2), .ki = S(300), .sample_time = T}));
  const auto reference = [](int k) { return 4 * std::sin(2 * std::numbers::pi * 20 * k * 1e-4); };  // 4 µm, 20 Hz
  const int n = 5000;

  auto linear_plant = stage(linear);
  auto c_linear = pid;
  const auto y_linear = run(c_linear, linear_plant, n, reference);

  auto hysteretic = stage(janaideh<S>());
  auto c = made(make_inverse_compensated(pid, made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>())), g));
  Fault seen = Fault::none;
  const auto y_comp = run(c, hysteretic, n, reference, 0, &seen);
  CHECK(seen == Fault::none);  // never saturated: the comparison is in the exact regime

  auto hysteretic2 = stage(janaideh<S>());
  auto c_plain = pid;
  const auto y_plain = run(c_plain, hysteretic2, n, reference);

  const double d_comp = max_difference(y_comp, y_linear), d_plain = max_difference(y_plain, y_linear);
  INFO("max |y - y_linear|: compensated " << d_comp << " um, uncompensated " << d_plain << " um");
  CHECK(d_comp <= tol<S>(1e-9, 2e-3));     // 4 µm amplitude: double to rounding, float to 5e-4 relative
  CHECK(d_plain > 0.05);                   // without the inverse the hysteresis shows
  // The linear loop itself tracks (the comparison is not between two failures).
  double e = 0;
  for (int k = n / 2; k < n; ++k) e = std::max(e, std::abs(reference(k + 1) - y_linear[std::size_t(k)]));
  CHECK(e < 1.0);  // 25 % of the amplitude at 20 Hz: a plain PI's lag, but tracking
}

TEMPLATE_TEST_CASE("InverseCompensated composes with the sliding-mode family in an ObserverController",
                   "[control][compensated]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
  const S g = S(7.56);  // the thesis model's input gain D, µm/V
  const auto reference = [](int k) { return 0.5 * smc_test::reference(k); };  // 15 µm, 50 Hz
  const auto params = janaideh<S>(5);  // 41 µm at 4 V: g · 4 V = 30 µm is always reachable
  const int n = 4000;
  // rel_tol: the largest |y_comp − y_linear| relative to the amplitude (float: the inverse's
  // 1e-6 rounding, amplified by the switching; 3 % measured for super-twisting); rms_tol: for a relay
  // law, whose switching turns rounding differences into single-sample switch decisions, the
  // comparison is of the tracking error's RMS instead (relative).
  const auto check_law = [&](auto law, const char* name, double rel_tol, double rms_tol) {
    auto c = made(make_observer_controller(made(LuenbergerObserver<S, 2>::make(model, L)), law,
                                           smc_test::mou::command_limits<S>()));
    auto lin = made(DiscretePlant<S, 2>::make(model));
    auto c_lin = c;
    const auto y_linear = run(c_lin, lin, n, reference, c.horizon());
    HystereticPlant<S, DiscretePlant<S, 2>> plant{made(PrandtlIshlinskii<S, 8>::make(params)),
                                                 made(DiscretePlant<S, 2>::make(model)), g};
    auto comp = made(make_inverse_compensated(c, made(PrandtlIshlinskiiInverse<S, 8>::make(params)), g));
    static_assert(Controller<decltype(comp)>);
    Fault seen = Fault::none;
    const auto y_comp = run(comp, plant, n, reference, comp.horizon(), &seen);
    CHECK_FALSE(has(seen, Fault::saturated | Fault::non_finite_input));
    const double d = max_difference(y_comp, y_linear);
    double amplitude = 0, e_lin = 0, e_comp = 0;
    for (const double y : y_linear) amplitude = std::max(amplitude, std::abs(y));
    for (int k = n / 2; k < n; ++k) {
      e_lin += std::pow(reference(k) - y_linear[std::size_t(k)], 2);
      e_comp += std::pow(reference(k) - y_comp[std::size_t(k)], 2);
    }
    e_lin = std::sqrt(e_lin / (n / 2));
    e_comp = std::sqrt(e_comp / (n / 2));
    INFO(name << ": max |y_comp - y_linear| = " << d << " um of " << amplitude << "; RMS error linear " << e_lin
              << ", compensated " << e_comp << " um");
    CHECK(amplitude > 5);
    if (rel_tol > 0) CHECK(d <= rel_tol * amplitude);
    CHECK(std::abs(e_comp - e_lin) <= rms_tol * e_lin + tol<S>(1e-9, 1e-3) * amplitude);
  };
  const double lambda = 10, T = 1.0 / 4000, D = 7.56;
  SlidingModeParams<S> bl;
  bl.surface.lambda = S(lambda);
  // A boundary layer twice the relay's band D K (2/T + 2λ) (sliding_mode_test): a smooth law.
  bl.switching = {S(1), S(2 * D * 1 * (2 / T + 2 * lambda))};
  check_law(made(SlidingModeLaw<S, 2, Saturation>::make(model, bl)), "boundary-layer SMC", tol<S>(1e-9, 1e-3),
            tol<S>(1e-6, 1e-2));
  SuperTwistingLawParams<S> st;
  st.switching.k1 = S(1e-3);
  st.switching.k2 = S(100);
  st.switching.integrator_limit = S(1);
  // The sign(S) in √|S| sign(S) turns a rounding difference at S ≈ 0 into a different command in
  // either precision (an observer gain 1e-14 different moved the double run's largest gap from
  // < 1e-5 to 4 % of the amplitude): compared, like the relay, by the tracking error's RMS.
  check_law(made(SuperTwistingLaw<S, 2>::make(model, st)), "super-twisting", 0, tol<S>(1e-4, 0.05));
  VariableGainSmcParams<S> vg;
  vg.switching.a = S(1.2);
  vg.switching.gain_min = S(0.05);
  vg.switching.gain_max = S(1);
  check_law(made(VariableGainSlidingModeLaw<S, 2>::make(model, vg)), "variable-gain SMC (relay)", 0, 0.1);
}

TEMPLATE_TEST_CASE("HysteresisFeedforward: r_ff = r; the inverse alone puts a static actuator on r",
                   "[control][compensated]", float, double) {
  using S = TestType;
  const S T = S(1e-4);
  const auto reference = [](int k) { return 5 * std::sin(2 * std::numbers::pi * 30 * k * 1e-4); };
  SECTION("zero feedback on a static PI actuator: y = r") {
    auto plant = made(PiActuator<S, 8>::make({.hysteresis = janaideh<S>(), .sample_time = T}));
    auto zero = made(Pid<S>::make({.kp = S(0), .sample_time = T}));
    auto ff = made(make_hysteresis_feedforward(zero, made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>()))));
    S y = plant.output();
    double worst = 0;
    for (int k = 0; k < 2000; ++k) {
      const S r = S(reference(k));
      y = plant.step(ff.step(r, y));
      worst = std::max(worst, std::abs(double(y) - double(r)));
    }
    CHECK(worst <= tol<S>(1e-12, 1e-5));
    CHECK(ff.faults() == Fault::none);
  }
  SECTION("with a dynamic stage: feed-forward plus feedback beats feedback alone") {
    const auto stage = [&] {
      return made(PiActuator<S, 8>::make({.hysteresis = janaideh<S>(), .sample_time = T, .natural_frequency_hz = 800,
                                          .damping = S(0.6)}));
    };
    const auto pid = made(Pid<S>::make({.kp = S(0.1), .ki = S(150), .sample_time = T}));
    auto p1 = stage();
    auto p2 = stage();
    auto fb = pid;
    auto ff = made(make_hysteresis_feedforward(pid, made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>()))));
    const auto y_fb = run(fb, p1, 4000, reference);
    const auto y_ff = run(ff, p2, 4000, reference);
    double e_fb = 0, e_ff = 0;
    for (int k = 2000; k < 4000; ++k) {
      e_fb += std::pow(reference(k + 1) - y_fb[std::size_t(k)], 2);
      e_ff += std::pow(reference(k + 1) - y_ff[std::size_t(k)], 2);
    }
    INFO("RMS error: feedback " << std::sqrt(e_fb / 2000) << " um, feed-forward + feedback " << std::sqrt(e_ff / 2000));
    CHECK(e_ff < 0.25 * e_fb);  // at least halves the RMS error
  }
  SECTION("out of reach: the command is clamped to the limits and flagged") {
    auto zero = made(Pid<S>::make({.kp = S(0), .sample_time = T}));
    auto ff = made(make_hysteresis_feedforward(zero, made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>())),
                                               Limits<S>{S(-3), S(3)}));
    CHECK(ff.step(S(20), S(0)) == S(3));  // H⁻¹(20) ≈ 7.5 V > 3 V
    CHECK(ff.faults() == Fault::saturated);
    CHECK(ff.feedforward() == S(3));
  }
}

TEMPLATE_TEST_CASE("Compensated controllers: faults OR-ed, reset resets both, bad make refused",
                   "[control][compensated]", float, double) {
  using S = TestType;
  const S T = S(1e-4);
  const auto pid = made(Pid<S>::make({.kp = S(0.5), .ki = S(100), .sample_time = T}));
  const auto inverse = made(PrandtlIshlinskiiInverse<S, 8>::make(janaideh<S>()));
  auto c = made(make_inverse_compensated(pid, inverse, S(2)));
  SECTION("a non-finite measurement: the controller's flag shows through") {
    (void)c.step(S(1), S(0));
    (void)c.step(S(1), std::numeric_limits<S>::quiet_NaN());
    CHECK(has(c.faults(), Fault::non_finite_input));
  }
  SECTION("a large error: the inverse's command beyond ±4 V is clamped and flagged") {
    const S u = c.step(S(100), S(0));  // the PID asks for 50 V · 2 µm/V = 100 µm: far beyond 8.2 µm at 4 V
    CHECK(u == S(4));
    CHECK(has(c.faults(), Fault::saturated));
  }
  SECTION("reset: the same inputs give the same outputs again") {
    std::vector<S> first, second;
    for (int k = 0; k < 300; ++k) first.push_back(c.step(S(std::sin(k * 0.03)), S(0.3) * S(std::sin(k * 0.02))));
    c.reset();
    for (int k = 0; k < 300; ++k) second.push_back(c.step(S(std::sin(k * 0.03)), S(0.3) * S(std::sin(k * 0.02))));
    CHECK(first == second);
    c.reset();
    CHECK(c.controller().state().integral == pid.state().integral);  // the parts are back at rest
    CHECK(c.inverse().output() == inverse.output());
  }
  SECTION("refused") {
    CHECK(mentions(make_inverse_compensated(pid, inverse, S(0)).error(), "gain"));
    CHECK(mentions(make_inverse_compensated(pid, inverse, std::numeric_limits<S>::infinity()).error(), "gain"));
    CHECK(mentions(make_inverse_compensated(pid, inverse, S(2), Limits<S>{S(1), S(-1)}).error(), "limits"));
    CHECK(mentions(make_hysteresis_feedforward(pid, inverse, Limits<S>{S(0), S(0)}).error(), "lo < hi"));
  }
}

TEST_CASE("Compensated controllers: step() never allocates", "[control][compensated]") {
  const auto pid = made(Pid<double>::make({.kp = 0.5, .ki = 100, .sample_time = 1e-4}));
  auto p = janaideh<double>();
  p.output_polynomial = {0, 1, 0.02};
  p.domain_lo = -12;
  p.domain_hi = 12;
  const auto inverse = made(PrandtlIshlinskiiInverse<double, 8>::make(p));
  auto c = made(make_inverse_compensated(pid, inverse, 2.0));
  auto f = made(make_hysteresis_feedforward(pid, inverse));
  double sink = 0;
  magctl::test::start_counting_allocations();
  for (int k = 0; k < 1000; ++k) {
    const double y = k % 101 == 0 ? std::numeric_limits<double>::quiet_NaN() : std::sin(k * 0.01);
    sink += c.step(3 * std::sin(k * 0.02), y) + f.step(3 * std::sin(k * 0.02), y);
  }
  c.reset();
  f.reset();
  const long counted = magctl::test::stop_counting_allocations();
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(counted == 0);
  magctl::test::start_counting_allocations();
  auto* probe = new std::vector<double>(10, sink);
  // Keep the probe's allocation: clang elides an unused new/delete pair (allowed since C++14).
  asm volatile("" : : "g"(probe) : "memory");
  CHECK(magctl::test::stop_counting_allocations() > 0);
  delete probe;
#else
  (void)counted;
  (void)sink;
#endif
}
