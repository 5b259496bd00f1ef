#pragma once
/// \file core/timing.hpp
/// The timing rule "magctl-timing/1" (docs/timing.md), in the one place code asks it: which
/// reference preview a controller needs in a given loop.
///
/// A controller with horizon h (`ObserverController::horizon()`: its command reaches its design
/// model's output h samples later) tracks r(k) when it is given r(k + p) with
///
///     p = h + d_u,
///
/// d_u the samples of delay the loop has that the design model does not count. A model
/// identified from records written by the rule counts the whole loop (d_u = 0). A plant
/// equal to the model stepped by `sim::run_closed_loop` adds one sample (the runner reads
/// C x(k) + D u(k) as y(k + 1)) and its `delay` option adds `delay`: d_u = 1 + delay.

namespace magctl {

inline constexpr const char* timing_rule_name = "magctl-timing/1";

/// p = h + d_u (see the file comment); both ≥ 0.
[[nodiscard]] constexpr int required_preview(int horizon, int uncounted_delay) noexcept {
  return horizon + uncounted_delay;
}

}  // namespace magctl
