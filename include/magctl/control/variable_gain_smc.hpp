#pragma once
/// \file control/variable_gain_smc.hpp
/// Sliding-mode control with a variable switching gain (thesis §4.4, eq. 4.24–4.27), with an
/// optional time-varying boundary layer.
///
///     K(t) ≥ |U − Um|          (4.24)        K(t) = a |U − Um|,  a ≥ 1      (4.25)
///     U(t) = Ueq(t) + K(t) sgn S(t)                                           (4.26)
///     U(k) = Ueq(k) + a |U(k−1) − Um(k)| sgn S(k)                             (4.27)
///
/// implemented as
///
///     K(k) = clamp(a |U(k−1) − Um(k)|, K_min, K_max)
///     U(k) = Ueq(k) + sgn(d) K(k) ψ(S)
///
/// U(k−1) is the command actually applied last sample (after the limiter), which is what the
/// thesis means by using the preceding control "to prevent an algebraic loop".
///
/// Um, the control of the nominal model ("the nominal plant has the same structure as the
/// established model without any disturbance"), is computed one of two ways, chosen by a type:
/// - `NominalModel` (default): the equivalent control of a disturbance-free copy of
///   the model run in parallel from rest,
///       Um(k) = Ueq(r(k+h), x_m(k)),   x_m(k+1) = A x_m(k) + B Um(k),
///   i.e. the open-loop inverse-model feed-forward that would make the nominal plant track r
///   exactly; |U − Um| then measures how far the real loop's effort departs from the nominal.
/// - `NominalObserver`: Um(k) = Ueq(k), the equivalent control from the observer's
///   estimate; |U(k−1) − Ueq(k)| then measures how far the applied effort departs from what
///   the model says is needed now.
/// Note: U(k−1) contains the previous switching term, so K(k) ≈ a (K(k−1) ± |ΔUm|): with
/// a > 1 the gain grows geometrically until K_max, with a = 1 it random-walks. The bounds
/// are therefore part of the law, not a safety net; K_max must be finite.
///
/// Boundary layer ψ (`Layer`, a type):
/// - `Sign`: ψ = sgn S (the thesis).
/// - `Saturation`: ψ = sat(S/φ), φ = `boundary_layer` (`Tanh` likewise).
/// - `TimeVaryingLayer`: ψ = sat(S/φ(k)) with φ following the gain,
///       φ*(k) = clamp(φ_max K(k)/K_max, φ_min, φ_max),
///       φ(k)  = φ(k−1) + α (φ*(k) − φ(k−1)),   α = T λ_φ / (1 + T λ_φ)
///   (backward-Euler first-order filter of bandwidth λ_φ, so φ moves smoothly). The slope
///   K/φ inside the layer then stays near K_max/φ_max: a thin layer when the gain is small,
///   a wide one when it is large — the idea of Slotine & Li's (1991, ch. 7) balance condition
///   φ̇ + λφ = k and of Hwang's time-varying switching gain and boundary layer (IEE Proc.
///   Control Theory Appl. 143(4), 1996, the thesis's future-work reference).
///
/// | symbol  | meaning                              | rule                        |
/// |---------|--------------------------------------|-----------------------------|
/// | a       | gain factor (4.25)                   | a ≥ 1, finite               |
/// | K_min   | lower gain bound, V                  | 0 ≤ K_min ≤ K_max           |
/// | K_max   | upper gain bound, V                  | finite                      |
/// | φ       | layer width (fixed) / φ_max          | > 0, finite                 |
/// | φ_min   | smallest layer width (time-varying)  | 0 < φ_min ≤ φ_max           |
/// | λ_φ     | layer bandwidth, 1/s (time-varying)  | > 0, finite                 |
/// | x_m     | nominal-model state (N)              |                             |
///
/// `step` is O(N²) with the nominal model (O(N) otherwise), `noexcept`, allocation-free.
/// The law is `BasicSlidingModeLaw` (control/sliding_mode.hpp) with `VariableGainReaching`.

#include <cmath>
#include <limits>
#include <string_view>
#include <type_traits>

#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

/// Um from a disturbance-free copy of the model run in parallel (see the file comment).
struct NominalModel {};
/// Um = Ueq from the observer's estimate.
struct NominalObserver {};

/// ψ = sat(S/φ(k)) with φ following the gain (see the file comment).
struct TimeVaryingLayer {
  static constexpr bool uses_boundary_layer = true;
};

template <Scalar S>
struct VariableGainParams {
  S a = S(1);             ///< ≥ 1 (eq. 4.25)
  S gain_min = S(0);      ///< K_min ≥ 0
  S gain_max = S(10);     ///< K_max ≥ K_min, finite
  S boundary_layer = S(1);       ///< φ (Saturation, Tanh) or φ_max (TimeVaryingLayer), > 0
  S boundary_layer_min = S(0.1); ///< φ_min (TimeVaryingLayer), 0 < φ_min ≤ φ_max
  S layer_bandwidth = S(100);    ///< λ_φ, 1/s (TimeVaryingLayer)
  S sample_time = S(0.00025);    ///< T > 0, s
};

/// The state of a `VariableGainSwitching`; `reset` restores it.
template <Scalar S>
struct VariableGainState {
  S gain = S(0);  ///< K(k) of the last step (K_min after reset)
  S phi = S(1);   ///< φ(k) of the last step (φ_min after reset with a time-varying layer)
};

/// The switching term K(k) ψ(S) with K(k) = clamp(a|U(k−1) − Um(k)|, K_min, K_max).
template <Scalar S, class Layer = Sign>
class VariableGainSwitching {
  static constexpr bool time_varying = std::is_same_v<Layer, TimeVaryingLayer>;
  static_assert(time_varying || SwitchingFunction<Layer>,
                "VariableGainSwitching: Layer must be Sign, Saturation, Tanh or TimeVaryingLayer");

 public:
  using scalar_type = S;
  using Params = VariableGainParams<S>;
  using State = VariableGainState<S>;

  [[nodiscard]] static Result<VariableGainSwitching> make(const Params& p) noexcept {
    MAGCTL_TRY(check(p, "VariableGainSwitching"));
    return VariableGainSwitching(p);
  }

  [[nodiscard]] static Status check(const Params& p, std::string_view who) noexcept {
    if (!is_finite(p.a) || !(p.a >= S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": a = ", p.a, " must be finite and >= 1 (eq. 4.25)");
    if (!is_finite(p.gain_min) || p.gain_min < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": gain_min K_min = ", p.gain_min,
                        " must be finite and >= 0");
    if (!is_finite(p.gain_max))
      return make_error(ErrorCode::invalid_argument, who, ": gain_max K_max = ", p.gain_max, " must be finite");
    if (p.gain_max < p.gain_min)
      return make_error(ErrorCode::invalid_argument, who, ": gain_min K_min = ", p.gain_min,
                        " must be <= gain_max K_max = ", p.gain_max);
    if (!is_finite(p.boundary_layer) || !(p.boundary_layer > S(0)) || !is_finite(S(1) / p.boundary_layer))
      return make_error(ErrorCode::invalid_argument, who, ": boundary_layer phi = ", p.boundary_layer,
                        " must be finite and > 0");
    if (!is_finite(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", p.sample_time,
                        " must be finite and > 0");
    if constexpr (time_varying) {
      if (!is_finite(p.boundary_layer_min) || !(p.boundary_layer_min > S(0)) ||
          !is_finite(S(1) / p.boundary_layer_min))
        return make_error(ErrorCode::invalid_argument, who, ": boundary_layer_min phi_min = ",
                          p.boundary_layer_min, " must be finite and > 0");
      if (p.boundary_layer < p.boundary_layer_min)
        return make_error(ErrorCode::invalid_argument, who, ": boundary_layer_min phi_min = ",
                          p.boundary_layer_min, " must be <= boundary_layer phi_max = ", p.boundary_layer);
      if (!is_finite(p.layer_bandwidth) || !(p.layer_bandwidth > S(0)))
        return make_error(ErrorCode::invalid_argument, who, ": layer_bandwidth = ", p.layer_bandwidth,
                          " must be finite and > 0");
      if (!(p.gain_max > S(0)))
        return make_error(ErrorCode::invalid_argument, who, ": gain_max K_max = ", p.gain_max,
                          " must be > 0 for a time-varying boundary layer (phi follows K/K_max)");
    }
    return {};
  }

  /// K(k) ψ(S(k)) from the applied U(k−1) and the nominal Um(k).
  [[gnu::always_inline]] S step(S s, S previous_command, S nominal) noexcept {
    const S gain = clamp(k_.a * std::abs(previous_command - nominal), k_.gain_min, k_.gain_max);
    st_.gain = gain;
    if constexpr (time_varying) {
      const S target = clamp(k_.phi_scale * gain, k_.phi_min, k_.phi_max);
      st_.phi += k_.alpha * (target - st_.phi);
      return gain * sat(s / st_.phi);
    } else {
      return gain * Layer::template apply<S>(s, k_.inv_phi);
    }
  }

  void reset() noexcept {
    st_.gain = k_.gain_min;
    st_.phi = time_varying ? p_.boundary_layer_min : p_.boundary_layer;
  }

  /// K(k) of the last step (K_min before the first).
  [[nodiscard]] S gain() const noexcept { return st_.gain; }
  /// φ(k) of the last step (the fixed φ unless time-varying).
  [[nodiscard]] S boundary_layer() const noexcept { return st_.phi; }
  [[nodiscard]] const Params& params() const noexcept { return p_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }

 private:
  struct Coeffs {
    S a, gain_min, gain_max, inv_phi, phi_scale, phi_min, phi_max, alpha;
  };

  explicit VariableGainSwitching(const Params& p) noexcept
      : p_(p),
        k_{p.a,
           p.gain_min,
           p.gain_max,
           S(1) / p.boundary_layer,
           time_varying ? p.boundary_layer / p.gain_max : S(0),
           p.boundary_layer_min,
           p.boundary_layer,
           p.sample_time * p.layer_bandwidth / (S(1) + p.sample_time * p.layer_bandwidth)} {
    reset();
  }

  Params p_;
  Coeffs k_;
  State st_{};
};

/// The variable-gain policy of `BasicSlidingModeLaw`: ψ by `Layer`, Um by `Nominal`.
template <class Layer = Sign, class Nominal = NominalModel>
struct VariableGainReaching {
  static_assert(std::is_same_v<Nominal, NominalModel> || std::is_same_v<Nominal, NominalObserver>,
                "VariableGainReaching: Nominal must be NominalModel or NominalObserver");
  static constexpr const char* law_name = "VariableGainSlidingModeLaw";

  template <Scalar S, int N>
  class term {
    static constexpr bool with_model = std::is_same_v<Nominal, NominalModel>;

   public:
    using Params = VariableGainParams<S>;
    static constexpr bool stateless = false;

    [[nodiscard]] static Status check(const Params& p, S sample_time, std::string_view who) noexcept {
      MAGCTL_TRY(detail::same_sample_time(who, "switching.sample_time", p.sample_time, sample_time));
      return VariableGainSwitching<S, Layer>::check(p, who);
    }
    [[nodiscard]] static term from_checked(const Params& p, const DiscreteStateSpace<S, N, 1, 1>& model,
                                           const EquivalentControl<S, N>& /*eq*/, S direction) noexcept {
      return term(p, model, direction);
    }

    /// sgn(d) K(k) ψ(S), advancing the nominal model when there is one.
    [[gnu::always_inline]] S step(S s, const LawContext<S, N>& ctx, S ueq, const EquivalentControl<S, N>& eq) noexcept {
      S um = ueq;
      if constexpr (with_model) {
        um = eq.compute(ctx.reference, xm_);
        xm_ = detail::affine(a_, xm_, b_, um);
      }
      um_ = um;
      return direction_ * sw_.step(s, ctx.previous_command, um);
    }

    void reset() noexcept {
      sw_.reset();
      xm_.setZero();
      um_ = S(0);
    }

    [[nodiscard]] S gain() const noexcept { return sw_.gain(); }
    [[nodiscard]] S boundary_layer() const noexcept { return sw_.boundary_layer(); }
    /// x_m(k+1), the nominal model's state (zero with `NominalObserver`).
    [[nodiscard]] const Vec<S, N>& nominal_state() const noexcept { return xm_; }
    /// Um of the last step.
    [[nodiscard]] S last_nominal_control() const noexcept { return um_; }
    [[nodiscard]] const VariableGainSwitching<S, Layer>& switching() const noexcept { return sw_; }

   private:
    term(const Params& p, const DiscreteStateSpace<S, N, 1, 1>& model, S direction) noexcept
        : sw_(VariableGainSwitching<S, Layer>::make(p).value()), a_(model.A()), b_(model.B().col(0)),
          direction_(direction), xm_(zero_vector<S, N>(model.order())) {}

    VariableGainSwitching<S, Layer> sw_;
    Mat<S, N, N> a_;
    Vec<S, N> b_;
    S direction_;
    Vec<S, N> xm_;
    S um_ = S(0);
  };
};

/// Parameters of the variable-gain law.
template <Scalar S>
using VariableGainSmcParams = SlidingModeParams<S, VariableGainParams<S>>;

/// U(k) = Ueq(k) + sgn(d) K(k) ψ(S); models `ControlLaw`.
template <Scalar S, int N, class Layer = Sign, class Nominal = NominalModel, int Order = 2>
using VariableGainSlidingModeLaw = BasicSlidingModeLaw<S, N, VariableGainReaching<Layer, Nominal>, Order>;

}  // namespace magctl
