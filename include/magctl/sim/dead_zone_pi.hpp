#pragma once
/// \file sim/dead_zone_pi.hpp
/// The generalised ("Kuhnen") Prandtl–Ishlinskii model — a PI operator followed by a weighted
/// superposition of one-sided dead-zone operators — and its exact inverse, which is again a
/// dead-zone superposition followed by a PI operator. For hysteresis whose output is flat over
/// part of the input range and steep or saturating elsewhere (shape-memory alloys, a
/// magnetostrictive actuator driven into saturation), where the modified PI's output polynomial
/// cannot stay increasing. docs/hysteresis.md, "PI with dead-zone output", is the user's page.
///
/// Source: K. Kuhnen, "Modeling, identification and compensation of complex hysteretic
/// nonlinearities: a modified Prandtl–Ishlinskii approach", European Journal of Control 9(4),
/// 2003, pp. 407–418 (the dead-zone operator, the superposition, and the inverse's weights).
///
/// Model, input v, PI output x, output y (Γ as in sim/prandtl_ishlinskii.hpp, identity g):
///
///     w_k = v_k + b,   x_k = Γ[w]_k = p0 w_k + Σ_j p_j F_{r_j}[w]_k
///     y_k = c + s(x_k),   s(x) = d_0 x + Σ_i d_i S_{z_i}(x)
///
/// with the one-sided dead zones (z_i ≠ 0; z = 0 is the linear term d_0)
///
///     S_z(x) = max(x − z, 0)  (z > 0),      S_z(x) = min(x − z, 0)  (z < 0).
///
/// s is piecewise linear with s(0) = 0. With the positive thresholds 0 < z_1 < z_2 < … and the
/// negative ones 0 > z_{−1} > z_{−2} > …, its slope is D_0 = d_0 on [z_{−1}, z_1], D_i = d_0 +
/// d_1 + … + d_i on [z_i, z_{i+1}] and D_{−i} = d_0 + d_{−1} + … + d_{−i} on [z_{−i−1}, z_{−i}].
/// It is invertible iff every D_i > 0 (and the PI's loading-curve slopes are all > 0), and then
/// (Kuhnen 2003, §4; the same algebra as the PI inverse):
///
///     s⁻¹(u) = d'_0 u + Σ_i d'_i S_{z'_i}(u),   z'_i = s(z_i),
///     d'_0 = 1 / d_0,   d'_i = −d_i / (D_i D_{i−1})       (D_{±0} = d_0; the same for i < 0)
///
/// so the inverse is v = Γ'[s⁻¹(y − c)] − b, with Γ' the PI inverse of
/// `PrandtlIshlinskiiInverse` (its plays loaded to φ(b)). Both start at rest, hence
/// H⁻¹∘H = H∘H⁻¹ = identity sample by sample, for every finite input (s⁻¹ has no range limit).
///
/// | symbol   | meaning                                                   | unit (actuator use) |
/// |----------|-----------------------------------------------------------|---------------------|
/// | v, b     | input, input offset (`pi.input_offset`)                    | V                   |
/// | r_j, p_j | play thresholds and weights (`pi`)                        | V, x-unit/V         |
/// | x        | PI output (an internal coordinate: any scale)             | x-unit              |
/// | z_i      | dead-zone thresholds, ≠ 0, strictly ascending             | x-unit              |
/// | d_0, d_i | dead-zone linear weight and weights                       | µm / x-unit         |
/// | c        | output offset                                             | µm                  |
///
/// Capacity: `MaxOperators` plays and `MaxDeadZones` dead zones inline; the counts are run-time
/// values. `step` is O(n + m), `noexcept`, no heap, float or double. A non-finite input holds the
/// last output, raises `Fault::non_finite_input` and leaves the state untouched. The inverse's
/// weights are derived in at least double precision at make().

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <span>
#include <type_traits>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"

namespace magctl::sim {

/// Parameters of a PI with dead-zone output; validated by `DeadZonePi::make`.
template <Scalar S, int MaxOperators, int MaxDeadZones>
struct DeadZonePiParams {
  PrandtlIshlinskiiParams<S, MaxOperators> pi{};  ///< Γ and b; its output_polynomial must be the identity
  std::array<S, MaxDeadZones> dead_zone_thresholds{};  ///< z_i ≠ 0, strictly ascending (first `dead_zones` used)
  std::array<S, MaxDeadZones> dead_zone_weights{};     ///< d_i, finite
  int dead_zones = 0;                                  ///< m, 0 ≤ m ≤ MaxDeadZones
  S dead_zone_linear_weight = 1;                       ///< d_0
  S output_offset = 0;                                 ///< c
};

namespace detail {

/// The one-sided dead-zone operator S_z (z ≠ 0; see the file comment).
template <Scalar S>
[[nodiscard]] constexpr S dead_zone(S x, S z) noexcept {
  return z > S(0) ? std::max(x - z, S(0)) : std::min(x - z, S(0));
}

/// d_0 x + Σ_i d_i S_{z_i}(x).
template <Scalar S, std::size_t Max>
[[nodiscard]] constexpr S dead_zone_sum(S x, S d0, const std::array<S, Max>& z, const std::array<S, Max>& d,
                                        int m) noexcept {
  S y = d0 * x;
  for (int i = 0; i < m; ++i) y += d[static_cast<std::size_t>(i)] * dead_zone(x, z[static_cast<std::size_t>(i)]);
  return y;
}

template <Scalar S, int MaxOps, int MaxDz>
[[nodiscard]] Status check_dead_zone_pi_params(const char* who, const DeadZonePiParams<S, MaxOps, MaxDz>& p) noexcept {
  MAGCTL_TRY(check_pi_params(who, p.pi));
  for (std::size_t m = 0; m < p.pi.output_polynomial.size(); ++m)
    if (p.pi.output_polynomial[m] != (m == 1 ? S(1) : S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": pi.output_polynomial[", static_cast<int>(m), "] = ",
                        p.pi.output_polynomial[m], " must be ", m == 1 ? 1 : 0,
                        " (the dead zones are the output map; c is output_offset)");
  if (p.dead_zones < 0 || p.dead_zones > MaxDz)
    return make_error(ErrorCode::invalid_argument, who, ": dead_zones = ", p.dead_zones, " must be in [0, ", MaxDz,
                      "] (MaxDeadZones)");
  for (int i = 0; i < p.dead_zones; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    if (!is_finite(p.dead_zone_thresholds[ui]))
      return make_error(ErrorCode::non_finite, who, ": dead_zone_thresholds[", i, "] = ", p.dead_zone_thresholds[ui],
                        " must be finite");
    if (!is_finite(p.dead_zone_weights[ui]))
      return make_error(ErrorCode::non_finite, who, ": dead_zone_weights[", i, "] = ", p.dead_zone_weights[ui],
                        " must be finite");
    if (p.dead_zone_thresholds[ui] == S(0))
      return make_error(ErrorCode::invalid_argument, who, ": dead_zone_thresholds[", i,
                        "] = 0 (the threshold 0 is dead_zone_linear_weight)");
    if (i > 0 && !(p.dead_zone_thresholds[ui] > p.dead_zone_thresholds[ui - 1]))
      return make_error(ErrorCode::invalid_argument, who, ": dead_zone_thresholds[", i, "] = ",
                        p.dead_zone_thresholds[ui], " must be > dead_zone_thresholds[", i - 1, "] = ",
                        p.dead_zone_thresholds[ui - 1], " (strictly ascending)");
  }
  if (!is_finite(p.dead_zone_linear_weight))
    return make_error(ErrorCode::non_finite, who, ": dead_zone_linear_weight = ", p.dead_zone_linear_weight,
                      " must be finite");
  if (!is_finite(p.output_offset))
    return make_error(ErrorCode::non_finite, who, ": output_offset = ", p.output_offset, " must be finite");
  return {};
}

}  // namespace detail

/// A PI with dead-zone output (see the file comment): y = c + s(Γ[v + b]).
template <Scalar S, int MaxOperators, int MaxDeadZones>
class DeadZonePi {
  static_assert(MaxDeadZones >= 1, "DeadZonePi: MaxDeadZones must be >= 1");

 public:
  using scalar_type = S;
  using Params = DeadZonePiParams<S, MaxOperators, MaxDeadZones>;
  static constexpr int max_operators = MaxOperators;
  static constexpr int max_dead_zones = MaxDeadZones;

  [[nodiscard]] static Result<DeadZonePi> make(const Params& p) noexcept {
    MAGCTL_TRY(detail::check_dead_zone_pi_params("DeadZonePi", p));
    auto pi = PrandtlIshlinskii<S, MaxOperators>::make(p.pi);
    if (!pi.ok()) return pi.error();
    return DeadZonePi(p, std::move(pi).value());
  }

  /// y_k for input v_k.
  S step(S v) noexcept {
    const S x = pi_.step(v);
    faults_ = pi_.faults();
    if (faults_ != Fault::none) return y_;
    y_ = output_map(x);
    return y_;
  }

  /// Back to the rest state: the plays loaded from 0 to b, y = c + s(φ(b)).
  void reset() noexcept {
    pi_.reset();
    y_ = output_map(pi_.pi_output());
    faults_ = Fault::none;
  }

  /// The static output map c + s(x).
  [[nodiscard]] S output_map(S x) const noexcept {
    return params_.output_offset + detail::dead_zone_sum(x, params_.dead_zone_linear_weight,
                                                         params_.dead_zone_thresholds, params_.dead_zone_weights,
                                                         params_.dead_zones);
  }

  [[nodiscard]] S output() const noexcept { return y_; }
  /// x = Γ[w], the PI output before the dead zones.
  [[nodiscard]] S pi_output() const noexcept { return pi_.pi_output(); }
  [[nodiscard]] const PrandtlIshlinskii<S, MaxOperators>& pi() const noexcept { return pi_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }

 private:
  DeadZonePi(const Params& p, PrandtlIshlinskii<S, MaxOperators> pi) noexcept : params_(p), pi_(std::move(pi)) {
    params_.pi = pi_.params();  // unused play slots zeroed, as PrandtlIshlinskii keeps them
    for (int i = p.dead_zones; i < MaxDeadZones; ++i) {
      params_.dead_zone_thresholds[static_cast<std::size_t>(i)] = S(0);
      params_.dead_zone_weights[static_cast<std::size_t>(i)] = S(0);
    }
    reset();
  }

  Params params_;
  PrandtlIshlinskii<S, MaxOperators> pi_;
  S y_ = 0;
  Fault faults_ = Fault::none;
};

/// The exact inverse of a PI with dead-zone output (see the file comment):
/// v = Γ'[s⁻¹(y_d − c)] − b.
template <Scalar S, int MaxOperators, int MaxDeadZones>
class DeadZonePiInverse {
  using W = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;  // derived in at least double

 public:
  using scalar_type = S;
  using Params = DeadZonePiParams<S, MaxOperators, MaxDeadZones>;
  static constexpr int max_operators = MaxOperators;
  static constexpr int max_dead_zones = MaxDeadZones;

  /// The inverse of the model with parameters `p`. Refuses an output map or a PI loading curve
  /// that is not strictly increasing, naming the segment and its slope.
  [[nodiscard]] static Result<DeadZonePiInverse> make(const Params& p) noexcept {
    constexpr const char* who = "DeadZonePiInverse";
    MAGCTL_TRY(detail::check_dead_zone_pi_params(who, p));
    auto pi_inverse = PrandtlIshlinskiiInverse<S, MaxOperators>::make(p.pi);
    if (!pi_inverse.ok()) {
      Error e{pi_inverse.error().code, {}};
      e.message << who << ": the PI part: " << pi_inverse.error().what();
      return e;
    }
    DeadZonePiInverse inv(p, std::move(pi_inverse).value());
    const W d0 = W(p.dead_zone_linear_weight);
    if (!(d0 > W(0)))
      return make_error(ErrorCode::invalid_argument, who, ": output map not increasing around x = 0: "
                        "dead_zone_linear_weight = ", p.dead_zone_linear_weight, " must be > 0 (no inverse)");
    inv.linear_weight_ = S(W(1) / d0);
    const int m = p.dead_zones;
    // s(z_i) in W: the inverse's thresholds.
    const auto s_of = [&](W x) {
      W y = d0 * x;
      for (int i = 0; i < m; ++i)
        y += W(p.dead_zone_weights[static_cast<std::size_t>(i)]) *
             detail::dead_zone(x, W(p.dead_zone_thresholds[static_cast<std::size_t>(i)]));
      return y;
    };
    int first_positive = 0;
    while (first_positive < m && p.dead_zone_thresholds[static_cast<std::size_t>(first_positive)] < S(0)) ++first_positive;
    // Outward from 0 on each side: D_i = D_{i−1} + d_i > 0, d'_i = −d_i / (D_i D_{i−1}).
    const auto side = [&](int i, W& slope_prev) -> Status {
      const auto ui = static_cast<std::size_t>(i);
      const W slope = slope_prev + W(p.dead_zone_weights[ui]);
      if (!(slope > W(0)))
        return make_error(ErrorCode::invalid_argument, who, ": output map not increasing ",
                          p.dead_zone_thresholds[ui] > S(0) ? "beyond" : "below", " dead_zone_thresholds[", i, "] = ",
                          p.dead_zone_thresholds[ui], ": slope ", slope, " <= 0 (no inverse)");
      inv.thresholds_[ui] = S(s_of(W(p.dead_zone_thresholds[ui])));
      inv.weights_[ui] = S(-W(p.dead_zone_weights[ui]) / (slope * slope_prev));
      slope_prev = slope;
      return {};
    };
    W slope = d0;
    for (int i = first_positive; i < m; ++i) MAGCTL_TRY(side(i, slope));
    slope = d0;
    for (int i = first_positive - 1; i >= 0; --i) MAGCTL_TRY(side(i, slope));
    for (int i = 0; i < m; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      if (inv.thresholds_[ui] == S(0) || (i > 0 && !(inv.thresholds_[ui] > inv.thresholds_[ui - 1])))
        return make_error(ErrorCode::invalid_argument, who, ": inverse dead-zone threshold ", i,
                          " coincides with its neighbour or 0 in the precision of the scalar type (thresholds too close)");
    }
    inv.operators_ = m;
    inv.reset();
    return inv;
  }

  /// v_k such that the model's output is y_d. A non-finite y_d holds the last output
  /// (`Fault::non_finite_input`).
  S step(S y_desired) noexcept {
    if (!is_finite(y_desired)) {
      faults_ = Fault::non_finite_input;
      return v_;
    }
    const S x = detail::dead_zone_sum(y_desired - params_.output_offset, linear_weight_, thresholds_, weights_,
                                      operators_);
    if (!is_finite(x)) {
      faults_ = Fault::non_finite_input;
      return v_;
    }
    const S v = pi_inverse_.step(x);
    faults_ = pi_inverse_.faults();
    if (faults_ != Fault::none) return v_;
    x_ = x;
    v_ = v;
    return v_;
  }

  void reset() noexcept {
    pi_inverse_.reset();
    x_ = pi_inverse_.pi_output();
    v_ = S(0);
    faults_ = Fault::none;
  }

  [[nodiscard]] S output() const noexcept { return v_; }
  /// The PI output s⁻¹(y_d − c) the last step asked Γ' for.
  [[nodiscard]] S pi_output() const noexcept { return x_; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& forward_params() const noexcept { return params_; }
  /// s⁻¹'s dead zones: thresholds z'_i = s(z_i), weights d'_i (index i as in the forward
  /// params), linear weight d'_0 = 1/d_0.
  [[nodiscard]] std::span<const S> dead_zone_thresholds() const noexcept {
    return std::span<const S>(thresholds_.data(), static_cast<std::size_t>(operators_));
  }
  [[nodiscard]] std::span<const S> dead_zone_weights() const noexcept {
    return std::span<const S>(weights_.data(), static_cast<std::size_t>(operators_));
  }
  [[nodiscard]] S dead_zone_linear_weight() const noexcept { return linear_weight_; }
  /// Γ', the PI inverse behind s⁻¹.
  [[nodiscard]] const PrandtlIshlinskiiInverse<S, MaxOperators>& pi_inverse() const noexcept { return pi_inverse_; }

 private:
  DeadZonePiInverse(const Params& p, PrandtlIshlinskiiInverse<S, MaxOperators> pi_inverse) noexcept
      : params_(p), pi_inverse_(std::move(pi_inverse)) {}

  Params params_;
  PrandtlIshlinskiiInverse<S, MaxOperators> pi_inverse_;
  std::array<S, MaxDeadZones> thresholds_{}, weights_{};
  S linear_weight_ = 1;
  int operators_ = 0;
  S x_ = 0, v_ = 0;
  Fault faults_ = Fault::none;
};

}  // namespace magctl::sim
