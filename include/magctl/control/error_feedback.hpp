#pragma once
/// \file control/error_feedback.hpp
/// An error-feedback controller: a law that acts on (r, y), composed by value with the output
/// limits that stand before the actuator.
///
///     u(k) = law.step(r(k), y(k), u_ff(k), limiter)
///          = limiter.apply(v(k)), with the law's state updated from the u(k) really applied
///
/// The law computes its request v(k), hands it to the controller's limiter (amplitude, rate;
/// a NaN request means "hold u(k−1)") and folds the applied u(k) back into its state: that is
/// how a positional PID keeps its integrator from winding up and how the incremental form
/// accumulates the limited output (Åström & Hägglund, *Advanced PID Control*, 2006, ch. 3:
/// anti-windup through the actuator signal). The thesis's PID controller (§4.2; experiments
/// Kp = 0.45, Ki = 0, Kd = 1e−5 at 4 kHz, command limited to ±4 V) is
///
///     auto pid = make_error_feedback(
///         IncrementalPid<double>::make({.kp = 0.45, .ki = 0, .kd = 1e-5, .sample_time = 1.0 / 4000}),
///         Limits<double>{-4, 4});
///     if (!pid) return pid.error();
///     const double u = pid->step(r, y);
///
/// A law models `ErrorFeedbackLaw` (l: L, cl: const L, s: L::scalar_type,
/// lim: OutputLimiter<L::scalar_type>&):
///
/// | expression                          | meaning                                        |
/// |-------------------------------------|------------------------------------------------|
/// | `L::scalar_type`                    | the scalar                                     |
/// | `l.step(s r, s y, s ff, lim)` noexcept → s | one sample, limited by `lim`            |
/// | `cl.propose(s r, s y, s ff)` noexcept → s  | the request v(k) now, changing nothing  |
/// | `cl.faults()` noexcept              | the law's flags of the last sample             |
/// | `l.reset()`                         | back to rest                                   |
///
/// `Pid<S>` and `IncrementalPid<S>` model it. The law's own limits (those in its Params, used
/// by its standalone `step`) must be left unlimited: the composite's limiter is the only one,
/// so that limits live in one place. The composite models `Controller` (core/concepts.hpp);
/// `step` is O(1), noexcept, allocation-free; faults are the law's and the limiter's.

#include <concepts>
#include <limits>
#include <type_traits>
#include <utility>

#include "magctl/control/limiter.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

template <class L>
concept ErrorFeedbackLaw = requires(L l, const L cl, typename L::scalar_type s,
                                    OutputLimiter<typename L::scalar_type>& lim) {
  requires Scalar<typename L::scalar_type>;
  { l.step(s, s, s, lim) } noexcept -> std::same_as<typename L::scalar_type>;
  { cl.propose(s, s, s) } noexcept -> std::same_as<typename L::scalar_type>;
  { cl.faults() } noexcept -> std::convertible_to<Fault>;
  l.reset();
};

template <ErrorFeedbackLaw Law>
class ErrorFeedbackController {
 public:
  using law_type = Law;
  using scalar_type = typename Law::scalar_type;
  using S = scalar_type;

  /// `law` limited to `limits` and `max_rate_per_sample`. Refuses the limiter's invalid
  /// parameters, and a law whose own params carry limits (they would never act here).
  [[nodiscard]] static Result<ErrorFeedbackController> make(
      Law law, Limits<S> limits = {}, S max_rate_per_sample = std::numeric_limits<S>::infinity()) noexcept {
    MAGCTL_TRY(check_output_limits("ErrorFeedbackController", "limits", "max_rate_per_sample", limits,
                                   max_rate_per_sample));
    if constexpr (requires { law.params().limits; law.params().max_rate; }) {
      constexpr S inf = std::numeric_limits<S>::infinity();
      const auto& p = law.params();
      if (!(p.limits.lo == -inf && p.limits.hi == inf && p.max_rate == inf))
        return make_error(ErrorCode::invalid_argument, "ErrorFeedbackController: the law's own limits [",
                          p.limits.lo, ", ", p.limits.hi, "] / max_rate = ", p.max_rate,
                          " must be unlimited; give the limits to the controller");
    }
    law.reset();
    return ErrorFeedbackController(std::move(law),
                                   OutputLimiter<S>::make(limits, max_rate_per_sample).value());
  }

  [[nodiscard, gnu::always_inline]] S step(S r, S y) noexcept { return step(r, y, S(0)); }

  [[nodiscard, gnu::always_inline]] S step(S r, S y, S feedforward) noexcept {
    return law_.step(r, y, feedforward, limiter_);
  }

  /// The law's and the limiter's flags of the last step.
  [[nodiscard]] Fault faults() const noexcept { return law_.faults() | limiter_.faults(); }

  /// Law at rest, output back to clamp(0).
  void reset() noexcept {
    law_.reset();
    limiter_.reset();
  }

  /// The last output.
  [[nodiscard]] S output() const noexcept { return limiter_.output(); }
  [[nodiscard]] const Law& law() const noexcept { return law_; }
  /// For gain changes (`set_params`) and manual mode. Stepping the law directly bypasses the
  /// limits, and limits given to the law's `set_params` are not the controller's (those are
  /// fixed at `make`).
  [[nodiscard]] Law& law() noexcept { return law_; }
  [[nodiscard]] const OutputLimiter<S>& limiter() const noexcept { return limiter_; }

 private:
  ErrorFeedbackController(Law law, OutputLimiter<S> limiter) noexcept
      : law_(std::move(law)), limiter_(limiter) {}

  Law law_;
  OutputLimiter<S> limiter_;
};

/// Composes a freshly made law with limits, passing the law's error on.
template <ErrorFeedbackLaw Law>
[[nodiscard]] Result<ErrorFeedbackController<Law>> make_error_feedback(
    const Result<Law>& law, Limits<typename Law::scalar_type> limits = {},
    typename Law::scalar_type max_rate_per_sample = std::numeric_limits<typename Law::scalar_type>::infinity()) noexcept {
  if (!law.ok()) return law.error();
  return ErrorFeedbackController<Law>::make(law.value(), limits, max_rate_per_sample);
}

/// The positional and incremental PID controllers as error-feedback controllers.
template <Scalar S, AntiWindup AW = AntiWindup::clamping>
using PidController = ErrorFeedbackController<Pid<S, AW>>;
template <Scalar S>
using IncrementalPidController = ErrorFeedbackController<IncrementalPid<S>>;

}  // namespace magctl
