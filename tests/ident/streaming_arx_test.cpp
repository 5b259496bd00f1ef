#include <catch2/catch.hpp>

#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <type_traits>
#include <vector>

#include <Eigen/Dense>

#include "magctl/core/concepts.hpp"
#include "magctl/ident/streaming_arx.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

/// Relative agreement of two fits, field by field.
template <class S>
void check_same_fit(const ArxFit<S>& a, const ArxFit<S>& b, double rel) {
  REQUIRE(a.theta.size() == b.theta.size());
  for (Index i = 0; i < a.theta.size(); ++i) {
    INFO("parameter " << i);
    CHECK(double(a.theta[i]) == Approx(double(b.theta[i])).epsilon(rel).margin(rel));
    CHECK(double(a.std_errors[i]) == Approx(double(b.std_errors[i])).epsilon(rel));
  }
  CHECK(double(a.noise_variance) == Approx(double(b.noise_variance)).epsilon(rel));
  CHECK(double(a.condition_number) == Approx(double(b.condition_number)).epsilon(rel));
  CHECK(a.rows == b.rows);
  CHECK(a.model.nk == b.model.nk);
  CHECK(a.model.kind == b.model.kind);
}

/// ARX(2, 3, 3) with intercept: y = 1.5 y(t−1) − 0.7 y(t−2) + u(t−3) + 0.5 u(t−4) − 0.25 u(t−5) + 0.5 + e.
Record arx233(std::size_t n, unsigned seed) {
  Record d;
  d.u = white(n, 1.0, seed);
  d.y = simulate_arx(d.u, {-1.5, 0.7}, {1.0, 0.5, -0.25}, 3, 0.5, white(n, 0.1, seed + 1));
  return d;
}

}  // namespace

static_assert(Estimator<StreamingArx<double, 2, 3, true>>);
static_assert(Estimator<StreamingArx<float, 0, 5, false>>);
// Memory is fixed by the template arguments, not by the record length.
static_assert(sizeof(StreamingArx<double, 2, 3, true>) < 4096);

TEMPLATE_TEST_CASE("Streaming and batch QR give the same ARX fit", "[ident][streaming_arx]", float, double) {
  using S = TestType;
  const auto d = arx233(10007, 21);  // not a multiple of the block size
  const auto u = cast<S>(d.u), y = cast<S>(d.y);
  auto est = StreamingArx<S, 2, 3, true>::make(3).value();
  for (std::size_t i = 0; i < u.size(); ++i) est.update(u[i], y[i]);
  CHECK(est.samples() == 10007);
  CHECK(est.rows() == 10007 - 5);
  CHECK(est.faults() == Fault::none);
  const auto streamed = est.solve();
  const auto batch = fit_arx<S>(u, y, {2, 3, 3, true});
  REQUIRE(streamed.ok());
  REQUIRE(batch.ok());
  check_same_fit(*streamed, *batch, tol<S>(1e-9, 2e-3));
  // And both are near the truth (noise 0.1 over 10⁴ rows).
  CHECK(std::abs(double(streamed->theta[0]) + 1.5) < 0.01);
  CHECK(std::abs(double(streamed->theta[5]) - 0.5) < 0.01);
}

TEST_CASE("The block size and the delay capacity do not change the answer", "[ident][streaming_arx]") {
  const auto d = arx233(3001, 22);
  const auto batch = fit_arx<double>(d.u, d.y, {2, 3, 3, true});
  REQUIRE(batch.ok());
  auto one = StreamingArx<double, 2, 3, true, 3, 1>::make(3).value();
  auto seven = StreamingArx<double, 2, 3, true, 40, 7>::make(3).value();
  auto big = StreamingArx<double, 2, 3, true, 16, 64>::make(3).value();
  for (std::size_t i = 0; i < d.u.size(); ++i) {
    one.update(d.u[i], d.y[i]);
    seven.update(d.u[i], d.y[i]);
    big.update(d.u[i], d.y[i]);
  }
  check_same_fit(*one.solve(), *batch, 1e-9);
  check_same_fit(*seven.solve(), *batch, 1e-9);
  check_same_fit(*big.solve(), *batch, 1e-9);
}

TEMPLATE_TEST_CASE("FIR (na = 0, nk = 0) streams like fit_fir", "[ident][streaming_arx]", float, double) {
  using S = TestType;
  const auto u = white(2000, 1.0, 23);
  const auto y = simulate_arx(u, {}, {2.88980, 0, 0, 0, 6.156454}, 0, 0.0, white(2000, 0.5, 24));
  const auto us = cast<S>(u), ys = cast<S>(y);
  auto est = StreamingArx<S, 0, 5, false>::make(0).value();
  for (std::size_t i = 0; i < us.size(); ++i) est.update(us[i], ys[i]);
  const auto streamed = est.solve();
  const auto batch = fit_fir<S>(us, ys, 5, 0, false);
  REQUIRE(streamed.ok());
  REQUIRE(batch.ok());
  CHECK(streamed->model.kind == ModelKind::fir);
  check_same_fit(*streamed, *batch, tol<S>(1e-9, 2e-3));
}

TEST_CASE("solve() mid-stream fits the prefix, and updating continues afterwards", "[ident][streaming_arx]") {
  const auto d = arx233(5000, 25);
  auto est = StreamingArx<double, 2, 3, true>::make(3).value();
  for (std::size_t i = 0; i < 2503; ++i) est.update(d.u[i], d.y[i]);
  const auto half = est.solve();
  const auto half_batch = fit_arx<double>(std::span<const double>(d.u.data(), 2503),
                                          std::span<const double>(d.y.data(), 2503), {2, 3, 3, true});
  REQUIRE(half.ok());
  check_same_fit(*half, *half_batch, 1e-9);
  CHECK(est.solve()->theta == half->theta);  // solving twice changes nothing
  for (std::size_t i = 2503; i < d.u.size(); ++i) est.update(d.u[i], d.y[i]);
  check_same_fit(*est.solve(), *fit_arx<double>(d.u, d.y, {2, 3, 3, true}), 1e-9);
}

TEMPLATE_TEST_CASE("A non-finite sample is a gap: no row spans it", "[ident][streaming_arx]", float, double) {
  using S = TestType;
  const ArxOrders o{2, 3, 3, true};
  const auto d = arx233(4000, 26);
  auto u = cast<S>(d.u), y = cast<S>(d.y);
  const std::size_t gap = 1234;
  y[gap] = std::numeric_limits<S>::quiet_NaN();
  auto est = StreamingArx<S, 2, 3, true>::make(3).value();
  for (std::size_t i = 0; i < u.size(); ++i) est.update(u[i], y[i]);
  CHECK(has(est.faults(), Fault::non_finite_input));
  CHECK(est.samples() == 3999);
  // Rows: t = 5 … gap−1 before, and gap+1+5 … 3999 after.
  CHECK(est.rows() == std::int64_t(gap - 5) + std::int64_t(4000 - (gap + 1) - 5));
  const auto streamed = est.solve();
  REQUIRE(streamed.ok());

  // Oracle: the two segments' regressors stacked and solved by Eigen's pivoted QR.
  auto rows_of = [&](std::size_t from, std::size_t to, std::vector<Eigen::VectorXd>& rows, std::vector<double>& ys) {
    for (std::size_t t = from + 5; t < to; ++t) {
      Eigen::VectorXd phi(6);
      phi << -double(y[t - 1]), -double(y[t - 2]), double(u[t - 3]), double(u[t - 4]), double(u[t - 5]), 1.0;
      rows.push_back(phi);
      ys.push_back(double(y[t]));
    }
  };
  std::vector<Eigen::VectorXd> rows;
  std::vector<double> ys;
  rows_of(0, gap, rows, ys);
  rows_of(gap + 1, u.size(), rows, ys);
  Eigen::MatrixXd phi(rows.size(), 6);
  Eigen::VectorXd target(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    phi.row(Index(r)) = rows[r].transpose();
    target[Index(r)] = ys[r];
  }
  const Eigen::VectorXd ref = phi.colPivHouseholderQr().solve(target);
  CHECK(streamed->rows == Index(rows.size()));
  for (Index i = 0; i < 6; ++i) CHECK(double(streamed->theta[i]) == Approx(ref[i]).epsilon(tol<S>(1e-9, 2e-3)));
  (void)o;
}

TEMPLATE_TEST_CASE("Too few rows, a constant or a single-sine input are errors; the estimator stays usable",
                   "[ident][streaming_arx][bad-input]", float, double) {
  using S = TestType;
  auto est = StreamingArx<S, 2, 3, true>::make(3).value();
  const auto d = arx233(2000, 27);
  // t0 = 5 samples of history, then 6 rows for 6 parameters: not enough.
  for (std::size_t i = 0; i < 11; ++i) est.update(S(d.u[i]), S(d.y[i]));
  auto r = est.solve();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::insufficient_data);
  CHECK(mentions(r.error(), "6 regression rows"));
  est.update(S(d.u[11]), S(d.y[11]));  // the 7th row makes it solvable
  CHECK(est.solve().ok());

  est.reset();
  CHECK(est.samples() == 0);
  CHECK(est.rows() == 0);
  for (std::size_t i = 0; i < 500; ++i) est.update(S(1.25), S(d.y[i]));
  r = est.solve();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(r.error(), "constant"));

  est.reset();
  for (std::size_t i = 0; i < 2000; ++i) {
    const double t = double(i) / 4000.0;
    est.update(S(std::sin(2 * std::numbers::pi * 50 * t)), S(d.y[i]));
  }
  r = est.solve();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(r.error(), "numerical rank"));

  // After reset the same data give the same fit as a fresh estimator.
  est.reset();
  for (std::size_t i = 0; i < 2000; ++i) est.update(S(d.u[i]), S(d.y[i]));
  auto fresh = StreamingArx<S, 2, 3, true>::make(3).value();
  for (std::size_t i = 0; i < 2000; ++i) fresh.update(S(d.u[i]), S(d.y[i]));
  CHECK(est.solve()->theta == fresh.solve()->theta);
}

TEST_CASE("StreamingArx::make refuses a dead time outside [0, MaxDelay]", "[ident][streaming_arx][bad-input]") {
  auto neg = StreamingArx<double, 2, 3, true, 8>::make(-1);
  REQUIRE_FALSE(neg.ok());
  CHECK(neg.error().code == ErrorCode::invalid_argument);
  CHECK(mentions(neg.error(), "nk = -1"));
  auto big = StreamingArx<double, 2, 3, true, 8>::make(9);
  REQUIRE_FALSE(big.ok());
  CHECK(mentions(big.error(), "MaxDelay = 8"));
  CHECK(StreamingArx<double, 2, 3, true, 8>::make(8).ok());
}

TEMPLATE_TEST_CASE("update() never allocates", "[ident][streaming_arx]", float, double) {
#if MAGCTL_TEST_COUNT_MALLOC
  using S = TestType;
  const auto d = arx233(3000, 28);
  auto est = StreamingArx<S, 2, 3, true>::make(3).value();
  start_counting_allocations();
  for (std::size_t i = 0; i < d.u.size(); ++i) est.update(S(d.u[i]), S(d.y[i]));
  est.update(std::numeric_limits<S>::quiet_NaN(), S(0));  // the gap path too
  CHECK(stop_counting_allocations() == 0);
  // The counter does count: solve() allocates the fit's vectors.
  start_counting_allocations();
  const auto fit = est.solve();
  const long solve_allocations = stop_counting_allocations();
  CHECK(fit.ok());
  CHECK(solve_allocations > 0);
#else
  SUCCEED("allocation counting is disabled under AddressSanitizer");
#endif
}
