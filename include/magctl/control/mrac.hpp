#pragma once
/// \file control/mrac.hpp
/// Model-reference adaptive controller (MRAC), direct discrete-time form, with a normalised
/// gradient adaptation law, a dead zone, σ-modification and projection onto a box; the one
/// controller shape `u = c.step(r, y)`.
///
/// Sources. The method is that of J. M. Nealis and R. C. Smith, "An Adaptive Control Method
/// for Magnetostrictive Transducers with Hysteresis", Proc. 40th IEEE CDC, Orlando 2001,
/// pp. 4260–4265 (the MRAC the thesis names as future work, §6.2, its ref. 4): a reference model
/// the output is made to follow, controller gains adapted by a gradient (Lyapunov) law and kept
/// in a bounded set by projection, with a hysteresis inverse in front of the actuator. Their
/// design is in continuous time; what follows is magctl's discrete-time version of it, not a
/// transcription: the direct model-reference (model-following) parametrisation and the
/// normalised projection algorithm of Åström & Wittenmark, *Adaptive Control*, 2nd ed. 1995
/// (ch. 2, 3 and 5), with the robustness modifications — projection, dead zone, σ-modification
/// (leakage) — of Ioannou & Sun, *Robust Adaptive Control*, 1996 (ch. 8).
///
/// Plant, as the controller sees it (docs/timing.md: y(k) is the reply to u(k − 1), so a
/// model identified from the loop's records has dead time d = nk ≥ 1):
///
///     A(q⁻¹) y(k) = q⁻ᵈ B(q⁻¹) u(k),   B = b0 + b1 q⁻¹ + … stable (minimum phase), sign b0 known
///
/// Reference model (unit DC gain, stable; a1 = a2 = 0 is the one-step model ym(k) = r(k)):
///
///     Am(q⁻¹) ym(k) = Bm r(k),   Am = 1 + a1 q⁻¹ + a2 q⁻²,   Bm = Am(1)
///
/// Matching: with Am = A F + q⁻ᵈ G (F monic of degree d − 1), Am y(k + d) = R u(k) + S y(k),
/// R = F B, S = G. So there is a θ* with Am y(k + d) = θ*ᵀ φ(k), where
///
///     φ(k) = [u(k), u(k−1), …, u(k−NR+1), y(k), …, y(k−NS+1)]ᵀ,   θ = [r0 … r_{NR−1}, s0 … s_{NS−1}]ᵀ
///
/// (NR ≥ deg B + d, NS ≥ max(deg A, deg Am − d + 1); larger orders adapt to zero).
///
/// Per sample k (the controller is given the preview r(k + d), below):
///
///     ε(k)  = Am y(k) − θ̂(k−1)ᵀ φ(k−d)                                 a-priori error
///     θ̂(k)  = Π[ θ̂(k−1) + γ Γ φ(k−d) ε(k) / (α + φ(k−d)ᵀ Γ φ(k−d)) − σ (θ̂(k−1) − θ0) ]
///              if |ε(k)| > δ and the adaptation is not frozen; θ̂(k) = θ̂(k−1) otherwise
///     v(k)  = (Bm r(k + d) − Σ_{i≥1} r̂_i u(k−i) − Σ_j ŝ_j y(k−j)) / r̂0     certainty equivalence
///     u(k)  = clamp(v(k), limits)
///
/// Π clamps each θ_i to [theta_min_i, theta_max_i]: the Euclidean projection onto the box, also
/// the projection in the Γ⁻¹-weighted norm (Γ diagonal), so it never moves θ̂ away from a θ* in
/// the box. The box must exclude r0 = 0, so v is always defined. The leakage σ pulls toward θ0
/// (Ioannou & Sun's fixed σ-modification with its origin moved to the prior θ0) and, unlike
/// theirs, acts only on the samples that adapt: inside the dead zone θ̂ stays put.
///
/// What the equations guarantee (Lyapunov function V = (θ̂ − θ*)ᵀ Γ⁻¹ (θ̂ − θ*), θ* in the box,
/// σ = 0): with ε = −(θ̂ − θ*)ᵀφ + w, w = Am n(k) − S n(k − d) the effect of a measurement noise
/// n, one adapting sample changes V by at most (γ/(α + φᵀΓφ)) ε (2 w − (2 − γ) ε). Hence
/// - **no drift:** with |n| ≤ N̄ and δ ≥ 2 w̄/(2 − γ), w̄ = (Σ|a_i| + 1 + Σ|s*_j|) N̄, V never
///   increases — noise cannot push θ̂ away from θ*;
/// - **finitely many updates** (noise-free, δ > 0): each one lowers V by ≥ γ(2 − γ) δ²/(α + φᵀΓφ),
///   so at most V(0) max(α + φᵀΓφ)/(γ(2 − γ) δ²) samples adapt; after the last one |ε| ≤ δ;
/// - **tracking:** for d = 1, u(k − 1) was computed from θ̂(k − 1), so while unclipped
///   ε(k) = Am y(k) − Bm r(k) = Am (y − ym)(k): the model-following error is the a-priori error,
///   and in steady state |Am (y − ym)| ≤ δ (|y − r| ≤ δ with the one-step model). For d > 1 the
///   same holds once θ̂ stops moving. With noise and δ = c · 2w̄/(2 − γ), c > 1, updates stop
///   too (each lowers V by ≥ γ(2 − γ)(1 − 1/c) δ²/(α + φᵀΓφ)) and |r − y| ≤ δ + N̄ after.
///
/// Loop delay and preview (core/timing.hpp, `required_preview`): the controller's design counts
/// the whole loop (`delay` = d is the record's nk), so its horizon is h = d and the loop has no
/// uncounted delay: it is given r(k + p), p = required_preview(horizon(), 0) = d. It delays the
/// preview internally by d samples to run the reference model aligned with y(k).
///
/// Adaptation freeze: the update is skipped for every sample whose ε(k) or φ(k − d) contains a
/// held-out measurement (non-finite, or outside `measurement_range`: W = max(2, d + max(NR, NS)
/// − 1) + 1 samples from it), for the d + NR − 1 samples after a clipped output (the command
/// the plant received then is not the one the law asked for, and at the amplifier's limit the
/// actuator leaves the linear model), and for the first W samples after `reset` (the history is
/// not the plant's yet). A held-out y(k) is replaced in the history by its prediction
/// θ̂ᵀφ(k − d) − a1 y(k−1) − a2 y(k−2) (clamped to the range), so the command stays defined; a
/// held-out r is replaced by the last accepted one. `Fault::non_finite_input` /
/// `Fault::out_of_range` flag them, `Fault::saturated` a clipped output.
///
/// | quantity         | meaning                                        | size / unit        |
/// |------------------|------------------------------------------------|--------------------|
/// | r(k + d)         | reference preview (input)                      | scalar, µm         |
/// | y(k)             | measurement, the reply to u(k − 1) (input)     | scalar, µm         |
/// | u(k)             | command (output)                               | scalar, V          |
/// | θ, θ0, θmin, θmax| controller gains, initial value, box           | N = NR + NS        |
/// | Γ = diag(weights)| adaptation weights                             | N, > 0             |
/// | φ                | regressor                                      | N                  |
/// | a1, a2           | reference model Am                             | 2                  |
/// | γ, α, δ, σ       | gain ∈ [0, 2), normalisation > 0, dead zone ≥ 0 (µm), leakage ∈ [0, 1) | scalars |
/// | d                | loop delay in samples, 1 ≤ d ≤ MaxDelay        | int                |
///
/// State: θ̂, the last d regressors and previews (a ring of bit_ceil(MaxDelay + 1) entries),
/// the last NR − 1 commands and max(NS, 3) measurements, ym(k − 1), ym(k − 2), the freeze count.
/// Feedthrough: u(k) depends on y(k) (through ŝ0) and on r(k + d). `step` is O(N): on an
/// adapting sample ≈ 4N + 6 multiply-adds, 2 divisions (ε's normalisation and 1/r̂0) and N
/// clamps — the worst case; otherwise ≈ 2N + 6 multiply-adds and one division. noexcept, no
/// heap, no exceptions, no virtual calls; the object holds everything inline (832 bytes for
/// `<double, 3, 2, 4>`, 440 for float; the ring grows with MaxDelay). γ = 0 gives the fixed-gain
/// controller θ̂ = θ0 (the baseline the adaptation is compared with). Models `Controller`.
///
/// With a hysteresis inverse in front (Nealis & Smith's arrangement), compose by value:
/// `make_inverse_compensated(mrac, inverse, g)` (control/compensated.hpp); with an exact inverse
/// the MRAC sees the linear loop L (its `limits` bound v, the compensator's bound the volts; a
/// clamp of the compensator's is not seen by the freeze, so let the MRAC's limits bind first).
/// docs/adaptive.md has the figures the tests measure.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "magctl/control/limiter.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

namespace detail {
template <Scalar S, std::size_t N>
[[nodiscard]] constexpr std::array<S, N> filled(S value) noexcept {
  std::array<S, N> a{};
  for (auto& x : a) x = value;
  return a;
}
}  // namespace detail

/// Parameters of `ModelReferenceAdaptiveController<S, NR, NS, MaxDelay>` (rules in the file
/// comment; `make` checks each and names the one broken).
template <Scalar S, int NR = 3, int NS = 2>
struct ModelReferenceAdaptiveParams {
  static constexpr std::size_t size = static_cast<std::size_t>(NR + NS);
  int delay = 1;                    ///< d: samples from u(k) to the first y(k + d) it moves, 1 ≤ d ≤ MaxDelay
  std::array<S, 2> model_a{};       ///< a1, a2 of Am = 1 + a1 q⁻¹ + a2 q⁻² (stable); {0, 0}: one-step model
  std::array<S, size> theta0{};     ///< initial gains [r0 … r_{NR−1}, s0 … s_{NS−1}], inside the box
  std::array<S, size> theta_min{};  ///< projection box, finite, theta_min ≤ theta_max
  std::array<S, size> theta_max{};  ///<   (r0's interval must exclude 0: its sign is the actuator's)
  std::array<S, size> weights = detail::filled<S, size>(S(1));  ///< Γ = diag(weights), > 0
  S gain = 1;                       ///< γ ∈ [0, 2); 0: fixed gains θ0
  S normalisation = 1;              ///< α > 0, in (units of Γ φ²)
  S dead_zone = 0;                  ///< δ ≥ 0, units of y: no update while |ε| ≤ δ
  S leakage = 0;                    ///< σ ∈ [0, 1): pull toward θ0 on adapting samples
  Limits<S> limits{S(-1), S(1)};    ///< command limits, finite, lo < hi
  /// The sensor's full scale: an r or y outside it is held out (`Fault::out_of_range`) and
  /// freezes the adaptation; ±inf: only non-finite samples (and beyond `safe_magnitude`).
  Limits<S> measurement_range{};
};

/// What a `ModelReferenceAdaptiveController` shows for logging; `reset` restores it.
template <Scalar S, std::size_t N>
struct ModelReferenceAdaptiveState {
  std::array<S, N> theta{};     ///< θ̂(k)
  S prediction_error = 0;       ///< ε(k) (0 on a held-out measurement)
  S model_output = 0;           ///< ym(k), aligned with y(k)
  S reference = 0;              ///< the last accepted preview r(k + d)
  S output = 0;                 ///< u(k)
  std::int64_t updates = 0;     ///< samples on which θ̂ moved since reset
  int hold = 0;                 ///< samples the adaptation stays frozen
};

template <Scalar S, int NR = 3, int NS = 2, int MaxDelay = 4>
class ModelReferenceAdaptiveController {
  static_assert(NR >= 1, "ModelReferenceAdaptiveController: NR (command coefficients) must be >= 1");
  static_assert(NS >= 0, "ModelReferenceAdaptiveController: NS (measurement coefficients) must be >= 0");
  static_assert(MaxDelay >= 1, "ModelReferenceAdaptiveController: MaxDelay must be >= 1");

 public:
  using scalar_type = S;
  using Params = ModelReferenceAdaptiveParams<S, NR, NS>;
  static constexpr std::size_t size = Params::size;
  using Vector = std::array<S, size>;
  using State = ModelReferenceAdaptiveState<S, size>;
  static constexpr int max_delay = MaxDelay;

  /// Checks every rule; the error names the parameter, its value and the rule.
  [[nodiscard]] static Status check(const Params& p) noexcept {
    constexpr const char* who = "ModelReferenceAdaptiveController: ";
    if (p.delay < 1 || p.delay > MaxDelay)
      return make_error(ErrorCode::invalid_argument, who, "delay = ", p.delay, " must be in [1, MaxDelay = ", MaxDelay,
                        "] (the loop's dead time nk)");
    const S a1 = p.model_a[0], a2 = p.model_a[1];
    if (!is_finite(a1) || !is_finite(a2))
      return make_error(ErrorCode::non_finite, who, "model_a = {", a1, ", ", a2, "} must be finite");
    if (!(std::abs(a2) < S(1)) || !(std::abs(a1) < S(1) + a2))
      return make_error(ErrorCode::invalid_argument, who, "model_a = {", a1, ", ", a2,
                        "}: Am = 1 + a1 q^-1 + a2 q^-2 must be stable (|a2| < 1, |a1| < 1 + a2)");
    if (!is_finite(p.gain) || p.gain < S(0) || !(p.gain < S(2)))
      return make_error(ErrorCode::invalid_argument, who, "gain = ", p.gain,
                        " must be in [0, 2) (the normalised gradient diverges for gain >= 2)");
    if (!is_finite(p.normalisation) || !(p.normalisation > S(0)))
      return make_error(ErrorCode::invalid_argument, who, "normalisation = ", p.normalisation, " must be finite and > 0");
    if (!is_finite(p.dead_zone) || p.dead_zone < S(0))
      return make_error(ErrorCode::invalid_argument, who, "dead_zone = ", p.dead_zone, " must be finite and >= 0");
    if (!is_finite(p.leakage) || p.leakage < S(0) || !(p.leakage < S(1)))
      return make_error(ErrorCode::invalid_argument, who, "leakage = ", p.leakage, " must be in [0, 1)");
    constexpr S cap = safe_magnitude<S>();
    for (std::size_t i = 0; i < size; ++i) {
      const int n = static_cast<int>(i);
      const S lo = p.theta_min[i], hi = p.theta_max[i];
      if (!is_finite(lo) || !is_finite(hi) || std::abs(lo) > cap || std::abs(hi) > cap)
        return make_error(ErrorCode::invalid_argument, who, "theta_min[", n, "] = ", lo, ", theta_max[", n, "] = ", hi,
                          " must be finite and within +-", cap);
      if (hi < lo)
        return make_error(ErrorCode::invalid_argument, who, "theta_min[", n, "] = ", lo, " must be <= theta_max[", n,
                          "] = ", hi);
      if (!(p.theta0[i] >= lo && p.theta0[i] <= hi))
        return make_error(ErrorCode::invalid_argument, who, "theta0[", n, "] = ", p.theta0[i], " must lie in [theta_min[",
                          n, "], theta_max[", n, "]] = [", lo, ", ", hi, "]");
      if (!is_finite(p.weights[i]) || !(p.weights[i] > S(0)) || p.weights[i] > cap)
        return make_error(ErrorCode::invalid_argument, who, "weights[", n, "] = ", p.weights[i],
                          " must be finite and > 0");
    }
    if (!(p.theta_min[0] > S(0)) && !(p.theta_max[0] < S(0)))
      return make_error(ErrorCode::invalid_argument, who, "[theta_min[0], theta_max[0]] = [", p.theta_min[0], ", ",
                        p.theta_max[0], "] must exclude 0 (r0 ~ b0 divides the command; its sign is the actuator's)");
    if (!is_finite(p.limits.lo) || !is_finite(p.limits.hi) || !(p.limits.lo < p.limits.hi))
      return make_error(ErrorCode::invalid_argument, who, "limits = [", p.limits.lo, ", ", p.limits.hi,
                        "] must be finite with lo < hi");
    auto gate = MeasurementGate<S>::make(p.measurement_range, "ModelReferenceAdaptiveController");
    if (!gate) return gate.error();
    return {};
  }

  /// Validates `p` and makes a controller at rest (θ̂ = θ0, u = clamp(0)).
  [[nodiscard]] static Result<ModelReferenceAdaptiveController> make(const Params& p) noexcept {
    MAGCTL_TRY(check(p));
    return ModelReferenceAdaptiveController(p, MeasurementGate<S>::make(p.measurement_range, "").value());
  }

  /// New parameters at run time, all or nothing: on an error nothing changes. The learned θ̂ is
  /// kept, projected into the new box (`reset` goes to the new θ0); the histories are kept and
  /// the adaptation is frozen for the new W samples (a new `delay` realigns the regressor).
  [[nodiscard]] Status set_params(const Params& p) noexcept {
    MAGCTL_TRY(check(p));
    params_ = p;
    gate_ = MeasurementGate<S>::make(p.measurement_range, "").value();
    bm_ = S(1) + p.model_a[0] + p.model_a[1];
    window_ = std::max(2, p.delay + std::max(NR, NS) - 1) + 1;
    for (std::size_t i = 0; i < size; ++i) st_.theta[i] = clamp(st_.theta[i], p.theta_min[i], p.theta_max[i]);
    st_.hold = std::max(st_.hold, window_);
    return {};
  }

  /// u(k) from the preview r(k + d) and the measurement y(k) (the reply to u(k − 1)).
  [[nodiscard]] S step(S r, S y) noexcept {
    const Params& p = params_;
    const std::uint32_t k = tick_;
    const std::uint32_t d = static_cast<std::uint32_t>(p.delay);
    Fault f = Fault::none;
    if (!gate_.accepts(r)) [[unlikely]] {
      f = MeasurementGate<S>::flag(r);
      r = st_.reference;
    }
    const bool y_ok = gate_.accepts(y);
    if (!y_ok) [[unlikely]] {
      f |= MeasurementGate<S>::flag(y);
      st_.hold = std::max(st_.hold, window_);
    }

    // The a-priori prediction of Am y(k) from the regressor the command u(k − d) completed.
    const Vector& phi_d = phi_[(k - d) & mask];
    S pred = S(0);
    for (std::size_t i = 0; i < size; ++i) pred += st_.theta[i] * phi_d[i];
    const S a1 = p.model_a[0], a2 = p.model_a[1];
    S yk = y;
    if (!y_ok) [[unlikely]] yk = clamp(pred - a1 * y_[0] - a2 * y_[1], gate_.range().lo, gate_.range().hi);
    for (std::size_t j = ny - 1; j > 0; --j) y_[j] = y_[j - 1];
    y_[0] = yk;
    const S eps = (yk + a1 * y_[1] + a2 * y_[2]) - pred;
    st_.prediction_error = y_ok ? eps : S(0);

    if (st_.hold == 0 && std::abs(eps) > p.dead_zone && p.gain > S(0)) {
      S n2 = p.normalisation;
      for (std::size_t i = 0; i < size; ++i) n2 += p.weights[i] * phi_d[i] * phi_d[i];
      const S c = p.gain * eps / n2;
      if (is_finite(c)) [[likely]] {
        for (std::size_t i = 0; i < size; ++i) {
          const S t = st_.theta[i] + c * p.weights[i] * phi_d[i] - p.leakage * (st_.theta[i] - p.theta0[i]);
          st_.theta[i] = clamp(t, p.theta_min[i], p.theta_max[i]);
        }
        ++st_.updates;
      }
    }

    // Certainty-equivalence command: θ̂ᵀ φ(k) = Bm r(k + d), solved for u(k).
    S acc = bm_ * r;
    for (std::size_t i = 1; i < static_cast<std::size_t>(NR); ++i) acc -= st_.theta[i] * u_[i - 1];
    for (std::size_t j = 0; j < static_cast<std::size_t>(NS); ++j) acc -= st_.theta[NR + j] * y_[j];
    const S v = acc / st_.theta[0];
    S u;
    bool clipped = false;
    if (!is_finite(v)) [[unlikely]] {
      f |= Fault::non_finite_input;
      u = st_.output;
    } else {
      u = clamp(v, p.limits.lo, p.limits.hi);
      clipped = u != v;
    }
    if (clipped) f |= Fault::saturated;

    Vector& phi = phi_[k & mask];
    phi[0] = u;
    for (std::size_t i = 1; i < static_cast<std::size_t>(NR); ++i) phi[i] = u_[i - 1];
    for (std::size_t j = 0; j < static_cast<std::size_t>(NS); ++j) phi[NR + j] = y_[j];
    for (std::size_t i = nu - 1; i > 0; --i) u_[i] = u_[i - 1];
    u_[0] = u;

    // The reference model, aligned with y(k): r(k) is the preview given d samples ago.
    const S r_now = preview_[(k - d) & mask];
    preview_[k & mask] = r;
    const S ym = bm_ * r_now - a1 * ym_[0] - a2 * ym_[1];
    ym_[1] = ym_[0];
    ym_[0] = ym;

    if (st_.hold > 0) --st_.hold;
    if (clipped) st_.hold = std::max(st_.hold, p.delay + NR - 1);
    st_.model_output = ym;
    st_.reference = r;
    st_.output = u;
    faults_ = f;
    tick_ = k + 1;
    return u;
  }

  /// θ̂ = θ0, histories zero, u = clamp(0); the adaptation frozen for the first W samples.
  void reset() noexcept {
    st_ = State{};
    st_.theta = params_.theta0;
    st_.output = clamp(S(0), params_.limits.lo, params_.limits.hi);
    st_.hold = window_;
    for (auto& v : phi_) v.fill(S(0));
    preview_.fill(S(0));
    u_.fill(S(0));
    y_.fill(S(0));
    ym_ = {S(0), S(0)};
    tick_ = 0;
    faults_ = Fault::none;
  }

  /// Flags of the last step.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  /// h = d: the preview the controller needs (core/timing.hpp: p = required_preview(h, 0)).
  [[nodiscard]] int horizon() const noexcept { return params_.delay; }
  [[nodiscard]] const Vector& theta() const noexcept { return st_.theta; }
  [[nodiscard]] S output() const noexcept { return st_.output; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  /// W: samples an invalid measurement (and `reset`) freezes the adaptation for.
  [[nodiscard]] int freeze_window() const noexcept { return window_; }
  /// The measurement range in use (the given one capped at ±safe_magnitude).
  [[nodiscard]] const Limits<S>& measurement_range() const noexcept { return gate_.range(); }

 private:
  static constexpr std::size_t ring = std::bit_ceil(static_cast<std::size_t>(MaxDelay) + 1);
  static constexpr std::uint32_t mask = static_cast<std::uint32_t>(ring - 1);
  static constexpr std::size_t nu = NR > 1 ? static_cast<std::size_t>(NR - 1) : 1;  // u(k−1) … u(k−NR+1)
  static constexpr std::size_t ny = NS > 3 ? static_cast<std::size_t>(NS) : 3;      // y(k) … y(k−ny+1)

  ModelReferenceAdaptiveController(const Params& p, MeasurementGate<S> gate) noexcept
      : params_(p), gate_(gate), bm_(S(1) + p.model_a[0] + p.model_a[1]),
        window_(std::max(2, p.delay + std::max(NR, NS) - 1) + 1) {
    reset();
  }

  Params params_;
  MeasurementGate<S> gate_;
  S bm_;
  int window_;
  State st_{};
  std::array<Vector, ring> phi_{};
  std::array<S, ring> preview_{};
  std::array<S, nu> u_{};
  std::array<S, ny> y_{};
  std::array<S, 2> ym_{};
  std::uint32_t tick_ = 0;
  Fault faults_ = Fault::none;
};

}  // namespace magctl
