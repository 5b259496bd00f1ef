#pragma once
// DT2823 converter arithmetic, in one place: counts ↔ volts ↔ µm, the two data codings and the
// command clamp. Everything the adapter, the simulated board and the program convert goes
// through these functions (docs/dt2823.md, "Conversions").
//
// A 16-bit converter over ±V_fs (V_fs = 10 V, the board's default jumpers) has
//     LSB = 2 V_fs / 65536 = 20/65536 V = 305.18 µV,     counts per volt = 3276.8
// and a signed count n ∈ [−32768, 32767] stands for v = n · LSB, so the range is
// [−10 V, +10 V − 1 LSB]. The register holds n in one of two codings (jumpers):
//     offset binary (straight binary):  raw = n + 32768     v = raw · 20/65536 − 10
//     two's complement:                 raw = n mod 65536   v = int16(raw) · 20/65536
// and the two differ exactly in bit 15 (raw_tc = raw_ob XOR 0x8000): the thesis's programs
// read the A/D as offset binary (volts = counts/cpv − 10, cpv = 65536/20) and XOR bit 15 to
// get the signed count; they write the D/A's signed count directly (two's complement).
// Sources: the thesis appendix (sine.c, msmc.c); Comedi's dt282x driver, whose options 5–7
// select the coding per converter.
//
// volts → counts rounds to the nearest count (ties away from zero, std::lround) and clamps to
// the converter's range; a NaN becomes 0 V. A command first passes `CommandClamp` (±4 V by
// default: the thesis's amplifier limit), then the converter's own range.
//
// Guarantees: constexpr-free but noexcept, O(1), no heap; float and double.
#include <cmath>
#include <cstdint>

#include <magctl/core/error.hpp>
#include <magctl/core/types.hpp>
#include <magctl/model/presets/mou2002.hpp>

namespace dt2823 {

/// How a register holds the signed count n.
enum class Coding : std::uint8_t {
  offset_binary,     ///< raw = n + 32768 ("straight binary"): the A/D's default
  twos_complement,   ///< raw = n as a 16-bit two's complement word: the bipolar D/A's data
};

[[nodiscard]] constexpr const char* to_string(Coding c) noexcept {
  return c == Coding::offset_binary ? "offset binary" : "two's complement";
}

inline constexpr int converter_bits = 16;
inline constexpr std::int32_t count_min = -32768;
inline constexpr std::int32_t count_max = 32767;

/// A 16-bit bipolar converter over ±full_scale_v in one coding.
template <magctl::Scalar S>
struct ConverterScale {
  S full_scale_v = magctl::presets::mou2002::daq_full_scale_v<S>;  ///< V_fs > 0: range [−V_fs, V_fs − 1 LSB]
  Coding coding = Coding::offset_binary;

  [[nodiscard]] S counts_per_volt() const noexcept { return S(65536) / (S(2) * full_scale_v); }
  [[nodiscard]] S lsb_v() const noexcept { return S(2) * full_scale_v / S(65536); }
  [[nodiscard]] S min_v() const noexcept { return -full_scale_v; }
  [[nodiscard]] S max_v() const noexcept { return full_scale_v - lsb_v(); }
};

/// Refuses a non-finite or non-positive full scale, naming `who`.
template <magctl::Scalar S>
[[nodiscard]] magctl::Status check(const ConverterScale<S>& c, const char* who) noexcept {
  if (!(c.full_scale_v > S(0)) || !std::isfinite(c.full_scale_v))
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": full_scale_v = ", c.full_scale_v,
                              " must be finite and > 0");
  if (c.coding != Coding::offset_binary && c.coding != Coding::twos_complement)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": coding is neither offset binary nor two's complement");
  return {};
}

/// The signed count n a register word stands for.
[[nodiscard]] constexpr std::int32_t signed_count(std::uint16_t raw, Coding coding) noexcept {
  return coding == Coding::offset_binary ? std::int32_t(raw) - 32768
                                         : (raw >= 0x8000u ? std::int32_t(raw) - 65536 : std::int32_t(raw));
}

/// The register word of signed count n (n already in [−32768, 32767]).
[[nodiscard]] constexpr std::uint16_t raw_word(std::int32_t n, Coding coding) noexcept {
  return coding == Coding::offset_binary ? static_cast<std::uint16_t>(n + 32768)
                                         : static_cast<std::uint16_t>(static_cast<std::uint32_t>(n) & 0xFFFFu);
}

/// v = n · LSB.
template <magctl::Scalar S>
[[nodiscard]] S counts_to_volts(std::uint16_t raw, const ConverterScale<S>& c) noexcept {
  return S(signed_count(raw, c.coding)) * c.lsb_v();
}

/// The count nearest to v, clamped to [−32768, 32767]; `clipped` (if given) tells whether the
/// clamp acted. NaN → 0 V (and clipped).
template <magctl::Scalar S>
[[nodiscard]] std::int32_t volts_to_count(S v, const ConverterScale<S>& c, bool* clipped = nullptr) noexcept {
  bool clip = false;
  std::int32_t n = 0;
  if (v != v) {
    clip = true;
  } else {
    const S x = v * c.counts_per_volt();
    if (x <= S(count_min)) {
      n = count_min;
      clip = x < S(count_min) - S(0.5);
    } else if (x >= S(count_max)) {
      n = count_max;
      clip = x >= S(count_max) + S(0.5);
    } else {
      n = static_cast<std::int32_t>(std::lround(x));
    }
  }
  if (clipped) *clipped = clip;
  return n;
}

/// The register word for v (rounded, clamped to the converter's range).
template <magctl::Scalar S>
[[nodiscard]] std::uint16_t volts_to_raw(S v, const ConverterScale<S>& c, bool* clipped = nullptr) noexcept {
  return raw_word(volts_to_count(v, c, clipped), c.coding);
}

/// The command limit in front of the D/A: [lo, hi] volts, ±4 V by default (the amplifier's).
template <magctl::Scalar S>
struct CommandClamp {
  S lo = -magctl::presets::mou2002::command_limit_v<S>;
  S hi = magctl::presets::mou2002::command_limit_v<S>;

  /// v clamped to [lo, hi]; NaN → 0 V. `clamped` tells whether it acted.
  [[nodiscard]] S apply(S v, bool& clamped) const noexcept {
    clamped = true;
    if (v != v) return S(0) < lo ? lo : (S(0) > hi ? hi : S(0));
    if (v < lo) return lo;
    if (v > hi) return hi;
    clamped = false;
    return v;
  }
};

/// Refuses a clamp that is not finite, inverted, or does not contain 0 V (the safe output).
template <magctl::Scalar S>
[[nodiscard]] magctl::Status check(const CommandClamp<S>& c, const char* who) noexcept {
  if (!std::isfinite(c.lo) || !std::isfinite(c.hi) || !(c.lo <= S(0)) || !(S(0) <= c.hi))
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": command clamp [", c.lo, ", ", c.hi,
                              "] V must be finite and contain 0 V");
  return {};
}

/// Sensor scale: µm of displacement per volt at the A/D (217.8 µm/V for the thesis's
/// fibre-optic sensor, presets/mou2002.hpp, erratum 7).
template <magctl::Scalar S>
struct SensorScale {
  S um_per_volt = magctl::presets::mou2002::sensor_gain_um_per_v<S>;
  [[nodiscard]] S to_um(S volts) const noexcept { return volts * um_per_volt; }
  [[nodiscard]] S to_volts(S um) const noexcept { return um / um_per_volt; }
};

template <magctl::Scalar S>
[[nodiscard]] magctl::Status check(const SensorScale<S>& s, const char* who) noexcept {
  if (!std::isfinite(s.um_per_volt) || s.um_per_volt == S(0))
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": um_per_volt = ", s.um_per_volt,
                              " must be finite and non-zero");
  return {};
}

/// "0x7C00": a register word for messages.
struct Hex16 {
  char text[7];
  [[nodiscard]] constexpr std::string_view view() const noexcept { return {text, 6}; }
};
[[nodiscard]] constexpr Hex16 hex16(std::uint16_t v) noexcept {
  constexpr const char* digits = "0123456789ABCDEF";
  return Hex16{{'0', 'x', digits[(v >> 12) & 0xF], digits[(v >> 8) & 0xF], digits[(v >> 4) & 0xF], digits[v & 0xF], '\0'}};
}

}  // namespace dt2823
