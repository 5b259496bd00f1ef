#pragma once
/// \file tune/tune.hpp
/// Controller tuning by derivative-free optimisation over simulated closed-loop scenarios.
///
/// A parameter vector x (n numbers, each in [lower_i, upper_i]) makes a controller through the
/// caller's `make_controller(std::span<const double> x) → Result<C>`; every scenario s runs
/// that controller in closed loop (sim/closed_loop.hpp, `run_closed_loop`) and measures it in
/// its metric window (sim/metrics.hpp, `MetricAccumulator`: no trace buffers). The cost is
///
///     J(x) = Σ_s w_s [ RMS(e_s)/A_s + ρ_u RMS(u_s) + ρ_sat f_sat,s ]
///
/// | symbol  | meaning                                                  | where               |
/// |---------|----------------------------------------------------------|---------------------|
/// | e_s     | tracking error r − y_true in the window                  | scenario's metrics  |
/// | A_s     | reference amplitude (given, or (max r − min r)/2)        | `MetricOptions`     |
/// | u_s     | command applied to the plant                             |                     |
/// | f_sat,s | fraction of the window's samples the runner clamped (or with \|u\| ≥ `MetricOptions::u_limit`) | `saturated_percent` |
/// | w_s     | scenario weight, finite, ≥ 0                              | `Scenario::weight`  |
/// | ρ_u     | `Options::effort_weight` (1/units of u)                  |                     |
/// | ρ_sat   | `Options::saturation_penalty`                            |                     |
///
/// RMS(e)/A is `TrackingMetrics::rms_percent / 100`; A must be nonzero (a scenario whose
/// window has a zero reference and no `MetricOptions::amplitude` is refused). A candidate whose controller cannot be
/// made (make_controller fails), whose closed loop on the design model is not stable (the
/// optional stability check, below), or whose scenario run diverges (`LoopSummary::diverged`)
/// or gives a non-finite metric costs `Options::failure_cost` × w_s per failing scenario
/// (× Σ w_s when no scenario is run): a large, finite number, so NaN never reaches NLopt and
/// the search backs away.
///
/// **Algorithm.** NLopt's derivative-free local optimisers on x normalised to z ∈ [0, 1]ⁿ,
/// z_i = (x_i − lower_i)/(upper_i − lower_i), so that one step size and one tolerance fit
/// parameters of any scale:
/// - `Algorithm::sbplx` (default): Rowan's Subplex (T. Rowan, *Functional Stability Analysis
///   of Numerical Algorithms*, PhD thesis, U. Texas at Austin, 1990): Nelder–Mead on
///   subspaces; robust to the discontinuities a failure cost makes.
/// - `Algorithm::bobyqa`: Powell's BOBYQA (M. J. D. Powell, *The BOBYQA algorithm for bound
///   constrained optimization without derivatives*, Cambridge NA Report 2009/06): quadratic
///   models in a trust region; fewer evaluations on smooth costs.
/// - `Algorithm::cobyla`: Powell's COBYLA (1994), linear models.
/// The search stops after `max_evaluations` cost evaluations (the start included) or when a
/// step changes every z_i by less than `xtol_rel` (i.e. a fraction `xtol_rel` of each bound
/// range), or when the progress callback returns false.
///
/// **Stability check** (optional, `tune(..., stability)`): `stability(x)` returns the spectral
/// radius of the candidate's closed loop on a linear design model. A candidate with radius
/// ≥ `Options::stability_radius` (default 1), or NaN, costs the failure cost without being
/// simulated; a start that fails it is refused (`ErrorCode::unstable`, naming the radius).
/// tune/controllers.hpp builds this check for the PID from a transfer function or state space.
///
/// **Determinism.** Cost evaluation is a pure function of x (plants, references and
/// controllers are made afresh per evaluation; sensor noise is counter-based on the scenario's
/// seed); NLopt's random generator is seeded with `Options::seed` (`nlopt_srand`) before the
/// search. Two runs with the same inputs give bit-identical results.
///
/// Offline work: allocates (history, per-scenario results), not for a control loop. NLopt's C
/// API is used (no exceptions cross it); its objective works in double, whatever the
/// controller's scalar.

// NLopt is opt-in: the CMake target magctl::nlopt links it and defines MAGCTL_HAS_NLOPT.
#if !defined(MAGCTL_HAS_NLOPT)
#error "magctl: tune/tune.hpp needs NLopt: link the CMake target magctl::nlopt (target_link_libraries(app PRIVATE magctl::nlopt)); without CMake, define MAGCTL_HAS_NLOPT and link -lnlopt"
#endif
#include <nlopt.h>

#include "magctl/detail/nlopt_handle.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/closed_loop.hpp"
#include "magctl/sim/metrics.hpp"

namespace magctl::tune {

/// One simulated test of a controller: how to make the plant and the reference (each callable
/// returns the object or a `Result` of it), the loop's options, where and how to measure, and
/// the scenario's weight in the cost.
template <Scalar S, class MakePlant, class MakeReference>
struct Scenario {
  using scalar_type = S;
  MakePlant make_plant;
  MakeReference make_reference;
  sim::LoopOptions<S> loop{};
  sim::MetricOptions<S> metrics{};
  double weight = 1.0;  ///< w_s, finite, ≥ 0
};

/// `Scenario` with its types deduced (S from the loop options).
template <Scalar S, class MakePlant, class MakeReference>
[[nodiscard]] Scenario<S, std::decay_t<MakePlant>, std::decay_t<MakeReference>> make_scenario(
    MakePlant&& make_plant, MakeReference&& make_reference, const sim::LoopOptions<S>& loop,
    const sim::MetricOptions<S>& metrics = {}, double weight = 1.0) {
  return {std::forward<MakePlant>(make_plant), std::forward<MakeReference>(make_reference), loop, metrics, weight};
}

/// NLopt's derivative-free local algorithm (see the file comment).
enum class Algorithm : std::uint8_t { sbplx, bobyqa, cobyla };

/// Why the search ended.
enum class Stop : std::uint8_t { max_evaluations, xtol_reached, ftol_reached, stopped_by_callback, roundoff_limited, success };

/// What a progress callback sees after each evaluation.
struct Progress {
  int evaluation = 0;          ///< 1 for the start
  double cost = 0;             ///< J of this evaluation
  double best_cost = 0;        ///< lowest J so far
  std::span<const double> x;   ///< this evaluation's parameters
};

struct Options {
  int max_evaluations = 200;        ///< cost evaluations, the start included, ≥ 1
  double xtol_rel = 1e-4;           ///< step tolerance, as a fraction of each bound range, > 0
  double effort_weight = 0.0;       ///< ρ_u ≥ 0, per unit of u
  double saturation_penalty = 0.0;  ///< ρ_sat ≥ 0, per unit fraction of time saturated
  std::uint64_t seed = 1;           ///< nlopt_srand
  Algorithm algorithm = Algorithm::sbplx;
  double initial_step = 0.1;        ///< first step, fraction of each bound range, in (0, 1]
  double failure_cost = 1e6;        ///< cost per unit weight of a failing candidate, finite, > 0
  double stability_radius = 1.0;    ///< a candidate's closed-loop radius must be below it, in (0, 1]
  /// Called after each evaluation; return false to stop the search (empty: none).
  std::function<bool(const Progress&)> progress{};
};

/// What one scenario measured for one parameter vector.
struct ScenarioCost {
  double cost = 0;                 ///< w_s [RMS(e)/A + ρ_u RMS(u) + ρ_sat f_sat] or w_s · failure cost
  double rms_error = 0;            ///< RMS(e) in the window
  double relative_rms_error = 0;   ///< RMS(e)/A
  double control_rms = 0;          ///< RMS(u)
  double saturated_fraction = 0;   ///< f_sat
  std::int64_t samples = 0;        ///< samples in the window
  bool diverged = false;
};

/// J(x) and its parts.
struct Evaluation {
  double cost = 0;
  bool valid = true;    ///< make_controller accepted x
  bool stable = true;   ///< the stability check passed (true without one)
  double closed_loop_radius = 0;   ///< from the stability check (0 without one)
  std::vector<ScenarioCost> scenarios;  ///< empty when !valid or !stable
};

/// The outcome of a search.
struct Result {
  std::vector<double> x;        ///< the best parameters found (x0 if nothing was better)
  std::vector<double> history;  ///< lowest cost so far after each evaluation (history[0]: the start)
  double cost = 0;              ///< J(x)
  double start_cost = 0;        ///< J(x0)
  int evaluations = 0;
  Stop stop = Stop::max_evaluations;
};

/// No stability check (the default of `tune`).
struct NoStabilityCheck {
  [[nodiscard]] double operator()(std::span<const double>) const noexcept { return 0.0; }
};

namespace detail {

template <class T>
struct is_result : std::false_type {};
template <class T>
struct is_result<magctl::Result<T>> : std::true_type {};

template <class T>
struct is_scenario : std::false_type {};
template <Scalar S, class P, class R>
struct is_scenario<Scenario<S, P, R>> : std::true_type {};

template <class T>
struct is_tuple : std::false_type {};
template <class... T>
struct is_tuple<std::tuple<T...>> : std::true_type {};

/// The object a factory made, as a Result (a factory may return either).
template <class F>
[[nodiscard]] auto made(F& f) {
  using R = std::decay_t<decltype(f())>;
  if constexpr (is_result<R>::value) {
    return f();
  } else {
    return magctl::Result<R>(f());
  }
}

/// f(scenario) for a single scenario, each element of a tuple, or each element of a range.
template <class Scenarios, class F>
void for_each_scenario(const Scenarios& scenarios, F&& f) {
  if constexpr (is_scenario<Scenarios>::value) {
    f(scenarios);
  } else if constexpr (is_tuple<Scenarios>::value) {
    std::apply([&](const auto&... s) { (f(s), ...); }, scenarios);
  } else {
    for (const auto& s : scenarios) f(s);
  }
}

[[nodiscard]] inline Status check_options(const Options& o) noexcept {
  constexpr const char* who = "tune";
  if (o.max_evaluations < 1)
    return make_error(ErrorCode::invalid_argument, who, ": max_evaluations = ", o.max_evaluations, " must be >= 1");
  if (!(o.xtol_rel > 0) || !std::isfinite(o.xtol_rel))
    return make_error(ErrorCode::invalid_argument, who, ": xtol_rel = ", o.xtol_rel, " must be finite and > 0");
  if (!(o.effort_weight >= 0) || !std::isfinite(o.effort_weight))
    return make_error(ErrorCode::invalid_argument, who, ": effort_weight = ", o.effort_weight, " must be finite and >= 0");
  if (!(o.saturation_penalty >= 0) || !std::isfinite(o.saturation_penalty))
    return make_error(ErrorCode::invalid_argument, who, ": saturation_penalty = ", o.saturation_penalty,
                      " must be finite and >= 0");
  if (!(o.initial_step > 0 && o.initial_step <= 1))
    return make_error(ErrorCode::invalid_argument, who, ": initial_step = ", o.initial_step, " must be in (0, 1]");
  if (!(o.failure_cost > 0) || !std::isfinite(o.failure_cost))
    return make_error(ErrorCode::invalid_argument, who, ": failure_cost = ", o.failure_cost, " must be finite and > 0");
  if (!(o.stability_radius > 0 && o.stability_radius <= 1))
    return make_error(ErrorCode::invalid_argument, who, ": stability_radius = ", o.stability_radius, " must be in (0, 1]");
  return {};
}

/// Bounds and start: equal sizes, n ≥ 1, finite, lower < upper, lower ≤ x0 ≤ upper.
[[nodiscard]] inline Status check_bounds(std::span<const double> x0, std::span<const double> lower,
                                         std::span<const double> upper) noexcept {
  constexpr const char* who = "tune";
  if (x0.empty()) return make_error(ErrorCode::size_mismatch, who, ": no parameters (x0 is empty)");
  if (lower.size() != x0.size() || upper.size() != x0.size())
    return make_error(ErrorCode::size_mismatch, who, ": x0 has ", x0.size(), " entries, lower ", lower.size(),
                      ", upper ", upper.size(), "; bounds are required for every parameter");
  for (std::size_t i = 0; i < x0.size(); ++i) {
    if (!std::isfinite(lower[i]) || !std::isfinite(upper[i]))
      return make_error(ErrorCode::non_finite, who, ": bounds of parameter ", i, " [", lower[i], ", ", upper[i],
                        "] must be finite");
    if (!(lower[i] < upper[i]))
      return make_error(ErrorCode::invalid_argument, who, ": bounds of parameter ", i, " [", lower[i], ", ",
                        upper[i], "] need lower < upper");
    if (!std::isfinite(x0[i])) return make_error(ErrorCode::non_finite, who, ": x0[", i, "] = ", x0[i], " must be finite");
    if (!(x0[i] >= lower[i] && x0[i] <= upper[i]))
      return make_error(ErrorCode::invalid_argument, who, ": x0[", i, "] = ", x0[i], " is outside its bounds [",
                        lower[i], ", ", upper[i], "]");
  }
  return {};
}

/// Runs `controller` (a fresh copy per scenario) in one scenario and measures it.
template <class C, class Sc>
[[nodiscard]] magctl::Result<ScenarioCost> run_scenario(const C& controller, const Sc& sc, const Options& o) {
  using S = typename Sc::scalar_type;
  static_assert(std::is_same_v<typename C::scalar_type, S>,
                "tune: the controller's scalar must be the scenario's (LoopOptions<S>)");
  auto make_plant = sc.make_plant;
  auto make_reference = sc.make_reference;
  auto plant = made(make_plant);
  if (!plant.ok()) return plant.error();
  auto reference = made(make_reference);
  if (!reference.ok()) return reference.error();
  auto acc = sim::MetricAccumulator<S>::make(sc.metrics, sc.loop.sample_time);
  if (!acc.ok()) return acc.error();
  auto& meter = acc.value();
  C c = controller;
  c.reset();
  auto summary = sim::run_closed_loop(plant.value(), c, reference.value(), sc.loop,
                                      [&meter](const sim::LoopSample<S>& s) noexcept { meter.add(s); });
  if (!summary.ok()) return summary.error();
  const auto m = meter.result();
  ScenarioCost out;
  out.rms_error = double(m.rms_error);
  out.relative_rms_error = double(m.rms_percent) / 100.0;
  out.control_rms = double(m.control_rms);
  out.saturated_fraction = double(m.saturated_percent) / 100.0;
  out.samples = m.samples;
  out.diverged = summary.value().diverged;
  if (!out.diverged && m.samples > 0 && std::isnan(out.relative_rms_error) && !std::isnan(out.rms_error))
    return make_error(ErrorCode::invalid_argument,
                      "tune: a scenario's reference amplitude is 0 in its metric window: give MetricOptions::amplitude");
  const double j = out.relative_rms_error + o.effort_weight * out.control_rms + o.saturation_penalty * out.saturated_fraction;
  out.cost = sc.weight * ((out.diverged || !std::isfinite(j) || m.samples <= 0) ? o.failure_cost : j);
  return out;
}

}  // namespace detail

/// J(x) over `scenarios` (one `Scenario`, a std::tuple of them, or a range of them) and its
/// parts. An Error means a scenario could not run (its plant, reference or metric window
/// refused, or the loop options are invalid); an invalid or unstable x is a valid evaluation
/// with the failure cost.
template <class MakeController, class Scenarios, class Stability = NoStabilityCheck>
[[nodiscard]] magctl::Result<Evaluation> evaluate(std::span<const double> x, MakeController&& make_controller,
                                                  const Scenarios& scenarios, const Options& options = {},
                                                  Stability&& stability = {}) {
  MAGCTL_TRY(detail::check_options(options));
  Evaluation ev;
  double weights = 0;
  int count = 0, bad = -1;
  detail::for_each_scenario(scenarios, [&](const auto& s) {
    if (bad < 0 && (!(s.weight >= 0) || !std::isfinite(s.weight))) bad = count;
    weights += s.weight;
    ++count;
  });
  if (bad >= 0) return make_error(ErrorCode::invalid_argument, "tune: scenario ", bad, "'s weight must be finite and >= 0");
  if (!(weights > 0))
    return make_error(ErrorCode::invalid_argument, "tune: ", count, " scenarios with total weight ", weights,
                      "; at least one must have weight > 0");
  const double radius = stability(x);
  ev.closed_loop_radius = radius;
  if (!(radius < options.stability_radius)) {
    ev.stable = false;
    ev.cost = options.failure_cost * weights;
    return ev;
  }
  auto controller = make_controller(x);
  if (!controller.ok()) {
    ev.valid = false;
    ev.cost = options.failure_cost * weights;
    return ev;
  }
  Error failure{};
  bool failed = false;
  detail::for_each_scenario(scenarios, [&](const auto& s) {
    if (failed) return;
    auto r = detail::run_scenario(controller.value(), s, options);
    if (!r.ok()) {
      failure = r.error();
      failed = true;
      return;
    }
    ev.cost += r.value().cost;
    ev.scenarios.push_back(r.value());
  });
  if (failed) return failure;
  return ev;
}

namespace detail {

template <class MakeController, class Scenarios, class Stability>
struct Search {
  MakeController* make_controller;
  const Scenarios* scenarios;
  const Options* options;
  Stability* stability;
  std::span<const double> lower, upper;
  std::vector<double> x;       // work: this evaluation's parameters
  std::vector<double> best_x;
  double best_cost = std::numeric_limits<double>::infinity();
  std::vector<double> history;
  bool stopped = false;
  nlopt_opt opt = nullptr;     // for nlopt_force_stop
};

template <class Search>
double search_objective(unsigned n, const double* z, double* grad, void* data) noexcept {
  auto& s = *static_cast<Search*>(data);
  if (grad != nullptr)
    for (unsigned i = 0; i < n; ++i) grad[i] = 0.0;  // derivative-free algorithms only
  for (unsigned i = 0; i < n; ++i) {
    const double zi = std::clamp(z[i], 0.0, 1.0);
    s.x[i] = std::clamp(s.lower[i] + zi * (s.upper[i] - s.lower[i]), s.lower[i], s.upper[i]);
  }
  const std::span<const double> x(s.x.data(), s.x.size());
  auto ev = evaluate(x, *s.make_controller, *s.scenarios, *s.options, *s.stability);
  double j = ev.ok() ? ev.value().cost : s.options->failure_cost;
  if (!std::isfinite(j)) j = s.options->failure_cost;
  if (j < s.best_cost) {
    s.best_cost = j;
    s.best_x = s.x;
  }
  s.history.push_back(s.best_cost);
  if (s.options->progress) {
    const Progress p{static_cast<int>(s.history.size()), j, s.best_cost, x};
    if (!s.options->progress(p)) {
      s.stopped = true;
      (void)nlopt_force_stop(s.opt);
    }
  }
  return j;
}

[[nodiscard]] inline nlopt_algorithm nlopt_algorithm_of(Algorithm a) noexcept {
  switch (a) {
    case Algorithm::bobyqa: return NLOPT_LN_BOBYQA;
    case Algorithm::cobyla: return NLOPT_LN_COBYLA;
    case Algorithm::sbplx: break;
  }
  return NLOPT_LN_SBPLX;
}

using Optimiser = magctl::detail::NloptHandle;

}  // namespace detail

/// Minimises J(x) over lower ≤ x ≤ upper from x0 (see the file comment). `make_controller(x)`
/// returns `magctl::Result<C>` for a `Controller` C; `stability(x)` (optional) the closed-loop
/// spectral radius on a design model. Refused (Error): bad bounds (the index named), bad
/// options, a start that make_controller refuses (`invalid_argument` with its message), an
/// unstable start (`unstable`, with its radius), a scenario that cannot run.
template <class MakeController, class Scenarios, class Stability = NoStabilityCheck>
[[nodiscard]] magctl::Result<Result> tune(std::span<const double> x0, std::span<const double> lower,
                                          std::span<const double> upper, MakeController&& make_controller,
                                          const Scenarios& scenarios, const Options& options = {},
                                          Stability&& stability = {}) {
  MAGCTL_TRY(detail::check_options(options));
  MAGCTL_TRY(detail::check_bounds(x0, lower, upper));
  const double r0 = stability(x0);
  if (!(r0 < options.stability_radius))
    return make_error(ErrorCode::unstable, "tune: the start's closed loop on the design model has spectral radius ", r0,
                      " >= ", options.stability_radius, "; start from a stabilising controller");
  {
    auto c0 = make_controller(x0);
    if (!c0.ok()) return make_error(ErrorCode::invalid_argument, "tune: make_controller refused the start x0: ", c0.error().what());
    using C = std::decay_t<decltype(c0.value())>;
    static_assert(Controller<C>, "tune: make_controller must return Result<C> for a Controller C");
  }
  auto start = evaluate(x0, make_controller, scenarios, options, stability);
  if (!start.ok()) return start.error();

  const auto n = static_cast<unsigned>(x0.size());
  using Search = detail::Search<std::remove_reference_t<MakeController>, Scenarios, std::remove_reference_t<Stability>>;
  Search s{&make_controller, &scenarios, &options, &stability, lower, upper, {}, {}, 0.0, {}, false, nullptr};
  s.x.assign(x0.begin(), x0.end());
  s.best_x = s.x;
  s.best_cost = start.value().cost;
  s.history.reserve(static_cast<std::size_t>(options.max_evaluations));

  Result out;
  out.start_cost = start.value().cost;
  std::vector<double> z(n), zlo(n, 0.0), zhi(n, 1.0), dz(n, options.initial_step), ztol(n, options.xtol_rel);
  for (unsigned i = 0; i < n; ++i) z[i] = (x0[i] - lower[i]) / (upper[i] - lower[i]);

  // The objective records every evaluation, the start included (NLopt evaluates z0 first).
  detail::Optimiser opt(detail::nlopt_algorithm_of(options.algorithm), n);
  if (opt.get() == nullptr) return make_error(ErrorCode::invalid_argument, "tune: NLopt could not create the optimiser");
  s.opt = opt.get();
  nlopt_srand(static_cast<unsigned long>(options.seed));
  bool set = nlopt_set_min_objective(opt.get(), &detail::search_objective<Search>, &s) > 0 &&
             nlopt_set_lower_bounds(opt.get(), zlo.data()) > 0 && nlopt_set_upper_bounds(opt.get(), zhi.data()) > 0 &&
             nlopt_set_maxeval(opt.get(), options.max_evaluations) > 0 &&
             nlopt_set_xtol_abs(opt.get(), ztol.data()) > 0 && nlopt_set_initial_step(opt.get(), dz.data()) > 0;
  if (!set) return make_error(ErrorCode::invalid_argument, "tune: NLopt refused the settings");
  double fmin = 0;
  // A progress callback's stop is a forced stop, from inside the objective.
  const nlopt_result res = nlopt_optimize(opt.get(), z.data(), &fmin);
  if (s.stopped) {
    out.stop = Stop::stopped_by_callback;
  } else {
    switch (res) {
      case NLOPT_MAXEVAL_REACHED: out.stop = Stop::max_evaluations; break;
      case NLOPT_XTOL_REACHED: out.stop = Stop::xtol_reached; break;
      case NLOPT_FTOL_REACHED: out.stop = Stop::ftol_reached; break;
      case NLOPT_ROUNDOFF_LIMITED: out.stop = Stop::roundoff_limited; break;
      case NLOPT_SUCCESS:
      case NLOPT_STOPVAL_REACHED: out.stop = Stop::success; break;
      default:
        return make_error(ErrorCode::not_converged, "tune: NLopt failed (nlopt_result ", static_cast<int>(res), ")");
    }
  }
  out.x = std::move(s.best_x);
  out.cost = s.best_cost;
  out.evaluations = static_cast<int>(s.history.size());
  out.history = std::move(s.history);
  return out;
}

}  // namespace magctl::tune
