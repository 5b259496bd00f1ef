#pragma once
/// \file control/pid_incremental.hpp
/// Discrete PID controller in incremental (velocity) form: the thesis's implementation.
///
///     Δu(k) = K0 e(k) + K1 e(k−1) + K2 e(k−2) + (u_ff(k) − u_ff(k−1))
///     u(k)  = limit(u(k−1) + Δu(k))
///     K0 = Kp + Ki T/2 + Kd/T,   K1 = −Kp + Ki T/2 − 2 Kd/T,   K2 = Kd/T
///
/// Source: thesis eq. 4.1 discretised as in its program msmc.c (`K0 = Kp + Ki/FSAMP/2 +
/// Kd*FSAMP`, ...): the Ki T/2 terms are the trapezoidal rule for the integral, Kd/T the
/// backward difference for the derivative (the thesis's §4.2; docs/thesis.md); Åström & Wittenmark,
/// *Computer-Controlled Systems* (1997), ch. 8 (velocity algorithms). While the output is not
/// limited, u(k) equals the positional `Pid` with IntegralRule::trapezoidal, Tf = 0, b = c = 1
/// (its difference u(k) − u(k−1) is exactly Δu(k) above).
///
/// Why the limits do not wind up: the form accumulates the *applied* (limited) output u(k−1),
/// not an internal integral, so after any time in saturation the state is the limit itself and
/// the first increment of the opposite sign leaves the limit at once.
///
/// | quantity  | meaning                       | unit        |
/// |-----------|-------------------------------|-------------|
/// | r, y, e   | reference, measurement, r − y | µm          |
/// | u, u_ff   | control, feed-forward         | V           |
/// | Kp, Ki, Kd| gains                         | V/µm, V/(µm·s), V·s/µm |
/// | T         | sample time                   | s           |
///
/// Inputs r(k), y(k), u_ff(k); output u(k), direct feedthrough (K0). State: u(k−1), e(k−1),
/// e(k−2), u_ff(k−1). `step` is O(1) (four multiply-adds and the limiter), noexcept, no heap.
/// A non-finite input (or an overflowed increment) holds the last output, raises
/// `Fault::non_finite_input` and leaves the state untouched; an r or y outside
/// `measurement_range` does the same with `Fault::out_of_range`. `make` refuses gains whose
/// coefficients exceed `safe_magnitude` (control/limiter.hpp). Gain changes are bumpless by
/// construction (Kp multiplies only the change of the error). Manual mode outputs the
/// operator's value and keeps the error history running, so `set_auto` is bumpless too.
/// Composites call `step(r, y, u_ff, limiter)` as in control/pid.hpp.

#include <limits>

#include "magctl/control/limiter.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// Parameters of `IncrementalPid`; validated by `make` and `set_params`.
template <Scalar S>
struct IncrementalPidParams {
  S kp = 0;            ///< proportional gain, ≥ 0
  S ki = 0;            ///< integral gain, ≥ 0
  S kd = 0;            ///< derivative gain, ≥ 0
  S sample_time = 0;   ///< T > 0 [s]
  Limits<S> limits{};  ///< output amplitude limits (±inf: none)
  S max_rate = std::numeric_limits<S>::infinity();  ///< largest output change per sample, > 0
  /// The sensor's full scale (units of y): an r or y outside it is held out like a non-finite
  /// one (`Fault::out_of_range`); ±inf: only non-finite ones (and beyond `safe_magnitude`).
  Limits<S> measurement_range{};
};

/// The state of an `IncrementalPid`, visible for logging.
template <Scalar S>
struct IncrementalPidState {
  S u_prev = 0;   ///< u(k−1) as applied (limited)
  S e1 = 0;       ///< e(k−1)
  S e2 = 0;       ///< e(k−2)
  S ff_prev = 0;  ///< u_ff(k−1)
};

template <Scalar S>
class IncrementalPid {
 public:
  using scalar_type = S;
  using Params = IncrementalPidParams<S>;
  using State = IncrementalPidState<S>;

  [[nodiscard]] static Result<IncrementalPid> make(const Params& params) noexcept {
    MAGCTL_TRY(validate(params));
    return IncrementalPid(params);
  }

  [[nodiscard, gnu::always_inline]] S step(S r, S y) noexcept { return step(r, y, S(0), limiter_); }

  [[nodiscard, gnu::always_inline]] S step(S r, S y, S feedforward) noexcept { return step(r, y, feedforward, limiter_); }

  /// One sample limited by `limiter` instead of the own limits (what a composite calls); the
  /// form accumulates the output `limiter` really applied.
  template <class Limiter>
  [[nodiscard, gnu::always_inline]] S step(S r, S y, S feedforward, Limiter& limiter) noexcept {
    const S e = r - y;
    const S v = st_.u_prev + k0_ * e + k1_ * st_.e1 + k2_ * st_.e2 + (feedforward - st_.ff_prev);
    // NaN/inf in any input, or an overflow, reaches v; r, y outside the range are held out too.
    if (!(is_finite(v) && gate_.accepts(r) && gate_.accepts(y))) [[unlikely]] {
      law_faults_ = rejected(v, r, y);
      const S u = limiter.apply(manual_.manual() ? manual_.output : detail::held_request<S>(limiter));
      st_.u_prev = u;  // the error history is kept; u is the held (or manual) output
      return u;
    }
    law_faults_ = Fault::none;
    const S u = limiter.apply(manual_.manual() ? manual_.output : v);
    st_ = State{u, e, st_.e1, feedforward};
    return u;
  }

  /// u(k−1) + Δu(k) that `step` would limit now (the manual value in manual mode; NaN for
  /// non-finite inputs). Changes nothing.
  [[nodiscard]] S propose(S r, S y, S feedforward = S(0)) const noexcept {
    if (manual_.manual()) return manual_.output;
    const S v = st_.u_prev + k0_ * (r - y) + k1_ * st_.e1 + k2_ * st_.e2 + (feedforward - st_.ff_prev);
    return is_finite(v) ? v : std::numeric_limits<S>::quiet_NaN();
  }

  /// New gains, limits or sample time; validated first, nothing changes on error. Bumpless.
  [[nodiscard]] Status set_params(const Params& params) noexcept {
    MAGCTL_TRY(validate(params));
    params_ = params;
    gate_ = MeasurementGate<S>::make(params.measurement_range, "IncrementalPid").value();
    set_coefficients();
    limiter_ = OutputLimiter<S>::make(params.limits, params.max_rate).value();
    limiter_.reset(st_.u_prev);  // u(k−1) as applied (also inside a composite), clamped
    st_.u_prev = limiter_.output();
    return {};
  }

  [[nodiscard]] Status set_manual(S u_manual) noexcept { return manual_.set(u_manual, "IncrementalPid"); }
  void set_auto() noexcept { manual_.mode = ControlMode::automatic; }
  [[nodiscard]] ControlMode mode() const noexcept { return manual_.mode; }

  /// From rest (past errors zero), automatic mode, output u0.
  void reset(S u0 = S(0)) noexcept {
    limiter_.reset(u0);
    st_ = State{};
    st_.u_prev = limiter_.output();
    manual_ = {};
    law_faults_ = Fault::none;
  }

  [[nodiscard]] Fault faults() const noexcept { return law_faults_ | limiter_.faults(); }
  [[nodiscard]] S output() const noexcept { return limiter_.output(); }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  /// K0, K1, K2 as used by `step`.
  [[nodiscard]] S k0() const noexcept { return k0_; }
  [[nodiscard]] S k1() const noexcept { return k1_; }
  [[nodiscard]] S k2() const noexcept { return k2_; }

 private:
  [[nodiscard]] static Status validate(const Params& p) noexcept {
    constexpr std::string_view who = "IncrementalPid";
    MAGCTL_TRY(detail::pid_require_nonnegative(who, "kp", p.kp));
    MAGCTL_TRY(detail::pid_require_nonnegative(who, "ki", p.ki));
    MAGCTL_TRY(detail::pid_require_nonnegative(who, "kd", p.kd));
    MAGCTL_TRY(detail::pid_require_sample_time(who, p.sample_time));
    MAGCTL_TRY(check_output_limits(who, "limits", "max_rate", p.limits, p.max_rate));
    const S t = p.sample_time;
    MAGCTL_TRY(detail::pid_require_coefficient(who, "kp", p.kp, "kp", p.kp));
    MAGCTL_TRY(detail::pid_require_coefficient(who, "ki", p.ki, "the integral weight ki T/2", p.ki * t / S(2)));
    MAGCTL_TRY(detail::pid_require_coefficient(who, "kd", p.kd, "the derivative weight 2 kd/T", S(2) * p.kd / t));
    MAGCTL_TRY(detail::pid_require_coefficient(who, "kd", p.kd, "K0 = kp + ki T/2 + kd/T",
                                               p.kp + p.ki * t / S(2) + p.kd / t));
    auto gate = MeasurementGate<S>::make(p.measurement_range, who);
    if (!gate) return gate.error();
    return {};
  }

  /// The flags of a sample `step` held out.
  [[nodiscard]] Fault rejected(S v, S r, S y) const noexcept {
    Fault f = is_finite(v) ? Fault::none : Fault::non_finite_input;
    if (!gate_.accepts(r)) f |= MeasurementGate<S>::flag(r);
    if (!gate_.accepts(y)) f |= MeasurementGate<S>::flag(y);
    return f;
  }

  explicit IncrementalPid(const Params& params) noexcept
      : params_(params), limiter_(OutputLimiter<S>::make(params.limits, params.max_rate).value()),
        gate_(MeasurementGate<S>::make(params.measurement_range, "IncrementalPid").value()) {
    set_coefficients();
    reset();
  }

  void set_coefficients() noexcept {
    const S t = params_.sample_time;
    k0_ = params_.kp + params_.ki * t / S(2) + params_.kd / t;
    k1_ = -params_.kp + params_.ki * t / S(2) - S(2) * params_.kd / t;
    k2_ = params_.kd / t;
  }

  Params params_;
  OutputLimiter<S> limiter_;
  MeasurementGate<S> gate_;
  S k0_ = 0, k1_ = 0, k2_ = 0;
  State st_{};
  ManualMode<S> manual_{};
  Fault law_faults_ = Fault::none;
};

}  // namespace magctl
