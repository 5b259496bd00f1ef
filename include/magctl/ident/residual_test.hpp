#pragma once
/// \file ident/residual_test.hpp
/// Whiteness and independence tests of a model's residuals (part of ident/quality.hpp).
///
/// **Residual test** (Ljung 1999 §16.6, eqs. 16.60–16.67; MATLAB `resid`; SAS PROC ARIMA's
/// autocorrelation and cross-correlation checks of residuals). With means removed,
///
///     r_ee(τ) = Σ_t ε(t) ε(t−τ) / Σ_t ε(t)²,                τ = 0 … M
///     r_eu(τ) = Σ_t ε(t) u(t−τ) / √(Σ ε² Σ u²),            τ = −M … M
///
/// Under "ε is white" each r_ee(τ), τ ≥ 1, is ≈ N(0, 1/N): the 99 % bound is 2.576/√N.
/// Under "ε is independent of past inputs", r_eu(τ) has variance P/N with
/// P = Σ_{k=−M}^{M} r_ee(k) r_uu(k) (= 1 for white ε; magctl never uses P < 1, so the bound is
/// never tighter than 2.576/√N). Correlation at τ ≥ 0 (ε(t) against u(t − τ)) means the
/// dynamics are wrong; at τ < 0 it means output feedback, not a model error, so the
/// independence verdict looks at τ = 0 … M only.
///
/// The verdict. Each lag lies outside its 99 % bound with probability 1 % even for a perfect
/// model, so demanding that all M lags lie inside would fail a perfect model 1 − 0.99^M of
/// the time (22 % for M = 25). A test fails on either kind of evidence:
/// - more lags outside the 99 % band than chance explains: more than k_M, the smallest k with
///   P(Binomial(M, 0.01) > k) ≤ 1 % (k = 2 for M = 25) — many moderate correlations;
/// - any lag outside the simultaneous 99 % band z/√N, z the 1 − 0.005/M normal quantile
///   (Bonferroni; z ≈ 3.54 for M = 25) — one strong correlation, e.g. a missed input lag.
/// Each rule alone has a false-alarm rate ≤ 1 % on a perfect model, the pair ≤ 2 %.
///
/// Reporting. A failed verdict names the rule that failed — `*_count_failed` (too many lags
/// outside the per-lag band) and/or `*_band_failed` (a lag outside the simultaneous band) —
/// and the lags responsible: `*_outside_lags` (every lag outside the per-lag 99 % band,
/// values in the correlation vectors) and `*_band_lags` (those outside the simultaneous
/// band). `whiteness_summary()` / `independence_summary()` word it, e.g.
/// "whiteness: FAIL (simultaneous band: r_ee(3) = 0.285 outside ±0.0792); 1 of 25 lags
/// outside the per-lag ±0.0576 (2 allowed)" — not "FAIL (1 of 25 lags outside, 2 allowed)",
/// which reads as a contradiction.
///
/// | function       | data             | cost   | allocates |
/// |----------------|------------------|--------|-----------|
/// | residual_test  | ε, u (N), M lags | O(N·M) | O(N + M)  |
/// | residual_test  | model, u, y      | O(N·(orders + M)) | O(N + M) |
///
/// Errors: lengths that differ (`size_mismatch`), NaN/inf samples (`non_finite`, with the
/// index), N < M + 10 (`insufficient_data`), M < 1 or a constant ε or u (`invalid_argument`).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"

namespace magctl::ident {

/// The two-sided 99 % point of the standard normal distribution.
inline constexpr double normal_quantile_99 = 2.5758293035489004;

/// Residual autocorrelation and input–residual cross-correlation with their 99 % bounds and
/// the verdicts of the file comment.
template <Scalar S>
struct ResidualTest {
  std::vector<S> autocorrelation;    ///< r_ee(τ) for τ = 0 … M (r_ee(0) = 1)
  std::vector<S> cross_correlation;  ///< r_eu(τ) for τ = −M … M, stored at index τ + M
  S whiteness_bound{};               ///< 2.576/√N
  S independence_bound{};            ///< 2.576·√(max(P, 1)/N)
  S whiteness_simultaneous_bound{};     ///< z_{1−0.005/M}/√N
  S independence_simultaneous_bound{};  ///< z_{1−0.005/(M+1)}·√(max(P, 1)/N)
  int max_lag = 0;                   ///< M
  Index samples = 0;                 ///< N
  int whiteness_outside = 0;         ///< lags τ = 1 … M with |r_ee(τ)| > whiteness_bound
  int independence_outside = 0;      ///< lags τ = 0 … M with |r_eu(τ)| > independence_bound
  int whiteness_allowed = 0;         ///< k_M for M lags
  int independence_allowed = 0;      ///< k_{M+1} for M + 1 lags
  S whiteness_max{};                 ///< max |r_ee(τ)|, τ = 1 … M
  S independence_max{};              ///< max |r_eu(τ)|, τ = 0 … M
  int whiteness_worst_lag = 0;       ///< the τ of whiteness_max
  int independence_worst_lag = 0;    ///< the τ of independence_max
  /// whiteness_outside ≤ whiteness_allowed and whiteness_max ≤ whiteness_simultaneous_bound
  bool whiteness_passed = false;
  /// independence_outside ≤ independence_allowed and independence_max ≤ the simultaneous bound
  bool independence_passed = false;
  bool whiteness_count_failed = false;     ///< whiteness_outside > whiteness_allowed
  bool whiteness_band_failed = false;      ///< a lag outside whiteness_simultaneous_bound
  bool independence_count_failed = false;  ///< independence_outside > independence_allowed
  bool independence_band_failed = false;   ///< a lag outside independence_simultaneous_bound
  std::vector<int> whiteness_outside_lags;     ///< τ ∈ 1 … M with |r_ee(τ)| > whiteness_bound
  std::vector<int> whiteness_band_lags;        ///< τ with |r_ee(τ)| > whiteness_simultaneous_bound
  std::vector<int> independence_outside_lags;  ///< τ ∈ 0 … M with |r_eu(τ)| > independence_bound
  std::vector<int> independence_band_lags;     ///< τ with |r_eu(τ)| > independence_simultaneous_bound

  /// r_eu(τ) for −M ≤ τ ≤ M.
  [[nodiscard]] S cross(int tau) const noexcept { return cross_correlation[static_cast<std::size_t>(tau + max_lag)]; }

  /// "whiteness: PASS (…)" or "whiteness: FAIL (<rule>: <lags and values>)…" (file comment).
  [[nodiscard]] std::string whiteness_summary() const {
    return summary("whiteness", "r_ee", whiteness_passed, whiteness_count_failed, whiteness_band_failed,
                   whiteness_outside_lags, whiteness_band_lags, whiteness_outside, max_lag, whiteness_bound,
                   whiteness_simultaneous_bound, whiteness_allowed, false);
  }
  /// The same for the independence of ε and past u (lags 0 … M).
  [[nodiscard]] std::string independence_summary() const {
    return summary("independence", "r_eu", independence_passed, independence_count_failed, independence_band_failed,
                   independence_outside_lags, independence_band_lags, independence_outside, max_lag + 1,
                   independence_bound, independence_simultaneous_bound, independence_allowed, true);
  }

 private:
  static std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
  }
  std::string lag_list(const char* symbol, const std::vector<int>& lags, bool cross_lags) const {
    std::string out;
    const std::size_t shown = std::min<std::size_t>(lags.size(), 5);
    for (std::size_t i = 0; i < shown; ++i) {
      const int tau = lags[i];
      const double v = cross_lags ? double(cross(tau)) : double(autocorrelation[static_cast<std::size_t>(tau)]);
      out += (i > 0 ? ", " : "") + std::string(symbol) + "(" + std::to_string(tau) + ") = " + number(v);
    }
    if (lags.size() > shown) out += ", ... (" + std::to_string(lags.size()) + " lags)";
    return out;
  }
  std::string summary(const char* name, const char* symbol, bool passed, bool count_failed, bool band_failed,
                      const std::vector<int>& outside, const std::vector<int>& band, int outside_count, int lags,
                      S bound, S simultaneous, int allowed, bool cross_lags) const {
    std::string out = std::string(name) + (passed ? ": PASS" : ": FAIL");
    const std::string per_lag = std::to_string(outside_count) + " of " + std::to_string(lags) +
                                " lags outside the per-lag ±" + number(double(bound)) + " (" +
                                std::to_string(allowed) + " allowed)";
    if (passed) return out + " (" + per_lag + "; none outside the simultaneous ±" + number(double(simultaneous)) + ")";
    out += " (";
    if (band_failed)
      out += "simultaneous band: " + lag_list(symbol, band, cross_lags) + " outside ±" + number(double(simultaneous));
    if (band_failed && count_failed) out += "; ";
    if (count_failed) out += "too many lags: " + per_lag + ": " + lag_list(symbol, outside, cross_lags);
    out += ")";
    if (!count_failed) out += "; " + per_lag;
    return out;
  }
};

namespace detail {
/// Smallest k with P(Binomial(m, 0.01) > k) ≤ 0.01.
[[nodiscard]] inline int allowed_exceedances(int m) noexcept {
  const double q = 0.01;
  double pmf = std::pow(1.0 - q, m);  // P(X = 0)
  double cdf = pmf;
  int k = 0;
  while (1.0 - cdf > 0.01 + 1e-12 && k < m) {
    pmf *= double(m - k) / double(k + 1) * q / (1.0 - q);
    cdf += pmf;
    ++k;
  }
  return k;
}

/// The upper-tail standard normal quantile z with P(Z > z) = p, for 0 < p ≤ 0.5 (Newton on
/// erfc, converged to rounding in a few steps from z = 2).
[[nodiscard]] inline double normal_upper_quantile(double p) noexcept {
  double z = 2.0;
  for (int i = 0; i < 60; ++i) {
    const double f = 0.5 * std::erfc(z / std::sqrt(2.0)) - p;
    const double density = std::exp(-0.5 * z * z) / std::sqrt(2.0 * 3.141592653589793);
    const double step = f / density;
    z += step;
    if (std::abs(step) < 1e-13 * std::max(1.0, std::abs(z))) break;
  }
  return z;
}
}  // namespace detail

/// The residual test of the file comment on residuals `e` and input `u` (same length, same
/// time base), lags up to `max_lag`. Errors: lengths differ; N < max_lag + 10; max_lag < 1;
/// a non-finite sample; a constant e or u (`invalid_argument`).
template <Scalar S>
[[nodiscard]] Result<ResidualTest<S>> residual_test(std::type_identity_t<std::span<const S>> e,
                                                    std::type_identity_t<std::span<const S>> u, int max_lag = 25) {
  constexpr std::string_view who = "residual_test";
  if (max_lag < 1) return make_error(ErrorCode::invalid_argument, who, ": max_lag = ", max_lag, " must be >= 1");
  if (e.size() != u.size())
    return make_error(ErrorCode::size_mismatch, who, ": residuals have ", e.size(), " samples but u has ", u.size());
  if (static_cast<Index>(e.size()) < Index(max_lag) + 10)
    return make_error(ErrorCode::insufficient_data, who, ": ", e.size(), " samples for max_lag = ", max_lag,
                      "; need at least max_lag + 10");
  const auto n = e.size();
  double me = 0.0, mu = 0.0;
  for (std::size_t t = 0; t < n; ++t) {
    if (!is_finite(e[t])) return make_error(ErrorCode::non_finite, who, ": residual e[", t, "] is not finite");
    if (!is_finite(u[t])) return make_error(ErrorCode::non_finite, who, ": input u[", t, "] is not finite");
    me += double(e[t]);
    mu += double(u[t]);
  }
  me /= double(n);
  mu /= double(n);
  std::vector<double> ec(n), uc(n);
  for (std::size_t t = 0; t < n; ++t) {
    ec[t] = double(e[t]) - me;
    uc[t] = double(u[t]) - mu;
  }
  // Lagged sum Σ_t a(t) b(t − τ) over the overlap, τ ≥ 0.
  auto lagged = [n](const std::vector<double>& a, const std::vector<double>& b, std::size_t tau) {
    double s = 0.0;
    for (std::size_t t = tau; t < n; ++t) s += a[t] * b[t - tau];
    return s;
  };
  const double ree0 = lagged(ec, ec, 0), ruu0 = lagged(uc, uc, 0);
  if (!(ree0 > 0.0)) return make_error(ErrorCode::invalid_argument, who, ": the residuals are constant; no correlation exists");
  if (!(ruu0 > 0.0)) return make_error(ErrorCode::invalid_argument, who, ": the input is constant; no correlation exists");

  const auto m = static_cast<std::size_t>(max_lag);
  ResidualTest<S> r;
  r.max_lag = max_lag;
  r.samples = static_cast<Index>(n);
  r.autocorrelation.resize(m + 1);
  r.cross_correlation.resize(2 * m + 1);
  double p = 1.0;  // Σ_{k=−M}^{M} r_ee(k) r_uu(k), using r(−k) = r(k)
  const double norm_eu = std::sqrt(ree0 * ruu0);
  for (std::size_t tau = 0; tau <= m; ++tau) {
    const double ree = lagged(ec, ec, tau) / ree0;
    r.autocorrelation[tau] = S(ree);
    if (tau > 0) p += 2.0 * ree * lagged(uc, uc, tau) / ruu0;
    r.cross_correlation[m + tau] = S(lagged(ec, uc, tau) / norm_eu);  // ε(t) against u(t − τ)
    r.cross_correlation[m - tau] = S(lagged(uc, ec, tau) / norm_eu);  // ε(t) against u(t + τ)
  }
  const double sqrt_n = std::sqrt(double(n));
  r.whiteness_bound = S(normal_quantile_99 / sqrt_n);
  r.independence_bound = S(normal_quantile_99 * std::sqrt(std::max(p, 1.0)) / sqrt_n);
  const double p_scale = std::sqrt(std::max(p, 1.0));
  r.whiteness_simultaneous_bound = S(detail::normal_upper_quantile(0.005 / double(max_lag)) / sqrt_n);
  r.independence_simultaneous_bound =
      S(detail::normal_upper_quantile(0.005 / double(max_lag + 1)) * p_scale / sqrt_n);
  for (std::size_t tau = 1; tau <= m; ++tau) {
    const S a = std::abs(r.autocorrelation[tau]);
    if (a > r.whiteness_bound) r.whiteness_outside_lags.push_back(static_cast<int>(tau));
    if (a > r.whiteness_simultaneous_bound) r.whiteness_band_lags.push_back(static_cast<int>(tau));
    if (a > r.whiteness_bound) ++r.whiteness_outside;
    if (a > r.whiteness_max) {
      r.whiteness_max = a;
      r.whiteness_worst_lag = static_cast<int>(tau);
    }
  }
  for (std::size_t tau = 0; tau <= m; ++tau) {
    const S a = std::abs(r.cross_correlation[m + tau]);
    if (a > r.independence_bound) r.independence_outside_lags.push_back(static_cast<int>(tau));
    if (a > r.independence_simultaneous_bound) r.independence_band_lags.push_back(static_cast<int>(tau));
    if (a > r.independence_bound) ++r.independence_outside;
    if (a > r.independence_max) {
      r.independence_max = a;
      r.independence_worst_lag = static_cast<int>(tau);
    }
  }
  r.whiteness_allowed = detail::allowed_exceedances(max_lag);
  r.independence_allowed = detail::allowed_exceedances(max_lag + 1);
  r.whiteness_count_failed = r.whiteness_outside > r.whiteness_allowed;
  r.whiteness_band_failed = r.whiteness_max > r.whiteness_simultaneous_bound;
  r.independence_count_failed = r.independence_outside > r.independence_allowed;
  r.independence_band_failed = r.independence_max > r.independence_simultaneous_bound;
  r.whiteness_passed = !r.whiteness_count_failed && !r.whiteness_band_failed;
  r.independence_passed = !r.independence_count_failed && !r.independence_band_failed;
  return r;
}

/// The residual test of `model`'s prediction errors on (u, y), over t ≥ d.
template <Scalar S>
[[nodiscard]] Result<ResidualTest<S>> residual_test(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                                                    std::type_identity_t<std::span<const S>> y, int max_lag = 25) {
  MAGCTL_TRY(check_signals<S>(u, y, 0, "residual_test"));
  std::vector<S> e(y.size());
  MAGCTL_TRY(residuals(model, u, y, std::span<S>(e)));
  const auto d = std::min(static_cast<std::size_t>(std::max(model.diff, 0)), e.size());
  return residual_test<S>(std::span<const S>(e).subspan(d), u.subspan(d), max_lag);
}

}  // namespace magctl::ident
