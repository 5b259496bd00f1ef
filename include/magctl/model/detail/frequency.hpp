#pragma once
/// \file model/detail/frequency.hpp
/// The one rule for the frequency argument of every frequency response (transfer functions,
/// discrete and continuous state space; model/transfer_function.hpp, model/analysis.hpp):
///
/// | model      | accepted f (Hz)                  | otherwise                                  |
/// |------------|----------------------------------|--------------------------------------------|
/// | discrete   | 0 ≤ f ≤ f_N = fs/2 = 1/(2T)      | f < 0 → `invalid_argument`; f > f_N → `invalid_argument` (it would alias: G(e^{jωT}) is 2π/T-periodic) |
/// | continuous | 0 ≤ f < ∞                        | f < 0 → `invalid_argument`                 |
/// | both       | finite f (and fs)                | `non_finite`                               |
///
/// A negative f is refused rather than answered with the conjugate: a sign mistake (or ω in
/// place of f) should not pass as a valid frequency. f_N is accepted within 4 ε relative, the
/// rounding of computing it (1/(2T) and fs/2 with T = 1/fs can differ by an ulp): a frequency
/// one ulp above the caller's own fs/2 is still the Nyquist frequency.

#include <cmath>
#include <limits>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl::detail {

/// Succeeds for a finite `freq_hz` in [0, nyquist_hz] (within 4 ε); `nyquist_hz` = +inf for a
/// continuous model. `who` opens the message.
template <Scalar S>
[[nodiscard]] Status check_frequency(const char* who, S freq_hz, S nyquist_hz) noexcept {
  if (!is_finite(freq_hz))
    return make_error(ErrorCode::non_finite, who, ": frequency f = ", freq_hz, " Hz is not finite");
  if (freq_hz < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": frequency f = ", freq_hz, " Hz must be >= 0");
  if (freq_hz > nyquist_hz * (S(1) + S(4) * std::numeric_limits<S>::epsilon()))
    return make_error(ErrorCode::invalid_argument, who, ": frequency f = ", freq_hz,
                      " Hz is above the Nyquist frequency fs/2 = ", nyquist_hz, " Hz (it would alias)");
  return {};
}

/// As `check_frequency` for a discrete model given by its sample rate fs (Hz): also refuses a
/// non-finite fs (`non_finite`) or fs ≤ 0 (`invalid_argument`).
template <Scalar S>
[[nodiscard]] Status check_discrete_frequency(const char* who, S freq_hz, S sample_rate_hz) noexcept {
  if (!is_finite(sample_rate_hz))
    return make_error(ErrorCode::non_finite, who, ": sample rate fs = ", sample_rate_hz, " Hz is not finite");
  if (!(sample_rate_hz > S(0)))
    return make_error(ErrorCode::invalid_argument, who, ": sample rate fs = ", sample_rate_hz, " Hz must be > 0");
  return check_frequency(who, freq_hz, sample_rate_hz / S(2));
}

}  // namespace magctl::detail
