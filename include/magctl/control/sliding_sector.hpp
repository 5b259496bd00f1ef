#pragma once
/// \file control/sliding_sector.hpp
/// Sliding-sector control: a continuous variable-structure law. Instead of forcing the error
/// state onto a hyperplane σ = 0 with a switching term (and chattering about it), the law
/// defines a *sector* |σ| ≤ δ(x̃) around the hyperplane inside which the plain linear law —
/// here the equivalent control alone — already makes a Lyapunov function V = x̃ᵀ P x̃ of the
/// error state fall, and outside which it adds the smallest correction that makes V fall by the
/// same margin. The correction is zero on the sector's boundary: the command is continuous.
///
/// Sources: K.-K. Shyu et al., "A modified variable structure controller", Automatica 28(6),
/// 1992 (as the thesis cites it, §6 ref. 2, "an SMC with sliding sectors"); K. Furuta and
/// Y. Pan, "Variable structure control with sliding sector", Automatica 36(2), 2000 (the sector
/// as the set where a P-norm of the state decreases without switching, in continuous and
/// discrete time). The error system, the sector and the correction below are derived here for
/// the loop of the other sliding-mode laws (docs/control.md, "Sliding-sector control").
///
/// ## The error system
/// The command is U(k) = Ueq(k) − v(k)/d, with Ueq the equivalent control of
/// control/equivalent_control.hpp (d = D and horizon h = 0 for D ≠ 0; d = C A^(ρ−1) B and
/// h = ρ for D = 0). With x̂ = x the model's output is y(k + h) = r(k + h) − v(k), so the error
/// the command produces is exactly
///
///     e(k + h) = v(k):   v is the error the law asks for, and v = 0 is pure equivalent control.
///
/// The error state is the memory the law keeps of past errors (a `SlidingSurface<S, 1>` with
/// the integral, whose state is ∫e and the last e):
///
///     x̃(k) = [I(k−1), e(k−1)]ᵀ,    I(k) = I(k−1) + w₁ e(k−1) + w₀ e(k)
///     x̃(k+1) = Φ x̃(k) + Γ v(k),    Φ = [1 w₁; 0 0],   Γ = [w₀; 1]
///
/// with (w₀, w₁) = (T/2, T/2) for the trapezoid (default) and (T, 0) for the rectangle.
/// Only ι = I(k−1) + w₁ e(k−1) (the integral as it stands before e(k) is added) reaches the
/// future: Φ x̃ = [ι, 0]ᵀ.
///
/// With h ≥ 1 the errors of the last h commands are still on their way when v(k) is chosen; the
/// law predicts them from the model (a Smith predictor on the error system) and applies the
/// sector law to the predicted state:
///
///     x̃ₚ(k) = Φ^h x̃(k) + Σ_{j<h} Φ^(h−1−j) Γ v_a(k−h+j),   v(k) = v_sector(x̃ₚ(k))
///
/// where v_a(i) = d (Ueq(i) − u(i)) is the v the command u(i) actually applied (after the
/// limiter) asked for. With h = 0, x̃ₚ = x̃. Below, x̃ stands for x̃ₚ.
///
/// ## The Lyapunov function
/// P is the stabilising solution of the discrete algebraic Riccati equation of the error system
/// with weights Q = diag(λ², q_e) on x̃ and 1 on v = e(k):
///
///     P = Q + Φᵀ P Φ − Φᵀ P Γ (ΓᵀPΓ + 1)⁻¹ Γᵀ P Φ
///
/// solved once by `make` (structure-preserving doubling, in double). Then for v = 0
///
///     ΔV₀(x̃) = x̃ᵀ(ΦᵀPΦ − P) x̃ = σ(x̃)² − x̃ᵀQx̃,   σ(x̃) = ΓᵀPΦ x̃ / √(h + 1) = β ι / √(h + 1)
///
/// with h = ΓᵀPΓ and β = (ΓᵀP)₁ = w₀ p₁₁ + p₂₁: σ = 0 is the hyperplane ι = 0.
///
/// ## The sector and the law
/// With R = γ Q (0 < γ ≤ 1, `decrease`), the sliding sector is the set where pure equivalent
/// control makes V fall by at least x̃ᵀRx̃:
///
///     Σ = { x̃ : ΔV₀(x̃) ≤ −x̃ᵀRx̃ } = { x̃ : |σ(x̃)| ≤ δ(x̃) },   δ(x̃) = √((1 − γ) x̃ᵀQx̃)
///
///     inside Σ:   v = 0                                    (U = Ueq, linear in r and x̂)
///     outside:    v = −sgn(g) c / (|g| + √(g² − h c)),     g = β ι,  c = ΔV₀ + x̃ᵀRx̃ > 0
///
/// v outside is the root of smaller magnitude of ΔV(v) = ΔV₀ + 2 g v + h v² = −x̃ᵀRx̃, so on
/// the nominal model V(k+1) − V(k) ≤ −γ x̃ᵀQx̃ at every sample, inside and outside, and v → 0
/// as c → 0 on the boundary. The root exists everywhere: g² − h c = σ²·1 + h δ² ≥ 0 (from the
/// Riccati equation). Written without the cancelling terms, c = γ λ² I² + (γ q_e − b) e² + 2 a ι e
/// with a = w₁ p₁₁ − p₁₂, b = [−w₁ 1] P [−w₁ 1]ᵀ (all computed once).
/// v is homogeneous of degree 1 in x̃; the step evaluates it on x̃/s, s = |e| + |I|/T, and
/// scales back, so no square overflows. γ = 1 shrinks Σ to the hyperplane ι = 0; a smaller γ
/// widens it (less correction, slower decrease). On e = 0 the law is v = −k_I I with
/// k_I = γλ²/(β + √(β² − hγλ²)): integral action, which removes a constant disturbance.
/// The Riccati law itself would be v = −(β/(h + 1)) ι (`design().lq_gain`; at 4 kHz, q_e = 1:
/// 207, 650, 3753 1/s for λ = 300, 10³, 10⁴; k_I = 1069 1/s at the defaults λ = 10⁴, γ = 0.5).
///
/// | symbol | size | meaning                                                  | rule            |
/// |--------|------|----------------------------------------------------------|-----------------|
/// | λ      | 1    | weight of ∫e, 1/s: sets the Riccati law's gain (below)  | λ > 0, λ² finite |
/// | q_e    | 1    | weight of e(k−1)² (that of e(k)² is 1)                   | q_e > 0         |
/// | γ      | 1    | decrease R = γ Q                                          | 0 < γ ≤ 1       |
/// | T      | 1    | sample time, s (must be the model's)                     | T > 0           |
/// | x̃      | 2    | error state [∫e, e] (the surface's state)                |                 |
/// | P, Q   | 2×2  | Lyapunov matrix (Riccati), state weight                  | P, its derived values ≤ safe_magnitude |
/// | x̂      | N    | the observer's estimate x̂(k|k−1) (from the context)      |                 |
///
/// Inputs (`LawContext`): r(k + h), e(k−1) when valid, x̂(k|k−1), u(k−1) as applied, whether
/// to integrate. Output: U(k), unlimited (the controller limits it). State: the surface's ∫e and
/// e(k−1), and the last h applied v (a ring of capacity N, since h ≤ N); logged: v, Ueq, the
/// predicted state. Feedthrough: none from y(k) (U(k) uses e(k−1) and x̂(k|k−1)), so no
/// algebraic loop with D ≠ 0.
///
/// `step` is O(N) (Ueq, and the h-step prediction) + one sqrt and two divisions, `noexcept`,
/// allocation-free (fixed-size 2×2 design, no Eigen temporaries of run-time size); `make`
/// validates every parameter. Models `ControlLaw`.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

template <Scalar S>
struct SlidingSectorParams {
  S lambda = S(10000);      ///< λ > 0, 1/s: Q = diag(λ², q_e), sets the integral loop's bandwidth (`design().lq_gain`)
  S error_weight = S(1);    ///< q_e > 0: weight of e(k−1)² against 1 on e(k)²
  S decrease = S(0.5);      ///< γ ∈ (0, 1]: V falls by at least γ x̃ᵀQx̃ per sample (nominal model)
  Integration integration = Integration::trapezoid;  ///< how ∫e is formed (sets w₀, w₁)
  S sample_time = S(0.00025);                        ///< T > 0, s; must equal the model's
};

/// What `make` derived from the parameters (read-only, for logging and checks).
template <Scalar S>
struct SlidingSectorDesign {
  Mat<S, 2, 2> P;    ///< Riccati solution: V = x̃ᵀ P x̃
  Mat<S, 2, 2> Q;    ///< diag(λ², q_e)
  S w_now = S(0);    ///< w₀: weight of e(k) in I(k)
  S w_prev = S(0);   ///< w₁: weight of e(k−1) in I(k)
  S h = S(0);        ///< ΓᵀPΓ
  S beta = S(0);     ///< (ΓᵀP)₁: g = β ι
  S integral_gain = S(0);  ///< k_I: v = −k_I I on e = 0
  S lq_gain = S(0);        ///< β/(h + 1): the Riccati law v = −(β/(h + 1)) ι, 1/s
};

/// U(k) = Ueq(k) − v(k)/d with the sliding-sector correction v (see the file comment).
template <Scalar S, int N>
class SlidingSectorLaw {
 public:
  using scalar_type = S;
  static constexpr int state_dim = N;
  static constexpr bool needs_current_estimate = false;
  using Model = DiscreteStateSpace<S, N, 1, 1>;
  using Params = SlidingSectorParams<S>;
  using Design = SlidingSectorDesign<S>;
  using Surface = SlidingSurface<S, 1>;

  /// Validates the parameters against the model and derives P; errors name the parameter.
  [[nodiscard]] static Result<SlidingSectorLaw> make(const Model& model, const Params& p) noexcept {
    constexpr const char* who = "SlidingSectorLaw";
    constexpr S cap = safe_magnitude<S>();
    if (!is_finite(p.lambda) || !(p.lambda > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": lambda = ", p.lambda, " must be finite and > 0");
    if (!(p.lambda * p.lambda <= cap) || !(double(p.lambda) * double(p.lambda) <= double(cap)))
      return make_error(ErrorCode::invalid_argument, who, ": lambda = ", p.lambda, " gives a weight lambda^2 beyond ",
                        cap, ": V would overflow with any error");
    if (!is_finite(p.error_weight) || !(p.error_weight > S(0)) || !(p.error_weight <= cap))
      return make_error(ErrorCode::invalid_argument, who, ": error_weight = ", p.error_weight,
                        " must be finite, > 0 and <= ", cap);
    if (!is_finite(p.decrease) || !(p.decrease > S(0)) || !(p.decrease <= S(1)))
      return make_error(ErrorCode::invalid_argument, who, ": decrease = ", p.decrease,
                        " must be in (0, 1] (R = decrease * Q must not exceed Q)");
    if (p.integration != Integration::trapezoid && p.integration != Integration::rectangle)
      return make_error(ErrorCode::invalid_argument, who, ": integration is not a known rule");
    if (!is_finite(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", p.sample_time,
                        " must be finite and > 0");
    MAGCTL_TRY(detail::same_sample_time(who, "sample_time", p.sample_time, model.sample_time()));
    auto eq = EquivalentControl<S, N>::make(model);
    if (!eq) return eq.error();
    if (eq->horizon() > capacity<N>)  // cannot happen: ρ ≤ N
      return make_error(ErrorCode::invalid_argument, who, ": horizon h = ", eq->horizon(), " exceeds N");

    auto design = derive(p);
    if (!design) return design.error();
    typename Surface::Params sp;
    sp.lambda = design->lq_gain;
    sp.integral = true;
    sp.derivative_time_constant = S(0);
    sp.integration = p.integration;
    sp.sample_time = p.sample_time;
    auto surface = Surface::make(sp);
    if (!surface) return surface.error();
    return SlidingSectorLaw(p, *design, *eq, *surface, model.sample_time());
  }

  /// Requested command for this sample. The caller (`ObserverController`) has checked the
  /// error: `ctx.error` is finite when `ctx.error_valid`.
  [[gnu::always_inline]] S step(const LawContext<S, N>& ctx) noexcept {
    if (ctx.error_valid) surface_.update_finite(ctx.error, ctx.integrate);
    const S ueq = eq_.compute(ctx.reference, ctx.estimate);
    S I = surface_.integral(), e = surface_.error();
    if (h_ > 0) {
      // The v the applied u(k−1) asked for; its error arrives h samples from now. Unclipped,
      // that is the v requested (exactly: d (Ueq − u) would cancel digits in float).
      head_ = head_ + 1 == h_ ? 0 : head_ + 1;
      pending_[std::size_t(head_)] = ctx.previous_command == request_ ? v_ : k_.d * (ueq_ - ctx.previous_command);
      for (int j = 1; j <= h_; ++j) {  // oldest first
        const int i = head_ + j < h_ ? head_ + j : head_ + j - h_;
        const S vj = pending_[std::size_t(i)];
        I += k_.w_prev * e + k_.w_now * vj;
        e = vj;
      }
    }
    const S v = correction(I, e);
    pred_ = {I, e};
    ueq_ = ueq;
    v_ = v;
    request_ = ueq + k_.neg_inv_d * v;
    return request_;
  }

  /// The correction v(x̃) for x̃ = [integral, error] (0 inside the sector).
  [[nodiscard]] S correction(S integral, S error) const noexcept {
    const S s = std::abs(error) + std::abs(integral) * k_.inv_t;
    if (!(s > S(0)) || !is_finite(s)) return S(0);  // at the origin, or a state no sample can reach
    const S inv = S(1) / s;
    const S xi = integral * inv, xe = error * inv;
    const S iota = xi + k_.w_prev * xe;
    const S c = k_.c_ii * xi * xi + k_.c_ee * xe * xe + k_.c_ie * iota * xe;
    if (!(c > S(0))) return S(0);  // inside the sector: pure equivalent control
    const S g = k_.beta * iota;
    const S disc = std::max(g * g - k_.h * c, S(0));
    const S den = std::abs(g) + std::sqrt(disc);
    if (!(den > S(0))) return S(0);
    const S mag = s * (c / den);
    return g < S(0) ? mag : -mag;
  }

  /// True if x̃ = [integral, error] lies in the sector (where `correction` is 0).
  [[nodiscard]] bool in_sector(S integral, S error) const noexcept { return correction(integral, error) == S(0); }

  /// V(x̃) = x̃ᵀ P x̃.
  [[nodiscard]] S lyapunov(S integral, S error) const noexcept {
    const auto& P = d_.P;
    return P(0, 0) * integral * integral + S(2) * P(0, 1) * integral * error + P(1, 1) * error * error;
  }

  void reset() noexcept {
    surface_.reset();
    ueq_ = S(0);
    v_ = S(0);
    request_ = S(0);
    pending_.fill(S(0));
    head_ = 0;
    pred_ = {S(0), S(0)};
  }

  /// Bounds ∫e by what errors up to `error_span` can need (`SlidingSurface::bound_integral`:
  /// |∫e| ≤ span / (β/(h + 1)), the integral the Riccati law would answer with the whole span).
  /// `ObserverController::make` calls it with its measurement range's width.
  void bound_states(S error_span, S /*command_span*/) noexcept {
    if (error_span > S(0)) (void)surface_.bound_integral(error_span);
  }

  [[nodiscard]] int horizon() const noexcept { return eq_.horizon(); }
  /// T of the model the law was made for (seconds).
  [[nodiscard]] S sample_time() const noexcept { return sample_time_; }
  [[nodiscard]] const Surface& surface() const noexcept { return surface_; }
  [[nodiscard]] const EquivalentControl<S, N>& equivalent_control() const noexcept { return eq_; }
  [[nodiscard]] const Design& design() const noexcept { return d_; }
  [[nodiscard]] const Params& params() const noexcept { return p_; }
  /// Ueq of the last step.
  [[nodiscard]] S last_equivalent_control() const noexcept { return ueq_; }
  /// v of the last step: the error the command asks for (0 inside the sector).
  [[nodiscard]] S last_correction() const noexcept { return v_; }
  /// The state the last v was computed for: [∫e, e], predicted h samples ahead (x̃ itself for h = 0).
  [[nodiscard]] const std::array<S, 2>& predicted_state() const noexcept { return pred_; }

 private:
  struct Coeffs {
    S inv_t, w_prev, w_now, c_ii, c_ee, c_ie, beta, h, neg_inv_d, d;
  };

  SlidingSectorLaw(const Params& p, const Design& d, const EquivalentControl<S, N>& eq, const Surface& s,
                   S sample_time) noexcept
      : p_(p), d_(d), eq_(eq), surface_(s), sample_time_(sample_time), h_(eq.horizon()) {
    const S w = d.w_prev;
    const S a = w * d.P(0, 0) - d.P(0, 1);
    const S b = w * w * d.P(0, 0) - S(2) * w * d.P(0, 1) + d.P(1, 1);
    k_.inv_t = S(1) / p.sample_time;
    k_.w_prev = w;
    k_.w_now = d.w_now;
    k_.c_ii = p.decrease * d.Q(0, 0);
    k_.c_ee = p.decrease * d.Q(1, 1) - b;
    k_.c_ie = S(2) * a;
    k_.beta = d.beta;
    k_.h = d.h;
    k_.neg_inv_d = S(-1) / eq.input_gain();
    k_.d = eq.input_gain();
  }

  /// P by structure-preserving doubling (Chu, Fan & Lin 2005) in double, and the values the
  /// step uses; refuses a P that is not finite or beyond safe_magnitude (named by λ, q_e).
  [[nodiscard]] static Result<Design> derive(const Params& p) noexcept {
    const double T = double(p.sample_time);
    const bool trap = p.integration == Integration::trapezoid;
    const double w0 = trap ? T / 2 : T, w1 = trap ? T / 2 : 0.0;
    Mat<double, 2, 2> phi;
    phi << 1, w1, 0, 0;
    Vec<double, 2> gam(w0, 1.0);
    Mat<double, 2, 2> q = Mat<double, 2, 2>::Zero();
    q(0, 0) = double(p.lambda) * double(p.lambda);
    q(1, 1) = double(p.error_weight);
    // A₀ = Φ, G₀ = Γ Γᵀ (weight 1 on v), H₀ = Q;  W = I + G H,
    // A' = A W⁻¹ A,  G' = G + A W⁻¹ G Aᵀ,  H' = H + Aᵀ H W⁻¹ A;  H → P (quadratically).
    Mat<double, 2, 2> A = phi, G = gam * gam.transpose(), H = q;
    const Mat<double, 2, 2> I2 = Mat<double, 2, 2>::Identity();
    bool converged = false;
    for (int it = 0; it < 200 && !converged; ++it) {
      const Mat<double, 2, 2> W = I2 + G * H;
      const double det = W(0, 0) * W(1, 1) - W(0, 1) * W(1, 0);
      if (!(std::abs(det) > 0) || !std::isfinite(det)) break;
      Mat<double, 2, 2> Wi;
      Wi << W(1, 1) / det, -W(0, 1) / det, -W(1, 0) / det, W(0, 0) / det;
      const Mat<double, 2, 2> WiA = Wi * A;
      const Mat<double, 2, 2> Hn = H + A.transpose() * H * WiA;
      const Mat<double, 2, 2> Gn = G + A * Wi * G * A.transpose();
      const Mat<double, 2, 2> An = A * WiA;
      converged = (Hn - H).cwiseAbs().maxCoeff() <= 1e-15 * Hn.cwiseAbs().maxCoeff();
      A = An;
      G = Gn;
      H = 0.5 * (Hn + Hn.transpose());
      if (!H.allFinite()) break;
    }
    const double cap = double(safe_magnitude<S>());
    if (!converged || !H.allFinite() || !(H.cwiseAbs().maxCoeff() <= cap))
      return make_error(ErrorCode::invalid_argument, "SlidingSectorLaw: lambda = ", p.lambda, " and error_weight = ",
                        p.error_weight, " with sample_time = ", p.sample_time,
                        " give no finite Lyapunov matrix P within ", S(cap), " (Riccati equation)");
    const double h = gam.dot(H * gam);
    const double beta = w0 * H(0, 0) + H(1, 0);
    const double gl = double(p.decrease) * q(0, 0);
    const double ki = gl / (beta + std::sqrt(std::max(beta * beta - h * gl, 0.0)));
    const double lq = beta / (h + 1);
    if (!(h <= cap) || !(beta <= cap) || !(beta > 0) || !(lq > 0) || !(lq <= cap) ||
        !(double(S(lq)) > 0) || !(beta * beta <= cap))
      return make_error(ErrorCode::invalid_argument, "SlidingSectorLaw: lambda = ", p.lambda, " and error_weight = ",
                        p.error_weight, " with sample_time = ", p.sample_time, " give a derived gain beyond ", S(cap),
                        " or below the scalar's range");
    Design d;
    d.P = H.cast<S>();
    d.Q = q.cast<S>();
    d.w_now = S(w0);
    d.w_prev = S(w1);
    d.h = S(h);
    d.beta = S(beta);
    d.integral_gain = S(ki);
    d.lq_gain = S(lq);
    return d;
  }

  Params p_;
  Design d_;
  Coeffs k_{};
  EquivalentControl<S, N> eq_;
  // state
  Surface surface_;
  S sample_time_;
  int h_;
  S ueq_ = S(0);
  S v_ = S(0);
  S request_ = S(0);
  std::array<S, std::size_t(capacity<N>)> pending_{};  // the last h applied v (a ring)
  int head_ = 0;
  std::array<S, 2> pred_{};
};

/// Parameters of the sliding-sector law (an alias in the style of the other laws).
template <Scalar S>
using SlidingSectorLawParams = SlidingSectorParams<S>;

}  // namespace magctl
