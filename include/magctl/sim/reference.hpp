#pragma once
/// \file sim/reference.hpp
/// Reference and excitation signals r(k), k = 0, 1, …, t = kT: the `Reference` concept and
/// its generators.
///
/// | generator   | r(k)                                                                   |
/// |-------------|------------------------------------------------------------------------|
/// | `Sine`      | c + A sin(2π f t + φ)                                                  |
/// | `TwoSine`   | c + a1 sin(2π f1 t) + a2 sin(2π f2 t + φ2)   (thesis eq. 3.7)          |
/// | `Square`    | c + A sq(f t + φ/2π),  sq(p) = +1 for frac(p) < 1/2, else −1           |
/// | `Triangle`  | c + A tri(f t + φ/2π), tri(p) = (2/π) asin(sin 2πp)                    |
/// | `Chirp`     | A sin(2π Φ(t)),  Φ(t) = ∫₀ᵗ f(τ) dτ,  f(t) = f0 + (f1 − f0) min(t, D)/D |
/// | `Prbs`      | ±A from a maximal-length n-bit LFSR, each bit held `hold_samples`      |
/// | `Multisine` | c + Σᵢ aᵢ sin(2π fᵢ t + φᵢ)                                            |
///
/// Phase continuity: every periodic generator keeps its phase as an accumulator in cycles,
/// in double whatever S (a float accumulator would drift by ~k·2⁻²⁴ cycles), wrapped to
/// [0, 1). `Sine::set_frequency` changes the increment, not the phase, so r has no jump; the
/// chirp's phase is the exact integral of its piecewise-linear instantaneous frequency over
/// each sample period. `value_at(k)` is the closed form of the same signal (for `Sine`, from
/// the last frequency change on), which tests compare with the recursion of `step()`.
///
/// Thesis eq. 3.7 (G. Mou, M.S. thesis, NCSU 2002): u(t) = 2 sin(2π·40 t) + 1 sin(2π·60 t + π/3)
/// V, the identification input (`TwoSine`, constants `ident_*` of model/presets/mou2002.hpp).
///
/// Rules (checked by `make`, the error names the field): every number finite; amplitudes ≥ 0;
/// 0 ≤ f ≤ 1/(2T) (no frequency above Nyquist); sample_time > 0; PRBS order 2 … 31,
/// hold_samples ≥ 1, seed with a set bit among its low `order` bits.
/// `step()` and `value_at()` are noexcept, O(1) (O(MaxTones) for `Multisine`), allocation-free.

#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <numbers>
#include <span>
#include <string_view>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl::sim {

/// A signal generator: `step()` returns r(k) and advances to k + 1; `reset()` returns to k = 0.
template <class R>
concept Reference = requires(R r) {
  requires Scalar<typename R::scalar_type>;
  { r.step() } noexcept -> std::convertible_to<typename R::scalar_type>;
  r.reset();
};

namespace detail {

inline constexpr double two_pi = 2.0 * std::numbers::pi;

template <Scalar S>
[[nodiscard]] Status require_finite(std::string_view who, std::string_view name, S v) noexcept {
  if (!is_finite(v)) return make_error(ErrorCode::non_finite, who, ": ", name, " = ", v, " must be finite");
  return {};
}

template <Scalar S>
[[nodiscard]] Status require_nonnegative(std::string_view who, std::string_view name, S v) noexcept {
  MAGCTL_TRY(require_finite(who, name, v));
  if (v < S(0)) return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v, " must be >= 0");
  return {};
}

template <Scalar S>
[[nodiscard]] Status require_sample_time(std::string_view who, S t) noexcept {
  MAGCTL_TRY(require_finite(who, "sample_time", t));
  if (!(t > S(0))) return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", t, " must be > 0");
  return {};
}

/// 0 ≤ f ≤ 1/(2T); T already validated.
template <Scalar S>
[[nodiscard]] Status require_frequency(std::string_view who, std::string_view name, S f, S t) noexcept {
  MAGCTL_TRY(require_nonnegative(who, name, f));
  const S nyquist = S(1) / (S(2) * t);
  if (f > nyquist)
    return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", f, " Hz must be <= the Nyquist frequency ",
                      nyquist, " Hz (1/(2 sample_time))");
  return {};
}

/// x − ⌊x⌋ ∈ [0, 1).
[[nodiscard]] inline double frac(double x) noexcept {
  const double f = x - std::floor(x);
  return f < 1.0 ? f : 0.0;
}

/// A phase accumulator in cycles, wrapped to [0, 1).
struct PhaseAccumulator {
  double cycles = 0;
  double increment = 0;  ///< cycles per sample, f T

  /// The current phase, then advance.
  double advance() noexcept {
    const double now = cycles;
    cycles += increment;
    if (cycles >= 1.0) cycles -= std::floor(cycles);
    return now;
  }
};

}  // namespace detail

/// r(k) = c + A sin(2π f kT + φ), phase-continuous under `set_frequency`.
template <Scalar S>
class Sine {
 public:
  using scalar_type = S;

  struct Params {
    S amplitude = 0;     ///< A ≥ 0
    S frequency_hz = 0;  ///< f, 0 … 1/(2T) [Hz]
    S sample_time = 0;   ///< T > 0 [s]
    S phase_rad = 0;     ///< φ [rad]
    S offset = 0;        ///< c
  };

  [[nodiscard]] static Result<Sine> make(const Params& p) noexcept {
    constexpr std::string_view who = "Sine";
    MAGCTL_TRY(detail::require_nonnegative(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "frequency_hz", p.frequency_hz, p.sample_time));
    MAGCTL_TRY(detail::require_finite(who, "phase_rad", p.phase_rad));
    MAGCTL_TRY(detail::require_finite(who, "offset", p.offset));
    return Sine(p);
  }

  /// r(k), then k + 1.
  S step() noexcept {
    ++k_;
    return value(phase_.advance());
  }

  /// The closed form at sample k for the current frequency: the phase at the last frequency
  /// change (or k = 0) plus f T (k − k_change) cycles.
  [[nodiscard]] S value_at(std::int64_t k) const noexcept {
    return value(detail::frac(anchor_cycles_ + phase_.increment * static_cast<double>(k - anchor_k_)));
  }

  /// Changes f from the next sample on, keeping the phase (no jump in r). All or nothing:
  /// a frequency outside 0 … 1/(2T) or non-finite is refused and nothing changes.
  [[nodiscard]] Status set_frequency(S frequency_hz) noexcept {
    MAGCTL_TRY(detail::require_frequency("Sine", "frequency_hz", frequency_hz, params_.sample_time));
    anchor_k_ = k_;
    anchor_cycles_ = phase_.cycles;
    frequency_ = frequency_hz;
    phase_.increment = static_cast<double>(frequency_hz) * static_cast<double>(params_.sample_time);
    return {};
  }

  /// Back to k = 0 and the frequency given to `make`.
  void reset() noexcept {
    k_ = 0;
    anchor_k_ = 0;
    anchor_cycles_ = 0;
    frequency_ = params_.frequency_hz;
    phase_ = {0.0, static_cast<double>(params_.frequency_hz) * static_cast<double>(params_.sample_time)};
  }

  /// The index the next `step` returns.
  [[nodiscard]] std::int64_t index() const noexcept { return k_; }
  [[nodiscard]] S frequency_hz() const noexcept { return frequency_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit Sine(const Params& p) noexcept : params_(p) { reset(); }

  [[nodiscard]] S value(double cycles) const noexcept {
    return params_.offset +
           params_.amplitude * static_cast<S>(std::sin(detail::two_pi * cycles + static_cast<double>(params_.phase_rad)));
  }

  Params params_;
  detail::PhaseAccumulator phase_;
  std::int64_t k_ = 0;
  std::int64_t anchor_k_ = 0;
  double anchor_cycles_ = 0;
  S frequency_ = 0;
};

}  // namespace magctl::sim
