// Eigen's own heap check, made independent of NDEBUG: every Eigen allocation while
// set_is_malloc_allowed(false) is in force is counted instead of asserted.
#define EIGEN_RUNTIME_NO_MALLOC
static int g_eigen_assert_failures = 0;
#define eigen_assert(x)                   \
  do {                                    \
    if (!(x)) ++g_eigen_assert_failures; \
  } while (false)

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "magctl/model/analysis.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "support/counting_new.hpp"

using namespace magctl;

namespace {

template <class S>
DiscreteStateSpace<S, 2> thesis_delay_free() {
  // Controllable canonical form of B = [7.56088 −7.5816 0.2708], F = [1 −1.2872 0.29768],
  // written out by hand: C = [b1 − b0 f1, b2 − b0 f2], D = b0.
  Mat<S, 2, 2> A;
  A << S(1.2872), S(-0.29768), S(1), S(0);
  const Vec<S, 2> B(S(1), S(0));
  const RowVec<S, 2> C{S(-7.5816 + 7.56088 * 1.2872), S(0.2708 - 7.56088 * 0.29768)};
  Mat<S, 1, 1> D;
  D << S(7.56088);
  return DiscreteStateSpace<S, 2>::make(A, B, C, D, S(1.0 / 4000)).value();
}

template <class S>
Mat<S, 2, 2> rotation(double angle) {
  Mat<S, 2, 2> r;
  r << S(std::cos(angle)), S(-std::sin(angle)), S(std::sin(angle)), S(std::cos(angle));
  return r;
}

}  // namespace

TEMPLATE_TEST_CASE("Poles and stability of the thesis's model, discrete and as the thesis read it (erratum 1)",
                   "[model][analysis]", float, double) {
  using S = TestType;
  const auto d = thesis_delay_free<S>();
  auto p = poles(d);
  double re[2] = {double(p[0].real()), double(p[1].real())};
  std::sort(re, re + 2);
  const double disc = std::sqrt(1.2872 * 1.2872 - 4 * 0.29768);
  CHECK(re[0] == Approx((1.2872 - disc) / 2).epsilon(1e-5));
  CHECK(re[1] == Approx((1.2872 + disc) / 2).epsilon(1e-5));
  CHECK(re[1] == Approx(0.985).margin(5e-4));
  CHECK(re[0] == Approx(0.302).margin(5e-4));
  CHECK(std::abs(p[0].imag()) < S(1e-6));
  CHECK(is_stable(d));
  CHECK_FALSE(is_stable(d, S(0.02)));  // 0.985 is within 0.02 of the unit circle
  // The same A read as continuous (ẋ = Ax) has both eigenvalues > 0: unstable, as the thesis says.
  const auto c = ContinuousStateSpace<S, 2>::make(d.A(), d.B(), d.C(), d.D()).value();
  CHECK_FALSE(is_stable(c));
  Mat<S, 2, 2> As;
  As << S(-1), S(2), S(0), S(-0.5);
  CHECK(is_stable(ContinuousStateSpace<S, 2>::make(As, d.B(), d.C(), d.D()).value()));
  CHECK_FALSE(is_stable(ContinuousStateSpace<S, 2>::make(As, d.B(), d.C(), d.D()).value(), S(0.6)));
}

TEMPLATE_TEST_CASE("Controllability and observability matrices and their rank", "[model][analysis]", float, double) {
  using S = TestType;
  Mat<S, 2, 2> A;
  A << S(0.5), S(1), S(0), S(0.25);
  const Vec<S, 2> B(S(0), S(1));
  const RowVec<S, 2> C(S(1), S(0));
  const auto sys = DiscreteStateSpace<S, 2>::make(A, B, C, Mat<S, 1, 1>::Zero(), S(1)).value();
  const auto ctrb = controllability_matrix(sys);
  // [B, AB] = [0 1; 1 0.25].
  CHECK(ctrb(0, 0) == S(0));
  CHECK(ctrb(1, 0) == S(1));
  CHECK(ctrb(0, 1) == S(1));
  CHECK(ctrb(1, 1) == S(0.25));
  const auto obsv = observability_matrix(sys);
  // [C; CA] = [1 0; 0.5 1].
  CHECK(obsv(0, 0) == S(1));
  CHECK(obsv(0, 1) == S(0));
  CHECK(obsv(1, 0) == S(0.5));
  CHECK(obsv(1, 1) == S(1));
  CHECK(controllability(sys).rank == 2);
  CHECK(observability(sys).full_rank);
  // Measuring only x2 loses x1 (x1 does not drive x2): unobservable.
  const auto blind = DiscreteStateSpace<S, 2>::make(A, B, RowVec<S, 2>(S(0), S(1)), Mat<S, 1, 1>::Zero(), S(1)).value();
  const auto rep = observability(blind);
  CHECK(rep.rank == 1);
  CHECK_FALSE(rep.full_rank);
  CHECK(rep.condition_number == std::numeric_limits<S>::infinity());
  // MIMO shapes: N × N·M and N·P × N.
  const auto mimo = DiscreteStateSpace<S, 3, 2, 2>::make(Mat<S, 3, 3>::Identity(), Mat<S, 3, 2>::Ones(),
                                                         Mat<S, 2, 3>::Ones(), Mat<S, 2, 2>::Zero(), S(1)).value();
  STATIC_REQUIRE(decltype(controllability_matrix(mimo))::ColsAtCompileTime == 6);
  STATIC_REQUIRE(decltype(observability_matrix(mimo))::RowsAtCompileTime == 6);
  CHECK(controllability(mimo).rank == 1);
}

TEMPLATE_TEST_CASE("rank_report gives sigma_max / sigma_min", "[model][analysis]", float, double) {
  using S = TestType;
  // U diag(40, 0.8) Vᵀ with rotations U, V: singular values 40 and 0.8, condition 50.
  Mat<S, 2, 2> sig = Mat<S, 2, 2>::Zero();
  sig(0, 0) = S(40);
  sig(1, 1) = S(0.8);
  const Mat<S, 2, 2> m = rotation<S>(0.7) * sig * rotation<S>(-1.9).transpose();
  const auto r = rank_report(m).value();
  CHECK(r.rank == 2);
  CHECK(r.full_rank);
  CHECK(r.condition_number == Approx(50).epsilon(1e-4));
  // A tolerance above σ_min lowers the rank.
  CHECK(rank_report(m, S(1))->rank == 1);
  // Rectangular 3×2 of rank 1.
  Mat<S, 3, 2> rect;
  rect << S(1), S(2), S(2), S(4), S(-1), S(-2);
  const auto rr = rank_report(rect).value();
  CHECK(rr.rank == 1);
  CHECK(rr.condition_number > S(1e5));
}

TEMPLATE_TEST_CASE("dc_gain: C (I - A)^-1 B + D discrete, -C A^-1 B + D continuous", "[model][analysis]", float,
                   double) {
  using S = TestType;
  // Thesis model: B(1)/F(1) = 0.25008 / 0.01048 ≈ 23.9 µm/V (erratum 1).
  auto g = dc_gain(thesis_delay_free<S>());
  REQUIRE(g.ok());
  const double ref = (7.56088 - 7.5816 + 0.2708) / (1 - 1.2872 + 0.29768);
  CHECK(double(g.value()) == Approx(ref).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-9));
  CHECK(double(g.value()) == Approx(23.9).margin(0.05));
  // Continuous first order ẋ = −4x + 2u, y = 3x + 0.5u: 3·2/4 + 0.5 = 2.
  Mat<S, 1, 1> a, b, c, d;
  a << S(-4);
  b << S(2);
  c << S(3);
  d << S(0.5);
  CHECK(dc_gain(ContinuousStateSpace<S, 1>::make(a, b, c, d).value()).value() == Approx(2.0));
  // Integrators have no finite static gain.
  Mat<S, 1, 1> zero = Mat<S, 1, 1>::Zero(), one = Mat<S, 1, 1>::Ones();
  auto ci = dc_gain(ContinuousStateSpace<S, 1>::make(zero, one, one, zero).value());
  REQUIRE_FALSE(ci.ok());
  CHECK(ci.error().code == ErrorCode::rank_deficient);
  CHECK(dc_gain(DiscreteStateSpace<S, 1>::make(one, one, one, zero, S(1)).value()).error().code ==
        ErrorCode::rank_deficient);
  // MIMO: a matrix.
  const auto mimo = DiscreteStateSpace<S, 2, 2, 2>::make(Mat<S, 2, 2>::Identity() * S(0.5), Mat<S, 2, 2>::Identity(),
                                                         Mat<S, 2, 2>::Identity(), Mat<S, 2, 2>::Zero(), S(1)).value();
  const Mat<S, 2, 2> gm = dc_gain(mimo).value();
  CHECK(gm(0, 0) == Approx(2.0));
  CHECK(gm(0, 1) == Approx(0.0).margin(1e-7));
}

TEMPLATE_TEST_CASE("frequency_response of the thesis's model at 50 Hz: 11.08 um/V at -14.85 deg (erratum 1)",
                   "[model][analysis]", float, double) {
  using S = TestType;
  const auto d = thesis_delay_free<S>();
  const double T = 1.0 / 4000;
  // Independent computation: B(w)/F(w) with w = q⁻¹ = e^{−jωT}, evaluated term by term.
  for (double f : {0.0, 1.0, 50.0, 400.0, 1999.0, 2000.0}) {
    const std::complex<double> w = std::polar(1.0, -2 * std::numbers::pi * f * T);
    const std::complex<double> ref = (7.56088 - 7.5816 * w + 0.2708 * w * w) / (1.0 - 1.2872 * w + 0.29768 * w * w);
    const std::complex<S> g = frequency_response(d, S(f)).value();
    INFO("f = " << f);
    CHECK(std::abs(std::complex<double>(g) - ref) <= (std::is_same_v<S, float> ? 1e-4 : 1e-10) * std::abs(ref) + 1e-5);
    CHECK(double(magnitude(d, S(f)).value()) == Approx(std::abs(ref)).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-10));
    CHECK(std::abs(double(phase(d, S(f)).value()) - std::arg(ref)) < (std::is_same_v<S, float> ? 1e-4 : 1e-10));
  }
  // The numbers docs/state-space.md quotes, from the written-out rational function at 50 Hz.
  const std::complex<double> w50 = std::polar(1.0, -2 * std::numbers::pi * 50 * T);
  const std::complex<double> g50_ref = (7.56088 - 7.5816 * w50 + 0.2708 * w50 * w50) / (1.0 - 1.2872 * w50 + 0.29768 * w50 * w50);
  const double deg = std::arg(g50_ref) * 180 / std::numbers::pi;
  CHECK(std::abs(g50_ref) == Approx(11.08).margin(0.005));
  CHECK(deg == Approx(-14.85).margin(0.005));
  // With the 3-sample dead time the magnitude is unchanged and the phase drops by
  // 3·ωT = 3·360°·50/4000 = 13.5°: −14.85° becomes −28.35° — computed both ways: the shift,
  // and the model with its dead time inside (`faithful`, 5 states: x, u(k−1), u(k−2), u(k−3)).
  const double deg_delayed = deg - 3 * 360.0 * 50 * T;
  CHECK(deg_delayed == Approx(-28.35).margin(0.005));
  const std::complex<double> g50_ref3 = g50_ref * std::pow(w50, 3);
  CHECK(std::arg(g50_ref3) * 180 / std::numbers::pi == Approx(deg_delayed).margin(1e-9));
  // (double only: a 5-state model per scalar type costs compile time; the 2-state checks run in both.)
  if constexpr (std::is_same_v<S, double>) {
    Mat<S, 5, 5> a5 = Mat<S, 5, 5>::Zero();
    a5.template topLeftCorner<2, 2>() = d.A();
    a5(0, 4) = S(1);  // x1(k+1) = … + u(k−3)
    a5(3, 2) = S(1);
    a5(4, 3) = S(1);
    Vec<S, 5> b5 = Vec<S, 5>::Zero();
    b5(2) = S(1);
    RowVec<S, 5> c5 = RowVec<S, 5>::Zero();
    c5.template head<2>() = d.C();
    c5(4) = d.D()(0, 0);
    const auto faithful = DiscreteStateSpace<S, 5>::make(a5, b5, c5, Mat<S, 1, 1>::Zero(), S(T)).value();
    CHECK(double(phase(faithful, S(50)).value()) * 180 / std::numbers::pi ==
          Approx(-28.35).margin(std::is_same_v<S, float> ? 0.01 : 0.005));
    CHECK(double(magnitude(faithful, S(50)).value()) == Approx(std::abs(g50_ref)).epsilon(1e-4));
    // docs/state-space.md, "what the dead time changes": at 1 kHz the phase loses
    // 3·360°·1000/4000 = 270°, i.e. +90° after wrapping; the magnitude and the DC gain are kept;
    // three poles at z = 0 join 0.985 and 0.302 (a triple root: found to about ε^{1/3}).
    CHECK(3 * 360.0 * 1000 * T == Approx(270.0));
    const std::complex<double> ratio = std::complex<double>(frequency_response(faithful, S(1000)).value()) /
                                       std::complex<double>(frequency_response(d, S(1000)).value());
    CHECK(std::arg(ratio) * 180 / std::numbers::pi == Approx(90.0).margin(std::is_same_v<S, float> ? 0.01 : 1e-6));
    CHECK(std::abs(ratio) == Approx(1.0).epsilon(1e-4));
    CHECK(double(dc_gain(faithful).value()) == Approx(double(dc_gain(d).value())).epsilon(1e-4));
    const auto p5 = poles(faithful);
    int at_origin = 0;
    for (Index i = 0; i < p5.size(); ++i) at_origin += std::abs(p5[i]) < (std::is_same_v<S, float> ? 0.02 : 1e-4) ? 1 : 0;
    CHECK(at_origin == 3);
    CHECK(is_stable(faithful));
  }
  // Gain at Nyquist ≈ 5.96 µm/V (erratum 10's 6.0): (b0 − b1 + b2)/(1 − f1 + f2) at z = −1.
  CHECK(double(magnitude(d, S(2000)).value()) == Approx((7.56088 + 7.5816 + 0.2708) / (1 + 1.2872 + 0.29768)).epsilon(1e-4));
  CHECK(double(magnitude(d, S(2000)).value()) == Approx(5.96).margin(0.005));
}

TEMPLATE_TEST_CASE("frequency_response accepts 0 <= f <= 1/(2T) (discrete), f >= 0 (continuous); else an Error",
                   "[model][analysis]", float, double) {
  using S = TestType;
  // First order: x(k+1) = 0.5 x + u, y = x: G(z) = 1/(z − 0.5); G(1) = 2, G(−1) = −2/3.
  // T = 1/3000 s: 1/(2T) is not exactly 1500 in binary, the tolerance of 4 ε covers it.
  Mat<S, 1, 1> a, b, c, dd;
  a << S(0.5);
  b << S(1);
  c << S(1);
  dd << S(0);
  const S T = S(1) / S(3000);
  const auto sys = DiscreteStateSpace<S, 1>::make(a, b, c, dd, T).value();
  const S inf = std::numeric_limits<S>::infinity();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S nyquist = S(1) / (S(2) * T);
  REQUIRE(frequency_response(sys, S(0)).ok());
  CHECK(double(frequency_response(sys, S(0))->real()) == Approx(2.0).epsilon(1e-6));
  for (S f : {nyquist, S(1500), std::nextafter(nyquist, inf)}) {
    INFO("f = " << f);
    const auto g = frequency_response(sys, f);
    REQUIRE(g.ok());
    CHECK(double(g->real()) == Approx(-2.0 / 3).epsilon(1e-5));
    CHECK(double(g->imag()) == Approx(0.0).margin(1e-5));
  }
  S above = nyquist;
  for (int i = 0; i < 16; ++i) above = std::nextafter(above, inf);
  struct Bad {
    S f;
    ErrorCode code;
    const char* text;
  };
  for (const Bad& bad : std::vector<Bad>{{above, ErrorCode::invalid_argument, "above the Nyquist frequency fs/2 = 1500 Hz"},
                                         {S(1501), ErrorCode::invalid_argument, "above the Nyquist frequency"},
                                         {S(2999), ErrorCode::invalid_argument, "(it would alias)"},
                                         {S(-1), ErrorCode::invalid_argument, "f = -1 Hz must be >= 0"},
                                         {-std::numeric_limits<S>::denorm_min(), ErrorCode::invalid_argument, "must be >= 0"},
                                         {nan, ErrorCode::non_finite, "f = nan Hz is not finite"},
                                         {inf, ErrorCode::non_finite, "f = inf Hz is not finite"},
                                         {-inf, ErrorCode::non_finite, "f = -inf Hz is not finite"}}) {
    INFO("f = " << bad.f);
    const auto g = frequency_response(sys, bad.f);
    REQUIRE_FALSE(g.ok());
    CHECK(g.error().code == bad.code);
    CHECK_THAT(std::string(g.error().what()), Catch::Contains("frequency_response: frequency") && Catch::Contains(bad.text));
    CHECK(magnitude(sys, bad.f).error().code == bad.code);
    CHECK(phase(sys, bad.f).error().code == bad.code);
  }
  // Above Nyquist the old answer was the alias: 2999 Hz is −1 Hz, the conjugate of 1 Hz.
  // Continuous: any f ≥ 0, however large; negative, NaN and inf refused.
  Mat<S, 1, 1> ac;
  ac << S(-100);
  const auto cont = ContinuousStateSpace<S, 1>::make(ac, b, c, dd).value();
  REQUIRE(frequency_response(cont, S(0)).ok());
  CHECK(double(frequency_response(cont, S(0))->real()) == Approx(0.01).epsilon(1e-6));  // 1/100
  REQUIRE(frequency_response(cont, S(1e6)).ok());
  CHECK(double(magnitude(cont, S(1e6)).value()) == Approx(1 / (2 * std::numbers::pi * 1e6)).epsilon(1e-4));
  for (const Bad& bad : std::vector<Bad>{{S(-1), ErrorCode::invalid_argument, "must be >= 0"},
                                         {nan, ErrorCode::non_finite, "is not finite"},
                                         {inf, ErrorCode::non_finite, "is not finite"}}) {
    const auto g = frequency_response(cont, bad.f);
    REQUIRE_FALSE(g.ok());
    CHECK(g.error().code == bad.code);
    CHECK_THAT(std::string(g.error().what()), Catch::Contains(bad.text));
  }
  // A pole on the evaluated point: z = −1 at Nyquist, s = 0 at f = 0.
  Mat<S, 1, 1> am1, a0;
  am1 << S(-1);
  a0 << S(0);
  const auto at_nyquist = DiscreteStateSpace<S, 1>::make(am1, b, c, dd, T).value();
  const auto g_n = frequency_response(at_nyquist, nyquist);
  REQUIRE_FALSE(g_n.ok());
  CHECK(g_n.error().code == ErrorCode::rank_deficient);
  CHECK_THAT(std::string(g_n.error().what()), Catch::Contains("a pole at f = 1500 Hz"));
  CHECK(frequency_response(at_nyquist, S(1000)).ok());
  const auto integrator = ContinuousStateSpace<S, 1>::make(a0, b, c, dd).value();
  CHECK(frequency_response(integrator, S(0)).error().code == ErrorCode::rank_deficient);
  CHECK(double(magnitude(integrator, S(1)).value()) == Approx(1 / (2 * std::numbers::pi)).epsilon(1e-5));
}

TEMPLATE_TEST_CASE("Continuous frequency response at s = j w", "[model][analysis]", float, double) {
  using S = TestType;
  Mat<S, 1, 1> a, b, c, d;
  a << S(-100);
  b << S(100);
  c << S(1);
  d << S(0);
  const auto sys = ContinuousStateSpace<S, 1>::make(a, b, c, d).value();
  const double f = 100.0 / (2 * std::numbers::pi);  // the corner frequency: |G| = 1/√2, −45°
  const std::complex<S> g = frequency_response(sys, S(f)).value();
  CHECK(double(std::abs(g)) == Approx(1 / std::sqrt(2.0)).epsilon(1e-5));
  CHECK(double(std::arg(g)) == Approx(-std::numbers::pi / 4).epsilon(1e-5));
  CHECK(double(magnitude(sys, S(f)).value()) == Approx(1 / std::sqrt(2.0)).epsilon(1e-5));
  CHECK(double(phase(sys, S(f)).value()) == Approx(-std::numbers::pi / 4).epsilon(1e-5));
  // (double only, as the 5-state model above: another system size per scalar costs compile time.)
  if constexpr (std::is_same_v<S, double>) {
    // MIMO: a P×M matrix in a Result, one entry per channel (here diag(1/(jω + 1), 2/(jω + 2))).
    Mat<S, 2, 2> a2 = Mat<S, 2, 2>::Zero();
    a2(0, 0) = S(-1);
    a2(1, 1) = S(-2);
    const Mat<S, 2, 2> b2 = Mat<S, 2, 2>::Identity() * S(1), c2 = Mat<S, 2, 2>(Vec<S, 2>(S(1), S(2)).asDiagonal());
    const auto mimo = ContinuousStateSpace<S, 2, 2, 2>::make(a2, b2, c2, Mat<S, 2, 2>::Zero()).value();
    const double w = 2 * std::numbers::pi * 0.5;
    const auto gm = frequency_response(mimo, S(0.5)).value();
    CHECK(std::abs(std::complex<double>(gm(0, 0)) - 1.0 / std::complex<double>(1, w)) < 1e-5);
    CHECK(std::abs(std::complex<double>(gm(1, 1)) - 2.0 / std::complex<double>(2, w)) < 1e-5);
    CHECK(std::abs(std::complex<double>(gm(0, 1))) < 1e-6);
    CHECK_FALSE(frequency_response(mimo, S(-0.5)).ok());
  }
}

TEMPLATE_TEST_CASE("Analysis is heap-free for fixed sizes (Eigen's own check)", "[model][analysis]", float, double) {
  using S = TestType;
  const auto d = thesis_delay_free<S>();
  const auto c = ContinuousStateSpace<S, 2>::make(d.A(), d.B(), d.C(), d.D()).value();
  g_eigen_assert_failures = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  const auto p = poles(d);
  const bool s1 = is_stable(d);
  const bool s2 = is_stable(c);
  const auto ro = observability(d);
  const auto rc = controllability(d);
  const auto g = dc_gain(d);
  const auto gc = dc_gain(c);
  const auto h = frequency_response(d, S(50));
  const auto hc = frequency_response(c, S(50));
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_eigen_assert_failures == 0);
  // Use the results so nothing is optimised away.
  CHECK(std::abs(p[0]) > S(0));
  CHECK(s1);
  CHECK_FALSE(s2);
  CHECK(ro.rank == 2);
  CHECK(rc.rank == 2);
  CHECK(g.ok());
  CHECK(gc.ok());
  CHECK(std::abs(h.value()) > S(0));
  CHECK(std::abs(hc.value()) > S(0));
  // The check itself works: a dynamic matrix does allocate.
  Eigen::internal::set_is_malloc_allowed(false);
  Eigen::Matrix<S, Eigen::Dynamic, 1> dyn(5);
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_eigen_assert_failures > 0);
  CHECK(dyn.size() == 5);
}

namespace {

/// Largest distance from a computed pole to its nearest unused expected one.
template <class Poles>
double pole_error(const Poles& got, std::vector<std::complex<double>> expected) {
  double worst = 0;
  for (Index i = 0; i < got.size(); ++i) {
    const std::complex<double> g(double(got[i].real()), double(got[i].imag()));
    auto it = std::min_element(expected.begin(), expected.end(),
                               [&](const auto& a, const auto& b) { return std::abs(a - g) < std::abs(b - g); });
    worst = std::max(worst, std::abs(*it - g));
    expected.erase(it);
  }
  return worst;
}

}  // namespace

TEMPLATE_TEST_CASE("poles are the eigenvalues a matrix was built with: A = T diag(blocks) T^-1", "[model][analysis]",
                   float, double) {
  using S = TestType;
  const double tol = std::is_same_v<S, float> ? 1e-4 : 1e-11;
  // Blocks: real 0.95, −0.3, 0 and the pairs 0.5 ± 0.6j (block [a b; −b a]) and −0.8 ± 0.1j.
  Mat<double, 7, 7> d = Mat<double, 7, 7>::Zero();
  d(0, 0) = 0.95;
  d(1, 1) = -0.3;
  d(2, 2) = 0.0;
  d(3, 3) = d(4, 4) = 0.5;
  d(3, 4) = 0.6;
  d(4, 3) = -0.6;
  d(5, 5) = d(6, 6) = -0.8;
  d(5, 6) = 0.1;
  d(6, 5) = -0.1;
  const std::vector<std::complex<double>> expected = {0.95, -0.3, 0.0, {0.5, 0.6}, {0.5, -0.6}, {-0.8, 0.1}, {-0.8, -0.1}};
  // A well-conditioned similarity with a closed-form inverse: T = (I + u₁v₁ᵀ)(I + u₂v₂ᵀ),
  // (I + u vᵀ)⁻¹ = I − u vᵀ / (1 + vᵀu) (Sherman–Morrison).
  const Mat<double, 7, 7> I7 = Mat<double, 7, 7>::Identity();
  Vec<double, 7> u1, v1, u2, v2;
  for (int i = 0; i < 7; ++i) {
    u1[i] = 0.5 * std::sin(1.0 + 3 * i);
    v1[i] = 0.4 * std::cos(2.0 + 5 * i);
    u2[i] = 0.6 * std::cos(0.5 + 2 * i);
    v2[i] = 0.3 * std::sin(1.5 + 7 * i);
  }
  const auto rank1 = [&](const Vec<double, 7>& u, const Vec<double, 7>& v) { return Mat<double, 7, 7>(I7 + u * v.transpose()); };
  const auto rank1_inv = [&](const Vec<double, 7>& u, const Vec<double, 7>& v) {
    return Mat<double, 7, 7>(I7 - u * v.transpose() / (1.0 + v.dot(u)));
  };
  const Mat<double, 7, 7> a = rank1(u1, v1) * rank1(u2, v2) * d * rank1_inv(u2, v2) * rank1_inv(u1, v1);
  const auto sys = DiscreteStateSpace<S, 7>::make(a.cast<S>(), Vec<S, 7>::Ones(), RowVec<S, 7>::Ones(),
                                                  Mat<S, 1, 1>::Zero(), S(1)).value();
  CHECK(pole_error(poles(sys), expected) < tol * 10);
  CHECK(is_stable(sys));
  CHECK_FALSE(is_stable(sys, S(0.06)));  // 0.95 is within 0.06 of the circle
  // A cyclic permutation (QR needs its exceptional shift): the cube roots of unity.
  Mat<S, 3, 3> perm;
  perm << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  const auto cyc = ContinuousStateSpace<S, 3>::make(perm, Vec<S, 3>::Ones(), RowVec<S, 3>::Ones(), Mat<S, 1, 1>::Zero())
                       .value();
  const double s3 = std::sqrt(3.0) / 2;
  CHECK(pole_error(poles(cyc), {1.0, {-0.5, s3}, {-0.5, -s3}}) < tol);
  CHECK_FALSE(is_stable(cyc));  // s = 1 is in the right half-plane
  // A defective matrix (Jordan block of 0.5, order 3): the eigenvalue is found to ~ε^(1/3).
  Mat<S, 3, 3> jordan;
  jordan << S(0.5), 1, 0, 0, S(0.5), 1, 0, 0, S(0.5);
  const auto jd = DiscreteStateSpace<S, 3>::make(jordan, Vec<S, 3>::Ones(), RowVec<S, 3>::Ones(), Mat<S, 1, 1>::Zero(),
                                                 S(1)).value();
  CHECK(pole_error(poles(jd), {0.5, 0.5, 0.5}) < (std::is_same_v<S, float> ? 1e-2 : 1e-5));
}

TEMPLATE_TEST_CASE("observer_design_model: gain, eigenvalues, cond(obsv) (docs/observer.md, erratum 4)",
                   "[model][analysis][thesis]", float, double) {
  using S = TestType;
  namespace th = presets::mou2002;
  const auto m = th::observer_design_model<S>();
  // The model the hand derivation below assumes: a11 corrected, a12 and C as printed.
  const double a11 = 1.2872, a12 = -0.2977, c1 = 2.1628, c2 = -1.9827;
  CHECK(m.A()(0, 0) == S(a11));
  CHECK(m.A()(0, 1) == S(a12));
  CHECK(m.A()(1, 0) == S(1));
  CHECK(m.A()(1, 1) == S(0));
  CHECK(m.C()(0, 0) == S(c1));
  CHECK(m.C()(0, 1) == S(c2));
  // Its own poles (eigenvalues of A): roots of s² − a11 s − a12, by the quadratic formula.
  const double disc = std::sqrt(a11 * a11 / 4 + a12);
  const double l1 = a11 / 2 + disc, l2 = a11 / 2 - disc;
  CHECK(l1 == Approx(0.984952).margin(1e-6));
  CHECK(l2 == Approx(0.302248).margin(1e-6));
  const auto pm = poles(m);
  CHECK(pole_error(pm, {{l1, 0}, {l2, 0}}) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));

  // The gain for s² + 10 s + 25 by matching coefficients (not Ackermann's formula): A − HC =
  // [a11 − h1c1, a12 − h1c2; 1 − h2c1, −h2c2] has trace a11 − c1h1 − c2h2 = −10 and determinant
  // −a12 + c2h1 + (a12c1 − a11c2)h2 = 25, two linear equations in h, solved by Cramer's rule.
  const double e11 = c1, e12 = c2, r1 = a11 + 10;
  const double e21 = c2, e22 = a12 * c1 - a11 * c2, r2 = 25 + a12;
  const double det = e11 * e22 - e12 * e21;
  const double h1 = (r1 * e22 - e12 * r2) / det, h2 = (e11 * r2 - e21 * r1) / det;
  CHECK(h1 == Approx(359.60).margin(0.005));  // the value docs/observer.md quotes
  CHECK(h2 == Approx(386.57).margin(0.005));
  CHECK(std::abs(359.86 / h1 - 1) == Approx(0.0007).margin(0.00005));  // printed gains: 0.07 % off
  CHECK(std::abs(386.86 / h2 - 1) == Approx(0.0008).margin(0.00005));
  // In S, A − HC has trace −10 and determinant 25 up to the rounding of its entries (≈ 800:
  // the determinant is a difference of products near 6·10⁵), and the library's eigenvalue solver
  // puts it at the double pole −5 up to √ε ‖A − HC‖_F (a double root moves by the square root).
  const Vec<S, 2> h{S(h1), S(h2)};
  const Mat<S, 2, 2> f = m.A() - h * m.C();
  const double eps = std::numeric_limits<S>::epsilon();
  const double q11 = double(f(0, 0)), q12 = double(f(0, 1)), q21 = double(f(1, 0)), q22 = double(f(1, 1));
  CHECK(std::abs(q11 + q22 + 10) <= 8 * eps * (std::abs(q11) + std::abs(q22)));
  CHECK(std::abs(q11 * q22 - q12 * q21 - 25) <= 8 * eps * (std::abs(q11 * q22) + std::abs(q12 * q21)));
  const auto closed = ContinuousStateSpace<S, 2>::make(f, m.B(), m.C(), m.D()).value();
  CHECK(pole_error(poles(closed), {{-5, 0}, {-5, 0}}) < 2 * std::sqrt(eps) * double(f.norm()));

  // The printed gains [359.86; 386.86] (corrected order): eigenvalues −4.9953 ± 0.2856j, from the
  // quadratic s² − tr s + det of A − H C written out; the library's poles agree.
  const double p11 = a11 - 359.86 * c1, p12 = a12 - 359.86 * c2, p21 = 1 - 386.86 * c1, p22 = -386.86 * c2;
  const double tr = p11 + p22, dt = p11 * p22 - p12 * p21;
  const double im = std::sqrt(dt - tr * tr / 4);  // complex pair: det > tr²/4
  CHECK(tr / 2 == Approx(-4.995).margin(0.0005));
  CHECK(im == Approx(0.286).margin(0.0005));
  const auto printed = ContinuousStateSpace<S, 2>::make(m.A() - th::observer_gain<S>() * m.C(), m.B(), m.C(), m.D()).value();
  CHECK(pole_error(poles(printed), {{tr / 2, im}, {tr / 2, -im}}) < (std::is_same_v<S, float> ? 0.05 : 1e-6));

  // cond₂ of O = [C; CA] from its 2×2 closed form (s1 s2 = |det O|, s1² + s2² = ‖O‖_F²),
  // against the library's Jacobi singular values.
  const auto cond2 = [](double o11, double o12, double o21, double o22) {
    const double d = std::abs(o11 * o22 - o12 * o21), f = o11 * o11 + o12 * o12 + o21 * o21 + o22 * o22;
    const double s1 = std::sqrt((f + std::sqrt(f * f - 4 * d * d)) / 2);
    return std::array<double, 2>{s1 / (d / s1), d / s1};
  };
  const auto design = cond2(c1, c2, c1 * a11 + c2, c1 * a12);
  CHECK(design[0] == Approx(49.3).margin(0.05));   // docs/observer.md, docs/state-space.md
  CHECK(design[1] == Approx(0.063).margin(0.0005));  // σ_min of O
  CHECK(double(observability(m).condition_number) == Approx(design[0]).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-10));
  const double b0 = 7.56088, rc1 = -7.5816 + b0 * 1.2872, rc2 = 0.2708 - b0 * 0.29768;  // realisation's C
  const auto realised = cond2(rc1, rc2, rc1 * 1.2872 + rc2, rc1 * -0.29768);
  CHECK(realised[0] == Approx(52.0).margin(0.05));
  CHECK(double(observability(th::delay_free_state_space<S>()).condition_number) ==
        Approx(realised[0]).epsilon(std::is_same_v<S, float> ? 1e-3 : 1e-9));
  // ‖φ(A)‖_F with φ(A) = A² + 10 A + 25 I (docs/observer.md: ≈ 48).
  const double f11 = a11 * a11 + a12 + 10 * a11 + 25, f12 = a11 * a12 + 10 * a12, f21 = a11 + 10, f22 = a12 + 25;
  CHECK(std::sqrt(f11 * f11 + f12 * f12 + f21 * f21 + f22 * f22) == Approx(47.83).margin(0.005));
}

namespace {

/// B(w)/F(w) · w^nk at w = q⁻¹ = e^{−jωT}, summed term by term in double (the test's oracle).
std::complex<double> by_hand(const std::vector<double>& b, const std::vector<double>& f, int nk, double freq_hz,
                             double T) {
  const std::complex<double> w = std::polar(1.0, -2 * std::numbers::pi * freq_hz * T);
  std::complex<double> num = 0, den = 0, wk = 1;
  for (std::size_t i = 0; i < std::max(b.size(), f.size()); ++i, wk *= w) {
    if (i < b.size()) num += b[i] * wk;
    if (i < f.size()) den += f[i] * wk;
  }
  return num / den * std::pow(w, nk);
}

template <class S>
Polynomial<S> poly(std::initializer_list<double> c) {
  std::vector<S> s(c.begin(), c.end());
  return Polynomial<S>::make(std::span<const S>(s.data(), s.size())).value();
}

/// The same A, B, C, D in a model of fixed order N.
template <int N, class Sys>
auto fixed_copy(const Sys& sys) {
  return DiscreteStateSpace<typename Sys::scalar_type, N>::make(sys.A(), sys.B(), sys.C(), sys.D(), sys.sample_time())
      .value();
}

}  // namespace

TEMPLATE_TEST_CASE("A run-time-order model (realise_minimal<4>) has the fixed-order model's response, poles and ranks",
                   "[model][analysis]", float, double) {
  using S = TestType;
  // The thesis's B/F with one sample of dead time: n_min = max(nf, nk + nb − 1) = max(2, 3) = 3
  // states in a capacity of 4, i.e. G(z) = (b0 z² + b1 z + b2) / (z (z² + f1 z + f2)).
  const std::vector<double> b = {7.56088, -7.5816, 0.2708}, f = {1, -1.2872, 0.29768};
  const double T = 1.0 / 4000;
  const auto rt = realise_minimal<4>(poly<S>({7.56088, -7.5816, 0.2708}), poly<S>({1, -1.2872, 0.29768}), 1, S(T)).value();
  STATIC_REQUIRE(std::is_same_v<std::remove_const_t<decltype(rt)>, DiscreteStateSpace<S, up_to<4>, 1, 1>>);
  REQUIRE(rt.order() == 3);
  const auto same = fixed_copy<3>(rt);  // the same matrices, fixed order
  // A different realisation of the same G: controllable form, then one delay state.
  const auto other = realise_with_delay_states<2, 1>(poly<S>({7.56088, -7.5816, 0.2708}),
                                                     poly<S>({1, -1.2872, 0.29768}), S(T)).value();
  const double rel = std::is_same_v<S, float> ? 2e-4 : 1e-10;
  for (double fq : {0.0, 1.0, 50.0, 400.0, 1234.5, 1999.0, 2000.0}) {
    INFO("f = " << fq);
    const std::complex<double> ref = by_hand(b, f, 1, fq, T);
    const std::complex<double> g = frequency_response(rt, S(fq)).value();
    CHECK(std::abs(g - ref) <= rel * std::abs(ref));
    CHECK(std::abs(g - std::complex<double>(frequency_response(same, S(fq)).value())) <= rel * std::abs(ref));
    CHECK(std::abs(g - std::complex<double>(frequency_response(other, S(fq)).value())) <= rel * std::abs(ref));
    CHECK(double(magnitude(rt, S(fq)).value()) == Approx(std::abs(ref)).epsilon(rel));
    // (wrapped: at Nyquist G is real and negative, arg ±π either side of the rounding)
    CHECK(std::abs(std::remainder(double(phase(rt, S(fq)).value()) - std::arg(ref), 2 * std::numbers::pi)) < rel * 10);
  }
  // DC: B(1)/F(1); the dead time does not change it.
  CHECK(double(dc_gain(rt).value()) == Approx((7.56088 - 7.5816 + 0.2708) / (1 - 1.2872 + 0.29768)).epsilon(rel));
  // Poles: F's roots and the one delay pole at z = 0, three entries (the run-time order).
  const auto p = poles(rt);
  STATIC_REQUIRE(decltype(p)::MaxRowsAtCompileTime == 4);
  REQUIRE(p.size() == 3);
  const double disc = std::sqrt(1.2872 * 1.2872 - 4 * 0.29768);
  CHECK(pole_error(p, {0.0, (1.2872 + disc) / 2, (1.2872 - disc) / 2}) < (std::is_same_v<S, float> ? 1e-5 : 1e-12));
  CHECK(is_stable(rt));
  CHECK_FALSE(is_stable(rt, S(0.02)));  // 0.985 lies within 0.02 of the circle
  // Controllability and observability: n × n, entry for entry the fixed model's, full rank
  // (B' and F are coprime, so the minimal realisation is both).
  const auto ctrb = controllability_matrix(rt);
  const auto obsv = observability_matrix(rt);
  STATIC_REQUIRE(decltype(ctrb)::MaxColsAtCompileTime == 4);
  REQUIRE(ctrb.rows() == 3);
  REQUIRE(ctrb.cols() == 3);
  REQUIRE(obsv.rows() == 3);
  REQUIRE(obsv.cols() == 3);
  const Mat<S, 3, 3> ctrb_fixed = controllability_matrix(same), obsv_fixed = observability_matrix(same);
  const S eps = std::numeric_limits<S>::epsilon();
  CHECK((ctrb - ctrb_fixed).cwiseAbs().maxCoeff() <= 8 * eps * ctrb_fixed.cwiseAbs().maxCoeff());
  CHECK((obsv - obsv_fixed).cwiseAbs().maxCoeff() <= 8 * eps * obsv_fixed.cwiseAbs().maxCoeff());
  // [B, AB, A²B] written out with the model's own matrices.
  const Mat<S, 3, 3> a3 = rt.A();
  const Vec<S, 3> b3 = rt.B();
  const Vec<S, 3> ab = a3 * b3, aab = a3 * ab;
  for (Index i = 0; i < 3; ++i) {
    CHECK(ctrb(i, 0) == b3(i));
    CHECK(double(ctrb(i, 1)) == Approx(double(ab(i))).margin(8 * eps));
    CHECK(double(ctrb(i, 2)) == Approx(double(aab(i))).margin(8 * eps * 10));
  }
  // The observable form's O = [C; CA; CA²] is unit lower triangular (model/realisation.hpp).
  for (Index i = 0; i < 3; ++i) {
    CHECK(obsv(i, i) == S(1));
    for (Index j = i + 1; j < 3; ++j) CHECK(obsv(i, j) == S(0));
  }
  const auto rc = controllability(rt), ro = observability(rt);
  CHECK(rc.rank == 3);
  CHECK(rc.full_rank);
  CHECK(ro.rank == 3);
  CHECK(rc.condition_number == Approx(double(controllability(same).condition_number)).epsilon(rel));
  CHECK(ro.condition_number == Approx(double(observability(same).condition_number)).epsilon(rel));
  // Rank below the order, at an order below the capacity: A = [0.5 1; 0 0.25], B = [1; 0] gives
  // [B AB] = [1 0.5; 0 0] (rank 1); C = [0 1] sees only x2, which x1 does not drive (rank 1).
  Mat<S, 2, 2> a2;
  a2 << S(0.5), S(1), S(0), S(0.25);
  const auto deficient = DiscreteStateSpace<S, up_to<4>>::make(a2, Vec<S, 2>(S(1), S(0)), RowVec<S, 2>(S(0), S(1)),
                                                               Mat<S, 1, 1>::Zero(), S(T)).value();
  const auto rd = controllability(deficient);
  CHECK(rd.rank == 1);
  CHECK_FALSE(rd.full_rank);
  CHECK(rd.condition_number == std::numeric_limits<S>::infinity());
  CHECK(observability(deficient).rank == 1);
  CHECK(controllability_matrix(deficient).cols() == 2);
}

TEMPLATE_TEST_CASE("A continuous run-time-order model: C (jw I - A)^-1 B + D, dc_gain, poles", "[model][analysis]", float,
                   double) {
  using S = TestType;
  // G(s) = 1/(s + 1) + 3/(s + 2) + 0.5 in 2 of 4 states: A = diag(−1, −2), B = [1; 1], C = [1 3].
  Mat<S, 2, 2> a = Mat<S, 2, 2>::Zero();
  a(0, 0) = S(-1);
  a(1, 1) = S(-2);
  Mat<S, 1, 1> d;
  d << S(0.5);
  const auto rt = ContinuousStateSpace<S, up_to<4>>::make(a, Vec<S, 2>::Ones(), RowVec<S, 2>(S(1), S(3)), d).value();
  const auto fixed = ContinuousStateSpace<S, 2>::make(a, Vec<S, 2>::Ones(), RowVec<S, 2>(S(1), S(3)), d).value();
  REQUIRE(rt.order() == 2);
  const double rel = std::is_same_v<S, float> ? 1e-5 : 1e-13;
  for (double fq : {0.0, 0.1, 1.0, 1e3}) {
    INFO("f = " << fq);
    const std::complex<double> s(0, 2 * std::numbers::pi * fq);
    const std::complex<double> ref = 1.0 / (s + 1.0) + 3.0 / (s + 2.0) + 0.5;
    const std::complex<double> g = frequency_response(rt, S(fq)).value();
    CHECK(std::abs(g - ref) <= rel * std::abs(ref));
    CHECK(std::abs(g - std::complex<double>(frequency_response(fixed, S(fq)).value())) <= rel * std::abs(ref));
  }
  CHECK(double(dc_gain(rt).value()) == Approx(1 + 1.5 + 0.5).epsilon(rel));
  CHECK(pole_error(poles(rt), {-1.0, -2.0}) < rel);
  CHECK(poles(rt).size() == 2);
  CHECK(is_stable(rt));
  CHECK_FALSE(is_stable(rt, S(1.5)));  // s = −1 is not left of −1.5
  // (double only: a MIMO capacity model is one more set of sizes per scalar type.)
  if constexpr (std::is_same_v<S, double>) {
    // Two inputs, two outputs, 2 of 3 states: G = diag(1/(s + 1), 2/(s + 2)).
    const Mat<S, 2, 2> i2 = Mat<S, 2, 2>::Identity();
    const Mat<S, 2, 2> c2 = Mat<S, 2, 2>(Vec<S, 2>(S(1), S(2)).asDiagonal());
    const auto mimo = ContinuousStateSpace<S, up_to<3>, 2, 2>::make(a, i2, c2, Mat<S, 2, 2>::Zero()).value();
    const double w = 2 * std::numbers::pi * 0.5;
    const auto gm = frequency_response(mimo, S(0.5)).value();
    STATIC_REQUIRE(decltype(gm)::RowsAtCompileTime == 2);
    CHECK(std::abs(std::complex<double>(gm(0, 0)) - 1.0 / std::complex<double>(1, w)) < 1e-12);
    CHECK(std::abs(std::complex<double>(gm(1, 1)) - 2.0 / std::complex<double>(2, w)) < 1e-12);
    CHECK(std::abs(std::complex<double>(gm(0, 1))) < 1e-15);
    const Mat<S, 2, 2> g0 = dc_gain(mimo).value();
    CHECK(g0(0, 0) == Approx(1.0));
    CHECK(g0(1, 1) == Approx(1.0));
    // [B AB] = [I A] is n × n·M = 2 × 4 inside a 3 × 6 capacity; [C; CA] is 4 × 2.
    const auto ctrb = controllability_matrix(mimo);
    STATIC_REQUIRE(decltype(ctrb)::MaxColsAtCompileTime == 6);
    REQUIRE(ctrb.rows() == 2);
    REQUIRE(ctrb.cols() == 4);
    CHECK(ctrb(0, 2) == S(-1));
    CHECK(ctrb(1, 3) == S(-2));
    CHECK(ctrb(0, 3) == S(0));
    const auto obsv = observability_matrix(mimo);
    REQUIRE(obsv.rows() == 4);
    REQUIRE(obsv.cols() == 2);
    CHECK(obsv(3, 1) == S(-4));  // (C A)₂₂ = 2 · (−2)
    CHECK(controllability(mimo).rank == 2);
    CHECK(observability(mimo).full_rank);
  }
}

TEMPLATE_TEST_CASE("A run-time-order model fails as the fixed-order one: poles on the point, f out of range",
                   "[model][analysis]", float, double) {
  using S = TestType;
  const S T = S(1) / S(3000);  // Nyquist 1500 Hz
  const S inf = std::numeric_limits<S>::infinity();
  const auto same_error = [](const auto& a, const auto& b) {
    REQUIRE_FALSE(a.ok());
    REQUIRE_FALSE(b.ok());
    CHECK(a.error().code == b.error().code);
    CHECK(std::string(a.error().what()) == std::string(b.error().what()));
    return a.error().code;
  };
  // F = (1 + q⁻¹)(1 − 0.5 q⁻¹): a pole at z = −1, on the point at Nyquist.
  const auto nyq = realise_minimal<4>(poly<S>({1, 0.3}), poly<S>({1, 0.5, -0.5}), 0, T).value();
  REQUIRE(nyq.order() == 2);
  const auto nyq_fixed = fixed_copy<2>(nyq);
  const S nyquist = S(1) / (S(2) * T);
  CHECK(same_error(frequency_response(nyq, nyquist), frequency_response(nyq_fixed, nyquist)) == ErrorCode::rank_deficient);
  CHECK_THAT(std::string(frequency_response(nyq, nyquist).error().what()), Catch::Contains("a pole at f = 1500 Hz"));
  CHECK(same_error(magnitude(nyq, nyquist), magnitude(nyq_fixed, nyquist)) == ErrorCode::rank_deficient);
  CHECK(frequency_response(nyq, S(1000)).ok());
  // F = (1 − q⁻¹)(1 − 0.5 q⁻¹): a pole at z = 1, no static gain.
  const auto integ = realise_minimal<4>(poly<S>({1, 0.3}), poly<S>({1, -1.5, 0.5}), 1, T).value();
  REQUIRE(integ.order() == 2);
  const auto integ_fixed = fixed_copy<2>(integ);
  CHECK(same_error(dc_gain(integ), dc_gain(integ_fixed)) == ErrorCode::rank_deficient);
  CHECK(same_error(frequency_response(integ, S(0)), frequency_response(integ_fixed, S(0))) == ErrorCode::rank_deficient);
  CHECK_FALSE(is_stable(integ));
  // Frequencies outside [0, fs/2]: the same codes and messages.
  S above = nyquist;
  for (int i = 0; i < 16; ++i) above = std::nextafter(above, inf);
  for (S bad : {above, S(1501), S(-1), std::numeric_limits<S>::quiet_NaN(), inf, -inf}) {
    INFO("f = " << bad);
    const ErrorCode code = same_error(frequency_response(nyq, bad), frequency_response(nyq_fixed, bad));
    CHECK(code == (std::isfinite(bad) ? ErrorCode::invalid_argument : ErrorCode::non_finite));
    same_error(phase(nyq, bad), phase(nyq_fixed, bad));
  }
  // Continuous: an integrator at s = 0 inside a capacity of 4.
  Mat<S, 1, 1> zero = Mat<S, 1, 1>::Zero(), one = Mat<S, 1, 1>::Ones();
  const auto ci = ContinuousStateSpace<S, up_to<4>>::make(zero, one, one, zero).value();
  const auto ci_fixed = ContinuousStateSpace<S, 1>::make(zero, one, one, zero).value();
  CHECK(same_error(frequency_response(ci, S(0)), frequency_response(ci_fixed, S(0))) == ErrorCode::rank_deficient);
  CHECK(same_error(dc_gain(ci), dc_gain(ci_fixed)) == ErrorCode::rank_deficient);
  CHECK(same_error(frequency_response(ci, S(-1)), frequency_response(ci_fixed, S(-1))) == ErrorCode::invalid_argument);
}

TEMPLATE_TEST_CASE("Analysis of a run-time-order model is heap-free (operator new and Eigen's own check)",
                   "[model][analysis]", float, double) {
  using S = TestType;
  const auto rt = realise_minimal<8>(poly<S>({7.56088, -7.5816, 0.2708}), poly<S>({1, -1.2872, 0.29768}), 3,
                                     S(1.0 / 4000)).value();  // 5 states in 8: Eigen's large-product path
  REQUIRE(rt.order() == 5);
  const auto c = ContinuousStateSpace<S, up_to<8>>::make(rt.A(), rt.B(), rt.C(), rt.D()).value();
  g_eigen_assert_failures = 0;
  long news = -1;
  std::complex<S> h{}, hc{};
  S mag = 0;
  int rank_c = -1, rank_o = -1;
  bool stable = false, refused = false;
  {
    test::CountingNew guard;
    Eigen::internal::set_is_malloc_allowed(false);
    h = frequency_response(rt, S(50)).value();
    hc = frequency_response(c, S(50)).value();
    mag = magnitude(rt, S(400)).value();
    refused = !frequency_response(rt, S(2500)).ok();  // the error path too
    stable = is_stable(rt);
    rank_c = controllability(rt).rank;
    rank_o = observability(rt).rank;
    (void)dc_gain(rt);
    Eigen::internal::set_is_malloc_allowed(true);
    news = guard.count();
  }
  CHECK(news == 0);
  CHECK(g_eigen_assert_failures == 0);
  const double T = 1.0 / 4000;
  const std::complex<double> ref = by_hand({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 3, 50, T);
  CHECK(std::abs(std::complex<double>(h) - ref) <= (std::is_same_v<S, float> ? 1e-4 : 1e-10) * std::abs(ref));
  CHECK(std::abs(hc) > S(0));
  CHECK(double(mag) == Approx(std::abs(by_hand({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 3, 400, T)))
                           .epsilon(1e-4));
  CHECK(refused);
  CHECK(stable);
  const auto same = fixed_copy<5>(rt);
  CHECK(rank_c == controllability(same).rank);
  CHECK(rank_o == 5);  // the observable form's O is unit lower triangular
  // The guard itself works: a std::vector allocates.
  {
    test::CountingNew guard;
    std::vector<int> v(3);
    CHECK(guard.count() == 1);
    CHECK(v.size() == 3);
  }
}
