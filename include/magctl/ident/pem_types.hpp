#pragma once
/// \file ident/pem_types.hpp
/// The vocabulary of prediction-error identification (ident/pem.hpp): the model orders
/// (MATLAB convention: nb counts B's coefficients, na, nc, nd, nf the non-leading ones of the
/// monic A, C, D, F), the optimiser settings, and the fitted model with its uncertainty and
/// the optimiser's account of how it got there. No NLopt here: code that only passes these
/// around (a report, a model file) needs neither NLopt nor the fit.
///
/// `PemOrders` holds na, nb, nc, nd, nf, nk, diff and the intercept switch, with the named
/// forms `oe`, `armax` and `bj`; `PemOptions` the algorithm, the evaluation and round budgets,
/// the convergence tolerances and the stability margin; `PemFit<S>` the model, θ̂, its
/// standard errors and covariance, the cost and the record of the search, whose last NLopt
/// stop is a `PemStop`.

#include <cstdint>
#include <string_view>

#include <Eigen/Core>

#include "magctl/core/types.hpp"
#include "magctl/ident/poly_model.hpp"

namespace magctl::ident {

/// Orders of a prediction-error model (MATLAB convention, file comment).
struct PemOrders {
  int na = 0;
  int nb = 1;
  int nc = 0;
  int nd = 0;
  int nf = 0;
  int nk = 0;
  int diff = 0;  ///< differencing order d (ARIMAX)
  bool intercept = false;

  [[nodiscard]] static constexpr PemOrders oe(int nb, int nf, int nk, bool intercept = false) noexcept {
    return {0, nb, 0, 0, nf, nk, 0, intercept};
  }
  [[nodiscard]] static constexpr PemOrders armax(int na, int nb, int nc, int nk, bool intercept = false) noexcept {
    return {na, nb, nc, 0, 0, nk, 0, intercept};
  }
  [[nodiscard]] static constexpr PemOrders bj(int nb, int nc, int nd, int nf, int nk, bool intercept = false) noexcept {
    return {0, nb, nc, nd, nf, nk, 0, intercept};
  }
  /// Number of parameters p.
  [[nodiscard]] constexpr int parameters() const noexcept { return na + nb + nc + nd + nf + (intercept ? 1 : 0); }
};

/// Orders of a pure ARIMA(p, d, q) model (SAS PROC ARIMA, no input; `fit_arima`):
/// D(q)(∇ᵈy − μ) = C(q) e with p = order of D (autoregressive), q = order of C (moving
/// average), μ the mean of ∇ᵈy when `mean` is set.
struct ArimaOrders {
  int p = 1;
  int d = 0;
  int q = 0;
  bool mean = false;
  /// The same model as prediction-error orders: Box–Jenkins with B = 0 (nb = 0).
  [[nodiscard]] constexpr PemOrders pem_orders() const noexcept { return {0, 0, q, p, 0, 0, d, mean}; }
};

enum class PemAlgorithm : std::uint8_t {
  lbfgs,   ///< NLOPT_LD_LBFGS, exact gradient (default)
  slsqp,   ///< NLOPT_LD_SLSQP, exact gradient
  bobyqa,  ///< NLOPT_LN_BOBYQA, derivative-free
};

/// Why the last optimiser run stopped. Convergence itself is certified separately by the
/// Gauss–Newton step test (`PemFit::remaining_step`).
enum class PemStop : std::uint8_t {
  initial_optimal,   ///< the initial estimate already passed the step test; NLopt never ran
  success,           ///< NLopt: generic success
  ftol_reached,      ///< NLopt: cost change below tolerance
  xtol_reached,      ///< NLopt: step below tolerance
  roundoff_limited,  ///< NLopt: no further progress possible in double precision
  max_evaluations,   ///< NLopt: evaluation budget spent
  failure,           ///< NLopt: failed (invalid arguments, out of memory, forced stop)
};

[[nodiscard]] constexpr std::string_view to_string(PemStop s) noexcept {
  switch (s) {
    case PemStop::initial_optimal: return "initial estimate already optimal";
    case PemStop::success: return "optimiser succeeded";
    case PemStop::ftol_reached: return "cost change below tolerance";
    case PemStop::xtol_reached: return "parameter step below tolerance";
    case PemStop::roundoff_limited: return "limited by round-off";
    case PemStop::max_evaluations: return "evaluation budget spent";
    case PemStop::failure: return "optimiser failed";
  }
  return "?";
}

/// Settings of `fit_pem`.
struct PemOptions {
  PemAlgorithm algorithm = PemAlgorithm::lbfgs;
  int max_evaluations = 2000;     ///< cost (+gradient) evaluations, all rounds together
  int max_rounds = 12;            ///< re-whitening rounds
  double step_tolerance = 1e-3;   ///< converged: remaining Gauss–Newton step < this many std errors
  /// When the optimiser can make no further progress (two rounds without a lower cost), a
  /// remaining step below this many standard errors is accepted as converged: the estimate
  /// is then known far better than it is determined by the data.
  double stall_step_tolerance = 0.1;
  double stability_margin = 1e-6; ///< roots of F, C, D must lie inside radius 1 − margin
  int init_iterations = 20;       ///< Steiglitz–McBride passes of the initial estimate
  /// A cost V at or below this multiple of the data's quantisation floor V_q (the rounding
  /// of a decimal print, ident/detail/quantisation.hpp) counts as converged: no model can
  /// explain less of the data, and the step test is then measuring rounding. 0: off.
  double quantisation_multiple = 2.0;
};

/// A fitted prediction-error model.
template <Scalar S>
struct PemFit {
  using scalar_type = S;
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

  PolyModel<S> model;      ///< kind bj, oe, armax, arx or fir; diff = d
  PemOrders orders;
  Vector theta;            ///< [a, b, c, d, f, μ?] (file comment)
  Vector std_errors;       ///< √diag(covariance)
  Matrix covariance;       ///< σ̂² (JᵀJ)⁻¹
  Vector initial_theta;    ///< the start of the search
  S noise_variance{};      ///< σ̂² = Σε² / (N − p)
  S cost{};                ///< V = Σε² / N at θ̂
  S initial_cost{};        ///< V at the initial estimate
  S remaining_step{};      ///< max |Gauss–Newton step| / std error at θ̂ (≤ step_tolerance, or
                           ///< ≤ stall_step_tolerance when the optimiser stalled)
  S condition_number{};    ///< 2-norm condition of the column-equilibrated Jacobian at θ̂
  Index samples = 0;       ///< N = samples − d
  int evaluations = 0;     ///< cost evaluations
  int iterations = 0;      ///< accepted steps (evaluations that lowered the cost)
  int rounds = 0;          ///< optimiser runs (whitening rounds)
  int rejected = 0;        ///< trial points rejected (F, C or D unstable, or ε overflowing)
  S quantisation_floor{};  ///< V_q at θ̂: the cost the decimal rounding of u, y alone causes (0: not decimal)
  /// Converged by the quantisation rule (cost ≤ quantisation_multiple · V_q) rather than by
  /// the step test: the data's printed precision, not the optimiser, limits the estimate.
  bool at_quantisation_floor = false;
  PemStop stop = PemStop::initial_optimal;
  std::string_view stop_reason = to_string(PemStop::initial_optimal);
};

}  // namespace magctl::ident
