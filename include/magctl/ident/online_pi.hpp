#pragma once
/// \file ident/online_pi.hpp
/// Recursive estimation of Prandtl–Ishlinskii weights, safe in a control loop.
///
/// The classical PI operator (sim/prandtl_ishlinskii.hpp) is linear in its weights once the
/// play outputs are known (Kuhnen, European Journal of Control 9 (2003), fits it so, offline):
///
///     w(k) = v(k) + b,   z_j(k) = max(w(k) − r_j, min(w(k) + r_j, z_j(k−1))),   j = 1 … N
///     y(k) = p0 w(k) + Σ_j p_j z_j(k) [+ c0] + e(k) = φ(k)ᵀθ + e(k)
///     φ = [w, z_1 … z_N (, 1)]ᵀ,   θ = [p0, p1 … pN (, c0)]ᵀ
///
/// with the thresholds 0 < r_1 < … < r_N fixed (chosen, as for the offline fit) and the plays
/// starting loaded from 0 to b, as `PrandtlIshlinskii` does. The plays are the same one-line
/// operator as sim's (`detail::play` there; this layer may not include sim/, so the line is
/// repeated and the test checks both give the same regressor bit for bit). X. Tan & J. S. Baras
/// (Proc. American Control Conference 2004) estimated the weights of a Preisach operator on a
/// magnetostrictive actuator recursively in the same way; here it is the PI operator, whose
/// inverse is again a PI when the weights keep its loading curve increasing (Kuhnen 2003).
///
/// Per sample, as `OnlineArx` (ident/online_arx.hpp, where steps 1–3 are documented):
/// 1. sample gate (finite, in range; a bad v leaves the plays untouched, a bad y only skips the
///    update); 2. excitation monitor on φ (power of the w component ≥ min_input_power,
///    λ_min of the correlation matrix > min_excitation — a play whose threshold the input
///    never reaches is constant, the test fails, and the update freezes: choose thresholds
///    inside the operating range); 3. innovation gate; 4. RLS update of the running estimate
///    θ̂ (ident/rls.hpp, forgetting λ, trace bound) — unconstrained; then
/// 5. **projection** onto the convex set Θ = {p0 ≥ min_linear_weight > 0, p_j ≥ 0} (c0 free)
///    in the metric of the criterion:
///
///        θ̄ = argmin_{θ ∈ Θ} (θ − θ̂)ᵀ P⁻¹ (θ − θ̂)
///
///    The RLS criterion V(θ) = Σ λ^{k−i}(y(i) − φ(i)ᵀθ)² + λᵏ(θ − θ0)ᵀP(0)⁻¹(θ − θ0) is
///    quadratic with Hessian 2P⁻¹ and minimiser θ̂, so V(θ) = V(θ̂) + (θ − θ̂)ᵀP⁻¹(θ − θ̂): θ̄ is
///    exactly the constrained minimiser of the same criterion (non-negative least squares on the
///    weighted data), not a clipped estimate. With ν the multipliers of the active bounds
///    A, the solution is θ̄ = θ̂ + P_{:,A} ν_A with P_AA ν_A = l_A − θ̂_A; finding A is the linear
///    complementarity problem s = P_ΘΘ ν − c ≥ 0, ν ≥ 0, sᵀν = 0 (c = l − θ̂), solved by Murty's
///    least-index principal pivoting (K. G. Murty, "Note on a Bard-type scheme for solving the
///    complementarity problem", Opsearch 11, 1974), which terminates for a positive-definite matrix. Each pivot
///    costs one Cholesky of P_AA (≤ (N+1)³/6); the pivots are capped at 4(N+1) + 8, after which
///    the estimate is clipped to Θ (feasible, not optimal; counted in `projection_fallbacks()`).
///    The published estimate `last_good()` is θ̄ — every weight ≥ 0 and p0 ≥ min_linear_weight at
///    every sample, by construction and by a final clamp against rounding; the sample is
///    flagged `projected` when θ̄ ≠ θ̂. The running θ̂ is left free: it is the sufficient
///    statistic together with P, and the constrained minimiser follows from it at any time.
///
/// With p0 > 0 and every p_j ≥ 0 the loading curve's slopes p0 + p1 + … + p_i are ≥ p0 > 0,
/// so `PrandtlIshlinskiiInverse` exists for the published weights.
///
/// | symbol | size            | meaning                                  |
/// |--------|-----------------|------------------------------------------|
/// | N      | compile time    | plays                                    |
/// | p      | N + 1 (+1)      | parameters: p0, p_j (, c0)               |
/// | θ̂, P   | p, p×p          | running RLS estimate, covariance         |
/// | θ̄      | p               | published (projected) estimate           |
///
/// `update(v, y)` takes the command v(k) and the displacement y(k) it produced (the static PI:
/// no dynamics between them; for an actuator with dynamics, sample slowly or identify the
/// linear stage apart). noexcept, allocation-free, O(p²) plus the monitor's O(p³/6) and, when
/// the estimate leaves Θ, at most 4p + 8 pivots of O(p³) — bounded for the compile-time N.
/// Models the `Estimator` concept.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/detail/online_monitor.hpp"
#include "magctl/ident/rls.hpp"

namespace magctl::ident {

/// Settings of `OnlinePi` (declaration order: designated initialisers follow it).
template <Scalar S, int N>
struct OnlinePiParams {
  std::array<S, N> thresholds{};                 ///< r_j > 0, strictly ascending
  S input_offset = S(0);                         ///< b: w = v + b, plays start loaded from 0 to b
  RlsParams<S> rls{S(0.999), S(1e4), S(1)};      ///< λ, δ, trace_limit (ident/rls.hpp)
  S excitation_forgetting = S(0.999);            ///< μ of the excitation window, 0 < μ < 1
  S min_input_power = S(0);                      ///< windowed mean w², ≥ 0 (units of v²)
  S min_excitation = S(1e-3);                    ///< λ_min of the correlation matrix, 0 ≤ ε < 1
  S min_linear_weight = S(1e-6);                 ///< > 0: p0 ≥ this (the operator stays invertible)
  S max_abs_input = online_max_magnitude<S>();   ///< |v| beyond: skipped
  S max_abs_output = online_max_magnitude<S>();  ///< |y| beyond: skipped
  S glitch_gate = std::numeric_limits<S>::infinity();  ///< k > 0: |e| > k s is a glitch (inf: off)
  int glitch_max_run = 3;                        ///< ≥ 0: longest run of rejected samples
  int warmup = 20;                               ///< ≥ 0: updates before the first estimate is published
};

namespace detail {

/// The play operator, the same line as sim/prandtl_ishlinskii.hpp's `detail::play`.
template <Scalar S>
[[nodiscard]] constexpr S online_play(S w, S r, S z_prev) noexcept {
  return std::max(w - r, std::min(w + r, z_prev));
}

}  // namespace detail

template <Scalar S, int N, bool Offset = true, RlsForm Form = DefaultRlsForm<S>>
class OnlinePi {
  static_assert(N >= 1, "OnlinePi: at least one play");

 public:
  using scalar_type = S;
  static constexpr int plays = N;
  static constexpr bool offset = Offset;
  static constexpr int parameters = N + 1 + (Offset ? 1 : 0);
  static constexpr int constrained = N + 1;
  static constexpr int max_pivots = 4 * constrained + 8;
  using Rls = RecursiveLeastSquares<S, parameters, Form>;
  using Vector = Vec<S, parameters>;
  using Matrix = Mat<S, parameters, parameters>;
  using Params = OnlinePiParams<S, N>;

  /// Validates the settings; by default θ0 = (max(1, min_linear_weight), 0, …).
  [[nodiscard]] static Result<OnlinePi> make(const Params& p) noexcept {
    Vector theta0 = Vector::Zero();
    theta0[0] = std::max(S(1), p.min_linear_weight);
    return make(p, theta0);
  }
  /// θ0 = [p0, p1 … pN (, c0)] must lie in Θ.
  [[nodiscard]] static Result<OnlinePi> make(const Params& p, const Vector& theta0) noexcept {
    constexpr const char* who = "OnlinePi";
    for (int j = 0; j < N; ++j) {
      const S r = p.thresholds[static_cast<std::size_t>(j)];
      if (!is_finite(r) || !(r > S(0)))
        return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r,
                          " must be finite and > 0 (the linear term is p0)");
      if (j > 0 && !(r > p.thresholds[static_cast<std::size_t>(j - 1)]))
        return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r, " must be > thresholds[",
                          j - 1, "] = ", p.thresholds[static_cast<std::size_t>(j - 1)], " (strictly ascending)");
    }
    const S cap = online_max_magnitude<S>();
    if (!is_finite(p.input_offset) || !(std::abs(p.input_offset) <= cap))
      return make_error(ErrorCode::invalid_argument, who, ": input_offset = ", p.input_offset, " must be finite, |b| <= ",
                        cap);
    auto rls = Rls::make(p.rls, theta0);
    if (!rls.ok()) return rls.error();
    if (!(p.excitation_forgetting > S(0) && p.excitation_forgetting < S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": excitation_forgetting = ", p.excitation_forgetting,
                        " must be in (0, 1)");
    if (!(p.min_input_power >= S(0)) || !is_finite(p.min_input_power))
      return make_error(ErrorCode::invalid_argument, who, ": min_input_power = ", p.min_input_power,
                        " must be finite and >= 0");
    if (!(p.min_excitation >= S(0) && p.min_excitation < S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": min_excitation = ", p.min_excitation, " must be in [0, 1)");
    if (!(p.min_linear_weight > S(0)) || !is_finite(p.min_linear_weight))
      return make_error(ErrorCode::invalid_argument, who, ": min_linear_weight = ", p.min_linear_weight,
                        " must be finite and > 0 (p0 > 0 keeps the PI invertible)");
    if (!(p.max_abs_input > S(0) && p.max_abs_input <= cap))
      return make_error(ErrorCode::invalid_argument, who, ": max_abs_input = ", p.max_abs_input, " must be in (0, ",
                        cap, "]");
    if (!(p.max_abs_output > S(0) && p.max_abs_output <= cap))
      return make_error(ErrorCode::invalid_argument, who, ": max_abs_output = ", p.max_abs_output, " must be in (0, ",
                        cap, "]");
    if (!(p.glitch_gate > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": glitch_gate = ", p.glitch_gate, " must be > 0 (inf: off)");
    if (p.glitch_max_run < 0)
      return make_error(ErrorCode::invalid_argument, who, ": glitch_max_run = ", p.glitch_max_run, " must be >= 0");
    if (p.warmup < 0) return make_error(ErrorCode::invalid_argument, who, ": warmup = ", p.warmup, " must be >= 0");
    if (!(theta0[0] >= p.min_linear_weight))
      return make_error(ErrorCode::invalid_argument, who, ": theta0[0] = p0 = ", theta0[0],
                        " must be >= min_linear_weight = ", p.min_linear_weight);
    for (int j = 1; j <= N; ++j)
      if (!(theta0[j] >= S(0)))
        return make_error(ErrorCode::invalid_argument, who, ": theta0[", j, "] = ", theta0[j], " must be >= 0");
    OnlinePi est(p, std::move(rls).value());
    est.reset();
    return est;
  }

  /// Folds in one sample: command v(k), displacement y(k). Returns what was done with it.
  OnlineFlag update(S v, S y) noexcept {
    ++counts_.samples;
    if (!is_finite(v)) return skip(Fault::non_finite_input);
    if (!(std::abs(v) <= params_.max_abs_input)) return skip(Fault::out_of_range);
    // The actuator received v: the plays follow it whatever y is.
    const S w = v + params_.input_offset;
    phi_[0] = w;
    for (int j = 0; j < N; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      z_[uj] = detail::online_play(w, params_.thresholds[uj], z_[uj]);
      phi_[j + 1] = z_[uj];
    }
    if constexpr (Offset) phi_[N + 1] = S(1);
    if (!is_finite(y)) return skip(Fault::non_finite_input);
    if (!(std::abs(y) <= params_.max_abs_output)) return skip(Fault::out_of_range);
    if (!monitor_.update(phi_)) {
      ++counts_.frozen;
      return last_ = OnlineFlag::frozen;
    }
    if (gate_.reject(y - phi_.dot(rls_.theta()))) {
      ++counts_.glitches;
      return last_ = OnlineFlag::glitch;
    }
    const std::int64_t before = rls_.samples();
    rls_.update(phi_, y);
    if (rls_.samples() == before) {
      faults_ |= Fault::ill_conditioned;
      return last_ = OnlineFlag::ill_conditioned;
    }
    ++counts_.updates;
    OnlineFlag f = OnlineFlag::updated;
    if (counts_.updates < params_.warmup) return last_ = f | OnlineFlag::filling;
    if (project(rls_.theta())) {
      ++counts_.projected;
      f |= OnlineFlag::projected;
    }
    return last_ = f;
  }

  /// The published estimate θ̄ = [p0, p1 … pN (, c0)] ∈ Θ (see the file comment).
  [[nodiscard]] const Vector& last_good() const noexcept { return good_; }
  [[nodiscard]] S linear_weight() const noexcept { return good_[0]; }
  /// p_j of the published estimate, j = 0 … N−1 (play j + 1).
  [[nodiscard]] S weight(int j) const noexcept { return good_[j + 1]; }
  /// c0 of the published estimate (0 without `Offset`).
  [[nodiscard]] S output_offset() const noexcept {
    if constexpr (Offset) return good_[N + 1];
    return S(0);
  }
  /// The running, unconstrained RLS estimate θ̂.
  [[nodiscard]] const Vector& theta() const noexcept { return rls_.theta(); }
  /// The last regressor φ = [w, z_1 … z_N (, 1)].
  [[nodiscard]] const Vector& regressor() const noexcept { return phi_; }
  [[nodiscard]] const std::array<S, N>& play_states() const noexcept { return z_; }
  [[nodiscard]] Matrix covariance() const noexcept { return rls_.covariance(); }
  [[nodiscard]] S covariance_trace() const noexcept { return rls_.covariance_trace(); }
  [[nodiscard]] S covariance_trace_bound() const noexcept {
    return params_.rls.trace_limit * S(parameters) * params_.rls.initial_covariance / params_.rls.forgetting;
  }
  [[nodiscard]] OnlineFlag status() const noexcept { return last_; }
  [[nodiscard]] bool excited() const noexcept { return monitor_.excited(); }
  /// λ_min of the window's correlation matrix (test (ii)); O(30 p³), for logging and tuning
  /// min_excitation — not needed per sample.
  [[nodiscard]] S excitation() const noexcept { return monitor_.correlation_min_eigenvalue(); }
  [[nodiscard]] S input_power() const noexcept { return monitor_.input_power(); }
  [[nodiscard]] Matrix information() const noexcept { return monitor_.information(); }
  [[nodiscard]] S error_scale() const noexcept { return gate_.scale(); }
  [[nodiscard]] const OnlineCounts& counts() const noexcept { return counts_; }
  /// Projections that hit the pivot cap and were clipped instead (expected: 0).
  [[nodiscard]] std::int64_t projection_fallbacks() const noexcept { return fallbacks_; }
  [[nodiscard]] std::int64_t samples() const noexcept { return counts_.updates; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

  /// Back to θ0, P = δI, plays loaded from 0 to b, an empty excitation window.
  void reset() noexcept {
    rls_.reset();
    monitor_.reset();
    gate_.reset();
    for (int j = 0; j < N; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      z_[uj] = detail::online_play(params_.input_offset, params_.thresholds[uj], S(0));
    }
    phi_.setZero();
    good_ = rls_.theta();
    counts_ = {};
    fallbacks_ = 0;
    faults_ = Fault::none;
    last_ = OnlineFlag::none;
  }

 private:
  using W = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;  // the projection's precision
  static constexpr int C = constrained;

  OnlinePi(const Params& p, Rls rls) noexcept
      : params_(p),
        rls_(std::move(rls)),
        monitor_(p.excitation_forgetting, p.min_input_power, p.min_excitation, 0, 1),
        gate_(p.glitch_gate, p.glitch_max_run, p.excitation_forgetting, p.warmup) {}

  OnlineFlag skip(Fault why) noexcept {
    faults_ |= why;
    ++counts_.skipped;
    return last_ = OnlineFlag::skipped;
  }

  [[nodiscard]] W lower(int i) const noexcept { return i == 0 ? W(params_.min_linear_weight) : W(0); }

  /// good_ ← the P⁻¹-metric projection of th onto Θ; true if it differs from th.
  bool project(const Vector& th) noexcept {
    std::array<W, C> c{};
    bool feasible = true;
    W scale = W(0);
    for (int i = 0; i < C; ++i) {
      c[static_cast<std::size_t>(i)] = lower(i) - W(th[i]);
      feasible = feasible && th[i] >= S(lower(i));
      scale = std::max(scale, std::abs(W(th[i])) + lower(i));
    }
    if (feasible) {
      good_ = th;
      return false;
    }
    const Matrix ps = rls_.covariance();
    std::array<W, parameters * parameters> pm{};  // row-major P in W
    for (int i = 0; i < parameters; ++i)
      for (int j = 0; j < parameters; ++j) pm[idx(i, j)] = W(ps(i, j));
    const W tol = W(64) * W(std::numeric_limits<S>::epsilon()) * std::max(scale, std::numeric_limits<W>::min());
    std::array<bool, C> active{};
    std::array<W, C> nu{};
    bool solved = false;
    for (int it = 0; it < max_pivots; ++it) {
      if (!solve_active(pm, c, active, nu)) break;
      int flip = -1;
      for (int i = 0; i < C && flip < 0; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        if (active[ui]) {
          if (nu[ui] < W(0)) flip = i;
        } else {
          W s = -c[ui];
          for (int k = 0; k < C; ++k)
            if (active[static_cast<std::size_t>(k)]) s += pm[idx(i, k)] * nu[static_cast<std::size_t>(k)];
          if (s < -tol) flip = i;
        }
      }
      if (flip < 0) {
        solved = true;
        break;
      }
      active[static_cast<std::size_t>(flip)] = !active[static_cast<std::size_t>(flip)];
    }
    if (solved) {
      for (int i = 0; i < parameters; ++i) {
        W v = W(th[i]);
        for (int k = 0; k < C; ++k)
          if (active[static_cast<std::size_t>(k)]) v += pm[idx(i, k)] * nu[static_cast<std::size_t>(k)];
        good_[i] = S(v);
      }
    } else {
      ++fallbacks_;
      good_ = th;
    }
    for (int i = 0; i < C; ++i) good_[i] = std::max(good_[i], S(lower(i)));  // rounding, or the fallback's clip
    // Rounding S(lower(0)) down could leave p0 a hair below min_linear_weight in float.
    if (good_[0] < params_.min_linear_weight) good_[0] = params_.min_linear_weight;
    return true;
  }

  static constexpr std::size_t idx(int i, int j) noexcept {
    return static_cast<std::size_t>(i) * static_cast<std::size_t>(parameters) + static_cast<std::size_t>(j);
  }

  /// ν_A from P_AA ν_A = c_A (Cholesky); ν = 0 off A. False if P_AA is not positive definite.
  static bool solve_active(const std::array<W, parameters * parameters>& pm, const std::array<W, C>& c,
                           const std::array<bool, C>& active, std::array<W, C>& nu) noexcept {
    std::array<int, C> set{};
    int m = 0;
    for (int i = 0; i < C; ++i)
      if (active[static_cast<std::size_t>(i)]) set[static_cast<std::size_t>(m++)] = i;
    nu.fill(W(0));
    if (m == 0) return true;
    std::array<W, C * C> l{};  // L(i, k) at l[i*C + k]
    auto at = [](int i, int k) { return static_cast<std::size_t>(i) * C + static_cast<std::size_t>(k); };
    for (int j = 0; j < m; ++j) {
      const int gj = set[static_cast<std::size_t>(j)];
      W d = pm[idx(gj, gj)];
      for (int k = 0; k < j; ++k) d -= l[at(j, k)] * l[at(j, k)];
      if (!(d > W(0))) return false;
      const W ljj = std::sqrt(d);
      l[at(j, j)] = ljj;
      for (int i = j + 1; i < m; ++i) {
        W v = pm[idx(set[static_cast<std::size_t>(i)], gj)];
        for (int k = 0; k < j; ++k) v -= l[at(i, k)] * l[at(j, k)];
        l[at(i, j)] = v / ljj;
      }
    }
    std::array<W, C> x{};
    for (int i = 0; i < m; ++i) {  // L x = c_A
      W v = c[static_cast<std::size_t>(set[static_cast<std::size_t>(i)])];
      for (int k = 0; k < i; ++k) v -= l[at(i, k)] * x[static_cast<std::size_t>(k)];
      x[static_cast<std::size_t>(i)] = v / l[at(i, i)];
    }
    for (int i = m - 1; i >= 0; --i) {  // Lᵀ ν = x
      W v = x[static_cast<std::size_t>(i)];
      for (int k = i + 1; k < m; ++k) v -= l[at(k, i)] * x[static_cast<std::size_t>(k)];
      x[static_cast<std::size_t>(i)] = v / l[at(i, i)];
    }
    for (int i = 0; i < m; ++i) nu[static_cast<std::size_t>(set[static_cast<std::size_t>(i)])] = x[static_cast<std::size_t>(i)];
    return true;
  }

  Params params_;
  Rls rls_;
  detail::ExcitationMonitor<S, parameters> monitor_;
  detail::InnovationGate<S> gate_;
  std::array<S, N> z_{};
  Vector phi_ = Vector::Zero();
  Vector good_ = Vector::Zero();
  OnlineCounts counts_{};
  std::int64_t fallbacks_ = 0;
  Fault faults_ = Fault::none;
  OnlineFlag last_ = OnlineFlag::none;
};

}  // namespace magctl::ident
