#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <random>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "magctl/model/polynomial.hpp"

using namespace magctl;

TEMPLATE_TEST_CASE("Polynomial roots are those of z^n P(1/z)", "[model][polynomial]", float, double) {
  using S = TestType;
  // (1 − 0.9 q⁻¹)(1 − 0.2 q⁻¹) = 1 − 1.1 q⁻¹ + 0.18 q⁻²: roots 0.9 and 0.2.
  auto p = Polynomial<S>::make({S(1), S(-1.1), S(0.18)});
  REQUIRE(p.ok());
  auto r = p->roots();
  REQUIRE(r.size() == 2);
  std::vector<S> re = {r[0].real(), r[1].real()};
  std::sort(re.begin(), re.end());
  CHECK(re[0] == Approx(0.2).epsilon(1e-5));
  CHECK(re[1] == Approx(0.9).epsilon(1e-5));
  CHECK(p->is_stable());
  CHECK(p->sum() == Approx(1 - 1.1 + 0.18));
}

TEST_CASE("The thesis's denominator has poles 0.985 and 0.302 (docs/thesis.md, correction 1)", "[model][polynomial]") {
  auto den = Polynomial<double>::make({1.0, -1.2872, 0.29768}).value();
  auto r = den.roots();
  std::vector<double> re = {r[0].real(), r[1].real()};
  std::sort(re.begin(), re.end());
  // Quadratic formula, written out: z = (1.2872 ± sqrt(1.2872² − 4·0.29768)) / 2.
  const double disc = std::sqrt(1.2872 * 1.2872 - 4 * 0.29768);
  CHECK(re[0] == Approx((1.2872 - disc) / 2).epsilon(1e-12));
  CHECK(re[1] == Approx((1.2872 + disc) / 2).epsilon(1e-12));
  CHECK(re[1] == Approx(0.985).margin(5e-4));
  CHECK(re[0] == Approx(0.302).margin(5e-4));
  CHECK(den.is_stable());
}

TEST_CASE("Polynomial refuses bad coefficients", "[model][polynomial]") {
  CHECK(Polynomial<double>::make(std::span<const double>{}).error().code == ErrorCode::invalid_argument);
  CHECK(Polynomial<double>::make({1.0, std::nan("")}).error().code == ErrorCode::non_finite);
  std::vector<double> many(40, 1.0);
  CHECK(Polynomial<double>::make(many).error().code == ErrorCode::size_mismatch);
}

TEST_CASE("Complex roots and an unstable polynomial", "[model][polynomial]") {
  // z² − z + 1.25: roots 0.5 ± j, magnitude sqrt(1.25) > 1.
  auto p = Polynomial<double>::make({1.0, -1.0, 1.25}).value();
  CHECK(p.spectral_radius() == Approx(std::sqrt(1.25)));
  CHECK_FALSE(p.is_stable());
  // Evaluating at q⁻¹ = 1 gives the coefficient sum.
  CHECK(p.eval_backward(1.0) == Approx(1.25));
}

TEMPLATE_TEST_CASE("The zero polynomial has no roots to judge: not stable, stability() an Error", "[model][polynomial]",
                   float, double) {
  using S = TestType;
  for (std::size_t n : {1u, 2u, 5u}) {
    const std::vector<S> zeros(n, S(0));
    const auto p = Polynomial<S>::make(std::span<const S>(zeros)).value();  // accepted: a valid numerator
    INFO(n << " zero coefficients");
    CHECK(p.is_zero());
    CHECK_FALSE(p.is_stable());
    CHECK_FALSE(p.is_stable(S(0.5)));
    CHECK_FALSE(p.is_stable(S(-1)));
    CHECK(p.roots().size() == 0);
    const auto s = p.stability();
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == ErrorCode::invalid_argument);
    CHECK(std::string(s.error().what()) == "Polynomial::stability: all " + std::to_string(n) +
                                               " coefficients are zero: the zero polynomial has no roots to judge");
  }
  // The difference p − p is the zero polynomial too.
  const auto q = Polynomial<S>::make({S(1), S(-0.5)}).value();
  const auto diff = subtract(q, q).value();
  CHECK(diff.is_zero());
  CHECK_FALSE(diff.is_stable());
  // What is still stable: a nonzero constant (no roots), and a leading zero that lowers the
  // degree (0 + q⁻¹ − 0.5 q⁻²: the one root 0.5); stability() agrees with is_stable().
  const auto two = Polynomial<S>::make({S(2)}).value();
  CHECK_FALSE(two.is_zero());
  CHECK(two.is_stable());
  CHECK(two.stability().value());
  const auto lowered = Polynomial<S>::make({S(0), S(1), S(-0.5)}).value();
  CHECK(lowered.is_stable());
  CHECK(lowered.stability().value());
  CHECK(lowered.stability(S(0.4)).value());        // 0.5 < 0.6
  CHECK_FALSE(lowered.stability(S(0.6)).value());  // 0.5 ≥ 0.4
  const auto unstable = Polynomial<S>::make({S(1), S(-1.5)}).value();
  REQUIRE(unstable.stability().ok());
  CHECK_FALSE(unstable.stability().value());  // ran and answered: unstable is not an Error
  // stability() refuses a margin with no circle: 1 − margin ≤ 0, or not finite.
  for (S m : {S(1), S(2), std::numeric_limits<S>::infinity(), std::numeric_limits<S>::quiet_NaN()}) {
    INFO("margin " << m);
    const auto r = q.stability(m);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK_FALSE(q.is_stable(m));
  }
  // README's snippet, unchanged: a bool.
  auto den = Polynomial<S>::make({S(1), S(-1.2872), S(0.29768)});
  const bool stable = den->is_stable();
  CHECK(stable);
}

TEMPLATE_TEST_CASE("multiply is the convolution of the coefficients", "[model][polynomial]", float, double) {
  using S = TestType;
  // (1 − 0.5 q⁻¹)(2 + 3 q⁻¹ − q⁻²) = 2 + 2 q⁻¹ − 2.5 q⁻² + 0.5 q⁻³, expanded by hand.
  auto p = Polynomial<S>::make({S(1), S(-0.5)}).value();
  auto q = Polynomial<S>::make({S(2), S(3), S(-1)}).value();
  auto r = multiply(p, q);
  REQUIRE(r.ok());
  REQUIRE(r->size() == 4);
  CHECK((*r)[0] == Approx(2));
  CHECK((*r)[1] == Approx(2));
  CHECK((*r)[2] == Approx(-2.5));
  CHECK((*r)[3] == Approx(0.5));
  CHECK(multiply(q, p).value().coeffs() == r->coeffs());
  // The product's value is the product of values, at any w.
  for (double w : {-1.3, 0.2, 0.9}) {
    const S ws = S(w);
    CHECK(r->eval_backward(ws) == Approx(p.eval_backward(ws) * q.eval_backward(ws)).epsilon(1e-5));
  }
  // Roots of a product are the union of the factors' roots: 0.9 and 0.2.
  auto a = multiply(Polynomial<S>::make({S(1), S(-0.9)}).value(), Polynomial<S>::make({S(1), S(-0.2)}).value()).value();
  CHECK(a[1] == Approx(-1.1));
  CHECK(a[2] == Approx(0.18));
  // Multiplying by the constant 1 changes nothing.
  CHECK(multiply(Polynomial<S>{}, q).value().coeffs() == q.coeffs());
}

TEMPLATE_TEST_CASE("multiply refuses to exceed the capacity or overflow", "[model][polynomial]", float, double) {
  using S = TestType;
  using P = Polynomial<S, 5>;
  auto p = P::make({S(1), S(1), S(1)}).value();
  CHECK(multiply(p, p).ok());  // 3 + 3 − 1 = 5 coefficients: exactly fits
  auto p4 = P::make({S(1), S(1), S(1), S(1)}).value();
  auto r = multiply(p4, p);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::size_mismatch);
  const S big = std::numeric_limits<S>::max() / S(4);
  auto b = P::make({big, big}).value();
  CHECK(multiply(b, b).error().code == ErrorCode::non_finite);
  CHECK(add(b, P::make({big * S(3.5)}).value()).error().code == ErrorCode::non_finite);
}

TEMPLATE_TEST_CASE("add and subtract pad the shorter polynomial", "[model][polynomial]", float, double) {
  using S = TestType;
  auto p = Polynomial<S>::make({S(1), S(2), S(3)}).value();
  auto q = Polynomial<S>::make({S(0.5), S(-1)}).value();
  auto s = add(p, q).value();
  REQUIRE(s.size() == 3);
  CHECK(s[0] == S(1.5));
  CHECK(s[1] == S(1));
  CHECK(s[2] == S(3));
  auto d = subtract(q, p).value();
  REQUIRE(d.size() == 3);
  CHECK(d[0] == S(-0.5));
  CHECK(d[1] == S(-3));
  CHECK(d[2] == S(-3));
}

TEMPLATE_TEST_CASE("differencing(d) is (1 - q^-1)^d", "[model][polynomial]", float, double) {
  using S = TestType;
  CHECK(differencing<S>(0).value().size() == 1);
  CHECK(differencing<S>(0).value()[0] == S(1));
  auto d1 = differencing<S>(1).value();
  CHECK(d1.coeffs() == Polynomial<S>::make({S(1), S(-1)}).value().coeffs());
  // Binomial coefficients with alternating signs, written out: (1 − x)³ = 1 − 3x + 3x² − x³.
  CHECK(differencing<S>(3).value().coeffs() == Polynomial<S>::make({S(1), S(-3), S(3), S(-1)}).value().coeffs());
  // (1 − x)⁴ = 1 − 4x + 6x² − 4x³ + x⁴, and equals ∇²·∇².
  auto d4 = differencing<S>(4).value();
  CHECK(d4.coeffs() == Polynomial<S>::make({S(1), S(-4), S(6), S(-4), S(1)}).value().coeffs());
  auto d2 = differencing<S>(2).value();
  CHECK(multiply(d2, d2).value().coeffs() == d4.coeffs());
  CHECK(d4.sum() == S(0));  // a root at q⁻¹ = 1
  // Out of range.
  CHECK(differencing<S>(-1).error().code == ErrorCode::invalid_argument);
  CHECK(differencing<S, 4>(3).ok());
  CHECK(differencing<S, 4>(4).error().code == ErrorCode::invalid_argument);
}

namespace {

using RootList = std::vector<std::complex<long double>>;

/// Coefficients of Π (1 − rᵢ q⁻¹), expanded in long double (imaginary parts cancel in pairs).
template <class S>
Polynomial<S> from_roots(const RootList& roots) {
  std::vector<std::complex<long double>> c(1, 1.0L);
  for (const auto& r : roots) {
    c.push_back(0.0L);
    for (std::size_t k = c.size() - 1; k >= 1; --k) c[k] -= r * c[k - 1];
  }
  std::vector<S> a;
  for (const auto& x : c) a.push_back(static_cast<S>(x.real()));
  return Polynomial<S>::make(std::span<const S>(a)).value();
}

/// Largest distance from a computed root to its nearest unused expected root.
template <class Roots>
double match_error(const Roots& got, RootList expected) {
  double worst = 0;
  for (Index i = 0; i < got.size(); ++i) {
    const std::complex<long double> g(got[i].real(), got[i].imag());
    auto it = std::min_element(expected.begin(), expected.end(),
                               [&](const auto& a, const auto& b) { return std::abs(a - g) < std::abs(b - g); });
    worst = std::max(worst, double(std::abs(*it - g)));
    expected.erase(it);
  }
  return worst;
}

}  // namespace

TEMPLATE_TEST_CASE("roots() finds the roots a polynomial was built from", "[model][polynomial]", float, double) {
  using S = TestType;
  const double tol = std::is_same_v<S, float> ? 2e-3 : 1e-9;
  // Order 7: real and complex, with a root at 0.
  RootList r7 = {0.9L, -0.4L, 0.0L, std::polar(0.8L, 0.5L), std::polar(0.8L, -0.5L),
                 std::polar(1.3L, 2.0L), std::polar(1.3L, -2.0L)};
  auto p7 = from_roots<S>(r7);
  REQUIRE(p7.roots().size() == 7);
  CHECK(match_error(p7.roots(), r7) < tol);
  // z³ − 1 (the companion matrix is a cyclic permutation: the QR iteration needs its
  // exceptional shift) and z⁶ − 1: roots of unity.
  for (int n : {3, 6}) {
    std::vector<S> c(static_cast<std::size_t>(n) + 1, S(0));
    c[0] = S(1);
    c[static_cast<std::size_t>(n)] = S(-1);
    RootList unity;
    for (int k = 0; k < n; ++k) unity.push_back(std::polar(1.0L, 2 * 3.14159265358979323846L * k / n));
    const auto p = Polynomial<S>::make(std::span<const S>(c)).value();
    CHECK(match_error(p.roots(), unity) < tol);
  }
  // Order 23, the default capacity: 11 well-separated complex pairs and one real root.
  RootList r23 = {-0.7L};
  for (int k = 0; k < 11; ++k) {
    const auto z = std::polar(0.5L + 0.045L * k, 0.3L + 0.25L * k);
    r23.push_back(z);
    r23.push_back(std::conj(z));
  }
  if constexpr (std::is_same_v<S, double>) {  // float coefficients move these roots by ~1e-2
    auto p23 = from_roots<S>(r23);
    REQUIRE(p23.roots().size() == 23);
    CHECK(match_error(p23.roots(), r23) < 1e-8);
  }
  // A leading zero lowers the degree: 0·1 + 1·q⁻¹ − 0.5 q⁻² has the one root 0.5.
  const auto lead0 = Polynomial<S>::make({S(0), S(1), S(-0.5)}).value();
  REQUIRE(lead0.roots().size() == 1);
  CHECK(double(lead0.roots()[0].real()) == Approx(0.5));
}

TEMPLATE_TEST_CASE("is_stable (Schur-Cohn) agrees with the roots (QR iteration)", "[model][polynomial]", float, double) {
  using S = TestType;
  // Two independent methods on random polynomials of orders 1 … 10 with coefficients in
  // [−1.5, 1.5]; cases whose largest root is within 1e−3 of the circle are left out.
  std::mt19937 gen(2002);
  std::uniform_real_distribution<double> coef(-1.5, 1.5);
  int compared = 0, stable = 0;
  for (int trial = 0; trial < 500; ++trial) {
    std::vector<S> c{S(1)};
    for (int k = 0; k <= trial % 10; ++k) c.push_back(S(coef(gen)));
    const auto p = Polynomial<S>::make(std::span<const S>(c)).value();
    const double rho = double(p.spectral_radius());
    if (std::abs(rho - 1) < 1e-3) continue;
    ++compared;
    stable += rho < 1;
    INFO("trial " << trial << ", spectral radius " << rho);
    CHECK(p.is_stable() == (rho < 1));
    if (std::abs(rho - 0.9) >= 1e-3) CHECK(p.is_stable(S(0.1)) == (rho < 0.9));
  }
  CHECK(compared > 450);
  CHECK(stable > 50);  // both outcomes are exercised
}
