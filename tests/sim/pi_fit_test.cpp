// sim/pi_fit.hpp and sim/detail/nnls.hpp: PI weights from data by NNLS, the modified PI's
// polynomial. Oracles: the weights that generated the record; the least-squares covariance
// σ²(ΦᵀΦ)⁻¹ computed here from an independently written play recursion; a brute-force
// enumeration of all 2⁴ active sets of a 4-weight problem; the KKT conditions.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <cstdio>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>

#include "magctl/sim/detail/nnls.hpp"
#include "magctl/sim/pi_fit.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

namespace {

constexpr std::array<double, 7> r_ex{0, 0.45, 0.9, 1.35, 1.8, 2.25, 2.7};
constexpr std::array<double, 7> p_ex{0.72, 0.6, 0.48, 0.36, 0.24, 0.12, 0.012};

template <class S>
PrandtlIshlinskiiParams<S, 8> janaideh() {
  PrandtlIshlinskiiParams<S, 8> p{};
  p.operators = 7;
  for (std::size_t j = 0; j < 7; ++j) {
    p.thresholds[j] = S(r_ex[j]);
    p.weights[j] = S(p_ex[j]);
  }
  return p;
}

// A record with nested minor loops: 4 sin(2π t) decaying, 4000 samples at 1 kHz.
template <class S>
std::vector<S> decaying_sine(int n = 4000, double amplitude = 4) {
  std::vector<S> v(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double t = k / 1000.0;
    v[std::size_t(k)] = S(amplitude * std::exp(-t / 3) * std::sin(2 * std::numbers::pi * t));
  }
  return v;
}

template <class S, int Max>
std::vector<S> simulate(const PrandtlIshlinskiiParams<S, Max>& p, const std::vector<S>& v) {
  auto pi = made(PrandtlIshlinskii<S, Max>::make(p));
  std::vector<S> y;
  y.reserve(v.size());
  for (const S u : v) y.push_back(pi.step(u));
  return y;
}

// Φ written out independently: a play of threshold r is a backlash of half-width r.
Eigen::MatrixXd regressors(const std::vector<double>& v, const std::vector<double>& r) {
  Eigen::MatrixXd phi(Eigen::Index(v.size()), Eigen::Index(r.size()));
  for (std::size_t j = 0; j < r.size(); ++j) {
    double z = 0;
    for (std::size_t k = 0; k < v.size(); ++k) {
      if (v[k] - r[j] > z) z = v[k] - r[j];
      if (v[k] + r[j] < z) z = v[k] + r[j];
      phi(Eigen::Index(k), Eigen::Index(j)) = z;
    }
  }
  return phi;
}

}  // namespace

TEMPLATE_TEST_CASE("PI fit: exact data give back the weights", "[sim][pi_fit]", float, double) {
  using S = TestType;
  const auto v = decaying_sine<S>();
  const auto y = simulate(janaideh<S>(), v);
  const double bound = tol<S>(1e-9, 2e-4);  // float: y rounded to 6e-8 relative, times cond(Φ)
  SECTION("thresholds with r = 0: that play is the linear term") {
    std::vector<S> th(r_ex.begin(), r_ex.end());
    for (auto& t : th) t = S(t);
    const auto fit = made(fit_prandtl_ishlinskii<S, 8>(v, y, std::span<const S>(th)));
    CHECK(fit.params.operators == 7);
    CHECK(fit.params.linear_weight == S(0));
    for (std::size_t j = 0; j < 7; ++j) CHECK(std::abs(double(fit.params.weights[j]) - p_ex[j]) <= bound);
    CHECK(fit.rms_error <= tol<S>(1e-9, 1e-5));
    CHECK(fit.active_weights == 0);
  }
  SECTION("thresholds without 0: a linear column p0") {
    std::vector<S> th(r_ex.begin() + 1, r_ex.end());
    const auto fit = made(fit_prandtl_ishlinskii<S, 8>(v, y, std::span<const S>(th)));
    CHECK(std::abs(double(fit.params.linear_weight) - 0.72) <= bound);
    for (std::size_t j = 0; j < 6; ++j) CHECK(std::abs(double(fit.params.weights[j]) - p_ex[j + 1]) <= bound);
  }
}

TEST_CASE("PI fit: output_offset fits a constant beside the non-negative weights", "[sim][pi_fit]") {
  auto truth = janaideh<double>();
  truth.output_polynomial = {3.25, 1};  // the loop shifted up by 3.25
  const auto v = decaying_sine<double>();
  const auto y = simulate(truth, v);
  const std::vector<double> th(r_ex.begin(), r_ex.end());
  const auto fit = made(fit_prandtl_ishlinskii<double, 8>(v, y, std::span<const double>(th), {.output_offset = true}));
  CHECK(std::abs(fit.params.output_polynomial[0] - 3.25) <= 1e-9);
  CHECK(fit.params.output_polynomial[1] == 1);
  for (std::size_t j = 0; j < 7; ++j) CHECK(std::abs(fit.params.weights[j] - p_ex[j]) <= 1e-9);
  // Without it the constant must be imitated by the weights: a visible error.
  const auto plain = made(fit_prandtl_ishlinskii<double, 8>(v, y, std::span<const double>(th)));
  CHECK(plain.rms_error > 0.1);
}

TEST_CASE("PI fit: noisy data give the weights within the least-squares standard errors", "[sim][pi_fit]") {
  const auto v = decaying_sine<double>();
  auto y = simulate(janaideh<double>(), v);
  const double sigma = 0.01;  // ≈ 0.1 % of the 8.2 peak
  std::mt19937_64 rng(20260417);
  std::normal_distribution<double> noise(0.0, sigma);
  for (auto& yk : y) yk += noise(rng);
  const std::vector<double> th(r_ex.begin(), r_ex.end());
  const auto fit = made(fit_prandtl_ishlinskii<double, 8>(v, y, std::span<const double>(th)));
  // cov p̂ = σ² (ΦᵀΦ)⁻¹ for the unconstrained estimate; every true weight lies ≥ 6 standard
  // errors above 0 (checked), so the constraint is inactive and NNLS is that estimate.
  const Eigen::MatrixXd phi = regressors(v, th);
  const Eigen::MatrixXd cov = sigma * sigma * (phi.transpose() * phi).ldlt().solve(Eigen::MatrixXd::Identity(7, 7));
  for (Eigen::Index j = 0; j < 7; ++j) {
    const double se = std::sqrt(cov(j, j));
    INFO("weight " << j << ": fitted " << fit.params.weights[std::size_t(j)] << ", true " << p_ex[std::size_t(j)]
                   << ", standard error " << se);
    REQUIRE(p_ex[std::size_t(j)] > 6 * se);
    CHECK(std::abs(fit.params.weights[std::size_t(j)] - p_ex[std::size_t(j)]) <= 5 * se);  // 5σ: P(false fail) ≈ 6e-7
  }
  // The residual is the noise: RMS ≈ σ √((N − 7)/N).
  CHECK(fit.rms_error == Approx(sigma).epsilon(0.05));
}

TEST_CASE("NNLS: agrees with brute-force enumeration of the active sets on 4-weight problems", "[sim][pi_fit]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss(0.0, 1.0);
  int with_active = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::MatrixXd a(12, 4);
    Eigen::VectorXd b(12);
    for (Eigen::Index i = 0; i < 12; ++i) {
      for (Eigen::Index j = 0; j < 4; ++j) a(i, j) = gauss(rng);
      b(i) = gauss(rng);
    }
    // Brute force: every subset's unconstrained least squares; keep the feasible best.
    double best = std::numeric_limits<double>::infinity();
    Eigen::VectorXd best_x = Eigen::VectorXd::Zero(4);
    for (int mask = 0; mask < 16; ++mask) {
      std::vector<Eigen::Index> cols;
      for (Eigen::Index j = 0; j < 4; ++j)
        if (mask & (1 << j)) cols.push_back(j);
      Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
      if (!cols.empty()) {
        Eigen::MatrixXd as(12, Eigen::Index(cols.size()));
        for (std::size_t c = 0; c < cols.size(); ++c) as.col(Eigen::Index(c)) = a.col(cols[c]);
        const Eigen::VectorXd xs = as.householderQr().solve(b);
        if ((xs.array() < 0).any()) continue;
        for (std::size_t c = 0; c < cols.size(); ++c) x(cols[c]) = xs(Eigen::Index(c));
      }
      const double res = (a * x - b).squaredNorm();
      if (res < best) {
        best = res;
        best_x = x;
      }
    }
    const auto sol = sim::detail::nnls(a, b);
    REQUIRE(sol.converged);
    CHECK((sol.x - best_x).cwiseAbs().maxCoeff() <= 1e-10);
    CHECK((a * sol.x - b).squaredNorm() == Approx(best).epsilon(1e-12));
    // KKT: x ≥ 0; w = Aᵀ(b − Ax) ≤ τ where x = 0 and ≈ 0 where x > 0.
    const Eigen::VectorXd w = a.transpose() * (b - a * sol.x);
    for (Eigen::Index j = 0; j < 4; ++j) {
      CHECK(sol.x(j) >= 0);
      if (sol.x(j) > 0) CHECK(std::abs(w(j)) <= 1e-10);
      else CHECK(w(j) <= 1e-10);
    }
    if ((sol.x.array() == 0).any()) ++with_active;
  }
  CHECK(with_active > 50);  // the trials do exercise the constraint
}

TEMPLATE_TEST_CASE("PI fit: bad records are refused naming the cause", "[sim][pi_fit]", float, double) {
  using S = TestType;
  auto v = decaying_sine<S>(600);
  auto y = simulate(janaideh<S>(), v);
  std::vector<S> th{S(0), S(0.45), S(0.9)};
  SECTION("lengths differ") {
    auto r = fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y).first(599), std::span<const S>(th));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::size_mismatch);
  }
  SECTION("a non-finite sample: its index") {
    y[17] = std::numeric_limits<S>::quiet_NaN();
    auto r = fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y), std::span<const S>(th));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK(mentions(r.error(), "y[17]"));
  }
  SECTION("a play that never moves: its threshold and the input's excursion") {
    th.push_back(S(5));
    auto r = fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y), std::span<const S>(th));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
    CHECK(mentions(r.error(), "thresholds[3] = 5"));
    CHECK(mentions(r.error(), "never moves"));
  }
  SECTION("dependent plays: a square wave moves every play by the same pattern") {
    std::vector<S> sq(400);
    for (std::size_t k = 0; k < sq.size(); ++k) sq[k] = (k / 50) % 2 ? S(-3) : S(3);
    const auto ysq = simulate(janaideh<S>(), sq);
    std::vector<S> th2{S(0.5), S(1), S(1.5)};
    auto r = fit_prandtl_ishlinskii<S, 8>(std::span<const S>(sq), std::span<const S>(ysq), std::span<const S>(th2));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::rank_deficient);
    CHECK(mentions(r.error(), "dependent"));
  }
  SECTION("thresholds out of order, too many, a bad degree") {
    std::vector<S> bad{S(0), S(0.9), S(0.45)};
    CHECK(mentions(fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y), std::span<const S>(bad)).error(),
                   "thresholds[2]"));
    std::vector<S> many(9);
    for (std::size_t j = 0; j < many.size(); ++j) many[j] = S(0.1) * S(j);
    CHECK(mentions(fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y), std::span<const S>(many)).error(),
                   "MaxOperators"));
    CHECK(mentions(fit_prandtl_ishlinskii<S, 8>(std::span<const S>(v), std::span<const S>(y), std::span<const S>(th),
                                                {.polynomial_degree = 7})
                       .error(),
                   "polynomial_degree"));
  }
}

TEST_CASE("PI fit: a biased asymmetric loop needs the modified PI", "[sim][pi_fit]") {
  // Data from a quadratic-output PI with an input offset (the biased loop): g(x) = x + 0.05 x²,
  // b = 0.8, driven by ±3 V around the bias with decaying minor loops.
  auto truth = janaideh<double>();
  truth.output_polynomial = {0, 1, 0.05};
  truth.input_offset = 0.8;
  const auto v = decaying_sine<double>(4000, 3);
  const auto y = simulate(truth, v);
  const std::vector<double> th(r_ex.begin(), r_ex.end());
  const auto classical =
      made(fit_prandtl_ishlinskii<double, 8>(v, y, std::span<const double>(th), {.input_offset = 0.8}));
  const auto modified = made(fit_prandtl_ishlinskii<double, 8>(v, y, std::span<const double>(th),
                                                               {.polynomial_degree = 2, .input_offset = 0.8}));
  INFO("classical " << classical.rms_percent << " %, modified " << modified.rms_percent << " % after "
                    << modified.iterations << " alternations");
  CHECK(classical.rms_percent > 3.0);   // a symmetric model of an asymmetric loop
  CHECK(modified.rms_percent < 1e-3);   // the model class of the data: only rounding is left
  // The fitted modified model is invertible and its inverse compensates the TRUE model.
  auto inv = made(PrandtlIshlinskiiInverse<double, 8>::make(modified.params));
  auto plant = made(PrandtlIshlinskii<double, 8>::make(truth));
  double worst = 0;
  const double y0 = plant.output();
  // Stay inside the recorded output range on both sides of the rest point (the loop is asymmetric).
  const double half_range = std::min(*std::max_element(y.begin(), y.end()) - y0, y0 - *std::min_element(y.begin(), y.end()));
  int saturated = 0;
  for (int k = 0; k < 2000; ++k) {
    const double yd = y0 + 0.8 * half_range * std::sin(2 * std::numbers::pi * k / 500.0);
    worst = std::max(worst, std::abs(plant.step(inv.step(yd)) - yd));
    if (inv.faults() != Fault::none) ++saturated;
  }
  INFO("y0 " << y0 << ", amplitude " << 0.8 * half_range << ", worst " << worst);
  CHECK(saturated == 0);
  CHECK(worst < 1e-3 * half_range);
  // Noisy version: the residual is the noise, not the model.
  auto yn = y;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.02);
  for (auto& yk : yn) yk += noise(rng);
  const auto modified_noisy = made(fit_prandtl_ishlinskii<double, 8>(v, yn, std::span<const double>(th),
                                                                     {.polynomial_degree = 2, .input_offset = 0.8}));
  CHECK(modified_noisy.rms_error == Approx(0.02).epsilon(0.05));
}

// The figures of docs/hysteresis.md, "On the Jiles–Atherton Terfenol-D plant": the asserted
// relations are the page's claims (the modified PI fits and compensates the biased loop much
// better than the classical one); the printed figures are the page's tables.
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/presets/terfenol.hpp"

TEST_CASE("PI fit on the Jiles-Atherton plant: the modified PI fits and compensates the biased loop", "[sim][pi_fit][ja]") {
  const double T = 1.0 / 4000;
  auto ja = made(JilesAthertonActuator<double>::make(terfenol_actuator<double>(T)));
  const int n = 4 * 4000;  // 2 V at 1 Hz for 2 s, then decaying over 2 s: nested minor loops
  std::vector<double> v(static_cast<std::size_t>(n)), y(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double t = k * T;
    v[std::size_t(k)] = 2 * (t < 2 ? 1.0 : std::exp(-(t - 2))) * std::sin(2 * std::numbers::pi * t);
    y[std::size_t(k)] = ja.step(v[std::size_t(k)]);
  }
  std::vector<double> th;
  for (int j = 0; j < 10; ++j) th.push_back(0.2 * j);
  const std::span<const double> ths(th);
  const auto plain = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths));
  const auto classical = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.output_offset = true}));
  const auto quadratic = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.polynomial_degree = 2}));
  const auto cubic = made(fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.polynomial_degree = 3}));
  const auto biased =
      made(fit_prandtl_ishlinskii<double, 16>(v, y, ths, {.polynomial_degree = 2, .input_offset = 3, .iterations = 200}));
  std::printf("pi_fit_test (JA plant, +-2 V at 1 Hz): classical %.1f %%, + constant %.1f %%, quadratic %.1f %%, "
              "cubic %.1f %%, quadratic with b = 3 V %.1f %% RMS of the half range\n",
              plain.rms_percent, classical.rms_percent, quadratic.rms_percent, cubic.rms_percent, biased.rms_percent);
  CHECK(plain.rms_percent > 20);
  CHECK(classical.rms_percent > 1.5 * quadratic.rms_percent);
  CHECK(quadratic.rms_percent < 6);
  CHECK(cubic.rms_percent <= quadratic.rms_percent * 1.001);

  // Open loop: y_d = A sin 2πt about the rest point, A = 0.8 of the nearer recorded extreme.
  const double A = 0.8 * std::min(*std::max_element(y.begin(), y.end()), -*std::min_element(y.begin(), y.end()));
  double num = 0, den = 0;
  for (int k = 0; k < n; ++k) {
    num += v[std::size_t(k)] * y[std::size_t(k)];
    den += v[std::size_t(k)] * v[std::size_t(k)];
  }
  const double g = num / den;
  const auto open_loop = [&](const PrandtlIshlinskiiParams<double, 16>* model) {
    auto plant = made(JilesAthertonActuator<double>::make(terfenol_actuator<double>(T)));
    std::optional<PrandtlIshlinskiiInverse<double, 16>> inverse;
    if (model) inverse.emplace(made(PrandtlIshlinskiiInverse<double, 16>::make(*model)));
    double se = 0;
    int m = 0;
    for (int k = 0; k < n; ++k) {
      const double yd = A * std::sin(2 * std::numbers::pi * (k + 1) * T);  // y is returned at the period's end
      const double yy = plant.step(inverse ? inverse->step(yd) : yd / g);
      if (inverse) CHECK(inverse->faults() == Fault::none);
      if (k >= 4000) {
        se += (yy - yd) * (yy - yd);
        ++m;
      }
    }
    return std::sqrt(se / m);
  };
  const double e_gain = open_loop(nullptr), e_classical = open_loop(&classical.params),
               e_quadratic = open_loop(&quadratic.params), e_cubic = open_loop(&cubic.params),
               e_biased = open_loop(&biased.params);
  std::printf("pi_fit_test (JA plant, open loop, %.1f um at 1 Hz): 1/g (g = %.2f um/V) %.2f um, classical inverse "
              "%.2f um, quadratic %.2f um, cubic %.2f um, quadratic with b = 3 V %.2f um RMS\n",
              A, g, e_gain, e_classical, e_quadratic, e_cubic, e_biased);
  CHECK(e_quadratic < 0.35 * e_classical);
  CHECK(e_quadratic < 0.15 * e_gain);
  CHECK(e_quadratic < 0.1 * A);
}
