// Pole placement by Ackermann's formula: the error dynamics get the requested eigenvalues; the
// thesis's continuous design (§4.3) and its discrete equivalent at 4 kHz; refused designs.
//
// Oracles: characteristic polynomials by Faddeev–LeVerrier and eigenvalues by Eigen's
// EigenSolver, both in double on the returned gain; the requested roots multiplied out in
// complex arithmetic; for 2 states, the gain by coefficient matching (the thesis's own method,
// solved here by Cramer's rule); the thesis's printed numbers and docs/thesis.md, correction 4.

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>

#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

using namespace magctl;
using cd = std::complex<double>;

namespace {

// ---- the thesis's plant (docs/thesis.md, corrections 1–3): den [1 −1.2872 0.29768], num [7.56088 −7.5816 0.2708]
constexpr double a1 = -1.2872, a2 = 0.29768;
constexpr double n0 = 7.56088, n1 = -7.5816, n2 = 0.2708;
constexpr double thesis_T = 1.0 / 4000.0;
// Controllable canonical realisation of (n0 z² + n1 z + n2)/(z² + a1 z + a2), written out here.
constexpr double c1_real = n1 - n0 * a1;  //  2.15076
constexpr double c2_real = n2 - n0 * a2;  // −1.97992
// What eq. 3.10 prints (used by the thesis's observer algebra, §4.3).
constexpr double c1_printed = 2.1628, c2_printed = -1.9827, d_printed = 7.5615;

template <class S>
DiscreteStateSpace<S, 2> thesis_discrete() {
  Mat<S, 2, 2> A;
  A << S(-a1), S(-a2), S(1), S(0);
  Mat<S, 2, 1> B(S(1), S(0));
  Mat<S, 1, 2> C;
  C << S(c1_real), S(c2_real);
  Mat<S, 1, 1> D;
  D << S(n0);
  return DiscreteStateSpace<S, 2>::make(A, B, C, D, S(thesis_T)).value();
}

template <class S>
ContinuousStateSpace<S, 2> thesis_continuous(double c1, double c2) {
  Mat<S, 2, 2> A;
  A << S(-a1), S(-a2), S(1), S(0);
  Mat<S, 2, 1> B(S(1), S(0));
  Mat<S, 1, 2> C;
  C << S(c1), S(c2);
  Mat<S, 1, 1> D;
  D << S(d_printed);
  return ContinuousStateSpace<S, 2>::make(A, B, C, D).value();
}

// A 3-state observable test system (cond(obsv) ≈ 14).
template <class S>
DiscreteStateSpace<S, 3> three_state() {
  Mat<S, 3, 3> A;
  A << S(0.5), S(0.4), S(0), S(-0.3), S(0.6), S(0.5), S(0.2), S(0), S(0.4);
  Mat<S, 3, 1> B(S(0), S(0), S(1));
  Mat<S, 1, 3> C;
  C << S(1), S(0.5), S(0);
  return DiscreteStateSpace<S, 3>::make(A, B, C, Mat<S, 1, 1>::Zero(), S(1e-3)).value();
}

// Coefficient matching for A = [[α, β], [1, 0]], C = [c1 c2], target λ² + φ1 λ + φ2:
//   tr(A − L C) = α − c1 l1 − c2 l2 = −φ1,   det(A − L C) = c2 l1 + (β c1 − α c2) l2 − β = φ2.
std::array<double, 2> matched_gain(double alpha, double beta, double c1, double c2, double phi1, double phi2) {
  const double m11 = c1, m12 = c2, r1 = alpha + phi1;
  const double m21 = c2, m22 = beta * c1 - alpha * c2, r2 = phi2 + beta;
  const double det = m11 * m22 - m12 * m21;
  return {(r1 * m22 - m12 * r2) / det, (m11 * r2 - r1 * m21) / det};
}

// Characteristic polynomial [1, c1, …, cN] of F (Faddeev–LeVerrier), in double.
std::vector<double> charpoly(const Eigen::MatrixXd& F) {
  const Eigen::Index n = F.rows();
  std::vector<double> c(static_cast<std::size_t>(n + 1), 0.0);
  c[0] = 1.0;
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index k = 1; k <= n; ++k) {
    M = F * M + c[static_cast<std::size_t>(k - 1)] * Eigen::MatrixXd::Identity(n, n);
    c[static_cast<std::size_t>(k)] = -(F * M).trace() / static_cast<double>(k);
  }
  return c;
}

std::vector<double> poly_from_roots(const std::vector<cd>& roots) {
  std::vector<cd> c{1.0};
  for (const cd& r : roots) {
    std::vector<cd> next(c.size() + 1, 0.0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      next[i] += c[i];
      next[i + 1] -= r * c[i];
    }
    c = next;
  }
  std::vector<double> out;
  for (const cd& v : c) out.push_back(v.real());
  return out;
}

double cond2(const Eigen::MatrixXd& m) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m);
  return svd.singularValues()(0) / svd.singularValues()(m.rows() - 1);
}

template <class S, int N>
Eigen::MatrixXd to_double(const Mat<S, N, N>& m) {
  return m.template cast<double>();
}

// Checks eig(F) against `requested`: coefficients within tol_coeff, and each requested root
// (multiplicity m) within (tol_coeff)^(1/m) of a distinct eigenvalue — the sensitivity of an
// m-fold root to coefficient errors.
void check_spectrum(const Eigen::MatrixXd& F, const std::vector<cd>& requested, double tol_coeff) {
  const auto got = charpoly(F);
  const auto want = poly_from_roots(requested);
  REQUIRE(got.size() == want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    INFO("coefficient " << i << ": got " << got[i] << ", want " << want[i]);
    CHECK(std::abs(got[i] - want[i]) <= tol_coeff);
  }
  Eigen::EigenSolver<Eigen::MatrixXd> es(F, false);
  std::vector<cd> eig(es.eigenvalues().data(), es.eigenvalues().data() + es.eigenvalues().size());
  std::vector<bool> used(eig.size(), false);
  for (const cd& r : requested) {
    int mult = 0;
    for (const cd& q : requested) mult += std::abs(q - r) < 1e-12 ? 1 : 0;
    const double tol = 4.0 * std::pow(tol_coeff * (1.0 + std::abs(r)), 1.0 / mult);
    std::size_t best = 0;
    double dist = 1e300;
    for (std::size_t j = 0; j < eig.size(); ++j)
      if (!used[j] && std::abs(eig[j] - r) < dist) {
        dist = std::abs(eig[j] - r);
        best = j;
      }
    used[best] = true;
    INFO("requested pole " << r << " nearest eigenvalue " << eig[best] << " (multiplicity " << mult << ")");
    CHECK(dist <= tol);
  }
}

// Accuracy of a design: the gain's relative error is about κ(obsv)·ε (see the header); it moves
// F = A − L C by about κ ε ‖L‖‖C‖, and the k-th coefficient of det(λI − F) by up to about
// k ‖F‖^(k−1) times that. With s = ‖A‖ + ‖L‖‖C‖ ≥ ‖F‖ the bound is ≈ N κ ε s^N; 50 is the margin.
template <class S, int N>
double design_tol(double kappa, const Mat<S, N, N>& A, const Vec<S, N>& L, const Mat<S, 1, N>& C) {
  const double s = double(A.norm()) + double(L.norm()) * double(C.norm());
  return 50.0 * kappa * static_cast<double>(std::numeric_limits<S>::epsilon()) * std::pow(std::max(1.0, s), N);
}

template <class S, int N>
Eigen::MatrixXd obsv(const Mat<S, N, N>& A, const Mat<S, 1, N>& C) {
  Eigen::MatrixXd o(N, N);
  Eigen::RowVectorXd r = C.template cast<double>();
  for (int i = 0; i < N; ++i) {
    o.row(i) = r;
    r = r * A.template cast<double>();
  }
  return o;
}

template <class S>
std::vector<std::complex<S>> cast_poles(const std::vector<cd>& p) {
  std::vector<std::complex<S>> out;
  for (const cd& v : p) out.emplace_back(static_cast<S>(v.real()), static_cast<S>(v.imag()));
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("Ackermann places real, repeated and complex z-plane poles", "[observe][pole_placement]", float,
                   double) {
  using S = TestType;
  const double zT = std::exp(-5.0 * thesis_T);
  SECTION("thesis plant, 2 states") {
    const auto sys = thesis_discrete<S>();
    const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C()));
    const std::vector<std::vector<cd>> sets = {
        {0.9, 0.8}, {0.9, 0.9}, {cd(0.6, 0.3), cd(0.6, -0.3)}, {0.0, 0.0}, {zT, zT}, {-0.5, 0.2}};
    for (const auto& poles : sets) {
      const auto p = cast_poles<S>(poles);
      auto L = place_observer_poles(sys, p);
      REQUIRE(L.ok());
      const Mat<S, 2, 2> F = sys.A() - *L * sys.C();
      INFO("poles " << poles[0] << ", " << poles[1] << "  L = " << (*L)(0) << ", " << (*L)(1));
      check_spectrum(to_double<S, 2>(F), poles, design_tol<S, 2>(kappa, sys.A(), *L, sys.C()));
      // Independent oracle: coefficient matching solved in double.
      const auto want = poly_from_roots(poles);
      const auto lm = matched_gain(-a1, -a2, c1_real, c2_real, want[1], want[2]);
      CHECK(std::abs(double((*L)(0)) - lm[0]) <= 10 * kappa * std::numeric_limits<S>::epsilon() * (1 + std::abs(lm[0])));
      CHECK(std::abs(double((*L)(1)) - lm[1]) <= 10 * kappa * std::numeric_limits<S>::epsilon() * (1 + std::abs(lm[1])));
    }
  }
  SECTION("three states") {
    const auto sys = three_state<S>();
    const double kappa = cond2(obsv<S, 3>(sys.A(), sys.C()));
    CHECK(kappa == Approx(13.97).epsilon(0.01));
    const std::vector<std::vector<cd>> sets = {
        {0.5, 0.5, 0.5}, {cd(0.7, 0.2), 0.3, cd(0.7, -0.2)}, {0.2, -0.4, 0.6}, {0.0, 0.0, 0.0}, {0.1, 0.1, 0.8}};
    for (const auto& poles : sets) {
      auto L = place_observer_poles(sys, cast_poles<S>(poles));
      REQUIRE(L.ok());
      const Mat<S, 3, 3> F = sys.A() - *L * sys.C();
      check_spectrum(to_double<S, 3>(F), poles, design_tol<S, 3>(kappa, sys.A(), *L, sys.C()));
    }
  }
}

TEMPLATE_TEST_CASE("Current-form gain M gives eig(A - M C A) = poles and equals A^-1 L", "[observe][pole_placement]",
                   float, double) {
  using S = TestType;
  const auto sys = thesis_discrete<S>();
  const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C())) * cond2(sys.A().template cast<double>());
  const std::vector<std::vector<cd>> sets = {{0.9, 0.9}, {cd(0.5, 0.4), cd(0.5, -0.4)}, {0.3, 0.7}};
  for (const auto& poles : sets) {
    auto M = place_observer_poles(sys, cast_poles<S>(poles), ObserverForm::current);
    auto L = place_observer_poles(sys, cast_poles<S>(poles), ObserverForm::predictor);
    REQUIRE(M.ok());
    REQUIRE(L.ok());
    const Mat<S, 1, 2> ca = sys.C() * sys.A();
    const Mat<S, 2, 2> F = sys.A() - *M * ca;
    check_spectrum(to_double<S, 2>(F), poles, design_tol<S, 2>(kappa, sys.A(), *M, ca));
    // M = A⁻¹ L with the 2×2 inverse written out.
    const double a = double(sys.A()(0, 0)), b = double(sys.A()(0, 1)), c = double(sys.A()(1, 0)),
                 d = double(sys.A()(1, 1));
    const double det = a * d - b * c;
    const double m0 = (d * double((*L)(0)) - b * double((*L)(1))) / det;
    const double m1 = (-c * double((*L)(0)) + a * double((*L)(1))) / det;
    const double tol = 20 * kappa * std::numeric_limits<S>::epsilon();
    CHECK(std::abs(double((*M)(0)) - m0) <= tol * (1 + std::abs(m0)));
    CHECK(std::abs(double((*M)(1)) - m1) <= tol * (1 + std::abs(m1)));
  }
}

TEMPLATE_TEST_CASE("s-plane poles are mapped by z = exp(sT)", "[observe][pole_placement]", float, double) {
  using S = TestType;
  const auto sys = thesis_discrete<S>();
  const double T = thesis_T;
  const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C()));
  SECTION("real, repeated: the thesis's -5, -5") {
    const std::array<std::complex<S>, 2> s{S(-5), S(-5)};
    auto L = place_observer_poles_from_s(sys, s);
    REQUIRE(L.ok());
    const double z = std::exp(-5.0 * T);
    const auto want = poly_from_roots({z, z});
    const auto lm = matched_gain(-a1, -a2, c1_real, c2_real, want[1], want[2]);
    const double tol = 10 * kappa * std::numeric_limits<S>::epsilon();
    CHECK(std::abs(double((*L)(0)) - lm[0]) <= tol * (1 + std::abs(lm[0])));
    CHECK(std::abs(double((*L)(1)) - lm[1]) <= tol * (1 + std::abs(lm[1])));
    // The numbers of the derivation in docs/observer.md.
    CHECK(lm[0] == Approx(0.163451).epsilon(1e-5));
    CHECK(lm[1] == Approx(0.536307).epsilon(1e-5));
  }
  SECTION("complex pair -800 ± 600j rad/s") {
    const std::array<std::complex<S>, 2> s{std::complex<S>(S(-800), S(600)), std::complex<S>(S(-800), S(-600))};
    auto L = place_observer_poles_from_s(sys, s);
    REQUIRE(L.ok());
    const cd z = std::exp(cd(-800, 600) * T);
    const Mat<S, 2, 2> F = sys.A() - *L * sys.C();
    check_spectrum(to_double<S, 2>(F), {z, std::conj(z)}, design_tol<S, 2>(kappa, sys.A(), *L, sys.C()));
  }
  SECTION("current form from s-plane poles") {
    const std::array<std::complex<S>, 2> s{S(-400), S(-1200)};
    auto M = place_observer_poles_from_s(sys, s, ObserverForm::current);
    REQUIRE(M.ok());
    const Mat<S, 1, 2> ca = sys.C() * sys.A();
    const Mat<S, 2, 2> F = sys.A() - *M * ca;
    check_spectrum(to_double<S, 2>(F), {std::exp(-400 * T), std::exp(-1200 * T)},
                   design_tol<S, 2>(kappa * cond2(sys.A().template cast<double>()), sys.A(), *M, ca));
  }
}

TEMPLATE_TEST_CASE("The thesis's continuous observer design (sec. 4.3, erratum 4)", "[observe][pole_placement][thesis]",
                   float, double) {
  using S = TestType;
  const std::array<std::complex<S>, 2> s{S(-5), S(-5)};
  // The design as the thesis did it: A with 1.2872 and −0.29768, C as printed (2.1628, −1.9827).
  const auto sys = thesis_continuous<S>(c1_printed, c2_printed);
  const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C()));
  INFO("cond(obsv) = " << kappa);
  CHECK(kappa > 40.0);  // weak observability (erratum 4: ≈ 40–50)
  CHECK(kappa < 55.0);

  auto H = place_observer_poles(sys, s);
  REQUIRE(H.ok());
  const auto hm = matched_gain(-a1, -a2, c1_printed, c2_printed, 10.0, 25.0);
  const double tol = 10 * kappa * std::numeric_limits<S>::epsilon();
  CHECK(std::abs(double((*H)(0)) - hm[0]) <= tol * std::abs(hm[0]));
  CHECK(std::abs(double((*H)(1)) - hm[1]) <= tol * std::abs(hm[1]));
  // docs/thesis.md, correction 4: Ackermann gives H = [359.43; 386.38] ...
  CHECK(double((*H)(0)) == Approx(359.43).margin(0.005));
  CHECK(double((*H)(1)) == Approx(386.38).margin(0.005));
  // ... within 0.2 % of the printed gains read in the corrected order [h1; h2] = [359.86; 386.86].
  CHECK(std::abs(double((*H)(0)) / 359.86 - 1) < 0.002);
  CHECK(std::abs(double((*H)(1)) / 386.86 - 1) < 0.002);
  // The error dynamics are s² + 10 s + 25.
  const Mat<S, 2, 2> F = sys.A() - *H * sys.C();
  check_spectrum(to_double<S, 2>(F), {-5.0, -5.0}, design_tol<S, 2>(kappa, sys.A(), *H, sys.C()));

  // The printed A − HC (eq. 4.4) is A − H C with H = [359.86; 386.86] (the corrected order).
  const double A12 = -a2;
  CHECK(-a1 - 359.86 * c1_printed == Approx(-777.018).margin(0.001));
  CHECK(A12 - 359.86 * c2_printed == Approx(713.1923).margin(0.005));
  CHECK(1.0 - 386.86 * c1_printed == Approx(-835.70).margin(0.001));
  CHECK(0.0 - 386.86 * c2_printed == Approx(767.027).margin(0.001));

  // Eigenvalues of a 2×2 [[p, q], [r, t]] in closed form.
  auto eig2 = [](double p, double q, double r, double t) {
    const cd half_tr = (p + t) / 2, disc = std::sqrt(cd(half_tr * half_tr - (p * t - q * r)));
    return std::array<cd, 2>{half_tr + disc, half_tr - disc};
  };
  // Printed gains in the corrected order: a stable observer near −5 ± 0.31j (rounding of H).
  const auto good = eig2(-a1 - 359.86 * c1_printed, A12 - 359.86 * c2_printed, 1.0 - 386.86 * c1_printed,
                         -386.86 * c2_printed);
  CHECK(good[0].real() < 0);
  CHECK(good[1].real() < 0);
  CHECK(good[0].real() == Approx(-4.995).margin(0.001));
  CHECK(std::abs(good[0].imag()) == Approx(0.313).margin(0.001));
  // The text's labelling h1 = 386.86, h2 = 359.86: one eigenvalue +0.65 — an unstable observer.
  const auto bad = eig2(-a1 - 386.86 * c1_printed, A12 - 386.86 * c2_printed, 1.0 - 359.86 * c1_printed,
                        -359.86 * c2_printed);
  const double worst = std::max(bad[0].real(), bad[1].real());
  CHECK(worst == Approx(0.65).margin(0.01));
  CHECK(std::min(bad[0].real(), bad[1].real()) == Approx(-122.6).margin(0.1));
}

TEMPLATE_TEST_CASE("The same continuous design with the corrected realisation's C", "[observe][pole_placement][thesis]",
                   float, double) {
  using S = TestType;
  // With C = [2.15076 −1.97992] (erratum 2) the gains differ by 6 %: the thesis used the printed C.
  const auto sys = thesis_continuous<S>(c1_real, c2_real);
  const std::array<std::complex<S>, 2> s{S(-5), S(-5)};
  auto H = place_observer_poles(sys, s);
  REQUIRE(H.ok());
  const auto hm = matched_gain(-a1, -a2, c1_real, c2_real, 10.0, 25.0);
  const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C()));
  CHECK(kappa == Approx(51.96).epsilon(0.001));
  const double tol = 10 * kappa * std::numeric_limits<S>::epsilon();
  CHECK(std::abs(double((*H)(0)) - hm[0]) <= tol * std::abs(hm[0]));
  CHECK(std::abs(double((*H)(1)) - hm[1]) <= tol * std::abs(hm[1]));
  CHECK(hm[0] == Approx(382.358).epsilon(1e-5));
  CHECK(hm[1] == Approx(409.650).epsilon(1e-5));
  CHECK(double((*H)(0)) / 359.86 - 1 > 0.05);

  SECTION("complex continuous poles -3 ± 4j") {
    const std::array<std::complex<S>, 2> sc{std::complex<S>(-3, 4), std::complex<S>(-3, -4)};
    auto Hc = place_observer_poles(sys, sc);
    REQUIRE(Hc.ok());
    const Mat<S, 2, 2> F = sys.A() - *Hc * sys.C();
    check_spectrum(to_double<S, 2>(F), {cd(-3, 4), cd(-3, -4)},
                   design_tol<S, 2>(kappa, sys.A(), *Hc, sys.C()));
  }
}

TEMPLATE_TEST_CASE("Bad pole sets are refused with an error naming the rule", "[observe][pole_placement][errors]",
                   float, double) {
  using S = TestType;
  using C = std::complex<S>;
  const auto sys = thesis_discrete<S>();
  const auto cont = thesis_continuous<S>(c1_printed, c2_printed);

  SECTION("wrong count") {
    const std::array<C, 3> p{S(0.5), S(0.5), S(0.5)};
    auto r = place_observer_poles(sys, p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::size_mismatch);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("3 poles") && Catch::Contains("order 2"));
  }
  SECTION("non-finite") {
    const std::array<C, 2> p{C(S(0.5), std::numeric_limits<S>::quiet_NaN()), S(0.5)};
    auto r = place_observer_poles(sys, p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("pole 0"));
  }
  SECTION("complex pole without its conjugate") {
    const std::array<C, 2> p{C(S(0.5), S(0.3)), C(S(0.5), S(0.3))};
    auto r = place_observer_poles(sys, p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("conjugate"));
    const std::array<C, 2> q{C(S(-3), S(4)), S(-3)};
    auto rc = place_observer_poles(cont, q);
    REQUIRE_FALSE(rc.ok());
    CHECK(rc.error().code == ErrorCode::invalid_argument);
  }
  SECTION("unstable poles") {
    const std::array<C, 2> p{S(0.5), S(-1.2)};
    auto r = place_observer_poles(sys, p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::unstable);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("pole 1") && Catch::Contains("|z| = 1.2"));
    const std::array<C, 2> on_circle{C(S(0.6), S(0.8)), C(S(0.6), S(-0.8))};
    CHECK(place_observer_poles(sys, on_circle).error().code == ErrorCode::unstable);
    const std::array<C, 2> s{S(-5), S(2)};
    auto rs = place_observer_poles_from_s(sys, s);
    REQUIRE_FALSE(rs.ok());
    CHECK(rs.error().code == ErrorCode::unstable);
    CHECK_THAT(std::string(rs.error().what()), Catch::Contains("Re s = 2"));
    auto rc = place_observer_poles(cont, s);
    REQUIRE_FALSE(rc.ok());
    CHECK(rc.error().code == ErrorCode::unstable);
  }
}

TEMPLATE_TEST_CASE("Unobservable and weakly observable pairs are refused, naming cond(obsv)",
                   "[observe][pole_placement][errors]", float, double) {
  using S = TestType;
  const std::array<std::complex<S>, 2> p{S(0.3), S(0.4)};
  const S limit = max_observability_condition<S>();
  CHECK(double(limit) == Approx(1.0 / std::sqrt(double(std::numeric_limits<S>::epsilon()))));

  SECTION("diagonal A, C sees only the first mode") {
    Mat<S, 2, 2> A;
    A << S(0.5), S(0), S(0), S(0.8);
    Mat<S, 1, 2> C(S(1), S(0));
    const auto sys = DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), C, Mat<S, 1, 1>::Zero(), S(1)).value();
    for (ObserverForm form : {ObserverForm::predictor, ObserverForm::current}) {
      auto r = place_observer_poles(sys, p, form);
      REQUIRE_FALSE(r.ok());
      CHECK(r.error().code == ErrorCode::rank_deficient);
      CHECK_THAT(std::string(r.error().what()), Catch::Contains("condition number inf"));
    }
    const auto cs = ContinuousStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), C, Mat<S, 1, 1>::Zero()).value();
    const std::array<std::complex<S>, 2> s{S(-1), S(-2)};
    CHECK(place_observer_poles(cs, s).error().code == ErrorCode::rank_deficient);
  }
  SECTION("nearly repeated modes: the threshold follows epsilon of S") {
    // A = diag(0.5, 0.5 + δ), C = [1 1]: O = [[1, 1], [0.5, 0.5 + δ]], κ ≈ 2.5/δ.
    const double delta = 1e-5;
    Mat<S, 2, 2> A;
    A << S(0.5), S(0), S(0), S(0.5 + delta);
    const auto sys =
        DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), Mat<S, 1, 2>(S(1), S(1)), Mat<S, 1, 1>::Zero(), S(1))
            .value();
    const double kappa = cond2(obsv<S, 2>(sys.A(), sys.C()));
    INFO("cond(obsv) = " << kappa);
    auto r = place_observer_poles(sys, p);
    if (kappa > double(limit)) {  // float: κ ≈ 2.5e5 > 2896
      REQUIRE_FALSE(r.ok());
      CHECK(r.error().code == ErrorCode::rank_deficient);
      CHECK_THAT(std::string(r.error().what()), Catch::Contains("condition number") && Catch::Contains("(A, C)"));
      CHECK(sizeof(S) == 4);
    } else {  // double: κ ≈ 2.5e5 < 6.7e7, the design is made and correct
      REQUIRE(r.ok());
      CHECK(sizeof(S) == 8);
      const Mat<S, 2, 2> F = sys.A() - *r * sys.C();
      check_spectrum(to_double<S, 2>(F), {0.3, 0.4}, design_tol<S, 2>(kappa, sys.A(), *r, sys.C()));
    }
  }
  SECTION("current form needs A invertible") {
    Mat<S, 2, 2> A;
    A << S(0.5), S(0), S(0), S(0);
    const auto sys =
        DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), Mat<S, 1, 2>(S(1), S(1)), Mat<S, 1, 1>::Zero(), S(1))
            .value();
    REQUIRE(place_observer_poles(sys, p).ok());  // (A, C) is observable
    auto r = place_observer_poles(sys, p, ObserverForm::current);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("(A, C A)"));
  }
}

TEMPLATE_TEST_CASE("One-state systems", "[observe][pole_placement]", float, double) {
  using S = TestType;
  // x(k+1) = 0.9 x + u, y = 2 x: L = (0.9 − p)/2.
  const auto sys = DiscreteStateSpace<S, 1>::make(Mat<S, 1, 1>::Constant(S(0.9)), Mat<S, 1, 1>::Constant(S(1)),
                                                  Mat<S, 1, 1>::Constant(S(2)), Mat<S, 1, 1>::Zero(), S(0.01))
                       .value();
  const std::array<std::complex<S>, 1> p{S(0.2)};
  auto L = place_observer_poles(sys, p);
  REQUIRE(L.ok());
  CHECK(double((*L)(0)) == Approx(0.35).epsilon(10 * std::numeric_limits<S>::epsilon()));
  auto M = place_observer_poles(sys, p, ObserverForm::current);  // 0.9 − M·2·0.9 = 0.2
  REQUIRE(M.ok());
  CHECK(double((*M)(0)) == Approx(0.7 / 1.8).epsilon(10 * std::numeric_limits<S>::epsilon()));
}

namespace {
/// The number printed just before `tail` in `text` (e.g. the distance before " apart").
double number_before(std::string_view text, std::string_view tail) {
  const auto end = text.find(tail);
  if (end == std::string_view::npos) return -1;
  auto begin = text.rfind(' ', end - 1);
  return std::stod(std::string(text.substr(begin + 1, end - begin - 1)));
}
}  // namespace

TEMPLATE_TEST_CASE("A refusal says which mode is cancelled and what to do", "[observe][pole_placement][errors]",
                   float, double) {
  using S = TestType;
  SECTION("a realisation with delay states that B's zero at z = 0 cancels") {
    // Box-Jenkins nb = 2, nf = 2, nk = 2: B/F realised with 2 states, then 2 delay states.
    // G = (b0 z + b1)/(z (z² + f1 z + f2)) has 3 poles: one delay pole z = 0 is cancelled.
    const auto b = Polynomial<S>::make({S(0.5), S(0.3)}).value();
    const auto f = Polynomial<S>::make({S(1), S(-1.2), S(0.5)}).value();
    const auto sys = realise_with_delay_states<2, 2>(b, f, S(1e-3)).value();
    auto r = place_observer_poles(sys, {0.2, 0.3, 0.4, 0.5});
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
    INFO(r.error().what());
    CHECK(test::mentions(r.error(), "is unobservable: the pole z = 0 is cancelled by a zero at 0"));
    CHECK(test::mentions(r.error(), "realise with realise_minimal"));
    CHECK(place_observer_poles(realise_minimal<4>(b, f, 2, S(1e-3)).value(), {0.2, 0.3, 0.4}).ok());
  }
  SECTION("a mode C does not see: its state and pole are named") {
    // A = diag(0.5, 0.8), C = [1 0], B = [1 1]: C adj(zI − A) B = z − 0.8, which cancels z = 0.8.
    Mat<S, 2, 2> A;
    A << S(0.5), S(0), S(0), S(0.8);
    const auto sys =
        DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), Mat<S, 1, 2>(S(1), S(0)), Mat<S, 1, 1>::Zero(), S(1))
            .value();
    auto r = place_observer_poles(sys, {0.3, 0.4});
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(test::mentions(r.error(), "state 2 is unobservable: the pole z = 0.8 is cancelled by a zero at 0.8"));
  }
  SECTION("weak observability: the near pole-zero pair and its distance") {
    // A = diag(a, a + δ), B = C' = [1 1]: G = 1/(z − a) + 1/(z − a − δ) has its zero at a + δ/2,
    // δ/2 from both poles; κ(O) ≈ 2.5/δ is above 1/√ε but the pair is not exactly cancelled.
    const double delta = std::is_same_v<S, float> ? 3e-5 : 1e-9;
    Mat<S, 2, 2> A;
    A << S(0.5), S(0), S(0), S(0.5 + delta);
    const auto sys =
        DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(1)), Mat<S, 1, 2>(S(1), S(1)), Mat<S, 1, 1>::Zero(), S(1))
            .value();
    auto r = place_observer_poles(sys, {0.3, 0.4});
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(test::mentions(r.error(), "weakly observable"));
    CHECK(test::mentions(r.error(), "pole z = 0.5"));
    const double distance = number_before(r.error().what(), " apart");
    // |0.5 + δ/2 − pole|, pole = 0.5 or 0.5 + δ as represented in S.
    CHECK(distance == Approx(delta / 2).epsilon(0.1));
  }
  SECTION("the current form on a model with a pole at z = 0") {
    const auto b = Polynomial<S>::make({S(0.5), S(0.3)}).value();
    const auto f = Polynomial<S>::make({S(1), S(-1.2), S(0.5)}).value();
    const auto sys = realise_minimal<4>(b, f, 2, S(1e-3)).value();
    auto r = place_observer_poles(sys, {0.2, 0.3, 0.4}, ObserverForm::current);
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(test::mentions(r.error(), "A is singular"));
    CHECK(test::mentions(r.error(), "use the predictor form"));
  }
}

TEMPLATE_TEST_CASE("Poles as braced lists of reals and as the presets' real arrays", "[observe][pole_placement]",
                   float, double) {
  using S = TestType;
  namespace mou = presets::mou2002;
  const auto model = mou::delay_free_state_space<S>();
  const std::array<std::complex<S>, 2> zc{S(0.5), S(0.5)};
  const auto by_complex = place_observer_poles(model, zc).value();
  const auto by_list = place_observer_poles(model, {0.5, 0.5}).value();
  CHECK(by_list == by_complex);  // the same design through another entry point
  const std::array<S, 2> zr{S(0.5), S(0.5)};
  CHECK(place_observer_poles(model, zr).value() == by_complex);
  CHECK(place_observer_poles(model, {0.5, 0.5}, ObserverForm::current).value() ==
        place_observer_poles(model, zc, ObserverForm::current).value());

  const std::array<std::complex<S>, 2> sc{S(-5), S(-5)};
  const auto s_complex = place_observer_poles_from_s(model, sc).value();
  CHECK(place_observer_poles_from_s(model, mou::observer_s_poles<S>).value() == s_complex);
  CHECK(place_observer_poles_from_s(model, {-5.0, -5.0}).value() == s_complex);

  auto wrong = place_observer_poles(model, {0.5, 0.5, 0.5});
  REQUIRE_FALSE(wrong.ok());
  CHECK(wrong.error().code == ErrorCode::size_mismatch);
  CHECK(test::mentions(wrong.error(), "3 poles given for a system of order 2"));
}

TEMPLATE_TEST_CASE("A capacity model (up_to<Max>) gets the fixed-size model's gain", "[observe][pole_placement][capacity]",
                   float, double) {
  using S = TestType;
  Mat<S, 3, 3> A;
  A << S(0.9), S(0.1), S(0), S(0), S(0.5), S(0.2), S(0.1), S(0), S(0.3);
  const Mat<S, 3, 1> B(S(1), S(0.5), S(0.25));
  const Mat<S, 1, 3> C(S(1), S(-1), S(2));
  const auto fixed = DiscreteStateSpace<S, 3>::make(A, B, C, Mat<S, 1, 1>::Zero(), S(1)).value();
  const auto cap = DiscreteStateSpace<S, up_to<6>>::make(A, B, C, Mat<S, 1, 1>::Zero(), S(1)).value();
  for (auto form : {ObserverForm::predictor, ObserverForm::current}) {
    const auto lf = place_observer_poles(fixed, {0.1, 0.2, 0.3}, form).value();
    const auto lc = place_observer_poles(cap, {0.1, 0.2, 0.3}, form).value();
    REQUIRE(lc.size() == 3);
    for (int i = 0; i < 3; ++i) CHECK(double(lc(i)) == Approx(double(lf(i))).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-11));
  }
  CHECK(place_observer_poles(cap, {0.1, 0.2}).error().code == ErrorCode::size_mismatch);
}

namespace {

// The companion (last-row) realisation of the plant with poles `plant`, measured by C = e₁ᵀ: its
// observability matrix is the identity (κ = 1, accepted by the conditioning rule at any order),
// yet Ackermann's φ(A) loses digits with every power of A. Order n ≤ 12, as a capacity model.
template <class S>
DiscreteStateSpace<S, up_to<12>> companion_plant(const std::vector<cd>& plant) {
  const int n = static_cast<int>(plant.size());
  const auto c = poly_from_roots(plant);  // [1, c1, …, cn] of ∏(z − pᵢ)
  Mat<S, up_to<12>, up_to<12>> A = Mat<S, up_to<12>, up_to<12>>::Zero(n, n);
  for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = S(1);
  for (int j = 0; j < n; ++j) A(n - 1, j) = S(-c[static_cast<std::size_t>(n - j)]);
  Mat<S, up_to<12>, 1> B = Mat<S, up_to<12>, 1>::Zero(n, 1);
  B(n - 1) = S(1);
  Mat<S, 1, up_to<12>> C = Mat<S, 1, up_to<12>>::Zero(1, n);
  C(0) = S(1);
  return DiscreteStateSpace<S, up_to<12>>::make(A, B, C, Mat<S, 1, 1>::Zero(), S(1)).value();
}

// The largest distance from a requested pole to its eigenvalue of A − L C (Eigen's EigenSolver,
// in double, each eigenvalue matched once).
template <class S>
double worst_miss(const DiscreteStateSpace<S, up_to<12>>& sys, const Vec<S, up_to<12>>& L, const std::vector<cd>& want) {
  const Eigen::MatrixXd F = sys.A().template cast<double>() - L.template cast<double>() * sys.C().template cast<double>();
  Eigen::EigenSolver<Eigen::MatrixXd> es(F, false);
  std::vector<bool> used(want.size(), false);
  double worst = 0;
  for (const cd& w : want) {
    std::size_t best = 0;
    double dist = 1e300;
    for (std::size_t j = 0; j < want.size(); ++j)
      if (!used[j] && std::abs(es.eigenvalues()[static_cast<Eigen::Index>(j)] - w) < dist) {
        dist = std::abs(es.eigenvalues()[static_cast<Eigen::Index>(j)] - w);
        best = j;
      }
    used[best] = true;
    worst = std::max(worst, dist);
  }
  return worst;
}

}  // namespace

TEMPLATE_TEST_CASE("Placed poles are checked: within the stated tolerance, or an Error naming the miss",
                   "[observe][pole_placement][numerics]", float, double) {
  using S = TestType;
  const double tolerance = std::cbrt(double(std::numeric_limits<S>::epsilon()));  // ε^(1/3) of S
  SECTION("real plant poles 0.90 … 0.99, observer poles 0.30 … 0.85, n = 6 … 12") {
    // Ackermann's gain (the previous implementation, measured with this oracle) left the poles
    // 6.7e-10, 7.7e-7, 0.023, 0.17 away in double and 0.097, 0.23, 0.93, 1.26 in float, silently.
    for (const int n : {6, 8, 10, 12}) {
      std::vector<cd> plant, want;
      for (int k = 0; k < n; ++k) {
        plant.emplace_back(0.90 + 0.09 * k / (n - 1), 0.0);
        want.emplace_back(0.3 + 0.55 * k / (n - 1), 0.0);
      }
      const auto sys = companion_plant<S>(plant);
      auto L = place_observer_poles(sys, cast_poles<S>(want));
      INFO("n = " << n << ": " << (L.ok() ? std::string("placed") : std::string(L.error().what())));
      if (L.ok()) {
        CHECK(worst_miss(sys, *L, want) <= tolerance);
      } else {
        CHECK(L.error().code == ErrorCode::rank_deficient);
        CHECK(test::mentions(L.error(), "wanted"));
        CHECK(test::mentions(L.error(), "achieved"));
        CHECK(test::mentions(L.error(), "tolerance"));
      }
      // The well-conditioned ends are placed in double (n = 6: 4.6e-10, n = 8: 3.5e-7 by this
      // oracle); float's rounding of L alone moves a pole by 0.01 at n = 6.
      if (std::is_same_v<S, double> && n <= 8) CHECK(L.ok());
      if (std::is_same_v<S, float> || n >= 10) CHECK_FALSE(L.ok());
    }
  }
  SECTION("complex plant and observer poles, n = 12") {
    // Plant 0.95 e^{±jθk}, observer r_k e^{±j 0.9 θk}, r_k = 0.30 … 0.63: well-conditioned.
    // Ackermann: 6.1e-13 (double), 3.8e-4 (float); here 9e-13 and 1.0e-4.
    std::vector<cd> plant, want;
    for (int k = 0; k < 6; ++k) {
      const double th = (k + 0.5) * std::numbers::pi / 6.5;
      plant.push_back(std::polar(0.95, th));
      plant.push_back(std::polar(0.95, -th));
      const double r = 0.3 + 0.4 * k / 6.0;
      want.push_back(std::polar(r, 0.9 * th));
      want.push_back(std::polar(r, -0.9 * th));
    }
    const auto sys = companion_plant<S>(plant);
    const auto L = test::made(place_observer_poles(sys, cast_poles<S>(want)));
    CHECK(worst_miss(sys, L, want) <= test::tol<S>(1e-11, 2e-4));
  }
}
