#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "magctl/control/error_feedback.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/model/transfer_function.hpp"

using namespace magctl;

static_assert(Plant<TransferFunction<float>>);
static_assert(Plant<TransferFunction<double, 8, 3>>);

namespace {

template <class S>
Polynomial<S> poly(std::initializer_list<S> c) {
  return Polynomial<S>::make(c).value();
}

// The naive difference equation f0 y(t) = Σ bᵢ u(t−nk−i) − Σ_{j≥1} fⱼ y(t−j), in double.
std::vector<double> difference_equation(const std::vector<double>& b, const std::vector<double>& f, int nk,
                                        const std::vector<double>& u) {
  std::vector<double> y(u.size(), 0.0);
  for (int t = 0; t < static_cast<int>(u.size()); ++t) {
    double acc = 0.0;
    for (int i = 0; i < static_cast<int>(b.size()); ++i)
      if (t - nk - i >= 0) acc += b[i] * u[t - nk - i];
    for (int j = 1; j < static_cast<int>(f.size()); ++j)
      if (t - j >= 0) acc -= f[j] * y[t - j];
    y[t] = acc / f[0];
  }
  return y;
}

// G(e^{jθ}) written out: Σ bₖ e^{−jθk} · e^{−jθ nk} / Σ fₖ e^{−jθk}, in double.
std::complex<double> rational(const std::vector<double>& b, const std::vector<double>& f, int nk, double theta) {
  std::complex<double> num = 0.0, den = 0.0;
  for (std::size_t k = 0; k < b.size(); ++k) num += b[k] * std::exp(std::complex<double>(0, -theta * double(k)));
  for (std::size_t k = 0; k < f.size(); ++k) den += f[k] * std::exp(std::complex<double>(0, -theta * double(k)));
  return num * std::exp(std::complex<double>(0, -theta * nk)) / den;
}

template <class S>
double tol() {
  return std::is_same_v<S, float> ? 2e-5 : 1e-12;
}

}  // namespace

TEMPLATE_TEST_CASE("First-order step response is K(1 - a^k)", "[model][tf]", float, double) {
  using S = TestType;
  // G = K(1−a) q⁻¹ / (1 − a q⁻¹): unit DC gain times K, one sample of dead time.
  const S K = S(2.5), a = S(0.8);
  auto tf = TransferFunction<S>::make(poly<S>({K * (1 - a)}), poly<S>({S(1), -a}), 1);
  REQUIRE(tf.ok());
  for (int k = 0; k < 60; ++k) {
    const S y = tf->step(S(1));
    const double expected = double(K) * (1.0 - std::pow(double(a), k));
    CHECK(y == Approx(expected).margin(10 * tol<S>()));
  }
  CHECK(tf->dc_gain().value() == Approx(K).epsilon(tol<S>()));
  CHECK(tf->order() == 1);
  CHECK(tf->delay() == 1);
}

TEMPLATE_TEST_CASE("Impulse and random responses match the difference equation", "[model][tf]", float, double) {
  using S = TestType;
  // f0 = 2 exercises the normalisation; poles 0.9·e^{±j0.5}/… stable; nb > nf + 1 on purpose.
  const std::vector<double> b = {0.5, -0.3, 0.2, 0.1};
  const std::vector<double> f = {2.0, -2.4, 1.28};  // monic: 1 − 1.2 q⁻¹ + 0.64 q⁻², |z| = 0.8
  const int nk = 2;
  auto tf = TransferFunction<S>::make(poly<S>({S(0.5), S(-0.3), S(0.2), S(0.1)}),
                                      poly<S>({S(2), S(-2.4), S(1.28)}), nk)
                .value();
  CHECK(tf.denominator().is_monic());
  CHECK(tf.denominator()[1] == Approx(-1.2));
  CHECK(tf.numerator()[0] == Approx(0.25));
  CHECK(tf.order() == 3);
  CHECK(tf.is_stable());

  std::vector<double> impulse(80, 0.0);
  impulse[0] = 1.0;
  const auto h = difference_equation(b, f, nk, impulse);
  for (std::size_t t = 0; t < impulse.size(); ++t) CHECK(tf.step(S(impulse[t])) == Approx(h[t]).margin(tol<S>()));
  CHECK(h[0] == 0.0);
  CHECK(h[1] == 0.0);
  CHECK(h[2] == Approx(0.25));

  std::vector<double> u(200);
  for (std::size_t t = 0; t < u.size(); ++t) u[t] = std::sin(0.37 * double(t)) + 0.5 * std::cos(1.9 * double(t));
  const auto y = difference_equation(b, f, nk, u);
  tf.reset();
  for (std::size_t t = 0; t < u.size(); ++t) CHECK(tf.step(S(u[t])) == Approx(y[t]).margin(20 * tol<S>()));
}

TEMPLATE_TEST_CASE("An FIR transfer function is a convolution", "[model][tf]", float, double) {
  using S = TestType;
  // The thesis's time-delay model, eq. 3.8: y(n) = 2.88980 x(n) + 6.156454 x(n−4).
  auto tf = TransferFunction<S>::make(poly<S>({S(2.88980), S(0), S(0), S(0), S(6.156454)}), Polynomial<S>{}, 0).value();
  std::vector<S> u(50), y(50);
  for (std::size_t t = 0; t < u.size(); ++t) u[t] = S(std::sin(0.2 * double(t)));
  REQUIRE(tf.simulate(u, y).ok());
  for (std::size_t t = 0; t < u.size(); ++t) {
    const double expected = 2.88980 * double(u[t]) + (t >= 4 ? 6.156454 * double(u[t - 4]) : 0.0);
    CHECK(y[t] == Approx(expected).margin(10 * tol<S>()));
  }
  CHECK(tf.poles().size() == 0);
  CHECK(tf.dc_gain().value() == Approx(2.88980 + 6.156454).epsilon(tol<S>()));
}

TEMPLATE_TEST_CASE("Dead time shifts the response by exactly nk samples", "[model][tf]", float, double) {
  using S = TestType;
  const auto b = poly<S>({S(1), S(0.5)});
  const auto f = poly<S>({S(1), S(-0.7), S(0.1)});
  auto g0 = TransferFunction<S>::make(b, f, 0).value();
  auto g5 = TransferFunction<S>::make(b, f, 5).value();
  std::vector<S> u(64), y0(64), y5(64);
  for (std::size_t t = 0; t < u.size(); ++t) u[t] = S(std::cos(0.3 * double(t)) + (t % 7 == 0 ? 1.0 : 0.0));
  REQUIRE(g0.simulate(u, y0).ok());
  REQUIRE(g5.simulate(u, y5).ok());
  for (std::size_t t = 0; t < 5; ++t) CHECK(y5[t] == S(0));
  for (std::size_t t = 5; t < u.size(); ++t) CHECK(y5[t] == y0[t - 5]);  // same arithmetic, exactly
  // Same magnitude, phase lowered by 5θ.
  const S theta = S(0.4);
  CHECK(std::abs(g5.response_at_angle(theta)) == Approx(std::abs(g0.response_at_angle(theta))).epsilon(tol<S>()));
  const std::complex<double> ratio = std::complex<double>(g5.response_at_angle(theta)) /
                                     std::complex<double>(g0.response_at_angle(theta));
  CHECK(std::arg(ratio) == Approx(-5 * 0.4).margin(10 * tol<S>()));
}

TEMPLATE_TEST_CASE("simulate equals repeated step from rest", "[model][tf]", float, double) {
  using S = TestType;
  auto tf = TransferFunction<S>::make(poly<S>({S(0.3), S(0.2)}), poly<S>({S(1), S(-0.5)}), 3).value();
  std::vector<S> u(40), y(40), y_step(40);
  for (std::size_t t = 0; t < u.size(); ++t) u[t] = S(t % 5) - S(2);
  auto ref = tf;
  for (std::size_t t = 0; t < u.size(); ++t) y_step[t] = ref.step(u[t]);
  // Dirty the state first: simulate must start from rest anyway.
  for (int i = 0; i < 10; ++i) (void)tf.step(S(3));
  REQUIRE(tf.simulate(u, y).ok());
  for (std::size_t t = 0; t < u.size(); ++t) CHECK(y[t] == y_step[t]);
  // The state is left at the end of the record: step continues it.
  CHECK(tf.step(S(1)) == ref.step(S(1)));
  // In place.
  std::vector<S> w = u;
  REQUIRE(tf.simulate(w, w).ok());
  for (std::size_t t = 0; t < u.size(); ++t) CHECK(w[t] == y_step[t]);
}

TEMPLATE_TEST_CASE("Frequency response equals the rational function evaluated directly", "[model][tf]", float,
                   double) {
  using S = TestType;
  const std::vector<double> b = {0.4, -0.1, 0.3};
  const std::vector<double> f = {1.0, -1.1, 0.3};
  const int nk = 2;
  auto tf = TransferFunction<S>::make(poly<S>({S(0.4), S(-0.1), S(0.3)}), poly<S>({S(1), S(-1.1), S(0.3)}), nk)
                .value();
  const double fs = 1000.0;
  for (double freq : {0.0, 1.0, 37.5, 100.0, 250.0, 499.0, 500.0}) {
    const auto expected = rational(b, f, nk, 2 * std::numbers::pi * freq / fs);
    const auto g = tf.frequency_response(S(freq), S(fs)).value();
    CHECK(double(g.real()) == Approx(expected.real()).margin(50 * tol<S>()));
    CHECK(double(g.imag()) == Approx(expected.imag()).margin(50 * tol<S>()));
    CHECK(double(tf.magnitude(S(freq), S(fs)).value()) == Approx(std::abs(expected)).margin(50 * tol<S>()));
    CHECK(double(tf.phase(S(freq), S(fs)).value()) == Approx(std::arg(expected)).margin(50 * tol<S>()));
  }
  // At 0 Hz the response is the DC gain; evaluate(z) agrees on the unit circle.
  CHECK(double(tf.frequency_response(S(0), S(fs))->real()) == Approx(double(tf.dc_gain().value())).epsilon(tol<S>()));
  const auto z = std::polar(S(1), S(0.9));
  const auto e = rational(b, f, nk, 0.9);
  CHECK(double(std::abs(tf.evaluate(z))) == Approx(std::abs(e)).epsilon(50 * tol<S>()));
}

TEMPLATE_TEST_CASE("Frequency response: 0 <= f <= fs/2 or an Error naming f (the rule of model/detail/frequency.hpp)",
                   "[model][tf]", float, double) {
  using S = TestType;
  // 1/(1 − 0.5 q⁻¹): at f = 0, 1/(1 − 0.5) = 2; at Nyquist q⁻¹ = −1, 1/(1 + 0.5) = 2/3.
  auto tf = TransferFunction<S>::make(poly<S>({S(1)}), poly<S>({S(1), S(-0.5)}), 0).value();
  const S inf = std::numeric_limits<S>::infinity();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S fs = S(100), nyquist = S(50);
  const auto at = [&](S f) { return tf.frequency_response(f, fs); };
  REQUIRE(at(S(0)).ok());
  CHECK(double(at(S(0))->real()) == Approx(2.0).epsilon(tol<S>()));
  CHECK(double(at(S(0))->imag()) == Approx(0.0).margin(tol<S>()));
  REQUIRE(at(nyquist).ok());  // the Nyquist frequency itself is valid
  CHECK(double(at(nyquist)->real()) == Approx(1 / 1.5).epsilon(tol<S>()));
  CHECK(double(at(nyquist)->imag()) == Approx(0.0).margin(10 * tol<S>()));
  // One ulp above fs/2 is fs/2 within rounding (4 ε); sixteen ulps above is refused.
  S above = nyquist;
  CHECK(at(std::nextafter(nyquist, inf)).ok());
  for (int i = 0; i < 16; ++i) above = std::nextafter(above, inf);
  const S below_zero = -std::numeric_limits<S>::denorm_min();
  struct Bad {
    S f, fs;
    ErrorCode code;
    const char* text;
  };
  for (const Bad& bad : std::vector<Bad>{{above, fs, ErrorCode::invalid_argument, "above the Nyquist frequency fs/2 = 50 Hz"},
                                         {S(50.001), fs, ErrorCode::invalid_argument, "above the Nyquist frequency"},
                                         {S(1000), fs, ErrorCode::invalid_argument, "above the Nyquist frequency"},
                                         {S(-1), fs, ErrorCode::invalid_argument, "f = -1 Hz must be >= 0"},
                                         {below_zero, fs, ErrorCode::invalid_argument, "must be >= 0"},
                                         {nan, fs, ErrorCode::non_finite, "f = nan Hz is not finite"},
                                         {inf, fs, ErrorCode::non_finite, "f = inf Hz is not finite"},
                                         {S(10), S(0), ErrorCode::invalid_argument, "fs = 0 Hz must be > 0"},
                                         {S(10), S(-100), ErrorCode::invalid_argument, "fs = -100 Hz must be > 0"},
                                         {S(10), inf, ErrorCode::non_finite, "fs = inf Hz is not finite"},
                                         {S(10), nan, ErrorCode::non_finite, "fs = nan Hz is not finite"}}) {
    const auto g = tf.frequency_response(bad.f, bad.fs);
    INFO("f = " << bad.f << ", fs = " << bad.fs);
    REQUIRE_FALSE(g.ok());
    CHECK(g.error().code == bad.code);
    const std::string what(g.error().what());
    CHECK_THAT(what, Catch::Contains("TransferFunction::frequency_response") && Catch::Contains(bad.text));
    CHECK_FALSE(tf.magnitude(bad.f, bad.fs).ok());
    CHECK_FALSE(tf.phase(bad.f, bad.fs).ok());
    CHECK(tf.magnitude(bad.f, bad.fs).error().code == bad.code);
  }
  // A pole on the unit circle at the evaluated frequency: 1/(1 + q⁻²) has poles z = ±j, i.e. at
  // fs/4 = 25 Hz; the gain is infinite there, finite beside it.
  auto osc = TransferFunction<S>::make(poly<S>({S(1)}), poly<S>({S(1), S(0), S(1)}), 0).value();
  const auto on_pole = osc.frequency_response(S(25), fs);
  REQUIRE_FALSE(on_pole.ok());
  CHECK(on_pole.error().code == ErrorCode::unstable);
  CHECK_THAT(std::string(on_pole.error().what()), Catch::Contains("pole on the unit circle at f = 25 Hz"));
  // Beside it: |1/(1 + e^{−2jθ})| = 1/|2 cos θ| at θ = 2π·20/100.
  CHECK(double(osc.magnitude(S(20), fs).value()) ==
        Approx(1 / std::abs(2 * std::cos(2 * std::numbers::pi * 20 / 100))).epsilon(10 * tol<S>()));
  // The unchecked spelling still evaluates any angle (here above π: aliased onto −θ's conjugate).
  CHECK(std::abs(std::complex<double>(tf.response_at_angle(S(4))) - std::conj(std::complex<double>(tf.response_at_angle(S(2 * std::numbers::pi - 4))))) < 10 * tol<S>());
}

TEMPLATE_TEST_CASE("The thesis's model read as discrete time (docs/thesis.md, correction 1)", "[model][tf][thesis]", float,
                   double) {
  using S = TestType;
  const auto b = poly<S>({S(7.56088), S(-7.5816), S(0.2708)});
  const auto f = poly<S>({S(1), S(-1.2872), S(0.29768)});
  auto g0 = TransferFunction<S>::make(b, f, 0).value();
  auto g3 = TransferFunction<S>::make(b, f, 3).value();
  const double fs = 4000.0, freq = 50.0, theta = 2 * std::numbers::pi * freq / fs;

  // DC gain B(1)/F(1) = 0.25008 / 0.01048 = 23.8626… µm/V, printed as 23.9.
  const double dc = (7.56088 - 7.5816 + 0.2708) / (1 - 1.2872 + 0.29768);
  CHECK(dc == Approx(23.8626).margin(1e-4));
  CHECK(double(g0.dc_gain().value()) == Approx(dc).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-10));
  CHECK(double(g0.dc_gain().value()) == Approx(23.9).margin(0.05));
  CHECK(double(g3.dc_gain().value()) == Approx(dc).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-10));

  // 50 Hz at 4 kHz: |G| ≈ 11.1 µm/V, phase ≈ −15° (nk = 0), as printed.
  const auto g = g0.frequency_response(S(freq), S(fs)).value();
  const auto expected = rational({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 0, theta);
  CHECK(double(std::abs(g)) == Approx(std::abs(expected)).epsilon(std::is_same_v<S, float> ? 1e-5 : 1e-12));
  CHECK(double(std::abs(g)) == Approx(11.1).margin(0.05));
  const double deg = 180.0 / std::numbers::pi;
  CHECK(double(std::arg(g)) * deg == Approx(-15.0).margin(0.5));
  // nk = 3 keeps the gain and adds −3ωT = −13.5° of phase.
  const auto g_3 = g3.frequency_response(S(freq), S(fs)).value();
  CHECK(double(std::abs(g_3)) == Approx(double(std::abs(g))).epsilon(1e-5));
  CHECK(double(std::arg(g_3) - std::arg(g)) * deg == Approx(-3 * theta * deg).margin(1e-3));
  CHECK(-3 * theta * deg == Approx(-13.5));
  // The phases docs/state-space.md quotes: −14.85° (nk = 0) and −28.35° (nk = 3), from the
  // rational function written out (`rational`), and the model's response agrees.
  const auto expected_3 = rational({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 3, theta);
  CHECK(std::arg(expected) * deg == Approx(-14.85).margin(0.005));
  CHECK(std::arg(expected_3) * deg == Approx(-28.35).margin(0.005));
  CHECK(double(std::arg(g_3)) * deg == Approx(std::arg(expected_3) * deg).margin(std::is_same_v<S, float> ? 1e-3 : 1e-9));
  CHECK(double(g3.phase(S(freq), S(fs)).value()) == Approx(double(std::arg(g_3))).margin(1e-6));
  // The other points docs/model.md quotes (fs = 4 kHz, nk = 0): gain in µm/V, phase in degrees,
  // to the digits printed there; the written-out rational function and the model agree.
  struct Point {
    double hz, gain, gain_margin, deg;
  };
  for (const Point& pt : {Point{10, 18.15, 0.005, -22.2}, Point{40, 11.48, 0.005, -17.0}, Point{50, 11.0841, 0.00005, -14.85},
                          Point{60, 10.85, 0.005, -13.3}, Point{100, 10.46, 0.005, -10.5}, Point{1000, 7.17, 0.005, -15.3}}) {
    INFO(pt.hz << " Hz");
    const auto ref = rational({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 0, 2 * std::numbers::pi * pt.hz / fs);
    CHECK(std::abs(ref) == Approx(pt.gain).margin(pt.gain_margin));
    CHECK(std::arg(ref) * deg == Approx(pt.deg).margin(pt.hz == 50 ? 0.005 : 0.05));
    CHECK(double(g0.magnitude(S(pt.hz), S(fs)).value()) == Approx(std::abs(ref)).epsilon(std::is_same_v<S, float> ? 1e-5 : 1e-12));
    CHECK(double(g0.phase(S(pt.hz), S(fs)).value()) == Approx(std::arg(ref)).margin(std::is_same_v<S, float> ? 1e-5 : 1e-12));
  }
  // At Nyquist q⁻¹ = −1: B(−1)/F(−1) = 15.41328 / 2.58488 ≈ 5.96 µm/V (docs/thesis.md, correction 10's 6.0).
  const double nyq = (7.56088 + 7.5816 + 0.2708) / (1 + 1.2872 + 0.29768);
  CHECK(double(g0.magnitude(S(fs / 2), S(fs)).value()) == Approx(nyq).epsilon(1e-5));
  CHECK(nyq == Approx(6.0).margin(0.05));

  // Poles: roots of z² − 1.2872 z + 0.29768 (0.985, 0.302); zeros: roots of 7.56088 z² − 7.5816 z + 0.2708.
  auto sorted = [](const auto& r) {
    std::vector<double> v;
    for (Index i = 0; i < r.size(); ++i) {
      CHECK(std::abs(double(r[i].imag())) < 1e-6);
      v.push_back(double(r[i].real()));
    }
    std::sort(v.begin(), v.end());
    return v;
  };
  const auto p = sorted(g0.poles());
  const auto z = sorted(g0.zeros());
  REQUIRE(p.size() == 2);
  REQUIRE(z.size() == 2);
  const double dp = std::sqrt(1.2872 * 1.2872 - 4 * 0.29768);
  const double dz = std::sqrt(7.5816 * 7.5816 - 4 * 7.56088 * 0.2708);
  const double e = std::is_same_v<S, float> ? 1e-4 : 1e-10;
  CHECK(p[0] == Approx((1.2872 - dp) / 2).epsilon(e));
  CHECK(p[1] == Approx((1.2872 + dp) / 2).epsilon(e));
  CHECK(z[0] == Approx((7.5816 - dz) / (2 * 7.56088)).epsilon(std::is_same_v<S, float> ? 1e-3 : 1e-9));
  CHECK(z[1] == Approx((7.5816 + dz) / (2 * 7.56088)).epsilon(e));
  CHECK(z[1] == Approx(0.966).margin(5e-4));  // the near pole–zero pair of erratum 4
  CHECK(g0.is_stable());
  // The digits docs/model.md's table prints, from the closed forms above.
  CHECK((1.2872 + dp) / 2 == Approx(0.984981).margin(5e-7));
  CHECK((1.2872 - dp) / 2 == Approx(0.302219).margin(5e-7));
  CHECK((7.5816 + dz) / (2 * 7.56088) == Approx(0.965650).margin(5e-7));
  CHECK((7.5816 - dz) / (2 * 7.56088) == Approx(0.037090).margin(5e-7));
  CHECK(7.56088 - 7.5816 + 0.2708 == Approx(0.25008).margin(1e-12));
  CHECK(1 - 1.2872 + 0.29768 == Approx(0.01048).margin(1e-12));
  CHECK(7.56088 + 7.5816 + 0.2708 == Approx(15.41328).margin(1e-12));
  CHECK(1 + 1.2872 + 0.29768 == Approx(2.58488).margin(1e-12));
  CHECK(nyq == Approx(5.9629).margin(5e-5));
  CHECK(theta == Approx(0.0785).margin(5e-5));
}

TEMPLATE_TEST_CASE("dc_gain refuses a pole at z = 1", "[model][tf]", float, double) {
  using S = TestType;
  auto integ = TransferFunction<S>::make(poly<S>({S(1)}), poly<S>({S(1), S(-1)}), 0).value();
  auto r = integ.dc_gain();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  // (1 − q⁻¹)(1 − 0.5 q⁻¹): F(1) = 0 exactly, the other pole is stable.
  auto g = TransferFunction<S>::make(poly<S>({S(2)}), poly<S>({S(1), S(-1.5), S(0.5)}), 1).value();
  CHECK(g.dc_gain().error().code == ErrorCode::unstable);
  // A root on the unit circle: in float the companion eigenvalue may land at 1 − ε, so
  // is_stable() on a marginal pole is decided by rounding; check the radius instead.
  CHECK(g.denominator().spectral_radius() == Approx(1).epsilon(1e-5));
  // Unstable but no pole at 1: the value G(1) is still given.
  auto u = TransferFunction<S>::make(poly<S>({S(1)}), poly<S>({S(1), S(-2)}), 0).value();
  CHECK(u.dc_gain().value() == Approx(-1));
  CHECK_FALSE(u.is_stable());
}

TEMPLATE_TEST_CASE("Bad parameters are refused with the right code", "[model][tf]", float, double) {
  using S = TestType;
  using TF = TransferFunction<S, 8, 3>;
  using P = Polynomial<S, 8>;
  const auto b = P::make({S(1), S(0.5)}).value();
  const auto f = P::make({S(1), S(-0.5)}).value();
  REQUIRE(TF::make(b, f, 3).ok());
  CHECK(TF::make(b, f, 4).error().code == ErrorCode::invalid_argument);   // nk > MaxDelay
  CHECK(TF::make(b, f, -1).error().code == ErrorCode::invalid_argument);  // nk < 0
  const auto f0 = P::make({S(0), S(1)}).value();
  auto r = TF::make(b, f0, 0);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::invalid_argument);
  CHECK(r.error().what().find("f0") != std::string_view::npos);
  // Non-finite coefficients never reach a polynomial …
  CHECK(P::make({S(1), std::numeric_limits<S>::quiet_NaN()}).error().code == ErrorCode::non_finite);
  CHECK(P::make({S(1), std::numeric_limits<S>::infinity()}).error().code == ErrorCode::non_finite);
  // … but normalising by a tiny f0 can overflow one.
  const S tiny = std::is_same_v<S, float> ? S(1e-30) : S(1e-300);
  const S big = std::is_same_v<S, float> ? S(1e10) : S(1e10);
  auto o = TF::make(P::make({big}).value(), P::make({tiny, S(1)}).value(), 0);
  REQUIRE_FALSE(o.ok());
  CHECK(o.error().code == ErrorCode::non_finite);
}

TEMPLATE_TEST_CASE("simulate refuses bad records and leaves everything untouched", "[model][tf]", float, double) {
  using S = TestType;
  auto tf = TransferFunction<S>::make(poly<S>({S(1), S(0.5)}), poly<S>({S(1), S(-0.5)}), 2).value();
  for (int i = 0; i < 5; ++i) (void)tf.step(S(1));
  auto before = tf;
  std::vector<S> u(10, S(1)), y(9, S(42));
  auto st = tf.simulate(u, y);
  REQUIRE_FALSE(st.ok());
  CHECK(st.error().code == ErrorCode::size_mismatch);
  CHECK(std::all_of(y.begin(), y.end(), [](S v) { return v == S(42); }));
  CHECK(tf.step(S(0.25)) == before.step(S(0.25)));  // state untouched

  std::vector<S> y10(10, S(42));
  u[6] = std::numeric_limits<S>::quiet_NaN();
  auto st2 = tf.simulate(u, y10);
  REQUIRE_FALSE(st2.ok());
  CHECK(st2.error().code == ErrorCode::non_finite);
  CHECK(st2.error().what().find("6") != std::string_view::npos);
  CHECK(std::all_of(y10.begin(), y10.end(), [](S v) { return v == S(42); }));
  CHECK(tf.step(S(0.75)) == before.step(S(0.75)));
}

TEMPLATE_TEST_CASE("A non-finite input to step is held out of the state", "[model][tf]", float, double) {
  using S = TestType;
  auto tf = TransferFunction<S>::make(poly<S>({S(0.2), S(0.1)}), poly<S>({S(1), S(-0.6)}), 1).value();
  auto ref = tf;
  const std::vector<S> u = {S(1), S(2), std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity(), S(-1)};
  const std::vector<S> held = {S(1), S(2), S(2), S(2), S(-1)};  // last finite input repeated
  for (std::size_t t = 0; t < u.size(); ++t) {
    const S y = tf.step(u[t]);
    CHECK(std::isfinite(y));
    CHECK(y == ref.step(held[t]));
    CHECK(has(tf.faults(), Fault::non_finite_input) == !std::isfinite(u[t]));
  }
  tf.reset();
  CHECK(tf.faults() == Fault::none);
  CHECK(tf.step(std::numeric_limits<S>::quiet_NaN()) == S(0));  // after reset the held input is 0
  for (S s : tf.state()) CHECK(s == S(0));
}

TEMPLATE_TEST_CASE("Default transfer function is the identity; reset returns to rest", "[model][tf]", float, double) {
  using S = TestType;
  TransferFunction<S> id;
  CHECK(id.step(S(3.5)) == S(3.5));
  CHECK(id.order() == 0);
  CHECK(id.dc_gain().value() == S(1));
  auto tf = TransferFunction<S>::make(poly<S>({S(1)}), poly<S>({S(1), S(-0.9)}), 2).value();
  const S first[3] = {tf.step(S(1)), tf.step(S(1)), tf.step(S(1))};
  for (int i = 0; i < 7; ++i) (void)tf.step(S(1));
  tf.reset();
  for (S s : tf.state()) CHECK(s == S(0));
  for (int i = 0; i < 3; ++i) CHECK(tf.step(S(1)) == first[i]);
  CHECK(first[0] == S(0));
  CHECK(first[1] == S(0));
  CHECK(first[2] == S(1));
  CHECK(tf.output() == S(1));
  tf.reset();
  CHECK(tf.output() == S(0));
}

TEMPLATE_TEST_CASE("MaxDelay = 0 holds no delay line and refuses nk = 1", "[model][tf]", float, double) {
  using S = TestType;
  using TF = TransferFunction<S, default_max_coeffs, 0>;
  const auto b = poly<S>({S(1), S(0.5)});
  const auto f = poly<S>({S(1), S(-0.25)});
  CHECK(TF::make(b, f, 1).error().code == ErrorCode::invalid_argument);
  auto g = TF::make(b, f, 0).value();
  // y(t) = 0.25 y(t−1) + u(t) + 0.5 u(t−1), written out for a unit step.
  double y = 0, u_prev = 0;
  for (int t = 0; t < 20; ++t) {
    y = 0.25 * y + 1.0 + 0.5 * u_prev;
    u_prev = 1.0;
    CHECK(g.step(S(1)) == Approx(y).epsilon(1e-6));
  }
  CHECK(y == Approx(1.5 / 0.75).epsilon(1e-6));
}

TEMPLATE_TEST_CASE("The thesis's plant and PID with a one-sample delay: error peaks at 44.1 um (positional), 53.9 um "
                   "(incremental) (docs/control.md)",
                   "[model][tf][thesis]", double) {
  using S = TestType;
  // Loop (docs/control.md, "one sample in the loop"): u(k) from e(k) = r(k) − y(k) acts from the
  // next sample; r = 30 sin(2π·50 t) µm at 4 kHz; Kp = 0.45, Ki = 0, Kd = 1e−5; u clamped to ±4 V.
  // The loop is unstable (closed-loop pole 3.51): it bangs between the limits. Peak |e| over
  // 2 … 2.2 s. The library (TransferFunction + the two PID forms) against the loop written out
  // (the plant's difference equation and msmc.c's K0, K1, K2), in double.
  constexpr int settle = 8000, measure = 800;
  const double T = 1.0 / 4000, kp = 0.45, kd = 1e-5;
  const auto reference = [T](int k) { return 30 * std::sin(2 * std::numbers::pi * 50 * T * k); };
  const auto written_out = [&](bool incremental) {
    const double k0 = kp + kd / T, k1 = -kp - 2 * kd / T, k2 = kd / T;
    double u1 = 0, e1 = 0, e2 = 0, y = 0, y1 = 0, y2 = 0, uu1 = 0, uu2 = 0, peak = 0;
    for (int k = 0; k < settle + measure; ++k) {
      const double e = reference(k) - y;
      double u = incremental ? u1 + k0 * e + k1 * e1 + k2 * e2 : kp * e + kd * (e - e1) / T;
      u = std::clamp(u, -4.0, 4.0);
      e2 = e1;
      e1 = e;
      u1 = u;
      if (k >= settle) peak = std::max(peak, std::abs(e));
      const double yn = 1.2872 * y1 - 0.29768 * y2 + 7.56088 * u - 7.5816 * uu1 + 0.2708 * uu2;
      y2 = y1;
      y1 = yn;
      uu2 = uu1;
      uu1 = u;
      y = yn;
    }
    return peak;
  };
  const auto library = [&](auto controller) {
    auto plant = TransferFunction<S>::make(poly<S>({S(7.56088), S(-7.5816), S(0.2708)}),
                                           poly<S>({S(1), S(-1.2872), S(0.29768)}), 0)
                     .value();
    S y = 0;
    double peak = 0;
    int saturated = 0;
    for (int k = 0; k < settle + measure; ++k) {
      const S r = S(reference(k));
      const S u = controller.step(r, y);
      if (k >= settle) {
        peak = std::max(peak, std::abs(double(r - y)));
        saturated += std::abs(u) == S(4) ? 1 : 0;
      }
      y = plant.step(u);
    }
    CHECK(saturated > measure / 2);  // bang-bang
    return peak;
  };
  const Limits<S> volts{S(-4), S(4)};
  const double inc = library(
      make_error_feedback(IncrementalPid<S>::make({.kp = S(kp), .ki = 0, .kd = S(kd), .sample_time = S(T)}), volts)
          .value());
  const double pos =
      library(make_error_feedback(Pid<S>::make({.kp = S(kp), .ki = 0, .kd = S(kd), .sample_time = S(T)}), volts).value());
  CHECK(written_out(true) == Approx(53.9).margin(0.05));
  CHECK(written_out(false) == Approx(44.1).margin(0.05));
  CHECK(inc == Approx(written_out(true)).margin(1e-3));
  CHECK(pos == Approx(written_out(false)).margin(1e-3));
}
