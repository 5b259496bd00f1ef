#pragma once
/// \file ident/fit_metrics.hpp
/// Fit percentages and information criteria of an identified model (part of
/// ident/quality.hpp).
///
/// **Fit.** fit = 100 (1 − ‖y − ŷ‖ / ‖y − mean y‖) (MATLAB `compare`, Ljung 1999 §16.6).
/// Two different ŷ are in use and users confuse them, so they have different names:
/// - `fit_percent` — ŷ is the noise-free *simulation* y_sim = B/F u (`simulate`): what the
///   model says the actuator does from the input alone. This is the number to quote for a
///   model used in control (and the one SAS's and the thesis's "model simulated output" show).
/// - `prediction_fit_percent` — ŷ is the *one-step-ahead prediction* ŷ(t|t−1) (`predict`),
///   which also uses past outputs; on slow, well-sampled data it is close to 100 % for
///   almost any model and says little about the dynamics.
/// `normalized_fit_percent(y, ŷ)` is the bare formula for any ŷ; name what you pass.
/// A perfect model scores 100, the constant ŷ = mean y scores 0, worse models are negative.
///
/// **Loss and noise variance** of the prediction errors ε over the N samples they exist on
/// (t ≥ d): V = (1/N) Σ ε², σ̂² = Σ ε² / (N − p) (p free parameters).
///
/// **Information criteria** (Ljung 1999 §16.4, eqs. 16.33 and 16.42; Akaike 1969/1974):
///
///     AIC  = N ln V + 2p              (magctl's `aic`: Akaike's, without the constant)
///     nAIC = ln V + 2p/N              (MATLAB's normalised AIC, `aic(sys,'nAIC')` = AIC/N)
///     BIC  = N ln V + p ln N
///     FPE  = V (1 + p/N) / (1 − p/N)
///
/// MATLAB's "raw" AIC and BIC add N(ln 2π + 1), a constant for given data; it never changes
/// which model wins, so magctl leaves it out everywhere (the identify tool's `aic` key too).
///
/// | function                  | data            | cost        | allocates |
/// |---------------------------|-----------------|-------------|-----------|
/// | normalized_fit_percent    | y, ŷ (N)        | O(N)        | no        |
/// | fit_percent, prediction_… | model, u, y (N) | O(N·orders) | N samples |
/// | information_criteria      | V, N, p         | O(1)        | no        |
///
/// Every function returns an `Error` instead of a number it cannot stand behind: lengths that
/// differ (`size_mismatch`), NaN/inf samples (`non_finite`, with the index), too few samples
/// (`insufficient_data`), a constant y or ε (`invalid_argument`: the normalisation is 0).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"

namespace magctl::ident {

/// 100 (1 − ‖y − ŷ‖ / ‖y − mean y‖) for any ŷ. Prefer `fit_percent` (simulation) or
/// `prediction_fit_percent` (one step), which say which ŷ they mean.
template <Scalar S>
[[nodiscard]] Result<S> normalized_fit_percent(std::type_identity_t<std::span<const S>> y,
                                               std::type_identity_t<std::span<const S>> yhat) noexcept {
  if (y.size() != yhat.size())
    return make_error(ErrorCode::size_mismatch, "normalized_fit_percent: y has ", y.size(), " samples, the model output ",
                      yhat.size());
  if (y.size() < 2)
    return make_error(ErrorCode::insufficient_data, "normalized_fit_percent: ", y.size(),
                      " samples; a fit needs at least 2");
  double mean = 0.0;
  for (std::size_t t = 0; t < y.size(); ++t) {
    if (!is_finite(y[t])) return make_error(ErrorCode::non_finite, "normalized_fit_percent: y[", t, "] is not finite");
    if (!is_finite(yhat[t]))
      return make_error(ErrorCode::non_finite, "normalized_fit_percent: model output [", t, "] is not finite");
    mean += double(y[t]);
  }
  mean /= double(y.size());
  double err = 0.0, spread = 0.0;
  for (std::size_t t = 0; t < y.size(); ++t) {
    const double r = double(y[t]) - double(yhat[t]);
    const double c = double(y[t]) - mean;
    err += r * r;
    spread += c * c;
  }
  if (!(spread > 0.0))
    return make_error(ErrorCode::invalid_argument, "normalized_fit_percent: y is constant (", mean,
                      "), so ||y - mean y|| = 0 and the fit is undefined");
  return S(100.0 * (1.0 - std::sqrt(err / spread)));
}

/// Simulation fit: ŷ = `simulate(model, u)`, the model driven by the input alone.
template <Scalar S>
[[nodiscard]] Result<S> fit_percent(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                                    std::type_identity_t<std::span<const S>> y) {
  MAGCTL_TRY(check_signals<S>(u, y, 2, "fit_percent"));
  std::vector<S> ys(y.size());
  MAGCTL_TRY(simulate(model, u, std::span<S>(ys)));
  return normalized_fit_percent<S>(y, ys);
}

/// One-step prediction fit: ŷ(t|t−1) = `predict(model, u, y)`, over t ≥ d (the first d
/// samples carry no prediction).
template <Scalar S>
[[nodiscard]] Result<S> prediction_fit_percent(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                                               std::type_identity_t<std::span<const S>> y) {
  const auto d = static_cast<std::size_t>(std::max(model.diff, 0));
  MAGCTL_TRY(check_signals<S>(u, y, static_cast<Index>(d) + 2, "prediction_fit_percent"));
  std::vector<S> yp(y.size());
  MAGCTL_TRY(predict(model, u, y, std::span<S>(yp)));
  return normalized_fit_percent<S>(y.subspan(d), std::span<const S>(yp).subspan(d));
}

/// AIC, nAIC, BIC and FPE of a loss V = (1/N) Σ ε² over N samples with p parameters
/// (definitions in the file comment).
template <Scalar S>
struct InformationCriteria {
  S loss{};            ///< V = (1/N) Σ ε²
  S aic{};             ///< N ln V + 2p
  S normalized_aic{};  ///< ln V + 2p/N (MATLAB's nAIC)
  S bic{};             ///< N ln V + p ln N
  S fpe{};             ///< V (1 + p/N)/(1 − p/N)
  Index samples = 0;   ///< N
  int parameters = 0;  ///< p
};

/// The criteria of the file comment. V = 0 (an exact fit) gives AIC = BIC = −inf, FPE = 0.
/// Errors: V < 0 or not finite, p < 0 → `invalid_argument`; N ≤ p → `insufficient_data`.
template <Scalar S>
[[nodiscard]] Result<InformationCriteria<S>> information_criteria(S loss, Index samples, int parameters) noexcept {
  if (!is_finite(loss) || loss < S(0))
    return make_error(ErrorCode::invalid_argument, "information_criteria: loss V = ", loss, " must be finite and >= 0");
  if (parameters < 0)
    return make_error(ErrorCode::invalid_argument, "information_criteria: parameters p = ", parameters, " must be >= 0");
  if (samples <= parameters)
    return make_error(ErrorCode::insufficient_data, "information_criteria: N = ", samples, " samples for p = ",
                      parameters, " parameters; FPE needs N > p");
  const double v = double(loss), n = double(samples), p = double(parameters);
  const double log_v = v > 0.0 ? std::log(v) : -std::numeric_limits<double>::infinity();
  InformationCriteria<S> ic;
  ic.loss = loss;
  ic.aic = S(n * log_v + 2.0 * p);
  ic.normalized_aic = S(log_v + 2.0 * p / n);
  ic.bic = S(n * log_v + p * std::log(n));
  ic.fpe = S(v * (1.0 + p / n) / (1.0 - p / n));
  ic.samples = samples;
  ic.parameters = parameters;
  return ic;
}

}  // namespace magctl::ident
