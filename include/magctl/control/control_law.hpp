#pragma once
/// \file control/control_law.hpp
/// What an observer-based control law sees each sample, and the concept a law models.
///
/// An `ObserverController` (control/observer_controller.hpp) owns an observer, a law and an
/// output limiter; every sample it fills a `LawContext` and calls `law.step(ctx)`:
///
/// | member             | meaning                                                          |
/// |--------------------|------------------------------------------------------------------|
/// | `reference`        | r(k + h): the output target for the sample the command acts on,  |
/// |                    | h = `law.horizon()` samples ahead (0 for a model with D ≠ 0)     |
/// | `error`            | e = r − y of the newest measured sample (reference and           |
/// |                    | measurement aligned in time)                                     |
/// | `measurement`      | that newest measurement y                                        |
/// | `estimate`         | x̂(k|k−1), the observer's estimate of the state the command acts |
/// |                    | on, built from data before the command (no algebraic loop)       |
/// | `previous_command` | u(k−1) as actually applied (after the limiter)                   |
/// | `error_valid`      | false when there is no usable new error this sample (first       |
/// |                    | sample after reset, non-finite input): surfaces hold their state |
/// | `integrate`        | false while the previous output was clipped: hold integrators    |
///
/// A law models `ControlLaw` (valid expressions, l: L, cl: const L, ctx: LawContext):
///
/// | expression                     | meaning                                             |
/// |--------------------------------|-----------------------------------------------------|
/// | `L::scalar_type`               | the scalar (must equal the observer's)              |
/// | `L::state_dim`                 | N (must equal the observer's)                       |
/// | `L::needs_current_estimate`    | true if the law needs x̂(k|k), i.e. an estimate that |
/// |                                | has already folded in y(k); with D ≠ 0 that needs   |
/// |                                | u(k) itself: an algebraic loop the controller       |
/// |                                | refuses at compile time                             |
/// | `l.step(ctx)` noexcept → S     | the requested (unlimited) command u(k)              |
/// | `cl.horizon()` noexcept → int  | h, the reference preview the law needs              |
/// | `l.reset()`                    | back to the initial state                           |
///
/// A law that also has `cl.sample_time()` (the sliding-mode laws) is checked against the
/// observer's model by `ObserverController::make` with `same_sample_time` (below).
/// `N` may be a capacity `up_to<Max>` (core/types.hpp): the estimate then has a run-time size.

#include <algorithm>
#include <concepts>
#include <limits>

#include "magctl/core/types.hpp"

namespace magctl {

/// The relative tolerance within which two sample times count as the same: 1e-9 for double,
/// 8 ε ≈ 9.5e-7 for float. Sample times reach a component by different roads (1/4000 and
/// 0.00025, a value parsed from a file, T = 1/fs in float), and differ by a few ulps when they
/// mean the same clock; a real mismatch (1/4000 against 1/1000, or 1 % off) is many orders of
/// magnitude larger. For double, 1e-9 is 10⁷ ulps above rounding and still so tight that two
/// clocks within it drift apart by one sample only after 10⁹ samples (3 days at 4 kHz); float
/// cannot resolve 1e-9, so there the bound is a few ulps of T.
template <Scalar S>
[[nodiscard]] constexpr S sample_time_tolerance() noexcept {
  if constexpr (sizeof(S) >= sizeof(double)) {
    return S(1e-9);
  } else {
    return S(8) * std::numeric_limits<S>::epsilon();
  }
}

/// True if |a − b| ≤ `sample_time_tolerance<S>()` · max(|a|, |b|).
template <Scalar S>
[[nodiscard]] constexpr bool same_sample_time(S a, S b) noexcept {
  const S scale = std::max(a < S(0) ? -a : a, b < S(0) ? -b : b);
  const S diff = a < b ? b - a : a - b;
  return diff <= sample_time_tolerance<S>() * scale;
}

template <Scalar S, int N>
struct LawContext {
  S reference;
  S error;
  S measurement;
  const Vec<S, N>& estimate;
  S previous_command;
  bool error_valid;
  bool integrate;
};

template <class L>
concept ControlLaw = requires(L l, const L cl, const LawContext<typename L::scalar_type, L::state_dim>& ctx) {
  requires Scalar<typename L::scalar_type>;
  { L::state_dim } -> std::convertible_to<int>;
  { L::needs_current_estimate } -> std::convertible_to<bool>;
  { l.step(ctx) } noexcept -> std::same_as<typename L::scalar_type>;
  { cl.horizon() } noexcept -> std::convertible_to<int>;
  l.reset();
};

}  // namespace magctl
