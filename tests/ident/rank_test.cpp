// Rank deficiency across the estimators of ident/: fit_arx, StreamingArx and the least-squares
// start of fit_pem refuse a regressor whose numerical rank is below p (tolerance
// max(rows, p)·ε·σ_max of the equilibrated regressor, ident/detail/least_squares.hpp), and
// still fit every order the data do determine.
//
// The oracle is the dimension count of the signals. A sine of frequency ω satisfies
// u(t) − 2cos ω u(t−1) + u(t−2) = 0, so its lags span 2 dimensions; a constant adds 1 (and
// shares it with an intercept column); k sines of distinct frequencies span 2k. The output
// carries white equation noise, so its na lags add na independent directions. Hence
//
//     rank Φ = na + min(nb + i, 2k + max(c, i)),   p = na + nb + i
//
// for u = c·const + k sines (c ∈ {0, 1}) and i = 1 with an intercept column (the u lags and the
// intercept all lie in the span of the constant and the 2k sines and cosines): full rank iff
// nb ≤ 2k + max(c, i) − i. The boundary in nb is derived, not measured.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <string>
#include <vector>

#include "magctl/ident/arx.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/streaming_arx.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

const std::vector<double> a_true = {-1.5, 0.7};
const std::vector<double> b_true = {1.0, 0.5};
constexpr int nk_true = 1;

struct Excitation {
  const char* name;
  int sines;     // k
  int constant;  // c
};

std::vector<double> periodic_input(const Excitation& x, std::size_t n, double amplitude) {
  std::vector<double> u(n);
  for (std::size_t t = 0; t < n; ++t) {
    double v = x.constant != 0 ? 0.8 : 0.0;
    if (x.sines >= 1) v += std::sin(0.31 * double(t));
    if (x.sines >= 2) v += 0.6 * std::sin(1.7 * double(t) + 0.4);
    u[t] = amplitude * v;
  }
  return u;
}

/// rank Φ of the file comment.
int theoretical_rank(const Excitation& x, int na, int nb, bool intercept) {
  const int i = intercept ? 1 : 0;
  return na + std::min(nb + i, 2 * x.sines + std::max(x.constant, i));
}

/// Σ (y − φᵀθ)² and Σ y² over the regression rows, written out (the zero-model oracle).
template <class S>
std::pair<double, double> residual_and_zero_model(const std::vector<S>& u, const std::vector<S>& y,
                                                  const ArxOrders& o, const Eigen::Matrix<S, -1, 1>& th) {
  const long t0 = std::max<long>(o.na, o.nk + o.nb - 1);
  double rss = 0.0, yy = 0.0;
  for (long t = t0; t < long(y.size()); ++t) {
    double e = double(y[std::size_t(t)]);
    for (int i = 0; i < o.na; ++i) e += double(th[i]) * double(y[std::size_t(t - 1 - i)]);
    for (int k = 0; k < o.nb; ++k) e -= double(th[o.na + k]) * double(u[std::size_t(t - o.nk - k)]);
    if (o.intercept) e -= double(th[o.na + o.nb]);
    rss += e * e;
    yy += double(y[std::size_t(t)]) * double(y[std::size_t(t)]);
  }
  return {rss, yy};
}

template <class S>
void check_both_sides(const Excitation& x, std::size_t n, double amplitude, bool intercept) {
  const auto u = periodic_input(x, n, amplitude);
  const auto e = white(n, 0.1 * amplitude, 41 + n);
  const auto y = simulate_arx(u, a_true, b_true, nk_true, 0.0, e);
  const auto us = cast<S>(u), ys = cast<S>(y);
  // The largest nb the excitation determines: rank = p  ⇔  nb ≤ 2k + max(c, i) − i.
  const int i = intercept ? 1 : 0;
  const int nb_full = 2 * x.sines + std::max(x.constant, i) - i;
  for (const int nb : {nb_full, nb_full + 1}) {
    const ArxOrders o{2, nb, nk_true, intercept};
    const int p = 2 + nb + (intercept ? 1 : 0);
    const int rank = theoretical_rank(x, 2, nb, intercept);
    INFO(x.name << ", N = " << n << ", amplitude " << amplitude << ", intercept " << intercept << ", nb = " << nb
                << ": rank " << rank << " of " << p);
    const auto fit = fit_arx<S>(us, ys, o);
    if (rank == p) {
      REQUIRE(fit.ok());
      // Consistent: the true θ (b beyond b1 is 0, the intercept 0) within 5 standard errors.
      for (int j = 0; j < p; ++j) {
        const double truth = j < 2 ? a_true[std::size_t(j)] : (j - 2 < 2 ? b_true[std::size_t(j - 2)] : 0.0);
        CHECK(std::abs(double(fit->theta[j]) - truth) <= 5.0 * double(fit->std_errors[j]) + 1e-6 * std::abs(truth));
      }
      const auto [rss, yy] = residual_and_zero_model(us, ys, o, fit->theta);
      CHECK(rss < yy);
    } else {
      REQUIRE_FALSE(fit.ok());
      CHECK(fit.error().code == ErrorCode::rank_deficient);
      const std::string expect = "numerical rank " + std::to_string(rank) + " of " + std::to_string(p);
      CHECK(mentions(fit.error(), expect.c_str()));
      CHECK(mentions(fit.error(), "excite more frequencies"));
    }
  }
}

constexpr Excitation excitations[] = {{"single sine", 1, 0}, {"constant plus sine", 1, 1}, {"two sines", 2, 0}};

}  // namespace

TEST_CASE("fit_arx: periodic inputs are refused exactly where the regressor is rank deficient", "[ident][rank]") {
  for (const auto& x : excitations)
    for (const std::size_t n : {std::size_t(200), std::size_t(10000)})
      for (const double amplitude : {1e-3, 1.0, 1e3})
        for (const bool intercept : {false, true}) check_both_sides<double>(x, n, amplitude, intercept);
}

TEST_CASE("fit_arx: the same boundary on 10^5 rows, where the old fixed limit let the sine through",
          "[ident][rank][long]") {
  for (const auto& x : excitations)
    for (const double amplitude : {1e-3, 1.0, 1e3})
      for (const bool intercept : {false, true}) check_both_sides<double>(x, 100000, amplitude, intercept);
}

TEST_CASE("fit_arx in float: the same boundary on records float can resolve", "[ident][rank]") {
  // τ = max(rows, p)·ε_float = 1.2·10⁻³ at 10⁴ rows: the full-rank side must stay below it.
  for (const auto& x : excitations)
    for (const std::size_t n : {std::size_t(200), std::size_t(10000)})
      for (const bool intercept : {false, true}) check_both_sides<float>(x, n, 1.0, intercept);
}

TEST_CASE("The refusal names the rank, p, the singular-value ratio and the tolerance", "[ident][rank]") {
  // The case that returned b ≈ (9.4e8, −1.9e9, 9.4e8) before: ARX(2, 3, 0), one sine, 10⁵ rows.
  const std::size_t n = 100000;
  std::vector<double> u(n);
  for (std::size_t t = 0; t < n; ++t) u[t] = std::sin(2 * std::numbers::pi * 50.0 * double(t) / 4000.0);
  const auto y = simulate_arx(u, a_true, b_true, 0, 0.0, white(n, 0.01, 5));
  const auto fit = fit_arx<double>(u, y, {2, 3, 0, false});
  REQUIRE_FALSE(fit.ok());
  CHECK(fit.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(fit.error(), "numerical rank 4 of 5"));
  CHECK(mentions(fit.error(), "singular value ratio"));
  CHECK(mentions(fit.error(), "max(rows, p)*eps = 2.22"));  // 99 998 rows · 2.22·10⁻¹⁶
  CHECK(mentions(fit.error(), "lower na/nb"));
}

TEST_CASE("StreamingArx refuses the rank-deficient single-sine record and fits the full-rank orders",
          "[ident][rank][streaming]") {
  const Excitation sine{"single sine", 1, 0};
  for (const std::size_t n : {std::size_t(200), std::size_t(20000)}) {
    INFO("N = " << n);
    const auto u = periodic_input(sine, n, 1.0);
    const auto y = simulate_arx(u, a_true, b_true, nk_true, 0.0, white(n, 0.1, 77));
    auto deficient = StreamingArx<double, 2, 3>::make(nk_true).value();
    auto full = StreamingArx<double, 2, 2>::make(nk_true).value();
    for (std::size_t t = 0; t < n; ++t) {
      deficient.update(u[t], y[t]);
      full.update(u[t], y[t]);
    }
    const auto bad = deficient.solve();
    REQUIRE_FALSE(bad.ok());
    CHECK(bad.error().code == ErrorCode::rank_deficient);
    CHECK(mentions(bad.error(), "numerical rank 4 of 5"));
    CHECK(mentions(bad.error(), "StreamingArx"));
    const auto good = full.solve();
    REQUIRE(good.ok());
    const auto batch = fit_arx<double>(u, y, {2, 2, nk_true, false});
    REQUIRE(batch.ok());
    for (int j = 0; j < 4; ++j) CHECK(good->theta[j] == Approx(batch->theta[j]).epsilon(1e-9));
  }
}

TEST_CASE("fit_pem refuses orders a single sine cannot determine at its least-squares start", "[ident][rank][pem]") {
  const Excitation sine{"single sine", 1, 0};
  const std::size_t n = 2000;
  const auto u = periodic_input(sine, n, 1.0);
  const auto y = simulate_arx(u, a_true, b_true, nk_true, 0.0, white(n, 0.1, 78));
  // OE(nb = 3, nf = 2): the ARX(2, 3) start has rank 4 of 5.
  const auto oe = fit_pem<double>(u, y, PemOrders::oe(3, 2, nk_true));
  REQUIRE_FALSE(oe.ok());
  CHECK(oe.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(oe.error(), "initial estimate"));
  CHECK(mentions(oe.error(), "numerical rank 4 of 5"));
}

TEST_CASE("fit_arx warns below 10 rows per parameter and not above", "[ident][arx]") {
  const auto u = white(1000, 1.0, 90);
  const auto y = simulate_arx(u, a_true, b_true, 2, 0.0, white(1000, 0.1, 91));
  // ARX(23, 24, 900): t0 = 923, 77 rows for 47 parameters.
  const auto thin = fit_arx<double>(u, y, {23, 24, 900, false});
  REQUIRE(thin.ok());
  REQUIRE(thin->warnings.size() == 1);
  CHECK(thin->warnings[0].find("77 regression rows for 47 parameters") != std::string::npos);
  // ARX(2, 2, 2): 997 rows for 4 parameters.
  const auto fine = fit_arx<double>(u, y, {2, 2, 2, false});
  REQUIRE(fine.ok());
  CHECK(fine->warnings.empty());
  // The boundary: 10 rows per parameter exactly is not warned about, 9.9 is.
  const std::vector<double> u50(u.begin(), u.begin() + 43), y50(y.begin(), y.begin() + 43);
  const auto at = fit_arx<double>(u50, y50, {2, 2, 2, false});  // t0 = 3: 40 rows, 4 parameters
  REQUIRE(at.ok());
  CHECK(at->warnings.empty());
  const std::vector<double> u49(u.begin(), u.begin() + 42), y49(y.begin(), y.begin() + 42);
  const auto below = fit_arx<double>(u49, y49, {2, 2, 2, false});  // 39 rows
  REQUIRE(below.ok());
  CHECK(below->warnings.size() == 1);
}

TEST_CASE("One dead-time limit for every estimator", "[ident][arx][pem]") {
  const auto u = white(300, 1.0, 92);
  const auto y = simulate_arx(u, a_true, b_true, 1, 0.0);
  for (const int nk : {max_dead_time + 1, -1}) {
    const auto arx = fit_arx<double>(u, y, {1, 1, nk, false});
    REQUIRE_FALSE(arx.ok());
    CHECK(arx.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(arx.error(), "max_dead_time"));
    const auto pem = fit_pem<double>(u, y, PemOrders::oe(1, 1, nk));
    REQUIRE_FALSE(pem.ok());
    CHECK(pem.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(pem.error(), "max_dead_time"));
  }
  // At the limit the orders are valid; the record is what is too short.
  const auto at = fit_arx<double>(u, y, {1, 1, max_dead_time, false});
  REQUIRE_FALSE(at.ok());
  CHECK(at.error().code == ErrorCode::insufficient_data);
  static_assert(StreamingArx<double, 1, 1, false, max_dead_time>::na == 1);
}
