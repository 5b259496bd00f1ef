#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Dense>

#include "magctl/core/concepts.hpp"
#include "magctl/ident/online_pi.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

static_assert(Estimator<OnlinePi<double, 4>>);
static_assert(Estimator<OnlinePi<float, 2, false>>);

namespace {

constexpr int n_plays = 4;
constexpr std::array<double, n_plays> thresholds{0.5, 1.0, 1.5, 2.0};

template <class S>
using Pi = OnlinePi<S, n_plays>;
using LV = Eigen::Matrix<long double, n_plays + 2, 1>;
using LM = Eigen::Matrix<long double, n_plays + 2, n_plays + 2>;

/// The reference operator (sim/prandtl_ishlinskii.hpp) with weights p0 and p.
template <class S>
sim::PrandtlIshlinskii<S, n_plays> reference(double p0, const std::array<double, n_plays>& p) {
  sim::PrandtlIshlinskiiParams<S, n_plays> q;
  for (int j = 0; j < n_plays; ++j) {
    q.thresholds[std::size_t(j)] = S(thresholds[std::size_t(j)]);
    q.weights[std::size_t(j)] = S(p[std::size_t(j)]);
  }
  q.operators = n_plays;
  q.linear_weight = S(p0);
  return made(sim::PrandtlIshlinskii<S, n_plays>::make(q));
}

template <class S>
OnlinePiParams<S, n_plays> settings(double lambda) {
  OnlinePiParams<S, n_plays> p;
  for (int j = 0; j < n_plays; ++j) p.thresholds[std::size_t(j)] = S(thresholds[std::size_t(j)]);
  p.rls = {S(lambda), S(1e4), S(1)};
  p.excitation_forgetting = S(0.995);
  p.min_input_power = S(0.05);
  p.min_excitation = S(2e-3);  // λ_min of the correlation under this input: 0.017 … 0.047
  return p;
}

/// A coloured input that reverses at every amplitude: AR(1), v = 0.95 v + 0.3 n (std 0.96),
/// so the largest threshold, 2, is about 2 standard deviations.
struct Input {
  explicit Input(std::uint64_t seed) : g(seed) {}
  double next() { return v = 0.95 * v + 0.3 * g(); }
  Gaussian g;
  double v = 0;
};

/// The regressor [w, z_1 … z_N, 1] from the reference operator's play states.
template <class S>
LV reference_regressor(double v, const sim::PrandtlIshlinskii<S, n_plays>& pi) {
  LV phi;
  phi[0] = (long double)S(v);
  for (int j = 0; j < n_plays; ++j) phi[j + 1] = (long double)pi.play_states()[std::size_t(j)];
  phi[n_plays + 1] = 1;
  return phi;
}

/// Constrained least squares by enumeration: min θᵀHθ − 2gᵀθ s.t. θ_0 ≥ l0, θ_j ≥ 0 (j = 1 … N),
/// the offset free; the KKT point over all 2^(N+1) active sets (long double).
LV constrained_minimiser(const LM& h, const LV& g, long double l0) {
  constexpr int C = n_plays + 1, P = n_plays + 2;
  for (int mask = 0; mask < (1 << C); ++mask) {
    LV th = LV::Zero();
    std::vector<int> free, act;
    for (int i = 0; i < P; ++i) {
      if (i < C && (mask >> i & 1)) {
        act.push_back(i);
        th[i] = i == 0 ? l0 : 0;
      } else {
        free.push_back(i);
      }
    }
    const int f = int(free.size());
    Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> hf(f, f);
    Eigen::Matrix<long double, Eigen::Dynamic, 1> rhs(f);
    for (int a = 0; a < f; ++a) {
      rhs[a] = g[free[std::size_t(a)]];
      for (int i : act) rhs[a] -= h(free[std::size_t(a)], i) * th[i];
      for (int b = 0; b < f; ++b) hf(a, b) = h(free[std::size_t(a)], free[std::size_t(b)]);
    }
    const Eigen::Matrix<long double, Eigen::Dynamic, 1> x = hf.ldlt().solve(rhs);
    for (int a = 0; a < f; ++a) th[free[std::size_t(a)]] = x[a];
    bool ok = true;
    for (int i = 0; i < C; ++i) ok = ok && th[i] >= (i == 0 ? l0 : 0) - 1e-15L;
    const LV grad = h * th - g;  // multipliers of the active bounds: ≥ 0
    for (int i : act) ok = ok && grad[i] >= -1e-12L * (1 + g.cwiseAbs().maxCoeff());
    if (ok) return th;
  }
  return LV::Constant(std::numeric_limits<long double>::quiet_NaN());
}

}  // namespace

TEMPLATE_TEST_CASE("OnlinePi refuses invalid settings", "[ident][online_pi][bad-input]", float, double) {
  using S = TestType;
  auto bad = [](auto edit, const char* name) {
    auto p = settings<S>(0.999);
    edit(p);
    auto r = Pi<S>::make(p);
    INFO(name);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), name));
  };
  bad([](auto& p) { p.thresholds[0] = S(0); }, "thresholds[0]");
  bad([](auto& p) { p.thresholds[2] = S(0.9); }, "strictly ascending");
  bad([](auto& p) { p.input_offset = std::numeric_limits<S>::quiet_NaN(); }, "input_offset");
  bad([](auto& p) { p.rls.initial_covariance = S(-1); }, "initial covariance");
  bad([](auto& p) { p.excitation_forgetting = S(0); }, "excitation_forgetting");
  bad([](auto& p) { p.min_input_power = S(-1); }, "min_input_power");
  bad([](auto& p) { p.min_excitation = S(2); }, "min_excitation");
  bad([](auto& p) { p.min_linear_weight = S(0); }, "min_linear_weight");
  bad([](auto& p) { p.max_abs_input = S(0); }, "max_abs_input");
  bad([](auto& p) { p.max_abs_output = S(-1); }, "max_abs_output");
  bad([](auto& p) { p.glitch_gate = S(-1); }, "glitch_gate");
  bad([](auto& p) { p.glitch_max_run = -2; }, "glitch_max_run");
  bad([](auto& p) { p.warmup = -1; }, "warmup");
  Vec<S, n_plays + 2> theta0 = Vec<S, n_plays + 2>::Zero();
  theta0[0] = S(1);
  theta0[2] = S(-0.1);
  auto r = Pi<S>::make(settings<S>(0.999), theta0);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "theta0[2]"));
  CHECK(Pi<S>::make(settings<S>(0.999)).ok());
}

TEMPLATE_TEST_CASE("OnlinePi's plays are sim's, and it recovers a known PI's weights within the standard errors",
                   "[ident][online_pi]", float, double) {
  using S = TestType;
  // y = PI[v] + e, the PI of sim/prandtl_ishlinskii.hpp; λ = 1, so the estimate is regularised
  // least squares on all rows and its error the batch one's, σ √[(ΦᵀΦ)⁻¹]_ii, with Φ built
  // here from the reference operator's play states (long double). 5 standard errors.
  const double p0 = 1.0;
  const std::array<double, n_plays> p{0.8, 0.5, 0.3, 0.2};
  auto truth = reference<S>(p0, p);
  auto est = made(Pi<S>::make(settings<S>(1.0)));
  Input in(101);
  Gaussian noise(102);
  const double sigma = 0.01;
  const int n = 20000;
  LM info = LM::Zero();
  bool same_plays = true;
  for (int k = 0; k < n; ++k) {
    const double v = in.next();
    const double y = double(truth.step(S(v))) + sigma * noise();
    est.update(S(v), S(y));
    for (int j = 0; j < n_plays; ++j) same_plays = same_plays && est.regressor()[j + 1] == truth.play_states()[std::size_t(j)];
    const LV phi = reference_regressor<S>(v, truth);
    info += phi * phi.transpose();
  }
  CHECK(same_plays);  // bit for bit: the same operator
  const LM cov = info.inverse();
  const std::array<double, n_plays + 2> want{p0, p[0], p[1], p[2], p[3], 0.0};
  for (int i = 0; i < n_plays + 2; ++i) {
    const double se = sigma * std::sqrt(double(cov(i, i)));
    INFO("parameter " << i << ": estimate " << est.last_good()[i] << ", truth " << want[std::size_t(i)]
                      << ", standard error " << se);
    CHECK(std::abs(double(est.last_good()[i]) - want[std::size_t(i)]) < 5 * se + tol<S>(1e-12, 2e-3));
  }
  CHECK(est.counts().frozen < 50);  // only while the window fills
  CHECK(est.faults() == Fault::none);
  CHECK(est.projection_fallbacks() == 0);
  // The published weights give an invertible operator.
  sim::PrandtlIshlinskiiParams<S, n_plays> q;
  for (int j = 0; j < n_plays; ++j) {
    q.thresholds[std::size_t(j)] = S(thresholds[std::size_t(j)]);
    q.weights[std::size_t(j)] = est.weight(j);
  }
  q.operators = n_plays;
  q.linear_weight = est.linear_weight();
  CHECK(sim::PrandtlIshlinskiiInverse<S, n_plays>::make(q).ok());
}

TEMPLATE_TEST_CASE("OnlinePi weights stay >= 0 at every sample: the projection is the constrained least squares",
                   "[ident][online_pi]", float, double) {
  using S = TestType;
  // Two true weights are 0 and the noise is large (σ = 0.2 against a 1-unit output), so the
  // unconstrained estimate of those weights is negative about half the time.
  const double p0 = 1.0;
  const std::array<double, n_plays> p{0.8, 0.0, 0.0, 0.2};
  auto truth = reference<S>(p0, p);
  auto prm = settings<S>(1.0);
  prm.warmup = 0;
  auto est = made(Pi<S>::make(prm));
  Input in(201);
  Gaussian noise(202);
  const double sigma = 0.2;
  const long double delta = 1e4L;
  // The criterion of λ = 1 written out: Σ (y − φᵀθ)² + (θ − θ0)ᵀ(θ − θ0)/δ = θᵀHθ − 2gᵀθ + const.
  LM h = LM::Identity() / delta;
  LV g = LV::Zero();
  g[0] = 1.0L / delta;  // θ0 = (1, 0, …)
  int raw_negative = 0, below = 0, checked = 0;
  double worst = 0;
  for (int k = 0; k < 6000; ++k) {
    const double v = in.next();
    const double y = double(truth.step(S(v))) + sigma * noise();
    const OnlineFlag f = est.update(S(v), S(y));
    if (has(f, OnlineFlag::updated)) {
      const LV phi = reference_regressor<S>(v, truth);
      h += phi * phi.transpose();
      g += phi * (long double)S(y);
    }
    const auto& pub = est.last_good();
    below += pub[0] < prm.min_linear_weight ? 1 : 0;
    for (int j = 1; j <= n_plays; ++j) below += pub[j] < S(0) ? 1 : 0;
    bool neg = false;
    for (int j = 1; j <= n_plays; ++j) neg = neg || est.theta()[j] < S(0);
    raw_negative += neg ? 1 : 0;
    if (k >= 500 && k % 250 == 0) {  // against the enumerated constrained minimiser
      const LV exact = constrained_minimiser(h, g, (long double)prm.min_linear_weight);
      ++checked;
      for (int i = 0; i < n_plays + 2; ++i) worst = std::max(worst, std::abs(double(pub[i]) - double(exact[i])));
    }
  }
  INFO("unconstrained estimate with a negative weight in " << raw_negative << " of 6000 samples; largest distance "
                                                              "from the enumerated constrained minimiser "
                                                           << worst);
  CHECK(below == 0);
  CHECK(raw_negative > 1000);
  CHECK(est.counts().projected > 1000);
  CHECK(checked == 22);
  CHECK(worst < tol<S>(1e-7, 5e-3));
  CHECK(est.projection_fallbacks() == 0);
}

TEMPLATE_TEST_CASE("OnlinePi tracks a weight change at the rate lambda^m", "[ident][online_pi]", float, double) {
  using S = TestType;
  const double lambda = 0.995, sigma = 0.01;
  const std::array<double, n_plays> p1{0.8, 0.5, 0.3, 0.2}, p2{0.8, 0.8, 0.3, 0.2};
  auto before = reference<S>(1.0, p1);
  auto after = reference<S>(1.0, p2);  // the same plays (same input), other weights
  auto est = made(Pi<S>::make(settings<S>(lambda)));
  Input in(301);
  Gaussian noise(302);
  const int n0 = 5000;
  // Noise band of weight 2: σ² (1 − λ)/(1 + λ) [R⁻¹]_22 (R = E φφᵀ over the first part).
  LM r = LM::Zero();
  // After the change the old data weigh λ^m: error ≤ 3 λ^m |Δp| + 4 sd; below 0.01 + 4 sd from
  const int m_star = int(std::ceil(std::log(0.01 / (3 * 0.3)) / std::log(lambda)));
  CHECK(m_star == 898);
  double sd = 0, err_10 = 0, err_star = 0;
  for (int k = 0; k < n0 + 2 * m_star; ++k) {
    const double v = in.next();
    const double y1 = double(before.step(S(v))), y2 = double(after.step(S(v)));
    const double y = (k < n0 ? y1 : y2) + sigma * noise();
    est.update(S(v), S(y));
    if (k < n0) {
      const LV phi = reference_regressor<S>(v, before);
      r += phi * phi.transpose() / n0;
    }
    if (k == n0 - 1) {
      sd = sigma * std::sqrt((1 - lambda) / (1 + lambda) * double(r.inverse()(2, 2)));
      CHECK(std::abs(double(est.weight(1)) - 0.5) < 0.01 + 4 * sd);
    }
    if (k >= n0) {
      const int m = k - n0 + 1;
      const double err = std::abs(double(est.weight(1)) - 0.8);
      if (m == 10) err_10 = err;
      if (m == m_star) err_star = err;
      if (m == 100 || m == 300 || m == m_star || m == 2 * m_star) {
        INFO("m = " << m << ": |p_2 error| " << err << ", noise band 4 sd = " << 4 * sd);
        CHECK(err <= 3 * std::pow(lambda, m) * 0.3 + 4 * sd);
      }
    }
  }
  INFO("error at m = 10: " << err_10 << ", at m*: " << err_star);
  CHECK(err_10 > 0.15);
  CHECK(err_star < 0.01 + 4 * sd);
}

TEMPLATE_TEST_CASE("OnlinePi freezes on a constant input, skips bad samples and rejects glitches",
                   "[ident][online_pi][bad-input]", float, double) {
  using S = TestType;
  const std::array<double, n_plays> p{0.8, 0.5, 0.3, 0.2};
  auto truth = reference<S>(1.0, p);
  auto twin = reference<S>(1.0, p);  // stepped with the valid inputs only
  auto prm = settings<S>(0.999);
  prm.glitch_gate = S(8);
  auto est = made(Pi<S>::make(prm));
  Input in(401);
  Gaussian noise(402);
  for (int k = 0; k < 5000; ++k) {
    const double v = in.next();
    est.update(S(v), truth.step(S(v)) + S(0.01 * noise()));
    twin.step(S(v));
  }
  REQUIRE(est.excited());
  // excitation() against an eigenvalue solver on the same window.
  {
    const Eigen::MatrixXd r = est.information().template cast<double>();
    const Eigen::VectorXd d = r.diagonal().cwiseSqrt().cwiseInverse();
    const Eigen::MatrixXd c = d.asDiagonal() * r * d.asDiagonal();
    const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(c).eigenvalues()[0];
    INFO("lambda_min of the correlation matrix " << lmin);
    CHECK(double(est.excitation()) == Approx(lmin).epsilon(tol<S>(1e-6, 1e-3)));
    CHECK(lmin > 0.01);
  }
  // A held command (the loop at rest): the plays stop, the window loses its rank.
  const auto theta_before = est.theta();
  std::int64_t frozen = 0;
  Vec<S, n_plays + 2> theta = theta_before;
  Mat<S, n_plays + 2, n_plays + 2> cov = est.covariance();
  for (int k = 0; k < 200000; ++k) {
    const S v = S(0.3);
    const OnlineFlag f = est.update(v, truth.step(v) + S(0.01 * noise()));
    twin.step(v);
    if (k == 19999) {
      theta = est.theta();
      cov = est.covariance();
    }
    if (k >= 20000) frozen += f == OnlineFlag::frozen ? 1 : 0;
  }
  CHECK(frozen == 180000);
  CHECK(est.theta() == theta);
  CHECK(est.covariance() == cov);
  CHECK(est.covariance_trace() <= est.covariance_trace_bound());
  // Bad samples: a bad command leaves the plays alone; a bad measurement with a good command
  // moves the plays (the actuator did receive it) but not the estimate.
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S huge = S(1e308);  // finite in double, beyond the range gate; inf in float
  const auto plays = est.play_states();
  CHECK(est.update(nan, S(1)) == OnlineFlag::skipped);
  CHECK(est.update(huge, S(1)) == OnlineFlag::skipped);
  CHECK(est.update(std::numeric_limits<S>::max(), S(1)) == OnlineFlag::skipped);  // finite, out of range
  CHECK(est.play_states() == plays);
  CHECK(est.update(S(1.7), nan) == OnlineFlag::skipped);
  twin.step(S(1.7));
  CHECK(est.update(S(-0.4), huge) == OnlineFlag::skipped);
  twin.step(S(-0.4));
  CHECK(est.update(S(0.2), std::numeric_limits<S>::infinity()) == OnlineFlag::skipped);
  twin.step(S(0.2));
  for (int j = 0; j < n_plays; ++j) CHECK(est.play_states()[std::size_t(j)] == twin.play_states()[std::size_t(j)]);
  CHECK(est.theta() == theta);
  CHECK(has(est.faults(), Fault::non_finite_input));
  CHECK(has(est.faults(), Fault::out_of_range));
  CHECK(est.counts().skipped == 6);
  // Excitation again, with a glitch of 100 σ at one sample.
  for (int k = 0; k < 5000; ++k) {
    const double v = in.next();
    S y = truth.step(S(v)) + S(0.01 * noise());
    if (k == 3000) y += S(1);
    const OnlineFlag f = est.update(S(v), y);
    if (k == 3000) CHECK(f == OnlineFlag::glitch);
  }
  CHECK(est.counts().glitches == 1);
  for (int j = 0; j < n_plays; ++j) CHECK(double(est.weight(j)) == Approx(p[std::size_t(j)]).margin(0.02));
  est.reset();
  CHECK(est.counts().samples == 0);
  CHECK(est.faults() == Fault::none);
  CHECK(est.last_good()[0] == S(1));
}

TEMPLATE_TEST_CASE("OnlinePi update never allocates", "[ident][online_pi]", float, double) {
#if MAGCTL_TEST_COUNT_MALLOC
  using S = TestType;
  auto prm = settings<S>(0.999);
  prm.glitch_gate = S(6);
  auto est = made(Pi<S>::make(prm));
  auto truth = reference<S>(1.0, {0.8, 0.0, 0.0, 0.2});
  Input in(501);
  Gaussian noise(502);
  start_counting_allocations();
  S acc = 0;
  for (int k = 0; k < 4000; ++k) {
    const bool quiet = (k / 500) % 3 == 2;
    const S v = quiet ? S(0.1) : S(in.next());
    S y = truth.step(v) + S(0.3 * noise());  // noisy: the projection runs
    if (k % 101 == 0) y = std::numeric_limits<S>::quiet_NaN();
    est.update(v, y);
    acc += est.last_good().sum();
  }
  est.reset();
  CHECK(stop_counting_allocations() == 0);
  CHECK(is_finite(acc));
#else
  SUCCEED("allocation counting is disabled under AddressSanitizer");
#endif
}
