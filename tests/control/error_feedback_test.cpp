#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/control/error_feedback.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/transfer_function.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_constant;
using magctl::test::mentions;

static_assert(ErrorFeedbackLaw<Pid<float>> && ErrorFeedbackLaw<Pid<double>>);
static_assert(ErrorFeedbackLaw<IncrementalPid<float>> && ErrorFeedbackLaw<IncrementalPid<double>>);
static_assert(Controller<PidController<float>> && Controller<PidController<double>>);
static_assert(Controller<IncrementalPidController<float>> && Controller<IncrementalPidController<double>>);
static_assert(Controller<Pid<double>> && Controller<IncrementalPid<float>>);
static_assert(!ErrorFeedbackLaw<OutputLimiter<double>>);

namespace {

// ---- The thesis's plant (docs/thesis.md, corrections 1, 2): discrete, 4 kHz, num/den corrected ----
constexpr double fs = 4000, ts = 1 / fs, f_ref = 50, amplitude = 30;  // Hz, s, Hz, µm
const std::vector<double> f_poly = {1, -1.2872, 0.29768};
const std::vector<double> b_poly = {7.56088, -7.5816, 0.2708};

template <class S>
TransferFunction<S> thesis_plant(int nk) {
  auto b = Polynomial<S>::make({S(b_poly[0]), S(b_poly[1]), S(b_poly[2])});
  auto f = Polynomial<S>::make({S(f_poly[0]), S(f_poly[1]), S(f_poly[2])});
  REQUIRE(b.ok());
  REQUIRE(f.ok());
  auto g = TransferFunction<S>::make(b.value(), f.value(), nk);
  REQUIRE(g.ok());
  return g.value();
}

// ---- Loop analysis, written out here from the PID's equations (double precision) ----
std::vector<double> conv(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}
std::vector<double> add(std::vector<double> a, const std::vector<double>& b) {
  if (a.size() < b.size()) a.resize(b.size(), 0.0);
  for (std::size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  return a;
}
std::complex<double> eval(const std::vector<double>& p, std::complex<double> w) {  // p(q⁻¹ = w)
  std::complex<double> acc = 0;
  for (std::size_t i = p.size(); i-- > 0;) acc = acc * w + p[i];
  return acc;
}

// C(q) = Nc/Dc for the PID with trapezoidal integral and unfiltered derivative on error:
// kp + (ki T/2)(1 + q⁻¹)/(1 − q⁻¹) + (kd/T)(1 − q⁻¹). Without ki the (1 − q⁻¹) is cancelled.
struct Pid3 {
  double kp, ki, kd;
};
std::vector<double> c_num(Pid3 g) {
  if (g.ki == 0) return {g.kp + g.kd / ts, -g.kd / ts};
  return {g.kp + g.ki * ts / 2 + g.kd / ts, -g.kp + g.ki * ts / 2 - 2 * g.kd / ts, g.kd / ts};
}
std::vector<double> c_den(Pid3 g) { return g.ki == 0 ? std::vector<double>{1} : std::vector<double>{1, -1}; }

// Loop gain L = q^{−d} C G; closed loop stable iff every root of Dc F + q^{−d} Nc B is inside |z| < 1.
double closed_loop_radius(Pid3 g, int d) {
  std::vector<double> delay(static_cast<std::size_t>(d) + 1, 0.0);
  delay.back() = 1;
  const auto cp = add(conv(c_den(g), f_poly), conv(delay, conv(c_num(g), b_poly)));
  auto p = Polynomial<double>::make(std::span<const double>(cp.data(), cp.size()));
  REQUIRE(p.ok());
  return p->spectral_radius();
}

// Steady-state amplitude of e = r − y for r = 30 sin(ωkT): |1/(1 + L(e^{jωT}))| · 30.
double predicted_error_amplitude(Pid3 g, int d) {
  const std::complex<double> w = std::exp(std::complex<double>(0, -2 * std::numbers::pi * f_ref * ts));
  const auto c = eval(c_num(g), w) / eval(c_den(g), w);
  const auto plant = eval(b_poly, w) / eval(f_poly, w);
  return amplitude * std::abs(1.0 / (1.0 + std::pow(w, d) * c * plant));
}

// Amplitude of the 50 Hz component of e over a whole number of periods (80 samples each).
double sine_amplitude(const std::vector<double>& e) {
  double a = 0, b = 0;
  for (std::size_t k = 0; k < e.size(); ++k) {
    const double ph = 2 * std::numbers::pi * f_ref * ts * static_cast<double>(k);
    a += e[k] * std::cos(ph);
    b += e[k] * std::sin(ph);
  }
  return 2 * std::hypot(a, b) / static_cast<double>(e.size());
}

template <class S>
S reference(int k) {
  return S(amplitude * std::sin(2 * std::numbers::pi * f_ref * ts * k));
}

constexpr int settle = 8000;   // 2 s: the slowest closed-loop pole here has |z| < 0.97
constexpr int measure = 800;   // 10 periods

// Delay convention "one sample in the loop": u(k) = C(r(k), y(k)) acts on the plant from the
// next sample on (the D/A is written after the computation), i.e. y = q⁻¹ G u, L = q⁻¹ C G.
template <class Ctrl>
double run_one_sample_delay(Ctrl& ctrl, double* u_peak = nullptr) {
  using S = typename Ctrl::scalar_type;
  auto plant = thesis_plant<S>(0);
  std::vector<double> e;
  S y = 0;  // y(k): the model's output to u(k − 1), u(k − 2), ...
  double peak = 0;
  for (int k = 0; k < settle + measure; ++k) {
    const S r = reference<S>(k);
    const S u = ctrl.step(r, y);
    if (k >= settle) {
      e.push_back(double(r) - double(y));
      peak = std::max(peak, std::abs(double(u)));
    }
    y = plant.step(u);  // b0 u(k) + ..., first measured at k + 1
  }
  if (u_peak) *u_peak = peak;
  return sine_amplitude(e);
}

// Delay convention "none": y(k) = b0 u(k) + (past terms) and u(k) = C(r(k), y(k)); the
// algebraic loop is solved exactly each sample: the law's proposal is affine in y, so two
// probes give its slope, and the plant's past terms come from a copy fed u = 0.
template <class Ctrl>
double run_delay_free(Ctrl& ctrl, double* u_peak = nullptr) {
  using S = typename Ctrl::scalar_type;
  auto plant = thesis_plant<S>(0);
  const S b0 = plant.numerator()[0];
  std::vector<double> e;
  double peak = 0;
  for (int k = 0; k < settle + measure; ++k) {
    const S r = reference<S>(k);
    // Probe around y = r, where the proposal is small (no cancellation in float).
    const S v_r = ctrl.law().propose(r, r);
    const S slope = ctrl.law().propose(r, r + S(1)) - v_r;
    auto past = plant;
    const S y_past = past.step(S(0));
    const S y_star = r + (y_past + b0 * v_r - r) / (S(1) - b0 * slope);
    const S u = ctrl.step(r, y_star);
    REQUIRE_FALSE(has(ctrl.faults(), Fault::saturated));  // else the loop would not be affine
    const S y = plant.step(u);
    REQUIRE(double(y) == Approx(double(y_star)).margin(std::is_same_v<S, float> ? 2e-4 : 1e-9));
    if (k >= settle) {
      e.push_back(double(r) - double(y));
      peak = std::max(peak, std::abs(double(u)));
    }
  }
  if (u_peak) *u_peak = peak;
  return sine_amplitude(e);
}

template <class S>
PidController<S> positional(Pid3 g, S lim = S(4)) {
  auto c = make_error_feedback(Pid<S>::make({.kp = S(g.kp),
                                             .ki = S(g.ki),
                                             .kd = S(g.kd),
                                             .sample_time = S(ts),
                                             .integral_rule = IntegralRule::trapezoidal}),
                               Limits<S>{-lim, lim});
  INFO(c.error().what());
  REQUIRE(c.ok());
  return c.value();
}

template <class S>
IncrementalPidController<S> incremental(Pid3 g, S lim = S(4)) {
  auto c = make_error_feedback(
      IncrementalPid<S>::make({.kp = S(g.kp), .ki = S(g.ki), .kd = S(g.kd), .sample_time = S(ts)}),
      Limits<S>{-lim, lim});
  INFO(c.error().what());
  REQUIRE(c.ok());
  return c.value();
}

}  // namespace

TEMPLATE_TEST_CASE("The thesis's PID controller is a few lines and matches msmc.c's loop", "[control][error_feedback]",
                   float, double) {
  using S = TestType;
  // §4.2 / §5.3.1: Kp = 0.45, Ki = 0, Kd = 1e−5 at 4 kHz, command limited to ±4 V.
  auto pid = make_error_feedback(
      IncrementalPid<S>::make({.kp = S(0.45), .ki = 0, .kd = S(1e-5), .sample_time = S(1.0 / 4000)}),
      Limits<S>{-4, 4});
  REQUIRE(pid.ok());

  // The thesis program's arithmetic, written out: K0 = Kp + Ki/FSAMP/2 + Kd*FSAMP, ...
  const double kp = 0.45, ki = 0, kd = 1e-5, fsamp = 4000;
  const double k0 = kp + ki / fsamp / 2 + kd * fsamp, k1 = -kp + ki / fsamp / 2 - 2 * kd * fsamp, k2 = kd * fsamp;
  double u = 0, e1 = 0, e2 = 0;
  for (int k = 0; k < 400; ++k) {
    const double r = 30 * std::sin(2 * std::numbers::pi * 50 * k / fsamp);
    const double y = (k % 7) - 3.0 + 0.5 * r;  // saturates now and then
    const double e = r - y;
    u = std::clamp(u + k0 * e + k1 * e1 + k2 * e2, -4.0, 4.0);
    e2 = e1;
    e1 = e;
    REQUIRE(double(pid->step(S(r), S(y))) == Approx(u).margin(std::is_same_v<S, float> ? 1e-4 : 1e-12));
  }
}

TEMPLATE_TEST_CASE("ErrorFeedbackController equals the law with the same limits run alone", "[control][error_feedback]",
                   float, double) {
  using S = TestType;
  const PidParams<S> gains{.kp = 1, .ki = 50, .kd = S(0.001), .sample_time = S(0.001), .filter_tf = S(0.002)};
  for_each_constant<AntiWindup::none, AntiWindup::clamping, AntiWindup::back_calculation>([&](auto anti_windup) {
    constexpr AntiWindup aw = decltype(anti_windup)::value;
    auto free_gains = gains;
    free_gains.kt = 100;
    auto limited = free_gains;
    limited.limits = {S(-1), S(2)};
    limited.max_rate = S(0.05);
    auto alone = Pid<S, aw>::make(limited).value();
    auto composed = make_error_feedback(Pid<S, aw>::make(free_gains), Limits<S>{S(-1), S(2)}, S(0.05)).value();
    for (int k = 0; k < 2000; ++k) {
      const S r = S(3) * std::sin(S(0.01) * S(k));
      const S y = S(0.4) * std::sin(S(0.01) * S(k) - S(0.3));
      REQUIRE(composed.step(r, y) == alone.step(r, y));
      REQUIRE(composed.faults() == alone.faults());
    }
  });
  auto inc_alone = IncrementalPid<S>::make({.kp = 1, .ki = 50, .sample_time = S(0.001), .limits = {S(-1), S(1)}}).value();
  auto inc_composed =
      make_error_feedback(IncrementalPid<S>::make({.kp = 1, .ki = 50, .sample_time = S(0.001)}), Limits<S>{S(-1), S(1)})
          .value();
  for (int k = 0; k < 2000; ++k) {
    const S r = S(3) * std::sin(S(0.01) * S(k));
    REQUIRE(inc_composed.step(r, S(0)) == inc_alone.step(r, S(0)));
  }
}

TEMPLATE_TEST_CASE("ErrorFeedbackController refuses limits in two places and invalid limits", "[control][error_feedback]",
                   float, double) {
  using S = TestType;
  auto law = Pid<S>::make({.kp = 1, .sample_time = S(0.001), .limits = {S(-4), S(4)}});
  REQUIRE(law.ok());
  auto twice = make_error_feedback(law, Limits<S>{S(-4), S(4)});
  REQUIRE_FALSE(twice.ok());
  CHECK(twice.error().code == ErrorCode::invalid_argument);
  CHECK(mentions(twice.error(), "law's own limits"));

  auto inverted = make_error_feedback(Pid<S>::make({.kp = 1, .sample_time = S(0.001)}), Limits<S>{S(4), S(-4)});
  REQUIRE_FALSE(inverted.ok());
  CHECK(mentions(inverted.error(), "ErrorFeedbackController: limits.lo = 4"));
  auto bad_rate =
      make_error_feedback(IncrementalPid<S>::make({.kp = 1, .sample_time = S(0.001)}), Limits<S>{}, S(-1));
  REQUIRE_FALSE(bad_rate.ok());
  CHECK(mentions(bad_rate.error(), "max_rate_per_sample"));
  // The law's own error is passed on unchanged.
  auto bad_law = make_error_feedback(Pid<S>::make({.kp = -1, .sample_time = S(0.001)}), Limits<S>{S(-4), S(4)});
  REQUIRE_FALSE(bad_law.ok());
  CHECK(mentions(bad_law.error(), "Pid: kp = -1"));
}

TEMPLATE_TEST_CASE("ErrorFeedbackController holds on non-finite input, stays in its limits and recovers",
                   "[control][error_feedback]", float, double) {
  using S = TestType;
  auto ctrl = positional<S>({2, 100, 1e-4});
  auto twin = ctrl;
  S u = 0;
  for (int k = 0; k < 50; ++k) {
    u = ctrl.step(reference<S>(k), S(0.5) * reference<S>(k));
    (void)twin.step(reference<S>(k), S(0.5) * reference<S>(k));
  }
  for (S bad : {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity()}) {
    const S held = ctrl.step(S(1), bad);
    CHECK(held == u);
    CHECK(std::abs(held) <= S(4));
    CHECK(has(ctrl.faults(), Fault::non_finite_input));
    CHECK(ctrl.step(bad, S(0), S(0)) == u);
    CHECK(ctrl.step(S(0), S(0), bad) == u);
  }
  for (int k = 50; k < 100; ++k) {
    CHECK(ctrl.step(reference<S>(k), S(0.5) * reference<S>(k)) == twin.step(reference<S>(k), S(0.5) * reference<S>(k)));
    CHECK_FALSE(has(ctrl.faults(), Fault::non_finite_input));
  }
  ctrl.reset();
  CHECK(ctrl.output() == S(0));
}

TEMPLATE_TEST_CASE("ErrorFeedbackController passes manual mode through to the law, bumplessly",
                   "[control][error_feedback]", float, double) {
  using S = TestType;
  auto ctrl = positional<S>({1, 10, 0}, S(2));
  REQUIRE(ctrl.law().set_manual(S(3)).ok());
  CHECK(ctrl.step(S(1), S(0)) == S(2));  // limited by the controller's limits
  CHECK(has(ctrl.faults(), Fault::saturated));
  REQUIRE(ctrl.law().set_manual(S(1.25)).ok());
  for (int k = 0; k < 5; ++k) CHECK(ctrl.step(S(1), S(0.5)) == S(1.25));
  ctrl.law().set_auto();
  // e = 0.5 held: the first automatic step adds only ki T/2 (e + e) = 10/4000 · 0.5.
  CHECK(double(ctrl.step(S(1), S(0.5))) == Approx(1.25 + 10.0 / 4000 * 0.5).epsilon(1e-6));
}

TEMPLATE_TEST_CASE("ErrorFeedbackController gain changes through law() are bumpless", "[control][error_feedback]",
                   float, double) {
  using S = TestType;
  auto pos = positional<S>({1, 10, 1e-5});
  auto inc = incremental<S>({1, 10, 1e-5});
  S u_pos = 0, u_inc = 0;
  for (int k = 0; k < 50; ++k) {
    u_pos = pos.step(S(1), S(0.5));
    u_inc = inc.step(S(1), S(0.5));
  }
  auto p = pos.law().params();
  p.kp = 3;
  p.ki = 20;
  REQUIRE(pos.law().set_params(p).ok());
  auto q = inc.law().params();
  q.kp = 3;
  q.ki = 20;
  REQUIRE(inc.law().set_params(q).ok());
  // e = 0.5 held: the step after the change is the new ki T e only (an unadjusted switch: +1).
  const double expected = 20.0 / 4000 * 0.5;
  CHECK(double(pos.step(S(1), S(0.5)) - u_pos) == Approx(expected).epsilon(1e-3));
  CHECK(double(inc.step(S(1), S(0.5)) - u_inc) == Approx(expected).epsilon(1e-3));
}

TEMPLATE_TEST_CASE("Closed loop on the thesis's model, one-sample delay: tracking error as predicted",
                   "[control][error_feedback][closed_loop]", float, double) {
  using S = TestType;
  // Stability first: the thesis's experimental gains are unstable with any delay (erratum 10).
  const Pid3 thesis{0.45, 0, 1e-5};
  CHECK(closed_loop_radius(thesis, 1) == Approx(3.5).epsilon(0.01));
  CHECK(closed_loop_radius(thesis, 3) == Approx(1.6).epsilon(0.02));  // with the 3-sample dead time
  // A PI that is stable with the delay: |z|max = 0.965 (the plant's zero at 0.966 nearly cancels).
  const Pid3 pi{0.1, 800, 0};
  const double radius = closed_loop_radius(pi, 1);
  CAPTURE(radius);
  REQUIRE(radius < 0.97);
  const double predicted = predicted_error_amplitude(pi, 1);
  CAPTURE(predicted);
  CHECK(predicted == Approx(1.07).epsilon(0.01));  // vs 14.4 µm for the P part alone

  double u_peak = 0;
  auto pos = positional<S>(pi);
  const double measured_pos = run_one_sample_delay(pos, &u_peak);
  CAPTURE(measured_pos, u_peak);
  CHECK(u_peak < 4);  // never saturated: the linear prediction applies
  CHECK(measured_pos == Approx(predicted).epsilon(0.01));

  auto inc = incremental<S>(pi);
  const double measured_inc = run_one_sample_delay(inc);
  CAPTURE(measured_inc);
  CHECK(measured_inc == Approx(predicted).epsilon(0.01));
}

TEMPLATE_TEST_CASE("Closed loop on the thesis's model, no delay: erratum 10's numbers", "[control][error_feedback][closed_loop]",
                   float, double) {
  using S = TestType;
  struct Case {
    Pid3 gains;
    double published;  // µm, docs/thesis.md, correction 10
  };
  // Kp = 0.45, Kd = 1e−5 (the experiment) and Kp = 20, Kd = 1e−4 (thesis Fig. 4.10).
  for (const Case& c : {Case{{0.45, 0, 1e-5}, 5.03}, Case{{20, 0, 1e-4}, 0.135}}) {
    const double radius = closed_loop_radius(c.gains, 0);
    const double predicted = predicted_error_amplitude(c.gains, 0);
    CAPTURE(c.gains.kp, radius, predicted);
    REQUIRE(radius < 1);
    CHECK(predicted == Approx(c.published).epsilon(0.01));
    double u_peak = 0;
    auto pos = positional<S>(c.gains);
    const double measured = run_delay_free(pos, &u_peak);
    CAPTURE(measured, u_peak);
    CHECK(measured == Approx(predicted).epsilon(0.01));
    auto inc = incremental<S>(c.gains);
    CHECK(run_delay_free(inc) == Approx(predicted).epsilon(0.01));
  }
}

TEST_CASE("Erratum 10: the largest stable proportional gain with dead time", "[control][error_feedback][closed_loop]") {
  // Bisection on the closed-loop spectral radius of 1 + q^{−d} Kp G = 0.
  auto largest_stable_kp = [](int d) {
    double lo = 0, hi = 1;
    for (int i = 0; i < 40; ++i) {
      const double mid = (lo + hi) / 2;
      (closed_loop_radius({mid, 0, 0}, d) < 1 ? lo : hi) = mid;
    }
    return lo;
  };
  const double k1 = largest_stable_kp(1), k3 = largest_stable_kp(3), k4 = largest_stable_kp(4);
  CAPTURE(k1, k3, k4);
  // Computed here: 0.168, 0.117 and 0.110 (docs/thesis.md rounds the last to 0.10).
  CHECK(k1 == Approx(0.17).margin(0.005));
  CHECK(k3 == Approx(0.12).margin(0.005));
  CHECK(k4 == Approx(0.10).margin(0.01));
  CHECK(k4 < k3);
  // Delay-free, the same plant takes Kp = 20.
  CHECK(closed_loop_radius({20, 0, 0}, 0) < 1);
}

TEMPLATE_TEST_CASE("The thesis's gains with a one-sample delay do not track: the loop diverges into the limits",
                   "[control][error_feedback][closed_loop]", float, double) {
  using S = TestType;
  auto ctrl = positional<S>({0.45, 0, 1e-5});
  auto plant = thesis_plant<S>(0);
  S y = 0;
  int saturated = 0;
  std::vector<double> e;
  for (int k = 0; k < settle + measure; ++k) {
    const S r = reference<S>(k);
    const S u = ctrl.step(r, y);
    if (k >= settle) {
      saturated += has(ctrl.faults(), Fault::saturated) ? 1 : 0;
      e.push_back(double(r) - double(y));
    }
    REQUIRE(std::abs(u) <= S(4));
    y = plant.step(u);
  }
  CAPTURE(saturated);
  CHECK(saturated > measure / 2);  // bang-bang between ±4 V
  double worst = 0;
  for (double x : e) worst = std::max(worst, std::abs(x));
  CAPTURE(worst);
  CHECK(worst > amplitude);  // worse than no control at all (e = r), nothing like 5.03 µm
}
