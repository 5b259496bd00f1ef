#pragma once
/// \file control/switching.hpp
/// Switching functions ψ of the sliding-mode laws, as types, and the fixed-gain switching
/// term K ψ(S).
///
///     ψ(S) = sgn S              `Sign`:       the thesis's discontinuous law (eq. 4.15, 4.21)
///            sat(S/φ)           `Saturation`: boundary layer of width φ (Slotine & Li 1991,
///                               ch. 7, "continuous approximations of switching control laws")
///            tanh(S/φ)          `Tanh`:       smooth boundary layer (the thesis's future work, §6)
///
/// The function is a design-time choice, so it is a template parameter of the law: `step()`
/// holds only the function in use (no `tanh` is linked into a program that switches by sign).
/// A switching function models `SwitchingFunction`: `F::apply(s, inv_phi)` with
/// inv_phi = 1/φ, and `F::uses_boundary_layer` (false for `Sign`: φ is then ignored).
///
/// | symbol | size | meaning                                  | rule      |
/// |--------|------|------------------------------------------|-----------|
/// | K      | 1    | switching gain, actuator units (V)       | K ≥ 0     |
/// | φ      | 1    | boundary-layer width, units of S         | φ > 0     |
///
/// `FixedGainSwitching::term` is O(1), `noexcept`, allocation-free.

#include <cmath>
#include <concepts>
#include <string_view>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

/// ψ = sgn S.
struct Sign {
  static constexpr bool uses_boundary_layer = false;
  static constexpr std::string_view name = "sign";
  template <Scalar S>
  [[nodiscard, gnu::always_inline]] static constexpr S apply(S s, S /*inv_phi*/) noexcept {
    return sign(s);
  }
};

/// ψ = sat(S/φ).
struct Saturation {
  static constexpr bool uses_boundary_layer = true;
  static constexpr std::string_view name = "saturation";
  template <Scalar S>
  [[nodiscard, gnu::always_inline]] static constexpr S apply(S s, S inv_phi) noexcept {
    return sat(s * inv_phi);
  }
};

/// ψ = tanh(S/φ).
struct Tanh {
  static constexpr bool uses_boundary_layer = true;
  static constexpr std::string_view name = "tanh";
  template <Scalar S>
  [[nodiscard, gnu::always_inline]] static S apply(S s, S inv_phi) noexcept {
    return std::tanh(s * inv_phi);
  }
};

template <class F>
concept SwitchingFunction = requires(float f, double d) {
  { F::uses_boundary_layer } -> std::convertible_to<bool>;
  { F::apply(f, f) } noexcept -> std::same_as<float>;
  { F::apply(d, d) } noexcept -> std::same_as<double>;
};

template <Scalar S>
struct SwitchingParams {
  S gain = S(2);            ///< K ≥ 0 (thesis: 2 in simulation, 9.5 and 8 in experiments)
  S boundary_layer = S(1);  ///< φ > 0 (used by Saturation and Tanh)
};

/// The switching term K ψ(S), validated once. Stateless.
template <Scalar S, SwitchingFunction Psi = Sign>
class FixedGainSwitching {
 public:
  using scalar_type = S;
  using function_type = Psi;
  using Params = SwitchingParams<S>;

  [[nodiscard]] static Result<FixedGainSwitching> make(const Params& p) noexcept {
    MAGCTL_TRY(check(p, "FixedGainSwitching"));
    return FixedGainSwitching(p, S(1));
  }

  /// Validates `p` for component `who`; shared with the laws that embed this term.
  [[nodiscard]] static Status check(const Params& p, std::string_view who) noexcept {
    if (!is_finite(p.gain) || p.gain < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": gain K = ", p.gain, " must be finite and >= 0");
    if (!is_finite(p.boundary_layer) || !(p.boundary_layer > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": boundary_layer phi = ", p.boundary_layer,
                        " must be finite and > 0");
    const S inv = S(1) / p.boundary_layer;
    if (!is_finite(inv))
      return make_error(ErrorCode::invalid_argument, who, ": boundary_layer phi = ", p.boundary_layer,
                        " is too small: 1/phi overflows");
    return {};
  }

  /// K ψ(s) (times the direction given at construction: ±1).
  [[nodiscard, gnu::always_inline]] S term(S s) const noexcept { return signed_gain_ * Psi::template apply<S>(s, inv_phi_); }

  [[nodiscard]] const Params& params() const noexcept { return p_; }

  /// A validated term whose output is multiplied by `direction` (±1: the sign of the plant's
  /// input gain, folded into K once). `p` must have passed `check`.
  [[nodiscard]] static FixedGainSwitching from_checked(const Params& p, S direction) noexcept {
    return FixedGainSwitching(p, direction);
  }

 private:
  FixedGainSwitching(const Params& p, S direction) noexcept
      : p_(p), signed_gain_(direction * p.gain), inv_phi_(S(1) / p.boundary_layer) {}

  // parameters and derived coefficients (no state)
  Params p_;
  S signed_gain_;
  S inv_phi_;
};

}  // namespace magctl
