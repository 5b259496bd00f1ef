#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "magctl/ident/quality.hpp"
#include "support/check.hpp"
#include "support/ident_signals.hpp"

using namespace magctl;
using namespace magctl::ident;
using namespace magctl::test;

namespace {

// ARX data A y = B u(t−nk) + e, written out: A = 1 − 1.5 q⁻¹ + 0.7 q⁻², B = [1 0.5], nk = 3.
std::vector<double> arx_data(const std::vector<double>& u, const std::vector<double>& e) {
  return simulate_arx(u, {-1.5, 0.7}, {1.0, 0.5}, 3, 0.0, e);
}

template <class S>
PolyModel<S> arx_truth() {
  PolyModel<S> m;
  m.kind = ModelKind::arx;
  m.a = Polynomial<S>::make({S(1), S(-1.5), S(0.7)}).value();
  m.b = Polynomial<S>::make({S(1), S(0.5)}).value();
  m.nk = 3;
  return m;
}

}  // namespace

TEMPLATE_TEST_CASE("normalized fit: hand computation, perfect = 100, mean = 0", "[ident][quality]", float, double) {
  using S = TestType;
  const std::vector<S> y = {1, 2, 3, 4}, yhat = {1, 2, 3, 5};
  // ‖y − ŷ‖ = 1, ‖y − ȳ‖ = √5 → 100 (1 − 1/√5) = 55.27864045.
  CHECK(double(normalized_fit_percent<S>(y, yhat).value()) == Approx(55.27864045).epsilon(1e-6));
  CHECK(double(normalized_fit_percent<S>(y, y).value()) == Approx(100.0));
  const std::vector<S> mean(4, S(2.5));
  CHECK(double(normalized_fit_percent<S>(y, mean).value()) == Approx(0.0).margin(1e-6));
}

TEMPLATE_TEST_CASE("fit_percent (simulation) and prediction_fit_percent (one step) are different numbers",
                   "[ident][quality]", float, double) {
  using S = TestType;
  const auto u = white(2000, 1.0, 1);
  const auto model = arx_truth<S>();
  SECTION("noise-free data: both are 100 for the true model") {
    const auto yd = arx_data(u, std::vector<double>(u.size(), 0.0));
    const auto us = cast<S>(u), ys = cast<S>(yd);
    CHECK(double(fit_percent(model, us, ys).value()) == Approx(100.0).margin(std::is_same_v<S, float> ? 1e-2 : 1e-8));
    CHECK(double(prediction_fit_percent(model, us, ys).value()) ==
          Approx(100.0).margin(std::is_same_v<S, float> ? 1e-2 : 1e-8));
  }
  SECTION("the constant model ŷ = mean y scores 0 in simulation") {
    const auto yd = arx_data(u, white(u.size(), 0.5, 2));
    const auto us = cast<S>(u), ys = cast<S>(yd);
    double mean = 0.0;
    for (S v : ys) mean += double(v);
    mean /= double(ys.size());
    PolyModel<S> m;  // B = 0: y_sim = intercept
    m.kind = ModelKind::fir;
    m.b = Polynomial<S>::make({S(0)}).value();
    m.intercept = S(mean);
    CHECK(double(fit_percent(m, us, ys).value()) == Approx(0.0).margin(1e-3));
  }
  SECTION("noisy ARX data: the one-step predictor uses past y and scores higher than the simulation") {
    const auto e = white(u.size(), 1.0, 3);
    const auto yd = arx_data(u, e);
    const auto us = cast<S>(u), ys = cast<S>(yd);
    const double sim = double(fit_percent(model, us, ys).value());
    const double pred = double(prediction_fit_percent(model, us, ys).value());
    // The one-step error of the true model is e itself: fit_pred = 100 (1 − ‖e‖/‖y − ȳ‖).
    double ee = 0.0, yy = 0.0, my = 0.0;
    for (double v : yd) my += v;
    my /= double(yd.size());
    for (std::size_t t = 0; t < yd.size(); ++t) {
      ee += e[t] * e[t];
      yy += (yd[t] - my) * (yd[t] - my);
    }
    CHECK(pred == Approx(100.0 * (1.0 - std::sqrt(ee / yy))).epsilon(1e-3));
    CHECK(pred > sim + 10.0);
  }
}

TEMPLATE_TEST_CASE("information criteria against hand computation", "[ident][quality]", float, double) {
  using S = TestType;
  // V = 0.5, N = 100, p = 4:
  // AIC = 100 ln 0.5 + 8 = −61.31471806; nAIC = ln 0.5 + 0.08 = −0.6131471806;
  // BIC = 100 ln 0.5 + 4 ln 100 = −50.89401425; FPE = 0.5 · 1.04 / 0.96 = 0.5416666667.
  auto ic = information_criteria<S>(S(0.5), 100, 4);
  REQUIRE(ic.ok());
  CHECK(double(ic->aic) == Approx(-61.31471806).epsilon(1e-6));
  CHECK(double(ic->normalized_aic) == Approx(-0.6131471806).epsilon(1e-6));
  CHECK(double(ic->bic) == Approx(-50.89401425).epsilon(1e-6));
  CHECK(double(ic->fpe) == Approx(0.5416666667).epsilon(1e-6));
  CHECK(ic->samples == 100);
  CHECK(ic->parameters == 4);

  CHECK(information_criteria<S>(S(-1), 100, 4).error().code == ErrorCode::invalid_argument);
  CHECK(information_criteria<S>(std::numeric_limits<S>::quiet_NaN(), 100, 4).error().code == ErrorCode::invalid_argument);
  CHECK(information_criteria<S>(S(1), 4, 4).error().code == ErrorCode::insufficient_data);
  CHECK(information_criteria<S>(S(1), 10, -1).error().code == ErrorCode::invalid_argument);
  CHECK(std::isinf(double(information_criteria<S>(S(0), 10, 2)->aic)));
}

TEMPLATE_TEST_CASE("assess: loss and noise variance from the residuals, by hand", "[ident][quality]", float, double) {
  using S = TestType;
  const auto u = white(1000, 1.0, 5);
  const auto e = white(u.size(), 0.3, 6);
  const auto yd = arx_data(u, e);
  const auto us = cast<S>(u), ys = cast<S>(yd);
  auto q = assess(arx_truth<S>(), us, ys, false);
  REQUIRE(q.ok());
  // The true model's residuals are e: V = Σe²/N, σ̂² = Σe²/(N − 4).
  double ss = 0.0;
  for (double v : e) ss += v * v;
  const double tol = std::is_same_v<S, float> ? 1e-4 : 1e-9;
  CHECK(double(q->criteria.loss) == Approx(ss / 1000.0).epsilon(tol));
  CHECK(double(q->noise_variance) == Approx(ss / 996.0).epsilon(tol));
  CHECK(q->criteria.parameters == 4);
  CHECK(double(q->criteria.aic) == Approx(1000.0 * std::log(ss / 1000.0) + 8.0).epsilon(tol));
  CHECK(double(q->fit_percent) < double(q->prediction_fit_percent));
}

TEST_CASE("the verdict allows k_M exceedances: hand-computed binomial quantiles", "[ident][quality]") {
  // P(Bin(1, .01) > 0) = .01 → k = 0. M = 10: P(X > 0) = .0956, P(X > 1) = .0043 → k = 1.
  // M = 25: P(X > 1) = .0258, P(X > 2) = .0020 → k = 2.
  CHECK(ident::detail::allowed_exceedances(1) == 0);
  CHECK(ident::detail::allowed_exceedances(10) == 1);
  CHECK(ident::detail::allowed_exceedances(25) == 2);
  // Normal quantiles from tables: P(Z > 2.5758293) = 0.005, P(Z > 1.9599640) = 0.025,
  // P(Z > 3.5400838) = 0.0002 (the simultaneous bound for M = 25).
  CHECK(ident::detail::normal_upper_quantile(0.005) == Approx(2.5758293035).epsilon(1e-9));
  CHECK(ident::detail::normal_upper_quantile(0.025) == Approx(1.9599639845).epsilon(1e-9));
  CHECK(ident::detail::normal_upper_quantile(0.0002) == Approx(3.5400838).epsilon(1e-6));
}

TEMPLATE_TEST_CASE("residual test: white passes, coloured fails, input leakage fails", "[ident][quality]", float,
                   double) {
  using S = TestType;
  const std::size_t n = 2000;
  const auto u = white(n, 1.0, 7);
  const auto w = white(n, 1.0, 8);

  auto white_r = residual_test<S>(cast<S>(w), cast<S>(u), 25);
  REQUIRE(white_r.ok());
  CHECK(double(white_r->whiteness_bound) == Approx(2.5758293 / std::sqrt(2000.0)).epsilon(1e-6));
  CHECK(double(white_r->autocorrelation[0]) == Approx(1.0));
  CHECK(white_r->whiteness_passed);
  CHECK(white_r->independence_passed);
  CHECK(white_r->whiteness_allowed == 2);

  std::vector<double> ar(n, 0.0);  // AR(1), φ = 0.5: r(1) ≈ 0.5 ≫ 0.058
  for (std::size_t t = 0; t < n; ++t) ar[t] = w[t] + (t > 0 ? 0.5 * ar[t - 1] : 0.0);
  auto ar_r = residual_test<S>(cast<S>(ar), cast<S>(u), 25);
  REQUIRE(ar_r.ok());
  CHECK_FALSE(ar_r->whiteness_passed);
  CHECK(double(ar_r->autocorrelation[1]) == Approx(0.5).margin(0.06));

  std::vector<double> leak(n, 0.0);  // ε = w + 0.3 u(t − 2): a missed input term at lag 2
  for (std::size_t t = 0; t < n; ++t) leak[t] = w[t] + (t >= 2 ? 0.3 * u[t - 2] : 0.0);
  auto leak_r = residual_test<S>(cast<S>(leak), cast<S>(u), 25);
  REQUIRE(leak_r.ok());
  CHECK(leak_r->whiteness_passed);
  CHECK_FALSE(leak_r->independence_passed);
  CHECK(double(leak_r->cross(2)) == Approx(0.3 / std::sqrt(1.09)).margin(0.06));
  CHECK(leak_r->independence_worst_lag == 2);
  CHECK(leak_r->independence_outside <= leak_r->independence_allowed);  // one lag: the strong-lag rule fails it
  CHECK(std::abs(double(leak_r->cross(-2))) < double(leak_r->independence_bound));
}

TEST_CASE("residual test: the verdict's false-alarm rate on white noise is about 1 %", "[ident][quality]") {
  int whiteness_failures = 0, independence_failures = 0;
  const int trials = 300;
  for (int k = 0; k < trials; ++k) {
    const auto e = white(500, 1.0, 1000 + k);
    const auto u = white(500, 1.0, 5000 + k);
    auto r = residual_test<double>(e, u, 25);
    REQUIRE(r.ok());
    whiteness_failures += r->whiteness_passed ? 0 : 1;
    independence_failures += r->independence_passed ? 0 : 1;
  }
  // Binomial(300, 0.01): mean 3, P(X ≥ 10) ≈ 0.001. "All 25 lags inside" would fail ≈ 66 times.
  CHECK(whiteness_failures < 10);
  CHECK(independence_failures < 10);
}

TEMPLATE_TEST_CASE("residual test from a model, and its bad input", "[ident][quality]", float, double) {
  using S = TestType;
  const auto u = white(1500, 1.0, 9);
  const auto yd = arx_data(u, white(u.size(), 0.5, 10));
  const auto us = cast<S>(u), ys = cast<S>(yd);
  auto good = residual_test(arx_truth<S>(), us, ys, 20);
  REQUIRE(good.ok());
  CHECK(good->whiteness_passed);
  CHECK(good->independence_passed);
  auto wrong = arx_truth<S>();
  wrong.nk = 2;  // wrong delay: the residuals carry u
  auto bad = residual_test(wrong, us, ys, 20);
  REQUIRE(bad.ok());
  CHECK_FALSE(bad->independence_passed);

  std::vector<S> short_u(us.begin(), us.begin() + 100);
  CHECK(residual_test<S>(short_u, us, 20).error().code == ErrorCode::size_mismatch);
  CHECK(residual_test<S>(short_u, short_u, 0).error().code == ErrorCode::invalid_argument);
  CHECK(residual_test<S>(std::span<const S>(short_u).first(25), std::span<const S>(short_u).first(25), 20).error().code ==
        ErrorCode::insufficient_data);
  std::vector<S> nan_e = short_u;
  nan_e[42] = std::numeric_limits<S>::quiet_NaN();
  auto r = residual_test<S>(nan_e, short_u, 20);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
  CHECK(mentions(r.error(), "42"));
  std::vector<S> zero(100, S(0));
  CHECK(residual_test<S>(zero, short_u, 20).error().code == ErrorCode::invalid_argument);
}

TEMPLATE_TEST_CASE("fit functions refuse bad input", "[ident][quality]", float, double) {
  using S = TestType;
  const std::vector<S> y = {1, 2, 3}, y2 = {1, 2}, c = {2, 2, 2};
  CHECK(normalized_fit_percent<S>(y, y2).error().code == ErrorCode::size_mismatch);
  CHECK(normalized_fit_percent<S>(c, y).error().code == ErrorCode::invalid_argument);
  CHECK(normalized_fit_percent<S>(std::span<const S>(y).first(1), std::span<const S>(y).first(1)).error().code ==
        ErrorCode::insufficient_data);
  std::vector<S> bad = y;
  bad[1] = std::numeric_limits<S>::infinity();
  auto r = normalized_fit_percent<S>(y, bad);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
  CHECK(mentions(r.error(), "[1]"));
  CHECK(fit_percent(arx_truth<S>(), y, y2).error().code == ErrorCode::size_mismatch);
  CHECK(prediction_fit_percent(arx_truth<S>(), bad, y).error().code == ErrorCode::non_finite);
}

TEMPLATE_TEST_CASE("order selection finds the true (na, nb, nk) of an ARX system", "[ident][quality]", float,
                   double) {
  using S = TestType;
  ArxOrderGrid grid;
  grid.na_min = 1;
  grid.na_max = 4;
  grid.nb_min = 1;
  grid.nb_max = 4;
  grid.nk_min = 0;
  grid.nk_max = 5;
  // Ten independent records. BIC is consistent and the held-out fit uses Occam's rule: both
  // should name (2, 2, 3) nearly always. AIC is not consistent (it keeps a spurious parameter
  // about half of the time at this N), but its choice must contain the true structure.
  int bic_right = 0, validation_right = 0;
  for (int k = 0; k < 10; ++k) {
    INFO("record " << k);
    const auto u = white(3000, 1.0, 100 + 2 * k);
    const auto yd = arx_data(u, white(u.size(), 0.5, 101 + 2 * k));
    const auto us = cast<S>(u), ys = cast<S>(yd);
    for (OrderCriterion crit : {OrderCriterion::aic, OrderCriterion::bic, OrderCriterion::validation_fit}) {
      INFO(to_string(crit));
      OrderSelectionOptions opt;
      opt.criterion = crit;
      auto sel = select_arx_orders<S>(us, ys, grid, opt);
      REQUIRE(sel.ok());
      REQUIRE(sel->candidates.size() == 4u * 4u * 6u);
      const auto& best = sel->candidates[sel->best_index];
      CHECK(best.ok);
      CHECK(best.orders.na == sel->best.na);
      const auto covers = [](const ArxOrders& o) { return o.na >= 2 && o.nk <= 3 && o.nk + o.nb - 1 >= 4; };
      const bool exact = sel->best.na == 2 && sel->best.nb == 2 && sel->best.nk == 3;
      CHECK(covers(sel->best));
      if (crit == OrderCriterion::bic) bic_right += exact;
      if (crit == OrderCriterion::validation_fit) validation_right += exact;
      // Every candidate that misses a lag of A or B has a clearly larger one-step loss. (Not
      // so in simulation: a longer A can mimic a missing b lag, na = 4, nb = 1 simulates within
      // 0.1 % of the truth here — which is why the held-out criterion needs Occam's rule.)
      for (const auto& c : sel->candidates)
        if (c.ok && !covers(c.orders)) CHECK(double(c.aic) > double(best.aic) + 10.0);
    }
  }
  CHECK(bic_right >= 8);
  CHECK(validation_right >= 9);
}

TEMPLATE_TEST_CASE("order selection refuses bad grids and bad data", "[ident][quality]", float, double) {
  using S = TestType;
  const auto us = cast<S>(white(500, 1.0, 13)), ys = cast<S>(white(500, 1.0, 14));
  ArxOrderGrid g;
  g.na_min = 3;
  g.na_max = 2;
  CHECK(select_arx_orders<S>(us, ys, g).error().code == ErrorCode::invalid_argument);
  g = ArxOrderGrid{};
  g.nb_min = 0;
  CHECK(select_arx_orders<S>(us, ys, g).error().code == ErrorCode::invalid_argument);
  g = ArxOrderGrid{};
  OrderSelectionOptions bad_split;
  bad_split.criterion = OrderCriterion::validation_fit;
  bad_split.estimation_fraction = 1.0;
  CHECK(select_arx_orders<S>(us, ys, g, bad_split).error().code == ErrorCode::invalid_argument);
  std::vector<S> short_y(ys.begin(), ys.end() - 1);
  CHECK(select_arx_orders<S>(us, short_y, g).error().code == ErrorCode::size_mismatch);
  std::vector<S> constant(500, S(1));
  CHECK(select_arx_orders<S>(constant, ys, g).error().code == ErrorCode::rank_deficient);
  CHECK(select_arx_orders<S>(std::span<const S>(us).first(6), std::span<const S>(ys).first(6), g).error().code ==
        ErrorCode::insufficient_data);
}
