#pragma once
/// \file ident/quality.hpp
/// How good is an identified model: fit percentages, noise variance, information criteria,
/// the residual (whiteness and independence) test, and ARX order/delay selection. The entry
/// header of these topics; each has its own header, which this one includes:
///
/// | header                | what                                                            |
/// |-----------------------|-----------------------------------------------------------------|
/// | ident/fit_metrics.hpp | `normalized_fit_percent`, `fit_percent` (simulation), `prediction_fit_percent` (one step), `information_criteria` (AIC, nAIC, BIC, FPE) |
/// | ident/residual_test.hpp | `residual_test`: whiteness of ε, independence of ε and past u, with a verdict whose false-alarm rate is ≤ 2 % |
/// | ident/order_selection.hpp | `select_arx_orders` over a grid of (na, nb, nk) by AIC, BIC or held-out fit |
///
/// and, here, `assess`: everything the identify tool reports about a model on a data set —
/// the two fit percentages, the noise variance σ̂² = Σ ε² / (N − p) and the criteria of the
/// loss V = (1/N) Σ ε² over the N = samples − d prediction errors (p free parameters).
/// Cost O(N·orders); allocates 3N samples. Errors as the parts': lengths that differ, NaN/inf
/// samples, too few samples (fewer than d + p + 2), a constant y.

#include <algorithm>
#include <cstddef>
#include <span>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/fit_metrics.hpp"
#include "magctl/ident/order_selection.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/ident/residual_test.hpp"

namespace magctl::ident {

/// Everything the identify tool reports about a model on a data set.
template <Scalar S>
struct ModelQuality {
  S fit_percent{};             ///< simulation fit (`fit_percent`)
  S prediction_fit_percent{};  ///< one-step-ahead prediction fit (`prediction_fit_percent`)
  S noise_variance{};          ///< Σ ε² / (N − p)
  InformationCriteria<S> criteria;  ///< V, AIC, nAIC, BIC, FPE over the N = samples − d errors
};

/// Fit percentages, noise variance and information criteria of `model` on (u, y);
/// `intercept_estimated` says whether the intercept counts as a parameter.
template <Scalar S>
[[nodiscard]] Result<ModelQuality<S>> assess(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                                             std::type_identity_t<std::span<const S>> y, bool intercept_estimated) {
  const int p = parameter_count(model, intercept_estimated);
  const auto d = static_cast<std::size_t>(std::max(model.diff, 0));
  MAGCTL_TRY(check_signals<S>(u, y, static_cast<Index>(d) + p + 2, "assess"));
  ModelQuality<S> q;
  auto sim = fit_percent(model, u, y);
  if (!sim.ok()) return sim.error();
  auto pred = prediction_fit_percent(model, u, y);
  if (!pred.ok()) return pred.error();
  std::vector<S> e(y.size());
  MAGCTL_TRY(residuals(model, u, y, std::span<S>(e)));
  double ss = 0.0;
  for (std::size_t t = d; t < e.size(); ++t) ss += double(e[t]) * double(e[t]);
  const auto n = static_cast<Index>(e.size() - d);
  auto ic = information_criteria<S>(S(ss / double(n)), n, p);
  if (!ic.ok()) return ic.error();
  q.fit_percent = sim.value();
  q.prediction_fit_percent = pred.value();
  q.noise_variance = S(ss / double(n - p));
  q.criteria = ic.value();
  return q;
}

}  // namespace magctl::ident
