#pragma once
/// \file core/status.hpp
/// Per-sample fault flags. Faults in `step()` are status, not errors: the output stays finite
/// and inside its limits, and the component recovers when its inputs are sane again.

#include <cstdint>
#include <string_view>

namespace magctl {

/// Bit flags a component raises during `step()`. Several may be set at once.
enum class Fault : std::uint8_t {
  none = 0,
  non_finite_input = 1u << 0,  ///< a NaN/inf reference or measurement was held out of the state
  saturated = 1u << 1,         ///< the output hit its amplitude limit
  rate_limited = 1u << 2,      ///< the output hit its rate limit
  sensor_timeout = 1u << 3,    ///< the measurement did not arrive (hardware adapters)
  ill_conditioned = 1u << 4,   ///< a numerical outcome is unreliable (estimators)
  out_of_range = 1u << 5,      ///< a finite measurement outside the sensor's range was held out of the state
  guard_tripped = 1u << 6,     ///< a run-time guard froze a learning memory (stays set until reset)
};

[[nodiscard]] constexpr Fault operator|(Fault a, Fault b) noexcept {
  return static_cast<Fault>(static_cast<std::uint8_t>(a) | static_cast<std::uint8_t>(b));
}
[[nodiscard]] constexpr Fault operator&(Fault a, Fault b) noexcept {
  return static_cast<Fault>(static_cast<std::uint8_t>(a) & static_cast<std::uint8_t>(b));
}
constexpr Fault& operator|=(Fault& a, Fault b) noexcept { return a = a | b; }

/// True if any flag of `mask` is set in `flags`.
[[nodiscard]] constexpr bool has(Fault flags, Fault mask) noexcept {
  return (flags & mask) != Fault::none;
}

[[nodiscard]] constexpr std::string_view to_string(Fault single) noexcept {
  switch (single) {
    case Fault::none: return "none";
    case Fault::non_finite_input: return "non-finite input";
    case Fault::saturated: return "saturated";
    case Fault::rate_limited: return "rate limited";
    case Fault::sensor_timeout: return "sensor timeout";
    case Fault::ill_conditioned: return "ill conditioned";
    case Fault::out_of_range: return "measurement out of range";
    case Fault::guard_tripped: return "memory guard tripped";
  }
  return "several faults";
}

}  // namespace magctl
