#pragma once
/// \file ident/online_arx.hpp
/// Online ARX identification that is safe to run inside a control loop: recursive least
/// squares with forgetting (ident/rls.hpp, reused as it is) wrapped in the three guards an
/// adaptive loop needs — update only on exciting data, publish only physical models, never
/// let a bad sample in.
///
///     A(q) y(t) = B(q) u(t − nk) + e(t),   A = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,  B = b0 + … + b_{nb−1} q⁻⁽ⁿᵇ⁻¹⁾
///     φ(t) = [−y(t−1) … −y(t−na), u(t−nk) … u(t−nk−nb+1)]ᵀ,   θ = [a1 … a_na, b0 … b_{nb−1}]ᵀ
///     θ̂(t) = RLS(θ̂(t−1), P(t−1); φ(t), y(t); λ)   (ident/rls.hpp; trace P ≤ trace_limit·p·δ/λ)
///
/// Per sample, in this order:
///
/// 1. **Sample gate.** u(t), y(t) must be finite and |u| ≤ max_abs_input, |y| ≤ max_abs_output.
///    Otherwise the sample is `skipped`: it enters neither the estimate, the excitation window
///    nor the lag history, and the history restarts (no regressor mixes samples across it —
///    as `StreamingArx` treats gaps). A NaN, an inf or a 1e308 never reaches θ̂ or P.
/// 2. **Excitation monitor** (conditional updating; Åström & Wittenmark, Adaptive Control,
///    2nd ed. 1995, ch. 11, on covariance wind-up and its remedies): the forgetting-weighted mean
///    information matrix of the regressors,
///
///        R(t) = μ R(t−1) + (1 − μ) φ(t) φ(t)ᵀ          (window ≈ 1/(1 − μ) samples)
///
///    must show (i) input power R_ii ≥ min_input_power on every u-lag component and (ii)
///    richness λ_min(D^{−1/2} R D^{−1/2}) > min_excitation, D = diag R (decided exactly by an
///    LDLᵀ factorisation of R − min_excitation·D, congruent to the correlation matrix minus
///    min_excitation·I: every pivot > 0 iff λ_min exceeds it). Otherwise the
///    sample is `frozen`: θ̂ and P are not touched. Why this measure: with λ < 1 and φ confined
///    to a subspace, P grows as λ⁻ᵗ in the complementary directions (wind-up). A windowed
///    information matrix bounded away from singular is the persistent-excitation condition
///    itself (Åström & Wittenmark 1995, ch. 2; Ljung, System Identification, 2nd ed. 1999,
///    ch. 13), so
///    freezing below it stops wind-up at its cause; the power floor (i) is what the
///    scale-free test (ii) cannot see — white measurement noise on a zero input is "rich"
///    but carries no information about B. The monitor sees every valid sample, updated or not.
///    The RLS trace bound stays as the second line: even an update that passes the monitor
///    cannot push trace P beyond trace_limit·p·δ/λ.
///    The freeze is not instantaneous: when the excitation stops, the window needs
///    d ≈ ln(min_input_power/power)/ln μ samples to fall below the floor, and meanwhile P grows
///    by 1/λ per sample along the unexcited directions, by a factor λ^{−d} =
///    (power/min_input_power)^{ln λ/ln μ} in all — with μ = λ exactly the ratio of the powers
///    (tested: ×71 against the bound ×100). A window shorter than the estimator's memory
///    (μ < λ) freezes sooner and lets P grow less, at the price of a noisier test. Test (ii)
///    behaves alike in its ratio λ_min(rich)/min_excitation (`excitation()` measures λ_min).
/// 3. **Innovation gate** (optional, glitch_gate = k < ∞): with s² the forgetting-weighted mean
///    of the accepted squared a-priori errors e = y − φᵀθ̂, a sample with e² > k²s² is a
///    `glitch` (rejected, and the history restarts: y enters later regressors); after
///    glitch_max_run rejections in a row the error is taken as a change of the plant and let in.
/// 4. **RLS update** of the running estimate θ̂ (`theta()`), unconstrained: it is the minimiser
///    of the exponentially weighted criterion of ident/rls.hpp.
/// 5. **Physical check** of the updated θ̂: A(z) stable with every root |z| < 1 − stability_margin
///    (Jury's closed form for na ≤ 2, Schur–Cohn, core/spectral.hpp, above: O(na²), no
///    eigenvalues), b0 of the expected sign with sign·b0 ≥ b0_min (a b0 near zero leaves the model without a usable input gain), and with
///    the `MinimumPhase` policy every zero of B, roots of b0 z^{nb−1} + … + b_{nb−1}, at |z| <
///    1 − zero_margin (the same test on B). If the check passes (and the warm-up of `warmup`
///    updates is over) θ̂ becomes `last_good()`. If not, `last_good()` keeps the last accepted
///    estimate — the published model reverts to it — and the sample is flagged `projected`.
///    The running estimate is left free so that it can come back when the data do; the
///    published model never leaves the physical set.
///
/// The physical set is not convex (stable polynomials are not), so no projection onto it in
/// the metric of the criterion exists in closed form: reverting to the last member is the
/// conservative choice. (The PI weights' set is convex, and ident/online_pi.hpp projects.)
///
/// | symbol | size          | meaning                                                |
/// |--------|---------------|--------------------------------------------------------|
/// | p      | na + nb       | parameters (compile time)                              |
/// | θ̂, P   | p, p×p        | running RLS estimate and covariance                    |
/// | R      | p×p           | excitation window (lower triangle)                     |
/// | history| na + MaxDelay + nb | raw lags                                          |
///
/// Timing: `update(u, y)` takes u(t) and y(t) of the same sample t (docs/timing.md: the record
/// row t); with nk ≥ 1 the newest input does not enter until nk samples later.
/// `update` is noexcept, allocation-free and O(p³) at worst (the RLS's O(p²), the monitor's
/// p³/6 LDLᵀ, the two root tests) — a fixed count for the compile-time sizes.
/// Float and double; the RLS form follows ident/rls.hpp's default for the scalar. Models the
/// `Estimator` concept.

#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/detail/online_monitor.hpp"
#include "magctl/ident/rls.hpp"

namespace magctl::ident {

/// Zeros policy: B's zeros must lie inside the unit circle (with `zero_margin`).
struct MinimumPhase {};
/// Zeros policy: B's zeros are not checked (a sampled plant of relative degree ≥ 3 has a
/// sampling zero outside the unit circle; then minimum phase is the wrong requirement).
struct AnyZeros {};

template <class Z>
concept ZerosPolicy = std::same_as<Z, MinimumPhase> || std::same_as<Z, AnyZeros>;

namespace detail {

/// True if every root of c[0] zⁿ + c[1] zⁿ⁻¹ + … + c[n] (c[0] ≠ 0) lies strictly inside |z| < r:
/// closed form for n ≤ 2 (the root −c1/c0; Jury's conditions |q| < 1, |p| < 1 + q for
/// z² + p z + q scaled to the circle of radius r), Schur–Cohn (core/spectral.hpp) above.
template <Scalar S, std::size_t K>
[[nodiscard]] bool roots_inside(const std::array<S, K>& c, S r) noexcept {
  if constexpr (K == 1) {
    return is_finite(c[0]);
  } else if constexpr (K == 2) {
    return std::abs(c[1]) < r * std::abs(c[0]);  // false for NaN
  } else if constexpr (K == 3) {
    const S p = c[1] / (c[0] * r), q = c[2] / (c[0] * (r * r));
    return std::abs(q) < S(1) && std::abs(p) < S(1) + q;
  } else {
    return schur_stable(std::span<const S>(c), r);
  }
}

}  // namespace detail

/// Settings of `OnlineArx` (declaration order: designated initialisers follow it).
template <Scalar S>
struct OnlineArxParams {
  int nk = 1;                                    ///< dead time, 0 ≤ nk ≤ MaxDelay
  RlsParams<S> rls{S(0.99), S(1e4), S(1)};       ///< λ, δ, trace_limit (ident/rls.hpp)
  S excitation_forgetting = S(0.99);             ///< μ of the excitation window, 0 < μ < 1
  S min_input_power = S(0);                      ///< (i): windowed mean u² on every u-lag, ≥ 0 (units of u²)
  S min_excitation = S(1e-3);                    ///< (ii): λ_min of the correlation matrix, 0 ≤ ε < 1
  S stability_margin = S(0);                     ///< A's roots at |z| < 1 − margin, 0 ≤ margin < 1
  S zero_margin = S(0);                          ///< B's zeros at |z| < 1 − margin (`MinimumPhase`)
  S b0_sign = S(1);                              ///< +1 or −1: the sign the input gain must have
  S b0_min = S(1e-6);                            ///< > 0: sign·b0 ≥ b0_min (units of y/u)
  S max_abs_input = online_max_magnitude<S>();   ///< |u| beyond: skipped (≤ online_max_magnitude)
  S max_abs_output = online_max_magnitude<S>();  ///< |y| beyond: skipped
  S glitch_gate = std::numeric_limits<S>::infinity();  ///< k > 0: |e| > k s is a glitch (inf: off)
  int glitch_max_run = 3;                        ///< ≥ 0: longest run of rejected samples
  int warmup = 20;                               ///< ≥ 0: updates before the first estimate is published
};

/// The published model: A's and B's coefficients and the sample it was accepted at.
template <Scalar S, int Na, int Nb>
struct ArxEstimate {
  std::array<S, Na + 1> a{};  ///< 1, a1 … a_na
  std::array<S, Nb> b{};      ///< b0 … b_{nb−1}
  int nk = 0;
  std::int64_t sample = -1;   ///< the update() call (0-based) that produced it; −1: the initial guess
  /// B(1)/A(1), the steady-state gain.
  [[nodiscard]] S dc_gain() const noexcept {
    S na = 0, nb = 0;
    for (S c : a) na += c;
    for (S c : b) nb += c;
    return nb / na;
  }
};

template <Scalar S, int Na, int Nb, int MaxDelay = 8, ZerosPolicy Zeros = MinimumPhase, RlsForm Form = DefaultRlsForm<S>>
class OnlineArx {
  static_assert(Na >= 0 && Nb >= 1, "OnlineArx: na >= 0 and nb >= 1");
  static_assert(MaxDelay >= 0, "OnlineArx: MaxDelay >= 0");

 public:
  using scalar_type = S;
  using zeros_policy = Zeros;
  static constexpr int na = Na;
  static constexpr int nb = Nb;
  static constexpr int parameters = Na + Nb;
  using Rls = RecursiveLeastSquares<S, parameters, Form>;
  using Vector = Vec<S, parameters>;
  using Matrix = Mat<S, parameters, parameters>;
  using Params = OnlineArxParams<S>;
  using Estimate = ArxEstimate<S, Na, Nb>;

  /// Validates the settings; `theta0` ([a1 … a_na, b0 … ]) must itself be physical. By
  /// default a = 0 and b = (b0_sign·max(1, b0_min), 0, …).
  [[nodiscard]] static Result<OnlineArx> make(const Params& p) noexcept {
    Vector theta0 = Vector::Zero();
    theta0[Na] = p.b0_sign * std::max(S(1), p.b0_min);
    return make(p, theta0);
  }
  [[nodiscard]] static Result<OnlineArx> make(const Params& p, const Vector& theta0) noexcept {
    constexpr const char* who = "OnlineArx";
    if (p.nk < 0 || p.nk > MaxDelay)
      return make_error(ErrorCode::invalid_argument, who, ": nk = ", p.nk, " must be in [0, MaxDelay = ", MaxDelay, "]");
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
    if (!(p.stability_margin >= S(0) && p.stability_margin < S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": stability_margin = ", p.stability_margin,
                        " must be in [0, 1)");
    if (!(p.zero_margin >= S(0) && p.zero_margin < S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": zero_margin = ", p.zero_margin, " must be in [0, 1)");
    if (!(p.b0_sign == S(1) || p.b0_sign == S(-1)))
      return make_error(ErrorCode::invalid_argument, who, ": b0_sign = ", p.b0_sign, " must be +1 or -1");
    if (!(p.b0_min > S(0)) || !is_finite(p.b0_min))
      return make_error(ErrorCode::invalid_argument, who, ": b0_min = ", p.b0_min, " must be finite and > 0");
    const S cap = online_max_magnitude<S>();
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
    OnlineArx est(p, std::move(rls).value());
    if (!est.physical(theta0))
      return make_error(ErrorCode::invalid_argument, who,
                        ": the initial estimate theta0 is not physical (A unstable, b0 of the wrong sign or below "
                        "b0_min, or B not minimum phase)");
    est.reset();
    return est;
  }

  /// Folds in one sample u(t), y(t); returns what was done with it.
  OnlineFlag update(S u, S y) noexcept {
    ++counts_.samples;
    if (!(is_finite(u) && is_finite(y))) return skip(Fault::non_finite_input);
    if (!(std::abs(u) <= params_.max_abs_input && std::abs(y) <= params_.max_abs_output)) return skip(Fault::out_of_range);
    for (int k = history_u - 1; k > 0; --k) u_[static_cast<std::size_t>(k)] = u_[static_cast<std::size_t>(k - 1)];
    u_[0] = u;
    OnlineFlag f = OnlineFlag::none;
    if (run_ >= needed_) {
      Vector phi;
      for (int i = 0; i < Na; ++i) phi[i] = -y_[static_cast<std::size_t>(i)];
      for (int i = 0; i < Nb; ++i) phi[Na + i] = u_[static_cast<std::size_t>(params_.nk + i)];
      f = fold(phi, y);
      if (has(f, OnlineFlag::glitch)) {  // y is not to be used as a lag either
        run_ = 0;
        return last_ = f;
      }
    } else {
      f = OnlineFlag::filling;
    }
    for (int k = Na - 1; k > 0; --k) y_[static_cast<std::size_t>(k)] = y_[static_cast<std::size_t>(k - 1)];
    if constexpr (Na > 0) y_[0] = y;
    if (run_ < needed_) ++run_;
    return last_ = f;
  }

  /// The published model: the last physical estimate (see the file comment, step 5).
  [[nodiscard]] const Estimate& last_good() const noexcept { return good_; }
  /// The running RLS estimate θ̂ = [a1 … a_na, b0 … ]; may be unphysical (then not published).
  [[nodiscard]] const Vector& theta() const noexcept { return rls_.theta(); }
  /// The published model as one vector, in θ's order.
  [[nodiscard]] const Vector& last_good_theta() const noexcept { return good_theta_; }
  [[nodiscard]] Matrix covariance() const noexcept { return rls_.covariance(); }
  [[nodiscard]] S covariance_trace() const noexcept { return rls_.covariance_trace(); }
  /// The bound trace P never exceeds: trace_limit·p·δ/λ.
  [[nodiscard]] S covariance_trace_bound() const noexcept {
    return params_.rls.trace_limit * S(parameters) * params_.rls.initial_covariance / params_.rls.forgetting;
  }
  [[nodiscard]] const Rls& rls() const noexcept { return rls_; }
  /// Flags of the last update().
  [[nodiscard]] OnlineFlag status() const noexcept { return last_; }
  /// Whether the excitation window passed its test at the last regressor.
  [[nodiscard]] bool excited() const noexcept { return monitor_.excited(); }
  /// λ_min of the window's correlation matrix (test (ii)); O(30 p³), for logging and tuning
  /// min_excitation — not needed per sample.
  [[nodiscard]] S excitation() const noexcept { return monitor_.correlation_min_eigenvalue(); }
  /// The smallest windowed mean power of the u-lag components (test (i)).
  [[nodiscard]] S input_power() const noexcept { return monitor_.input_power(); }
  /// The excitation window R (symmetric).
  [[nodiscard]] Matrix information() const noexcept { return monitor_.information(); }
  /// The innovation gate's scale s (0 before the first prediction).
  [[nodiscard]] S error_scale() const noexcept { return gate_.scale(); }
  [[nodiscard]] const OnlineCounts& counts() const noexcept { return counts_; }
  /// Updates folded into the RLS since construction or reset() (the `Estimator` concept).
  [[nodiscard]] std::int64_t samples() const noexcept { return counts_.updates; }
  /// Sticky since reset(): non_finite_input, out_of_range (skipped samples), ill_conditioned.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

  /// True if θ = [a…, b…] is in the physical set (step 5 of the file comment).
  [[nodiscard]] bool physical(const Vector& th) const noexcept {
    if (!is_finite(th)) return false;
    std::array<S, Na + 1> a{};
    a[0] = S(1);
    for (int i = 0; i < Na; ++i) a[static_cast<std::size_t>(i + 1)] = th[i];
    if (!detail::roots_inside(a, S(1) - params_.stability_margin)) return false;
    if (!(params_.b0_sign * th[Na] >= params_.b0_min)) return false;
    if constexpr (std::is_same_v<Zeros, MinimumPhase> && Nb > 1) {
      std::array<S, Nb> b{};
      for (int i = 0; i < Nb; ++i) b[static_cast<std::size_t>(i)] = th[Na + i];
      if (!detail::roots_inside(b, S(1) - params_.zero_margin)) return false;
    }
    return true;
  }

  /// Back to θ̂ = θ0, P = δI, an empty excitation window and lag history.
  void reset() noexcept {
    rls_.reset();
    monitor_.reset();
    gate_.reset();
    u_.fill(S(0));
    y_.fill(S(0));
    run_ = 0;
    counts_ = {};
    faults_ = Fault::none;
    last_ = OnlineFlag::none;
    publish(rls_.theta(), -1);
  }

 private:
  static constexpr int history_u = MaxDelay + Nb;
  static constexpr int history_y = Na > 0 ? Na : 1;

  OnlineArx(const Params& p, Rls rls) noexcept
      : params_(p),
        rls_(std::move(rls)),
        monitor_(p.excitation_forgetting, p.min_input_power, p.min_excitation, Na, Na + Nb),
        gate_(p.glitch_gate, p.glitch_max_run, p.excitation_forgetting, p.warmup),
        needed_(std::max(Na, p.nk + Nb - 1)) {}

  OnlineFlag skip(Fault why) noexcept {
    faults_ |= why;
    ++counts_.skipped;
    run_ = 0;
    return last_ = OnlineFlag::skipped;
  }

  OnlineFlag fold(const Vector& phi, S y) noexcept {
    if (!monitor_.update(phi)) {
      ++counts_.frozen;
      return OnlineFlag::frozen;
    }
    if (gate_.reject(y - phi.dot(rls_.theta()))) {
      ++counts_.glitches;
      return OnlineFlag::glitch;
    }
    const std::int64_t before = rls_.samples();
    rls_.update(phi, y);
    if (rls_.samples() == before) {
      faults_ |= Fault::ill_conditioned;
      return OnlineFlag::ill_conditioned;
    }
    ++counts_.updates;
    OnlineFlag f = OnlineFlag::updated;
    if (!physical(rls_.theta())) {
      ++counts_.projected;
      f |= OnlineFlag::projected;
    } else if (counts_.updates >= params_.warmup) {
      publish(rls_.theta(), counts_.samples - 1);
    } else {
      f |= OnlineFlag::filling;
    }
    return f;
  }

  void publish(const Vector& th, std::int64_t sample) noexcept {
    good_theta_ = th;
    good_.a[0] = S(1);
    for (int i = 0; i < Na; ++i) good_.a[static_cast<std::size_t>(i + 1)] = th[i];
    for (int i = 0; i < Nb; ++i) good_.b[static_cast<std::size_t>(i)] = th[Na + i];
    good_.nk = params_.nk;
    good_.sample = sample;
  }

  Params params_;
  Rls rls_;
  detail::ExcitationMonitor<S, parameters> monitor_;
  detail::InnovationGate<S> gate_;
  int needed_;
  std::array<S, history_u> u_{};
  std::array<S, history_y> y_{};
  int run_ = 0;
  Estimate good_{};
  Vector good_theta_ = Vector::Zero();
  OnlineCounts counts_{};
  Fault faults_ = Fault::none;
  OnlineFlag last_ = OnlineFlag::none;
};

}  // namespace magctl::ident
