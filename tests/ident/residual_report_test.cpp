// The residual test's verdict names the rule that failed and the lags responsible
// (ident/residual_test.hpp, "Reporting"). Residuals are built so that the failing rule is
// known by construction.

#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "magctl/ident/residual_test.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {
bool has(const std::string& text, const char* what) { return text.find(what) != std::string::npos; }
}  // namespace

TEST_CASE("One strong correlation fails the simultaneous band and is named with its lag and value",
          "[ident][residual]") {
  // ε(t) = w(t) + 0.3 w(t − 3): r_ee(3) ≈ 0.3/1.09 = 0.275, far outside 3.54/√N = 0.079 at
  // N = 2000; the other lags stay near 0, so the count rule (2 of 25 allowed) need not fail.
  const std::size_t n = 2000;
  const auto w = white(n, 1.0, 131), u = white(n, 1.0, 132);
  std::vector<double> e(n);
  for (std::size_t t = 0; t < n; ++t) e[t] = w[t] + (t >= 3 ? 0.3 * w[t - 3] : 0.0);
  const auto r = residual_test<double>(e, u, 25);
  REQUIRE(r.ok());
  CHECK_FALSE(r->whiteness_passed);
  CHECK(r->whiteness_band_failed);
  REQUIRE(r->whiteness_band_lags.size() == 1);
  CHECK(r->whiteness_band_lags[0] == 3);
  CHECK(std::abs(r->autocorrelation[3] - 0.3 / 1.09) < 4.0 / std::sqrt(double(n)));
  const std::string s = r->whiteness_summary();
  INFO(s);
  CHECK(has(s, "whiteness: FAIL (simultaneous band: r_ee(3) = 0.2"));
  CHECK(has(s, "of 25 lags outside the per-lag"));
  // The independence test of the same record passes, and says so with its numbers.
  CHECK(r->independence_passed);
  CHECK(has(r->independence_summary(), "independence: PASS"));
}

TEST_CASE("Many correlations fail the count rule, each lag listed", "[ident][residual]") {
  // ε = w + 0.06 (w(t−1) + … + w(t−6)): r_ee(τ) ≈ 0.06–0.07 at τ = 1 … 6, about 5 of its
  // standard errors 1/√N = 0.013 above 0 at N = 6000, so all six lie outside the per-lag
  // 2.576/√N = 0.033: 6 > 2 allowed. (The simultaneous band may fail too; the count must.)
  const std::size_t n = 6000;
  const auto w = white(n, 1.0, 133), u = white(n, 1.0, 134);
  std::vector<double> e(n);
  for (std::size_t t = 0; t < n; ++t) {
    e[t] = w[t];
    for (std::size_t k = 1; k <= 6; ++k)
      if (t >= k) e[t] += 0.06 * w[t - k];
  }
  const auto r = residual_test<double>(e, u, 25);
  REQUIRE(r.ok());
  CHECK_FALSE(r->whiteness_passed);
  CHECK(r->whiteness_count_failed);
  CHECK(r->whiteness_outside >= 6);
  CHECK(int(r->whiteness_outside_lags.size()) == r->whiteness_outside);
  for (const int tau : r->whiteness_outside_lags) CHECK(std::abs(r->autocorrelation[std::size_t(tau)]) > r->whiteness_bound);
  const std::string s = r->whiteness_summary();
  INFO(s);
  CHECK(has(s, "whiteness: FAIL ("));
  CHECK(has(s, "too many lags: "));
  CHECK(has(s, "(2 allowed): r_ee("));
}
