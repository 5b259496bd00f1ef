#pragma once
/// \file ident/arx.hpp
/// ARX and time-delay (FIR) models fitted by linear least squares, solved by QR.
///
///     y(t) + a1 y(t−1) + … + a_na y(t−na) = b0 u(t−nk) + … + b_{nb−1} u(t−nk−nb+1) + c + e(t)
///
/// i.e. y(t) = φ(t)ᵀθ + e(t) with, for t = t0 … N−1 and t0 = max(na, nk + nb − 1),
///
///     φ(t) = [−y(t−1) … −y(t−na), u(t−nk) … u(t−nk−nb+1), 1 (if intercept)]
///     θ    = [a1 … a_na, b0 … b_{nb−1}, c]
///
/// FIR — the thesis's time-delay model, eq. 3.1, y(t) = a1 x(t) + … + an x(t−n+1) + b — is the
/// case na = 0 (its a's are our b's, its b the intercept c). The thesis solved the normal
/// equations XᵀX K = XᵀY (eq. 3.5/3.6); magctl never forms XᵀX, whose condition number is the
/// square of the regressor's: it computes the QR factorisation of the regressor, so a problem
/// with condition 10⁸ loses 8 digits, not 16 (Golub & Van Loan, Matrix Computations, §5.3;
/// Ljung, System Identification, 2nd ed. 1999, §4.2 and §7.3).
///
/// Method (the layer's equilibrated least-squares core, ident/detail/least_squares.hpp). The
/// augmented regressor [Φ y] is scaled column-by-column to unit norm and reduced chunk by
/// chunk (512 rows at a time, stacked under the running triangular factor) by Householder
/// reflections, so the full N×p regressor is never formed: memory is O(512·p), not O(N·p). The result is the (p+1)×(p+1) triangular factor
/// [R z; 0 ρ] with Φ = Q R, z = Q₁ᵀy and ρ² = ‖y − Φθ̂‖² (the residual sum of squares). Then
///
///     θ̂ = R⁻¹ z,   σ̂² = ρ² / (rows − p),   cov θ̂ = σ̂² (RᵀR)⁻¹ = σ̂² R⁻¹R⁻ᵀ
///
/// and the standard errors are the square roots of that diagonal (row norms of R⁻¹, so RᵀR is
/// never formed either).
///
/// Condition number. `ArxFit::condition_number` is the exact 2-norm condition number
/// σ_max/σ_min of the column-equilibrated regressor Φ·D⁻¹, D = diag(‖Φ e_j‖): because
/// Φ D⁻¹ = Q (R D⁻¹) it equals the condition of the p×p matrix R D⁻¹, whose singular values
/// are computed by JacobiSVD (cheap: p ≤ 48). Equilibration removes pure unit effects (volts
/// against micrometres); what remains is the genuine collinearity of the regressors.
///
/// Rank deficiency. Data are refused with `ErrorCode::rank_deficient` when the equilibrated
/// regressor's numerical rank is below p: a singular value σ_i ≤ τ σ_1 with
/// τ = `arx_rank_tolerance<S>(rows, p)` = max(rows, p)·ε (ε the machine epsilon of S), the rule
/// of numpy.linalg.matrix_rank and MATLAB's rank (Golub & Van Loan, §5.5; the derivation is in
/// ident/detail/least_squares.hpp). A fixed limit on the condition number would not do: the
/// rounding in R grows with the record, and a single-sine input with na = 2, nb = 3 (three u
/// lags for a two-dimensional signal) gave σ_p/σ_1 ≈ 10⁻¹³ on 10⁵ rows and b ~ 10⁷. The error
/// names the rank found, p, σ_p/σ_1 and τ, and what to do (more frequencies in the input, lower
/// orders). Which orders a periodic input supports: a sine spans 2 dimensions of the u lags,
/// a constant 1 more (the intercept column shares it), so with noisy y the regressor has rank
/// na + min(nb + i, 2k + max(c, i)) for an input of k sines plus c ∈ {0, 1} constants and
/// i = 1 with an intercept: full rank iff nb ≤ 2k + max(c, i) − i (tests/ident/rank_test.cpp). An identically zero regressor column and a constant input are refused before the
/// factorisation. A fit whose residual sum of squares on the data is not below Σ y² over the
/// rows fitted — no better than θ = 0 — is refused too (recomputed from the data in a second
/// pass, not from the factor, whose ρ² = Σy² − ‖z‖² is below Σy² by construction: a θ̂ blown
/// up by rounding shows only on the data). With the rank rule in place this is a last line of
/// defence; `StreamingArx` has no record to recompute it on.
///
/// Warnings (`ArxFit::warnings`, the fit is still returned): fewer than
/// `arx_rows_per_parameter_warning` = 10 regression rows per parameter (the estimate is then
/// mostly noise fitting: its standard errors are large and a residual test has little power).
///
/// Convention. nk is the dead time of b0: the regressor holds u(t−nk). Octave's control package
/// `arx(..., 'nk', k)` regresses on u(t−k−1): its k is magctl's nk − 1 (docs/ident.md, "Conventions").
///
/// | symbol | size      | meaning                                   |
/// |--------|-----------|-------------------------------------------|
/// | u, y   | N         | input and output records (same length)    |
/// | p      | na+nb(+1) | parameters                                |
/// | rows   | N − t0    | regression rows used                      |
/// | θ      | p         | [a1..a_na, b0..b_{nb−1}, c]               |
///
/// Complexity O(N p²) flops, one pass over the data plus one for the column norms. Allocates
/// O(chunk_rows·p + p²) (offline code); the data are read through spans and never copied whole.
/// The message of every error starts with "fit_arx" or "fit_fir".

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/detail/least_squares.hpp"
#include "magctl/ident/poly_model.hpp"

namespace magctl::ident {

/// Orders of an ARX model: na autoregressive coefficients, nb input coefficients starting at
/// dead time nk (b0 multiplies u(t−nk)), and an optional intercept (the thesis's b term).
struct ArxOrders {
  int na = 0;
  int nb = 1;
  int nk = 0;
  bool intercept = false;
};

/// A fitted ARX/FIR model with its uncertainty.
template <Scalar S>
struct ArxFit {
  using scalar_type = S;
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;

  PolyModel<S> model;   ///< kind arx, or fir when na == 0; A monic, B = b0.., nk, intercept
  Vector theta;         ///< [a1..a_na, b0..b_{nb−1}, intercept?]
  Vector std_errors;    ///< sqrt of diag σ̂²(RᵀR)⁻¹, same order as theta
  S noise_variance{};   ///< residual sum of squares / (rows − params)
  S condition_number{}; ///< 2-norm condition of the column-equilibrated regressor Φ·D⁻¹
  Index rows = 0;       ///< regression rows used (N − t0)
  /// Doubts about a fit that is still returned (file comment: fewer than 10 rows per
  /// parameter). Empty for a sound fit; each entry a sentence starting with the caller's name.
  std::vector<std::string> warnings;
};

/// The relative rank tolerance τ = max(rows, p)·ε of `fit_arx` and `StreamingArx`: a singular
/// value of the equilibrated regressor at or below τ σ_max counts as zero (file comment).
template <Scalar S>
[[nodiscard]] constexpr S arx_rank_tolerance(Index rows, Index params) noexcept {
  return detail::ls_rank_tolerance<S>(rows, params);
}

/// The largest condition number of the equilibrated regressor that `rows` rows and `params`
/// parameters accept: 1/τ (4.5·10¹³ for 100 rows in double, 8.4·10² for 10⁴ rows in float).
template <Scalar S>
[[nodiscard]] constexpr S arx_condition_limit(Index rows, Index params) noexcept {
  return S(1) / detail::ls_rank_tolerance<S>(rows, params);
}

/// Below this many regression rows per parameter `fit_arx` warns (`ArxFit::warnings`).
inline constexpr int arx_rows_per_parameter_warning = 10;

namespace detail {

/// Largest na + 1 and nb a PolyModel's polynomials hold.
inline constexpr int arx_max_coeffs = default_max_coeffs;

[[nodiscard]] constexpr Index arx_first_row(const ArxOrders& o) noexcept {
  return std::max<Index>(o.na, Index(o.nk) + o.nb - 1);
}
[[nodiscard]] constexpr Index arx_params(const ArxOrders& o) noexcept {
  return Index(o.na) + o.nb + (o.intercept ? 1 : 0);
}

[[nodiscard]] inline Status validate_arx_orders(const ArxOrders& o, std::string_view who) noexcept {
  if (o.na < 0 || o.na > arx_max_coeffs - 1)
    return make_error(ErrorCode::invalid_argument, who, ": na = ", o.na, " must be in [0, ", arx_max_coeffs - 1, "]");
  if (o.nb < 1 || o.nb > arx_max_coeffs)
    return make_error(ErrorCode::invalid_argument, who, ": nb = ", o.nb, " must be in [1, ", arx_max_coeffs, "]");
  if (o.nk < 0 || o.nk > max_dead_time)
    return make_error(ErrorCode::invalid_argument, who, ": nk = ", o.nk, " must be in [0, ", max_dead_time,
                      "] (max_dead_time)");
  return {};
}

/// Names regressor column j for messages: "y(t-2)", "u(t-3)", "intercept".
inline Message arx_column_name(const ArxOrders& o, Index j) noexcept {
  Message m;
  if (j < o.na) return m << "y(t-" << (j + 1) << ")";
  if (j < Index(o.na) + o.nb) return m << "u(t-" << (j - o.na + o.nk) << ")";
  return m << "intercept";
}

/// Finishes a least-squares fit from the augmented triangular factor [R z; 0 ρ]
/// ((p+1)×(p+1), upper triangle used, row signs arbitrary) of `rows` regression rows.
/// Shared by the batch and the streaming estimators.
template <Scalar S, class Derived>
[[nodiscard]] Result<ArxFit<S>> arx_from_factor(const Eigen::MatrixBase<Derived>& factor, Index rows,
                                                const ArxOrders& o, std::string_view who) {
  const Index p = arx_params(o);
  if (rows <= p)
    return make_error(ErrorCode::insufficient_data, who, ": ", rows, " regression rows for ", p,
                      " parameters; need at least ", p + 1);

  const LsSolution<S> ls = solve_equilibrated<S>(factor, p, rows);
  if (ls.outcome == LsOutcome::zero_column)
    return make_error(ErrorCode::rank_deficient, who, ": regressor column ", ls.zero_column, " (",
                      arx_column_name(o, ls.zero_column).view(),
                      ") is identically zero; the data cannot determine its coefficient");
  if (ls.outcome == LsOutcome::rank_deficient)
    return make_error(ErrorCode::rank_deficient, who, ": rank-deficient regressor: numerical rank ", ls.rank, " of ", p,
                      " (singular value ratio ", ls.sv_ratio, " <= max(rows, p)*eps = ", ls.tolerance,
                      "); excite more frequencies (a sine fixes 2 u lags, a constant 1) or lower na/nb");
  const S cond = ls.condition;
  const S dof = static_cast<S>(rows - p);
  const S sigma2 = ls.rho * ls.rho / dof;

  ArxFit<S> fit;
  fit.theta = ls.theta;
  fit.std_errors.resize(p);
  for (Index j = 0; j < p; ++j) fit.std_errors[j] = std::sqrt(sigma2 * ls.r_inv.row(j).squaredNorm());
  fit.noise_variance = sigma2;
  fit.condition_number = cond;
  fit.rows = rows;
  if (rows < Index(arx_rows_per_parameter_warning) * p) {
    Message w;
    w << who << ": " << rows << " regression rows for " << p << " parameters (" << double(rows) / double(p)
      << " per parameter, fewer than " << arx_rows_per_parameter_warning
      << "): the estimate fits much of the noise; use a longer record or lower orders";
    fit.warnings.emplace_back(w.view());
  }
  if (!is_finite(fit.theta) || !is_finite(fit.std_errors) || !is_finite(sigma2))
    return make_error(ErrorCode::non_finite, who, ": the solution overflowed (condition number ", cond, ")");

  PolyModel<S>& m = fit.model;
  m.kind = o.na == 0 ? ModelKind::fir : ModelKind::arx;
  auto a = Polynomial<S>::monic(std::span<const S>(fit.theta.data(), static_cast<std::size_t>(o.na)));
  auto b = Polynomial<S>::make(std::span<const S>(fit.theta.data() + o.na, static_cast<std::size_t>(o.nb)));
  if (!a.ok()) return a.error();
  if (!b.ok()) return b.error();
  m.a = a.value();
  m.b = b.value();
  m.nk = o.nk;
  m.diff = 0;
  m.intercept = o.intercept ? fit.theta[p - 1] : S(0);
  return fit;
}

template <Scalar S>
[[nodiscard]] Result<ArxFit<S>> fit_arx_impl(std::span<const S> u, std::span<const S> y, const ArxOrders& o,
                                             std::string_view who) {
  using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  using ConstMap = Eigen::Map<const Vector>;
  MAGCTL_TRY(validate_arx_orders(o, who));
  const Index t0 = arx_first_row(o);
  const Index p = arx_params(o);
  MAGCTL_TRY(check_signals<S>(u, y, t0 + p + 1, who));
  MAGCTL_TRY(check_excitation<S>(u, who));

  const Index n = static_cast<Index>(u.size());
  const Index rows = n - t0;
  const Index p1 = p + 1;
  const S* up = u.data();
  const S* yp = y.data();

  // Column norms of [Φ y] over the rows used, for the equilibration.
  Vector inv_scale(p1);
  for (Index i = 0; i < o.na; ++i) inv_scale[i] = ConstMap(yp + t0 - 1 - i, rows).norm();
  for (Index k = 0; k < o.nb; ++k) inv_scale[o.na + k] = ConstMap(up + t0 - o.nk - k, rows).norm();
  if (o.intercept) inv_scale[p - 1] = std::sqrt(static_cast<S>(rows));
  inv_scale[p] = ConstMap(yp + t0, rows).norm();
  for (Index j = 0; j < p; ++j)
    if (!(inv_scale[j] > S(0)))
      return make_error(ErrorCode::rank_deficient, who, ": regressor column ", j, " (", arx_column_name(o, j).view(),
                        ") is identically zero; the data cannot determine its coefficient");
  if (!(inv_scale[p] > S(0))) inv_scale[p] = S(1);  // y ≡ 0 is a valid (if dull) target
  const Vector scale = inv_scale.cwiseInverse();

  // Chunked Householder QR of the equilibrated [Φ y] (the scaling keeps every chunk in range).
  const Matrix r = ls_factor<S>(rows, p1, [&](Index first, Index m, Matrix& block) {
    const Index start = t0 + first;
    for (Index i = 0; i < o.na; ++i) block.col(i).head(m) = ConstMap(yp + start - 1 - i, m) * (-scale[i]);
    for (Index k = 0; k < o.nb; ++k) block.col(o.na + k).head(m) = ConstMap(up + start - o.nk - k, m) * scale[o.na + k];
    if (o.intercept) block.col(p - 1).head(m).setConstant(scale[p - 1]);
    block.col(p).head(m) = ConstMap(yp + start, m) * scale[p];
  });
  const Matrix factor = r * inv_scale.asDiagonal();
  auto fit = arx_from_factor<S>(factor, rows, o, who);
  if (!fit.ok()) return fit;

  // The zero-model check on the data themselves (second pass, O(rows·p)): a θ̂ that rounding
  // has blown up shows here even when the factor's ρ looks small.
  const auto& th = fit->theta;
  double rss = 0.0, yy = 0.0;
  for (Index t = t0; t < n; ++t) {
    double e = double(yp[t]);
    for (Index i = 0; i < o.na; ++i) e += double(th[i]) * double(yp[t - 1 - i]);
    for (Index k = 0; k < o.nb; ++k) e -= double(th[o.na + k]) * double(up[t - o.nk - k]);
    if (o.intercept) e -= double(th[p - 1]);
    rss += e * e;
    yy += double(yp[t]) * double(yp[t]);
  }
  if (yy > 0.0 && !(rss < yy))
    return make_error(ErrorCode::rank_deficient, who, ": the fitted model's residual sum of squares ", rss,
                      " on the data is not below sum y^2 = ", yy,
                      " of the zero model (theta = 0): the estimate is not trustworthy (condition number ",
                      fit->condition_number, "); lower na/nb or use a richer input");
  return fit;
}

}  // namespace detail

/// Fits an ARX(na, nb, nk) model (with intercept if asked) to u → y by QR least squares.
/// Errors: invalid orders; size_mismatch, insufficient_data (fewer than t0 + p + 1 samples),
/// non_finite (names the signal and index); rank_deficient for a constant input, an all-zero
/// regressor column, a numerical rank below p (singular value ≤ `arx_rank_tolerance<S>(rows, p)`
/// of the largest), or a residual not below the zero model's; invalid_argument for nk outside
/// [0, max_dead_time]. Doubts about a returned fit are in `ArxFit::warnings`.
/// Call as `fit_arx<double>(u, y, orders)` when passing containers (spans do not deduce S).
template <Scalar S>
[[nodiscard]] Result<ArxFit<S>> fit_arx(std::span<const S> u, std::span<const S> y, ArxOrders orders) {
  return detail::fit_arx_impl<S>(u, y, orders, "fit_arx");
}

/// The thesis's time-delay model (eq. 3.1): y(t) = b0 u(t−nk) + … + b_{nb−1} u(t−nk−nb+1) + c,
/// i.e. `fit_arx` with na = 0; the model's kind is `ModelKind::fir`.
template <Scalar S>
[[nodiscard]] Result<ArxFit<S>> fit_fir(std::span<const S> u, std::span<const S> y, int nb, int nk, bool intercept) {
  return detail::fit_arx_impl<S>(u, y, ArxOrders{0, nb, nk, intercept}, "fit_fir");
}

}  // namespace magctl::ident
