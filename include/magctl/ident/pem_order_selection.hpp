#pragma once
/// \file ident/pem_order_selection.hpp
/// Order selection for prediction-error models (OE, BJ, ARMAX, ARIMAX; ident/pem.hpp) over a
/// grid of (na, nb, nc, nd, nf, nk), by the criteria of ident/order_selection.hpp:
///
/// | criterion        | each candidate is                                 | the winner               |
/// |------------------|---------------------------------------------------|--------------------------|
/// | `aic`            | fitted on the whole record: AIC = N ln V + 2p     | smallest AIC             |
/// | `bic`            | fitted on the whole record: BIC = N ln V + p ln N | smallest BIC             |
/// | `validation_fit` | fitted on the first `estimation_fraction`, simulated over the whole record, scored by `fit_percent` on the rest | fewest parameters within (1 + `validation_tolerance`) of the best validation error (Occam) |
///
/// V = (1/N) Σ ε² is `PemFit::cost`, over the same N = samples − d prediction errors for every
/// candidate (d is fixed by the grid), so the criteria compare like with like (Ljung, System
/// Identification, 2nd ed., §16.4, eqs. 16.33, 16.42; BIC's ln N penalty makes it consistent,
/// AIC's 2p tends to pick a parameter too many on long records). Ties go to the candidate met
/// first (na, nb, nc, nd, nf, nk increasing, nk fastest).
///
/// **Grid edge** as in `select_arx_orders`: `on_grid_edge` is set and `edge` names the
/// orders when the winner sits at the largest value searched (or at the smallest, above the
/// natural minimum: nb 1, the others 0) of an order the grid varies.
///
/// A candidate that cannot be fitted (rank deficiency — over-parametrised B/F cancel —, no
/// convergence, an invalid form such as na with nf) stays in the table with ok = false and its
/// error code. Cost: G fit_pem runs (each O(N·p) per evaluation, tens to hundreds of
/// evaluations) and one simulation each for `validation_fit`; at most 2000 candidates.

#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/fit_metrics.hpp"
#include "magctl/ident/order_selection.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/pem_types.hpp"
#include "magctl/ident/predict.hpp"

namespace magctl::ident {

/// The prediction-error orders to try: every combination within the ranges (inclusive);
/// diff and intercept are the same for all candidates.
struct PemOrderGrid {
  int na_min = 0, na_max = 0;
  int nb_min = 1, nb_max = 3;
  int nc_min = 0, nc_max = 0;
  int nd_min = 0, nd_max = 0;
  int nf_min = 1, nf_max = 3;
  int nk_min = 1, nk_max = 1;
  int diff = 0;
  bool intercept = false;
};

/// One row of the table.
template <Scalar S>
struct PemOrderCandidate {
  PemOrders orders;
  bool ok = false;                                ///< false: the fit or its scoring failed
  ErrorCode error = ErrorCode::invalid_argument;  ///< why, when !ok
  int parameters = 0;
  S loss = std::numeric_limits<S>::quiet_NaN();   ///< V on the estimation data
  S aic = std::numeric_limits<S>::quiet_NaN();
  S bic = std::numeric_limits<S>::quiet_NaN();
  S fpe = std::numeric_limits<S>::quiet_NaN();
  S validation_fit_percent = std::numeric_limits<S>::quiet_NaN();  ///< validation_fit only
};

/// The winner and the table (grid order).
template <Scalar S>
struct PemOrderSelection {
  PemOrders best;
  std::size_t best_index = 0;
  OrderCriterion criterion = OrderCriterion::bic;
  std::vector<PemOrderCandidate<S>> candidates;
  Index estimation_samples = 0;
  bool on_grid_edge = false;  ///< the winner lies on the edge of the grid (file comment)
  std::string edge;           ///< which orders, e.g. "nf = 3 is the largest searched"
};

/// Order selection over `grid` by `options.criterion` (file comment). Errors: an invalid or
/// empty grid, more than 2000 candidates, estimation_fraction outside (0, 1), bad signals;
/// no candidate fitted → the first candidate's error.
template <Scalar S>
[[nodiscard]] Result<PemOrderSelection<S>> select_pem_orders(std::type_identity_t<std::span<const S>> u,
                                                             std::type_identity_t<std::span<const S>> y,
                                                             const PemOrderGrid& grid,
                                                             const OrderSelectionOptions& options = {},
                                                             const PemOptions& pem_options = {}) {
  constexpr std::string_view who = "select_pem_orders";
  const OrderCriterion criterion = options.criterion;
  const bool validate = criterion == OrderCriterion::validation_fit;
  struct Range {
    const char* name;
    int lo, hi, natural_min;
  };
  const Range ranges[6] = {{"na", grid.na_min, grid.na_max, 0}, {"nb", grid.nb_min, grid.nb_max, 1},
                           {"nc", grid.nc_min, grid.nc_max, 0}, {"nd", grid.nd_min, grid.nd_max, 0},
                           {"nf", grid.nf_min, grid.nf_max, 0}, {"nk", grid.nk_min, grid.nk_max, 0}};
  long long count = 1;
  for (const Range& r : ranges) {
    if (r.lo < r.natural_min || r.hi < r.lo)
      return make_error(ErrorCode::invalid_argument, who, ": the grid needs ", r.natural_min, " <= ", r.name,
                        "_min <= ", r.name, "_max; got ", r.lo, "..", r.hi);
    count *= r.hi - r.lo + 1;
  }
  if (count > 2000)
    return make_error(ErrorCode::invalid_argument, who, ": the grid has ", count, " candidates; at most 2000");
  if (validate && !(options.estimation_fraction > 0.0 && options.estimation_fraction < 1.0))
    return make_error(ErrorCode::invalid_argument, who, ": estimation_fraction = ", options.estimation_fraction,
                      " must be in (0, 1)");
  if (!(options.validation_tolerance >= 0.0))
    return make_error(ErrorCode::invalid_argument, who, ": validation_tolerance = ", options.validation_tolerance,
                      " must be >= 0");
  MAGCTL_TRY(check_signals<S>(u, y, 2, who));
  const auto n = static_cast<Index>(y.size());
  const Index n_est = validate ? static_cast<Index>(options.estimation_fraction * double(n)) : n;
  if (validate && (n_est < 2 || n - n_est < 2))
    return make_error(ErrorCode::insufficient_data, who, ": ", n, " samples are too few for a validation split");
  const auto ue = u.first(static_cast<std::size_t>(n_est));
  const auto ye = y.first(static_cast<std::size_t>(n_est));

  PemOrderSelection<S> sel;
  sel.criterion = criterion;
  sel.estimation_samples = n_est;
  sel.candidates.reserve(static_cast<std::size_t>(count));
  std::vector<S> sim(validate ? y.size() : 0);
  bool have_best = false, have_error = false;
  double best_score = 0.0;
  Error first_error{};

  for (int na = grid.na_min; na <= grid.na_max; ++na)
    for (int nb = grid.nb_min; nb <= grid.nb_max; ++nb)
      for (int nc = grid.nc_min; nc <= grid.nc_max; ++nc)
        for (int nd = grid.nd_min; nd <= grid.nd_max; ++nd)
          for (int nf = grid.nf_min; nf <= grid.nf_max; ++nf)
            for (int nk = grid.nk_min; nk <= grid.nk_max; ++nk) {
              PemOrderCandidate<S> c;
              c.orders = PemOrders{na, nb, nc, nd, nf, nk, grid.diff, grid.intercept};
              c.parameters = c.orders.parameters();
              auto fail = [&](const Error& err) {
                c.error = err.code;
                if (!have_error) {
                  first_error = err;
                  have_error = true;
                }
                sel.candidates.push_back(c);
              };
              auto fit = fit_pem<S>(ue, ye, c.orders, pem_options);
              if (!fit.ok()) {
                fail(fit.error());
                continue;
              }
              auto ic = information_criteria<S>(fit->cost, fit->samples, c.parameters);
              if (!ic.ok()) {
                fail(ic.error());
                continue;
              }
              c.loss = ic->loss;
              c.aic = ic->aic;
              c.bic = ic->bic;
              c.fpe = ic->fpe;
              double score = criterion == OrderCriterion::aic ? double(c.aic) : double(c.bic);
              if (validate) {
                auto vf = detail::held_out_fit<S>(fit->model, u, y, n_est, std::span<S>(sim));
                if (!vf.ok()) {
                  fail(vf.error());
                  continue;
                }
                c.validation_fit_percent = vf.value();
                score = -double(vf.value());
              }
              c.ok = true;
              if (!have_best || score < best_score) {
                have_best = true;
                best_score = score;
                sel.best_index = sel.candidates.size();
              }
              sel.candidates.push_back(c);
            }
  if (!have_best) {
    Error out{first_error.code, {}};
    out.message << who << ": no candidate could be fitted; the first failed with: " << first_error.what();
    return out;
  }
  if (validate)  // Occam's rule on held-out data, as select_arx_orders
    sel.best_index = detail::parsimonious(sel.candidates, sel.best_index, options.validation_tolerance);
  sel.best = sel.candidates[sel.best_index].orders;
  const int chosen[6] = {sel.best.na, sel.best.nb, sel.best.nc, sel.best.nd, sel.best.nf, sel.best.nk};
  for (int i = 0; i < 6; ++i)
    if (detail::note_edge(sel.edge, ranges[i].name, chosen[i], ranges[i].lo, ranges[i].hi, ranges[i].natural_min))
      sel.on_grid_edge = true;
  return sel;
}

}  // namespace magctl::ident
