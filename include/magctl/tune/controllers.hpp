#pragma once
/// \file tune/controllers.hpp
/// `tune_pid` and `tune_sliding_mode`: tune/tune.hpp's search over the parameters of the
/// library's PID and sliding-mode laws, each candidate built through the component's own
/// validation (`Pid::make`, or the caller's factory around `SlidingModeLaw::make`), so a
/// candidate the component refuses costs the failure cost and is never run.
///
/// | function            | x (in this order)                  | controller                         |
/// |---------------------|------------------------------------|------------------------------------|
/// | `tune_pid`          | kp, ki, kd, filter_tf              | `Pid<S, AW>` from start's other fields |
/// | `tune_sliding_mode` | λ, K, φ (`SwitchingParams`)        | the caller's factory(params)       |
/// |                     | λ, a, K_max, φ (`VariableGainParams`) |                                 |
///
/// **PID stability check.** Given a linear design model y = q^(−d) B(q⁻¹)/F(q⁻¹) u, where d
/// counts every sample between the command and the measurement it affects (the model's dead
/// time, plus 1 for the runner's convention that u(k) reaches the measurement at k + 1, plus
/// the loop's computation delay), the PID of `control/pid.hpp` in q⁻¹ (with e = −y),
///
///     C(q⁻¹) = Nc/Dc = kp + (ci0 + ci1 q⁻¹)/(1 − q⁻¹) + bd (1 − q⁻¹)/(1 − ad q⁻¹)
///
/// (Dc = (1 − q⁻¹)(1 − ad q⁻¹), each factor only when its term is present: an absent
/// integrator would otherwise put a cancelled root on the unit circle), closes the loop with
/// characteristic polynomial
///
///     P(q⁻¹) = Dc F + q^(−d) Nc B
///
/// (Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed. 1997, §3.2 and ch. 8). Its
/// roots' largest magnitude, by bisection on the Schur–Cohn test (core/spectral.hpp), is the
/// closed-loop spectral radius; a candidate with radius ≥ `Options::stability_radius` costs the
/// failure cost and an unstable start is refused. The check ignores saturation and
/// quantisation (the simulation sees them). Without a design model no check is made.
///
/// **Sliding mode.** The observer-based law has no linear closed loop to check in general (the
/// switching term is nonlinear; control/design.hpp analyses the boundary layer's linear loop
/// for a start value): the divergence of the simulated run (`LoopSummary::diverged`, the
/// runner's bound) is the check, and costs the failure cost.
///
/// Offline: allocates, as tune/tune.hpp.

#include <cmath>
#include <limits>
#include <optional>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include "magctl/control/design.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/tune/tune.hpp"

namespace magctl::tune {

/// A closed range [lower, upper] of one parameter; lower < upper, both finite.
struct Range {
  double lower = 0;
  double upper = 0;
};

/// Where `tune_pid` may put each gain. filter_tf: keep lower ≥ T/2 (or the whole range at
/// values `Pid::make` accepts: 0 or ≥ T/2); a refused value costs the failure cost.
struct PidBounds {
  Range kp, ki, kd, filter_tf;
};

/// The loop's linear design model y = q^(−delay) B/F u in double (see the file comment).
struct DesignModel {
  magctl::detail::design::Plant plant;  ///< B, F, delay = dead time + loop delay, sample time
};

/// A design model from y = B/F u(t − nk) sampled every `sample_time` s, plus `loop_delay`
/// samples (1 for the closed-loop runner with no computation delay; add `LoopOptions::delay`).
template <Scalar S, int MC, int MD>
[[nodiscard]] DesignModel design_model(const TransferFunction<S, MC, MD>& model, S sample_time, int loop_delay = 1) {
  DesignModel m{magctl::detail::design::plant_of(model.numerator(), model.denominator(), model.delay(),
                                                 magctl::detail::design::W(sample_time))};
  m.plant.delay += loop_delay;
  return m;
}

/// A design model from a SISO state space behind `dead_time` samples, plus `loop_delay`.
template <Scalar S, int N>
[[nodiscard]] DesignModel design_model(const DiscreteStateSpace<S, N, 1, 1>& model, int dead_time = 0, int loop_delay = 1) {
  DesignModel m{magctl::detail::design::plant_of(model, dead_time)};
  m.plant.delay += loop_delay;
  return m;
}

/// A design model from a realisation (its system behind its dead time), plus `loop_delay`.
template <Scalar S, int N>
[[nodiscard]] DesignModel design_model(const Realisation<S, N>& model, int loop_delay = 1) {
  return design_model(model.system, model.dead_time, loop_delay);
}

/// The spectral radius of `params`' PID in closed loop with `model` (see the file comment);
/// NaN when `Pid::make` refuses the parameters or the polynomial is too long.
template <AntiWindup AW = AntiWindup::clamping, Scalar S>
[[nodiscard]] double closed_loop_radius(const PidParams<S>& params, const DesignModel& model) noexcept {
  namespace dd = magctl::detail::design;
  const auto k = magctl::detail::design_pid<S, AW>(params);
  if (!k.ok() || model.plant.delay < 0) return std::numeric_limits<double>::quiet_NaN();
  const double kp = double(k->kp), ci0 = double(k->ci0), ci1 = double(k->ci1), ad = double(k->ad), bd = double(k->bd);
  const bool has_i = ci0 != 0.0 || ci1 != 0.0, has_d = bd != 0.0;
  const dd::Poly di = has_i ? dd::first_order(1, -1) : dd::constant(1);
  const dd::Poly df = has_d ? dd::first_order(1, -ad) : dd::constant(1);
  dd::Poly dc, nc, t;
  bool ok = dd::mul(di, df, dc);
  nc = dc;
  for (int i = 0; i < nc.n; ++i) nc.c[static_cast<std::size_t>(i)] *= kp;
  if (has_i) ok = ok && dd::mul(dd::first_order(ci0, ci1), df, t) && dd::add_shifted(nc, 1, 0, t, nc);
  if (has_d) ok = ok && dd::mul(dd::first_order(bd, -bd), di, t) && dd::add_shifted(nc, 1, 0, t, nc);
  dd::Poly lhs, rhs, p;
  ok = ok && dd::mul(dc, model.plant.f, lhs) && dd::mul(nc, model.plant.b, rhs) &&
       dd::add_shifted(lhs, 1, model.plant.delay, rhs, p);
  if (!ok) return std::numeric_limits<double>::quiet_NaN();
  for (int i = 0; i < p.n; ++i)
    if (!std::isfinite(p.c[static_cast<std::size_t>(i)])) return std::numeric_limits<double>::quiet_NaN();
  while (p.n > 1 && p.c[static_cast<std::size_t>(p.n - 1)] == 0.0) --p.n;  // roots at z = 0
  return dd::radius(p);
}

/// A tuned PID, and the search that found it.
template <Scalar S>
struct PidTuning {
  PidParams<S> params{};  ///< start's fields with kp, ki, kd, filter_tf tuned
  Result search{};        ///< x = {kp, ki, kd, filter_tf}, costs, history
};

namespace detail {

template <Scalar S>
[[nodiscard]] PidParams<S> pid_with(PidParams<S> p, std::span<const double> x) noexcept {
  p.kp = S(x[0]);
  p.ki = S(x[1]);
  p.kd = S(x[2]);
  p.filter_tf = S(x[3]);
  return p;
}

[[nodiscard]] inline Status check_range(const char* who, const char* name, const Range& r, double start) noexcept {
  if (!std::isfinite(r.lower) || !std::isfinite(r.upper) || !(r.lower < r.upper))
    return make_error(ErrorCode::invalid_argument, who, ": bounds of ", name, " [", r.lower, ", ", r.upper,
                      "] must be finite with lower < upper");
  if (!(start >= r.lower && start <= r.upper))
    return make_error(ErrorCode::invalid_argument, who, ": start ", name, " = ", start, " is outside its bounds [",
                      r.lower, ", ", r.upper, "]");
  return {};
}

}  // namespace detail

/// Tunes kp, ki, kd and filter_tf of `Pid<S, AW>` from `start` (its other fields kept) within
/// `bounds` over `scenarios` (see tune/tune.hpp), with the stability check on `model` if given.
/// Refused: bounds (named), a start with `filter_n` set (the filter is tuned as filter_tf), a
/// start `Pid::make` refuses, an unstable start on `model` (`unstable`, with its radius).
template <AntiWindup AW = AntiWindup::clamping, Scalar S, class Scenarios>
[[nodiscard]] magctl::Result<PidTuning<S>> tune_pid(const PidParams<S>& start, const PidBounds& bounds,
                                                    const Scenarios& scenarios, const Options& options = {},
                                                    const std::optional<DesignModel>& model = std::nullopt) {
  constexpr const char* who = "tune_pid";
  MAGCTL_TRY(detail::check_range(who, "kp", bounds.kp, double(start.kp)));
  MAGCTL_TRY(detail::check_range(who, "ki", bounds.ki, double(start.ki)));
  MAGCTL_TRY(detail::check_range(who, "kd", bounds.kd, double(start.kd)));
  MAGCTL_TRY(detail::check_range(who, "filter_tf", bounds.filter_tf, double(start.filter_tf)));
  if (start.filter_n > S(0))
    return make_error(ErrorCode::invalid_argument, who, ": start.filter_n = ", start.filter_n,
                      " is set; tune_pid tunes the derivative filter as filter_tf (give filter_n = 0)");
  if (auto p = Pid<S, AW>::make(start); !p.ok())
    return make_error(p.error().code, who, ": the start is refused: ", p.error().what());
  const std::vector<double> x0{double(start.kp), double(start.ki), double(start.kd), double(start.filter_tf)};
  const std::vector<double> lo{bounds.kp.lower, bounds.ki.lower, bounds.kd.lower, bounds.filter_tf.lower};
  const std::vector<double> hi{bounds.kp.upper, bounds.ki.upper, bounds.kd.upper, bounds.filter_tf.upper};
  auto make = [&start](std::span<const double> x) { return Pid<S, AW>::make(detail::pid_with(start, x)); };
  auto radius = [&start, &model](std::span<const double> x) {
    return model ? closed_loop_radius<AW>(detail::pid_with(start, x), *model) : 0.0;
  };
  if (model) {
    const double r0 = radius(x0);
    if (!(r0 < options.stability_radius))
      return make_error(ErrorCode::unstable, who, ": the start's closed loop on the design model has spectral radius ",
                        r0, " >= ", options.stability_radius, " (kp = ", start.kp, ", ki = ", start.ki,
                        ", kd = ", start.kd, ")");
  }
  auto r = tune(x0, lo, hi, make, scenarios, options, radius);
  if (!r.ok()) return r.error();
  PidTuning<S> out;
  out.params = detail::pid_with(start, r.value().x);
  out.search = std::move(r.value());
  return out;
}

/// Where `tune_sliding_mode` may put each parameter (`a` only for the variable-gain law; K is
/// K_max there).
struct SlidingModeBounds {
  Range lambda, gain, boundary_layer;
  Range a{};
};

/// A tuned sliding-mode law's parameters, and the search that found them.
template <Scalar S, class SwitchingP>
struct SlidingModeTuning {
  SlidingModeParams<S, SwitchingP> params{};
  Result search{};  ///< x as in the file comment's table
};

namespace detail {

template <class SwitchingP>
inline constexpr bool variable_gain = false;
template <Scalar S>
inline constexpr bool variable_gain<VariableGainParams<S>> = true;

template <Scalar S, class SwitchingP>
[[nodiscard]] SlidingModeParams<S, SwitchingP> smc_with(SlidingModeParams<S, SwitchingP> p,
                                                        std::span<const double> x) noexcept {
  p.surface.lambda = S(x[0]);
  if constexpr (variable_gain<SwitchingP>) {
    p.switching.a = S(x[1]);
    p.switching.gain_max = S(x[2]);
    p.switching.boundary_layer = S(x[3]);
  } else {
    p.switching.gain = S(x[1]);
    p.switching.boundary_layer = S(x[2]);
  }
  return p;
}

}  // namespace detail

/// Tunes λ, K and φ (and a, with K = K_max, for `VariableGainParams`) from `start` within
/// `bounds`; `factory(const SlidingModeParams<S, SwitchingP>&)` returns `magctl::Result<C>` for
/// a `Controller` C (typically the law made on the design model, composed with an observer and
/// limits by `make_observer_controller`). The stability check is the simulated run's divergence
/// (see the file comment). Refused: bounds (named), a start the factory refuses.
template <Scalar S, class SwitchingP, class Factory, class Scenarios>
[[nodiscard]] magctl::Result<SlidingModeTuning<S, SwitchingP>> tune_sliding_mode(
    const SlidingModeParams<S, SwitchingP>& start, const SlidingModeBounds& bounds, Factory&& factory,
    const Scenarios& scenarios, const Options& options = {}) {
  constexpr const char* who = "tune_sliding_mode";
  constexpr bool vg = detail::variable_gain<SwitchingP>;
  MAGCTL_TRY(detail::check_range(who, "lambda", bounds.lambda, double(start.surface.lambda)));
  std::vector<double> x0{double(start.surface.lambda)}, lo{bounds.lambda.lower}, hi{bounds.lambda.upper};
  if constexpr (vg) {
    MAGCTL_TRY(detail::check_range(who, "a", bounds.a, double(start.switching.a)));
    MAGCTL_TRY(detail::check_range(who, "gain (K_max)", bounds.gain, double(start.switching.gain_max)));
    x0.insert(x0.end(), {double(start.switching.a), double(start.switching.gain_max)});
    lo.insert(lo.end(), {bounds.a.lower, bounds.gain.lower});
    hi.insert(hi.end(), {bounds.a.upper, bounds.gain.upper});
  } else {
    MAGCTL_TRY(detail::check_range(who, "gain", bounds.gain, double(start.switching.gain)));
    x0.push_back(double(start.switching.gain));
    lo.push_back(bounds.gain.lower);
    hi.push_back(bounds.gain.upper);
  }
  MAGCTL_TRY(detail::check_range(who, "boundary_layer", bounds.boundary_layer, double(start.switching.boundary_layer)));
  x0.push_back(double(start.switching.boundary_layer));
  lo.push_back(bounds.boundary_layer.lower);
  hi.push_back(bounds.boundary_layer.upper);
  if (auto c = factory(start); !c.ok())
    return make_error(c.error().code, who, ": the start is refused: ", c.error().what());
  auto make = [&start, &factory](std::span<const double> x) { return factory(detail::smc_with(start, x)); };
  auto r = tune(x0, lo, hi, make, scenarios, options);
  if (!r.ok()) return r.error();
  SlidingModeTuning<S, SwitchingP> out;
  out.params = detail::smc_with(start, r.value().x);
  out.search = std::move(r.value());
  return out;
}

}  // namespace magctl::tune
