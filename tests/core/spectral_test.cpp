#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <span>
#include <vector>

#include "magctl/core/spectral.hpp"

using namespace magctl;

TEMPLATE_TEST_CASE("spectral_radius_of agrees with the eigenvalues", "[core][spectral]", float, double) {
  using S = TestType;
  const S tol = std::is_same_v<S, float> ? S(1e-6) : S(1e-9);
  // Real distinct, complex pair, repeated, nilpotent, and the thesis's A = [1.2872 −0.29768; 1 0].
  Mat<S, 2, 2> cases[] = {
      (Mat<S, 2, 2>() << S(1.2872), S(-0.29768), S(1), S(0)).finished(),
      (Mat<S, 2, 2>() << S(0.5), S(-0.8), S(0.8), S(0.5)).finished(),
      (Mat<S, 2, 2>() << S(0.3), S(1), S(0), S(0.3)).finished(),
      (Mat<S, 2, 2>() << S(0), S(1), S(0), S(0)).finished(),
      (Mat<S, 2, 2>() << S(-2.5), S(0.1), S(0.4), S(1.5)).finished(),
  };
  // The largest |λ| of each, by hand: λ² − tr λ + det = 0.
  const double expected[] = {
      (1.2872 + std::sqrt(1.2872 * 1.2872 - 4 * 0.29768)) / 2,  // real pair 0.985…, 0.302…
      std::sqrt(0.5 * 0.5 + 0.8 * 0.8),                         // 0.5 ± 0.8j
      0.3,                                                       // triangular: 0.3 twice
      0.0,                                                       // nilpotent
      0.5 + std::sqrt(0.25 + 3.75 + 0.04),                       // tr −1, det −3.79: −0.5 ± √4.04
  };
  // A repeated eigenvalue is a double root of the characteristic polynomial: any method
  // that goes through the polynomial resolves it only to about sqrt(epsilon).
  const S repeated_tol = S(1e-6);
  for (int index = 0; index < 5; ++index) {
    const S t = index == 2 ? repeated_tol : tol;
    CHECK(spectral_radius_of<S, 2>(cases[index]) == Approx(expected[index]).margin(t).epsilon(t));
  }
}

TEST_CASE("spectral_radius_of a 4x4 companion matrix with known roots", "[core][spectral]") {
  // Roots 0.9, −0.5, 0.3 ± 0.4j: (z−0.9)(z+0.5)(z²−0.6z+0.25).
  Mat<double, 4, 4> a = Mat<double, 4, 4>::Zero();
  // z⁴ + c3 z³ + c2 z² + c1 z + c0, expanded by hand.
  const double c3 = -(0.9 - 0.5 + 0.6), c2 = 0.25 + 0.6 * 0.4 + (-0.45);
  const double c1 = -(0.25 * 0.4 + 0.6 * (-0.45)), c0 = 0.25 * (-0.45);
  a.row(0) << -c3, -c2, -c1, -c0;
  a(1, 0) = a(2, 1) = a(3, 2) = 1;
  CHECK(spectral_radius_of<double, 4>(a) == Approx(0.9).epsilon(1e-10));
  // A repeated pair (z − 0.5)²(z − 0.2)(z + 0.1) through the bisection path.
  Mat<double, 4, 4> b = Mat<double, 4, 4>::Zero();
  b(0, 0) = 0.5; b(0, 1) = 1; b(1, 1) = 0.5; b(2, 2) = 0.2; b(3, 3) = -0.1; b(2, 3) = 0.7;
  CHECK(spectral_radius_of<double, 4>(b) == Approx(0.5).epsilon(2e-6));
  a(0, 0) = std::nan("");
  CHECK(std::isnan(spectral_radius_of<double, 4>(a)));
}

namespace {

/// Coefficients a[0] = 1, a[1], …, a[n] of Π (z − rᵢ), expanded in long double complex
/// arithmetic (the imaginary parts cancel for conjugate pairs), rounded to S.
template <class S>
std::vector<S> from_roots(const std::vector<std::complex<long double>>& roots) {
  std::vector<std::complex<long double>> c(1, 1.0L);
  for (const auto& r : roots) {
    c.push_back(0.0L);
    for (std::size_t k = c.size() - 1; k >= 1; --k) c[k] -= r * c[k - 1];
  }
  std::vector<S> a;
  for (const auto& x : c) a.push_back(static_cast<S>(x.real()));
  return a;
}

std::vector<std::complex<long double>> pair(long double mag, long double angle) {
  const auto r = std::polar(mag, angle);
  return {r, std::conj(r)};
}

std::vector<std::complex<long double>> join(std::initializer_list<std::vector<std::complex<long double>>> parts) {
  std::vector<std::complex<long double>> all;
  for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  return all;
}

template <class S>
bool stable(const std::vector<S>& a, S radius = S(1)) {
  return schur_stable(std::span<const S>(a), radius);
}

}  // namespace

TEMPLATE_TEST_CASE("schur_stable agrees with the roots a polynomial was built from", "[core][spectral]", float, double) {
  using S = TestType;
  using R = std::vector<std::complex<long double>>;
  // Inside: real roots, a complex pair, a repeated root, a mixture of order 7.
  CHECK(stable(from_roots<S>(R{0.9L, 0.2L})));
  CHECK(stable(from_roots<S>(R{std::complex<long double>(-0.95L)})));
  CHECK(stable(from_roots<S>(pair(0.97L, 2.0L))));
  CHECK(stable(from_roots<S>(R{0.8L, 0.8L, 0.8L})));
  CHECK(stable(from_roots<S>(join({pair(0.8L, 0.3L), pair(0.6L, 2.5L), R{-0.7L, 0.1L, 0.0L}}))));
  // Outside: one root beyond the circle among stable ones, in each position of the product.
  CHECK_FALSE(stable(from_roots<S>(R{1.2L, 0.3L, -0.4L})));
  CHECK_FALSE(stable(from_roots<S>(R{0.3L, -0.4L, -1.05L})));
  CHECK_FALSE(stable(from_roots<S>(join({pair(0.5L, 1.0L), pair(1.1L, 0.2L)}))));
  CHECK_FALSE(stable(from_roots<S>(R{2.0L, 3.0L})));
  CHECK_FALSE(stable(from_roots<S>(R{0.5L, 0.5L, 1.3L, 1.3L})));
  // On the circle (coefficients exact in S): not strictly inside.
  CHECK_FALSE(stable(std::vector<S>{S(1), S(-1)}));                 // z − 1
  CHECK_FALSE(stable(std::vector<S>{S(1), S(1)}));                  // z + 1
  CHECK_FALSE(stable(std::vector<S>{S(1), S(0), S(1)}));            // z² + 1: ±j
  CHECK_FALSE(stable(std::vector<S>{S(1), S(-1), S(0.5), S(-0.5)})); // (z − 1)(z² + 0.5)
  // Near the circle: a simple root 1 ∓ δ beside well-damped ones (δ well above the rounding
  // of S's coefficients, which moves a simple root by about ε·|p|/|p'|).
  const long double d = std::is_same_v<S, float> ? 1e-4L : 1e-9L;
  CHECK(stable(from_roots<S>(join({R{1.0L - d, 0.5L}, pair(0.6L, 1.5L)}))));
  CHECK_FALSE(stable(from_roots<S>(join({R{1.0L + d, 0.5L}, pair(0.6L, 1.5L)}))));
  CHECK(stable(from_roots<S>(join({pair(1.0L - d, 0.7L), R{std::complex<long double>(-0.3L)}}))));
  CHECK_FALSE(stable(from_roots<S>(join({pair(1.0L + d, 0.7L), R{std::complex<long double>(-0.3L)}}))));
}

TEMPLATE_TEST_CASE("schur_stable with a radius tests |z| < radius", "[core][spectral]", float, double) {
  using S = TestType;
  using R = std::vector<std::complex<long double>>;
  const auto a = from_roots<S>(join({R{0.5L, -0.2L}, pair(0.45L, 1.0L)}));  // ρ = 0.5
  CHECK(stable(a, S(0.51)));
  CHECK_FALSE(stable(a, S(0.49)));
  CHECK_FALSE(stable(std::vector<S>{S(1), S(-0.5)}, S(0.5)));  // exact: z − 0.5, on |z| = 0.5
  CHECK(stable(a, S(1e3)));
  // Roots 1.5 and 1.3 e^{±2.2j}: unstable, inside any radius above 1.5.
  const auto b = from_roots<S>(join({R{std::complex<long double>(1.5L)}, pair(1.3L, 2.2L)}));
  CHECK_FALSE(stable(b));
  CHECK(stable(b, S(1.51)));
  CHECK_FALSE(stable(b, S(1.49)));
  // A small radius: z³ − 10⁻⁹ has three roots of modulus 10⁻³.
  const std::vector<S> small{S(1), S(0), S(0), S(-1e-9)};
  CHECK(stable(small, S(1.01e-3)));
  CHECK_FALSE(stable(small, S(0.99e-3)));
  // A leading coefficient other than 1 scales nothing: −3 (z − 0.9)(z + 0.2).
  CHECK(stable(std::vector<S>{S(-3), S(2.1), S(0.54)}));
  CHECK_FALSE(stable(std::vector<S>{S(-3), S(2.1), S(0.54)}, S(0.89)));
}

TEMPLATE_TEST_CASE("schur_stable agrees with random products of chosen roots", "[core][spectral]", float, double) {
  using S = TestType;
  std::mt19937 gen(20020);
  std::uniform_real_distribution<long double> mag(0.0L, 1.4L), ang(0.0L, 3.14159265358979L);
  int checked = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int pairs = trial % 5, reals = 1 + trial % 3;  // orders 1 … 11
    std::vector<std::complex<long double>> roots;
    long double rho = 0;
    for (int i = 0; i < pairs; ++i) {
      const auto p = pair(mag(gen), ang(gen));
      roots.insert(roots.end(), p.begin(), p.end());
      rho = std::max(rho, std::abs(p[0]));
    }
    for (int i = 0; i < reals; ++i) {
      const long double r = (trial % 2 ? 1 : -1) * mag(gen);
      roots.push_back(r);
      rho = std::max(rho, std::abs(r));
    }
    if (std::abs(rho - 1) < 0.02L) continue;  // too near the circle for S's coefficients
    ++checked;
    INFO("trial " << trial << ", order " << roots.size() << ", largest root modulus " << double(rho));
    CHECK(stable(from_roots<S>(roots)) == (rho < 1));
  }
  CHECK(checked > 300);
}

TEST_CASE("schur_stable refuses what it cannot test", "[core][spectral]") {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  CHECK_FALSE(stable(std::vector<double>{}));
  CHECK(stable(std::vector<double>{2.0}));  // a constant has no roots
  CHECK_FALSE(stable(std::vector<double>{0.0, 1.0, 0.5}));  // a[0] = 0: not of degree 2
  CHECK_FALSE(stable(std::vector<double>{1.0, nan, 0.1}));
  CHECK_FALSE(stable(std::vector<double>{1.0, 0.1, inf}));
  CHECK_FALSE(stable(std::vector<double>{inf, 0.1, 0.1}));
  CHECK_FALSE(stable(std::vector<double>{1.0, 0.5}, 0.0));
  CHECK_FALSE(stable(std::vector<double>{1.0, 0.5}, -1.0));
  CHECK_FALSE(stable(std::vector<double>{1.0, 0.5}, nan));
  CHECK_FALSE(stable(std::vector<double>{1.0, 0.5}, inf));
  // The capacity: z⁶⁴ − 0.9 (roots of modulus 0.9^(1/64) ≈ 0.99835) is tested; z⁶⁵ − 0.9 is
  // refused although stable, z⁶⁴ − 1.1 is unstable.
  static_assert(schur_stable_max_degree == 64);
  std::vector<double> a(65, 0.0);
  a[0] = 1.0;
  a[64] = -0.9;
  CHECK(stable(a));
  a[64] = -1.1;
  CHECK_FALSE(stable(a));
  a.assign(66, 0.0);
  a[0] = 1.0;
  a[65] = -0.9;
  CHECK_FALSE(stable(a));
}

TEST_CASE("schur_stable and Polynomial::is_stable share one convention", "[core][spectral]") {
  // (1 − 0.9 q⁻¹)(1 − 0.2 q⁻¹) in q⁻¹ is z² − 1.1 z + 0.18 in z: the same coefficients.
  const std::vector<double> a{1.0, -1.1, 0.18};
  CHECK(stable(a));
  CHECK(stable(a, 0.91));
  CHECK_FALSE(stable(a, 0.89));
}
