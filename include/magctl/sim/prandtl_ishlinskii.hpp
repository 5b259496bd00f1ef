#pragma once
/// \file sim/prandtl_ishlinskii.hpp
/// Prandtl–Ishlinskii (PI) hysteresis: the play operator, the classical and the modified PI
/// model, the analytic inverse, and `PiActuator` (PI hysteresis followed by linear dynamics, a
/// Plant). docs/hysteresis.md is the user's page, with a worked example.
///
/// Play (backlash) operator of threshold r ≥ 0 (Krasnosel'skii & Pokrovskii, *Systems with
/// Hysteresis*, Springer 1989, ch. I; discrete form as in Al Janaideh, "The Prandtl–Ishlinskii
/// hysteresis model: fundamentals of the model and its inverse compensator", IEEE Control
/// Systems Magazine 2023, eq. 2):
///
///     z_k = max(w_k − r, min(w_k + r, z_{k−1}))
///
/// Classical PI, n plays of thresholds r_1 < … < r_n and weights p_j, linear weight p0:
///
///     x_k = p0 w_k + Σ_j p_j z_j,k                                   (Γ[w])
///
/// Modified PI (this file's form: a static polynomial on the PI output, Kuhnen's "modified PI"
/// idea of a memory-free output nonlinearity in series with the PI operator — Kuhnen,
/// "Modeling, identification and compensation of complex hysteretic nonlinearities: a
/// modified Prandtl–Ishlinskii approach", European Journal of Control 9 (2003) — here in its
/// polynomial special case) with an input offset b:
///
///     w_k = v_k + b,   y_k = g(x_k) = c0 + c1 x + … + c5 x^5
///
/// The classical model is g(x) = x (the default) and b = 0. The offset b stands for a bias
/// applied to the virgin material before the record starts (a biased Terfenol-D loop): at
/// make()/reset() the plays are put in the state of the initial loading from 0 to b,
/// z_j = max(b − r_j, min(b + r_j, 0)). Combined with a non-odd g (a quadratic term) this
/// gives the asymmetric loop a classical PI cannot represent.
///
/// Initial loading curve (virgin state, w rising from 0): with ρ_0 = 0 (weight q_0 = p0 plus a
/// play of threshold 0, if any) and the remaining thresholds ρ_i, weights q_i,
///
///     φ(w) = Σ_{i: ρ_i ≤ w} q_i (w − ρ_i),      slope on [ρ_i, ρ_{i+1}]:  P_i = q_0 + … + q_i
///
/// The PI is invertible iff every P_i > 0 (the loading curve is strictly increasing). Its
/// inverse is again a PI, with thresholds and weights (Kuhnen 2003, §3; Al Janaideh 2023, eq. 10):
///
///     ρ'_i = φ(ρ_i) = Σ_{l≤i} q_l (ρ_i − ρ_l),   q'_0 = 1/q_0,   q'_i = −q_i / (P_i P_{i−1})
///
/// and w = Γ'[x] exactly, sample by sample, when both start virgin (Γ'∘Γ = Γ∘Γ' = identity).
/// For the modified PI the inverse first solves g(x) = y per sample on the polynomial's
/// declared domain [x_lo, x_hi] (where g must be strictly increasing: checked on a 2049-point
/// grid at make()) by safeguarded Newton (bisection whenever a step leaves the bracket; at most
/// 64 iterations, O(1)), then applies Γ' with its plays loaded from 0 to φ(b), and returns
/// v = w − b.
///
/// | symbol     | meaning                                           | unit (actuator use)  |
/// |------------|---------------------------------------------------|----------------------|
/// | v, b       | input, input offset                               | V                    |
/// | r_j        | thresholds, 0 ≤ r_1 < r_2 < …                     | V                    |
/// | p0, p_j    | linear weight, play weights                       | µm/V (x in µm)       |
/// | c_m        | output polynomial, ascending powers (m ≤ 5)       | µm^(1−m)             |
/// | y          | output                                            | µm                   |
///
/// Capacity: `MaxOperators` plays, the run-time count ≤ MaxOperators. `step` is O(n),
/// `noexcept`, no heap; a non-finite input holds the last output, raises
/// `Fault::non_finite_input` and leaves the plays untouched.
///
/// `PiActuator<S, Max>`: volts → the PI (static, µm) → a linear stage of unity DC gain,
/// second order ωn²/(s² + 2ζωn s + ωn²), first order 1/(τs + 1), or none, discretised exactly
/// (zero-order hold: u is held for one period) at make(). `step(u)` holds u for one sample
/// period and returns y at the END of the period, as the Jiles–Atherton plant does.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <type_traits>

#include "magctl/control/limiter.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl::sim {

/// Highest power of the modified PI's output polynomial.
inline constexpr int pi_max_polynomial_degree = 5;

/// The static output polynomial g(x) = c0 + c1 x + … (ascending powers), identity by default.
template <Scalar S>
using PiPolynomial = std::array<S, pi_max_polynomial_degree + 1>;

/// Parameters of a (classical or modified) PI model; validated by `PrandtlIshlinskii::make`.
template <Scalar S, int MaxOperators>
struct PrandtlIshlinskiiParams {
  std::array<S, MaxOperators> thresholds{};  ///< r_j ≥ 0, strictly ascending (first `operators` used)
  std::array<S, MaxOperators> weights{};     ///< p_j, finite (signs: see the inverse's rule)
  int operators = 0;                         ///< n, 0 ≤ n ≤ MaxOperators
  S linear_weight = 0;                       ///< p0 (a play of threshold 0 is the same thing)
  PiPolynomial<S> output_polynomial{S(0), S(1)};  ///< g; {0, 1, 0, …}: the classical PI
  S input_offset = 0;                        ///< b: the plays start loaded from 0 to b
  /// The PI-output interval on which g must increase (needed by the inverse when deg g ≥ 2).
  S domain_lo = -std::numeric_limits<S>::infinity();
  S domain_hi = std::numeric_limits<S>::infinity();
};

namespace detail {

/// The play operator (see the file comment).
template <Scalar S>
[[nodiscard]] constexpr S play(S w, S r, S z_prev) noexcept {
  return std::max(w - r, std::min(w + r, z_prev));
}

/// Degree of g: the highest nonzero coefficient (0 for a constant).
template <Scalar S>
[[nodiscard]] constexpr int polynomial_degree(const PiPolynomial<S>& c) noexcept {
  int d = pi_max_polynomial_degree;
  while (d > 0 && c[static_cast<std::size_t>(d)] == S(0)) --d;
  return d;
}

template <Scalar S>
[[nodiscard]] constexpr S horner(const PiPolynomial<S>& c, int degree, S x) noexcept {
  S acc = c[static_cast<std::size_t>(degree)];
  for (int m = degree - 1; m >= 0; --m) acc = acc * x + c[static_cast<std::size_t>(m)];
  return acc;
}

template <Scalar S>
[[nodiscard]] constexpr S horner_derivative(const PiPolynomial<S>& c, int degree, S x) noexcept {
  if (degree < 1) return S(0);
  S acc = S(degree) * c[static_cast<std::size_t>(degree)];
  for (int m = degree - 1; m >= 1; --m) acc = acc * x + S(m) * c[static_cast<std::size_t>(m)];
  return acc;
}

/// Checks a PI's parameters (`who` names the caller in the error).
template <Scalar S, int Max>
[[nodiscard]] Status check_pi_params(const char* who, const PrandtlIshlinskiiParams<S, Max>& p) noexcept {
  if (p.operators < 0 || p.operators > Max)
    return make_error(ErrorCode::invalid_argument, who, ": operators = ", p.operators, " must be in [0, ", Max,
                      "] (MaxOperators)");
  for (int j = 0; j < p.operators; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    if (!is_finite(p.thresholds[uj]))
      return make_error(ErrorCode::non_finite, who, ": thresholds[", j, "] = ", p.thresholds[uj], " must be finite");
    if (!is_finite(p.weights[uj]))
      return make_error(ErrorCode::non_finite, who, ": weights[", j, "] = ", p.weights[uj], " must be finite");
    if (p.thresholds[uj] < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", p.thresholds[uj], " must be >= 0");
    if (j > 0 && !(p.thresholds[uj] > p.thresholds[uj - 1]))
      return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", p.thresholds[uj],
                        " must be > thresholds[", j - 1, "] = ", p.thresholds[uj - 1], " (strictly ascending)");
  }
  if (!is_finite(p.linear_weight))
    return make_error(ErrorCode::non_finite, who, ": linear_weight = ", p.linear_weight, " must be finite");
  if (!is_finite(p.input_offset))
    return make_error(ErrorCode::non_finite, who, ": input_offset = ", p.input_offset, " must be finite");
  for (std::size_t m = 0; m < p.output_polynomial.size(); ++m)
    if (!is_finite(p.output_polynomial[m]))
      return make_error(ErrorCode::non_finite, who, ": output_polynomial[", static_cast<int>(m), "] = ",
                        p.output_polynomial[m], " must be finite");
  if (std::isnan(p.domain_lo) || std::isnan(p.domain_hi) || !(p.domain_lo < p.domain_hi))
    return make_error(ErrorCode::invalid_argument, who, ": domain [", p.domain_lo, ", ", p.domain_hi,
                      "] must be a non-empty interval");
  // The output is at most Σ|p| times the input's magnitude: beyond safe_magnitude every
  // input would overflow it.
  S total = std::abs(p.linear_weight);
  for (int j = 0; j < p.operators; ++j) total += std::abs(p.weights[static_cast<std::size_t>(j)]);
  if (!(total <= safe_magnitude<S>()))
    return make_error(ErrorCode::invalid_argument, who, ": |linear_weight| + sum |weights| = ", total, " beyond ",
                      safe_magnitude<S>(), " (the output would overflow)");
  return {};
}

/// The play states after the initial loading from 0 to w0 (one play step from z = 0).
template <Scalar S, std::size_t Max>
constexpr void load_plays(std::array<S, Max>& z, const std::array<S, Max>& r, int n, S w0) noexcept {
  for (int j = 0; j < n; ++j) z[static_cast<std::size_t>(j)] = play(w0, r[static_cast<std::size_t>(j)], S(0));
}

}  // namespace detail

/// A classical or modified Prandtl–Ishlinskii model (see the file comment): y = g(Γ[v + b]).
template <Scalar S, int MaxOperators>
class PrandtlIshlinskii {
  static_assert(MaxOperators >= 1, "PrandtlIshlinskii: MaxOperators must be >= 1");

 public:
  using scalar_type = S;
  using Params = PrandtlIshlinskiiParams<S, MaxOperators>;
  static constexpr int max_operators = MaxOperators;

  [[nodiscard]] static Result<PrandtlIshlinskii> make(const Params& p) noexcept {
    MAGCTL_TRY(detail::check_pi_params("PrandtlIshlinskii", p));
    return PrandtlIshlinskii(p);
  }

  /// y_k for input v_k (volts in, µm out in the actuator reading).
  S step(S v) noexcept {
    const S w = v + params_.input_offset;
    if (!is_finite(w)) {
      faults_ = Fault::non_finite_input;
      return y_;
    }
    S x = params_.linear_weight * w;
    for (int j = 0; j < params_.operators; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      z_[uj] = detail::play(w, params_.thresholds[uj], z_[uj]);
      x += params_.weights[uj] * z_[uj];
    }
    x_ = x;
    y_ = detail::horner(params_.output_polynomial, degree_, x);
    faults_ = Fault::none;
    return y_;
  }

  /// Back to the initial state: plays loaded from 0 to b, output g(Γ at rest).
  void reset() noexcept {
    z_.fill(S(0));
    detail::load_plays(z_, params_.thresholds, params_.operators, params_.input_offset);
    S x = params_.linear_weight * params_.input_offset;
    for (int j = 0; j < params_.operators; ++j) x += params_.weights[static_cast<std::size_t>(j)] * z_[static_cast<std::size_t>(j)];
    x_ = x;
    y_ = detail::horner(params_.output_polynomial, degree_, x);
    faults_ = Fault::none;
  }

  /// The loading curve φ(w) of Γ from the virgin state, w ≥ 0 (for w < 0: −φ(−w)).
  [[nodiscard]] S loading_curve(S w) const noexcept {
    const S a = std::abs(w);
    S x = params_.linear_weight * a;
    for (int j = 0; j < params_.operators; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      if (a > params_.thresholds[uj]) x += params_.weights[uj] * (a - params_.thresholds[uj]);
    }
    return w < S(0) ? -x : x;
  }

  [[nodiscard]] S output() const noexcept { return y_; }
  /// x = Γ[w], the PI output before the polynomial.
  [[nodiscard]] S pi_output() const noexcept { return x_; }
  [[nodiscard]] std::span<const S> play_states() const noexcept {
    return std::span<const S>(z_.data(), static_cast<std::size_t>(params_.operators));
  }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] int operators() const noexcept { return params_.operators; }
  [[nodiscard]] int polynomial_degree() const noexcept { return degree_; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }

 private:
  explicit PrandtlIshlinskii(const Params& p) noexcept
      : params_(p), degree_(detail::polynomial_degree(p.output_polynomial)) {
    for (int j = p.operators; j < MaxOperators; ++j) {  // unused slots: zero, so params() compare equal
      params_.thresholds[static_cast<std::size_t>(j)] = S(0);
      params_.weights[static_cast<std::size_t>(j)] = S(0);
    }
    reset();
  }

  Params params_;
  int degree_;
  std::array<S, MaxOperators> z_{};
  S x_ = 0, y_ = 0;
  Fault faults_ = Fault::none;
};

/// The analytic inverse of a PI model (see the file comment): v = Γ'[g⁻¹(y_d)] − b.
template <Scalar S, int MaxOperators>
class PrandtlIshlinskiiInverse {
  using W = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;  // derived in at least double

 public:
  using scalar_type = S;
  using Params = PrandtlIshlinskiiParams<S, MaxOperators>;
  static constexpr int max_operators = MaxOperators;
  static constexpr int max_newton_iterations = 64;

  /// The inverse of the PI with parameters `p`. Refuses a loading curve that is not strictly
  /// increasing (naming the segment), and a polynomial that does not increase on its domain.
  [[nodiscard]] static Result<PrandtlIshlinskiiInverse> make(const Params& p) noexcept {
    constexpr const char* who = "PrandtlIshlinskiiInverse";
    MAGCTL_TRY(detail::check_pi_params(who, p));
    PrandtlIshlinskiiInverse inv;
    inv.params_ = p;
    inv.degree_ = detail::polynomial_degree(p.output_polynomial);
    // Merge a play of threshold 0 into the linear weight: q_0, then the plays with ρ_i > 0.
    W q0 = W(p.linear_weight);
    int first = 0;
    if (p.operators > 0 && p.thresholds[0] == S(0)) {
      q0 += W(p.weights[0]);
      first = 1;
    }
    if (!(q0 > W(0))) {
      if (first == 1)
        return make_error(ErrorCode::invalid_argument, who, ": loading curve not increasing on [0, ",
                          p.operators > 1 ? p.thresholds[1] : std::numeric_limits<S>::infinity(),
                          "]: linear_weight + weights[0] = ", q0, " must be > 0 (no inverse)");
      return make_error(ErrorCode::invalid_argument, who, ": loading curve not increasing on [0, ",
                        p.operators > 0 ? p.thresholds[0] : std::numeric_limits<S>::infinity(),
                        "]: linear_weight = ", q0, " must be > 0 (no inverse)");
    }
    inv.linear_weight_ = S(W(1) / q0);
    W slope_prev = q0;
    int n = 0;
    for (int j = first; j < p.operators; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      const W rho = W(p.thresholds[uj]);
      const W slope = slope_prev + W(p.weights[uj]);
      if (!(slope > W(0)))
        return make_error(ErrorCode::invalid_argument, who, ": loading curve not increasing beyond thresholds[", j,
                          "] = ", p.thresholds[uj], ": weights up to index ", j, " sum to a slope ", slope,
                          " <= 0 (no inverse)");
      // ρ'_i = φ(ρ_i): the loading curve below ρ_i.
      W phi = q0 * rho;
      for (int l = first; l < j; ++l)
        phi += W(p.weights[static_cast<std::size_t>(l)]) * (rho - W(p.thresholds[static_cast<std::size_t>(l)]));
      inv.thresholds_[static_cast<std::size_t>(n)] = S(phi);
      inv.weights_[static_cast<std::size_t>(n)] = S(-W(p.weights[uj]) / (slope * slope_prev));
      slope_prev = slope;
      ++n;
    }
    inv.operators_ = n;
    for (int i = 1; i < n; ++i)
      if (!(inv.thresholds_[static_cast<std::size_t>(i)] > inv.thresholds_[static_cast<std::size_t>(i - 1)]))
        return make_error(ErrorCode::invalid_argument, who, ": inverse thresholds ", i - 1, " and ", i,
                          " coincide in precision of the scalar type (thresholds too close)");
    // The polynomial: strictly increasing on its domain.
    if (inv.degree_ < 1)
      return make_error(ErrorCode::invalid_argument, who, ": output_polynomial is constant (no inverse)");
    if (inv.degree_ == 1) {
      if (!(p.output_polynomial[1] > S(0)))
        return make_error(ErrorCode::invalid_argument, who, ": output_polynomial[1] = ", p.output_polynomial[1],
                          " must be > 0 (g increasing)");
    } else {
      if (!is_finite(p.domain_lo) || !is_finite(p.domain_hi))
        return make_error(ErrorCode::invalid_argument, who, ": output_polynomial of degree ", inv.degree_,
                          " needs a finite domain [domain_lo, domain_hi] on which it increases; got [", p.domain_lo,
                          ", ", p.domain_hi, "]");
      constexpr int grid = 2048;
      for (int k = 0; k <= grid; ++k) {
        const S x = p.domain_lo + (p.domain_hi - p.domain_lo) * S(k) / S(grid);
        if (!(detail::horner_derivative(p.output_polynomial, inv.degree_, x) > S(0)))
          return make_error(ErrorCode::invalid_argument, who, ": output_polynomial is not increasing at x = ", x,
                            " in its domain [", p.domain_lo, ", ", p.domain_hi, "] (g'(x) <= 0: no inverse)");
      }
      inv.y_lo_ = detail::horner(p.output_polynomial, inv.degree_, p.domain_lo);
      inv.y_hi_ = detail::horner(p.output_polynomial, inv.degree_, p.domain_hi);
    }
    // The rest state: the forward plays loaded to b give x_rest = φ(b); the inverse's loaded to x_rest.
    W x_rest = 0;
    {
      const W a = std::abs(W(p.input_offset));
      W acc = q0 * a;
      for (int j = first; j < p.operators; ++j) {
        const W r = W(p.thresholds[static_cast<std::size_t>(j)]);
        if (a > r) acc += W(p.weights[static_cast<std::size_t>(j)]) * (a - r);
      }
      x_rest = p.input_offset < S(0) ? -acc : acc;
    }
    inv.x_rest_ = S(x_rest);
    inv.reset();
    return inv;
  }

  /// v_k such that the PI's output is y_d (the input, volts, that produces displacement y_d).
  /// A non-finite y_d holds the last output (`Fault::non_finite_input`); a y_d outside g's range
  /// on the domain is clamped to it (`Fault::saturated`).
  S step(S y_desired) noexcept {
    if (!is_finite(y_desired)) {
      faults_ = Fault::non_finite_input;
      return v_;
    }
    faults_ = Fault::none;
    S x = y_desired;
    if (degree_ == 1) {
      x = (y_desired - params_.output_polynomial[0]) / params_.output_polynomial[1];
    } else {
      x = solve_polynomial(y_desired);
    }
    if (!is_finite(x)) {
      faults_ = Fault::non_finite_input;
      return v_;
    }
    S w = linear_weight_ * x;
    for (int i = 0; i < operators_; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      z_[ui] = detail::play(x, thresholds_[ui], z_[ui]);
      w += weights_[ui] * z_[ui];
    }
    x_ = x;
    v_ = w - params_.input_offset;
    return v_;
  }

  void reset() noexcept {
    z_.fill(S(0));
    detail::load_plays(z_, thresholds_, operators_, x_rest_);
    x_ = x_rest_;
    v_ = S(0);
    faults_ = Fault::none;
  }

  [[nodiscard]] S output() const noexcept { return v_; }
  /// The PI output g⁻¹(y_d) the last step asked Γ' for.
  [[nodiscard]] S pi_output() const noexcept { return x_; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& forward_params() const noexcept { return params_; }
  /// The inverse's own PI: thresholds ρ'_i, weights q'_i (i ≥ 1) and linear weight q'_0.
  [[nodiscard]] std::span<const S> thresholds() const noexcept {
    return std::span<const S>(thresholds_.data(), static_cast<std::size_t>(operators_));
  }
  [[nodiscard]] std::span<const S> weights() const noexcept {
    return std::span<const S>(weights_.data(), static_cast<std::size_t>(operators_));
  }
  [[nodiscard]] S linear_weight() const noexcept { return linear_weight_; }
  [[nodiscard]] int operators() const noexcept { return operators_; }

 private:
  PrandtlIshlinskiiInverse() noexcept = default;

  /// g(x) = y on [domain_lo, domain_hi]: safeguarded Newton from the last solution.
  S solve_polynomial(S y) noexcept {
    const auto& c = params_.output_polynomial;
    if (y <= y_lo_) {
      faults_ = Fault::saturated;
      return params_.domain_lo;
    }
    if (y >= y_hi_) {
      faults_ = Fault::saturated;
      return params_.domain_hi;
    }
    S lo = params_.domain_lo, hi = params_.domain_hi;
    S x = clamp(x_, lo, hi);
    for (int it = 0; it < max_newton_iterations; ++it) {
      const S f = detail::horner(c, degree_, x) - y;
      if (f == S(0)) return x;
      if (f < S(0)) lo = x; else hi = x;
      const S d = detail::horner_derivative(c, degree_, x);
      S next = x - f / d;
      if (!(next > lo && next < hi)) next = lo + (hi - lo) / S(2);  // bisection (also for NaN)
      if (std::abs(next - x) <= S(4) * std::numeric_limits<S>::epsilon() * std::max(std::abs(x), S(1))) return next;
      x = next;
    }
    return x;
  }

  Params params_{};
  int degree_ = 1;
  std::array<S, MaxOperators> thresholds_{}, weights_{}, z_{};
  S linear_weight_ = 1;
  int operators_ = 0;
  S y_lo_ = 0, y_hi_ = 0, x_rest_ = 0;
  S x_ = 0, v_ = 0;
  Fault faults_ = Fault::none;
};

/// Parameters of `PiActuator`: the hysteresis and the linear stage after it.
template <Scalar S, int MaxOperators>
struct PiActuatorParams {
  PrandtlIshlinskiiParams<S, MaxOperators> hysteresis{};  ///< volts → static displacement (µm)
  S sample_time = 0;           ///< T > 0 [s]
  S natural_frequency_hz = 0;  ///< > 0: second-order stage ωn = 2π f_n; 0: none (or first order)
  S damping = 1;               ///< ζ > 0 (second order only)
  S time_constant = 0;         ///< τ > 0: first-order stage (only when natural_frequency_hz = 0)
};

/// PI hysteresis followed by a unity-DC-gain linear stage, a Plant (see the file comment).
///
///     h_k = PI[u_k],   ξ_{k+1} = Φ ξ_k + Γ h_k,   y_{k+1} = ξ_{k+1}(0)
///
/// Second order: ξ = (y, ẏ), A = [0 1; −ωn² −2ζωn], B = [0; ωn²]; first order: ξ = y, A = −1/τ,
/// B = 1/τ; Φ = e^{AT}, Γ = ∫₀ᵀ e^{Aτ} dτ B (Van Loan's block exponential, by Taylor series
/// with scaling and squaring in double). No stage: y = h. O(n) per step, no heap.
template <Scalar S, int MaxOperators>
class PiActuator {
 public:
  using scalar_type = S;
  using Params = PiActuatorParams<S, MaxOperators>;

  [[nodiscard]] static Result<PiActuator> make(const Params& p) noexcept {
    constexpr const char* who = "PiActuator";
    if (!is_finite(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", p.sample_time, " must be finite and > 0");
    if (!is_finite(p.natural_frequency_hz) || p.natural_frequency_hz < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": natural_frequency_hz = ", p.natural_frequency_hz,
                        " must be finite and >= 0");
    if (!is_finite(p.time_constant) || p.time_constant < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": time_constant = ", p.time_constant,
                        " must be finite and >= 0");
    if (p.natural_frequency_hz > S(0) && p.time_constant > S(0))
      return make_error(ErrorCode::invalid_argument, who, ": natural_frequency_hz = ", p.natural_frequency_hz,
                        " and time_constant = ", p.time_constant, " both set; choose one linear stage");
    if (p.natural_frequency_hz > S(0) && !(is_finite(p.damping) && p.damping > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": damping = ", p.damping, " must be finite and > 0");
    auto pi = PrandtlIshlinskii<S, MaxOperators>::make(p.hysteresis);
    if (!pi.ok()) return pi.error();
    PiActuator a(p, std::move(pi).value());
    if (!a.discretise())
      return make_error(ErrorCode::non_finite, who, ": exp(A T) is not finite (sample_time = ", p.sample_time, ")");
    a.reset();
    return a;
  }

  /// Holds u for one period; returns y at the end of it. A non-finite u, or one whose
  /// hysteresis output overflows, holds the last output (`Fault::non_finite_input`).
  S step(S u) noexcept {
    const S h = hysteresis_.step(u);
    faults_ = is_finite(h) ? hysteresis_.faults() : Fault::non_finite_input;
    if (faults_ != Fault::none) return y_;
    if (order_ == 0) {
      y_ = h;
    } else {
      const S x0 = phi_[0] * xi_[0] + phi_[1] * xi_[1] + gamma_[0] * h;
      const S x1 = phi_[2] * xi_[0] + phi_[3] * xi_[1] + gamma_[1] * h;
      xi_ = {x0, x1};
      y_ = x0;
    }
    return y_;
  }

  /// The rest state: hysteresis reset, linear stage at equilibrium with its output.
  void reset() noexcept {
    hysteresis_.reset();
    y_ = hysteresis_.output();
    xi_ = {y_, S(0)};
    faults_ = Fault::none;
  }

  [[nodiscard]] S output() const noexcept { return y_; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const PrandtlIshlinskii<S, MaxOperators>& hysteresis() const noexcept { return hysteresis_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  /// Φ (row-major 2×2; first order: Φ(0,0) only) and Γ of the discretised linear stage.
  [[nodiscard]] const std::array<S, 4>& transition() const noexcept { return phi_; }
  [[nodiscard]] const std::array<S, 2>& input_gain() const noexcept { return gamma_; }

 private:
  PiActuator(const Params& p, PrandtlIshlinskii<S, MaxOperators> pi) noexcept : params_(p), hysteresis_(std::move(pi)) {}

  /// Φ, Γ from exp([A B; 0 0] T), Taylor series on the matrix scaled to norm ≤ 1/2, then squared.
  bool discretise() noexcept {
    const double T = double(params_.sample_time);
    double m[3][3] = {};
    int n = 0;
    if (params_.natural_frequency_hz > S(0)) {
      const double wn = 2 * std::numbers::pi * double(params_.natural_frequency_hz);
      const double z = double(params_.damping);
      m[0][1] = 1;
      m[1][0] = -wn * wn;
      m[1][1] = -2 * z * wn;
      m[1][2] = wn * wn;
      n = 2;
    } else if (params_.time_constant > S(0)) {
      m[0][0] = -1 / double(params_.time_constant);
      m[0][1] = 1 / double(params_.time_constant);
      n = 1;
    }
    order_ = n;
    if (n == 0) return true;
    const int k = n + 1;
    double norm = 0;
    for (int i = 0; i < k; ++i) {
      double row = 0;
      for (int j = 0; j < k; ++j) row += std::abs(m[i][j] * T);
      norm = std::max(norm, row);
    }
    if (!std::isfinite(norm)) return false;
    int s = 0;
    while (norm > 0.5 && s < 1000) {
      norm /= 2;
      ++s;
    }
    const double scale = T * std::ldexp(1.0, -s);
    double a[3][3], e[3][3] = {}, term[3][3] = {};
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) {
        a[i][j] = m[i][j] * scale;
        e[i][j] = term[i][j] = (i == j) ? 1.0 : 0.0;
      }
    for (int order = 1; order <= 24; ++order) {  // ‖a‖ ≤ 1/2: 24 terms reach 2^-24/24! ≪ eps
      double next[3][3] = {};
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) {
          double acc = 0;
          for (int l = 0; l < k; ++l) acc += term[i][l] * a[l][j];
          next[i][j] = acc / order;
        }
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) {
          term[i][j] = next[i][j];
          e[i][j] += next[i][j];
        }
    }
    for (int q = 0; q < s; ++q) {
      double sq[3][3] = {};
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j)
          for (int l = 0; l < k; ++l) sq[i][j] += e[i][l] * e[l][j];
      for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) e[i][j] = sq[i][j];
    }
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j)
        if (!std::isfinite(e[i][j])) return false;
    if (n == 2) {
      phi_ = {S(e[0][0]), S(e[0][1]), S(e[1][0]), S(e[1][1])};
      gamma_ = {S(e[0][2]), S(e[1][2])};
    } else {
      phi_ = {S(e[0][0]), S(0), S(0), S(0)};
      gamma_ = {S(e[0][1]), S(0)};
    }
    return true;
  }

  Params params_;
  PrandtlIshlinskii<S, MaxOperators> hysteresis_;
  std::array<S, 4> phi_{};
  std::array<S, 2> gamma_{};
  std::array<S, 2> xi_{};
  int order_ = 0;
  S y_ = 0;
  Fault faults_ = Fault::none;
};

}  // namespace magctl::sim
