#pragma once
/// \file control/super_twisting.hpp
/// Super-twisting second-order sliding mode: a continuous switching term that drives S and
/// Ṡ to zero in finite time without the relay's chattering.
///
///     w(t) = k1 |S|^(1/2) sgn S + v(t),     v̇ = k2 sgn S              (Levant 1993)
///
/// discretised explicitly (forward Euler, sample time T), v clamped to ±v_max:
///
///     w(k)   = k1 √|S(k)| sgn S(k) + v(k)
///     v(k+1) = clamp(v(k) + T k2 sgn S(k), −v_max, v_max)      (held while `integrate` = false)
///
/// and, as a law, U(k) = Ueq(k) + sgn(d) w(k) (Ueq, d: control/equivalent_control.hpp).
///
/// Sufficient conditions. For sliding dynamics normalised to Ṡ = −w + ρ(t) with a Lipschitz
/// perturbation |ρ̇| ≤ C, S = Ṡ = 0 is reached in finite time if
///     k2 > C   and   k1² ≥ 4 C (k2 + C) / (k2 − C)
/// (Levant, "Sliding order and sliding accuracy in sliding mode control", Int. J. Control
/// 58(6), 1993; in this form in Levant, "Robust exact differentiation via sliding mode
/// technique", Automatica 34(3), 1998). The conditions are conservative: the often used
/// k1 = 1.5 √C, k2 = 1.1 C works in practice without meeting them; Moreno & Osorio (IEEE TAC
/// 57(4), 2012) give Lyapunov-based alternatives. If the input acts on Ṡ through a gain b
/// (Ṡ = −b w + ρ), divide C by b. Setting `perturbation_bound` = C > 0 makes `make` check the
/// conditions; 0 skips the check.
/// With sampling, the explicit discretisation keeps |S| = O(T²) and |Ṡ| = O(T) on the
/// sliding set (Levant 1993, sliding accuracy), against |S| = O(T) for the relay.
///
/// | symbol | meaning                           | unit          | rule             |
/// |--------|-----------------------------------|---------------|------------------|
/// | k1     | proportional (root) gain          | u / √(S unit) | > 0, finite      |
/// | k2     | integral gain                     | u / s         | > 0, finite      |
/// | v_max  | bound on the integral state       | u             | > 0 (inf: none)  |
/// | C      | perturbation-rate bound (check)   | u / s         | ≥ 0, finite      |
/// | state  | v                                 | u             |                  |
///
/// `step` is O(1) (O(N) for the law), `noexcept`, allocation-free.

#include <cmath>
#include <limits>

#include <string_view>

#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

template <Scalar S>
struct SuperTwistingParams {
  S k1 = S(1);
  S k2 = S(1);
  S integrator_limit = std::numeric_limits<S>::infinity();  ///< v_max
  S perturbation_bound = S(0);                               ///< C; > 0 checks Levant's conditions
  S sample_time = S(0.00025);                                ///< T > 0, s
};

/// The super-twisting term w(S) with its integral state v.
template <Scalar S>
class SuperTwisting {
 public:
  using scalar_type = S;
  using Params = SuperTwistingParams<S>;

  [[nodiscard]] static Result<SuperTwisting> make(const Params& p) noexcept {
    MAGCTL_TRY(check(p, "SuperTwisting"));
    return SuperTwisting(p);
  }

  [[nodiscard]] static Status check(const Params& p, std::string_view who) noexcept {
    if (!is_finite(p.k1) || !(p.k1 > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": k1 = ", p.k1, " must be finite and > 0");
    if (!is_finite(p.k2) || !(p.k2 > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": k2 = ", p.k2, " must be finite and > 0");
    if (!(p.integrator_limit > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": integrator_limit = ", p.integrator_limit,
                        " must be > 0 (inf for none)");
    if (!is_finite(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", p.sample_time,
                        " must be finite and > 0");
    const S c = p.perturbation_bound;
    if (!is_finite(c) || c < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": perturbation_bound = ", c,
                        " must be finite and >= 0");
    if (c > S(0)) {
      if (!(p.k2 > c))
        return make_error(ErrorCode::invalid_argument, who, ": k2 = ", p.k2,
                          " must exceed perturbation_bound C = ", c, " (Levant: k2 > C)");
      const S need = S(4) * c * (p.k2 + c) / (p.k2 - c);
      if (p.k1 * p.k1 < need)
        return make_error(ErrorCode::invalid_argument, who, ": k1 = ", p.k1, " is below sqrt(4C(k2 + C)/(k2 - C)) = ",
                          std::sqrt(need), " (Levant's sufficient condition)");
    }
    return {};
  }

  /// w(k) from S(k); advances v unless `integrate` is false.
  [[gnu::always_inline]] S step(S s, bool integrate = true) noexcept {
    const S sg = sign(s);
    const S w = k1_ * std::sqrt(std::abs(s)) * sg + v_;
    if (integrate) v_ = clamp(v_ + tk2_ * sg, -vmax_, vmax_);
    return w;
  }

  void reset(S v0 = S(0)) noexcept { v_ = clamp(is_finite(v0) ? v0 : S(0), -vmax_, vmax_); }

  /// Tightens v_max to `v_bound` if that is smaller (and > 0); the state is clamped at once.
  void bound(S v_bound) noexcept {
    if (v_bound > S(0) && v_bound < vmax_) vmax_ = v_bound;
    v_ = clamp(v_, -vmax_, vmax_);
  }
  /// The bound on |v| in use (integrator_limit, or a tighter `bound`).
  [[nodiscard]] S integrator_bound() const noexcept { return vmax_; }

  /// The integral state v(k+1) (what the next step adds).
  [[nodiscard]] S integral_state() const noexcept { return v_; }
  [[nodiscard]] const Params& params() const noexcept { return p_; }

 private:
  explicit SuperTwisting(const Params& p) noexcept
      : p_(p), k1_(p.k1), tk2_(p.sample_time * p.k2), vmax_(p.integrator_limit) {}

  Params p_;
  S k1_, tk2_, vmax_;
  S v_ = S(0);
};

/// The super-twisting policy of `BasicSlidingModeLaw`: w = k1 √|S| sgn S + v.
struct SuperTwistingReaching {
  static constexpr const char* law_name = "SuperTwistingLaw";

  template <Scalar S, int N>
  class term {
   public:
    using Params = SuperTwistingParams<S>;
    static constexpr bool stateless = false;

    [[nodiscard]] static Status check(const Params& p, S sample_time, std::string_view who) noexcept {
      MAGCTL_TRY(detail::same_sample_time(who, "switching.sample_time", p.sample_time, sample_time));
      return SuperTwisting<S>::check(p, who);
    }
    [[nodiscard]] static term from_checked(const Params& p, const DiscreteStateSpace<S, N, 1, 1>& /*model*/,
                                           const EquivalentControl<S, N>& /*eq*/, S direction) noexcept {
      return term(SuperTwisting<S>::make(p).value(), direction);
    }
    /// sgn(d) w(S). No new error means no new S: the integral state must not advance on a stale S.
    [[gnu::always_inline]] S step(S s, const LawContext<S, N>& ctx, S /*ueq*/,
                                  const EquivalentControl<S, N>& /*eq*/) noexcept {
      return direction_ * sta_.step(s, ctx.integrate && ctx.error_valid);
    }
    void reset() noexcept { sta_.reset(); }
    /// |v| ≤ 2 × the command span: v beyond what the limits can apply, plus Ueq's share, only
    /// winds up (the law's `bound_states`).
    void bound(S command_span) noexcept { sta_.bound(S(2) * command_span); }
    /// The integral state v(k+1).
    [[nodiscard]] S integral_state() const noexcept { return sta_.integral_state(); }
    [[nodiscard]] const SuperTwisting<S>& twisting() const noexcept { return sta_; }

   private:
    term(const SuperTwisting<S>& sta, S direction) noexcept : sta_(sta), direction_(direction) {}
    SuperTwisting<S> sta_;
    S direction_;
  };
};

/// Parameters of the super-twisting law (switching.sample_time must equal the model's).
template <Scalar S>
using SuperTwistingLawParams = SlidingModeParams<S, SuperTwistingParams<S>>;

/// U = Ueq + sgn(d) w(S); models `ControlLaw`.
template <Scalar S, int N, int Order = 2>
using SuperTwistingLaw = BasicSlidingModeLaw<S, N, SuperTwistingReaching, Order>;

}  // namespace magctl
