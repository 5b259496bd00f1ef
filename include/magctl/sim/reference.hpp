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
/// amplitudes and offsets at most `safe_magnitude` (2^512 in double, 2^64 in float);
/// 0 ≤ f ≤ 1/(2T) (no frequency above Nyquist); sample_time > 0; PRBS order 2 … 31,
/// hold_samples ≥ 1, seed with a set bit among its low `order` bits.
/// `step()` and `value_at()` are noexcept, O(1) (O(MaxTones) for `Multisine`), allocation-free.

#include <array>
#include <bit>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <string_view>

#include "magctl/control/limiter.hpp"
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

/// A signal level (amplitude, offset): finite and at most `safe_magnitude` (control/limiter.hpp),
/// beyond which no controller accepts it as a sample (A = 1e308 would give a reference no
/// sensor reads, and A + c overflows).
template <Scalar S>
[[nodiscard]] Status require_level(std::string_view who, std::string_view name, S v) noexcept {
  MAGCTL_TRY(require_finite(who, name, v));
  if (!(std::abs(v) <= safe_magnitude<S>()))
    return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v, " must be at most ", safe_magnitude<S>(),
                      " in magnitude");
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
  // A few ulp of slack, so that exactly fs/2 passes whatever the rounding of 1/(2T).
  if (f > nyquist * (S(1) + S(8) * std::numeric_limits<S>::epsilon()))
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
    MAGCTL_TRY(detail::require_level(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "frequency_hz", p.frequency_hz, p.sample_time));
    MAGCTL_TRY(detail::require_finite(who, "phase_rad", p.phase_rad));
    MAGCTL_TRY(detail::require_level(who, "offset", p.offset));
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

/// Thesis eq. 3.7: r(k) = c + a1 sin(2π f1 kT) + a2 sin(2π f2 kT + φ2).
template <Scalar S>
class TwoSine {
 public:
  using scalar_type = S;

  struct Params {
    S a1 = 0;           ///< ≥ 0
    S f1 = 0;           ///< [Hz], 0 … 1/(2T)
    S a2 = 0;           ///< ≥ 0
    S f2 = 0;           ///< [Hz], 0 … 1/(2T)
    S phase2_rad = 0;   ///< φ2 [rad]
    S sample_time = 0;  ///< T > 0 [s]
    S offset = 0;       ///< c
  };

  [[nodiscard]] static Result<TwoSine> make(const Params& p) noexcept {
    constexpr std::string_view who = "TwoSine";
    MAGCTL_TRY(detail::require_nonnegative(who, "a1", p.a1));
    MAGCTL_TRY(detail::require_level(who, "a1", p.a1));
    MAGCTL_TRY(detail::require_nonnegative(who, "a2", p.a2));
    MAGCTL_TRY(detail::require_level(who, "a2", p.a2));
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "f1", p.f1, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "f2", p.f2, p.sample_time));
    MAGCTL_TRY(detail::require_finite(who, "phase2_rad", p.phase2_rad));
    MAGCTL_TRY(detail::require_level(who, "offset", p.offset));
    return TwoSine(p);
  }

  S step() noexcept {
    const double c1 = p1_.advance(), c2 = p2_.advance();
    return value(c1, c2);
  }

  [[nodiscard]] S value_at(std::int64_t k) const noexcept {
    const double kd = static_cast<double>(k);
    return value(detail::frac(p1_.increment * kd), detail::frac(p2_.increment * kd));
  }

  void reset() noexcept {
    const double t = params_.sample_time;
    p1_ = {0.0, static_cast<double>(params_.f1) * t};
    p2_ = {0.0, static_cast<double>(params_.f2) * t};
  }

  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit TwoSine(const Params& p) noexcept : params_(p) { reset(); }

  [[nodiscard]] S value(double c1, double c2) const noexcept {
    const double v = static_cast<double>(params_.a1) * std::sin(detail::two_pi * c1) +
                     static_cast<double>(params_.a2) *
                         std::sin(detail::two_pi * c2 + static_cast<double>(params_.phase2_rad));
    return params_.offset + static_cast<S>(v);
  }

  Params params_;
  detail::PhaseAccumulator p1_, p2_;
};

/// The thesis's identification input, eq. 3.7: 2 sin(2π·40 t) + 1 sin(2π·60 t + φ2) V with
/// φ2 = π/3 (first data set; π/2 for the second). The numbers are those of
/// model/presets/mou2002.hpp (`ident_*`).
template <Scalar S>
[[nodiscard]] constexpr typename TwoSine<S>::Params thesis_excitation(S sample_time,
                                                                      S phase2_rad = std::numbers::pi_v<S> / S(3)) noexcept {
  return {S(2), S(40), S(1), S(60), phase2_rad, sample_time, S(0)};
}

namespace detail {

/// Params and validation shared by the square and triangle waves.
template <Scalar S>
struct PeriodicParams {
  S amplitude = 0;     ///< A ≥ 0
  S frequency_hz = 0;  ///< f, 0 … 1/(2T) [Hz]
  S sample_time = 0;   ///< T > 0 [s]
  S phase_rad = 0;     ///< φ [rad]: the wave is shifted as sin(2π f t + φ) would be
  S offset = 0;        ///< c
};

template <Scalar S>
[[nodiscard]] Status check_periodic(std::string_view who, const PeriodicParams<S>& p) noexcept {
  MAGCTL_TRY(require_nonnegative(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_level(who, "amplitude", p.amplitude));
  MAGCTL_TRY(require_sample_time(who, p.sample_time));
  MAGCTL_TRY(require_frequency(who, "frequency_hz", p.frequency_hz, p.sample_time));
  MAGCTL_TRY(require_finite(who, "phase_rad", p.phase_rad));
  MAGCTL_TRY(require_level(who, "offset", p.offset));
  return {};
}

/// A periodic wave c + A w(p), p the phase in cycles; Wave::shape(q), q ∈ [0, 1).
template <Scalar S, class Wave>
class PeriodicWave {
 public:
  using scalar_type = S;
  using Params = PeriodicParams<S>;

  S step() noexcept { return value(phase_.advance()); }

  [[nodiscard]] S value_at(std::int64_t k) const noexcept {
    return value(frac(start_cycles() + phase_.increment * static_cast<double>(k)));
  }

  void reset() noexcept {
    phase_ = {start_cycles(), static_cast<double>(params_.frequency_hz) * static_cast<double>(params_.sample_time)};
  }

  [[nodiscard]] const Params& params() const noexcept { return params_; }

 protected:
  explicit PeriodicWave(const Params& p) noexcept : params_(p) { reset(); }

 private:
  [[nodiscard]] double start_cycles() const noexcept {
    return frac(static_cast<double>(params_.phase_rad) / two_pi);
  }
  [[nodiscard]] S value(double cycles) const noexcept {
    return params_.offset + params_.amplitude * static_cast<S>(Wave::shape(cycles));
  }

  Params params_;
  PhaseAccumulator phase_;
};

struct SquareShape {
  /// +1 on the first half period, −1 on the second (the sign of sin 2πq, +1 at q = 0).
  static double shape(double q) noexcept { return q < 0.5 ? 1.0 : -1.0; }
};

struct TriangleShape {
  /// (2/π) asin(sin 2πq): 0 at q = 0 rising to +1 at 1/4, −1 at 3/4.
  static double shape(double q) noexcept {
    if (q < 0.25) return 4.0 * q;
    if (q < 0.75) return 2.0 - 4.0 * q;
    return 4.0 * q - 4.0;
  }
};

}  // namespace detail

/// r(k) = c + A sq(f kT + φ/2π): +A for the first half of each period (as sin ≥ 0), −A after.
template <Scalar S>
class Square : public detail::PeriodicWave<S, detail::SquareShape> {
  using Base = detail::PeriodicWave<S, detail::SquareShape>;

 public:
  using typename Base::Params;
  [[nodiscard]] static Result<Square> make(const Params& p) noexcept {
    MAGCTL_TRY(detail::check_periodic("Square", p));
    return Square(p);
  }

 private:
  explicit Square(const Params& p) noexcept : Base(p) {}
};

/// r(k) = c + A tri(f kT + φ/2π), tri(p) = (2/π) asin(sin 2πp): in phase with the sine.
template <Scalar S>
class Triangle : public detail::PeriodicWave<S, detail::TriangleShape> {
  using Base = detail::PeriodicWave<S, detail::TriangleShape>;

 public:
  using typename Base::Params;
  [[nodiscard]] static Result<Triangle> make(const Params& p) noexcept {
    MAGCTL_TRY(detail::check_periodic("Triangle", p));
    return Triangle(p);
  }

 private:
  explicit Triangle(const Params& p) noexcept : Base(p) {}
};

/// A linear sweep: f(t) = f0 + (f1 − f0) t/D for t ≤ D, then f1; r = c + A sin(2π Φ(t)) with
/// Φ(t) = f0 t + (f1 − f0) t²/(2D) for t ≤ D and Φ(D) + f1 (t − D) after.
template <Scalar S>
class Chirp {
 public:
  using scalar_type = S;

  struct Params {
    S amplitude = 0;    ///< A ≥ 0
    S f0_hz = 0;        ///< start frequency, 0 … 1/(2T)
    S f1_hz = 0;        ///< end frequency, 0 … 1/(2T)
    S duration_s = 0;   ///< D > 0: the sweep's length; f stays f1 after it
    S sample_time = 0;  ///< T > 0 [s]
    S offset = 0;       ///< c
  };

  [[nodiscard]] static Result<Chirp> make(const Params& p) noexcept {
    constexpr std::string_view who = "Chirp";
    MAGCTL_TRY(detail::require_nonnegative(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_level(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "f0_hz", p.f0_hz, p.sample_time));
    MAGCTL_TRY(detail::require_frequency(who, "f1_hz", p.f1_hz, p.sample_time));
    MAGCTL_TRY(detail::require_finite(who, "duration_s", p.duration_s));
    if (!(p.duration_s > S(0)))
      return make_error(ErrorCode::invalid_argument, "Chirp: duration_s = ", p.duration_s, " must be > 0");
    MAGCTL_TRY(detail::require_level(who, "offset", p.offset));
    return Chirp(p);
  }

  /// r(k), then k + 1: the phase advances by the exact integral of f over [kT, (k+1)T].
  S step() noexcept {
    const S v = value(cycles_);
    const double ta = static_cast<double>(k_) * t_, tb = static_cast<double>(k_ + 1) * t_;
    cycles_ = detail::frac(cycles_ + integral(ta, tb));
    ++k_;
    return v;
  }

  /// The closed form Φ(kT).
  [[nodiscard]] S value_at(std::int64_t k) const noexcept {
    const double t = static_cast<double>(k) * t_;
    const double phi = t <= d_ ? f0_ * t + slope_ * t * t / 2.0 : f0_ * d_ + slope_ * d_ * d_ / 2.0 + f1_ * (t - d_);
    return value(detail::frac(phi));
  }

  /// The instantaneous frequency f(kT) [Hz].
  [[nodiscard]] S frequency_at(std::int64_t k) const noexcept {
    const double t = static_cast<double>(k) * t_;
    return static_cast<S>(t <= d_ ? f0_ + slope_ * t : f1_);
  }

  void reset() noexcept {
    k_ = 0;
    cycles_ = 0;
  }

  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit Chirp(const Params& p) noexcept
      : params_(p),
        t_(static_cast<double>(p.sample_time)),
        d_(static_cast<double>(p.duration_s)),
        f0_(static_cast<double>(p.f0_hz)),
        f1_(static_cast<double>(p.f1_hz)),
        slope_((f1_ - f0_) / d_) {}

  /// ∫ f over [a, b] (a < b): the trapezoid is exact on each linear piece.
  [[nodiscard]] double integral(double a, double b) const noexcept {
    if (b <= d_) return (b - a) * (2.0 * f0_ + slope_ * (a + b)) / 2.0;
    if (a >= d_) return (b - a) * f1_;
    return (d_ - a) * (2.0 * f0_ + slope_ * (a + d_)) / 2.0 + (b - d_) * f1_;
  }

  [[nodiscard]] S value(double cycles) const noexcept {
    return params_.offset + params_.amplitude * static_cast<S>(std::sin(detail::two_pi * cycles));
  }

  Params params_;
  double t_, d_, f0_, f1_, slope_;
  std::int64_t k_ = 0;
  double cycles_ = 0;
};

namespace detail {

/// Feedback taps of maximal-length Fibonacci LFSRs, orders 2 … 31, as a bit mask (bit t−1 for
/// tap t). From R. Alfke, "Efficient shift registers, LFSR counters, and long pseudo-random
/// sequence generators", Xilinx XAPP052 (1996), table 3; each is a primitive trinomial or
/// pentanomial x^n + … + 1 over GF(2), so the period is 2^n − 1.
[[nodiscard]] constexpr std::uint32_t lfsr_taps(int order) noexcept {
  constexpr auto bit = [](int t) { return std::uint32_t{1} << (t - 1); };
  switch (order) {
    case 2: return bit(2) | bit(1);
    case 3: return bit(3) | bit(2);
    case 4: return bit(4) | bit(3);
    case 5: return bit(5) | bit(3);
    case 6: return bit(6) | bit(5);
    case 7: return bit(7) | bit(6);
    case 8: return bit(8) | bit(6) | bit(5) | bit(4);
    case 9: return bit(9) | bit(5);
    case 10: return bit(10) | bit(7);
    case 11: return bit(11) | bit(9);
    case 12: return bit(12) | bit(6) | bit(4) | bit(1);
    case 13: return bit(13) | bit(4) | bit(3) | bit(1);
    case 14: return bit(14) | bit(5) | bit(3) | bit(1);
    case 15: return bit(15) | bit(14);
    case 16: return bit(16) | bit(15) | bit(13) | bit(4);
    case 17: return bit(17) | bit(14);
    case 18: return bit(18) | bit(11);
    case 19: return bit(19) | bit(6) | bit(2) | bit(1);
    case 20: return bit(20) | bit(17);
    case 21: return bit(21) | bit(19);
    case 22: return bit(22) | bit(21);
    case 23: return bit(23) | bit(18);
    case 24: return bit(24) | bit(23) | bit(22) | bit(17);
    case 25: return bit(25) | bit(22);
    case 26: return bit(26) | bit(6) | bit(2) | bit(1);
    case 27: return bit(27) | bit(5) | bit(2) | bit(1);
    case 28: return bit(28) | bit(25);
    case 29: return bit(29) | bit(27);
    case 30: return bit(30) | bit(6) | bit(4) | bit(1);
    case 31: return bit(31) | bit(28);
    default: return 0;
  }
}

}  // namespace detail

/// A pseudo-random binary sequence: r = c ± A from an n-bit maximal-length LFSR, each bit held
/// for `hold_samples` samples; period hold_samples · (2^n − 1) samples.
///
///     b(j)   = parity(s(j) & taps),  s(j+1) = ((s(j) << 1) | b(j)) mod 2^n,  s(0) = seed mod 2^n
///     r(k)   = c + A (2 b(⌊k / hold⌋) − 1)
template <Scalar S>
class Prbs {
 public:
  using scalar_type = S;

  struct Params {
    S amplitude = 0;                ///< A ≥ 0
    int order = 10;                 ///< n, LFSR bits, 2 … 31
    std::int64_t hold_samples = 1;  ///< ≥ 1
    std::uint64_t seed = 1;         ///< initial register; its low n bits must not all be 0
    S sample_time = 0;              ///< T > 0 [s] (kept for the record; the sequence is in samples)
    S offset = 0;                   ///< c
  };

  [[nodiscard]] static Result<Prbs> make(const Params& p) noexcept {
    constexpr std::string_view who = "Prbs";
    MAGCTL_TRY(detail::require_nonnegative(who, "amplitude", p.amplitude));
    MAGCTL_TRY(detail::require_level(who, "amplitude", p.amplitude));
    if (p.order < 2 || p.order > 31)
      return make_error(ErrorCode::invalid_argument, "Prbs: order = ", p.order, " must be in 2 ... 31");
    if (p.hold_samples < 1)
      return make_error(ErrorCode::invalid_argument, "Prbs: hold_samples = ", p.hold_samples, " must be >= 1");
    const std::uint64_t mask = (std::uint64_t{1} << p.order) - 1;
    if ((p.seed & mask) == 0)
      return make_error(ErrorCode::invalid_argument, "Prbs: seed = ", p.seed, " has no set bit among its low order = ",
                        p.order, " bits (the all-zero register never leaves zero)");
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_level(who, "offset", p.offset));
    return Prbs(p);
  }

  S step() noexcept {
    if (held_ == 0) {
      bit_ = static_cast<std::uint32_t>(std::popcount(state_ & taps_) & 1);
      state_ = ((state_ << 1) | bit_) & mask_;
    }
    if (++held_ == params_.hold_samples) held_ = 0;
    return params_.offset + (bit_ != 0 ? params_.amplitude : -params_.amplitude);
  }

  void reset() noexcept {
    state_ = static_cast<std::uint32_t>(params_.seed & mask_);
    held_ = 0;
    bit_ = 0;
  }

  /// The sequence's period in samples, hold_samples · (2^n − 1).
  [[nodiscard]] std::int64_t period() const noexcept {
    return params_.hold_samples * static_cast<std::int64_t>(mask_);
  }
  /// The register s(j) the next new bit is computed from.
  [[nodiscard]] std::uint32_t state() const noexcept { return state_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit Prbs(const Params& p) noexcept
      : params_(p), taps_(detail::lfsr_taps(p.order)), mask_(static_cast<std::uint32_t>((std::uint64_t{1} << p.order) - 1)) {
    reset();
  }

  Params params_;
  std::uint32_t taps_, mask_;
  std::uint32_t state_ = 1, bit_ = 0;
  std::int64_t held_ = 0;
};

/// r(k) = c + Σᵢ aᵢ sin(2π fᵢ kT + φᵢ), i < n ≤ MaxTones; the tones are copied in.
template <Scalar S, int MaxTones>
  requires(MaxTones >= 1)
class Multisine {
 public:
  using scalar_type = S;
  static constexpr int max_tones = MaxTones;

  struct Params {
    std::span<const S> amplitudes{};     ///< aᵢ ≥ 0; 1 … MaxTones entries
    std::span<const S> frequencies_hz{}; ///< fᵢ, 0 … 1/(2T); as many as amplitudes
    std::span<const S> phases_rad{};     ///< φᵢ; as many as amplitudes, or empty (all 0)
    S sample_time = 0;                   ///< T > 0 [s]
    S offset = 0;                        ///< c
  };

  [[nodiscard]] static Result<Multisine> make(const Params& p) noexcept {
    constexpr std::string_view who = "Multisine";
    const std::size_t n = p.amplitudes.size();
    if (n < 1 || n > static_cast<std::size_t>(MaxTones))
      return make_error(ErrorCode::size_mismatch, "Multisine: amplitudes has ", n, " entries, must have 1 ... ",
                        MaxTones, " (MaxTones)");
    if (p.frequencies_hz.size() != n)
      return make_error(ErrorCode::size_mismatch, "Multisine: frequencies_hz has ", p.frequencies_hz.size(),
                        " entries, amplitudes has ", n);
    if (!p.phases_rad.empty() && p.phases_rad.size() != n)
      return make_error(ErrorCode::size_mismatch, "Multisine: phases_rad has ", p.phases_rad.size(),
                        " entries, amplitudes has ", n, " (or leave it empty)");
    MAGCTL_TRY(detail::require_sample_time(who, p.sample_time));
    MAGCTL_TRY(detail::require_level(who, "offset", p.offset));
    for (std::size_t i = 0; i < n; ++i) {
      Status st = detail::require_nonnegative(who, "amplitudes[i]", p.amplitudes[i]);
      if (st.ok()) st = detail::require_level(who, "amplitudes[i]", p.amplitudes[i]);
      if (st.ok()) st = detail::require_frequency(who, "frequencies_hz[i]", p.frequencies_hz[i], p.sample_time);
      if (st.ok() && !p.phases_rad.empty()) st = detail::require_finite(who, "phases_rad[i]", p.phases_rad[i]);
      if (!st.ok()) return make_error(st.error().code, st.error().what(), " (i = ", i, ")");
    }
    return Multisine(p);
  }

  S step() noexcept {
    double v = 0;
    for (int i = 0; i < n_; ++i) v += value(i, phase_[idx(i)].advance());
    return offset_ + static_cast<S>(v);
  }

  [[nodiscard]] S value_at(std::int64_t k) const noexcept {
    double v = 0;
    for (int i = 0; i < n_; ++i) v += value(i, detail::frac(phase_[idx(i)].increment * static_cast<double>(k)));
    return offset_ + static_cast<S>(v);
  }

  void reset() noexcept {
    for (int i = 0; i < n_; ++i) phase_[idx(i)].cycles = 0;
  }

  [[nodiscard]] int tones() const noexcept { return n_; }
  [[nodiscard]] S sample_time() const noexcept { return sample_time_; }

 private:
  explicit Multisine(const Params& p) noexcept
      : n_(static_cast<int>(p.amplitudes.size())), sample_time_(p.sample_time), offset_(p.offset) {
    for (int i = 0; i < n_; ++i) {
      const auto j = idx(i);
      amplitude_[j] = static_cast<double>(p.amplitudes[j]);
      phase_rad_[j] = p.phases_rad.empty() ? 0.0 : static_cast<double>(p.phases_rad[j]);
      phase_[j] = {0.0, static_cast<double>(p.frequencies_hz[j]) * static_cast<double>(p.sample_time)};
    }
  }

  static std::size_t idx(int i) noexcept { return static_cast<std::size_t>(i); }
  [[nodiscard]] double value(int i, double cycles) const noexcept {
    return amplitude_[idx(i)] * std::sin(detail::two_pi * cycles + phase_rad_[idx(i)]);
  }

  int n_ = 0;
  S sample_time_ = 0, offset_ = 0;
  std::array<double, static_cast<std::size_t>(MaxTones)> amplitude_{}, phase_rad_{};
  std::array<detail::PhaseAccumulator, static_cast<std::size_t>(MaxTones)> phase_{};
};

}  // namespace magctl::sim
