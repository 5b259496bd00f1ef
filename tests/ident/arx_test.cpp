#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <numbers>
#include <type_traits>
#include <vector>

#include <Eigen/Dense>

#include "magctl/ident/arx.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

using VecD = Eigen::VectorXd;
using MatD = Eigen::MatrixXd;

/// The regressor of the contract, written out row by row: φ(t) = [−y(t−1..t−na), u(t−nk..), 1?].
template <class S>
void regressor(const std::vector<S>& u, const std::vector<S>& y, ArxOrders o, MatD& phi, VecD& target) {
  const long t0 = std::max<long>(o.na, o.nk + o.nb - 1);
  const long n = static_cast<long>(u.size());
  const long p = o.na + o.nb + (o.intercept ? 1 : 0);
  phi.resize(n - t0, p);
  target.resize(n - t0);
  for (long t = t0; t < n; ++t) {
    const long r = t - t0;
    long j = 0;
    for (long i = 1; i <= o.na; ++i) phi(r, j++) = -static_cast<double>(y[static_cast<std::size_t>(t - i)]);
    for (long k = 0; k < o.nb; ++k) phi(r, j++) = static_cast<double>(u[static_cast<std::size_t>(t - o.nk - k)]);
    if (o.intercept) phi(r, j++) = 1.0;
    target[r] = static_cast<double>(y[static_cast<std::size_t>(t)]);
  }
}

/// Gauss–Jordan elimination with partial pivoting in long double: x = A⁻¹B (A square).
Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> gauss_solve(
    Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> a, Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> b) {
  const long n = a.rows();
  for (long c = 0; c < n; ++c) {
    long piv = c;
    for (long r = c + 1; r < n; ++r)
      if (std::fabs(a(r, c)) > std::fabs(a(piv, c))) piv = r;
    a.row(c).swap(a.row(piv));
    b.row(c).swap(b.row(piv));
    const long double d = a(c, c);
    a.row(c) /= d;
    b.row(c) /= d;
    for (long r = 0; r < n; ++r) {
      if (r == c) continue;
      const long double f = a(r, c);
      a.row(r) -= f * a.row(c);
      b.row(r) -= f * b.row(c);
    }
  }
  return b;
}


const std::vector<double> a_true = {-1.5, 0.7};  // poles 0.75 ± 0.37j
const std::vector<double> b_true = {1.0, 0.5, -0.25};
constexpr int nk_true = 3;
constexpr double c_true = 0.5;

}  // namespace

TEMPLATE_TEST_CASE("Noise-free ARX(2,3,3) data give back the true coefficients", "[ident][arx]", float, double) {
  using S = TestType;
  const auto u = white(2000, 1.0, 1);
  const auto y = simulate_arx(u, a_true, b_true, nk_true, c_true);
  const auto us = cast<S>(u), ys = cast<S>(y);
  const auto fit = fit_arx<S>(us, ys, {2, 3, 3, true});
  REQUIRE(fit.ok());
  const std::vector<double> theta = {-1.5, 0.7, 1.0, 0.5, -0.25, 0.5};
  REQUIRE(fit->theta.size() == 6);
  for (int i = 0; i < 6; ++i) CHECK(std::abs(double(fit->theta[i]) - theta[size_t(i)]) < tol<S>(1e-10, 2e-4));
  CHECK(fit->rows == 2000 - 5);
  CHECK(double(fit->noise_variance) < tol<S>(1e-20, 1e-6));
  CHECK(fit->condition_number >= S(1));
  CHECK(fit->condition_number < S(100));

  const auto& m = fit->model;
  CHECK(m.kind == ModelKind::arx);
  REQUIRE(m.a.size() == 3);
  CHECK(m.a[0] == S(1));
  CHECK(std::abs(double(m.a[1]) + 1.5) < tol<S>(1e-10, 2e-4));
  REQUIRE(m.b.size() == 3);
  CHECK(std::abs(double(m.b[2]) + 0.25) < tol<S>(1e-10, 2e-4));
  CHECK(m.nk == 3);
  CHECK(std::abs(double(m.intercept) - 0.5) < tol<S>(1e-10, 2e-4));
  CHECK(m.c.size() == 1);
  CHECK(m.f.size() == 1);
}

namespace {
/// The thesis's identification input, eq. 3.7, at 4 kHz: 2 sin(2π·40t) + sin(2π·60t + π/3).
std::vector<double> two_sine(std::size_t n) {
  std::vector<double> u(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / 4000.0;
    u[i] = 2.0 * std::sin(2 * std::numbers::pi * 40 * t) + std::sin(2 * std::numbers::pi * 60 * t + std::numbers::pi / 3);
  }
  return u;
}
}  // namespace

TEMPLATE_TEST_CASE("The thesis's FIR model (eq. 3.8) is recovered within its standard errors", "[ident][arx][thesis]",
                   float, double) {
  using S = TestType;
  // A sum of two sines obeys a 4th-order recurrence, so five lags of it are linearly dependent
  // (checked below). The measured input of the rig carried noise that made the regression
  // solvable; here that is a white dither of 0.2 V on the applied input.
  const std::size_t n = 4000;
  auto u = two_sine(n);
  const auto dither = white(n, 0.2, 7);
  for (std::size_t i = 0; i < n; ++i) u[i] += dither[i];
  const auto e = white(n, 0.5, 8);  // µm of sensor noise
  const auto y = simulate_arx(u, {}, {2.88980, 0.0, 0.0, 0.0, 6.156454}, 0, 0.0, e);
  const auto us = cast<S>(u), ys = cast<S>(y);

  const auto fit = fit_fir<S>(us, ys, 5, 0, true);
  REQUIRE(fit.ok());
  CHECK(fit->model.kind == ModelKind::fir);
  CHECK(fit->model.a.size() == 1);
  const std::vector<double> truth = {2.88980, 0.0, 0.0, 0.0, 6.156454, 0.0};
  for (int i = 0; i < 6; ++i) {
    INFO("parameter " << i << ": " << fit->theta[i] << " ± " << fit->std_errors[i]);
    CHECK(fit->std_errors[i] > S(0));
    CHECK(std::abs(double(fit->theta[i]) - truth[size_t(i)]) < 4 * double(fit->std_errors[i]));
  }
  // The noise variance estimate is within a few of its own standard errors of 0.25
  // (var of s² ≈ 2σ⁴/dof: sd ≈ 0.0056 here).
  CHECK(std::abs(double(fit->noise_variance) - 0.25) < 4 * std::sqrt(2.0 * 0.0625 / 3994.0));

  // Without the dither the regressor is rank deficient and the fit says so.
  const auto clean = cast<S>(two_sine(n));
  const auto bad = fit_fir<S>(clean, ys, 5, 0, true);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(bad.error(), "numerical rank"));
}

TEST_CASE("Reported standard errors match the spread of estimates over noise realisations", "[ident][arx]") {
  // With the regressor fixed, cov θ̂ = σ²(ΦᵀΦ)⁻¹ exactly; 300 realisations of the noise.
  const std::size_t n = 4000;
  auto u = two_sine(n);
  const auto dither = white(n, 0.2, 7);
  for (std::size_t i = 0; i < n; ++i) u[i] += dither[i];
  const int reps = 300;
  std::vector<double> est0, est4;
  double se0 = 0, se4 = 0;
  for (int r = 0; r < reps; ++r) {
    const auto e = white(n, 0.5, 1000u + unsigned(r));
    const auto y = simulate_arx(u, {}, {2.88980, 0.0, 0.0, 0.0, 6.156454}, 0, 0.0, e);
    const auto fit = fit_fir<double>(u, y, 5, 0, true);
    REQUIRE(fit.ok());
    est0.push_back(fit->theta[0]);
    est4.push_back(fit->theta[4]);
    se0 += fit->std_errors[0] / reps;
    se4 += fit->std_errors[4] / reps;
  }
  auto sd = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v) m += x / double(v.size());
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / double(v.size() - 1));
  };
  // The sample sd of 300 draws is within ±15 % (≈ 3.7 of its standard errors) of the truth.
  CHECK(sd(est0) / se0 == Approx(1.0).margin(0.15));
  CHECK(sd(est4) / se4 == Approx(1.0).margin(0.15));
}

TEMPLATE_TEST_CASE("QR least squares agrees with a naive normal-equation solve on a well-conditioned problem",
                   "[ident][arx]", float, double) {
  using S = TestType;
  const ArxOrders o{1, 2, 1, true};
  const auto u = white(3000, 1.0, 3);
  const auto e = white(3000, 0.1, 4);
  const auto y = simulate_arx(u, {-0.6}, {1.0, -0.4}, 1, 0.2, e);
  const auto us = cast<S>(u), ys = cast<S>(y);
  const auto fit = fit_arx<S>(us, ys, o);
  REQUIRE(fit.ok());

  // Oracle: ΦᵀΦ θ = Φᵀy accumulated and solved in long double from the same (rounded) data.
  MatD phi;
  VecD target;
  regressor(us, ys, o, phi, target);
  const long p = phi.cols();
  using MatL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  MatL ata = MatL::Zero(p, p), aty = MatL::Zero(p, 1);
  for (long r = 0; r < phi.rows(); ++r)
    for (long i = 0; i < p; ++i) {
      aty(i, 0) += (long double)phi(r, i) * target[r];
      for (long j = 0; j < p; ++j) ata(i, j) += (long double)phi(r, i) * phi(r, j);
    }
  const MatL theta = gauss_solve(ata, aty);
  const MatL ata_inv = gauss_solve(ata, MatL::Identity(p, p));
  long double rss = 0;
  for (long r = 0; r < phi.rows(); ++r) {
    long double res = target[r];
    for (long i = 0; i < p; ++i) res -= (long double)phi(r, i) * theta(i, 0);
    rss += res * res;
  }
  const double sigma2 = double(rss / (phi.rows() - p));

  CHECK(fit->rows == phi.rows());
  for (long i = 0; i < p; ++i) {
    CHECK(double(fit->theta[i]) == Approx(double(theta(i, 0))).epsilon(tol<S>(1e-10, 1e-4)));
    CHECK(double(fit->std_errors[i]) ==
          Approx(std::sqrt(sigma2 * double(ata_inv(i, i)))).epsilon(tol<S>(1e-8, 1e-3)));
  }
  CHECK(double(fit->noise_variance) == Approx(sigma2).epsilon(tol<S>(1e-8, 1e-3)));

  // Condition number of the column-equilibrated regressor, from an SVD of the full matrix.
  MatD eq = phi;
  for (long j = 0; j < p; ++j) eq.col(j) /= eq.col(j).norm();
  const VecD sv = Eigen::JacobiSVD<MatD>(eq).singularValues();
  CHECK(double(fit->condition_number) == Approx(sv[0] / sv[p - 1]).epsilon(tol<S>(1e-8, 1e-3)));
}

TEST_CASE("QR agrees with Eigen's pivoted QR of the full regressor on the thesis's slow model", "[ident][arx]") {
  // The SAS transfer function read as discrete time (docs/thesis.md, corrections 1, 2): poles 0.985 and
  // 0.302, with a slowly varying input: an ill-conditioned regression (cond ~ 10³–10⁴).
  const ArxOrders o{2, 3, 3, true};
  std::vector<double> u(20000);
  const auto w = white(u.size(), 1.0, 5);
  double lp = 0;
  for (std::size_t i = 0; i < u.size(); ++i) u[i] = lp = 0.98 * lp + 0.2 * w[i];
  const auto e = white(u.size(), 0.01, 6);
  const auto y = simulate_arx(u, {-1.2872, 0.29768}, {7.56088, -7.5816, 0.2708}, 3, 0.901033, e);
  const auto fit = fit_arx<double>(u, y, o);
  REQUIRE(fit.ok());
  MatD phi;
  VecD target;
  regressor(u, y, o, phi, target);
  const VecD ref = phi.colPivHouseholderQr().solve(target);
  INFO("condition number " << fit->condition_number);
  CHECK(fit->condition_number > 100.0);
  for (long i = 0; i < ref.size(); ++i) CHECK(fit->theta[i] == Approx(ref[i]).epsilon(1e-8));
  const std::vector<double> truth = {-1.2872, 0.29768, 7.56088, -7.5816, 0.2708, 0.901033};
  for (long i = 0; i < ref.size(); ++i) CHECK(std::abs(fit->theta[i] - truth[size_t(i)]) < 4 * fit->std_errors[i]);
}

TEMPLATE_TEST_CASE("A single-sine input cannot identify ARX(2,3): rank deficiency is an error, not 1e9 coefficients",
                   "[ident][arx][bad-input]", float, double) {
  using S = TestType;
  // sin(ωt) obeys u(t) − 2cos ω u(t−1) + u(t−2) = 0, so three lags of u are dependent
  // (docs/thesis.md, correction 8: Octave reports condition ≈ 2·10¹⁴ and returns ~10⁹ coefficients).
  std::vector<double> u(4000);
  for (std::size_t i = 0; i < u.size(); ++i) u[i] = std::sin(2 * std::numbers::pi * 50.0 * double(i) / 4000.0);
  const auto e = white(u.size(), 0.01, 9);
  const auto y = simulate_arx(u, a_true, b_true, nk_true, c_true, e);
  const auto us = cast<S>(u), ys = cast<S>(y);
  const auto fit = fit_arx<S>(us, ys, {2, 3, 3, true});
  REQUIRE_FALSE(fit.ok());
  CHECK(fit.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(fit.error(), "numerical rank 5 of 6"));
  CHECK(mentions(fit.error(), "fit_arx"));
  // Two input lags are enough for one sine (and the intercept is a separate direction).
  CHECK(fit_arx<S>(us, ys, {2, 2, 3, true}).ok());
}

TEMPLATE_TEST_CASE("An identically zero regressor column is named", "[ident][arx][bad-input]", float, double) {
  using S = TestType;
  const auto u = cast<S>(white(100, 1.0, 10));
  const std::vector<S> y(100, S(0));
  const auto fit = fit_arx<S>(u, y, {1, 2, 0, false});
  REQUIRE_FALSE(fit.ok());
  CHECK(fit.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(fit.error(), "y(t-1)"));
  // With na = 0 an all-zero output is a valid target: zero gain.
  const auto fir = fit_fir<S>(u, y, 2, 0, false);
  REQUIRE(fir.ok());
  CHECK(fir->theta.cwiseAbs().maxCoeff() == S(0));
}

TEMPLATE_TEST_CASE("Bad input is refused with a clear error and the data are left alone", "[ident][arx][bad-input]",
                   float, double) {
  using S = TestType;
  const ArxOrders o{2, 3, 3, true};  // t0 = 5, p = 6: needs 12 samples
  const auto u0 = cast<S>(white(200, 1.0, 11));
  const auto y0 = cast<S>(simulate_arx(white(200, 1.0, 11), a_true, b_true, 3, 0.5));
  auto u = u0, y = y0;

  SECTION("length mismatch") {
    const auto fit = fit_arx<S>(u, std::span<const S>(y.data(), 150), o);
    REQUIRE_FALSE(fit.ok());
    CHECK(fit.error().code == ErrorCode::size_mismatch);
    CHECK(mentions(fit.error(), "200"));
    CHECK(mentions(fit.error(), "150"));
  }
  SECTION("too few samples for the orders") {
    const auto few = fit_arx<S>(std::span<const S>(u.data(), 11), std::span<const S>(y.data(), 11), o);
    REQUIRE_FALSE(few.ok());
    CHECK(few.error().code == ErrorCode::insufficient_data);
    CHECK(mentions(few.error(), "12"));
    CHECK(fit_arx<S>(std::span<const S>(u.data(), 12), std::span<const S>(y.data(), 12), o).ok());
  }
  SECTION("a NaN sample is named with its index") {
    y[137] = std::numeric_limits<S>::quiet_NaN();
    const auto fit = fit_arx<S>(u, y, o);
    REQUIRE_FALSE(fit.ok());
    CHECK(fit.error().code == ErrorCode::non_finite);
    CHECK(mentions(fit.error(), "y[137]"));
    y = y0;
    u[3] = std::numeric_limits<S>::infinity();
    const auto fir = fit_fir<S>(u, y, 2, 0, false);
    REQUIRE_FALSE(fir.ok());
    CHECK(fir.error().code == ErrorCode::non_finite);
    CHECK(mentions(fir.error(), "u[3]"));
    CHECK(mentions(fir.error(), "fit_fir"));
    u = u0;
  }
  SECTION("a constant input") {
    const std::vector<S> flat(200, S(2));
    const auto fit = fit_arx<S>(flat, y, o);
    REQUIRE_FALSE(fit.ok());
    CHECK(fit.error().code == ErrorCode::rank_deficient);
    CHECK(mentions(fit.error(), "constant"));
  }
  SECTION("invalid orders") {
    for (const ArxOrders bad : {ArxOrders{-1, 1, 0, false}, ArxOrders{0, 0, 0, false}, ArxOrders{1, 1, -1, false},
                                ArxOrders{24, 1, 0, false}, ArxOrders{0, 25, 0, false}}) {
      const auto fit = fit_arx<S>(u, y, bad);
      REQUIRE_FALSE(fit.ok());
      CHECK(fit.error().code == ErrorCode::invalid_argument);
    }
    CHECK(mentions(fit_arx<S>(u, y, {0, 0, 0, false}).error(), "nb = 0"));
  }
  CHECK(u == u0);
  CHECK(y == y0);
}

TEMPLATE_TEST_CASE("nk is the dead time of b0: fitting with a shorter delay finds leading zeros", "[ident][arx]",
                   float, double) {
  using S = TestType;
  const auto u = white(1000, 1.0, 12);
  const auto y = simulate_arx(u, a_true, b_true, 3, 0.0);
  const auto fit = fit_arx<S>(cast<S>(u), cast<S>(y), {2, 4, 2, false});
  REQUIRE(fit.ok());
  const std::vector<double> theta = {-1.5, 0.7, 0.0, 1.0, 0.5, -0.25};
  for (int i = 0; i < 6; ++i) CHECK(std::abs(double(fit->theta[i]) - theta[size_t(i)]) < tol<S>(1e-10, 2e-4));
  CHECK(fit->model.nk == 2);
  CHECK(fit->model.intercept == S(0));
}

TEMPLATE_TEST_CASE("fit_fir is fit_arx with na = 0", "[ident][arx]", float, double) {
  using S = TestType;
  const auto u = cast<S>(white(700, 1.0, 13));
  const auto y = cast<S>(simulate_arx(white(700, 1.0, 13), {}, {0.3, 1.2}, 2, 0.1));
  const auto fir = fit_fir<S>(u, y, 2, 2, true);
  const auto arx = fit_arx<S>(u, y, {0, 2, 2, true});
  REQUIRE(fir.ok());
  REQUIRE(arx.ok());
  CHECK(fir->theta == arx->theta);
  CHECK(fir->std_errors == arx->std_errors);
  CHECK(fir->model.kind == ModelKind::fir);
  CHECK(arx->model.kind == ModelKind::fir);
  CHECK(std::abs(double(fir->theta[1]) - 1.2) < tol<S>(1e-10, 1e-4));
}

TEST_CASE("The rank tolerance is max(rows, p)*eps of the scalar", "[ident][arx]") {
  CHECK(arx_rank_tolerance<double>(1000, 5) == std::numeric_limits<double>::epsilon() * 1000);
  CHECK(arx_rank_tolerance<float>(3, 5) == std::numeric_limits<float>::epsilon() * 5);
  CHECK(arx_condition_limit<double>(100, 5) == Approx(1.0 / (100 * std::numeric_limits<double>::epsilon())));
}
