// The quantisation floor of decimal-printed records (ident/detail/quantisation.hpp) and the
// convergence rule of fit_pem that uses it. Oracles: Δ²/12 of a step written out by hand,
// and the cost of the *true* model on the rounded record, computed by predict.hpp's
// residuals — the floor is a prediction of that number, made from the digits alone.

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "magctl/ident/detail/quantisation.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/predict.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

/// x as a CSV writer with printf("%.*g") and a reader with strtod would leave it.
double printed(double x, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return std::strtod(buf, nullptr);
}

std::vector<double> printed(const std::vector<double>& x, int digits) {
  std::vector<double> out(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) out[i] = printed(x[i], digits);
  return out;
}

}  // namespace

TEST_CASE("The decimal resolution of a record: significant digits and fixed decimals", "[ident][quantisation]") {
  using ident::detail::decimal_quantisation_variance;
  SECTION("two decimals: Δ = 0.01 everywhere") {
    const std::vector<double> x = {0.05, 12.34, -3.5, 99.99, 0.0, 7.0};
    CHECK(decimal_quantisation_variance(x) == Approx(1e-4 / 12.0).epsilon(1e-9));
  }
  SECTION("three significant digits: Δ = 10^(e − 2) per sample") {
    const std::vector<double> x = {1.23, 45.6, 0.789};  // Δ = 0.01, 0.1, 0.001
    CHECK(decimal_quantisation_variance(x) == Approx((1e-4 + 1e-2 + 1e-6) / 36.0).epsilon(1e-9));
  }
  SECTION("integers (ADC counts): Δ = 1") {
    const std::vector<double> x = {1023, 12, -7, 512};
    CHECK(decimal_quantisation_variance(x) == Approx(1.0 / 12.0).epsilon(1e-9));
  }
  SECTION("a record not printed in decimal has no floor") {
    CHECK(decimal_quantisation_variance(white(200, 1.0, 3)) == 0.0);
  }
}

TEST_CASE("fit_pem: on a 6-digit print of noise-free OE data the cost is the predicted floor, and counts as converged",
          "[ident][quantisation][pem]") {
  for (const std::uint64_t seed : {1u, 2u}) {
    INFO("seed " << seed);
    auto r = oe_record(seed, 1000, 0.0);
    const auto u = printed(r.u, 6), y = printed(r.y, 6);

    // The true model's cost on the rounded record, by predict.hpp (not by fit_pem).
    PolyModel<double> truth;
    truth.kind = ModelKind::oe;
    truth.b = Polynomial<double>::make(std::vector<double>{0.5, 0.3}).value();
    truth.f = Polynomial<double>::monic(std::vector<double>{-1.5, 0.7}).value();
    truth.nk = 1;
    std::vector<double> e(y.size());
    REQUIRE(residuals(truth, u, y, e).ok());
    double v_true = 0.0;
    for (const double x : e) v_true += x * x;
    v_true /= double(e.size());

    // The floor predicted from the digits alone: Δ²/12 through ‖A‖² and ‖B/F‖².
    const double floor = ident::detail::prediction_error_floor<double>(truth, 0, ident::detail::decimal_quantisation_variance(y),
                                                                ident::detail::decimal_quantisation_variance(u), 1000);
    // V over N samples of a white floor: relative spread √(2/N) ≈ 4.5 %, plus the
    // non-uniformity of rounding: 15 % is the tolerance.
    CHECK(v_true == Approx(floor).epsilon(0.15));

    // A step tolerance the rounding cannot meet: without the floor rule the fit is refused,
    // with it the same estimate is accepted and flagged.
    PemOptions strict;
    strict.step_tolerance = strict.stall_step_tolerance = 1e-12;
    strict.quantisation_multiple = 0.0;
    const auto refused = fit_pem<double>(u, y, PemOrders::oe(2, 2, 1), strict);
    REQUIRE_FALSE(refused.ok());
    CHECK(refused.error().code == ErrorCode::not_converged);
    CHECK(mentions(refused.error(), "quantisation floor"));
    strict.quantisation_multiple = 2.0;
    const auto fit = fit_pem<double>(u, y, PemOrders::oe(2, 2, 1), strict);
    REQUIRE(fit.ok());
    CHECK(fit->at_quantisation_floor);
    CHECK(fit->cost <= 2.0 * fit->quantisation_floor);
    const double theta_true[4] = {0.5, 0.3, -1.5, 0.7};
    // σ̂ ≈ 4.5·10⁻⁶: the parameters are known to about 10⁻⁶; 10⁻⁴ leaves room for nothing else.
    for (int j = 0; j < 4; ++j) CHECK(std::abs(fit->theta[j] - theta_true[j]) < 1e-4);
  }
}

TEST_CASE("The floor rule does not accept a poor fit: noisy data stay on the step test", "[ident][quantisation][pem]") {
  auto r = oe_record(4, 1000, 0.5);
  const auto u = printed(r.u, 6), y = printed(r.y, 6);
  const auto fit = fit_pem<double>(u, y, PemOrders::oe(2, 2, 1));
  REQUIRE(fit.ok());
  CHECK_FALSE(fit->at_quantisation_floor);
  CHECK(fit->quantisation_floor < 1e-9);  // ≈ 10⁻¹¹ against V ≈ 0.25
  CHECK(fit->remaining_step <= 1e-3);
}
