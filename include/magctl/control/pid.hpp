#pragma once
/// \file control/pid.hpp
/// Discrete PID controller, positional form, with setpoint weights, a filtered derivative,
/// feed-forward, output limits, anti-windup, bumpless gain changes and manual→auto transfer.
///
/// Continuous law (Åström & Hägglund, *Advanced PID Control*, ISA 2006, ch. 3: setpoint
/// weighting, derivative filter, windup, bumpless transfer; the thesis's eq. 4.1 is the special
/// case b = c = 1, Tf = 0, with u0 = I(0)):
///
///     u = kp (b r − y) + ki ∫(r − y) dt + kd · s/(1 + s Tf) · (c r − y) + u_ff
///
/// Discretised with sample time T (Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed.
/// 1997, ch. 8; k is the sample index, e = r − y, e_d = c r − y):
///
///     P(k) = kp (b r(k) − y(k))
///     I(k) = I(k−1) + ci0 e(k) + ci1 e(k−1)  [+ anti-windup term, below]
///            forward Euler  (ci0, ci1) = (0, ki T)        I(k) uses errors up to k−1
///            backward Euler (ci0, ci1) = (ki T, 0)
///            trapezoidal    (ci0, ci1) = (ki T/2, ki T/2) the thesis's rule (msmc.c: Ki/FSAMP/2)
///     D(k) = ad D(k−1) + bd (e_d(k) − e_d(k−1)),
///            ad = (2Tf − T)/(2Tf + T),  bd = 2 kd/(2Tf + T)         (Tustin, s → (2/T)(z−1)/(z+1))
///     v(k) = P(k) + I(k) + D(k) + u_ff(k),    u(k) = limit(v(k))    (control/limiter.hpp)
///
/// Derivative filter: Tf is given directly (`filter_tf`) or as Tf = Td/N = kd/(kp N)
/// (`filter_n`). The Tustin pole ad lies in (−1, 1) for every Tf > 0, but it is negative for
/// Tf < T/2: the derivative then alternates in sign at the Nyquist frequency and its decay
/// vanishes as Tf → 0 (ad → −1). magctl therefore requires Tf = 0 or Tf ≥ T/2, so that
/// 0 ≤ ad < 1. At Tf = T/2 the filter is exactly the unfiltered backward difference
/// kd (e_d(k) − e_d(k−1))/T, and Tf = 0 selects that same difference (the thesis's).
/// The step response of D to a unit step of e_d is bd·ad^k, whose sum times T is exactly kd
/// (the area of the continuous impulse kd δ).
///
/// Derivative on error: c = 1 (default, the thesis); derivative on measurement: c = 0.
///
/// Anti-windup (Åström & Hägglund 2006, ch. 3), a template parameter (`Pid<S, AntiWindup::…>`,
/// default `clamping`): it selects code, so it is a type, not a value:
/// - `none`: I integrates regardless of saturation (winds up; for comparison only).
/// - `clamping` (conditional integration): this sample's increment ci0 e(k) + ci1 e(k−1) is
///   dropped when the output is limited (u ≠ v) and the increment points further into the limit.
/// - `back_calculation`: I(k) += kt T (u(k) − v(k)); in saturation I settles where
///   ki e + kt (u − v) = 0. Requires 0 < kt ≤ 1/T (kt T > 1 over-corrects each sample).
///
/// Bumpless transfer: `set_params` revalidates everything (all or nothing) and shifts I by
/// P_old − P_new evaluated at the last inputs, so v does not jump when gains or b change; c is
/// re-applied to the remembered e_d(k−1). In manual mode the output is the operator's value
/// and I tracks it (I = u − P − D − u_ff every sample), so `set_auto` takes over without a bump.
///
/// | quantity  | meaning                               | unit                       |
/// |-----------|---------------------------------------|----------------------------|
/// | r, y      | reference, measurement                | output unit (µm)           |
/// | u, u_ff   | control, feed-forward                 | actuator unit (V)          |
/// | kp        | proportional gain                     | V/µm                       |
/// | ki        | integral gain                         | V/(µm·s)                   |
/// | kd        | derivative gain                       | V·s/µm                     |
/// | T, Tf     | sample time, derivative filter time   | s                          |
/// | kt        | back-calculation tracking gain        | 1/s                        |
///
/// Inputs r(k), y(k), u_ff(k); output u(k); direct feedthrough from all three (P, D and the
/// backward/trapezoidal integral act on the current sample). State: I, D, e(k−1), e_d(k−1),
/// last inputs, last output. `step` is O(1) (about a dozen multiply-adds), noexcept, no heap.
/// A non-finite r, y or u_ff (or an overflowed sum) holds the last output, raises
/// `Fault::non_finite_input` and leaves the state untouched; an r or y outside
/// `measurement_range` (the sensor's full scale) does the same with `Fault::out_of_range`; the
/// next accepted sample resumes. `make` refuses gains whose coefficients (kp, ki T,
/// 2 kd/(2Tf + T)) exceed `safe_magnitude` (control/limiter.hpp): kd = 1e308 would hold the
/// output at 0 on every sample.
///
/// Composites (control/error_feedback.hpp) call `step(r, y, u_ff, limiter)`: the same sample
/// limited by their limiter instead of the own limits, so that anti-windup sees the output
/// really applied. `propose(r, y, u_ff)` evaluates v without changing anything.

#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <string_view>

#include "magctl/control/limiter.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// How the integral is discretised (see the file comment).
enum class IntegralRule : std::uint8_t { forward_euler, backward_euler, trapezoidal };

/// What the integrator does while the output is limited.
enum class AntiWindup : std::uint8_t { none, clamping, back_calculation };

/// Automatic (the law computes u) or manual (the operator sets u; the law tracks it).
enum class ControlMode : std::uint8_t { automatic, manual };

/// The manual mode both PID forms share: the mode and the operator's output.
template <Scalar S>
struct ManualMode {
  ControlMode mode = ControlMode::automatic;
  S output = S(0);  ///< the operator's output while manual

  [[nodiscard]] bool manual() const noexcept { return mode == ControlMode::manual; }
  /// Manual with output `u`, if finite (`who` names the law in the error).
  [[nodiscard]] Status set(S u, std::string_view who) noexcept {
    if (!is_finite(u)) return make_error(ErrorCode::non_finite, who, ": manual output = ", u, " must be finite");
    output = u;
    mode = ControlMode::manual;
    return {};
  }
};

/// Parameters of `Pid`; validated by `Pid::make` and `Pid::set_params`.
template <Scalar S>
struct PidParams {
  S kp = 0;            ///< proportional gain, ≥ 0
  S ki = 0;            ///< integral gain, ≥ 0
  S kd = 0;            ///< derivative gain, ≥ 0
  S sample_time = 0;   ///< T > 0 [s]
  S filter_tf = 0;     ///< derivative filter time constant Tf [s]: 0 (unfiltered) or ≥ T/2
  S filter_n = 0;      ///< alternatively Tf = kd/(kp N) when N > 0 (needs kp > 0); not both
  S b = 1;             ///< setpoint weight of P, in [0, 1]
  S c = 1;             ///< setpoint weight of D, in [0, 1]: 1 on error, 0 on measurement
  IntegralRule integral_rule = IntegralRule::trapezoidal;
  S kt = 0;            ///< back-calculation tracking gain [1/s], 0 < kt ≤ 1/T with AntiWindup::back_calculation
  Limits<S> limits{};  ///< output amplitude limits (±inf: none)
  S max_rate = std::numeric_limits<S>::infinity();  ///< largest output change per sample, > 0
  /// The sensor's full scale (units of y): an r or y outside it is held out like a non-finite
  /// one (`Fault::out_of_range`); ±inf: only non-finite ones (and beyond `safe_magnitude`).
  Limits<S> measurement_range{};
};

/// The state of a `Pid`, visible for logging; `reset` restores it.
template <Scalar S>
struct PidState {
  S integral = 0;    ///< I(k−1), which also carries the operating-point bias u0
  S derivative = 0;  ///< D(k−1)
  S e_prev = 0;      ///< e(k−1)
  S ed_prev = 0;     ///< e_d(k−1) = c r(k−1) − y(k−1)
  S r_prev = 0;      ///< last finite reference
  S y_prev = 0;      ///< last finite measurement
};

namespace detail {

template <Scalar S>
struct PidCoeffs {
  S kp, b, c, ci0, ci1, ad, bd, kt_t, tf;
  MeasurementGate<S> gate;
};

/// What a PID asks `limiter` for on a sample it holds out: the last output where the limiter
/// has one (no flag of its own), NaN otherwise (which any limiter holds).
template <Scalar S, class Limiter>
[[nodiscard]] inline S held_request(const Limiter& limiter) noexcept {
  if constexpr (requires { { limiter.output() } -> std::convertible_to<S>; }) {
    return S(limiter.output());
  } else {
    return std::numeric_limits<S>::quiet_NaN();
  }
}

/// Refuses a derived coefficient beyond `safe_magnitude` (`what` names it and its formula):
/// times an error it would overflow, and the output would be held on every sample.
template <Scalar S>
[[nodiscard]] Status pid_require_coefficient(std::string_view who, std::string_view gain, S gain_value,
                                             std::string_view what, S value) noexcept {
  if (std::abs(value) <= safe_magnitude<S>()) return {};
  return make_error(ErrorCode::invalid_argument, who, ": ", gain, " = ", gain_value, " gives ", what, " = ", value,
                    " beyond ", safe_magnitude<S>(), " (a gain times an error would overflow)");
}

template <Scalar S>
[[nodiscard]] Status pid_require_nonnegative(std::string_view who, std::string_view name, S value) noexcept {
  if (!is_finite(value)) return make_error(ErrorCode::non_finite, who, ": ", name, " = ", value, " must be finite");
  if (value < S(0)) return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", value, " must be >= 0");
  return {};
}

template <Scalar S>
[[nodiscard]] Status pid_require_sample_time(std::string_view who, S t) noexcept {
  if (!is_finite(t)) return make_error(ErrorCode::non_finite, who, ": sample_time = ", t, " must be finite");
  if (!(t > S(0))) return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", t, " must be > 0");
  return {};
}

template <Scalar S, AntiWindup AW>
[[nodiscard]] Result<PidCoeffs<S>> design_pid(const PidParams<S>& p) noexcept {
  constexpr std::string_view who = "Pid";
  MAGCTL_TRY(pid_require_nonnegative(who, "kp", p.kp));
  MAGCTL_TRY(pid_require_nonnegative(who, "ki", p.ki));
  MAGCTL_TRY(pid_require_nonnegative(who, "kd", p.kd));
  MAGCTL_TRY(pid_require_sample_time(who, p.sample_time));
  MAGCTL_TRY(pid_require_nonnegative(who, "filter_tf", p.filter_tf));
  MAGCTL_TRY(pid_require_nonnegative(who, "filter_n", p.filter_n));
  MAGCTL_TRY(pid_require_nonnegative(who, "b", p.b));
  MAGCTL_TRY(pid_require_nonnegative(who, "c", p.c));
  MAGCTL_TRY(pid_require_nonnegative(who, "kt", p.kt));
  const S t = p.sample_time;
  if (p.b > S(1)) return make_error(ErrorCode::invalid_argument, "Pid: b = ", p.b, " must be <= 1");
  if (p.c > S(1)) return make_error(ErrorCode::invalid_argument, "Pid: c = ", p.c, " must be <= 1");
  if (p.filter_tf > S(0) && p.filter_n > S(0))
    return make_error(ErrorCode::invalid_argument, "Pid: filter_tf = ", p.filter_tf, " and filter_n = ", p.filter_n,
                      " both set; give the derivative filter one way only");
  if (p.filter_tf > S(0) && p.filter_tf < t / S(2))
    return make_error(ErrorCode::invalid_argument, "Pid: filter_tf = ", p.filter_tf,
                      " must be 0 or >= sample_time/2 = ", t / S(2), " (Tustin filter pole must be >= 0)");
  S tf = p.filter_tf;
  if (p.filter_n > S(0) && p.kd > S(0)) {
    if (!(p.kp > S(0)))
      return make_error(ErrorCode::invalid_argument, "Pid: filter_n = ", p.filter_n,
                        " needs kp > 0 (Tf = kd/(kp N)); use filter_tf when kp = 0");
    tf = p.kd / (p.kp * p.filter_n);
    if (!(tf >= t / S(2)))
      return make_error(ErrorCode::invalid_argument, "Pid: filter_n = ", p.filter_n, " gives Tf = kd/(kp N) = ", tf,
                        " s < sample_time/2 = ", t / S(2), " (Tustin filter pole must be >= 0)");
  }
  if (p.kt * t > S(1))
    return make_error(ErrorCode::invalid_argument, "Pid: kt = ", p.kt, " must be <= 1/sample_time = ", S(1) / t);
  if (AW == AntiWindup::back_calculation && !(p.kt > S(0)))
    return make_error(ErrorCode::invalid_argument,
                      "Pid: kt = 0 with anti_windup = back_calculation; the tracking gain must be > 0");
  MAGCTL_TRY(check_output_limits(who, "limits", "max_rate", p.limits, p.max_rate));

  PidCoeffs<S> k{};
  k.kp = p.kp;
  k.b = p.b;
  k.c = p.c;
  const S kit = p.ki * t;
  switch (p.integral_rule) {
    case IntegralRule::forward_euler: k.ci0 = S(0); k.ci1 = kit; break;
    case IntegralRule::backward_euler: k.ci0 = kit; k.ci1 = S(0); break;
    case IntegralRule::trapezoidal: k.ci0 = kit / S(2); k.ci1 = kit / S(2); break;
  }
  const S tf_eff = tf > S(0) ? tf : t / S(2);  // Tf = T/2 is the plain backward difference
  k.ad = (S(2) * tf_eff - t) / (S(2) * tf_eff + t);
  k.bd = S(2) * p.kd / (S(2) * tf_eff + t);
  k.kt_t = AW == AntiWindup::back_calculation ? p.kt * t : S(0);
  k.tf = tf;
  MAGCTL_TRY(pid_require_coefficient(who, "kp", p.kp, "kp", k.kp));
  MAGCTL_TRY(pid_require_coefficient(who, "ki", p.ki, "the integral weight ki T", kit));
  MAGCTL_TRY(pid_require_coefficient(who, "kd", p.kd, "the derivative weight 2 kd/(2 Tf + T)", k.bd));
  auto gate = MeasurementGate<S>::make(p.measurement_range, who);
  if (!gate) return gate.error();
  k.gate = *gate;
  return k;
}

}  // namespace detail

template <Scalar S, AntiWindup AW = AntiWindup::clamping>
class Pid {
 public:
  using scalar_type = S;
  using Params = PidParams<S>;
  using State = PidState<S>;
  static constexpr AntiWindup anti_windup = AW;

  /// Validates `params` (every rule in `PidParams`) and makes a controller at rest.
  [[nodiscard]] static Result<Pid> make(const Params& params) noexcept {
    auto k = detail::design_pid<S, AW>(params);
    if (!k.ok()) return k.error();
    return Pid(params, k.value());
  }

  /// u(k) = limit(v(k)) with no feed-forward.
  [[nodiscard, gnu::always_inline]] S step(S r, S y) noexcept { return step(r, y, S(0), limiter_); }

  /// u(k) = limit(P + I + D + u_ff) with this controller's own limits.
  [[nodiscard, gnu::always_inline]] S step(S r, S y, S feedforward) noexcept { return step(r, y, feedforward, limiter_); }

  /// One sample limited by `limiter` (anything with `S apply(S)` that holds its last output on
  /// NaN, such as `OutputLimiter`) instead of the own limits: what a composite calls. The
  /// integrator update sees the output `limiter` really applied.
  template <class Limiter>
  [[nodiscard, gnu::always_inline]] S step(S r, S y, S feedforward, Limiter& limiter) noexcept {
    const S e = r - y;
    const S ed = k_.c * r - y;
    const S p = k_.kp * (k_.b * r - y);  // difference first: r ≈ y in a loop, kp may be large
    const S d = k_.ad * st_.derivative + k_.bd * (ed - st_.ed_prev);
    const S di = k_.ci0 * e + k_.ci1 * st_.e_prev;
    // The integral, stored by the previous step, is added last: the sum of the terms computed
    // from this sample's inputs does not wait for its store-to-load round trip.
    const S v = (p + di + d + feedforward) + st_.integral;
    // Every input reaches v through an add or a multiply, so a NaN or inf anywhere (and any
    // overflow) shows up in v: one check guards the state.
    // ... and r, y outside the measurement range are held out the same way.
    if (!(is_finite(v) && k_.gate.accepts(r) && k_.gate.accepts(y))) [[unlikely]] {
      law_faults_ = rejected(v, r, y);
      return limiter.apply(manual_.manual() ? manual_.output : detail::held_request<S>(limiter));
    }
    law_faults_ = Fault::none;
    if (manual_.manual()) {
      const S u = limiter.apply(manual_.output);
      commit(u - p - d - feedforward, d, e, ed, r, y);  // I tracks the applied u
      return u;
    }
    const S u = limiter.apply(v);
    S integral = st_.integral + di;
    if constexpr (AW == AntiWindup::clamping) {
      if (di * (v - u) > S(0)) integral = st_.integral;  // limited (u ≠ v) and ΔI pushes on
    } else if constexpr (AW == AntiWindup::back_calculation) {
      integral += k_.kt_t * (u - v);
    }
    commit(integral, d, e, ed, r, y);
    return u;
  }

  /// v(k) that `step(r, y, feedforward)` would limit now (the manual value in manual mode;
  /// NaN for non-finite inputs). Changes nothing; v is affine in r, y and u_ff.
  [[nodiscard]] S propose(S r, S y, S feedforward = S(0)) const noexcept {
    if (manual_.manual()) return manual_.output;
    const S p = k_.kp * (k_.b * r - y);
    const S d = k_.ad * st_.derivative + k_.bd * (k_.c * r - y - st_.ed_prev);
    const S v = (p + (k_.ci0 * (r - y) + k_.ci1 * st_.e_prev) + d + feedforward) + st_.integral;
    return is_finite(v) ? v : std::numeric_limits<S>::quiet_NaN();
  }

  /// New parameters, validated as in `make`; on error nothing changes. I is shifted so that
  /// v at the last inputs is unchanged (bumpless); the last output is kept, clamped into the
  /// new limits.
  [[nodiscard]] Status set_params(const Params& params) noexcept {
    auto k = detail::design_pid<S, AW>(params);
    if (!k.ok()) return k.error();
    const detail::PidCoeffs<S>& n = k.value();
    const S p_old = k_.kp * (k_.b * st_.r_prev - st_.y_prev);
    const S p_new = n.kp * (n.b * st_.r_prev - st_.y_prev);
    st_.integral += p_old - p_new;
    st_.ed_prev = n.c * st_.r_prev - st_.y_prev;
    const S u_last = limiter_.output();
    limiter_ = OutputLimiter<S>::make(params.limits, params.max_rate).value();
    limiter_.reset(u_last);
    params_ = params;
    k_ = n;
    return {};
  }

  /// Manual mode with operator output `u_manual` (still limited). Take at least one step in
  /// manual before `set_auto` so that the integrator has tracked the output.
  [[nodiscard]] Status set_manual(S u_manual) noexcept { return manual_.set(u_manual, "Pid"); }
  /// Back to automatic; bumpless after manual steps.
  void set_auto() noexcept { manual_.mode = ControlMode::automatic; }
  [[nodiscard]] ControlMode mode() const noexcept { return manual_.mode; }

  /// From rest (all past signals zero), automatic mode, with integrator and output at u0
  /// (the thesis's u0; 0 by default).
  void reset(S u0 = S(0)) noexcept {
    st_ = State{};
    st_.integral = is_finite(u0) ? u0 : S(0);
    limiter_.reset(st_.integral);
    manual_ = {};
    law_faults_ = Fault::none;
  }

  /// Flags of the last step: non_finite_input, saturated, rate_limited.
  [[nodiscard]] Fault faults() const noexcept { return law_faults_ | limiter_.faults(); }
  /// The last output of `step`.
  [[nodiscard]] S output() const noexcept { return limiter_.output(); }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  /// The derivative filter's time constant in use (from filter_tf or filter_n; 0: unfiltered).
  [[nodiscard]] S filter_time_constant() const noexcept { return k_.tf; }

 private:
  /// The flags of a sample `step` held out.
  [[nodiscard]] Fault rejected(S v, S r, S y) const noexcept {
    Fault f = is_finite(v) ? Fault::none : Fault::non_finite_input;
    if (!k_.gate.accepts(r)) f |= MeasurementGate<S>::flag(r);
    if (!k_.gate.accepts(y)) f |= MeasurementGate<S>::flag(y);
    return f;
  }

  void commit(S integral, S d, S e, S ed, S r, S y) noexcept {
    if (!is_finite(integral)) {  // I + ΔI overflowed although v did not
      law_faults_ = Fault::non_finite_input;
      return;
    }
    st_.integral = integral;
#if defined(__GNUC__)
    // A compiler-only barrier (no instruction): it keeps GCC's SLP vectoriser from merging the
    // six state stores into one 256-bit store, whose parts the next sample's scalar loads
    // cannot forward from (a store-forwarding stall: 12.6 → 7 ns per step measured, see
    // docs/benchmarks.md).
    asm volatile("" ::: "memory");
#endif
    st_.derivative = d;
    st_.e_prev = e;
    st_.ed_prev = ed;
    st_.r_prev = r;
    st_.y_prev = y;
  }

  Pid(const Params& params, const detail::PidCoeffs<S>& k) noexcept
      : params_(params), k_(k), limiter_(OutputLimiter<S>::make(params.limits, params.max_rate).value()) {
    reset();
  }

  Params params_;
  detail::PidCoeffs<S> k_;
  OutputLimiter<S> limiter_;
  State st_{};
  ManualMode<S> manual_{};
  Fault law_faults_ = Fault::none;
};

}  // namespace magctl
