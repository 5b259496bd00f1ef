#pragma once
/// \file ident/order_selection.hpp
/// ARX order and dead-time selection by information criteria or held-out fit (part of
/// ident/quality.hpp).
///
/// **Order selection** over a grid of ARX orders (na, nb, nk), each fitted by `fit_arx`:
/// - `OrderCriterion::aic` / `bic`: fitted on the whole record; V is taken over the common
///   rows t ≥ T0 = the largest max(na, nk + nb − 1) of the grid, so every candidate is scored
///   on the same samples;
/// - `OrderCriterion::validation_fit`: fitted on the first `estimation_fraction` of the
///   record; the model simulates the *whole* record from rest (so its start-up transient is
///   over before the validation part begins) and is scored by `fit_percent` on the remaining
///   samples only, which it never saw. An over-parametrised model simulates almost exactly
///   like the true one (its extra coefficients come out near zero), so the largest fit alone
///   picks a too-large model most of the time; the winner is therefore the candidate with
///   the fewest parameters whose validation error ‖y − y_sim‖ is within a factor
///   (1 + `validation_tolerance`, default 1 %) of the best one's (Occam's rule on held-out data).
/// AIC is not consistent: with many samples it still picks a model with one or two spurious
/// parameters a good share of the time (Ljung 1999 §16.4); BIC's ln N penalty is consistent.
/// Ties go to the candidate met first (smaller na, then nb, then nk).
///
/// **Grid edge.** A winner at the largest value searched in some order (or at the smallest,
/// when that is above the natural minimum na = 0, nb = 1, nk = 0) may only be the best of a
/// grid that stops too early: `OrderSelection::on_grid_edge` is then set and `edge` names the
/// order(s) — widen the grid in that direction and select again. Orders the grid does not
/// vary (min = max) are not edges. The PEM counterpart is `select_pem_orders`
/// (ident/pem_order_selection.hpp).
///
/// Cost: G candidates, each one `fit_arx` (O(N·p²)) and one or two prediction/simulation
/// passes (O(N·p)); allocates O(N + G).
///
/// Errors: an empty or invalid grid, more than 20000 candidates, estimation_fraction outside
/// (0, 1), a negative validation_tolerance (`invalid_argument`); bad signals as `fit_arx`'s.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/fit_metrics.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"

namespace magctl::ident {

/// The ARX orders to try: every (na, nb, nk) with na_min ≤ na ≤ na_max, etc.
struct ArxOrderGrid {
  int na_min = 0, na_max = 4;
  int nb_min = 1, nb_max = 4;
  int nk_min = 0, nk_max = 4;
  bool intercept = false;
};

enum class OrderCriterion : std::uint8_t {
  aic,             ///< smallest N ln V + 2p on the whole record
  bic,             ///< smallest N ln V + p ln N on the whole record
  validation_fit,  ///< largest simulation fit on held-out data
};

[[nodiscard]] constexpr std::string_view to_string(OrderCriterion c) noexcept {
  switch (c) {
    case OrderCriterion::aic: return "aic";
    case OrderCriterion::bic: return "bic";
    case OrderCriterion::validation_fit: return "validation_fit";
  }
  return "?";
}

/// How `select_arx_orders` scores and picks.
struct OrderSelectionOptions {
  OrderCriterion criterion = OrderCriterion::aic;
  double estimation_fraction = 2.0 / 3.0;  ///< validation_fit: share of the record fitted on
  /// validation_fit: the smallest model whose validation error ‖y − y_sim‖ is within
  /// (1 + tolerance) of the best one's wins (see the file comment).
  double validation_tolerance = 0.01;
};

/// One row of the selection table.
template <Scalar S>
struct OrderCandidate {
  ArxOrders orders;
  bool ok = false;                         ///< false: the fit or its evaluation failed (see `error`)
  ErrorCode error = ErrorCode::invalid_argument;  ///< why, when !ok
  int parameters = 0;
  S loss = std::numeric_limits<S>::quiet_NaN();  ///< V on the scoring rows of the estimation data
  S aic = std::numeric_limits<S>::quiet_NaN();
  S bic = std::numeric_limits<S>::quiet_NaN();
  S fpe = std::numeric_limits<S>::quiet_NaN();
  S condition_number = std::numeric_limits<S>::quiet_NaN();
  S validation_fit_percent = std::numeric_limits<S>::quiet_NaN();  ///< validation_fit only
};

/// The winner and the whole table (candidates in grid order: na, then nb, then nk).
template <Scalar S>
struct OrderSelection {
  ArxOrders best;
  std::size_t best_index = 0;
  OrderCriterion criterion = OrderCriterion::aic;
  std::vector<OrderCandidate<S>> candidates;
  Index estimation_samples = 0;  ///< samples the models were fitted on
  Index scoring_start = 0;       ///< first row scored: T0 (aic/bic) or the validation start
  bool on_grid_edge = false;     ///< the winner lies on the edge of the grid (file comment)
  std::string edge;              ///< e.g. "na = 4 is the largest searched"; empty if not on an edge
};

namespace detail {
/// Appends "name = v is the largest (smallest) searched" to `out` when v is on the edge of
/// [lo, hi] (the lower edge only above `natural_min`); true if it is.
inline bool note_edge(std::string& out, const char* name, int v, int lo, int hi, int natural_min) {
  if (lo == hi) return false;
  const bool top = v == hi, bottom = v == lo && lo > natural_min;
  if (!top && !bottom) return false;
  if (!out.empty()) out += "; ";
  out += std::string(name) + " = " + std::to_string(v) + (top ? " is the largest searched" : " is the smallest searched");
  return true;
}

/// The held-out score of a fitted model: simulated over the whole record (`work`, N samples),
/// `normalized_fit_percent` over the samples from `n_est` on.
template <Scalar S, class Model>
[[nodiscard]] Result<S> held_out_fit(const Model& model, std::span<const S> u, std::span<const S> y, Index n_est,
                                     std::span<S> work) {
  MAGCTL_TRY(simulate(model, u, work));
  return normalized_fit_percent<S>(y.subspan(static_cast<std::size_t>(n_est)),
                                   std::span<const S>(work).subspan(static_cast<std::size_t>(n_est)));
}

/// Occam's rule on held-out data: among the fitted candidates whose validation error
/// (100 − fit, proportional to ‖y − y_sim‖) is within (1 + tolerance) of the best one's, the
/// fewest parameters; ties go to the better fit. `best` is the index of the best fit.
template <class Candidates>
[[nodiscard]] std::size_t parsimonious(const Candidates& candidates, std::size_t best, double tolerance) {
  const double limit = (100.0 - double(candidates[best].validation_fit_percent)) * (1.0 + tolerance);
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const auto& c = candidates[i];
    if (!c.ok || 100.0 - double(c.validation_fit_percent) > limit) continue;
    const auto& b = candidates[best];
    if (c.parameters < b.parameters ||
        (c.parameters == b.parameters && c.validation_fit_percent > b.validation_fit_percent))
      best = i;
  }
  return best;
}
}  // namespace detail

/// ARX order/delay selection over `grid` by `criterion` (file comment). A candidate that
/// cannot be fitted (rank deficiency, too few rows, an unstable simulation) stays in the
/// table with ok = false; if none can be fitted the first candidate's error is returned.
/// Errors: an empty or invalid grid, more than 20000 candidates, estimation_fraction outside
/// (0, 1), bad signals.
template <Scalar S>
[[nodiscard]] Result<OrderSelection<S>> select_arx_orders(std::type_identity_t<std::span<const S>> u,
                                                          std::type_identity_t<std::span<const S>> y,
                                                          const ArxOrderGrid& grid,
                                                          const OrderSelectionOptions& options = {}) {
  constexpr std::string_view who = "select_arx_orders";
  const OrderCriterion criterion = options.criterion;
  const double estimation_fraction = options.estimation_fraction;
  if (!(options.validation_tolerance >= 0.0))
    return make_error(ErrorCode::invalid_argument, who, ": validation_tolerance = ", options.validation_tolerance,
                      " must be >= 0");
  if (grid.na_min < 0 || grid.nb_min < 1 || grid.nk_min < 0 || grid.na_max < grid.na_min ||
      grid.nb_max < grid.nb_min || grid.nk_max < grid.nk_min)
    return make_error(ErrorCode::invalid_argument, who, ": the grid needs 0 <= na_min <= na_max, 1 <= nb_min <= nb_max, ",
                      "0 <= nk_min <= nk_max; got na ", grid.na_min, "..", grid.na_max, ", nb ", grid.nb_min, "..",
                      grid.nb_max, ", nk ", grid.nk_min, "..", grid.nk_max);
  const long long count = static_cast<long long>(grid.na_max - grid.na_min + 1) * (grid.nb_max - grid.nb_min + 1) *
                          (grid.nk_max - grid.nk_min + 1);
  if (count > 20000)
    return make_error(ErrorCode::invalid_argument, who, ": the grid has ", count, " candidates; at most 20000");
  if (criterion == OrderCriterion::validation_fit && !(estimation_fraction > 0.0 && estimation_fraction < 1.0))
    return make_error(ErrorCode::invalid_argument, who, ": estimation_fraction = ", estimation_fraction,
                      " must be in (0, 1)");
  MAGCTL_TRY(check_signals<S>(u, y, 2, who));
  MAGCTL_TRY(check_excitation<S>(u, who));

  const auto n = static_cast<Index>(y.size());
  const Index t0 = std::max<Index>(grid.na_max, Index(grid.nk_max) + grid.nb_max - 1);
  const bool validate = criterion == OrderCriterion::validation_fit;
  const Index n_est = validate ? static_cast<Index>(estimation_fraction * double(n)) : n;
  if (n_est - t0 < 2 || (validate && n - n_est < 2))
    return make_error(ErrorCode::insufficient_data, who, ": ", n, " samples are too few for the grid (largest lag ", t0,
                      validate ? ", with a validation split)" : ")");
  const auto ue = u.first(static_cast<std::size_t>(n_est));
  const auto ye = y.first(static_cast<std::size_t>(n_est));

  OrderSelection<S> sel;
  sel.criterion = criterion;
  sel.estimation_samples = n_est;
  sel.scoring_start = validate ? n_est : t0;
  sel.candidates.reserve(static_cast<std::size_t>(count));
  std::vector<S> work(static_cast<std::size_t>(n));
  bool have_best = false;
  double best_score = 0.0;
  Error first_error{};
  bool have_error = false;

  for (int na = grid.na_min; na <= grid.na_max; ++na)
    for (int nb = grid.nb_min; nb <= grid.nb_max; ++nb)
      for (int nk = grid.nk_min; nk <= grid.nk_max; ++nk) {
        OrderCandidate<S> c;
        c.orders = ArxOrders{na, nb, nk, grid.intercept};
        c.parameters = na + nb + (grid.intercept ? 1 : 0);
        auto fail = [&](const Error& err) {
          c.ok = false;
          c.error = err.code;
          if (!have_error) {
            first_error = err;
            have_error = true;
          }
          sel.candidates.push_back(c);
        };
        auto fit = fit_arx<S>(ue, ye, c.orders);
        if (!fit.ok()) {
          fail(fit.error());
          continue;
        }
        c.condition_number = fit->condition_number;
        // Loss on the common scoring rows t0 … n_est − 1 of the estimation data.
        const auto est_work = std::span<S>(work).first(static_cast<std::size_t>(n_est));
        if (auto st = residuals(fit->model, ue, ye, est_work); !st.ok()) {
          fail(st.error());
          continue;
        }
        double ss = 0.0;
        for (Index t = t0; t < n_est; ++t) ss += double(work[std::size_t(t)]) * double(work[std::size_t(t)]);
        auto ic = information_criteria<S>(S(ss / double(n_est - t0)), n_est - t0, c.parameters);
        if (!ic.ok()) {
          fail(ic.error());
          continue;
        }
        c.loss = ic->loss;
        c.aic = ic->aic;
        c.bic = ic->bic;
        c.fpe = ic->fpe;
        double score = 0.0;
        if (validate) {
          auto vf = detail::held_out_fit<S>(fit->model, u, y, n_est, std::span<S>(work));
          if (!vf.ok()) {
            fail(vf.error());
            continue;
          }
          c.validation_fit_percent = vf.value();
          score = -double(vf.value());
        } else {
          score = criterion == OrderCriterion::aic ? double(c.aic) : double(c.bic);
        }
        c.ok = true;
        if (!have_best || score < best_score) {
          have_best = true;
          best_score = score;
          sel.best_index = sel.candidates.size();
        }
        sel.candidates.push_back(c);
      }
  if (have_best && validate)
    sel.best_index = detail::parsimonious(sel.candidates, sel.best_index, options.validation_tolerance);
  if (have_best) {
    sel.best = sel.candidates[sel.best_index].orders;
    bool edge = detail::note_edge(sel.edge, "na", sel.best.na, grid.na_min, grid.na_max, 0);
    edge = detail::note_edge(sel.edge, "nb", sel.best.nb, grid.nb_min, grid.nb_max, 1) || edge;
    edge = detail::note_edge(sel.edge, "nk", sel.best.nk, grid.nk_min, grid.nk_max, 0) || edge;
    sel.on_grid_edge = edge;
  }
  if (!have_best) {
    Error e = first_error;
    Error out{e.code, {}};
    out.message << who << ": no candidate could be fitted; the first failed with: " << e.what();
    return out;
  }
  return sel;
}

}  // namespace magctl::ident
