#pragma once
/// \file control/limiter.hpp
/// Amplitude and rate limits on a controller output, the last block before the actuator.
///
///     u(k) = clamp( clamp(v(k), lo, hi),  u(k−1) − Δmax,  u(k−1) + Δmax )
///
/// The amplitude clamp comes first and the rate clamp second; because u(k−1) already lies in
/// [lo, hi], the result lies in both intervals. A non-finite request v(k) is not passed on:
/// the limiter holds u(k−1) and raises `Fault::non_finite_input` (so a law may hand it NaN to
/// mean "hold"). Source: Åström & Hägglund, *Advanced PID Control* (2006), ch. 3 (actuator
/// saturation and rate limits).
///
/// | quantity          | meaning                                        | unit              |
/// |-------------------|------------------------------------------------|-------------------|
/// | v(k)              | requested output                               | actuator unit (V) |
/// | u(k)              | applied output, always finite and in [lo, hi]  | actuator unit     |
/// | lo, hi            | amplitude limits; ±inf means "no limit"        | actuator unit     |
/// | Δmax              | largest |u(k) − u(k−1)|, +inf means no limit    | actuator unit/sample |
///
/// Faults of the last `apply`: `saturated` when v(k) lay outside [lo, hi], `rate_limited`
/// when the rate clamp changed the output, `non_finite_input` when v(k) was held out.
/// `apply` is O(1), noexcept and allocation-free. State: the last output only.
///
/// Whether there is a rate limit at all is a type: `OutputLimiter<S>` (`RateLimited` = true)
/// clamps the change per sample against Δmax (+inf allowed), `AmplitudeLimiter<S>`
/// (= `OutputLimiter<S, false>`) has no rate clamp in its code. `limit(v, flags)` is `apply`
/// for composites: it ORs its flags into the caller's and stores only the output, so that a
/// controller gathers the flags of a sample in one place.

#include <cmath>
#include <limits>
#include <string_view>
#include <type_traits>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// The largest magnitude a parameter or a sample may have where it is multiplied by another:
/// 2^(max_exponent/2), the square root of the largest finite S rounded down to a power of two
/// (2^512 ≈ 1.3e154 in double, 2^64 ≈ 1.8e19 in float), so that the product of two such
/// magnitudes stays finite. Factories refuse gains beyond it; the measurement gate below holds
/// out samples beyond it even when no range is given.
template <Scalar S>
[[nodiscard]] constexpr S safe_magnitude() noexcept {
  S x = S(1);
  for (int i = 0; i < std::numeric_limits<S>::max_exponent / 2; ++i) x *= S(2);
  return x;
}

/// The measurement range of a controller: a sample of r or y outside [lo, hi] (a sensor's or a
/// converter's full scale) is held out of the state like a non-finite one and flagged
/// `Fault::out_of_range` (`Fault::non_finite_input` when it is NaN or inf). ±inf (the default)
/// holds out only non-finite samples and those beyond `safe_magnitude` (which no sensor
/// produces and which would overflow the state). Per sample one subtract, one absolute value and
/// one compare: |x − c| ≤ w with c = (lo + hi)/2, w = (hi − lo)/2 (exact at the bounds when
/// lo = −hi; otherwise to the rounding of c and w).
template <Scalar S>
class MeasurementGate {
 public:
  /// Refuses NaN bounds and lo > hi; bounds beyond ±safe_magnitude are taken as ±safe_magnitude.
  [[nodiscard]] static Result<MeasurementGate> make(Limits<S> range, std::string_view who) noexcept {
    if (range.lo != range.lo || range.hi != range.hi || !(range.lo <= range.hi))
      return make_error(ErrorCode::invalid_argument, who, ": measurement_range [", range.lo, ", ", range.hi,
                        "] must have lo <= hi");
    constexpr S cap = safe_magnitude<S>();
    if (range.hi < -cap || range.lo > cap)
      return make_error(ErrorCode::invalid_argument, who, ": measurement_range [", range.lo, ", ", range.hi,
                        "] admits no sample of magnitude <= ", cap);
    return MeasurementGate(Limits<S>{range.lo < -cap ? -cap : range.lo, range.hi > cap ? cap : range.hi});
  }
  MeasurementGate() noexcept : MeasurementGate(Limits<S>{-safe_magnitude<S>(), safe_magnitude<S>()}) {}

  /// True if `x` is a usable sample (false for NaN, inf and anything outside the range).
  [[nodiscard, gnu::always_inline]] bool accepts(S x) const noexcept { return std::abs(x - center_) <= half_width_; }
  /// The flag for a sample `accepts` refused.
  [[nodiscard]] static Fault flag(S x) noexcept { return is_finite(x) ? Fault::out_of_range : Fault::non_finite_input; }
  /// The bounds in use (the given range capped at ±safe_magnitude).
  [[nodiscard]] const Limits<S>& range() const noexcept { return range_; }
  /// hi − lo: the largest error |r − y| two accepted samples can make.
  [[nodiscard]] S span() const noexcept { return range_.hi - range_.lo; }

 private:
  explicit MeasurementGate(Limits<S> range) noexcept
      : center_(range.lo / S(2) + range.hi / S(2)), half_width_(range.hi / S(2) - range.lo / S(2)), range_(range) {}
  S center_, half_width_;
  Limits<S> range_;
};

/// The rules of `OutputLimiter::make`, for components that take limits among their own
/// parameters and name them in their own words (`who`: the component, then the parameters).
template <Scalar S>
[[nodiscard]] Status check_output_limits(std::string_view who, std::string_view limits_name,
                                         std::string_view rate_name, const Limits<S>& lim, S rate) noexcept {
  constexpr S inf = std::numeric_limits<S>::infinity();
  if (lim.lo != lim.lo) return make_error(ErrorCode::non_finite, who, ": ", limits_name, ".lo = nan must be a number");
  if (lim.hi != lim.hi) return make_error(ErrorCode::non_finite, who, ": ", limits_name, ".hi = nan must be a number");
  if (lim.hi < lim.lo)
    return make_error(ErrorCode::invalid_argument, who, ": ", limits_name, ".lo = ", lim.lo, " must be <= ",
                      limits_name, ".hi = ", lim.hi);
  if (lim.lo == inf)
    return make_error(ErrorCode::non_finite, who, ": ", limits_name, ".lo = inf leaves no finite output");
  if (lim.hi == -inf)
    return make_error(ErrorCode::non_finite, who, ": ", limits_name, ".hi = -inf leaves no finite output");
  if (!(rate > S(0)))  // also catches NaN
    return make_error(ErrorCode::invalid_argument, who, ": ", rate_name, " = ", rate,
                      " must be > 0 (inf for no rate limit)");
  return {};
}

template <Scalar S, bool RateLimited = true>
class OutputLimiter {
 public:
  using scalar_type = S;
  static constexpr bool rate_limited = RateLimited;

  /// Limits [amplitude.lo, amplitude.hi] and at most `max_rate_per_sample` change per sample.
  /// Refuses NaN limits, lo > hi, lo = +inf or hi = −inf (no finite output would fit), and a
  /// rate that is NaN or not > 0. The output starts at clamp(0, lo, hi).
  [[nodiscard]] static Result<OutputLimiter> make(
      Limits<S> amplitude = {}, S max_rate_per_sample = std::numeric_limits<S>::infinity()) noexcept {
    if (auto ok = check_output_limits("OutputLimiter", "amplitude", "max_rate_per_sample", amplitude,
                                      max_rate_per_sample);
        !ok)
      return ok.error();
    if constexpr (!RateLimited) {
      if (max_rate_per_sample != std::numeric_limits<S>::infinity())
        return make_error(ErrorCode::invalid_argument, "OutputLimiter: max_rate_per_sample = ", max_rate_per_sample,
                          " on an amplitude-only limiter (AmplitudeLimiter); use OutputLimiter<S> for a rate limit");
    }
    return OutputLimiter(amplitude, max_rate_per_sample);
  }

  /// Unlimited: passes every finite value through.
  OutputLimiter() noexcept : OutputLimiter(Limits<S>{}, std::numeric_limits<S>::infinity()) {}

 private:
  struct Empty {
    constexpr Empty() noexcept = default;
    constexpr Empty(S) noexcept {}
  };

 public:

  /// Limits `v` (see the file comment), remembers the result and returns it.
  [[nodiscard, gnu::always_inline]] S apply(S v) noexcept {
    Fault f = Fault::none;
    const S u = limit(v, f);
    faults_ = f;
    return u;
  }

  /// `apply` for composites: ORs this sample's flags into `flags` (the limiter's own
  /// `faults()` is left as it was) and stores the output.
  [[nodiscard, gnu::always_inline]] S limit(S v, Fault& flags) noexcept {
    if (!is_finite(v)) [[unlikely]] {
      flags |= Fault::non_finite_input;
      return u_;
    }
    // Branches rather than min/max: a loop is rarely at a limit, so they predict well and
    // the common path is two compares.
    S u = v;
    if (u < limits_.lo) {
      u = limits_.lo;
      flags |= Fault::saturated;
    } else if (limits_.hi < u) {
      u = limits_.hi;
      flags |= Fault::saturated;
    }
    if constexpr (RateLimited) {  // u_ ∈ [lo, hi]: u stays in both intervals; Δmax = inf clamps nothing
      const S down = u_ - rate_, up = u_ + rate_;
      if (u < down) {
        u = down;
        flags |= Fault::rate_limited;
      } else if (up < u) {
        u = up;
        flags |= Fault::rate_limited;
      }
    }
    u_ = u;
    return u;
  }

  /// Flags raised by the last `apply` (cleared by the next one and by `reset`).
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  /// The last output u(k−1): where the next rate limit is measured from.
  [[nodiscard]] S output() const noexcept { return u_; }
  [[nodiscard]] const Limits<S>& limits() const noexcept { return limits_; }
  /// Δmax (+inf for `AmplitudeLimiter`).
  [[nodiscard]] S max_rate() const noexcept {
    if constexpr (RateLimited) {
      return rate_;
    } else {
      return std::numeric_limits<S>::infinity();
    }
  }

  /// Sets the last output to u0, clamped into the amplitude limits (a non-finite u0 counts as 0).
  void reset(S u0 = S(0)) noexcept {
    u_ = limits_.apply(is_finite(u0) ? u0 : S(0));
    faults_ = Fault::none;
  }

 private:
  OutputLimiter(Limits<S> amplitude, S rate) noexcept : limits_(amplitude), rate_(rate) { reset(); }

  // parameters
  Limits<S> limits_;
  [[no_unique_address]] std::conditional_t<RateLimited, S, Empty> rate_;
  // state
  S u_ = S(0);
  Fault faults_ = Fault::none;
};

/// Amplitude limits only: no rate clamp in the code.
template <Scalar S>
using AmplitudeLimiter = OutputLimiter<S, false>;

}  // namespace magctl
