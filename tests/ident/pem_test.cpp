#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "magctl/ident/arx.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/ident/quality.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

// The output-error system of oe_record(): y = B/F u + e, B = [0.5 0.3] q⁻¹, F = 1 − 1.5 q⁻¹ + 0.7 q⁻².
const double oe_truth[4] = {0.5, 0.3, -1.5, 0.7};  // θ = [b0 b1 f1 f2]

// V(θ) through predict.hpp's residuals (TransferFunction filters): an implementation
// independent of fit_pem's own filters and analytic gradient.
template <class Model>
std::vector<double> eps_of(const Model& m, const std::vector<double>& u, const std::vector<double>& y) {
  std::vector<double> e(y.size());
  REQUIRE(residuals(m, u, y, e).ok());
  return e;
}

PolyModel<double> model_from(const PemFit<double>& fit, const Eigen::VectorXd& theta) {
  PolyModel<double> m = fit.model;
  const auto& o = fit.orders;
  int k = 0;
  auto take = [&](int count) {
    std::vector<double> v(theta.data() + k, theta.data() + k + count);
    k += count;
    return v;
  };
  m.a = Polynomial<double>::monic(take(o.na)).value();
  m.b = Polynomial<double>::make(take(o.nb)).value();
  m.c = Polynomial<double>::monic(take(o.nc)).value();
  m.d = Polynomial<double>::monic(take(o.nd)).value();
  m.f = Polynomial<double>::monic(take(o.nf)).value();
  m.intercept = o.intercept ? theta[k] : 0.0;
  return m;
}

// Standard errors recomputed from scratch: J by central differences of the residual vector,
// then σ̂² (JᵀJ)⁻¹ with σ̂² = Σε²/(N − d − p).
Eigen::VectorXd recomputed_std_errors(const PemFit<double>& fit, const std::vector<double>& u,
                                      const std::vector<double>& y) {
  const Eigen::VectorXd theta = fit.theta;
  const auto p = theta.size();
  const auto d = static_cast<std::size_t>(fit.orders.diff);
  const auto n = static_cast<Eigen::Index>(y.size() - d);
  Eigen::MatrixXd jac(n, p);
  for (Eigen::Index k = 0; k < p; ++k) {
    const double h = 1e-6 * std::max(1.0, std::abs(theta[k]));
    Eigen::VectorXd tp = theta, tm = theta;
    tp[k] += h;
    tm[k] -= h;
    const auto ep = eps_of(model_from(fit, tp), u, y), em = eps_of(model_from(fit, tm), u, y);
    for (Eigen::Index t = 0; t < n; ++t) jac(t, k) = (ep[std::size_t(t) + d] - em[std::size_t(t) + d]) / (2.0 * h);
  }
  const auto e = eps_of(fit.model, u, y);
  double ss = 0.0;
  for (std::size_t t = d; t < e.size(); ++t) ss += e[t] * e[t];
  const double sigma2 = ss / double(n - p);
  const Eigen::MatrixXd cov = sigma2 * (jac.transpose() * jac).inverse();
  return cov.diagonal().cwiseSqrt();
}

double loss_of(const PolyModel<double>& m, const std::vector<double>& u, const std::vector<double>& y) {
  const auto e = eps_of(m, u, y);
  double ss = 0.0;
  for (std::size_t t = static_cast<std::size_t>(m.diff); t < e.size(); ++t) ss += e[t] * e[t];
  return ss / double(e.size() - static_cast<std::size_t>(m.diff));
}

// Every parameter within k standard errors of the truth.
void check_within(const PemFit<double>& fit, const std::vector<double>& truth, double k) {
  REQUIRE(fit.theta.size() == static_cast<Eigen::Index>(truth.size()));
  for (std::size_t i = 0; i < truth.size(); ++i) {
    INFO("parameter " << i << ": " << fit.theta[Eigen::Index(i)] << " +- " << fit.std_errors[Eigen::Index(i)]
                      << ", truth " << truth[i]);
    CHECK(std::abs(fit.theta[Eigen::Index(i)] - truth[i]) <= k * fit.std_errors[Eigen::Index(i)]);
  }
}

}  // namespace

TEST_CASE("on output-error data ARX(2,2,1) is biased, OE(2,2,1) recovers the truth", "[ident][pem]") {
  const auto data = oe_record(1);
  auto arx = fit_arx<double>(data.u, data.y, ArxOrders{2, 2, 1, false});
  REQUIRE(arx.ok());
  // ARX's equation error F·e is coloured: its F estimate is far outside its own error bars.
  INFO("ARX a1 = " << arx->theta[0] << " +- " << arx->std_errors[0]);
  CHECK(std::abs(arx->theta[0] - (-1.5)) > 5.0 * arx->std_errors[0]);
  CHECK(std::abs(arx->theta[1] - 0.7) > 5.0 * arx->std_errors[1]);

  auto oe = fit_pem<double>(data.u, data.y, PemOrders::oe(2, 2, 1));
  REQUIRE(oe.ok());
  CHECK(oe->model.kind == ModelKind::oe);
  check_within(oe.value(), {0.5, 0.3, -1.5, 0.7}, 4.0);
  CHECK(oe->remaining_step <= 1e-3);
  CHECK(oe->cost <= oe->initial_cost);
  CHECK(oe->samples == 4000);
  CHECK(oe->evaluations > 0);
  CHECK(oe->model.f.is_stable());
  // The noise variance is that of e (σ = 0.5) within its sampling spread (≈ 0.25·√(2/N)·4).
  CHECK(oe->noise_variance == Approx(0.25).margin(0.25 * 4.0 * std::sqrt(2.0 / 4000.0)));

  SECTION("the standard errors are σ̂²(JᵀJ)⁻¹ recomputed from finite differences of residuals()") {
    const auto se = recomputed_std_errors(oe.value(), data.u, data.y);
    for (int i = 0; i < 4; ++i) CHECK(oe->std_errors[i] == Approx(se[i]).epsilon(1e-3));
  }
  SECTION("θ̂ minimises V as residuals() computes it") {
    const double v0 = loss_of(oe->model, data.u, data.y);
    CHECK(v0 == Approx(oe->cost).epsilon(1e-12));
    for (int k = 0; k < 4; ++k)
      for (double s : {-0.3, 0.3}) {
        Eigen::VectorXd th = oe->theta;
        th[k] += s * oe->std_errors[k];
        // Quadratic model: V rises by (σ²/N)·s² for a step of s standard errors along a
        // parameter axis at most; at least it rises.
        CHECK(loss_of(model_from(oe.value(), th), data.u, data.y) > v0);
      }
  }
  SECTION("the other NLopt algorithms reach the same optimum") {
    for (PemAlgorithm alg : {PemAlgorithm::slsqp, PemAlgorithm::bobyqa}) {
      PemOptions opt;
      opt.algorithm = alg;
      auto other = fit_pem<double>(data.u, data.y, PemOrders::oe(2, 2, 1), opt);
      REQUIRE(other.ok());
      for (int i = 0; i < 4; ++i) CHECK(std::abs(other->theta[i] - oe->theta[i]) <= 0.01 * oe->std_errors[i]);
    }
  }
}

TEST_CASE("OE standard errors agree with the Monte-Carlo spread over 20 records", "[ident][pem]") {
  const int runs = 20;
  Eigen::MatrixXd est(runs, 4);
  Eigen::VectorXd mean_se = Eigen::VectorXd::Zero(4);
  for (int r = 0; r < runs; ++r) {
    const auto data = oe_record(100 + std::uint64_t(r));
    auto fit = fit_pem<double>(data.u, data.y, PemOrders::oe(2, 2, 1));
    REQUIRE(fit.ok());
    est.row(r) = fit->theta.transpose();
    mean_se += fit->std_errors / runs;
  }
  for (int i = 0; i < 4; ++i) {
    const double mean = est.col(i).mean();
    const double sd = std::sqrt((est.col(i).array() - mean).square().sum() / (runs - 1));
    INFO("parameter " << i << ": empirical sd " << sd << ", reported se " << mean_se[i]);
    // With 20 runs the sample sd has a relative spread of 1/√38 ≈ 16 %: ±60 % is > 3 of those.
    CHECK(sd / mean_se[i] > 0.6);
    CHECK(sd / mean_se[i] < 1.6);
    CHECK(std::abs(mean - oe_truth[i]) < 4.0 * mean_se[i] / std::sqrt(double(runs)));  // unbiased
  }
}

namespace {
// The thesis's SAS model read as discrete time (docs/thesis.md, corrections 1, 2, 9):
// y = 0.9 + B/F u(t − 3) + 1/(1 − 0.5 q⁻¹) e, B = [7.56088 −7.5816 0.2708], F = [1 −1.2872 0.29768],
// input eq. 3.7 at 4 kHz plus a white component of σ_u (see the test).
Record thesis_data(double sigma_u, std::uint64_t seed, std::size_t n = 4000) {
  const double fs = 4000.0, pi = std::numbers::pi;
  const auto uw = white(n, 1.0, seed);
  const auto e = white(n, 0.5, seed + 1);
  Record d;
  d.u.resize(n);
  d.y.resize(n);
  for (std::size_t t = 0; t < n; ++t)
    d.u[t] = 2.0 * std::sin(2 * pi * 40 * double(t) / fs) + std::sin(2 * pi * 60 * double(t) / fs + pi / 3) +
             sigma_u * uw[t];
  const double b[3] = {7.56088, -7.5816, 0.2708};
  std::vector<double> x(n, 0.0), nz(n, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    double s = 0.0;
    for (std::size_t j = 0; j < 3; ++j)
      if (t >= 3 + j) s += b[j] * d.u[t - 3 - j];
    if (t >= 1) s += 1.2872 * x[t - 1];
    if (t >= 2) s -= 0.29768 * x[t - 2];
    x[t] = s;
    nz[t] = e[t] + (t >= 1 ? 0.5 * nz[t - 1] : 0.0);
    d.y[t] = 0.9 + x[t] + nz[t];
  }
  return d;
}
}  // namespace

TEST_CASE("Box-Jenkins on the thesis's model recovers B, F, D and the intercept", "[ident][pem]") {
  // Why a white component: the two sines of eq. 3.7 are persistently exciting of order 4
  // only (two frequencies, two real parameters each), but B/F here has nb + nf = 5
  // parameters, so the sine pair leaves a one-parameter family of (B, F) that reproduce
  // both frequency responses exactly. 0.3 V of white noise (10 % of the sine amplitudes)
  // excites every frequency and makes the model identifiable; it is the smallest round
  // level that gives every parameter a standard error below 10 % of its size here.
  const auto data = thesis_data(0.3, 11);
  const PemOrders orders = PemOrders::bj(3, 0, 1, 2, 3, true);  // nb = 3, nc = 0, nd = 1, nf = 2, nk = 3
  auto fit = fit_pem<double>(data.u, data.y, orders);
  REQUIRE(fit.ok());
  CHECK(fit->model.kind == ModelKind::bj);
  CHECK(fit->model.nk == 3);
  // θ = [b0 b1 b2, d1, f1 f2, μ]
  check_within(fit.value(), {7.56088, -7.5816, 0.2708, -0.5, -1.2872, 0.29768, 0.9}, 4.0);
  CHECK(fit->std_errors[4] < 0.05);  // the tolerance is tight: f1 to better than 4 %
  CHECK(fit->std_errors[3] < 0.05);
  CHECK(fit->model.f.is_stable());
  CHECK(fit->model.d.is_stable());
  const auto se = recomputed_std_errors(fit.value(), data.u, data.y);
  for (int i = 0; i < 7; ++i) CHECK(fit->std_errors[i] == Approx(se[i]).epsilon(2e-3));

  // The residuals of the fitted model pass the residual test; those of the plant model
  // alone (the noise model dropped) fail whiteness: the AR(1) noise is real.
  auto rt = residual_test(fit->model, data.u, data.y, 25);
  REQUIRE(rt.ok());
  CHECK(rt->whiteness_passed);
  CHECK(rt->independence_passed);
  PolyModel<double> plant_only = fit->model;
  plant_only.d = Polynomial<double>{};
  auto rt2 = residual_test(plant_only, data.u, data.y, 25);
  REQUIRE(rt2.ok());
  CHECK_FALSE(rt2->whiteness_passed);

  SECTION("without the white component B/F is not determined") {
    const auto sines = thesis_data(0.0, 11);
    auto bad = fit_pem<double>(sines.u, sines.y, orders);
    // Either no convergence, or an F far from the truth (a near pole-zero cancellation).
    if (bad.ok()) {
      INFO("f1 = " << bad->theta[4] << " +- " << bad->std_errors[4]);
      CHECK(std::abs(bad->theta[4] - (-1.2872)) > 10.0 * fit->std_errors[4]);
    }
  }
}

TEST_CASE("ARMAX recovers A, B and C", "[ident][pem]") {
  // y = 1.5 y(t−1) − 0.7 y(t−2) + u(t−1) + 0.5 u(t−2) + e − 0.6 e(t−1) + 0.2 e(t−2)
  const std::size_t n = 4000;
  const auto u = white(n, 1.0, 21), e = white(n, 0.5, 22);
  std::vector<double> y(n, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    double s = e[t];
    if (t >= 1) s += 1.5 * y[t - 1] + u[t - 1] - 0.6 * e[t - 1];
    if (t >= 2) s += -0.7 * y[t - 2] + 0.5 * u[t - 2] + 0.2 * e[t - 2];
    y[t] = s;
  }
  auto fit = fit_pem<double>(u, y, PemOrders::armax(2, 2, 2, 1));
  REQUIRE(fit.ok());
  CHECK(fit->model.kind == ModelKind::armax);
  check_within(fit.value(), {-1.5, 0.7, 1.0, 0.5, -0.6, 0.2}, 4.0);
  CHECK(fit->model.c.is_stable());
  CHECK(fit->std_errors[4] < 0.05);
  // ARX on the same data is biased in A (its equation error is C·e, coloured).
  auto arx = fit_arx<double>(u, y, ArxOrders{2, 2, 1, false});
  REQUIRE(arx.ok());
  CHECK(std::abs(arx->theta[0] - (-1.5)) > 5.0 * arx->std_errors[0]);
}

TEST_CASE("ARIMAX (d = 1) on a random-walk noise", "[ident][pem]") {
  // ∇y = B/F ∇u(t−2) + 1/(1 − 0.5q⁻¹) e: y = B/F u(t−2) + a random walk of AR(1) increments.
  const std::size_t n = 4000;
  const auto u = white(n, 1.0, 31), e = white(n, 0.3, 32);
  std::vector<double> x(n, 0.0), nz(n, 0.0), y(n);
  for (std::size_t t = 0; t < n; ++t) {
    double s = 0.0;
    if (t >= 2) s += 1.0 * u[t - 2];
    if (t >= 3) s += 0.5 * u[t - 3];
    if (t >= 1) s += 0.7 * x[t - 1];
    x[t] = s;
    double ns = e[t];
    if (t >= 1) ns += 1.5 * nz[t - 1];
    if (t >= 2) ns -= 0.5 * nz[t - 2];
    nz[t] = ns;  // (1 − 0.5q⁻¹)(1 − q⁻¹) n = e
    y[t] = x[t] + nz[t];
  }
  PemOrders orders = PemOrders::bj(2, 0, 1, 1, 2);
  orders.diff = 1;
  auto fit = fit_pem<double>(u, y, orders);
  REQUIRE(fit.ok());
  CHECK(fit->model.diff == 1);
  CHECK(fit->samples == 3999);
  check_within(fit.value(), {1.0, 0.5, -0.5, -0.7}, 4.0);  // [b0 b1, d1, f1]
  const auto se = recomputed_std_errors(fit.value(), u, y);
  for (int i = 0; i < 4; ++i) CHECK(fit->std_errors[i] == Approx(se[i]).epsilon(2e-3));
  // The drift-free random walk leaves V at the innovation variance 0.09.
  CHECK(fit->cost == Approx(0.09).margin(0.09 * 4.0 * std::sqrt(2.0 / 4000.0)));
}

TEST_CASE("stability enforcement: unstable trial points are rejected, the fit converges stable", "[ident][pem]") {
  // Lightly damped plant, poles at 0.995·e^{±0.05j}, fitted with an over-parametrised noise
  // model (nc = nd = 1 on white noise): the line search tries unstable F, C or D on the way.
  const std::size_t n = 2000;
  const double r = 0.995, f1 = -2.0 * r * std::cos(0.05), f2 = r * r;
  const auto u = white(n, 1.0, 1), e = white(n, 2.0, 101);
  std::vector<double> x(n, 0.0), y(n);
  for (std::size_t t = 0; t < n; ++t) {
    double s = 0.0;
    if (t >= 1) s += 0.05 * u[t - 1] - f1 * x[t - 1];
    if (t >= 2) s += 0.03 * u[t - 2] - f2 * x[t - 2];
    x[t] = s;
    y[t] = s + e[t];
  }
  auto fit = fit_pem<double>(u, y, PemOrders::bj(2, 1, 1, 2, 1));
  REQUIRE(fit.ok());
  CHECK(fit->rejected > 0);  // the rejection path was exercised
  CHECK(fit->model.f.is_stable());
  CHECK(fit->model.c.is_stable());
  CHECK(fit->model.d.is_stable());
  for (int i : {0, 1, 4, 5}) {  // b0 b1 f1 f2 (c1 ≈ d1 cancel: not individually determined)
    const double truth[] = {0.05, 0.03, 0.0, 0.0, f1, f2};
    INFO("parameter " << i);
    CHECK(std::abs(fit->theta[i] - truth[i]) <= 4.0 * fit->std_errors[i]);
  }
}

TEST_CASE("fit_pem<float> works on float data (double inside)", "[ident][pem]") {
  const auto data = oe_record(41);
  const std::vector<float> u(data.u.begin(), data.u.end()), y(data.y.begin(), data.y.end());
  auto fit = fit_pem<float>(u, y, PemOrders::oe(2, 2, 1));
  REQUIRE(fit.ok());
  for (int i = 0; i < 4; ++i) CHECK(std::abs(double(fit->theta[i]) - oe_truth[i]) <= 4.0 * double(fit->std_errors[i]));
  CHECK(fit->model.f.is_stable());
}

TEST_CASE("Schur-Cohn stability test and root reflection against eigenvalue roots", "[ident][pem]") {
  Gaussian g(51);
  int stable_count = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 1 + trial % 6;
    std::vector<double> p(std::size_t(n) + 1, 1.0);
    for (int i = 1; i <= n; ++i) p[std::size_t(i)] = 0.8 * g();
    const auto poly = Polynomial<double>::make(p).value();
    const double rho = poly.spectral_radius();
    if (std::abs(rho - 1.0) < 1e-6 || std::abs(rho - 0.9) < 1e-6) continue;  // too close to call
    CHECK(schur_stable<double>(p, 1.0) == (rho < 1.0));
    CHECK(schur_stable<double>(p, 0.9) == (rho < 0.9));
    stable_count += rho < 1.0;
    // Reflection: stable afterwards, and |P(e^{jω})| keeps its shape (reflecting r scales
    // the magnitude response by the constant |r|).
    auto qp = poly;
    ident::detail::pem_stabilize(qp, 0.999);
    CHECK(qp.spectral_radius() < 0.999 + 1e-9);
    const double ratio0 = std::abs(poly.eval_backward(std::complex<double>(1.0, 0.0))) /
                          std::abs(qp.eval_backward(std::complex<double>(1.0, 0.0)));
    bool near_circle = false;
    for (Index i = 0; i < poly.roots().size(); ++i) near_circle |= std::abs(std::abs(poly.roots()[i]) - 1.0) < 0.01;
    if (near_circle) continue;  // roots clipped to radius 0.999 change the shape slightly
    for (double w : {0.3, 1.1, 2.5}) {
      const auto z = std::polar(1.0, -w);
      CHECK(std::abs(poly.eval_backward(z)) / std::abs(qp.eval_backward(z)) == Approx(ratio0).epsilon(1e-6));
    }
  }
  CHECK(stable_count > 20);
  CHECK(stable_count < 380);
}

TEST_CASE("fit_pem refuses bad input with the right error", "[ident][pem]") {
  const auto data = oe_record(61, 600);
  const auto oe = PemOrders::oe(2, 2, 1);
  SECTION("length mismatch") {
    std::vector<double> y(data.y.begin(), data.y.end() - 1);
    CHECK(fit_pem<double>(data.u, y, oe).error().code == ErrorCode::size_mismatch);
  }
  SECTION("too few samples for the orders") {
    auto r = fit_pem<double>(std::span<const double>(data.u).first(25), std::span<const double>(data.y).first(25), oe);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::insufficient_data);
  }
  SECTION("a non-finite sample, named by its index") {
    auto y = data.y;
    y[123] = std::numeric_limits<double>::quiet_NaN();
    auto r = fit_pem<double>(data.u, y, oe);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK(mentions(r.error(), "y[123]"));
  }
  SECTION("a constant input, and an input constant after differencing") {
    const std::vector<double> c(600, 2.0);
    auto r = fit_pem<double>(c, data.y, oe);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
    std::vector<double> ramp(600);
    for (std::size_t t = 0; t < ramp.size(); ++t) ramp[t] = double(t);  // ∇u ≡ 1 exactly
    PemOrders d1 = oe;
    d1.diff = 1;
    auto r2 = fit_pem<double>(ramp, data.y, d1);
    REQUIRE_FALSE(r2.ok());
    CHECK(r2.error().code == ErrorCode::rank_deficient);
    CHECK(mentions(r2.error(), "differencing"));
  }
  SECTION("rank deficiency: orders too high for noise-free data") {
    // y = B/F u exactly (second order): OE(3, 3) has a free pole-zero pair, so the data
    // cannot determine it (the ARX start or the Jacobian is singular).
    const auto exact = oe_record(61, 600, 0.0);
    auto r = fit_pem<double>(exact.u, exact.y, PemOrders::oe(3, 3, 1));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
  }
  SECTION("no convergence within the budget") {
    PemOptions opt;
    opt.max_evaluations = 1;
    const auto thesis = thesis_data(0.3, 11, 2000);
    auto r = fit_pem<double>(thesis.u, thesis.y, PemOrders::bj(3, 0, 1, 2, 3, true), opt);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::not_converged);
  }
  SECTION("invalid orders and options") {
    CHECK(fit_pem<double>(data.u, data.y, PemOrders{1, 2, 0, 0, 1, 1, 0, false}).error().code ==
          ErrorCode::invalid_argument);  // A together with F
    CHECK(fit_pem<double>(data.u, data.y, PemOrders::oe(0, 2, 1)).error().code == ErrorCode::invalid_argument);
    CHECK(fit_pem<double>(data.u, data.y, PemOrders::oe(2, -1, 1)).error().code == ErrorCode::invalid_argument);
    CHECK(fit_pem<double>(data.u, data.y, PemOrders::oe(2, 2, -1)).error().code == ErrorCode::invalid_argument);
    PemOptions opt;
    opt.step_tolerance = 0.0;
    CHECK(fit_pem<double>(data.u, data.y, oe, opt).error().code == ErrorCode::invalid_argument);
    opt = PemOptions{};
    opt.stability_margin = 0.7;
    CHECK(fit_pem<double>(data.u, data.y, oe, opt).error().code == ErrorCode::invalid_argument);
  }
}
