#pragma once
/// \file control/observer_controller.hpp
/// An observer-based controller composed by value: an observer, a control law and an output
/// limiter, with the one controller shape `u = c.step(r, y)`.
///
/// Per sample k, with `Sampling::command_first` (the default; any plant, D ≠ 0 included):
///
///     y        = the output the previous command u(k−1) produced   (y(k−1))
///     observer.step(u(k−1), y)          → x̂(k|k−1) = observer.prediction()
///     e        = r(k−1) − y              (the reference of the sample y belongs to)
///     v        = law.step({r(k+h), e, y, x̂(k|k−1), u(k−1), ...})
///     u(k)     = limiter.apply(v)       (amplitude, rate; holds u(k−1) on NaN)
///
/// With `Sampling::measure_first` (y(k) is read before u(k) is computed: needs D = 0):
///
///     observer.correct(y(k))            → x̂ = observer.estimate()  (x̂(k|k) in current form)
///     e        = r(k) − y(k)
///     v        = law.step({r(k+h), e, y, x̂, u(k−1), ...});   u(k) = limiter.apply(v)
///     observer.predict(u(k))            (advanced with the LIMITED u actually applied)
///
/// The simulation loop for `command_first` is `u = c.step(r, y); y = plant.step(u);` with a
/// `DiscretePlant` (whose `step(u)` returns y(k) = C x(k) + D u(k)). The reference passed to
/// `step` is r(k + h), h = `law.horizon()` samples ahead (0 for a model with D ≠ 0, the
/// relative degree for D = 0: see control/equivalent_control.hpp); the controller delays it
/// internally (h + 1 samples for command_first, h for measure_first) to align it with y. A
/// caller without preview passes r(k) and accepts an h-sample lag.
///
/// The observer models `Observer` (core/concepts.hpp: every expression used here, so an
/// observer that lacks one fails at the concept check); the law models `ControlLaw`
/// (control/control_law.hpp); the limiter is `AmplitudeLimiter<S>` (no rate clamp in the
/// code: `make_observer_controller(obs, law, limits)`) or `OutputLimiter<S>` with a rate limit
/// (`make_observer_controller(obs, law, limits, max_rate)`).
///
/// Cost per sample: r and y are tested against the measurement range once here (a compare
/// pair each), the observer runs its fused `advance` (no test, no flag), the surface its
/// `update_finite`, and the flags of the sample are gathered once, in `faults()`. With `MaxHorizon` = 0 (the default: a model with D ≠ 0
/// has h = 0 and needs no preview) the reference is delayed by one scalar, not a ring; a model
/// with D = 0 has h = ρ ≥ 1 and needs `make_observer_controller<Sampling::..., H>` with H ≥ h
/// (`make` says so when H is too small).
///
/// Compile-time checks (static_assert):
/// - observer and law share the scalar type and the state dimension;
/// - a law that needs x̂(k|k) (`Law::needs_current_estimate`) cannot be used with
///   `command_first`: there y(k) is produced by u(k) (D ≠ 0 admitted), so x̂(k|k) would depend
///   on the u(k) being computed — an algebraic loop.
/// Construction-time checks (`make`): `measure_first` refuses an observer model with D ≠ 0
/// (y(k) would depend on u(k)); a law needing x̂(k|k) needs an observer whose estimate uses
/// y(k) (current form, D = 0); h ≤ MaxHorizon; the observer's and the law's sample times
/// agree (`same_sample_time`, when both expose one: relative 1e-9 in double, 8 ε in float).
/// Observer and law may have a run-time order (state dimension `up_to<Max>`).
///
/// Faults of the last step: the observer's and the limiter's flags, plus
/// `non_finite_input` when r or y was not finite and `out_of_range` when it was finite but
/// outside `ObserverControllerOptions::measurement_range` (the sensor's full scale; ±inf by
/// default, which holds out only what lies beyond `safe_magnitude`). Such a y is not folded in
/// (the observer predicts from the model alone) and gives no new error (surfaces hold); such an
/// r is replaced by the last accepted reference. The range also bounds the law's integral
/// states (`bound_states`: a surface's ∫e, a super-twisting v), so that a finite glitch inside
/// it cannot hold them away for good. The output is always finite and within the limiter's
/// range; the next accepted sample recovers.
/// Anti-windup: while the previous output was clipped (`saturated`), the law is told to hold
/// its integrators (`hold_integrators_while_saturated`, default on).
///
/// The thesis's controller (§4.3–4.4: observer, λ = 10, K = 9.5, ±4 V), on the delay-free
/// model with the corrected observer (see docs/control.md for the full listing):
///
///     auto obs = LuenbergerObserver<double, 2>::make(model, gain).value();
///     auto law = SlidingModeLaw<double, 2>::make(model, {.surface = {.lambda = 10},
///                                                        .switching = {.gain = 9.5}}).value();
///     auto smc = make_observer_controller(obs, law, Limits<double>{-4, 4}).value();
///     const double u = smc.step(r, y);
///
/// (`SlidingModeLaw<double, 2, Saturation>` with `.boundary_layer = φ` is the boundary-layer
/// law; see docs/control.md for why the relay's K = 9.5 chatters.)
///
/// `step` is O(N²), `noexcept`, allocation-free, no virtual calls. Models `Controller`.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <utility>

#include "magctl/control/control_law.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// When the measurement is taken relative to the command of the same sample.
enum class Sampling {
  command_first,  ///< y is the output produced by the previous command (any D)
  measure_first,  ///< y(k) is read before u(k) is computed (requires D = 0)
};

struct ObserverControllerOptions {
  bool hold_integrators_while_saturated = true;
  /// The sensor's or converter's full scale, in the units of y: a sample of r or y outside it
  /// is held out like a non-finite one (`Fault::out_of_range`), and the law's integral states
  /// are bounded by what errors inside it can need. ±inf: only non-finite samples (and those
  /// beyond `safe_magnitude`, control/limiter.hpp) are held out.
  Limits<double> measurement_range{};
};

template <Observer Obs, ControlLaw Law, Sampling Sm = Sampling::command_first, int MaxHorizon = 0,
          class Limiter = AmplitudeLimiter<typename Obs::scalar_type>>
class ObserverController {
  static_assert(std::is_same_v<typename Obs::scalar_type, typename Law::scalar_type>,
                "ObserverController: observer and law must use the same scalar type");
  static_assert(Obs::state_dim == Law::state_dim,
                "ObserverController: observer and law must have the same state dimension");
  static_assert(!(Law::needs_current_estimate && Sm == Sampling::command_first),
                "ObserverController: algebraic loop: the law needs the current estimate x(k|k), but with "
                "Sampling::command_first the measurement depends on the command (D != 0); use "
                "Sampling::measure_first with a D = 0 model and a current-form observer");
  static_assert(MaxHorizon >= 0, "ObserverController: MaxHorizon must be >= 0");
  static_assert(std::is_same_v<typename Limiter::scalar_type, typename Obs::scalar_type>,
                "ObserverController: the limiter must use the observer's scalar type");

 public:
  using scalar_type = typename Obs::scalar_type;
  using S = scalar_type;
  using observer_type = Obs;
  using law_type = Law;
  using limiter_type = Limiter;
  static constexpr int state_dim = Obs::state_dim;
  static constexpr Sampling sampling = Sm;
  static constexpr int max_horizon = MaxHorizon;

  /// The controller's own state (the observer's, the law's and the limiter's are theirs).
  struct State {
    S request = S(0);        ///< the law's last request, before limiting
    bool started = false;    ///< a sample has been taken since the last reset
    Fault faults = Fault::none;  ///< flags of the last step
  };

  [[nodiscard]] static Result<ObserverController> make(Obs observer, Law law, Limiter limiter,
                                                       ObserverControllerOptions options = {}) noexcept {
    if constexpr (Sm == Sampling::measure_first) {
      if (observer.model().D()(0, 0) != S(0))
        return make_error(ErrorCode::invalid_argument, "ObserverController: measure_first with D = ",
                          observer.model().D()(0, 0),
                          " != 0 is an algebraic loop (y(k) depends on u(k)); use command_first");
      if constexpr (Law::needs_current_estimate) {
        if (!observer.estimate_uses_current_measurement())
          return make_error(ErrorCode::invalid_argument,
                            "ObserverController: the law needs x(k|k) but the observer's estimate does not "
                            "use y(k) (use ObserverForm::current)");
      }
    }
    if constexpr (requires { law.sample_time(); observer.model().sample_time(); }) {
      const S t_obs = observer.model().sample_time();
      const S t_law = law.sample_time();
      if (!same_sample_time(t_obs, t_law)) {
        constexpr int digits = std::numeric_limits<S>::max_digits10;
        Error e = make_error(ErrorCode::invalid_argument, "ObserverController: the observer's sample_time = ");
        e.message.append(t_obs, digits);
        e.message << " differs from the law's sample_time = ";
        e.message.append(t_law, digits);
        e.message << " (relative difference " << std::abs(t_obs - t_law) / std::max(std::abs(t_obs), std::abs(t_law))
                  << "): make both from models of the same T";
        return e;
      }
    }
    const int h = law.horizon();
    if (h < 0 || h > MaxHorizon)
      return make_error(ErrorCode::invalid_argument, "ObserverController: the law's horizon h = ", h,
                        " exceeds MaxHorizon = ", MaxHorizon,
                        ": a model with D = 0 needs its reference h samples ahead; make the controller with "
                        "make_observer_controller<Sampling::command_first, H>(...) (or measure_first), H >= h");
    auto gate = MeasurementGate<S>::make(
        Limits<S>{static_cast<S>(options.measurement_range.lo), static_cast<S>(options.measurement_range.hi)},
        "ObserverController");
    if (!gate) return gate.error();
    // The law's integral states need hold no more than errors inside the range and commands
    // inside the limits can use: bounded, a finite glitch cannot wind them up for good.
    if constexpr (requires { law.bound_states(S(1), S(1)); })
      law.bound_states(gate->span(), limiter.limits().hi - limiter.limits().lo);
    const unsigned delay = static_cast<unsigned>(h) + (Sm == Sampling::command_first ? 1u : 0u);
    return ObserverController(std::move(observer), std::move(law), limiter, delay, options, *gate);
  }

  /// u(k) from the reference r(k + h) and the measurement y (see the file comment).
  [[nodiscard]] S step(S r, S y) noexcept {
    Fault f = Fault::none;
    if (!gate_.accepts(r)) [[unlikely]] {
      f = MeasurementGate<S>::flag(r);
      r = newest_reference();  // the last accepted reference (0 before the first)
    }
    const bool y_ok = gate_.accepts(y);
    if (!y_ok) [[unlikely]] f |= MeasurementGate<S>::flag(y);
    // Anti-windup: the previous output was clipped (hold_mask_ is `saturated` or none).
    const bool integrate = !has(st_.faults, hold_mask_);
    const S r_aligned = push_reference(r);

    bool error_valid = y_ok;
    if constexpr (Sm == Sampling::command_first) {
      if (st_.started) [[likely]] {
        observer_.advance(limiter_.output(), y, y_ok);
      } else {
        error_valid = false;  // no command has acted yet
        st_.started = true;
      }
    } else {
      observer_.correct(y);
      st_.started = true;
    }

    const LawContext<S, state_dim> ctx{r,        error_valid ? r_aligned - y : S(0), y_ok ? y : S(0), estimate(),
                                       limiter_.output(), error_valid, integrate};
    const S v = law_.step(ctx);
    st_.request = v;
    const S u = limiter_.limit(v, f);
    if constexpr (Sm == Sampling::measure_first) {
      observer_.predict(u);
      f |= observer_.faults();
    }
    st_.faults = f;
    return u;
  }

  /// Flags of the last step.
  [[nodiscard]] Fault faults() const noexcept { return st_.faults; }

  /// Observer back to the estimate it had when the controller was made, law at rest,
  /// output back to clamp(0).
  void reset() noexcept {
    observer_.reset(x0_);
    law_.reset();
    limiter_.reset();
    st_ = State{};
    ref_ = {};
    head_ = 0;
  }

  /// The last applied output u(k).
  [[nodiscard]] S output() const noexcept { return limiter_.output(); }
  /// The law's request before limiting (may be outside the limits; NaN only if the law failed).
  [[nodiscard]] S request() const noexcept { return st_.request; }
  [[nodiscard]] int horizon() const noexcept { return law_.horizon(); }
  [[nodiscard]] const Obs& observer() const noexcept { return observer_; }
  [[nodiscard]] const Law& law() const noexcept { return law_; }
  /// For run-time parameter changes through the law's validated setters.
  [[nodiscard]] Law& law() noexcept { return law_; }
  [[nodiscard]] const Limiter& limiter() const noexcept { return limiter_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  /// The measurement range in use (the given one capped at ±safe_magnitude).
  [[nodiscard]] const Limits<S>& measurement_range() const noexcept { return gate_.range(); }

 private:
  ObserverController(Obs observer, Law law, Limiter limiter, unsigned delay, ObserverControllerOptions options,
                     MeasurementGate<S> gate) noexcept
      : observer_(std::move(observer)), law_(std::move(law)), limiter_(limiter), delay_(delay),
        hold_mask_(options.hold_integrators_while_saturated ? Fault::saturated : Fault::none), gate_(gate),
        x0_(observer_.prediction()) {
    reset();
  }

  [[gnu::always_inline]] const auto& estimate() const noexcept {
    if constexpr (Sm == Sampling::command_first) {
      return observer_.prediction();
    } else {
      return observer_.estimate();
    }
  }

  // The reference delay: r pushed `delay_` samples ago. With MaxHorizon = 0 the delay is one
  // sample (command_first) or none (measure_first): a scalar. Otherwise a ring of the last
  // delay_ + 1 references, a power-of-two size for a masked index.
  static constexpr bool scalar_delay = MaxHorizon == 0;
  static constexpr unsigned ring_size = scalar_delay ? 1u : std::bit_ceil(static_cast<unsigned>(MaxHorizon) + 2u);
  static constexpr unsigned ring_mask = ring_size - 1u;

  [[gnu::always_inline]] S newest_reference() const noexcept { return ref_[head_]; }

  /// Pushes r(k) (finite) and returns the reference aligned with the measurement.
  [[gnu::always_inline]] S push_reference(S r) noexcept {
    if constexpr (scalar_delay) {
      if constexpr (Sm == Sampling::measure_first) {
        ref_[0] = r;
        return r;
      } else {
        const S aligned = st_.started ? ref_[0] : r;  // the first sample has no past reference
        ref_[0] = r;
        return aligned;
      }
    } else {
      if (!st_.started) [[unlikely]] ref_.fill(r);
      head_ = (head_ + 1u) & ring_mask;
      ref_[head_] = r;
      return ref_[(head_ - delay_) & ring_mask];
    }
  }

  Obs observer_;
  Law law_;
  Limiter limiter_;
  // parameters
  unsigned delay_;
  Fault hold_mask_;
  MeasurementGate<S> gate_;
  Vec<S, state_dim> x0_;
  // state
  State st_{};
  std::array<S, ring_size> ref_{};
  unsigned head_ = 0;
};

/// `ObserverController` with amplitude limits only (no rate clamp in the code).
template <Sampling Sm = Sampling::command_first, int MaxHorizon = 0, Observer Obs, ControlLaw Law>
[[nodiscard]] Result<ObserverController<Obs, Law, Sm, MaxHorizon>> make_observer_controller(
    Obs observer, Law law, Limits<typename Obs::scalar_type> limits = {}, ObserverControllerOptions options = {}) noexcept {
  auto limiter = AmplitudeLimiter<typename Obs::scalar_type>::make(limits);
  if (!limiter) return limiter.error();
  return ObserverController<Obs, Law, Sm, MaxHorizon>::make(std::move(observer), std::move(law), *limiter, options);
}

/// `ObserverController` with amplitude limits and at most `max_rate_per_sample` change per
/// sample (+inf: a rate clamp that never acts; prefer the overload without a rate).
template <Sampling Sm = Sampling::command_first, int MaxHorizon = 0, Observer Obs, ControlLaw Law>
[[nodiscard]] Result<ObserverController<Obs, Law, Sm, MaxHorizon, OutputLimiter<typename Obs::scalar_type>>>
make_observer_controller(Obs observer, Law law, Limits<typename Obs::scalar_type> limits,
                         typename Obs::scalar_type max_rate_per_sample, ObserverControllerOptions options = {}) noexcept {
  using S = typename Obs::scalar_type;
  auto limiter = OutputLimiter<S>::make(limits, max_rate_per_sample);
  if (!limiter) return limiter.error();
  return ObserverController<Obs, Law, Sm, MaxHorizon, OutputLimiter<S>>::make(std::move(observer), std::move(law),
                                                                            *limiter, options);
}

}  // namespace magctl
