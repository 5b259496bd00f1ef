#pragma once
/// \file control/sliding_mode.hpp
/// Sliding-mode control: equivalent control plus a switching term, one law over a switching
/// policy.
///
///     U(k) = Ueq(k) + sgn(d) w(k)
///
///     fixed gain       w = K ψ(S)                              (thesis eq. 4.15 with ψ = sgn)
///     variable gain    w = K(k) ψ(S), K(k) = a |U(k−1) − Um(k)|  (eq. 4.24–4.27; variable_gain_smc.hpp)
///     super-twisting   w = k1 √|S| sgn S + v, v̇ = k2 sgn S     (Levant 1993; super_twisting.hpp)
///
/// S is the sliding surface of control/sliding_surface.hpp (eq. 4.9), Ueq the equivalent
/// control of control/equivalent_control.hpp (eq. 4.11, corrected), ψ a switching function of
/// control/switching.hpp. Sign convention: e = r − y, so S > 0 means the output is behind the
/// reference and the switching term pushes u up; this presumes a positive input gain d (the
/// thesis's model: D = 7.56 µm/V). For a model with d < 0 the switching term is negated
/// automatically (sgn d is part of the law, folded into the gain once).
///
/// Timing (in an `ObserverController`): the newest measured error is that of the previous
/// sample, so the switching term uses S(k−1) while Ueq(k) uses x̂(k|k−1); nothing in U(k)
/// depends on y(k), hence no algebraic loop even when D ≠ 0.
///
/// ## One law, three policies
/// `BasicSlidingModeLaw<S, N, Reaching, Order>` holds the surface (order n = `Order`), the
/// equivalent control and the switching term the policy `Reaching` names; every choice that
/// selects code is a type, so `step()` holds only the code in use:
///
/// | alias                                            | Reaching                              |
/// |--------------------------------------------------|---------------------------------------|
/// | `SlidingModeLaw<S, N, Psi = Sign, Order = 2>`    | `FixedGainReaching<Psi>`              |
/// | `VariableGainSlidingModeLaw<S, N, Layer, Nominal, Order>` | `VariableGainReaching<Layer, Nominal>` |
/// | `SuperTwistingLaw<S, N, Order = 2>`              | `SuperTwistingReaching`               |
///
/// A policy models `ReachingPolicy`: `R::term<S, N>` is a class with `Params`,
/// `check(params, sample_time, who)` → Status, `from_checked(params, model, eq, direction)`,
/// `step(s, ctx, ueq, eq)` noexcept → the signed switching term, `reset()` and
/// `static constexpr bool stateless`.
///
/// | symbol | size | meaning                                  | rule      |
/// |--------|------|------------------------------------------|-----------|
/// | K      | 1    | switching gain, actuator units (V)       | K ≥ 0     |
/// | φ      | 1    | boundary-layer width, units of S         | φ > 0     |
/// | x̂      | N    | state estimate (from the context)        |           |
///
/// `step` is O(N), `noexcept`, allocation-free; parameters are validated by `make` and by
/// `set_switching` (all or nothing).

#include <algorithm>
#include <cmath>
#include <concepts>
#include <limits>
#include <string_view>

#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

/// Parameters of a sliding-mode law: the surface and the policy's switching term.
template <Scalar S, class SwitchingP = SwitchingParams<S>>
struct SlidingModeParams {
  SlidingSurfaceParams<S> surface{};  ///< λ, integral, τ; sample_time must equal the model's
  SwitchingP switching{};             ///< the policy's parameters (K, φ for the fixed gain)
};

namespace detail {
/// A part's sample time must equal the model's (to `sample_time_tolerance`): `who: what = T
/// differs from the model's …`, both printed with max_digits10 of S (17 for double, 9 for
/// float; `Message` prints at most 15 decimals, i.e. 11 significant digits for T ≈ 1e-4 — still
/// 100 times finer than the tolerance, so two values it refuses never print alike), and their
/// relative difference.
template <Scalar S>
[[nodiscard]] Status same_sample_time(std::string_view who, std::string_view what, S given, S model) noexcept {
  if (magctl::same_sample_time(given, model)) return {};
  constexpr int digits = std::numeric_limits<S>::max_digits10;
  Error e = make_error(ErrorCode::invalid_argument, who, ": ", what, " = ");
  e.message.append(given, digits);
  e.message << " differs from the model's sample_time = ";
  e.message.append(model, digits);
  const S scale = std::max(std::abs(given), std::abs(model));
  e.message << " (relative difference " << std::abs(given - model) / scale << " > " << sample_time_tolerance<S>()
            << ")";
  return e;
}
}  // namespace detail

template <class R, class S, int N>
concept ReachingTerm = requires(typename R::template term<S, N> t, const typename R::template term<S, N>::Params& p,
                                const LawContext<S, N>& ctx, const EquivalentControl<S, N>& eq,
                                const DiscreteStateSpace<S, N, 1, 1>& m, S s, std::string_view who) {
  { R::template term<S, N>::check(p, s, who) } noexcept -> std::same_as<Status>;
  { R::template term<S, N>::from_checked(p, m, eq, s) } noexcept;
  { t.step(s, ctx, s, eq) } noexcept -> std::same_as<S>;
  t.reset();
  { R::template term<S, N>::stateless } -> std::convertible_to<bool>;
};

/// Fixed gain: w = K ψ(S).
template <SwitchingFunction Psi = Sign>
struct FixedGainReaching {
  template <Scalar S, int N>
  class term {
   public:
    using Params = SwitchingParams<S>;
    static constexpr bool stateless = true;

    [[nodiscard]] static Status check(const Params& p, S /*sample_time*/, std::string_view who) noexcept {
      return FixedGainSwitching<S, Psi>::check(p, who);
    }
    [[nodiscard]] static term from_checked(const Params& p, const DiscreteStateSpace<S, N, 1, 1>& /*model*/,
                                           const EquivalentControl<S, N>& /*eq*/, S direction) noexcept {
      return term(FixedGainSwitching<S, Psi>::from_checked(p, direction));
    }
    [[nodiscard, gnu::always_inline]] S step(S s, const LawContext<S, N>& /*ctx*/, S /*ueq*/,
                                             const EquivalentControl<S, N>& /*eq*/) noexcept {
      return sw_.term(s);
    }
    void reset() noexcept {}
    [[nodiscard]] const FixedGainSwitching<S, Psi>& switching() const noexcept { return sw_; }

   private:
    explicit term(const FixedGainSwitching<S, Psi>& sw) noexcept : sw_(sw) {}
    FixedGainSwitching<S, Psi> sw_;
  };
};

/// U = Ueq(x̂, r) + sgn(d) w(S(e)) with the switching term of `Reaching`; models `ControlLaw`.
template <Scalar S, int N, class Reaching, int Order = 2>
  requires ReachingTerm<Reaching, S, N>
class BasicSlidingModeLaw {
 public:
  using scalar_type = S;
  static constexpr int state_dim = N;
  static constexpr bool needs_current_estimate = false;
  using Model = DiscreteStateSpace<S, N, 1, 1>;
  using Term = typename Reaching::template term<S, N>;
  using Surface = SlidingSurface<S, Order>;
  using Params = SlidingModeParams<S, typename Term::Params>;

  [[nodiscard]] static Result<BasicSlidingModeLaw> make(const Model& model, const Params& p) noexcept {
    MAGCTL_TRY(detail::same_sample_time(law_name(), "surface.sample_time", p.surface.sample_time, model.sample_time()));
    auto surface = Surface::make(p.surface);
    if (!surface) return surface.error();
    MAGCTL_TRY(Term::check(p.switching, model.sample_time(), law_name()));
    auto eq = EquivalentControl<S, N>::make(model);
    if (!eq) return eq.error();
    const S direction = eq->input_gain() < S(0) ? S(-1) : S(1);
    return BasicSlidingModeLaw(p, *surface, *eq, Term::from_checked(p.switching, model, *eq, direction), direction,
                               model);
  }

  /// Requested command for this sample (see the file comment for the timing). The caller
  /// (`ObserverController`) has checked the error: `ctx.error` is finite when `ctx.error_valid`.
  [[gnu::always_inline]] S step(const LawContext<S, N>& ctx) noexcept {
    if (ctx.error_valid) surface_.update_finite(ctx.error, ctx.integrate);
    const S ueq = eq_.compute(ctx.reference, ctx.estimate);
    const S w = term_.step(surface_.value(), ctx, ueq, eq_);
    ueq_ = ueq;
    return ueq + w;
  }

  /// Replaces the switching parameters if they are valid; otherwise changes nothing.
  /// (Stateless terms only: a stateful term would restart.)
  [[nodiscard]] Status set_switching(const typename Term::Params& sp) noexcept
    requires Term::stateless
  {
    MAGCTL_TRY(Term::check(sp, p_.surface.sample_time, law_name()));
    term_ = Term::from_checked(sp, model_, eq_, direction_);
    p_.switching = sp;
    return {};
  }

  void reset() noexcept {
    surface_.reset();
    term_.reset();
    ueq_ = S(0);
  }

  /// Bounds the integral states by what the loop can use: the surface's ∫e by errors up to
  /// `error_span` (`SlidingSurface::bound_integral`), a stateful term's integral by commands
  /// of `command_span` (super-twisting: |v| ≤ 2 × the span). `ObserverController::make` calls
  /// it with its measurement range's and its limits' widths; a non-positive or NaN span (or
  /// +inf) bounds nothing.
  void bound_states(S error_span, S command_span) noexcept {
    if (error_span > S(0)) (void)surface_.bound_integral(error_span);
    if constexpr (requires { term_.bound(command_span); }) {
      if (command_span > S(0)) term_.bound(command_span);
    }
  }

  [[nodiscard]] int horizon() const noexcept { return eq_.horizon(); }
  [[nodiscard]] const Surface& surface() const noexcept { return surface_; }
  [[nodiscard]] const EquivalentControl<S, N>& equivalent_control() const noexcept { return eq_; }
  /// The switching term (its gain, layer or integral state for logging).
  [[nodiscard]] const Term& switching() const noexcept { return term_; }
  /// Ueq of the last step (the switching term is the controller's request minus it).
  [[nodiscard]] S last_equivalent_control() const noexcept { return ueq_; }
  /// The nominal model's state and Um of the last step (variable gain with `NominalModel`).
  [[nodiscard]] const auto& nominal_state() const noexcept
    requires requires(const Term& t) { t.nominal_state(); }
  {
    return term_.nominal_state();
  }
  [[nodiscard]] S last_nominal_control() const noexcept
    requires requires(const Term& t) { t.last_nominal_control(); }
  {
    return term_.last_nominal_control();
  }
  /// The super-twisting term (its integral state v).
  [[nodiscard]] const auto& twisting() const noexcept
    requires requires(const Term& t) { t.twisting(); }
  {
    return term_.twisting();
  }
  [[nodiscard]] const Params& params() const noexcept { return p_; }
  /// T of the model the law was made for (seconds).
  [[nodiscard]] S sample_time() const noexcept { return model_.sample_time(); }

 private:
  BasicSlidingModeLaw(const Params& p, const Surface& s, const EquivalentControl<S, N>& eq, const Term& t,
                      S direction, const Model& model) noexcept
      : p_(p), model_(model), eq_(eq), direction_(direction), surface_(s), term_(t) {}

  static constexpr const char* law_name() noexcept {
    if constexpr (requires { Reaching::law_name; }) {
      return Reaching::law_name;
    } else {
      return "SlidingModeLaw";
    }
  }

  // parameters and derived coefficients
  Params p_;
  Model model_;
  EquivalentControl<S, N> eq_;
  S direction_;
  // state
  Surface surface_;
  Term term_;
  S ueq_ = S(0);
};

/// The fixed-gain law U = Ueq + sgn(d) K ψ(S) (thesis eq. 4.15 with ψ = sgn).
template <Scalar S, int N, SwitchingFunction Psi = Sign, int Order = 2>
using SlidingModeLaw = BasicSlidingModeLaw<S, N, FixedGainReaching<Psi>, Order>;

}  // namespace magctl
