#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include <Eigen/LU>

#include "magctl/model/analysis.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"

using namespace magctl;
namespace th = magctl::presets::mou2002;

namespace {

/// Eigenvalues of a real 2×2 matrix from its characteristic polynomial λ² − tr λ + det.
template <class M>
std::pair<std::complex<double>, std::complex<double>> eig2(const M& m) {
  const double tr = double(m(0, 0)) + double(m(1, 1));
  const double det = double(m(0, 0)) * double(m(1, 1)) - double(m(0, 1)) * double(m(1, 0));
  const std::complex<double> disc = std::sqrt(std::complex<double>(tr * tr - 4 * det));
  return {(tr - disc) / 2.0, (tr + disc) / 2.0};  // for real roots: smaller first
}

/// y(t) = −f1 y(t−1) − f2 y(t−2) + b0 u(t−nk) + b1 u(t−nk−1) + b2 u(t−nk−2), from rest.
std::vector<double> thesis_difference_equation(const std::vector<double>& u, int nk) {
  const double b[3] = {7.56088, -7.5816, 0.2708};
  const double f[3] = {1, -1.2872, 0.29768};
  std::vector<double> y(u.size(), 0.0);
  for (std::size_t t = 0; t < u.size(); ++t) {
    double acc = 0;
    for (int i = 0; i < 3; ++i) {
      const long k = long(t) - nk - i;
      if (k >= 0) acc += b[i] * u[std::size_t(k)];
    }
    for (std::size_t i = 1; i < 3; ++i)
      if (t >= i) acc -= f[i] * y[t - i];
    y[t] = acc;
  }
  return y;
}

template <class S>
double rel() { return std::is_same_v<S, float> ? 1e-4 : 1e-10; }

}  // namespace

TEMPLATE_TEST_CASE("mou2002 rig constants", "[model][presets]", float, double) {
  using S = TestType;
  CHECK(th::sample_rate_hz<S> == S(4000));
  CHECK(th::sample_time_s<S> == Approx(250e-6));
  // 1.19318 MHz / 298 ≈ 4004 Hz: the timer gives 4 kHz to 0.1 %.
  CHECK(double(th::timer_clock_hz<S>) / th::timer_divisor == Approx(4000).epsilon(1e-3));
  CHECK(th::daq_counts_per_volt<S> == Approx(65536.0 / 20.0));
  CHECK(th::sensor_gain_um_per_v<S> == Approx(217.8));
  const auto lim = th::command_limits<S>();
  CHECK(lim.lo == S(-4));
  CHECK(lim.hi == S(4));
  CHECK(lim.valid());
  CHECK(th::reference_amplitudes_um<S>[2] == S(30));
  CHECK(th::ident_phase2_rad<S> == Approx(std::numbers::pi / 3));
}

TEMPLATE_TEST_CASE("mou2002 FIR models (eq. 3.8)", "[model][presets]", float, double) {
  using S = TestType;
  const auto b = th::fir_numerator<S>();
  REQUIRE(b.size() == 5);
  CHECK(b[0] == S(2.88980));
  CHECK(b[1] == S(0));
  CHECK(b[4] == S(6.156454));
  CHECK(b.sum() == Approx(2.88980 + 6.156454));
  const auto b2 = th::fir_second_numerator<S>();
  CHECK(b2[0] == S(2.86289));
  CHECK(b2[4] == S(6.23818));
  // The two data sets agree to within 1.5 % in static gain.
  CHECK(double(b2.sum()) == Approx(double(b.sum())).epsilon(0.015));
}

TEMPLATE_TEST_CASE("mou2002 num/den are swapped as printed (erratum 2) and the poles are 0.985, 0.302 (erratum 1)",
                   "[model][presets]", float, double) {
  using S = TestType;
  // The printed "num" is monic and has the poles: it is the denominator.
  CHECK(th::printed_num<S>[0] == S(1));
  const auto f = th::transfer_denominator<S>();
  const auto b = th::transfer_numerator<S>();
  for (int i = 0; i < 3; ++i) {
    CHECK(f[i] == th::printed_num<S>[std::size_t(i)]);
    CHECK(b[i] == th::printed_den<S>[std::size_t(i)]);
  }
  CHECK(th::transfer_dead_time == 3);
  CHECK(th::transfer_intercept_um<S> == S(0.901033));
  const auto sys = th::delay_free_state_space<S>();
  const auto [lo, hi] = eig2(sys.A());
  CHECK(lo.real() == Approx(0.302).margin(5e-4));
  CHECK(hi.real() == Approx(0.985).margin(5e-4));
  CHECK(lo.imag() == 0.0);
  CHECK(is_stable(sys));
  // The library's poles agree with the quadratic formula.
  auto p = poles(sys);
  double re[2] = {double(p[0].real()), double(p[1].real())};
  std::sort(re, re + 2);
  CHECK(re[0] == Approx(lo.real()).epsilon(1e-5));
  CHECK(re[1] == Approx(hi.real()).epsilon(1e-5));
  // The numerator's zeros: 0.966 (the near pole-zero pair of erratum 4) and 0.037.
  const std::complex<double> zdisc = std::sqrt(std::complex<double>(7.5816 * 7.5816 - 4 * 7.56088 * 0.2708));
  CHECK(((7.5816 + zdisc) / (2 * 7.56088)).real() == Approx(0.966).margin(5e-4));
  // The thesis read the same A as continuous: both eigenvalues > 0, "unstable".
  const auto [clo, chi] = eig2(th::printed_continuous_state_space<S>().A());
  CHECK(clo.real() > 0);
  CHECK(chi.real() > 0);
  CHECK_FALSE(is_stable(th::printed_continuous_state_space<S>()));
}

TEMPLATE_TEST_CASE("mou2002 gains: DC 23.9 um/V, 50 Hz 11.1 um/V at -15 deg; nk = 3 adds -13.5 deg (erratum 1)",
                   "[model][presets]", float, double) {
  using S = TestType;
  const auto sys = th::delay_free_state_space<S>();
  const double dc = (7.56088 - 7.5816 + 0.2708) / (1 - 1.2872 + 0.29768);
  CHECK(double(dc_gain(sys).value()) == Approx(dc).epsilon(rel<S>() * 10));
  CHECK(dc == Approx(23.9).margin(0.05));
  const auto five = th::faithful_state_space<S>();
  CHECK(double(dc_gain(five).value()) == Approx(dc).epsilon(rel<S>() * 10));  // a delay keeps the DC gain
  const std::complex<S> g = frequency_response(sys, S(50)).value();
  CHECK(double(std::abs(g)) == Approx(11.1).margin(0.05));
  const double deg = std::arg(std::complex<double>(g)) * 180 / std::numbers::pi;
  CHECK(deg == Approx(-15).margin(0.5));
  const std::complex<S> g5 = frequency_response(five, S(50)).value();
  CHECK(double(std::abs(g5)) == Approx(double(std::abs(g))).epsilon(1e-4));
  const double deg5 = std::arg(std::complex<double>(g5)) * 180 / std::numbers::pi;
  CHECK(deg5 == Approx(deg - 13.5).margin(0.01));  // 3 samples · 360° · 50 Hz / 4000 Hz
}

TEMPLATE_TEST_CASE("mou2002 eq. 3.10 derived vs printed (errata 2 and 3)", "[model][presets]", float, double) {
  using S = TestType;
  const auto sys = th::delay_free_state_space<S>();
  CHECK(sys.A()(0, 0) == Approx(1.2872));
  CHECK(sys.A()(0, 1) == Approx(-0.29768));
  CHECK(sys.C()(0, 0) == Approx(2.1508).margin(5e-5));
  CHECK(sys.C()(0, 1) == Approx(-1.9799).margin(5e-5));
  CHECK(sys.D()(0, 0) == Approx(7.5609).margin(5e-5));
  const auto printed = th::printed_state_space<S>();
  CHECK(printed.A()(0, 0) == S(1.2972));
  CHECK(printed.C()(0, 0) == S(2.1628));
  CHECK(printed.C()(0, 1) == S(-1.9827));
  CHECK(printed.D()(0, 0) == S(7.5615));
  // Printed and derived C differ by far more than the printed rounding (5e-5).
  CHECK(std::abs(double(printed.C()(0, 0) - sys.C()(0, 0))) > 0.01);
  CHECK(std::abs(double(printed.C()(0, 1) - sys.C()(0, 1))) > 0.002);
  // The 1.2972 typo matters: it moves the slow pole from 0.985 to 0.9993 and the static gain
  // (c1 + c2)/(1 − a11 − a12) + D of a companion form from 23.9 to about 368 µm/V.
  const auto [plo, phi] = eig2(printed.A());
  CHECK(phi.real() == Approx(0.9993).margin(5e-4));
  CHECK(plo.real() == Approx(0.2979).margin(5e-4));
  const double typo_dc = (2.1628 - 1.9827) / (1 - 1.2972 + 0.2977) + 7.5615;
  CHECK(typo_dc == Approx(367.8).margin(0.1));
  CHECK(double(dc_gain(printed).value()) == Approx(typo_dc).epsilon(std::is_same_v<S, float> ? 2e-3 : 1e-8));
  // Only the "as printed" constant keeps 1.2972; the observer algebra's model uses 1.2872.
  CHECK(th::observer_design_model<S>().A()(0, 0) == S(1.2872));
  CHECK(th::corrected_a11<S> == -th::transfer_denominator<S>()[1]);
}

TEMPLATE_TEST_CASE("mou2002 observer gains: as labelled unstable (-122.6, +0.65), swapped stable (erratum 4)",
                   "[model][presets]", float, double) {
  using S = TestType;
  const auto m = th::observer_design_model<S>();
  const Vec<S, 2> h_text = th::printed_observer_gain_as_labelled<S>();
  const Vec<S, 2> h = th::observer_gain<S>();
  CHECK(h_text(0) == S(386.86));
  CHECK(h(0) == S(359.86));
  CHECK(h(1) == S(386.86));
  const Mat<S, 2, 2> bad = m.A() - h_text * m.C();
  const auto [b1, b2] = eig2(bad);
  CHECK(b1.real() == Approx(-122.6).margin(0.1));
  CHECK(b2.real() == Approx(0.65).margin(0.01));
  const Mat<S, 2, 2> good = m.A() - h * m.C();
  const auto [g1, g2] = eig2(good);
  CHECK(g1.real() < 0);
  CHECK(g2.real() < 0);
  // The swapped order reproduces the printed A − HC to its printed digits (a12 to 0.005).
  const Mat<S, 2, 2> printed = th::printed_observer_matrix<S>();
  CHECK(double(good(0, 0)) == Approx(-777.018).margin(0.002));
  CHECK(double(good(0, 1)) == Approx(713.1923).margin(0.005));
  CHECK(double(good(1, 0)) == Approx(-835.70).margin(0.002));
  CHECK(double(good(1, 1)) == Approx(767.027).margin(0.002));
  CHECK(printed(0, 0) == S(-777.018));
  // The printed, rounded matrix has eigenvalues −6.98 and −3.01, not −5, −5 (from its decimal
  // digits, i.e. in double: its determinant ≈ 21 is a difference of products near 6·10⁵).
  const auto [p1, p2] = eig2(th::printed_observer_matrix<double>());
  CHECK(p1.real() == Approx(-6.98).margin(0.01));
  CHECK(p2.real() == Approx(-3.01).margin(0.01));
  // Stored in S the matrix still has two negative real eigenvalues summing to its trace; in
  // float (ulp ≈ 6·10⁻⁵ at 777) they move by ~0.01: 4–5 digits are not enough, as erratum 4 says.
  const auto [q1, q2] = eig2(printed);
  CHECK(q1.imag() == 0.0);
  CHECK(q1.real() < 0);
  CHECK(q2.real() < 0);
  CHECK(q1.real() + q2.real() == Approx(-777.018 + 767.027).epsilon(1e-5));
  CHECK(q1.real() == Approx(-6.98).margin(std::is_same_v<S, float> ? 0.03 : 0.01));
  CHECK(th::observer_s_poles<S>[0] == S(-5));
  CHECK(th::observer_s_poles<S>[1] == S(-5));
}

TEMPLATE_TEST_CASE("mou2002 weak observability: cond(obsv) is about 50 (erratum 4)", "[model][presets]", float,
                   double) {
  using S = TestType;
  // [C; CA] of the observer-design model (printed C, a11 = 1.2872): cond ≈ 49.3 by hand.
  const auto design = observability(th::observer_design_model<S>());
  CHECK(design.rank == 2);
  CHECK(design.condition_number > S(40));
  CHECK(design.condition_number < S(50));
  // The corrected realisation (C = [2.1508 −1.9799]) is a little worse: ≈ 52.0 by hand.
  const auto corrected = observability(th::delay_free_state_space<S>());
  CHECK(corrected.rank == 2);
  CHECK(corrected.condition_number > S(50));
  CHECK(corrected.condition_number < S(55));
  // Independently: for a 2×2 matrix, cond = (s1/s2) with s1 s2 = |det| and s1² + s2² = ‖·‖_F².
  const auto o = observability_matrix(th::delay_free_state_space<S>());
  const double det = std::abs(double(o.determinant()));
  const double fro2 = double(o.squaredNorm());
  const double s1 = std::sqrt((fro2 + std::sqrt(fro2 * fro2 - 4 * det * det)) / 2);
  const double s2 = det / s1;
  CHECK(double(observability(th::delay_free_state_space<S>()).condition_number) ==
        Approx(s1 / s2).epsilon(std::is_same_v<S, float> ? 1e-3 : 1e-9));
}

TEMPLATE_TEST_CASE("mou2002 faithful realisations: 3 delay states = delay line = difference equation (erratum 9)",
                   "[model][presets]", float, double) {
  using S = TestType;
  const auto five = th::faithful_state_space<S>();
  CHECK(five.D()(0, 0) == S(0));
  const auto r = th::faithful_realisation<S>();
  CHECK(r.dead_time == 3);
  CHECK(r.system.D()(0, 0) == Approx(7.56088));
  auto p5 = DiscretePlant<S, 5>::make(five).value();
  auto pd = DelayedPlant<S, 2>::make(r).value();
  auto p0 = DiscretePlant<S, 2>::make(th::delay_free_state_space<S>()).value();
  std::vector<double> u(300);
  for (std::size_t t = 0; t < u.size(); ++t)
    u[t] = 3 * std::sin(2 * std::numbers::pi * 50 * double(t) / 4000) + (t == 0 ? 1.0 : 0.0);
  const auto y3 = thesis_difference_equation(u, 3);
  const auto y0 = thesis_difference_equation(u, 0);
  for (std::size_t t = 0; t < u.size(); ++t) {
    INFO("t = " << t);
    const double a = p5.step(S(u[t]));
    const double b = pd.step(S(u[t]));
    const double c = p0.step(S(u[t]));
    const double scale = 40;  // |y| stays below ~ 40 µm here
    CHECK(a == Approx(y3[t]).margin(rel<S>() * scale * 5));
    CHECK(b == Approx(y3[t]).margin(rel<S>() * scale * 5));
    CHECK(c == Approx(y0[t]).margin(rel<S>() * scale * 5));
    if (t < 3) CHECK(a == 0.0);  // nothing reaches the output for three samples
  }
}
