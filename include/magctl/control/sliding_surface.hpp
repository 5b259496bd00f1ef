#pragma once
/// \file control/sliding_surface.hpp
/// The sliding surface of a tracking error, sample by sample.
///
///     S = (d/dt + λ)^(n−1) e                 (integral = false)
///     S = (d/dt + λ)^n ∫e dt                  (integral = true)
///
/// With n = 2 and the integral this is the thesis's surface, eq. 4.9:
///
///     S = ė + 2λ e + λ² ∫e dt,        e = r − y
///
/// Source: thesis §4.4, eq. 4.8–4.9 (after Slotine & Li, *Applied Nonlinear Control*, 1991,
/// ch. 7, eq. 7.3 and its integral variant). Expanding the binomial:
///
/// | n | integral = false        | integral = true                      |
/// |---|-------------------------|--------------------------------------|
/// | 1 | e                       | e + λ∫e                              |
/// | 2 | ė + λe                  | ė + 2λe + λ²∫e        (eq. 4.9)      |
/// | 3 | ë + 2λė + λ²e           | ë + 3λė + 3λ²e + λ³∫e                |
///
/// Discretisation (sample time T):
/// - derivative: ė is the output of the filter s/(τs + 1) discretised by backward Euler,
///       ė(k) = a ė(k−1) + b (e(k) − e(k−1)),   a = τ/(τ + T),  b = 1/(τ + T);
///   τ = 0 is the thesis's plain difference (eq. 4.16). The pole a lies in [0, 1) for every
///   τ ≥ 0 — backward Euler never rings or diverges — so the only check against T is that a
///   stays below 1 in the scalar type (τ/T so large that a rounds to 1 would freeze ė).
///   ë (n = 3 only) is the same filter applied to ė.
/// - integral: trapezoid  I(k) = I(k−1) + T/2 (e(k) + e(k−1))   (default), or
///             rectangle  I(k) = I(k−1) + T e(k)                  (backward rectangle).
/// - first sample after reset: ė = ë = 0 (no derivative kick) and I = 0 (trapezoid) or
///   T e(0) (rectangle).
///
/// | symbol | size   | meaning                                         |
/// |--------|--------|-------------------------------------------------|
/// | e      | scalar | tracking error r − y (input of `update`)        |
/// | S      | scalar | surface value (output of `update`)              |
/// | λ      | scalar | bandwidth of the error dynamics on S = 0, 1/s   |
/// | τ      | scalar | derivative filter time constant, s              |
/// | n      | —      | `Order`, a template parameter (1, 2 or 3)        |
/// | state  | 5      | e(k−1), ė, ë, I, S (`State`)                    |
///
/// The order n is the relative degree the surface is built for — a design-time fact — so it
/// is a template parameter: ë is computed only by `SlidingSurface<S, 3>`. The integration rule
/// and `integral` are values: they only set the weights, computed once.
///
/// Per-sample fault handling: a non-finite e leaves the state untouched, returns the last S
/// and raises `Fault::non_finite_input` for that sample. `update(e, false)` holds the integral
/// (conditional integration, used by controllers while their output is clipped).
///
/// `bound_integral(e_max)` clamps ∫e to what errors up to e_max can need (a controller sets
/// it from its measurement range), so that a glitch cannot hold S away from 0 for good.
///
/// `update` is O(1), `noexcept`, allocation-free; `make` validates λ > 0, τ ≥ 0 with a < 1,
/// T > 0, all finite, and every weight (and dS/de) at most `safe_magnitude` (λ = 1e200 would
/// make λ² overflow); n ∈ {1, 2, 3} is checked at compile time. `update_finite` is `update`
/// for a caller that has already checked e (a composed law): no test, no fault flag.

#include <array>
#include <limits>

#include "magctl/control/limiter.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// How the surface integrates the error.
enum class Integration { trapezoid, rectangle };

template <Scalar S>
struct SlidingSurfaceParams {
  S lambda = S(10);                   ///< λ > 0, 1/s (thesis experiments: 10 and 8)
  bool integral = true;               ///< true: S = (d/dt + λ)^n ∫e (thesis eq. 4.9 for n = 2)
  S derivative_time_constant = S(0);  ///< τ ≥ 0, s; 0 is the thesis's plain difference
  Integration integration = Integration::trapezoid;
  S sample_time = S(0.00025);         ///< T > 0, s (the thesis's 4 kHz)
};

/// The surface's state, visible for logging; `reset` restores it.
template <Scalar S>
struct SlidingSurfaceState {
  bool started = false;  ///< a finite e has been folded in since the last reset
  S e_prev = S(0);       ///< e(k−1), the last finite error
  S d1 = S(0);           ///< ė
  S d2 = S(0);           ///< ë (n = 3 only)
  S integral = S(0);     ///< ∫e dt
  S s = S(0);            ///< S(k)
};

template <Scalar S, int Order = 2>
class SlidingSurface {
  static_assert(Order >= 1 && Order <= 3, "SlidingSurface: Order (the relative degree n) must be 1, 2 or 3");

 public:
  using scalar_type = S;
  using Params = SlidingSurfaceParams<S>;
  using State = SlidingSurfaceState<S>;
  static constexpr int order = Order;

  /// Validates the parameters; the error names the parameter and the rule.
  [[nodiscard]] static Result<SlidingSurface> make(const Params& p) noexcept {
    if (!is_finite(p.lambda) || !(p.lambda > S(0)))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: lambda = ", p.lambda,
                        " must be finite and > 0");
    if (!is_finite(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: sample_time = ", p.sample_time,
                        " must be finite and > 0");
    const S tau = p.derivative_time_constant;
    if (!is_finite(tau) || tau < S(0))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: derivative_time_constant = ", tau,
                        " must be finite and >= 0");
    const S pole = tau / (tau + p.sample_time);
    if (!(pole < S(1)))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: derivative_time_constant = ", tau,
                        " is too large against sample_time = ", p.sample_time,
                        ": the filter pole tau/(tau + T) rounds to 1");
    if (p.integration != Integration::trapezoid && p.integration != Integration::rectangle)
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: integration is not a known rule");
    // The weights are powers of λ (and 1/(τ + T)): beyond safe_magnitude a weight times an
    // error overflows, and S is inf or NaN on every sample.
    const Coeffs k = coeffs(p);
    const S gain = k.c_e + k.c_d1 * k.gain + k.c_d2 * k.gain * k.gain + k.c_int * k.w_now;
    constexpr S cap = safe_magnitude<S>();
    if (!(k.c_int <= cap && k.c_e <= cap && k.c_d1 <= cap && k.c_d2 <= cap && gain <= cap))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: lambda = ", p.lambda, " and sample_time = ",
                        p.sample_time, " give a surface weight or dS/de = ", gain, " beyond ", cap,
                        ": S would overflow with any error");
    return SlidingSurface(p);
  }

  /// Folds in e(k) and returns S(k). `integrate = false` holds the integral this sample.
  /// A non-finite e leaves the state untouched and raises `Fault::non_finite_input`.
  [[gnu::always_inline]] S update(S e, bool integrate = true) noexcept {
    if (!is_finite(e)) {
      faults_ = Fault::non_finite_input;
      return st_.s;
    }
    faults_ = Fault::none;
    return update_finite(e, integrate);
  }

  /// `update` for a finite e (the caller's check): no test, no fault flag.
  [[gnu::always_inline]] S update_finite(S e, bool integrate) noexcept {
    if (!st_.started) [[unlikely]] {
      st_.started = true;
      st_.d1 = S(0);
      st_.d2 = S(0);
      st_.integral = integrate ? clamp(k_.w_first * e, k_.i_lo, k_.i_hi) : S(0);
    } else {
      const S d1 = k_.pole * st_.d1 + k_.gain * (e - st_.e_prev);
      if constexpr (Order == 3) st_.d2 = k_.pole * st_.d2 + k_.gain * (d1 - st_.d1);
      st_.d1 = d1;
      if (integrate) st_.integral = clamp(st_.integral + (k_.w_now * e + k_.w_prev * st_.e_prev), k_.i_lo, k_.i_hi);
    }
    st_.e_prev = e;
    S s = k_.c_int * st_.integral + k_.c_e * e + k_.c_d1 * st_.d1;
    if constexpr (Order == 3) s += k_.c_d2 * st_.d2;
    st_.s = s;
    return s;
  }

  /// Bounds the integral by what errors up to `error_bound` can need: |∫e| ≤ (w_0/w_I) e_max,
  /// the integral whose term in S the proportional term offsets at |e| = e_max (2 e_max/λ for
  /// the thesis's surface). An integral beyond it could only have come from a glitch, and held
  /// there it would keep S away from 0 long after. +inf (the default) bounds nothing. Refuses
  /// NaN and values <= 0; the state is clamped at once.
  [[nodiscard]] Status bound_integral(S error_bound) noexcept {
    if (!(error_bound > S(0)))
      return make_error(ErrorCode::invalid_argument, "SlidingSurface: error bound = ", error_bound, " must be > 0");
    S bound = k_.c_int > S(0) ? error_bound * (k_.c_e / k_.c_int) : std::numeric_limits<S>::infinity();
    if (!(bound > S(0))) bound = std::numeric_limits<S>::infinity();  // (w_0/w_I) e_max underflowed
    k_.i_lo = -bound;
    k_.i_hi = bound;
    st_.integral = clamp(st_.integral, k_.i_lo, k_.i_hi);
    return {};
  }
  /// The bound on |∫e| (+inf unless `bound_integral` set one).
  [[nodiscard]] S integral_bound() const noexcept { return k_.i_hi; }

  /// Back to the state before the first sample.
  void reset() noexcept {
    st_ = State{};
    faults_ = Fault::none;
  }

  /// S(k) from the last `update` (0 before the first).
  [[nodiscard]] S value() const noexcept { return st_.s; }
  /// The last finite e.
  [[nodiscard]] S error() const noexcept { return st_.e_prev; }
  /// The filtered first derivative ė.
  [[nodiscard]] S error_rate() const noexcept { return st_.d1; }
  /// The filtered second derivative ë (computed for n = 3 only; 0 otherwise).
  [[nodiscard]] S error_acceleration() const noexcept { return st_.d2; }
  /// ∫e dt.
  [[nodiscard]] S integral() const noexcept { return st_.integral; }
  /// Flags raised by the last `update` (`update_finite` raises none).
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& params() const noexcept { return p_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }

  /// The weights of S = w_I ∫e + w_0 e + w_1 ė + w_2 ë (binomial in λ; 0 where absent).
  [[nodiscard]] std::array<S, 4> weights() const noexcept { return {k_.c_int, k_.c_e, k_.c_d1, k_.c_d2}; }

  /// ∂S(k)/∂e(k): how much S moves per unit of the newest error sample, once started
  /// (w_0 + w_1 b + w_2 b² + w_I c, with b = 1/(τ + T) and c = T/2 or T). A control that
  /// reaches e(k) directly (feedthrough D ≠ 0) moves S by this gain times D per volt.
  [[nodiscard]] S error_gain() const noexcept {
    return k_.c_e + k_.c_d1 * k_.gain + k_.c_d2 * k_.gain * k_.gain + k_.c_int * k_.w_now;
  }

 private:
  /// Derived once from the parameters.
  struct Coeffs {
    S pole, gain;               // derivative filter a, b
    S w_now, w_prev, w_first;   // integration weights; w_first: I after the first sample / e
    S c_int, c_e, c_d1, c_d2;   // the surface's weights
    S i_lo, i_hi;               // bounds on I (bound_integral; ∓inf by default)
  };

  explicit SlidingSurface(const Params& p) noexcept : p_(p), k_(coeffs(p)) {}

  static Coeffs coeffs(const Params& p) noexcept {
    Coeffs k{};
    k.i_lo = -std::numeric_limits<S>::infinity();
    k.i_hi = std::numeric_limits<S>::infinity();
    const S tau = p.derivative_time_constant;
    k.pole = tau / (tau + p.sample_time);
    k.gain = S(1) / (tau + p.sample_time);
    const bool trap = p.integration == Integration::trapezoid;
    k.w_now = trap ? p.sample_time / S(2) : p.sample_time;
    k.w_prev = trap ? p.sample_time / S(2) : S(0);
    k.w_first = trap ? S(0) : p.sample_time;
    // Binomial expansion of (D + λ)^m, m = n (integral) or n − 1; the powers of D start at −1
    // (the integral) when integral is set, at 0 otherwise.
    const int m = p.integral ? Order : Order - 1;
    std::array<S, 4> w{};  // w[i]: weight of D^i, i = 0..m, binomial(m, i) λ^(m−i)
    S binom = S(1);
    for (int i = 0; i <= m; ++i) {
      S lp = S(1);
      for (int j = 0; j < m - i; ++j) lp *= p.lambda;
      w[static_cast<std::size_t>(i)] = binom * lp;
      binom = binom * S(m - i) / S(i + 1);
    }
    if (p.integral) {
      k.c_int = w[0];
      k.c_e = w[1];
      k.c_d1 = w[2];
      k.c_d2 = w[3];
    } else {
      k.c_int = S(0);
      k.c_e = w[0];
      k.c_d1 = w[1];
      k.c_d2 = w[2];
    }
    return k;
  }

  Params p_;
  Coeffs k_;
  State st_{};
  Fault faults_ = Fault::none;
};

}  // namespace magctl
