#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Dense>

#include "magctl/core/concepts.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/ident/rls.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

static_assert(Estimator<RecursiveLeastSquares<double, 6>>);
static_assert(Estimator<RecursiveLeastSquares<float, 1>>);
static_assert(Estimator<RecursiveLeastSquares<double, 3, SquareRootForm>>);
static_assert(Estimator<RecursiveLeastSquares<float, 3, CovarianceForm>>);
static_assert(std::is_same_v<RecursiveLeastSquares<float, 2>::form_type, SquareRootForm>);
static_assert(std::is_same_v<RecursiveLeastSquares<double, 2>::form_type, CovarianceForm>);

namespace {

/// A scalar and a form: the cases the form-generic tests run over.
template <class S, class F>
struct Case {
  using scalar = S;
  using form = F;
};
using FloatDefault = Case<float, SquareRootForm>;
using DoubleDefault = Case<double, CovarianceForm>;
using DoubleSquareRoot = Case<double, SquareRootForm>;
using FloatCovariance = Case<float, CovarianceForm>;

/// A cheap source of FIR regressors: the last P samples of a white input.
template <class S, int P>
struct WhiteRegressor {
  explicit WhiteRegressor(unsigned seed) : gen(seed) { phi.setZero(); }
  const Vec<S, P>& next() {
    for (int i = P - 1; i > 0; --i) phi[i] = phi[i - 1];
    phi[0] = S(nd(gen));
    return phi;
  }
  std::mt19937_64 gen;
  std::normal_distribution<double> nd{0.0, 1.0};
  Vec<S, P> phi;
};

template <class S, int P, class F>
void check_spd(const RecursiveLeastSquares<S, P, F>& rls) {
  using M = Mat<S, P, P>;
  const M p = rls.covariance();
  CHECK(is_finite(p));
  CHECK((p - p.transpose()).cwiseAbs().maxCoeff() <= S(4) * std::numeric_limits<S>::epsilon() * p.cwiseAbs().maxCoeff());
  // Cholesky in S succeeds (P numerically positive definite), with a positive diagonal, and
  // reproduces P.
  Eigen::LLT<M> llt(p);
  REQUIRE(llt.info() == Eigen::Success);
  const M l = llt.matrixL();
  CHECK(l.diagonal().minCoeff() > S(0));
  CHECK((l * l.transpose() - p).cwiseAbs().maxCoeff() <= S(64) * std::numeric_limits<S>::epsilon() * p.cwiseAbs().maxCoeff());
}

}  // namespace

TEMPLATE_TEST_CASE("RLS refuses invalid settings at construction", "[ident][rls][bad-input]", float, double) {
  using S = TestType;
  using Rls = RecursiveLeastSquares<S, 3>;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  for (S lambda : {S(0), S(-0.5), S(1.0001), nan, inf}) {
    auto r = Rls::make({lambda, S(100), S(1)});
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(r.error(), "lambda"));
  }
  for (S delta : {S(0), S(-1), nan, inf, std::numeric_limits<S>::max()}) {
    auto r = Rls::make({S(0.99), delta, S(1)});
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(r.error(), "delta"));
  }
  for (S limit : {S(0.5), S(0), nan}) {
    auto r = Rls::make({S(0.99), S(100), limit});
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "trace_limit"));
  }
  Vec<S, 3> bad_theta(S(0), nan, S(1));
  CHECK(Rls::make({}, bad_theta).error().code == ErrorCode::non_finite);
  CHECK(Rls::make({S(1), S(1e-3), inf}).ok());  // no trace bound at all is allowed
  CHECK(Rls::make({S(1e-3), S(1), S(1)}).ok());
}

TEMPLATE_TEST_CASE("With lambda = 1 RLS is regularised least squares, and batch LS for large delta",
                   "[ident][rls]", FloatDefault, DoubleDefault, DoubleSquareRoot) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  constexpr int P = 4;
  const S delta = S(1e6);
  auto rls = RecursiveLeastSquares<S, P, F>::make({S(1), delta, S(1)}).value();
  WhiteRegressor<S, P> reg(31);
  std::mt19937_64 gen(32);
  std::normal_distribution<double> noise(0.0, 0.1);
  const Vec<S, P> truth(S(0.8), S(-0.3), S(1.5), S(0.05));
  const int n = 2000;
  Eigen::MatrixXd phis(n, P);
  Eigen::VectorXd ys(n);
  for (int t = 0; t < n; ++t) {
    const Vec<S, P> phi = reg.next();
    const S y = S(phi.dot(truth) + S(noise(gen)));
    rls.update(phi, y);
    phis.row(t) = phi.template cast<double>().transpose();
    ys[t] = double(y);
  }
  CHECK(rls.samples() == n);
  // Closed form: θ = (ΦᵀΦ + P0⁻¹)⁻¹ Φᵀy with θ0 = 0, P0 = δI (normal equations, long double).
  using ML = Eigen::Matrix<long double, P, P>;
  using VL = Eigen::Matrix<long double, P, 1>;
  ML a = ML::Identity() / (long double)delta;
  VL b = VL::Zero();
  for (int t = 0; t < n; ++t) {
    const VL phi = phis.row(t).transpose().cast<long double>();
    a += phi * phi.transpose();
    b += phi * (long double)ys[t];
  }
  const Eigen::PartialPivLU<ML> lu(a);
  const VL exact = lu.solve(b);
  const ML p_exact = lu.solve(ML::Identity());
  for (int i = 0; i < P; ++i) {
    CHECK(double(rls.theta()[i]) == Approx(double(exact[i])).epsilon(tol<S>(1e-9, 2e-3)));
    for (int j = 0; j < P; ++j)
      CHECK(double(rls.covariance()(i, j)) ==
            Approx(double(p_exact(i, j))).epsilon(tol<S>(1e-7, 2e-2)).margin(tol<S>(1e-12, 1e-6)));
  }
  // Against the batch QR fit of the same rows (an FIR regression on the same data).
  const Eigen::VectorXd batch = phis.colPivHouseholderQr().solve(ys);
  for (int i = 0; i < P; ++i) CHECK(double(rls.theta()[i]) == Approx(batch[i]).epsilon(tol<S>(1e-7, 2e-3)));
  check_spd(rls);
}

TEMPLATE_TEST_CASE("RLS with forgetting tracks a parameter jump at the rate lambda^m", "[ident][rls]", FloatDefault,
                   DoubleDefault, DoubleSquareRoot, FloatCovariance) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  constexpr int P = 3;
  const S lambda = S(0.99);
  auto rls = RecursiveLeastSquares<S, P, F>::make({lambda, S(100), S(1)}).value();
  auto frozen = RecursiveLeastSquares<S, P, F>::make({S(1), S(100), S(1)}).value();
  WhiteRegressor<S, P> reg(41);
  const Vec<S, P> before(S(1), S(-0.5), S(0.25));
  const Vec<S, P> after(S(0.2), S(0.6), S(-0.9));
  for (int t = 0; t < 3000; ++t) {
    const auto& phi = reg.next();
    rls.update(phi, phi.dot(before));
    frozen.update(phi, phi.dot(before));
  }
  CHECK((rls.theta() - before).norm() < S(tol<S>(1e-8, 1e-4)));
  // After the jump the exponentially weighted fit is θ(m) − θ₂ ≈ λ^m (θ₁ − θ₂) for stationary
  // regressors (old data carry weight λ^m of the total); factor 3 for the finite-window spread.
  const double jump = double((after - before).norm());
  for (int m = 1; m <= 800; ++m) {
    const auto& phi = reg.next();
    rls.update(phi, phi.dot(after));
    frozen.update(phi, phi.dot(after));
    if (m == 100 || m == 300 || m == 800) {
      const double err = double((rls.theta() - after).norm());
      const double bound = 3.0 * std::pow(double(lambda), m) * jump + tol<S>(1e-9, 1e-4);
      INFO("m = " << m << ": error " << err << ", bound " << bound);
      CHECK(err < bound);
    }
  }
  // Without forgetting the estimate is stuck near the data-weighted average: 3000 old rows
  // against 800 new ones leave ≈ 3000/3800 of the jump.
  CHECK(double((frozen.theta() - after).norm()) > 0.5 * jump);
  check_spd(rls);
}

TEMPLATE_TEST_CASE("The covariance stays symmetric positive definite over 10^7 updates", "[ident][rls][long]",
                   FloatDefault, DoubleDefault, DoubleSquareRoot) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  // ARX(2,3,3)+intercept regressors from a simulated plant, forgetting λ = 0.999, with a long
  // unexcited stretch (u = 0, no noise) every 10⁵ samples to provoke covariance wind-up: in
  // each stretch P shrinks along the one excited direction and grows to the trace bound in the
  // others, κ(P) ≈ 10⁷ (the covariance form in float loses definiteness there, hence the
  // square-root form is float's default). The default forms run 10⁷ updates, double's
  // square-root form 10⁶ (its float twin covers the long run). Under AddressSanitizer at -O0
  // every run is cut to 2·10⁶ updates to keep the suite's time; the regular build runs them all.
  constexpr int P = 6;
  constexpr bool full = MAGCTL_TEST_COUNT_MALLOC;
  const std::int64_t n = std::is_same_v<TestType, DoubleSquareRoot> ? 1'000'000 : (full ? 10'000'000 : 2'000'000);
  const S lambda = S(0.999);
  const S delta = S(100);
  auto rls = RecursiveLeastSquares<S, P, F>::make({lambda, delta, S(1)}).value();
  // A cheap white source (xorshift64, uniform with unit variance): 10⁷ normal draws would
  // dominate the run time under the sanitizers.
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  auto nd = [&state]() {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return S((double(state >> 11) * 0x1.0p-53 - 0.5) * 3.4641016151377544);  // √12
  };
  const Vec<S, P> truth(S(-1.5), S(0.7), S(1.0), S(0.5), S(-0.25), S(0.5));
  S y1 = 0, y2 = 0, u1 = 0, u2 = 0, u3 = 0, u4 = 0, u5 = 0;
  S max_trace = 0;
  for (std::int64_t t = 0; t < n; ++t) {
    const bool quiet = (t % 100'000) >= 80'000;  // 20 % of the time: no excitation at all
    const S u = quiet ? S(0) : nd();
    const S e = quiet ? S(0) : S(0.05) * nd();
    Vec<S, P> phi;
    phi << -y1, -y2, u3, u4, u5, S(1);
    const S y = phi.dot(truth) + e;
    rls.update(phi, y);
    max_trace = std::max(max_trace, rls.covariance_trace());
    y2 = y1;
    y1 = y;
    u5 = u4;
    u4 = u3;
    u3 = u2;
    u2 = u1;
    u1 = u;
  }
  CHECK(rls.samples() == n);
  CHECK(rls.faults() == Fault::none);
  check_spd(rls);
  // Wind-up guard: trace P ≤ trace_limit·p·δ/λ always.
  CHECK(max_trace <= S(1.0001) * S(P) * delta / lambda);
  // And the estimate is still right after the quiet stretch.
  for (int i = 0; i < P; ++i) CHECK(std::abs(double(rls.theta()[i] - truth[i])) < 0.02);
}

TEMPLATE_TEST_CASE("The trace bound stops covariance wind-up without excitation", "[ident][rls]", FloatDefault,
                   DoubleDefault, DoubleSquareRoot, FloatCovariance) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  constexpr int P = 2;
  const S lambda = S(0.95);
  auto guarded = RecursiveLeastSquares<S, P, F>::make({lambda, S(10), S(1)}).value();
  auto unguarded = RecursiveLeastSquares<S, P, F>::make({lambda, S(10), std::numeric_limits<S>::infinity()}).value();
  WhiteRegressor<S, P> reg(61);
  for (int t = 0; t < 500; ++t) {  // excite first: P shrinks well below δ
    const auto& phi = reg.next();
    guarded.update(phi, phi.sum());
    unguarded.update(phi, phi.sum());
  }
  const S settled = unguarded.covariance_trace();
  CHECK(settled < S(1));
  const Vec<S, P> zero = Vec<S, P>::Zero();
  for (int t = 0; t < 200; ++t) {  // then nothing: P grows by 1/λ per sample unless bounded
    guarded.update(zero, S(0));
    unguarded.update(zero, S(0));
  }
  CHECK(double(unguarded.covariance_trace()) == Approx(double(settled) * std::pow(1.0 / double(lambda), 200)).epsilon(1e-3));
  CHECK(guarded.covariance_trace() <= S(1.0001) * S(P) * S(10) / lambda);
  CHECK(guarded.covariance_trace() >= S(P) * S(10) * S(0.999));  // it grew up to the bound, not beyond
  check_spd(guarded);
  CHECK(guarded.theta().isApprox(Vec<S, P>::Ones(), S(tol<S>(1e-8, 1e-4))));
}

TEMPLATE_TEST_CASE("Non-finite data are skipped and flagged; reset restores the start", "[ident][rls][bad-input]",
                   FloatDefault, DoubleDefault, DoubleSquareRoot, FloatCovariance) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  constexpr int P = 2;
  const Vec<S, P> theta0(S(0.5), S(-0.5));
  auto rls = RecursiveLeastSquares<S, P, F>::make({S(0.98), S(50), S(1)}, theta0).value();
  rls.update(Vec<S, P>(S(1), S(2)), S(3));
  const auto theta = rls.theta();
  const auto cov = rls.covariance();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  CHECK(rls.update(Vec<S, P>(nan, S(1)), S(1)) == S(0));
  CHECK(rls.update(Vec<S, P>(S(1), S(1)), std::numeric_limits<S>::infinity()) == S(0));
  CHECK(has(rls.faults(), Fault::non_finite_input));
  CHECK(rls.theta() == theta);
  CHECK(rls.covariance() == cov);
  CHECK(rls.samples() == 1);
  // Overflowing φᵀPφ: flagged, nothing changes.
  const S huge = std::numeric_limits<S>::max() / S(4);
  rls.update(Vec<S, P>(huge, huge), S(0));
  CHECK(has(rls.faults(), Fault::ill_conditioned));
  CHECK(rls.theta() == theta);
  rls.reset();
  CHECK(rls.theta() == theta0);
  CHECK(rls.samples() == 0);
  CHECK(rls.faults() == Fault::none);
  CHECK(rls.covariance().isApprox(Mat<S, P, P>::Identity() * S(50)));
}

TEMPLATE_TEST_CASE("RLS update never allocates", "[ident][rls]", FloatDefault, DoubleDefault, DoubleSquareRoot,
                   FloatCovariance) {
#if MAGCTL_TEST_COUNT_MALLOC
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  auto rls = RecursiveLeastSquares<S, 6, F>::make({S(0.99), S(100), S(1)}).value();
  WhiteRegressor<S, 6> reg(71);
  start_counting_allocations();
  S acc = 0;
  for (int t = 0; t < 1000; ++t) acc += rls.update(reg.next(), S(1));
  const auto p = rls.covariance();
  const auto factor = rls.covariance_factor();
  rls.reset();
  CHECK(stop_counting_allocations() == 0);
  CHECK(is_finite(acc));
  CHECK(is_finite(p));
  CHECK(is_finite(factor));
  start_counting_allocations();
  std::vector<int> probe(3);  // the counter does count
  // Keep the probe's allocation: clang elides an unused new/delete pair (allowed since C++14).
  asm volatile("" : : "g"(probe.data()) : "memory");
  CHECK(stop_counting_allocations() > 0);
#else
  SUCCEED("allocation counting is disabled under AddressSanitizer");
#endif
}

namespace {

/// The recursion of the file comment written out in long double: the textbook covariance form,
/// forgetting while trace P(t−1) < trace_limit·p·δ, P symmetrised after every update.
template <int P>
struct TextbookRls {
  using V = Eigen::Matrix<long double, P, 1>;
  using M = Eigen::Matrix<long double, P, P>;
  long double lambda, max_trace;
  V theta = V::Zero();
  M p;
  TextbookRls(long double l, long double delta, long double limit) : lambda(l), max_trace(limit * P * delta) {
    p = M::Identity() * delta;
  }
  void update(const V& phi, long double y) {
    const long double lam = p.trace() < max_trace ? lambda : 1.0L;
    const V g = p * phi;
    const long double alpha = lam + phi.dot(g);
    theta += g * ((y - phi.dot(theta)) / alpha);
    p = (p - g * g.transpose() / alpha) / lam;
    p = ((p + p.transpose()) / 2).eval();
  }
};

/// Regressors with white, coloured, constant and zero stretches; y from a fixed θ plus noise.
template <class S, class F, int P>
void check_against_textbook(S lambda, S delta, S limit) {
  INFO("p = " << P << ", lambda = " << lambda << ", delta = " << delta << ", trace_limit = " << limit);
  auto rls = RecursiveLeastSquares<S, P, F>::make({lambda, delta, limit}).value();
  TextbookRls<P> ref(lambda, delta, limit);
  Gaussian g(500 + P);
  Vec<S, P> theta_true;
  for (int i = 0; i < P; ++i) theta_true[i] = S(0.3 * (i + 1) * (i % 2 ? -1 : 1));
  Vec<S, P> phi = Vec<S, P>::Zero();
  long double max_rel = 0, max_cov = 0;
  for (int t = 0; t < 3000; ++t) {
    const int stretch = (t / 250) % 4;  // white, coloured, constant (rank one), nothing
    if (stretch == 0) {
      for (int i = 0; i < P; ++i) phi[i] = S(g());
    } else if (stretch == 1) {
      for (int i = P - 1; i > 0; --i) phi[i] = phi[i - 1];
      phi[0] = S(0.9) * phi[0] + S(0.4 * g());
    } else if (stretch == 2) {
      phi.setConstant(S(0.7));
    } else {
      phi.setZero();
    }
    const S y = phi.dot(theta_true) + S(0.01 * g());
    rls.update(phi, y);
    ref.update(phi.template cast<long double>(), (long double)y);
    const long double scale = ref.p.cwiseAbs().maxCoeff();
    max_cov = std::max(max_cov, (rls.covariance().template cast<long double>() - ref.p).cwiseAbs().maxCoeff() / scale);
    const long double th = (rls.theta().template cast<long double>() - ref.theta).cwiseAbs().maxCoeff();
    max_rel = std::max(max_rel, th / (1 + ref.theta.cwiseAbs().maxCoeff()));
  }
  INFO("largest deviation from the long-double recursion: theta " << double(max_rel) << ", P " << double(max_cov)
                                                                   << " (relative to max |P|)");
  CHECK(rls.samples() == 3000);
  CHECK(rls.faults() == Fault::none);
  // Measured: θ within 3e-15 (double) and 1.1e-6 (float), P within 5e-13 and 6e-5.
  CHECK(double(max_rel) < (std::is_same_v<S, float> ? 1e-4 : 1e-12));
  CHECK(double(max_cov) < (std::is_same_v<S, float> ? 1e-3 : 1e-11));
  CHECK(double(rls.covariance_trace()) == Approx(double(ref.p.trace())).epsilon(tol<S>(1e-11, 1e-3)));
}

}  // namespace

TEMPLATE_TEST_CASE("Both forms follow the textbook recursion, forgetting paused by the trace bound", "[ident][rls]",
                   FloatDefault, DoubleDefault, DoubleSquareRoot, FloatCovariance) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  // p = 1, 5, 9: one register, a partly filled and a two-register column of the padded layout.
  check_against_textbook<S, F, 1>(S(0.98), S(10), S(1));
  check_against_textbook<S, F, 5>(S(0.98), S(10), S(1));
  check_against_textbook<S, F, 9>(S(0.99), S(100), S(2));
  check_against_textbook<S, F, 5>(S(1), S(100), S(1));  // no forgetting at all
}

TEMPLATE_TEST_CASE("covariance_factor S has S Sᵀ = P", "[ident][rls]", FloatDefault, DoubleDefault,
                   DoubleSquareRoot, FloatCovariance) {
  using S = typename TestType::scalar;
  using F = typename TestType::form;
  constexpr int P = 4;
  auto rls = RecursiveLeastSquares<S, P, F>::make({S(0.99), S(100), S(1)}).value();
  WhiteRegressor<S, P> reg(81);
  for (int t = 0; t < 500; ++t) rls.update(reg.next(), S(1));
  const Mat<S, P, P> p = rls.covariance();
  const Mat<S, P, P> f = rls.covariance_factor();
  CHECK(is_finite(f));
  CHECK((f * f.transpose() - p).cwiseAbs().maxCoeff() <= S(64) * std::numeric_limits<S>::epsilon() * p.cwiseAbs().maxCoeff());
  if constexpr (std::is_same_v<F, CovarianceForm>) CHECK(f.isLowerTriangular());
}
