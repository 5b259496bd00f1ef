// sim/noise.hpp: GaussianNoise is a pure function of (seed, stream, k) with N(0, σ²) samples.
//
// Statistical bounds are 5 standard deviations of each estimator for N independent N(0, σ²)
// samples (false-failure probability ≈ 6·10⁻⁷ per check, and the generator is deterministic, so
// a pass is a pass forever):
//   mean        x̄          sd σ/√N
//   variance    s²          sd σ²√(2/(N−1))          (χ² with N−1 degrees of freedom)
//   lag-1 corr  ρ̂₁          sd ≈ 1/√N                (Bartlett, for white noise)
//   cross corr  of two independent streams, sd ≈ 1/√N
//   P(|z| < 1)  p = erf(1/√2) = 0.682689…, sd √(p(1−p)/N)   (binomial)
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <type_traits>
#include <vector>

#include "magctl/sim/noise.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::sim::GaussianNoise;
using magctl::test::made;
using magctl::test::mentions;

namespace {

constexpr std::uint64_t big_n = 200000;

template <class S>
std::vector<double> draw(const GaussianNoise<S>& g, std::uint64_t n) {
  std::vector<double> x(n);
  for (std::uint64_t k = 0; k < n; ++k) x[k] = static_cast<double>(g.at(k));
  return x;
}

double mean(const std::vector<double>& x) { return std::accumulate(x.begin(), x.end(), 0.0) / double(x.size()); }

double variance(const std::vector<double>& x) {
  const double m = mean(x);
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return s / double(x.size() - 1);
}

double correlation(const std::vector<double>& a, const std::vector<double>& b, std::size_t lag) {
  const double ma = mean(a), mb = mean(b);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i + lag < a.size(); ++i) sab += (a[i + lag] - ma) * (b[i] - mb);
  for (double v : a) saa += (v - ma) * (v - ma);
  for (double v : b) sbb += (v - mb) * (v - mb);
  return sab / std::sqrt(saa * sbb);
}

}  // namespace

TEMPLATE_TEST_CASE("GaussianNoise: mean, variance, whiteness and shape within 5 sd of the estimators", "[sim][noise]",
                   float, double) {
  using S = TestType;
  const double sigma = 0.25;
  const auto g = made(GaussianNoise<S>::make({S(sigma), 7, 0}));
  const auto x = draw(g, big_n);
  const double n = double(big_n);

  CHECK(std::abs(mean(x)) < 5 * sigma / std::sqrt(n));
  CHECK(std::abs(variance(x) - sigma * sigma) < 5 * sigma * sigma * std::sqrt(2 / (n - 1)));
  CHECK(std::abs(correlation(x, x, 1)) < 5 / std::sqrt(n));
  CHECK(std::abs(correlation(x, x, 2)) < 5 / std::sqrt(n));

  const double p1 = std::erf(1 / std::sqrt(2.0));
  const double inside = double(std::count_if(x.begin(), x.end(), [&](double v) { return std::abs(v) < sigma; })) / n;
  CHECK(std::abs(inside - p1) < 5 * std::sqrt(p1 * (1 - p1) / n));
  const double p3 = std::erfc(3 / std::sqrt(2.0));  // P(|z| > 3) = 0.0026998
  const double tail = double(std::count_if(x.begin(), x.end(), [&](double v) { return std::abs(v) > 3 * sigma; })) / n;
  CHECK(std::abs(tail - p3) < 5 * std::sqrt(p3 * (1 - p3) / n));
  // Box–Muller on 53-bit uniforms: |z| ≤ √(−2 ln 2⁻⁵³) = 8.57.
  CHECK(*std::max_element(x.begin(), x.end(), [](double a, double b) { return std::abs(a) < std::abs(b); }) <=
        8.58 * sigma);
}

TEMPLATE_TEST_CASE("GaussianNoise: at(k) is the same in any evaluation order, and step() walks it", "[sim][noise]",
                   float, double) {
  using S = TestType;
  auto g = made(GaussianNoise<S>::make({S(1), 42, 3}));
  constexpr std::uint64_t n = 1000;
  std::vector<S> forward(n), backward(n), stepped(n), strided(n);
  for (std::uint64_t k = 0; k < n; ++k) forward[k] = g.at(k);
  for (std::uint64_t k = n; k-- > 0;) backward[k] = g.at(k);
  for (std::uint64_t j = 0; j < n; ++j) {  // a permutation: k = 389 j mod 1000 (389 coprime to 1000)
    const std::uint64_t k = (389 * j) % n;
    strided[k] = g.at(k);
  }
  for (std::uint64_t k = 0; k < n; ++k) stepped[k] = g.step();
  CHECK(forward == backward);
  CHECK(forward == strided);
  CHECK(forward == stepped);
  // Another object with the same parameters, and reset(), reproduce the sequence.
  const auto h = made(GaussianNoise<S>::make({S(1), 42, 3}));
  CHECK(h.at(123) == forward[123]);
  g.reset();
  CHECK(g.index() == 0);
  CHECK(g.step() == forward[0]);
  // Far counters are as cheap and as defined as near ones.
  CHECK(std::isfinite(g.at(std::numeric_limits<std::uint64_t>::max())));
}

TEMPLATE_TEST_CASE("GaussianNoise: streams and seeds are uncorrelated", "[sim][noise]", float, double) {
  using S = TestType;
  const double n = double(big_n);
  const auto a = draw(made(GaussianNoise<S>::make({S(1), 1, 0})), big_n);
  const auto b = draw(made(GaussianNoise<S>::make({S(1), 1, 1})), big_n);  // same seed, next stream
  const auto c = draw(made(GaussianNoise<S>::make({S(1), 2, 0})), big_n);  // next seed
  for (const auto* other : {&b, &c}) {
    CHECK(std::abs(correlation(a, *other, 0)) < 5 / std::sqrt(n));
    CHECK(std::abs(correlation(a, *other, 1)) < 5 / std::sqrt(n));
    CHECK(std::abs(correlation(*other, a, 1)) < 5 / std::sqrt(n));
  }
  CHECK(std::abs(correlation(b, c, 0)) < 5 / std::sqrt(n));
  // Not a shifted copy either: no sample of b's first 1000 equals one of a's first 1000 (in
  // double: two independent doubles coincide with probability ~2⁻⁵⁰; float rounding would make
  // chance ties likely among 10⁶ pairs).
  if constexpr (std::is_same_v<S, double>) {
    int equal = 0;
    for (std::size_t i = 0; i < 1000; ++i)
      for (std::size_t j = 0; j < 1000; ++j) equal += a[i] == b[j];
    CHECK(equal == 0);
  }
}

TEMPLATE_TEST_CASE("GaussianNoise: σ scales the samples; σ = 0 gives zeros", "[sim][noise]", float, double) {
  using S = TestType;
  const auto unit = made(GaussianNoise<S>::make({S(1), 5, 0}));
  const auto three = made(GaussianNoise<S>::make({S(3), 5, 0}));
  const auto zero = made(GaussianNoise<S>::make({S(0), 5, 0}));
  for (std::uint64_t k = 0; k < 100; ++k) {
    CHECK(double(three.at(k)) == Approx(3 * double(unit.at(k))).epsilon(1e-6));
    CHECK(zero.at(k) == S(0));
  }
}

TEMPLATE_TEST_CASE("GaussianNoise: a negative or non-finite std_dev is refused, naming it", "[sim][noise]", float,
                   double) {
  using S = TestType;
  for (S bad : {S(-1), std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity()}) {
    const auto r = GaussianNoise<S>::make({bad, 1, 0});
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "std_dev"));
  }
}
