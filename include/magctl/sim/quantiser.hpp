#pragma once
/// \file sim/quantiser.hpp
/// A b-bit bipolar converter (A/D or D/A) seen from the signal side: units → volts → counts →
/// units.
///
///     q      = 2^(b−1) / V_fs                      counts per volt (16 bit, ±10 V: 3276.8)
///     n(x)   = clamp(round(q x / g), −2^(b−1), 2^(b−1) − 1)        two's-complement code
///     Q(x)   = n(x) g / q                                          back in units
///     lsb    = g / q = g V_fs / 2^(b−1)                            (16 bit, ±10 V, 217.8 µm/V:
///                                                                   305.2 µV = 66.47 nm)
///
/// round() is to nearest, halves away from zero (`std::round`). The code range is asymmetric
/// as in every two's-complement converter: +V_fs itself is not representable and reads as
/// V_fs − 1 LSB (the DT2823's offset-binary A/D, volts = counts/3276.8 − 10, has the same
/// levels: offset binary is two's complement with the sign bit inverted). `clips(x)` is true when round(q x / g) lies outside the code range. A NaN
/// input stays NaN (a missing reading is not turned into a number).
/// Source: the thesis's DT2823 board, 16 bit over ±10 V (65536/20 = 3276.8 counts per volt),
/// sensor gain 217.8 µm/V (G. Mou, M.S. thesis, NCSU 2002, ch. II and appendix).
///
/// | quantity | meaning                          | unit            |
/// |----------|----------------------------------|-----------------|
/// | b        | `bits`, 2 … 24                   | —               |
/// | V_fs     | `full_scale_v`: range ±V_fs, > 0 | V               |
/// | g        | `units_per_volt`, > 0            | signal unit / V |
///
/// `operator()`, `clips`, `lsb` are const, noexcept, O(1), allocation-free. The 24-bit bound
/// keeps every code exact in float.

#include <cmath>
#include <cstdint>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl::sim {

template <Scalar S>
class Quantiser {
 public:
  using scalar_type = S;

  struct Params {
    int bits = 16;            ///< b, 2 … 24
    S full_scale_v = 10;      ///< V_fs > 0 [V]: the range is ±V_fs
    S units_per_volt = 1;     ///< g > 0 [unit/V]: 1 for a D/A in volts, 217.8 for the µm sensor
  };

  [[nodiscard]] static Result<Quantiser> make(const Params& p) noexcept {
    if (p.bits < 2 || p.bits > 24)
      return make_error(ErrorCode::invalid_argument, "Quantiser: bits = ", p.bits, " must be in 2 ... 24");
    if (!is_finite(p.full_scale_v))
      return make_error(ErrorCode::non_finite, "Quantiser: full_scale_v = ", p.full_scale_v, " must be finite");
    if (!(p.full_scale_v > S(0)))
      return make_error(ErrorCode::invalid_argument, "Quantiser: full_scale_v = ", p.full_scale_v, " must be > 0");
    if (!is_finite(p.units_per_volt))
      return make_error(ErrorCode::non_finite, "Quantiser: units_per_volt = ", p.units_per_volt, " must be finite");
    if (!(p.units_per_volt > S(0)))
      return make_error(ErrorCode::invalid_argument, "Quantiser: units_per_volt = ", p.units_per_volt,
                        " must be > 0");
    return Quantiser(p);
  }

  /// Q(x): x in units, rounded to the nearest code and clamped to the code range.
  [[nodiscard]] S operator()(S x) const noexcept {
    return clamp(std::round(x * counts_per_unit_), code_min_, code_max_) * lsb_;
  }

  /// The code n(x) (as a number; NaN for a NaN input).
  [[nodiscard]] S code(S x) const noexcept { return clamp(std::round(x * counts_per_unit_), code_min_, code_max_); }

  /// True if x lies outside the representable range (its rounded code is clamped).
  [[nodiscard]] bool clips(S x) const noexcept {
    const S n = std::round(x * counts_per_unit_);
    return n < code_min_ || n > code_max_;
  }

  /// One code step in units: g V_fs / 2^(b−1).
  [[nodiscard]] S lsb() const noexcept { return lsb_; }
  /// The smallest and largest output, −2^(b−1) lsb and (2^(b−1) − 1) lsb.
  [[nodiscard]] S min_output() const noexcept { return code_min_ * lsb_; }
  [[nodiscard]] S max_output() const noexcept { return code_max_ * lsb_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  explicit Quantiser(const Params& p) noexcept : params_(p) {
    const S half_codes = std::ldexp(S(1), p.bits - 1);
    code_min_ = -half_codes;
    code_max_ = half_codes - S(1);
    counts_per_unit_ = half_codes / (p.full_scale_v * p.units_per_volt);
    lsb_ = p.full_scale_v * p.units_per_volt / half_codes;
  }

  Params params_;
  S counts_per_unit_ = 1;
  S lsb_ = 1;
  S code_min_ = 0;
  S code_max_ = 0;
};

/// The thesis's A/D path: 16 bit over ±10 V, read in µm through the sensor's 217.8 µm/V (the
/// numbers of model/presets/mou2002.hpp: `daq_full_scale_v`, `sensor_gain_um_per_v`).
template <Scalar S>
[[nodiscard]] Quantiser<S> mou2002_adc() noexcept {
  return Quantiser<S>::make({16, S(10), S(217.8)}).value();
}

/// The thesis's D/A path: 16 bit over ±10 V, in volts.
template <Scalar S>
[[nodiscard]] Quantiser<S> mou2002_dac() noexcept {
  return Quantiser<S>::make({16, S(10), S(1)}).value();
}

}  // namespace magctl::sim
