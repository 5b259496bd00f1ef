#pragma once
/// \file control/compensated.hpp
/// Hysteresis compensation composed with any controller, itself a controller: the user still
/// writes `u = c.step(r, y)`. Two forms (docs/hysteresis.md, "Compensating a controller"):
///
/// **Inverse compensation** (the inverse in series with the actuator; Tao & Kokotović,
/// *Adaptive Control of Systems with Actuator and Sensor Nonlinearities*, Wiley 1996, ch. 1;
/// Kuhnen 2003 for the PI inverse):
///
///     v(k) = c.step(r(k), y(k))          volts, as designed on a LINEAR model of DC gain g
///     d(k) = g · v(k)                    µm: the static displacement that linear model gives
///     u(k) = limit(inverse.step(d(k)))   volts that make the hysteretic actuator give d(k)
///
/// With an exact inverse H⁻¹ of the actuator's static hysteresis H (volts → µm) followed by a
/// unity-DC-gain linear stage L, the plant seen by c is L(H(H⁻¹(g v))) = g L v: the linear model
/// c was designed for. So `gain` is the design model's DC gain g in µm/V (B(1)/F(1) = 23.86 µm/V
/// for the thesis's eq. 3.9; 7.56 is its first numerator coefficient, not its gain), and c keeps
/// its own units (µm in, V out).
///
/// **Hysteresis feed-forward** (inverse on the reference, feedback on the rest; Ge & Jouaneh,
/// IEEE TCST 4 (1996); Al Janaideh 2023, "inverse compensation with feedback"):
///
///     u(k) = limit(limit(inverse.step(r(k))) + c.step(r(k), y(k)))
///
/// The feed-forward term asks the inverse for the reference itself, r_ff = r (µm): with a
/// unity-DC-gain stage after the hysteresis, H⁻¹(r) is the static input that puts the actuator
/// at r, and c only corrects what the dynamics and the model's error leave. (To feed forward a
/// scaled reference, scale the inverse: its Params are a PI of any weights.)
///
/// In both forms the inverse's output — and the sum — is clamped to `limits` (±4 V by default,
/// the thesis's amplifier range; configurable at make()), raising `Fault::saturated`. A clamp
/// makes the inverse's state run ahead of the actuator's: compensation is exact only while
/// unsaturated. `faults()` is the OR of the controller's, the inverse's and the clamp's flags;
/// `reset()` resets controller and inverse. `step` is O(1 + inverse), noexcept, no heap.
///
/// | member      | meaning                                        | unit   |
/// |-------------|------------------------------------------------|--------|
/// | r, y        | reference, measurement                         | µm     |
/// | v           | the controller's output                        | V      |
/// | gain (g)    | DC gain of the linear model c was designed on  | µm/V   |
/// | d           | displacement asked of the inverse              | µm     |
/// | u           | command to the actuator                        | V      |
///
/// An `Inverse` models `HysteresisInverse`: `scalar_type`, `step(s) noexcept → s`,
/// `faults() noexcept`, `reset()` (sim::PrandtlIshlinskiiInverse does).

#include <cmath>
#include <concepts>
#include <limits>
#include <utility>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// A static hysteresis inverse: desired displacement in, actuator command out.
template <class I>
concept HysteresisInverse = requires(I i, const I ci, typename I::scalar_type d) {
  requires Scalar<typename I::scalar_type>;
  { i.step(d) } noexcept -> std::convertible_to<typename I::scalar_type>;
  { ci.faults() } noexcept -> std::convertible_to<Fault>;
  i.reset();
};

/// The command range both compensators clamp to by default: ±4 V.
template <Scalar S>
inline constexpr Limits<S> default_compensation_limits{S(-4), S(4)};

namespace detail {
template <Scalar S>
[[nodiscard]] Status check_compensation_limits(const char* who, const Limits<S>& lim) noexcept {
  if (std::isnan(lim.lo) || std::isnan(lim.hi) || !(lim.lo < lim.hi))
    return make_error(ErrorCode::invalid_argument, who, ": limits [", lim.lo, ", ", lim.hi, "] must have lo < hi");
  return {};
}
}  // namespace detail

namespace detail {
/// What both compensated controllers hold and show: the feedback controller and the inverse by
/// value, the command limits, the own saturation flag and the last command.
template <Controller C, HysteresisInverse Inverse>
class CompensationParts {
 public:
  using scalar_type = typename C::scalar_type;
  using S = scalar_type;

  void reset() noexcept(noexcept(std::declval<C&>().reset()) && noexcept(std::declval<Inverse&>().reset())) {
    controller_.reset();
    inverse_.reset();
    own_ = Fault::none;
    u_ = S(0);
  }

  [[nodiscard]] Fault faults() const noexcept { return controller_.faults() | inverse_.faults() | own_; }
  /// The controller's reference look-ahead, if it has one (ObserverController): pass r(k + h).
  [[nodiscard]] int horizon() const noexcept
    requires requires(const C& c) { { c.horizon() } -> std::convertible_to<int>; }
  {
    return controller_.horizon();
  }
  [[nodiscard]] S output() const noexcept { return u_; }
  [[nodiscard]] const Limits<S>& limits() const noexcept { return limits_; }
  [[nodiscard]] const C& controller() const noexcept { return controller_; }
  [[nodiscard]] C& controller() noexcept { return controller_; }
  [[nodiscard]] const Inverse& inverse() const noexcept { return inverse_; }

 protected:
  CompensationParts(C c, Inverse i, Limits<S> limits) noexcept
      : controller_(std::move(c)), inverse_(std::move(i)), limits_(limits) {}

  /// Limits u, raising the own flag unless `within` and u is inside the limits.
  S finish(S u, bool within = true) noexcept {
    own_ = (within && limits_.contains(u)) ? Fault::none : Fault::saturated;
    return u_ = limits_.apply(u);
  }

  C controller_;
  Inverse inverse_;
  Limits<S> limits_;
  Fault own_ = Fault::none;
  S u_ = 0;
};
}  // namespace detail

/// u = limit(inverse.step(g · c.step(r, y))) (see the file comment).
template <Controller C, HysteresisInverse Inverse>
  requires std::same_as<typename C::scalar_type, typename Inverse::scalar_type>
class InverseCompensated : public detail::CompensationParts<C, Inverse> {
  using Parts = detail::CompensationParts<C, Inverse>;

 public:
  using typename Parts::scalar_type;
  using S = scalar_type;

  /// `gain`: the design model's DC gain g (µm/V), finite and nonzero.
  [[nodiscard]] static Result<InverseCompensated> make(C controller, Inverse inverse, S gain,
                                                       Limits<S> limits = default_compensation_limits<S>) noexcept {
    constexpr const char* who = "InverseCompensated";
    if (!is_finite(gain) || gain == S(0))
      return make_error(ErrorCode::invalid_argument, who, ": gain = ", gain, " must be finite and nonzero (um/V)");
    MAGCTL_TRY(detail::check_compensation_limits(who, limits));
    return InverseCompensated(std::move(controller), std::move(inverse), gain, limits);
  }

  S step(S r, S y) noexcept {
    const S v = static_cast<S>(this->controller_.step(r, y));
    return this->finish(static_cast<S>(this->inverse_.step(gain_ * v)));
  }

  [[nodiscard]] S gain() const noexcept { return gain_; }

 private:
  InverseCompensated(C c, Inverse i, S gain, Limits<S> limits) noexcept
      : Parts(std::move(c), std::move(i), limits), gain_(gain) {}

  S gain_;
};

/// u = limit(limit(inverse.step(r)) + c.step(r, y)) (see the file comment).
template <Controller C, HysteresisInverse Inverse>
  requires std::same_as<typename C::scalar_type, typename Inverse::scalar_type>
class HysteresisFeedforward : public detail::CompensationParts<C, Inverse> {
  using Parts = detail::CompensationParts<C, Inverse>;

 public:
  using typename Parts::scalar_type;
  using S = scalar_type;

  [[nodiscard]] static Result<HysteresisFeedforward> make(C controller, Inverse inverse,
                                                          Limits<S> limits = default_compensation_limits<S>) noexcept {
    MAGCTL_TRY(detail::check_compensation_limits("HysteresisFeedforward", limits));
    return HysteresisFeedforward(std::move(controller), std::move(inverse), limits);
  }

  S step(S r, S y) noexcept {
    const S ff = static_cast<S>(this->inverse_.step(r));
    const S feedback = static_cast<S>(this->controller_.step(r, y));
    feedforward_ = this->limits_.apply(ff);
    return this->finish(feedforward_ + feedback, this->limits_.contains(ff));
  }

  void reset() noexcept(noexcept(std::declval<Parts&>().reset())) {
    Parts::reset();
    feedforward_ = S(0);
  }

  /// The limited feed-forward term of the last sample, volts.
  [[nodiscard]] S feedforward() const noexcept { return feedforward_; }

 private:
  HysteresisFeedforward(C c, Inverse i, Limits<S> limits) noexcept : Parts(std::move(c), std::move(i), limits) {}

  S feedforward_ = 0;
};

/// `InverseCompensated::make`, deducing the types.
template <Controller C, HysteresisInverse Inverse>
  requires std::same_as<typename C::scalar_type, typename Inverse::scalar_type>
[[nodiscard]] Result<InverseCompensated<C, Inverse>> make_inverse_compensated(
    C controller, Inverse inverse, typename C::scalar_type gain,
    Limits<typename C::scalar_type> limits = default_compensation_limits<typename C::scalar_type>) noexcept {
  return InverseCompensated<C, Inverse>::make(std::move(controller), std::move(inverse), gain, limits);
}

/// `HysteresisFeedforward::make`, deducing the types.
template <Controller C, HysteresisInverse Inverse>
  requires std::same_as<typename C::scalar_type, typename Inverse::scalar_type>
[[nodiscard]] Result<HysteresisFeedforward<C, Inverse>> make_hysteresis_feedforward(
    C controller, Inverse inverse,
    Limits<typename C::scalar_type> limits = default_compensation_limits<typename C::scalar_type>) noexcept {
  return HysteresisFeedforward<C, Inverse>::make(std::move(controller), std::move(inverse), limits);
}

}  // namespace magctl
