#pragma once
/// \file examples/identify/identify_app.hpp
/// magctl-identify as a function, so the program (identify.cpp), its tests and its fuzz target
/// run the same code without a process:
///
///     int run_identify(args, out, err, err_is_terminal)  // --data names a file on disk
///     int run_identify_on_text(args, csv_text, out, err) // --data names the text's source
///
/// `args` are the command-line arguments without the program name; progress lines go to `err`
/// when `err_is_terminal` or --progress. The CSV is read through io/csv.hpp, selecting the two
/// columns (only they are held, as double); the JSON model keys are io/model_json.hpp's, so
/// the --json output loads with `io::load_model`. The return value is the
/// exit status: 0 success, 1 bad data or identification failure (the message names the file,
/// and the line and column for CSV errors), 2 usage error (unknown flag, missing or bad value,
/// orders that do not fit the model). docs/tools.md is the reference and the contract.
///
/// What each model is fitted with:
/// | --model | estimator                                        | --select           | condition_number reported |
/// |---------|--------------------------------------------------|--------------------|---------------------------|
/// | fir     | `fit_fir` (QR least squares, na = 0)             | `select_arx_orders` | of the regressor         |
/// | arx     | `fit_arx` (QR least squares)                     | `select_arx_orders` | of the regressor         |
/// | armax   | `fit_pem` (prediction-error minimisation, NLopt) | `select_pem_orders` | of the Jacobian ∂ε/∂θ at θ̂ |
/// | oe, bj  | `fit_pem`                                        | `select_pem_orders` | of the Jacobian ∂ε/∂θ at θ̂ |
/// With --diff d > 0 the FIR/ARX regression runs on ∇ᵈu, ∇ᵈy (an ARIMAX model). BIC and FPE
/// are ident's (`assess`, Ljung 1999 §16.4), the residual verdicts `ResidualTest`'s summaries.

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/core/error.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/ident/difference.hpp"
#include "magctl/ident/order_selection.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/pem_order_selection.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/ident/quality.hpp"
#include "magctl/io/csv.hpp"
#include "magctl/io/model_json.hpp"

#include "../common/output_file.hpp"

namespace magctl::tools {

using io::CsvOptions;
using io::CsvTable;
using io::printable;

// ---------------------------------------------------------------------------------------------
// Command line

/// Exit statuses of magctl-identify.
enum ExitStatus : int { exit_ok = 0, exit_failure = 1, exit_usage = 2 };

/// --fs range: a sample every 32 years to a terahertz converter.
inline constexpr double min_fs_hz = 1e-9;
inline constexpr double max_fs_hz = 1e12;

/// Largest orders the tool accepts (a `PolyModel` polynomial holds 24 coefficients); the dead
/// time is bounded by ident::max_dead_time, as in every estimator.
inline constexpr int max_poly_order = default_max_coeffs - 1;
inline constexpr int max_nb = default_max_coeffs;
inline constexpr int max_diff = 2;

/// The parsed command line. Orders are absent unless given.
struct IdentifyOptions {
  std::string data;
  ident::ModelKind model = ident::ModelKind::arx;
  std::optional<int> na, nb, nc, nd, nf, nk;
  int diff = 0;
  bool intercept = false;
  std::string input_col = "u";
  std::string output_col = "y";
  bool select = false;
  ident::OrderCriterion criterion = ident::OrderCriterion::aic;
  std::optional<double> fs;  ///< sample rate in Hz (--fs)
  bool progress = false;
  bool json = false;
  bool help = false;
};

inline constexpr std::string_view identify_usage =
    "usage: magctl-identify --data FILE.csv --model arx|fir|oe|armax|bj [orders] [options]\n"
    "orders (MATLAB idpoly: nb counts B's coefficients, na nc nd nf the non-leading ones):\n"
    "  --na N --nb N --nc N --nd N --nf N   polynomial orders; each model needs its own:\n"
    "                                       fir: nb nk   arx: na nb nk   armax: na nb nc nk\n"
    "                                       oe: nb nf nk   bj: nb nc nd nf nk\n"
    "  --nk N                               dead time in samples (B applies to u(t-nk))\n"
    "options:\n"
    "  --diff N          differencing order of an ARIMAX model (0..2, default 0)\n"
    "  --intercept       estimate a constant (the thesis's intercept b)\n"
    "  --input-col NAME  CSV column of the input u (default u)\n"
    "  --output-col NAME CSV column of the output y (default y)\n"
    "  --select          choose orders over a grid bounded by the given orders\n"
    "                    (fir/arx: ARX fits over na, nb, nk; armax/oe/bj: prediction-error\n"
    "                    fits over every order of the model, each from its least value)\n"
    "  --criterion C     with --select: aic (default), bic, or holdout (simulation fit on\n"
    "                    the last third of the record, models fitted on the first two)\n"
    "  --fs HZ           sample rate, 1e-9 to 1e12 (written as sample_time = 1/HZ seconds)\n"
    "  --progress        report the steps of the fit on stderr (default when it is a terminal)\n"
    "  --json            print one JSON object instead of the summary\n"
    "  --help            print this text\n"
    "exit status: 0 success, 1 bad data, identification failure or stdout not written, 2 usage error\n";

namespace detail {

inline Result<int> parse_int_flag(std::string_view flag, std::string_view text, int lo, int hi) {
  int v = 0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, v);
  if (ec == std::errc::result_out_of_range || (ec == std::errc() && ptr == last && (v < lo || v > hi)))
    return make_error(ErrorCode::invalid_argument, flag, " ", printable(text), ": must be an integer in [", lo, ", ",
                      hi, "]");
  if (ec != std::errc() || ptr != last || text.empty())
    return make_error(ErrorCode::invalid_argument, flag, " ", printable(text), ": not an integer");
  return v;
}

inline Result<double> parse_positive_flag(std::string_view flag, std::string_view text) {
  double v = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, v, std::chars_format::general);
  if (ec != std::errc() || ptr != last || text.empty() || !std::isfinite(v) || !(v > 0.0))
    return make_error(ErrorCode::invalid_argument, flag, " ", printable(text), ": must be a positive number");
  return v;
}

inline std::optional<ident::OrderCriterion> parse_criterion(std::string_view s) {
  if (s == "aic") return ident::OrderCriterion::aic;
  if (s == "bic") return ident::OrderCriterion::bic;
  if (s == "holdout") return ident::OrderCriterion::validation_fit;
  return std::nullopt;
}

/// The --criterion spelling of `c`.
constexpr std::string_view criterion_name(ident::OrderCriterion c) noexcept {
  return c == ident::OrderCriterion::validation_fit ? "holdout" : ident::to_string(c);
}

inline std::optional<ident::ModelKind> parse_model(std::string_view s) {
  using ident::ModelKind;
  for (ModelKind k : {ModelKind::fir, ModelKind::arx, ModelKind::armax, ModelKind::oe, ModelKind::bj})
    if (ident::to_string(k) == s) return k;
  return std::nullopt;
}

/// Which orders a model has: na, nb, nc, nd, nf (nk always).
struct ModelOrders {
  bool na, nb, nc, nd, nf;
};
constexpr ModelOrders orders_of(ident::ModelKind k) noexcept {
  using ident::ModelKind;
  switch (k) {
    case ModelKind::fir: return {false, true, false, false, false};
    case ModelKind::arx: return {true, true, false, false, false};
    case ModelKind::armax: return {true, true, true, false, false};
    case ModelKind::oe: return {false, true, false, false, true};
    case ModelKind::bj: return {false, true, true, true, true};
  }
  return {false, true, false, false, false};
}

}  // namespace detail

/// Parses the arguments (without the program name). Errors are usage errors (exit 2).
[[nodiscard]] inline Result<IdentifyOptions> parse_identify_args(std::span<const std::string_view> args) {
  IdentifyOptions o;
  bool have_data = false, have_model = false;
  std::vector<std::string_view> seen;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string_view arg = args[i];
    if (arg == "-h" || arg == "--help") {
      o.help = true;
      return o;
    }
    if (arg.substr(0, 2) != "--")
      return make_error(ErrorCode::invalid_argument, "unexpected argument '", printable(arg),
                        "' (every argument is a --flag)");
    std::optional<std::string_view> inline_value;
    if (const auto eq = arg.find('='); eq != std::string_view::npos) {
      inline_value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    }
    const std::string_view flag = arg;
    const bool is_switch = flag == "--intercept" || flag == "--select" || flag == "--json" || flag == "--progress";
    const bool takes_value = flag == "--data" || flag == "--model" || flag == "--na" || flag == "--nb" ||
                             flag == "--nc" || flag == "--nd" || flag == "--nf" || flag == "--nk" ||
                             flag == "--diff" || flag == "--input-col" || flag == "--output-col" ||
                             flag == "--fs" || flag == "--criterion";
    if (!is_switch && !takes_value)
      return make_error(ErrorCode::invalid_argument, "unknown flag '", printable(flag), "'");
    if (std::find(seen.begin(), seen.end(), flag) != seen.end())
      return make_error(ErrorCode::invalid_argument, flag, " given twice");
    seen.push_back(flag);
    if (is_switch) {
      if (inline_value) return make_error(ErrorCode::invalid_argument, flag, " takes no value");
      if (flag == "--intercept") o.intercept = true;
      if (flag == "--select") o.select = true;
      if (flag == "--json") o.json = true;
      if (flag == "--progress") o.progress = true;
      continue;
    }
    std::string_view value;
    if (inline_value) {
      value = *inline_value;
    } else {
      if (i + 1 >= args.size() || args[i + 1].substr(0, 2) == "--")
        return make_error(ErrorCode::invalid_argument, flag, " needs a value");
      value = args[++i];
    }
    if (flag == "--data") {
      if (value.empty()) return make_error(ErrorCode::invalid_argument, "--data needs a file name");
      o.data = std::string(value);
      have_data = true;
    } else if (flag == "--model") {
      auto k = detail::parse_model(value);
      if (!k)
        return make_error(ErrorCode::invalid_argument, "--model ", printable(value),
                          ": expected one of arx, fir, oe, armax, bj");
      o.model = *k;
      have_model = true;
    } else if (flag == "--fs") {
      auto v = detail::parse_positive_flag(flag, value);
      if (!v.ok()) return v.error();
      // 1/fs is printed and saved as the sample time: a rate whose period overflows (1e-320)
      // or that no sampled record has is refused, not written as "inf s".
      if (!(*v >= min_fs_hz && *v <= max_fs_hz))
        return make_error(ErrorCode::invalid_argument, flag, " ", printable(value), ": must be between ",
                          min_fs_hz, " and ", max_fs_hz, " Hz (sample time ", 1 / max_fs_hz, " to ", 1 / min_fs_hz,
                          " s)");
      o.fs = *v;
    } else if (flag == "--criterion") {
      auto c = detail::parse_criterion(value);
      if (!c)
        return make_error(ErrorCode::invalid_argument, "--criterion ", printable(value),
                          ": expected one of aic, bic, holdout");
      o.criterion = *c;
    } else if (flag == "--input-col" || flag == "--output-col") {
      if (value.empty()) return make_error(ErrorCode::invalid_argument, flag, " needs a column name");
      (flag == "--input-col" ? o.input_col : o.output_col) = std::string(value);
    } else {
      const bool is_nb = flag == "--nb", is_nk = flag == "--nk", is_diff = flag == "--diff";
      const int lo = is_nb ? 1 : 0;
      const int hi = is_nb ? max_nb : is_nk ? ident::max_dead_time : is_diff ? max_diff : max_poly_order;
      auto v = detail::parse_int_flag(flag, value, lo, hi);
      if (!v.ok()) return v.error();
      if (flag == "--na") o.na = *v;
      if (flag == "--nb") o.nb = *v;
      if (flag == "--nc") o.nc = *v;
      if (flag == "--nd") o.nd = *v;
      if (flag == "--nf") o.nf = *v;
      if (is_nk) o.nk = *v;
      if (is_diff) o.diff = *v;
    }
  }
  if (!have_data) return make_error(ErrorCode::invalid_argument, "--data FILE.csv is required");
  if (!have_model) return make_error(ErrorCode::invalid_argument, "--model arx|fir|oe|armax|bj is required");
  if (std::find(seen.begin(), seen.end(), "--criterion") != seen.end() && !o.select)
    return make_error(ErrorCode::invalid_argument, "--criterion needs --select");
  if (o.input_col == o.output_col)
    return make_error(ErrorCode::invalid_argument, "--input-col and --output-col both name column '",
                      printable(o.input_col), "'");

  // Each model's own orders are required (with --select: bounds, some defaulted); the orders it
  // does not have must be absent or 0.
  const auto has = detail::orders_of(o.model);
  const std::string_view m = ident::to_string(o.model);
  const struct {
    std::optional<int>* value;
    bool needed;
    const char* flag;
  } orders[] = {{&o.na, has.na, "--na"}, {&o.nb, has.nb, "--nb"}, {&o.nc, has.nc, "--nc"},
                {&o.nd, has.nd, "--nd"}, {&o.nf, has.nf, "--nf"}, {&o.nk, true, "--nk"}};
  for (const auto& [value, needed, flag] : orders) {
    if (!needed && value->has_value() && **value != 0)
      return make_error(ErrorCode::invalid_argument, flag, " ", **value, ": a ", m, " model has no such polynomial");
    if (!needed) *value = 0;
  }
  if (o.select) {
    // Bounds of the search; defaults for fir/arx (na, nb, nk) and the dead time.
    const bool linear = o.model == ident::ModelKind::fir || o.model == ident::ModelKind::arx;
    if (!o.nk) o.nk = 10;
    if (linear && !o.nb) o.nb = 4;
    if (o.model == ident::ModelKind::arx && !o.na) o.na = 4;
  }
  for (const auto& [value, needed, flag] : orders)
    if (needed && !value->has_value())
      return make_error(ErrorCode::invalid_argument, "--model ", m, " needs ", flag,
                        " (fir: nb nk; arx: na nb nk; armax: na nb nc nk; oe: nb nf nk; bj: nb nc nd nf nk)");
  if (o.model == ident::ModelKind::arx && *o.na == 0)
    return make_error(ErrorCode::invalid_argument, "--model arx --na 0 is a FIR model: use --model fir");
  return o;
}

// ---------------------------------------------------------------------------------------------
// Identification

/// What the tool reports about the identified model.
struct IdentifyReport {
  ident::PolyModel<double> model;
  std::vector<double> std_errors;  ///< [a.., b.., c.., d.., f.., intercept?] where available
  Eigen::MatrixXd covariance;      ///< of the same parameters, where the estimator gives it (else 0 × 0)
  double fit_percent = 0.0;
  double prediction_fit_percent = 0.0;
  double noise_variance = 0.0;
  ident::InformationCriteria<double> criteria;
  std::optional<double> condition_number;
  std::string condition_source;  ///< what the condition number is of (regressor or Jacobian)
  std::optional<ident::ResidualTest<double>> residuals;
  std::string residual_error;    ///< why the residual test could not run, if it could not
  std::optional<int> iterations; ///< PEM only
  std::string stop_reason;       ///< PEM only
  /// With --select: the search, from `select_arx_orders` (fir/arx) or `select_pem_orders`.
  struct Selection {
    std::string_view family;  ///< "ARX" or "prediction-error"
    ident::OrderCriterion criterion = ident::OrderCriterion::aic;
    std::size_t candidates = 0, fitted = 0;
    ident::PemOrders best;
    bool on_grid_edge = false;
    std::string edge;  ///< ident's wording, e.g. "nk = 1 is the largest searched"
    struct Row {
      ident::PemOrders orders;
      double aic, bic, holdout_fit, condition;
    };
    std::vector<Row> ranked;  ///< the five best by the criterion
  };
  std::optional<Selection> selection;
  std::size_t samples = 0;
  std::vector<std::string> warnings;  ///< printed with the summary, "warnings" in JSON
};

/// Condition numbers above this draw a warning (see docs/tools.md, "Warnings").
inline constexpr double ill_conditioned = 1e4;

/// Progress lines ("magctl-identify: fitting ...") to `out`, when it is set.
struct Progress {
  std::ostream* out = nullptr;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();

  void say(std::string_view what) const {
    if (out == nullptr) return;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    char stamp[32];
    std::snprintf(stamp, sizeof stamp, "[%7.2f s] ", s);
    *out << "magctl-identify: " << stamp << what << std::endl;  // flushed: it is read live
  }
};

namespace detail {

inline ident::PemOrders pem_orders(const ident::ArxOrders& a) noexcept {
  ident::PemOrders p;
  p.na = a.na;
  p.nb = a.nb;
  p.nk = a.nk;
  p.intercept = a.intercept;
  return p;
}
inline const ident::PemOrders& pem_orders(const ident::PemOrders& p) noexcept { return p; }

/// The score a candidate is ranked by (smaller is better).
inline double selection_score(const IdentifyReport::Selection::Row& c, ident::OrderCriterion k) {
  switch (k) {
    case ident::OrderCriterion::aic: return c.aic;
    case ident::OrderCriterion::bic: return c.bic;
    case ident::OrderCriterion::validation_fit: return -c.holdout_fit;
  }
  return c.aic;
}

}  // namespace detail

/// Fits the model the options ask for to (u, y) and assesses it. Errors (exit 1) carry the
/// library's message.
[[nodiscard]] inline Result<IdentifyReport> identify(const IdentifyOptions& o, std::span<const double> u,
                                                     std::span<const double> y, const Progress& progress = {}) {
  using ident::ModelKind;
  IdentifyReport rep;
  rep.samples = u.size();
  const bool linear = o.model == ModelKind::fir || o.model == ModelKind::arx;

  // The data the linear regression sees: ∇ᵈu, ∇ᵈy.
  std::vector<double> du, dy;
  std::span<const double> ur = u, yr = y;
  if (o.diff > 0) {
    auto dur = ident::difference<double>(u, o.diff);
    if (!dur.ok()) return dur.error();
    auto dyr = ident::difference<double>(y, o.diff);
    if (!dyr.ok()) return dyr.error();
    du = std::move(dur.value());
    dy = std::move(dyr.value());
    ur = du;
    yr = dy;
  }

  ident::ArxOrders orders{*o.na, *o.nb, *o.nk, o.intercept};
  if (o.select) {
    // The grid: each order from its smallest meaningful value to the bound given.
    ident::OrderSelectionOptions so;
    so.criterion = o.criterion;
    IdentifyReport::Selection out;
    out.criterion = o.criterion;
    auto rank = [&](auto& candidates, auto condition_of) {
      for (const auto& c : candidates) {
        if (!c.ok) continue;
        ++out.fitted;
        out.ranked.push_back({detail::pem_orders(c.orders), c.aic, c.bic, c.validation_fit_percent, condition_of(c)});
      }
      out.candidates = candidates.size();
      std::stable_sort(out.ranked.begin(), out.ranked.end(), [&](const auto& a, const auto& b) {
        return detail::selection_score(a, o.criterion) < detail::selection_score(b, o.criterion);
      });
      if (out.ranked.size() > 5) out.ranked.resize(5);
    };
    if (linear) {
      ident::ArxOrderGrid grid;
      grid.intercept = o.intercept;
      grid.nk_min = 0;
      grid.nk_max = *o.nk;
      grid.na_min = o.model == ModelKind::arx ? 1 : 0;
      grid.na_max = *o.na;
      grid.nb_max = *o.nb;
      const long long count = static_cast<long long>(grid.na_max - grid.na_min + 1) *
                              (grid.nb_max - grid.nb_min + 1) * (grid.nk_max - grid.nk_min + 1);
      progress.say("selecting orders: " + std::to_string(count) + " ARX candidates by " +
                   std::string(detail::criterion_name(o.criterion)));
      auto sel = ident::select_arx_orders<double>(ur, yr, grid, so);
      if (!sel.ok()) return sel.error();
      rank(sel->candidates, [](const auto& c) { return double(c.condition_number); });
      out.family = "ARX";
      out.best = detail::pem_orders(sel->best);
      out.on_grid_edge = sel->on_grid_edge;
      out.edge = sel->edge;
      orders = sel->best;
    } else {
      ident::PemOrderGrid grid;
      grid.na_min = o.model == ModelKind::armax ? 1 : 0;
      grid.na_max = *o.na;
      grid.nb_max = *o.nb;
      grid.nc_max = *o.nc;
      grid.nd_max = *o.nd;
      grid.nf_min = *o.nf > 0 ? 1 : 0;
      grid.nf_max = *o.nf;
      grid.nk_min = 0;
      grid.nk_max = *o.nk;
      grid.diff = o.diff;
      grid.intercept = o.intercept;
      const long long count = static_cast<long long>(grid.na_max - grid.na_min + 1) *
                              (grid.nb_max - grid.nb_min + 1) * (grid.nc_max - grid.nc_min + 1) *
                              (grid.nd_max - grid.nd_min + 1) * (grid.nf_max - grid.nf_min + 1) *
                              (grid.nk_max - grid.nk_min + 1);
      progress.say("selecting orders: " + std::to_string(count) + " prediction-error fits by " +
                   std::string(detail::criterion_name(o.criterion)) + " (this is the long part)");
      auto sel = ident::select_pem_orders<double>(u, y, grid, so);
      if (!sel.ok()) return sel.error();
      rank(sel->candidates, [](const auto&) { return std::numeric_limits<double>::quiet_NaN(); });
      out.family = "prediction-error";
      out.best = sel->best;
      out.on_grid_edge = sel->on_grid_edge;
      out.edge = sel->edge;
    }
    if (out.on_grid_edge)
      rep.warnings.push_back("order selection: " + out.edge +
                             ": the winner is on the edge of the grid, a better order may lie beyond it; "
                             "search again with a wider bound");
    rep.selection = std::move(out);
  }

  progress.say("fitting " + std::string(ident::to_string(o.model)) + " to " + std::to_string(u.size()) + " samples" +
               (linear ? " (least squares)" : " (prediction-error minimisation)"));
  if (linear) {
    auto fit = o.model == ModelKind::fir ? ident::fit_fir<double>(ur, yr, orders.nb, orders.nk, orders.intercept)
                                         : ident::fit_arx<double>(ur, yr, orders);
    if (!fit.ok()) return fit.error();
    rep.model = fit->model;
    rep.model.diff = o.diff;
    rep.std_errors.assign(fit->std_errors.data(), fit->std_errors.data() + fit->std_errors.size());
    [&](const auto& f) {  // ArxFit's covariance, in the ident versions that give it
      if constexpr (requires { f.covariance; }) rep.covariance = f.covariance;
    }(*fit);
    for (const auto& w : fit->warnings) rep.warnings.push_back(w);
    rep.condition_number = fit->condition_number;
    rep.condition_source = "regressor";
  } else {
    ident::PemOrders po;
    if (rep.selection) {
      po = rep.selection->best;
    } else {
      po.na = *o.na;
      po.nb = *o.nb;
      po.nc = *o.nc;
      po.nd = *o.nd;
      po.nf = *o.nf;
      po.nk = *o.nk;
    }
    po.diff = o.diff;
    po.intercept = o.intercept;
    auto fit = ident::fit_pem<double>(u, y, po);
    if (!fit.ok()) return fit.error();
    rep.model = fit->model;
    rep.std_errors.assign(fit->std_errors.data(), fit->std_errors.data() + fit->std_errors.size());
    rep.covariance = fit->covariance;
    rep.condition_number = fit->condition_number;
    rep.condition_source = "Jacobian of the prediction errors at the estimate";
    rep.iterations = fit->iterations;
    rep.stop_reason = std::string(fit->stop_reason);
    progress.say(std::to_string(fit->iterations) + " iterations, " + std::to_string(fit->evaluations) +
                 " evaluations: " + rep.stop_reason);
  }
  progress.say("assessing the model (simulation, prediction, residual tests)");

  // Quality. A model whose simulation or predictor diverges (an unstable F or A, a C with
  // roots outside the unit circle) is still reported: the numbers that cannot be computed are
  // NaN (null in JSON) and a warning says why.
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  if (auto q = ident::assess<double>(rep.model, u, y, o.intercept); q.ok()) {
    rep.fit_percent = q->fit_percent;
    rep.prediction_fit_percent = q->prediction_fit_percent;
    rep.noise_variance = q->noise_variance;
    rep.criteria = q->criteria;
  } else {
    auto sim = ident::fit_percent<double>(rep.model, u, y);
    rep.fit_percent = sim.ok() ? *sim : nan;
    if (!sim.ok()) rep.warnings.push_back("simulation fit not available: " + std::string(sim.error().what()));
    auto pred = ident::prediction_fit_percent<double>(rep.model, u, y);
    rep.prediction_fit_percent = pred.ok() ? *pred : nan;
    if (!pred.ok()) rep.warnings.push_back("prediction fit not available: " + std::string(pred.error().what()));
    rep.noise_variance = nan;
    rep.criteria.loss = rep.criteria.aic = rep.criteria.bic = rep.criteria.fpe = nan;
    rep.criteria.samples = static_cast<Index>(u.size()) - rep.model.diff;
    rep.criteria.parameters = ident::parameter_count(rep.model, o.intercept);
    if (sim.ok() && pred.ok())
      rep.warnings.push_back("noise variance and AIC not available: " + std::string(q.error().what()));
  }
  if (rep.condition_number && *rep.condition_number > ill_conditioned) {
    char text[200];
    std::snprintf(text, sizeof text,
                  "condition number %.3g > %.0e: a relative error of 1e-4 in the data (a 14-bit converter) can "
                  "change the coefficients completely; the input does not excite these orders",
                  *rep.condition_number, ill_conditioned);
    rep.warnings.emplace_back(text);
  }

  const int max_lag = 25;
  auto rt = ident::residual_test<double>(rep.model, u, y, max_lag);
  if (rt.ok()) {
    rep.residuals = std::move(rt.value());
  } else {
    rep.residual_error = std::string(rt.error().what());
  }
  return rep;
}

// ---------------------------------------------------------------------------------------------
// Output

namespace detail {

inline std::string number(double v, const char* fmt = "%.6g") {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v < 0 ? "-inf" : "inf");
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

/// "1 - 1.2872 q^-1 + 0.29768 q^-2"
inline std::string poly_text(const Polynomial<double>& p) {
  std::string s;
  for (Index i = 0; i < p.size(); ++i) {
    const double c = p[i];
    if (i == 0) {
      s += number(c);
    } else {
      s += c < 0 ? " - " : " + ";
      s += number(std::abs(c));
      s += " q^-" + std::to_string(i);
    }
  }
  return s;
}

inline nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }



}  // namespace detail

/// The readable summary.
inline void print_summary(std::ostream& out, const IdentifyOptions& o, const IdentifyReport& r) {
  using detail::number;
  using ident::ModelKind;
  const auto& m = r.model;
  const auto has = detail::orders_of(o.model);
  out << "magctl-identify: " << o.data << ", " << r.samples << " samples, input '" << o.input_col << "', output '"
      << o.output_col << "'\n";
  if (r.selection) {
    const auto& s = *r.selection;
    // The orders this model kind has, in the order of the column heads.
    const std::pair<const char*, int ident::PemOrders::*> columns[] = {
        {"na", &ident::PemOrders::na}, {"nb", &ident::PemOrders::nb}, {"nc", &ident::PemOrders::nc},
        {"nd", &ident::PemOrders::nd}, {"nf", &ident::PemOrders::nf}, {"nk", &ident::PemOrders::nk}};
    const bool shown[] = {has.na, true, has.nc, has.nd, has.nf, true};
    out << "order selection by " << detail::criterion_name(s.criterion) << " over " << s.candidates << " " << s.family
        << " candidates (" << s.fitted << " fitted):";
    for (std::size_t k = 0; k < 6; ++k)
      if (shown[k]) out << (k == 0 || (k == 1 && !shown[0]) ? " " : ", ") << columns[k].first << " = " << s.best.*(columns[k].second);
    out << "\n  best candidates:  ";
    for (std::size_t k = 0; k < 6; ++k)
      if (shown[k]) out << "  " << columns[k].first;
    out << "          AIC          BIC  holdout fit  condition\n";
    for (const auto& c : s.ranked) {
      out << "                   ";
      for (std::size_t k = 0; k < 6; ++k) {
        if (!shown[k]) continue;
        char cell[16];
        std::snprintf(cell, sizeof cell, " %3d", c.orders.*(columns[k].second));
        out << cell;
      }
      char line[128];
      std::snprintf(line, sizeof line, " %12.1f %12.1f %12s %10s\n", c.aic, c.bic,
                    std::isfinite(c.holdout_fit) ? (number(c.holdout_fit, "%.2f") + " %").c_str() : "-",
                    std::isfinite(c.condition) ? number(c.condition, "%.3g").c_str() : "-");
      out << line;
    }
  }
  if (o.fs) out << "sample rate " << number(*o.fs) << " Hz (sample time " << number(1.0 / *o.fs) << " s)\n";
  out << "model: " << ident::to_string(o.model) << " (";
  bool first = true;
  auto order = [&](const char* name, int v) {
    out << (first ? "" : ", ") << name << " = " << v;
    first = false;
  };
  if (has.na) order("na", m.a.order());
  order("nb", static_cast<int>(m.b.size()));
  if (has.nc) order("nc", m.c.order());
  if (has.nd) order("nd", m.d.order());
  if (has.nf) order("nf", m.f.order());
  order("nk", m.nk);
  if (m.diff > 0) order("diff", m.diff);
  out << ")\n";

  std::string equation = "  ";
  const std::string w = m.diff == 0 ? "y(t)" : m.diff == 1 ? "(1 - q^-1) y(t)" : "(1 - q^-1)^2 y(t)";
  const std::string ut = m.nk == 0 ? "u(t)" : "u(t-" + std::to_string(m.nk) + ")";
  const std::string v = m.diff == 0 ? ut : (m.diff == 1 ? "(1 - q^-1) " : "(1 - q^-1)^2 ") + ut;
  equation += has.na ? "A(q) " + w : w;
  equation += " = B(q)";
  if (has.nf) equation += "/F(q)";
  equation += " " + v;
  if (o.intercept) equation += " + intercept";
  if (has.nc && has.nd) equation += " + C(q)/D(q) e(t)";
  else if (has.nc) equation += " + C(q) e(t)";
  else if (has.nd) equation += " + 1/D(q) e(t)";
  else equation += " + e(t)";
  out << equation << "\n";
  if (has.na) out << "  A(q) = " << detail::poly_text(m.a) << "\n";
  out << "  B(q) = " << detail::poly_text(m.b) << "\n";
  if (has.nc) out << "  C(q) = " << detail::poly_text(m.c) << "\n";
  if (has.nd) out << "  D(q) = " << detail::poly_text(m.d) << "\n";
  if (has.nf) out << "  F(q) = " << detail::poly_text(m.f) << "\n";
  if (o.intercept) out << "  intercept = " << number(m.intercept) << "\n";
  if (!r.std_errors.empty()) {
    out << "  standard errors (";
    std::string names;
    auto add = [&](bool present, const char* name) {
      if (!present) return;
      if (!names.empty()) names += ", ";
      names += name;
    };
    add(m.a.order() > 0, "a1..");
    add(true, "b0..");
    add(m.c.order() > 0, "c1..");
    add(m.d.order() > 0, "d1..");
    add(m.f.order() > 0, "f1..");
    add(o.intercept, "intercept");
    out << names << "):";
    for (double s : r.std_errors) out << " " << number(s, "%.3g");
    out << "\n";
  }
  char line[160];
  std::snprintf(line, sizeof line, "fit (simulation from u alone):        %8.2f %%\n", r.fit_percent);
  out << line;
  std::snprintf(line, sizeof line, "fit (one-step-ahead prediction):      %8.2f %%\n", r.prediction_fit_percent);
  out << line;
  out << "noise variance:                       " << number(r.noise_variance) << "\n";
  out << "AIC (N ln V + 2p):                    " << number(r.criteria.aic, "%.2f") << "   (N = " << r.criteria.samples
      << ", p = " << r.criteria.parameters << ", V = " << number(r.criteria.loss) << ")\n";
  out << "BIC (N ln V + p ln N):                " << number(r.criteria.bic, "%.2f") << "\n";
  out << "FPE (V (1 + p/N)/(1 - p/N)):          " << number(r.criteria.fpe) << "\n";
  out << "condition number:                     "
      << (r.condition_number ? number(*r.condition_number, "%.4g") + " (" + r.condition_source + ")" : std::string("n/a"))
      << "\n";
  if (r.iterations)
    out << "prediction-error minimisation:        " << *r.iterations << " iterations, stopped: " << r.stop_reason << "\n";
  if (r.residuals) {
    const auto& t = *r.residuals;
    out << "residual tests (99 % bounds, lags up to " << t.max_lag << ", N = " << t.samples << "):\n";
    out << "  " << t.whiteness_summary() << "\n";
    out << "  " << t.independence_summary() << "\n";
  } else {
    out << "residual tests: not run (" << r.residual_error << ")\n";
  }
  for (const auto& w : r.warnings) out << "warning: " << w << "\n";
}

/// The identified model as a model file holds it (io/model_json.hpp).
[[nodiscard]] inline io::IdentifiedModel identified_model(const IdentifyOptions& o, const IdentifyReport& r) {
  io::IdentifiedModel m;
  m.model = r.model;
  m.model.kind = o.model;
  m.intercept_estimated = o.intercept;
  if (o.fs) m.sample_time = 1.0 / *o.fs;
  const auto p = static_cast<std::size_t>(io::parameter_count(m));
  if (r.std_errors.size() == p) m.std_errors = r.std_errors;
  if (r.covariance.rows() == Index(p) && r.covariance.cols() == Index(p)) m.covariance = r.covariance;
  return m;
}

/// The --json object (the keys of docs/tools.md, "Output"): the model keys of
/// io::model_to_json, then the fit's statistics.
[[nodiscard]] inline nlohmann::json report_json(const IdentifyOptions& o, const IdentifyReport& r) {
  using detail::finite_or_null;
  nlohmann::json j = io::model_to_json(identified_model(o, r));
  j["fit_percent"] = finite_or_null(r.fit_percent);
  j["prediction_fit_percent"] = finite_or_null(r.prediction_fit_percent);
  j["noise_variance"] = finite_or_null(r.noise_variance);
  j["aic"] = finite_or_null(r.criteria.aic);
  j["bic"] = finite_or_null(r.criteria.bic);
  j["fpe"] = finite_or_null(r.criteria.fpe);
  j["condition_number"] = r.condition_number ? finite_or_null(*r.condition_number) : nlohmann::json();
  j["samples"] = r.samples;
  if (r.residuals) {
    const auto& t = *r.residuals;
    j["residual_test"] = {{"max_lag", t.max_lag},
                          {"whiteness_passed", t.whiteness_passed},
                          {"whiteness_outside", t.whiteness_outside},
                          {"independence_passed", t.independence_passed},
                          {"independence_outside", t.independence_outside},
                          {"whiteness_bound", finite_or_null(t.whiteness_bound)},
                          {"independence_bound", finite_or_null(t.independence_bound)},
                          {"whiteness_allowed", t.whiteness_allowed},
                          {"independence_allowed", t.independence_allowed},
                          {"whiteness_max", finite_or_null(t.whiteness_max)},
                          {"independence_max", finite_or_null(t.independence_max)},
                          {"whiteness_worst_lag", t.whiteness_worst_lag},
                          {"independence_worst_lag", t.independence_worst_lag},
                          {"whiteness_simultaneous_bound", finite_or_null(t.whiteness_simultaneous_bound)},
                          {"independence_simultaneous_bound", finite_or_null(t.independence_simultaneous_bound)},
                          {"whiteness_count_failed", t.whiteness_count_failed},
                          {"whiteness_band_failed", t.whiteness_band_failed},
                          {"independence_count_failed", t.independence_count_failed},
                          {"independence_band_failed", t.independence_band_failed},
                          {"whiteness_outside_lags", t.whiteness_outside_lags},
                          {"whiteness_band_lags", t.whiteness_band_lags},
                          {"independence_outside_lags", t.independence_outside_lags},
                          {"independence_band_lags", t.independence_band_lags},
                          {"whiteness", t.whiteness_summary()},
                          {"independence", t.independence_summary()}};
  } else {
    j["residual_test"] = nullptr;
  }
  if (!r.warnings.empty()) j["warnings"] = r.warnings;
  if (r.iterations) {
    j["iterations"] = *r.iterations;
    j["stop_reason"] = r.stop_reason;
  }
  if (r.selection) {
    const auto& s = *r.selection;
    j["selection"] = {{"criterion", std::string(detail::criterion_name(s.criterion))},
                      {"family", std::string(s.family)},
                      {"candidates", s.candidates},
                      {"fitted", s.fitted},
                      {"na", s.best.na},
                      {"nb", s.best.nb},
                      {"nc", s.best.nc},
                      {"nd", s.best.nd},
                      {"nf", s.best.nf},
                      {"nk", s.best.nk},
                      {"on_grid_edge", s.on_grid_edge},
                      {"edge", s.edge}};
  }
  return j;
}

// ---------------------------------------------------------------------------------------------
// Entry points

namespace detail {

inline void usage_error(std::ostream& err, std::string_view message) {
  err << "magctl-identify: " << message << "\n" << identify_usage;
}

/// Everything after the arguments are parsed: the columns, the fit, the output.
inline int run_on_table(const IdentifyOptions& o, const CsvTable& table, std::ostream& out, std::ostream& err,
                        const Progress& progress) {
  auto u = io::column(table, o.input_col);
  if (!u.ok()) {
    err << "magctl-identify: " << u.error().what() << "\n";
    return exit_failure;
  }
  auto y = io::column(table, o.output_col);
  if (!y.ok()) {
    err << "magctl-identify: " << y.error().what() << "\n";
    return exit_failure;
  }
  progress.say("read " + std::to_string(table.rows()) + " rows of '" + printable(o.input_col) + "' and '" +
               printable(o.output_col) + "'");
  auto rep = identify(o, *u, *y, progress);
  if (!rep.ok()) {
    err << "magctl-identify: " << printable(o.data, 160)
        << ": " << table.rows() << " data rows";
    if (table.rows() > 0) err << " (lines " << table.first_row_line << "-" << table.last_row_line << ")";
    err << ": " << to_string(rep.error().code) << ": " << rep.error().what() << "\n";
    return exit_failure;
  }
  if (o.json) {
    out << report_json(o, *rep).dump(2) << "\n";
  } else {
    print_summary(out, o, *rep);
  }
  return exit_ok;
}

/// The CSV reader's options for `o`: only the two columns.
inline CsvOptions csv_options(const IdentifyOptions& o, CsvOptions base = {}) {
  base.columns = {o.input_col, o.output_col};
  return base;
}

template <class ReadTable>
int run_unchecked(std::span<const std::string_view> args, std::ostream& out, std::ostream& err, bool err_is_terminal,
                  ReadTable&& read_table) {
  auto opts = parse_identify_args(args);
  if (!opts.ok()) {
    usage_error(err, opts.error().what());
    return exit_usage;
  }
  if (opts->help) {
    out << identify_usage;
    return exit_ok;
  }
  Progress progress;
  if (opts->progress || err_is_terminal) progress.out = &err;
  progress.say("reading " + printable(opts->data, 160));
  auto table = read_table(*opts);
  if (!table.ok()) {
    err << "magctl-identify: " << table.error().what() << "\n";
    return exit_failure;
  }
  return run_on_table(*opts, *table, out, err, progress);
}

/// As `run_unchecked`, then the results must have reached `out`: a full disk behind stdout
/// is a failure (exit 1), not a silent success.
template <class ReadTable>
int run(std::span<const std::string_view> args, std::ostream& out, std::ostream& err, bool err_is_terminal,
        ReadTable&& read_table) {
  const int status = run_unchecked(args, out, err, err_is_terminal, std::forward<ReadTable>(read_table));
  if (!flush_ok(out)) {
    err << "magctl-identify: the results could not be written to stdout\n";
    return status == exit_ok ? exit_failure : status;
  }
  return status;
}

}  // namespace detail

/// magctl-identify: `args` without the program name; --data is read from disk. Progress lines
/// go to `err` with --progress, or when `err_is_terminal` (the program passes isatty(2)).
[[nodiscard]] inline int run_identify(std::span<const std::string_view> args, std::ostream& out, std::ostream& err,
                                      bool err_is_terminal = false) {
  return detail::run(args, out, err, err_is_terminal,
                     [](const IdentifyOptions& o) { return io::read_csv(o.data, detail::csv_options(o)); });
}

/// As `run_identify`, but the CSV content is `csv_text` (--data only names it in messages).
/// `options.max_rows` caps the rows read (the fuzz target keeps its inputs cheap with it).
[[nodiscard]] inline int run_identify_on_text(std::span<const std::string_view> args, std::string_view csv_text,
                                              std::ostream& out, std::ostream& err, const CsvOptions& options = {}) {
  return detail::run(args, out, err, false, [&](const IdentifyOptions& o) {
    return io::parse_csv(csv_text, o.data, detail::csv_options(o, options));
  });
}

}  // namespace magctl::tools
