#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Dense>

#include "magctl/core/concepts.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/ident/online_arx.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "magctl/sim/thermal_actuator.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

static_assert(Estimator<OnlineArx<double, 2, 2>>);
static_assert(Estimator<OnlineArx<float, 1, 3, 4, AnyZeros>>);

namespace {

// The plant of most cases: A = 1 − 0.6 q⁻¹ + 0.2 q⁻² (poles 0.3 ± 0.33j, |z| = 0.447),
// B = 1 + 0.5 q⁻¹ (zero −0.5), nk = 1; DC gain B(1)/A(1) = 1.5/0.6 = 2.5.
const std::vector<double> plant_a{-0.6, 0.2};
const std::vector<double> plant_b{1.0, 0.5};

template <class S>
using Arx = OnlineArx<S, 2, 2>;

template <class S>
OnlineArxParams<S> settings(double lambda) {
  OnlineArxParams<S> p;
  p.nk = 1;
  p.rls = {S(lambda), S(1e4), S(1)};
  p.excitation_forgetting = S(0.99);
  p.min_input_power = S(0.01);  // input RMS 0.1 against the unit-variance excitation
  p.min_excitation = S(1e-3);
  return p;
}

/// The roots of z² + a1 z + a2 (closed form), largest modulus.
double largest_root(double a1, double a2) {
  const std::complex<double> d = std::sqrt(std::complex<double>(a1 * a1 - 4 * a2));
  return std::max(std::abs((-a1 + d) / 2.0), std::abs((-a1 - d) / 2.0));
}

/// The ARX regressor at t from the recorded u, y (−y(t−1), −y(t−2), u(t−1), u(t−2)).
Eigen::Vector4d regressor(const std::vector<double>& u, const std::vector<double>& y, std::size_t t) {
  return Eigen::Vector4d(-y[t - 1], -y[t - 2], u[t - 1], u[t - 2]);
}

}  // namespace

TEMPLATE_TEST_CASE("OnlineArx refuses invalid settings", "[ident][online_arx][bad-input]", float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto bad = [](auto edit, const char* name) {
    auto p = settings<S>(0.99);
    edit(p);
    auto r = Arx<S>::make(p);
    INFO(name);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), name));
  };
  bad([](auto& p) { p.nk = 9; }, "nk");
  bad([](auto& p) { p.rls.forgetting = S(0); }, "forgetting");
  bad([](auto& p) { p.excitation_forgetting = S(1); }, "excitation_forgetting");
  bad([&](auto& p) { p.min_input_power = nan; }, "min_input_power");
  bad([](auto& p) { p.min_excitation = S(1); }, "min_excitation");
  bad([](auto& p) { p.stability_margin = S(-0.1); }, "stability_margin");
  bad([](auto& p) { p.zero_margin = S(1); }, "zero_margin");
  bad([](auto& p) { p.b0_sign = S(0.5); }, "b0_sign");
  bad([](auto& p) { p.b0_min = S(0); }, "b0_min");
  bad([](auto& p) { p.max_abs_input = std::numeric_limits<S>::infinity(); }, "max_abs_input");
  bad([](auto& p) { p.max_abs_output = S(0); }, "max_abs_output");
  bad([](auto& p) { p.glitch_gate = S(0); }, "glitch_gate");
  bad([](auto& p) { p.glitch_max_run = -1; }, "glitch_max_run");
  bad([](auto& p) { p.warmup = -1; }, "warmup");
  // An initial estimate outside the physical set: A with a root at 1.2.
  Vec<S, 4> theta0(S(-1.2), S(0), S(1), S(0));
  auto r = Arx<S>::make(settings<S>(0.99), theta0);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "not physical"));
  CHECK(Arx<S>::make(settings<S>(0.99)).ok());
}

TEMPLATE_TEST_CASE("OnlineArx converges to the true coefficients within the noise's standard error",
                   "[ident][online_arx]", float, double) {
  using S = TestType;
  // λ = 1: the estimate is regularised least squares on every row, so its error is the batch
  // estimate's, σ·√[(ΦᵀΦ)⁻¹]_ii per coefficient (Ljung 1999, ch. 9), computed here from the
  // same rows in long double. 5 standard errors: P(|z| > 5) = 6e-7 per coefficient.
  const std::size_t n = 20000;
  const double sigma = 0.05;
  const auto u = white(n, 1.0, 11);
  const auto y = simulate_arx(u, plant_a, plant_b, 1, 0.0, white(n, sigma, 12));
  auto est = made(Arx<S>::make(settings<S>(1.0)));
  Eigen::Matrix<long double, 4, 4> info = Eigen::Matrix<long double, 4, 4>::Zero();
  for (std::size_t t = 0; t < n; ++t) {
    const OnlineFlag f = est.update(S(u[t]), S(y[t]));
    if (t < 2) CHECK(f == OnlineFlag::filling);
    if (t >= 2) {
      const Eigen::Matrix<long double, 4, 1> phi = regressor(u, y, t).cast<long double>();
      info += phi * phi.transpose();
    }
  }
  const Eigen::Matrix<long double, 4, 4> cov = info.inverse();
  const double truth[4] = {plant_a[0], plant_a[1], plant_b[0], plant_b[1]};
  const auto& g = est.last_good();
  const double got[4] = {double(g.a[1]), double(g.a[2]), double(g.b[0]), double(g.b[1])};
  for (int i = 0; i < 4; ++i) {
    const double se = sigma * std::sqrt(double(cov(i, i)));
    INFO("coefficient " << i << ": estimate " << got[i] << ", truth " << truth[i] << ", standard error " << se);
    CHECK(std::abs(got[i] - truth[i]) < 5 * se + tol<S>(1e-12, 2e-4));
  }
  // Every row after the two of history was used, but the first few: the window holds fewer
  // rows than parameters there, so it cannot be positive definite yet (frozen by design).
  CHECK(est.counts().updates + est.counts().frozen == std::int64_t(n - 2));
  CHECK(est.counts().frozen <= 4);
  CHECK(est.counts().projected == 0);
  CHECK(est.excited());
  {  // excitation() against an eigenvalue solver on the same window
    const Eigen::Matrix4d r = est.information().template cast<double>();
    const Eigen::Vector4d d = r.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::Matrix4d c = d.asDiagonal() * r * d.asDiagonal();
    const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(c).eigenvalues()[0];
    INFO("lambda_min of the correlation matrix " << lmin);
    CHECK(double(est.excitation()) == Approx(lmin).epsilon(tol<S>(1e-6, 1e-3)));
    CHECK(lmin > 0.03);
  }
  CHECK(g.sample == std::int64_t(n - 1));
  CHECK(double(g.dc_gain()) == Approx(2.5).epsilon(0.01));
  CHECK(est.faults() == Fault::none);
}

TEMPLATE_TEST_CASE("After a 30 % gain step OnlineArx tracks the new gain at the rate lambda^m", "[ident][online_arx]",
                   float, double) {
  using S = TestType;
  const double lambda = 0.99;
  const std::size_t n0 = 3000, n1 = 2000;
  const double sigma = 0.05;
  const auto u = white(n0 + n1, 1.0, 21);
  const auto e = white(n0 + n1, sigma, 22);
  const std::vector<double> b2{1.3 * plant_b[0], 1.3 * plant_b[1]};
  // The plant switches at n0 (its state carries over): simulate both halves in one loop.
  std::vector<double> y(n0 + n1, 0.0);
  for (std::size_t t = 2; t < n0 + n1; ++t) {
    const auto& b = t < n0 ? plant_b : b2;
    y[t] = -plant_a[0] * y[t - 1] - plant_a[1] * y[t - 2] + b[0] * u[t - 1] + b[1] * u[t - 2] + e[t];
  }
  const double g1 = 2.5, g2 = 1.3 * 2.5;
  // Noise band of the gain estimate: exponentially weighted least squares has covariance
  // σ² (1 − λ)/(1 + λ) R⁻¹ in steady state (R = E φφᵀ, measured on the first half's rows),
  // mapped to the gain g = B(1)/A(1) by its gradient at the new parameters.
  Eigen::Matrix4d r = Eigen::Matrix4d::Zero();
  for (std::size_t t = 2; t < n0; ++t) r += regressor(u, y, t) * regressor(u, y, t).transpose();
  r /= double(n0 - 2);
  const double a1 = 1 + plant_a[0] + plant_a[1], b1 = b2[0] + b2[1];
  const Eigen::Vector4d grad(-b1 / (a1 * a1), -b1 / (a1 * a1), 1 / a1, 1 / a1);
  const double sd_gain = sigma * std::sqrt((1 - lambda) / (1 + lambda) * grad.dot(r.inverse() * grad));
  // After the step the old data weigh λ^m of the criterion, so the error decays as λ^m times
  // the jump (factor 3 for the spread of a finite window, as in the RLS test); it is below
  // 1 % of the new gain once 3 λ^m (g2 − g1) ≤ 0.01 g2:
  const int m_star = int(std::ceil(std::log(0.01 * g2 / (3 * (g2 - g1))) / std::log(lambda)));
  INFO("m* = " << m_star << " samples, gain noise band 4 sd = " << 4 * sd_gain);
  CHECK(m_star == 422);
  auto est = made(Arx<S>::make(settings<S>(lambda)));
  double err_10 = 0, err_star = 0;
  for (std::size_t t = 0; t < n0 + n1; ++t) {
    est.update(S(u[t]), S(y[t]));
    if (t == n0 - 1) CHECK(double(est.last_good().dc_gain()) == Approx(g1).epsilon(0.02));
    if (t >= n0) {
      const int m = int(t - n0 + 1);
      const double err = std::abs(double(est.last_good().dc_gain()) - g2);
      if (m == 10) err_10 = err;
      if (m == m_star) err_star = err;
      if (m == 50 || m == 100 || m == 200 || m == m_star || m == 2 * m_star) {
        INFO("m = " << m << ": |gain error| " << err);
        CHECK(err <= 3 * std::pow(lambda, m) * (g2 - g1) + 4 * sd_gain);
      }
    }
  }
  INFO("error at m = 10: " << err_10 << ", at m*: " << err_star);
  CHECK(err_10 > 0.5 * (g2 - g1));  // not instantaneous: the bound is not vacuous
  CHECK(err_star < 0.01 * g2 + 4 * sd_gain);
  CHECK(est.counts().projected == 0);
}

TEMPLATE_TEST_CASE("10^6 samples of zero input and noise: frozen, P and the estimate unchanged", "[ident][online_arx][long]",
                   float, double) {
  using S = TestType;
  const double lambda = 0.99;
  auto p = settings<S>(lambda);
  auto est = made(Arx<S>::make(p));
  auto bare = made(RecursiveLeastSquares<S, 4>::make(p.rls, Vec<S, 4>(S(0), S(0), S(1), S(0))));
  Gaussian g(31);
  double y1 = 0, y2 = 0, u1 = 0, u2 = 0;
  auto step = [&](double u, double e) {
    const double y = -plant_a[0] * y1 - plant_a[1] * y2 + plant_b[0] * u1 + plant_b[1] * u2 + e;
    const OnlineFlag f = est.update(S(u), S(y));
    bare.update(Vec<S, 4>(S(-y1), S(-y2), S(u1), S(u2)), S(y));
    y2 = y1;
    y1 = y;
    u2 = u1;
    u1 = u;
    return f;
  };
  for (int t = 0; t < 3000; ++t) step(g(), 0.05 * g());
  REQUIRE(est.excited());
  const S trace0 = est.covariance_trace();
  // Then "nothing": the input is ADC noise (RMS 1e-4, power 1e-8 ≪ min_input_power = 1e-2),
  // the output plant noise through 1/A. The window needs ≈ ln(1e-2)/ln(0.99) = 459 samples to
  // forget the excitation; while it does, updates go on and P grows along B's directions by
  // 1/λ per sample. With μ = λ the windowed power and the information in those directions
  // decay alike, so the freeze comes before P has grown by more than (input power)/
  // min_input_power = 100: trace P ≤ 2 · 100 · trace P(before) (factor 2: the window's
  // fluctuation). From sample 2000 on (μ^2000 = 2e-9) the window is far below the floor:
  // from there every sample must be frozen and nothing may change, bit for bit.
  const std::int64_t n = 1'000'000, settle = 2000;
  std::int64_t frozen = 0, updated = 0;
  S max_trace = 0;
  Vec<S, 4> theta = Vec<S, 4>::Zero(), good = Vec<S, 4>::Zero();
  Mat<S, 4, 4> cov = Mat<S, 4, 4>::Zero();
  for (std::int64_t t = 0; t < n; ++t) {
    const OnlineFlag f = step(1e-4 * g(), 0.05 * g());
    if (t == settle - 1) {
      theta = est.theta();
      good = est.last_good_theta();
      cov = est.covariance();
    }
    if (t >= settle) {
      frozen += has(f, OnlineFlag::frozen) ? 1 : 0;
      updated += has(f, OnlineFlag::updated) ? 1 : 0;
    }
    max_trace = std::max(max_trace, est.covariance_trace());
  }
  INFO("trace P: " << trace0 << " before, at most " << max_trace << " during; unguarded RLS "
                   << bare.covariance_trace() << " (bound " << est.covariance_trace_bound() << ")");
  CHECK(frozen == n - settle);
  CHECK(updated == 0);
  CHECK(est.theta() == theta);
  CHECK(est.last_good_theta() == good);
  CHECK(est.covariance() == cov);
  CHECK(max_trace <= S(2) * trace0 / p.min_input_power);
  CHECK(max_trace <= est.covariance_trace_bound());
  CHECK(est.input_power() < S(1e-6));
  // The same rows without the monitor: the unexcited B directions wind P up to the trace bound.
  CHECK(bare.covariance_trace() > S(0.9) * est.covariance_trace_bound());
  CHECK(bare.covariance_trace() <= S(1.0001) * est.covariance_trace_bound());
  // And the excitation comes back: the estimator updates again.
  int back = 0;
  for (int t = 0; t < 500; ++t) back += has(step(g(), 0.05 * g()), OnlineFlag::updated) ? 1 : 0;
  CHECK(back > 400);
}

TEMPLATE_TEST_CASE("Data from an unstable plant: the published estimate stays stable and is flagged",
                   "[ident][online_arx]", float, double) {
  using S = TestType;
  // In closed loop, u = −y + d with a white dither d, which makes the data informative
  // (Ljung 1999, ch. 13, closed-loop identification): first the plant of the other cases, then
  // from sample 2000 A = 1 − 1.3 q⁻¹ + 0.2 q⁻², roots 1.1217 and 0.1783 — unstable, yet the
  // loop stays stable (A + q⁻¹B = 1 − 0.3 q⁻¹ + 0.7 q⁻², |z| = 0.837).
  const double a1 = -1.3, a2 = 0.2;
  REQUIRE(largest_root(a1, a2) > 1.12);
  auto est = made(Arx<S>::make(settings<S>(0.99)));
  Gaussian g(41);
  double y1 = 0, y2 = 0, u1 = 0, u2 = 0;
  std::int64_t projected_flags = 0;
  double worst_published = 0;
  for (int t = 0; t < 7000; ++t) {
    const double c1 = t < 2000 ? plant_a[0] : a1, c2 = t < 2000 ? plant_a[1] : a2;
    const double y = -c1 * y1 - c2 * y2 + plant_b[0] * u1 + plant_b[1] * u2 + 0.05 * g();
    const double u = -y + g();
    const OnlineFlag f = est.update(S(u), S(y));
    projected_flags += has(f, OnlineFlag::projected) ? 1 : 0;
    const auto& pub = est.last_good();
    worst_published = std::max(worst_published, largest_root(double(pub.a[1]), double(pub.a[2])));
    if (t == 1999) CHECK(std::abs(double(pub.a[1]) - plant_a[0]) < 0.02);
    y2 = y1;
    y1 = y;
    u2 = u1;
    u1 = u;
  }
  // The running estimate found the unstable truth; the published one never left |z| < 1.
  INFO("running a = " << est.theta()[0] << ", " << est.theta()[1] << "; largest published root " << worst_published);
  CHECK(std::abs(double(est.theta()[0]) - a1) < 0.02);
  CHECK(std::abs(double(est.theta()[1]) - a2) < 0.02);
  CHECK(largest_root(double(est.theta()[0]), double(est.theta()[1])) > 1.0);
  CHECK(worst_published < 1.0);
  CHECK(worst_published > 0.95);  // it followed the data up to the boundary, then held
  CHECK(projected_flags > 4500);
  CHECK(est.counts().projected == projected_flags);
  CHECK(has(est.status(), OnlineFlag::projected));
  CHECK(est.physical(est.last_good_theta()));
}

TEMPLATE_TEST_CASE("Data from a non-minimum-phase plant: MinimumPhase keeps B's zero inside, AnyZeros follows",
                   "[ident][online_arx]", float, double) {
  using S = TestType;
  // First the plant of the other cases (zero −0.5), then B = 1 − 1.5 q⁻¹ (zero at 1.5), the
  // state carried over; open loop, white input. zero_margin 0.05: published zeros |z| < 0.95.
  const std::vector<double> b_nmp{1.0, -1.5};
  const std::size_t n0 = 2000, n = 6000;
  const auto u = white(n, 1.0, 51);
  const auto e = white(n, 0.05, 52);
  std::vector<double> y(n, 0.0);
  for (std::size_t t = 2; t < n; ++t) {
    const auto& b = t < n0 ? plant_b : b_nmp;
    y[t] = -plant_a[0] * y[t - 1] - plant_a[1] * y[t - 2] + b[0] * u[t - 1] + b[1] * u[t - 2] + e[t];
  }
  auto p = settings<S>(0.99);
  p.zero_margin = S(0.05);
  auto mp = made(Arx<S>::make(p));
  auto any = made(OnlineArx<S, 2, 2, 8, AnyZeros>::make(p));
  double worst_zero = 0;
  for (std::size_t t = 0; t < n; ++t) {
    mp.update(S(u[t]), S(y[t]));
    any.update(S(u[t]), S(y[t]));
    const auto& b = mp.last_good().b;
    worst_zero = std::max(worst_zero, std::abs(double(b[1]) / double(b[0])));  // zero of b0 z + b1
    if (t == n0 - 1) CHECK(std::abs(double(b[1]) - 0.5) < 0.03);
  }
  INFO("largest published zero " << worst_zero << "; running b = " << mp.theta()[2] << ", " << mp.theta()[3]);
  CHECK(worst_zero < 0.95);
  CHECK(worst_zero > 0.9);  // it followed the data up to the boundary, then held
  CHECK(std::abs(double(mp.theta()[3]) / double(mp.theta()[2]) + 1.5) < 0.03);
  CHECK(mp.counts().projected > 3000);
  CHECK(any.counts().projected == 0);
  CHECK(std::abs(double(any.last_good().b[1]) - (-1.5)) < 0.03);
  // And the sign rule: a plant whose gain is negative never publishes b0 < b0_min.
  const std::vector<double> b_neg{-1.0, -0.5};
  const auto y_neg = simulate_arx(u, plant_a, b_neg, 1, 0.0, white(n, 0.05, 53));
  auto pos = made(Arx<S>::make(settings<S>(0.99)));
  for (std::size_t t = 0; t < n; ++t) {
    pos.update(S(u[t]), S(y_neg[t]));
    REQUIRE(pos.last_good().b[0] >= pos.params().b0_min);
  }
  CHECK(double(pos.theta()[2]) < -0.9);
}

TEMPLATE_TEST_CASE("NaN, inf and 1e308 samples are skipped and never reach the estimate", "[ident][online_arx][bad-input]",
                   float, double) {
  using S = TestType;
  const std::size_t n = 1500;
  const auto u = white(n, 1.0, 61);
  const auto y = simulate_arx(u, plant_a, plant_b, 1, 0.0, white(n, 0.05, 62));
  auto est = made(Arx<S>::make(settings<S>(0.99)));
  for (std::size_t t = 0; t < 1000; ++t) est.update(S(u[t]), S(y[t]));
  const auto theta = est.theta();
  const auto cov = est.covariance();
  const auto info = est.information();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  // 1e308 is finite in double (out of range: beyond online_max_magnitude = 2^256) and inf in float.
  const S huge = S(1e308);
  const S bad[][2] = {{nan, S(0)}, {S(0), nan}, {inf, S(1)}, {S(1), -inf}, {huge, S(0)}, {S(0), huge},
                      {std::numeric_limits<S>::max(), S(0)}};
  for (const auto& b : bad) {
    CHECK(est.update(b[0], b[1]) == OnlineFlag::skipped);
    CHECK(est.theta() == theta);
    CHECK(est.covariance() == cov);
    CHECK(est.information() == info);
  }
  CHECK(has(est.faults(), Fault::non_finite_input));
  CHECK(has(est.faults(), Fault::out_of_range));
  CHECK(est.counts().skipped == 7);
  // The lag history restarts after a gap: the next max(na, nk + nb − 1) = 2 samples only refill it.
  CHECK(est.update(S(u[1000]), S(y[1000])) == OnlineFlag::filling);
  CHECK(est.update(S(u[1001]), S(y[1001])) == OnlineFlag::filling);
  CHECK(has(est.update(S(u[1002]), S(y[1002])), OnlineFlag::updated));
  for (std::size_t t = 1003; t < n; ++t) est.update(S(u[t]), S(y[t]));
  CHECK(is_finite(est.theta()));
  CHECK(is_finite(est.covariance()));
  CHECK(double(est.last_good().dc_gain()) == Approx(2.5).epsilon(0.03));
  est.reset();
  CHECK(est.faults() == Fault::none);
  CHECK(est.counts().samples == 0);
  CHECK(est.last_good().sample == -1);
}

TEMPLATE_TEST_CASE("The innovation gate rejects an isolated glitch and lets a lasting change through",
                   "[ident][online_arx]", float, double) {
  using S = TestType;
  const std::size_t n = 3000;
  const auto u = white(n, 1.0, 71);
  auto y = simulate_arx(u, plant_a, plant_b, 1, 0.0, white(n, 0.05, 72));
  y[2000] += 25.0;  // a sensor glitch of 500 noise standard deviations
  auto p = settings<S>(0.99);
  p.glitch_gate = S(6);
  auto gated = made(Arx<S>::make(p));
  auto plain = made(Arx<S>::make(settings<S>(0.99)));
  Vec<S, 4> before_g = Vec<S, 4>::Zero(), before_p = Vec<S, 4>::Zero();
  for (std::size_t t = 0; t < n; ++t) {
    if (t == 2000) {
      before_g = gated.theta();
      before_p = plain.theta();
    }
    const OnlineFlag f = gated.update(S(u[t]), S(y[t]));
    plain.update(S(u[t]), S(y[t]));
    if (t == 2000) CHECK(f == OnlineFlag::glitch);
    if (t == 2003) {
      INFO("parameter moves over the glitch: gated " << (gated.theta() - before_g).norm() << ", plain "
                                                     << (plain.theta() - before_p).norm());
      CHECK((gated.theta() - before_g).norm() < S(0.05));
      CHECK((plain.theta() - before_p).norm() > S(0.5));
    }
  }
  CHECK(gated.counts().glitches == 1);
  CHECK(double(gated.last_good().dc_gain()) == Approx(2.5).epsilon(0.03));
  // A lasting change of the plant (B doubles at 2500): its first glitch_max_run = 3 large
  // errors are rejected, the fourth is let in and the scale restarts from it.
  std::vector<double> y2 = y;
  const auto e2 = white(n, 0.05, 73);
  for (std::size_t t = 2500; t < n; ++t)
    y2[t] = -plant_a[0] * y2[t - 1] - plant_a[1] * y2[t - 2] + 2 * (plant_b[0] * u[t - 1] + plant_b[1] * u[t - 2]) + e2[t];
  auto tracking = made(Arx<S>::make(p));
  int glitches = 0;
  for (std::size_t t = 0; t < n; ++t) glitches += tracking.update(S(u[t]), S(y2[t])) == OnlineFlag::glitch ? 1 : 0;
  INFO("glitches " << glitches);
  CHECK(glitches <= 1 + 3 + 3);  // the spike, the change's first run, and at most one more run
  CHECK(double(tracking.last_good().dc_gain()) == Approx(5.0).epsilon(0.03));
}

TEMPLATE_TEST_CASE("OnlineArx update never allocates", "[ident][online_arx]", float, double) {
#if MAGCTL_TEST_COUNT_MALLOC
  using S = TestType;
  auto p = settings<S>(0.99);
  p.glitch_gate = S(6);
  auto est = made(Arx<S>::make(p));
  Gaussian g(81);
  start_counting_allocations();
  S acc = 0;
  for (int t = 0; t < 3000; ++t) {
    // excited, then unexcited (frozen), with bad samples and an unstable-looking stretch
    const bool quiet = (t / 500) % 3 == 1;
    const S u = quiet ? S(0) : S(g());
    S y = S(g());
    if (t % 97 == 0) y = std::numeric_limits<S>::quiet_NaN();
    est.update(u, y);
    acc += est.last_good().dc_gain() + est.covariance_trace();
  }
  const auto cov = est.covariance();
  est.reset();
  CHECK(stop_counting_allocations() == 0);
  CHECK(is_finite(acc));
  CHECK(is_finite(cov));
#else
  SUCCEED("allocation counting is disabled under AddressSanitizer");
#endif
}

TEMPLATE_TEST_CASE("The closed-form root tests agree with the roots themselves", "[ident][online_arx]", float, double) {
  using S = TestType;
  // Degree 1 and 2 (Jury's conditions) against the closed-form roots, on a grid that crosses
  // the circle of radius r; degree 3 goes to Schur–Cohn, checked against Eigen's roots.
  int disagree = 0, total = 0;
  for (double r : {1.0, 0.9}) {
    for (double c1 = -2.5; c1 <= 2.5; c1 += 0.0625) {
      const bool one = ident::detail::roots_inside(std::array<S, 2>{S(1), S(c1)}, S(r));
      disagree += one != (std::abs(c1) < r);
      ++total;
      for (double c2 = -1.5; c2 <= 1.5; c2 += 0.0625) {
        const double rho = largest_root(c1, c2);
        if (std::abs(rho - r) < 1e-6) continue;  // on the circle: either answer is right
        for (double lead : {1.0, -2.0}) {
          const bool two = ident::detail::roots_inside(std::array<S, 3>{S(lead), S(lead * c1), S(lead * c2)}, S(r));
          disagree += two != (rho < r);
          ++total;
        }
      }
    }
  }
  Gaussian g(91);
  for (int k = 0; k < 2000; ++k) {
    Eigen::Matrix3d comp = Eigen::Matrix3d::Zero();
    const double c1 = 1.5 * g(), c2 = 1.5 * g(), c3 = 0.8 * g();
    comp << -c1, -c2, -c3, 1, 0, 0, 0, 1, 0;
    const double rho = comp.eigenvalues().cwiseAbs().maxCoeff();
    if (std::abs(rho - 1) < 1e-4) continue;
    disagree += ident::detail::roots_inside(std::array<S, 4>{S(1), S(c1), S(c2), S(c3)}, S(1)) != (rho < 1);
    ++total;
  }
  INFO(disagree << " of " << total << " disagree");
  CHECK(disagree == 0);
  CHECK(!ident::detail::roots_inside(std::array<S, 3>{S(1), std::numeric_limits<S>::quiet_NaN(), S(0)}, S(1)));
}

TEMPLATE_TEST_CASE("OnlineArx of third order, nb = 1, nk = 3 (the Schur–Cohn path)", "[ident][online_arx]", float, double) {
  using S = TestType;
  // A = (1 − 0.5 q⁻¹)(1 − 0.4 q⁻¹ + 0.3 q⁻²) = 1 − 0.9 q⁻¹ + 0.5 q⁻² − 0.15 q⁻³, B = 2, nk = 3.
  const std::vector<double> a{-0.9, 0.5, -0.15}, b{2.0};
  const std::size_t n = 8000;
  const auto u = white(n, 1.0, 95);
  const auto y = simulate_arx(u, a, b, 3, 0.0, white(n, 0.05, 96));
  OnlineArxParams<S> p = settings<S>(0.995);
  p.nk = 3;
  p.stability_margin = S(0.05);
  auto est = made(OnlineArx<S, 3, 1>::make(p));
  for (std::size_t t = 0; t < n; ++t) {
    const OnlineFlag f = est.update(S(u[t]), S(y[t]));
    if (t < 3) CHECK(f == OnlineFlag::filling);  // max(na, nk + nb − 1) = 3 samples of history
  }
  const auto& m = est.last_good();
  CHECK(m.nk == 3);
  for (int i = 0; i < 3; ++i) CHECK(std::abs(double(m.a[std::size_t(i + 1)]) - a[std::size_t(i)]) < 0.02);
  CHECK(std::abs(double(m.b[0]) - 2.0) < 0.02);
  CHECK(est.counts().projected == 0);
}

namespace {

constexpr double ja_sample_time = 1.0 / 4000.0;

/// The Terfenol-D preset that warms through an ambient step 20 → 50 °C at `step_time` with a
/// thermal time constant of 1 s (C_th = 0.2 J/K instead of 40: the same law, 200× faster, so
/// that the test runs in seconds), no self-heating (the temperature is the closed form).
sim::ThermalActuatorParams<double> warming(double ambient, double step_time) {
  sim::ThermalActuatorParams<double> p{};
  p.actuator = sim::terfenol_actuator(ja_sample_time);
  p.thermal.coil_resistance = 0;
  p.thermal.heat_capacity = 0.2;
  p.thermal.ambient_temperature = ambient;
  p.thermal.initial_temperature = ambient;
  if (step_time >= 0) {
    p.thermal.ambient_steps[0] = {step_time, 50.0};
    p.thermal.ambient_step_count = 1;
  }
  return p;
}

/// The DC gain of the batch ARX(2, 2, nk = 1) fit (ident/arx.hpp) of the increments Δy, Δu of
/// `u` through a fresh actuator with `p` (samples [from, to) of the record).
double batch_gain(const sim::ThermalActuatorParams<double>& p, const std::vector<double>& u, std::size_t from,
                  std::size_t to, std::uint64_t seed) {
  auto plant = made(sim::ThermalActuator<double>::make(p));
  Gaussian noise(seed);
  std::vector<double> du, dy;
  double u_prev = 0, y_prev = 0;
  for (std::size_t k = 0; k < to; ++k) {
    const double y = plant.step(u[k]) + 0.05 * noise();
    if (k >= from) {
      du.push_back(u[k] - u_prev);
      dy.push_back(y - y_prev);
    }
    u_prev = u[k];
    y_prev = y;
  }
  auto fit = made(fit_arx<double>(du, dy, ArxOrders{2, 2, 1, false}));
  const auto& th = fit.theta;
  return (th[2] + th[3]) / (1 + th[0] + th[1]);
}

}  // namespace

TEMPLATE_TEST_CASE("OnlineArx follows the warming Terfenol-D actuator's gain to the batch fit at each temperature",
                   "[ident][online_arx]", float, double) {
  using S = TestType;
  // The actuator of sim/thermal_actuator.hpp loses ≈ 9 % of its gain from 20 to 50 °C
  // (docs/plants.md) while its rest point moves by ≈ 32 µm. The estimator sees increments
  // Δu, Δy (A(q)Δy = B(q)Δu: the same A and B, the drifting offset removed) of a command of
  // random levels in ±3 V held for 10 ms (40 samples): large-signal steps, as the 50 Hz, 3 V
  // sine whose gain docs/plants.md tabulates (white noise at 4 kHz would see only the
  // reversible small-signal response, which warming does not lower). The oracle at each temperature is the batch least-squares ARX fit of an actuator
  // held there, driven by the same command (the same local linear model, fitted offline).
  const std::size_t n_cold = 60000, n = 180000;  // the ambient steps at 15 s; θ = 50 − 30 e^{−(t−15)/1 s}
  Gaussian g(97);
  std::vector<double> u(n);
  for (std::size_t k = 0; k < n; ++k) u[k] = k % 40 == 0 ? std::clamp(1.5 * g(), -3.0, 3.0) : u[k - (k > 0 ? 1 : 0)];
  const double g20 = batch_gain(warming(20, -1), u, 10000, n_cold, 98);
  const double g50 = batch_gain(warming(50, -1), u, n - 50000, n, 99);
  // A hysteretic plant has no single linear model: the batch fits of 20000-sample windows (the
  // estimator's memory 1/(1 − λ)) at 20 °C spread about g20. That spread, not the noise, sets
  // the tolerance.
  double spread = 0;
  for (std::size_t from = 10000; from + 20000 <= n_cold; from += 10000)
    spread = std::max(spread, std::abs(batch_gain(warming(20, -1), u, from, from + 20000, 98) - g20));
  INFO("batch gains: " << g20 << " at 20 degC, " << g50 << " at 50 degC; spread of 20000-sample windows " << spread);
  REQUIRE(g50 < 0.93 * g20);  // the drift is there to follow (docs/plants.md: gain ratio 0.906 at 50 °C)
  REQUIRE(spread < 0.6 * (g20 - g50));
  auto plant = made(sim::ThermalActuator<double>::make(warming(20, double(n_cold) * ja_sample_time)));
  auto p = settings<S>(0.99995);  // a memory of ≈ 20000 samples, 500 command levels
  p.excitation_forgetting = S(0.999);
  p.min_input_power = S(0.02);  // mean Δu² ≈ 2 · 1.5² / 40 = 0.11
  auto est = made(Arx<S>::make(p));
  Gaussian noise(98);
  double u_prev = 0, y_prev = 0, at_cold = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double y = plant.step(u[k]) + 0.05 * noise();
    est.update(S(u[k] - u_prev), S(y - y_prev));
    u_prev = u[k];
    y_prev = y;
    if (k == n_cold - 1) at_cold = double(est.last_good().dc_gain());
  }
  const double at_warm = double(est.last_good().dc_gain());
  INFO("online gains: " << at_cold << " before the ambient step, " << at_warm << " at the end (rod at "
                        << plant.temperature() << " degC)");
  CHECK(std::abs(at_cold - g20) < 1.5 * spread);
  CHECK(std::abs(at_warm - g50) < 1.5 * spread);
  CHECK(at_cold - at_warm > 0.5 * (g20 - g50));
  CHECK(est.counts().frozen < std::int64_t(n / 100));  // the window's gaps between sparse Δu
}
