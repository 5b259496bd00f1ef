// Pure ARIMA (fit_arima, SAS PROC ARIMA without input) and ARMAX/OE with differencing, on
// simulated records with a known answer. Each estimate is compared with the true value in
// units of its standard error, and the standard errors themselves with the asymptotic
// theory of Box & Jenkins (Time Series Analysis, §7.3), an independent formula: for
// (1 − φ1 B − φ2 B²) w = e, var φ̂_i = (1 − φ2²)/N; for (1 − φB) w = (1 + θB) e,
// var φ̂ = (1 − φ²)(1 + φθ)²/(N (φ + θ)²), var θ̂ = (1 − θ²)(1 + φθ)²/(N (φ + θ)²);
// the mean of a stationary AR process has var μ̂ = σ²/(N D(1)²).

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "magctl/ident/pem.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

constexpr std::size_t n = 2000;

void check_truth(const PemFit<double>& fit, const std::vector<double>& truth, double k = 4.0) {
  REQUIRE(fit.theta.size() == long(truth.size()));
  for (std::size_t i = 0; i < truth.size(); ++i) {
    INFO("theta[" << i << "] = " << fit.theta[long(i)] << " +- " << fit.std_errors[long(i)] << ", truth " << truth[i]);
    CHECK(std::abs(fit.theta[long(i)] - truth[i]) <= k * fit.std_errors[long(i)]);
  }
}

}  // namespace

TEST_CASE("fit_arima: AR(2) with a mean, standard errors as the asymptotic theory says", "[ident][arima]") {
  // (1 − 1.2 q⁻¹ + 0.5 q⁻²)(y − 3) = e, σ = 1: D = [1, −1.2, 0.5], μ = 3.
  const auto e = white(n + 200, 1.0, 61);
  std::vector<double> x(n + 200, 0.0);
  for (std::size_t t = 2; t < x.size(); ++t) x[t] = 1.2 * x[t - 1] - 0.5 * x[t - 2] + e[t];
  std::vector<double> y(x.begin() + 200, x.end());  // 200 samples of burn-in: stationary start
  for (auto& v : y) v += 3.0;

  const auto fit = fit_arima<double>(y, ArimaOrders{2, 0, 0, true});
  REQUIRE(fit.ok());
  CHECK(fit->orders.nd == 2);
  CHECK(fit->orders.nb == 0);
  CHECK(fit->model.kind == ModelKind::bj);
  check_truth(fit.value(), {-1.2, 0.5, 3.0});  // θ = [d1 d2 μ]
  const double se_phi = std::sqrt((1.0 - 0.25) / double(n));
  const double se_mu = 1.0 / (std::abs(1.0 - 1.2 + 0.5) * std::sqrt(double(n)));
  CHECK(fit->std_errors[0] == Approx(se_phi).epsilon(0.1));
  CHECK(fit->std_errors[1] == Approx(se_phi).epsilon(0.1));
  CHECK(fit->std_errors[2] == Approx(se_mu).epsilon(0.1));
  CHECK(fit->noise_variance == Approx(1.0).margin(4.0 * std::sqrt(2.0 / double(n))));
}

TEST_CASE("fit_arima: ARIMA(1, 1, 1) recovers the AR and MA coefficients of the differences", "[ident][arima]") {
  // ∇y = w, (1 − 0.6 q⁻¹) w = (1 + 0.4 q⁻¹) e: D = [1, −0.6], C = [1, 0.4].
  const auto e = white(n + 1, 0.5, 62);
  std::vector<double> w(n + 1, 0.0), y(n + 1, 0.0);
  for (std::size_t t = 1; t <= n; ++t) {
    w[t] = 0.6 * w[t - 1] + e[t] + 0.4 * e[t - 1];
    y[t] = y[t - 1] + w[t];
  }
  const auto fit = fit_arima<double>(y, ArimaOrders{1, 1, 1, false});
  REQUIRE(fit.ok());
  CHECK(fit->samples == long(n));
  CHECK(fit->model.diff == 1);
  check_truth(fit.value(), {0.4, -0.6});  // θ = [c1 d1]
  const double phi = 0.6, th = 0.4, common = (1 + phi * th) * (1 + phi * th) / (double(n) * (phi + th) * (phi + th));
  CHECK(fit->std_errors[1] == Approx(std::sqrt((1 - phi * phi) * common)).epsilon(0.15));
  CHECK(fit->std_errors[0] == Approx(std::sqrt((1 - th * th) * common)).epsilon(0.15));
  CHECK(fit->noise_variance == Approx(0.25).margin(4.0 * 0.25 * std::sqrt(2.0 / double(n))));
}

TEST_CASE("fit_arima refuses what it cannot estimate", "[ident][arima][bad-input]") {
  std::vector<double> y = white(300, 1.0, 63);
  const auto none = fit_arima<double>(y, ArimaOrders{0, 1, 0, false});
  REQUIRE_FALSE(none.ok());
  CHECK(none.error().code == ErrorCode::invalid_argument);
  const auto few = fit_arima<double>(std::span<const double>(y.data(), 12), ArimaOrders{2, 0, 1, true});
  REQUIRE_FALSE(few.ok());
  CHECK(few.error().code == ErrorCode::insufficient_data);
  y[17] = std::numeric_limits<double>::quiet_NaN();
  const auto nan = fit_arima<double>(y, ArimaOrders{1, 0, 0, false});
  REQUIRE_FALSE(nan.ok());
  CHECK(nan.error().code == ErrorCode::non_finite);
  CHECK(mentions(nan.error(), "y[17]"));
  // fit_pem keeps requiring an input polynomial.
  const auto u = white(300, 1.0, 64);
  const auto nb0 = fit_pem<double>(u, white(300, 1.0, 65), PemOrders{0, 0, 0, 1, 0, 0, 0, false});
  REQUIRE_FALSE(nb0.ok());
  CHECK(mentions(nb0.error(), "fit_arima"));
}

TEST_CASE("ARMAX with d = 1: A ∇y = B ∇u(t−1) + C e", "[ident][arima][pem]") {
  // (1 − 0.5 q⁻¹) w = (1.0 + 0.4 q⁻¹) v(t−1) + (1 + 0.3 q⁻¹) e, w = ∇y, v = ∇u.
  const auto u = white(n, 1.0, 66), e = white(n, 0.3, 67);
  std::vector<double> w(n, 0.0), y(n, 0.0), v(n, 0.0);
  for (std::size_t t = 1; t < n; ++t) v[t] = u[t] - u[t - 1];
  for (std::size_t t = 1; t < n; ++t) {
    // Everything is zero before t = 1, where the differenced domain starts (v(0) = 0, e(0) unused).
    double s = e[t] + 0.5 * w[t - 1] + v[t - 1] + (t >= 2 ? 0.3 * e[t - 1] : 0.0);
    if (t >= 2) s += 0.4 * v[t - 2];
    w[t] = s;
    y[t] = y[t - 1] + w[t];
  }
  PemOrders o = PemOrders::armax(1, 2, 1, 1);
  o.diff = 1;
  const auto fit = fit_pem<double>(u, y, o);
  REQUIRE(fit.ok());
  check_truth(fit.value(), {-0.5, 1.0, 0.4, 0.3});  // θ = [a1 b0 b1 c1]
}

TEST_CASE("Output error with d = 1: y = B/F u(t−1) + a random walk", "[ident][arima][pem]") {
  // ∇y = (0.5 + 0.3 q⁻¹)/(1 − 0.8 q⁻¹) ∇u(t−1) + e: the level of y wanders, the dynamics do not.
  const auto u = white(n, 1.0, 68), e = white(n, 0.2, 69);
  std::vector<double> x(n, 0.0), walk(n, 0.0), y(n, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    double s = 0.0;
    if (t >= 1) s += 0.5 * u[t - 1] + 0.8 * x[t - 1];
    if (t >= 2) s += 0.3 * u[t - 2];
    x[t] = s;
    walk[t] = (t >= 1 ? walk[t - 1] : 0.0) + e[t];
    y[t] = x[t] + walk[t];
  }
  PemOrders o = PemOrders::oe(2, 1, 1);
  o.diff = 1;
  const auto fit = fit_pem<double>(u, y, o);
  REQUIRE(fit.ok());
  check_truth(fit.value(), {0.5, 0.3, -0.8});  // θ = [b0 b1 f1]
}
