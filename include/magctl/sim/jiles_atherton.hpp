#pragma once
/// \file sim/jiles_atherton.hpp
/// A magnetostrictive (Terfenol-D) actuator as a simulated `Plant`: command volts in, rod
/// displacement in µm out. Coil lag → Jiles–Atherton magnetisation → quadratic
/// magnetostriction → second-order mechanics.
///
/// Per sample period T, with u(k) held over [kT, (k+1)T):
///
///  1. Coil (first-order current lag τ on the commanded field; τ = 0: no lag), exact for a
///     held input:
///
///         H_c(k) = H_bias + g_v u(k),   H((k+1)T) = H_c + (H(kT) − H_c) e^{−T/τ}
///
///     Within one period H moves monotonically from H(kT) to H((k+1)T), so δ = sign(dH) is
///     constant in the period, and the rate-independent magnetisation below is integrated along
///     H over that interval.
///  2. Magnetisation, the Jiles–Atherton model (Jiles & Atherton, "Theory of ferromagnetic
///     hysteresis", J. Magn. Magn. Mater. 61, 1986) in the form of Dapino, Smith & Flatau
///     ("Structural magnetic strain model for magnetostrictive transducers", IEEE Trans. Magn.
///     36(3), 2000), with the effective coupling α̃ that includes the prestress:
///
///         H_e   = H + α̃ M
///         M_an  = M_s L(H_e/a),          L(x) = coth x − 1/x
///         dM_irr/dH = (M_an − M_irr) / (δ k − α̃ (M_an − M_irr)),   δ = sign(dH)
///         M     = c M_an + (1 − c) M_irr
///
///     Differentiating the last line (M_an depends on M through H_e) gives the total slope
///
///         dM/dH = [ (1 − c) dM_irr/dH + c M_an' ] / (1 − α̃ c M_an'),   M_an' = (M_s/a) L'(H_e/a)
///
///     State: M and M_irr. Guard (Jiles, Thoelke & Devine, IEEE Trans. Magn. 28(1), 1992):
///     dM_irr/dH = 0 whenever δ (M_an − M_irr) < 0 — just after a field reversal the
///     irreversible part does not move against the field; without it the loop shows
///     non-physical negative susceptibility. With the guard the denominator is
///     δ (k − α̃ |M_an − M_irr|), so it cannot vanish when α̃ ≤ 0 or k > 2 α̃ M_s (checked).
///     Integration: Heun (explicit RK2, second order) in H with `substeps` equal steps per
///     sample. Why Heun: the right-hand side is smooth except where the guard switches, so a
///     higher order buys little; it is explicit (no iteration, fixed cost), and the step in H
///     per substep is a fraction of a (a few hundred A/m at 50 Hz, 3 V), far inside its
///     stability range — an implicit method would pay a Newton solve per substep for nothing.
///     L and L' use the series x/3 − x³/45 + 2x⁵/945 − x⁷/4725 (and its derivative) for small
///     |x| (below 0.1 in double, 0.5 in float), where coth x − 1/x cancels.
///  3. Magnetostriction, quadratic in M (Sablik & Jiles, "Coupled magnetoelastic theory of
///     magnetic and magnetostrictive hysteresis", IEEE Trans. Magn. 29(4), 1993):
///
///         λ = (3/2)(λ_s / M_s²) M²,    y_s = 10⁶ ℓ (λ − λ_rest)  [µm]
///
///     λ_rest is the strain at u = 0 after the initial magnetisation from the demagnetised
///     state up to H_bias (reset() runs it), so the output is 0 at rest.
///  4. Mechanics: ÿ = ω_n² (y_s − y) − 2ζω_n ẏ (unity DC gain), discretised exactly for a
///     held input (2×2 matrix exponential in closed form, computed once in make()). The held
///     input over period k is the mean of y_s at its start and end (the trapezoid of the
///     strain's path, which is known at both ends). natural_frequency_hz = 0: no mechanics,
///     y = y_s.
///
/// | quantity        | meaning                                         | unit    |
/// |-----------------|-------------------------------------------------|---------|
/// | u               | amplifier command (input)                       | V       |
/// | y               | displacement from the rest point (output)       | µm      |
/// | H, H_bias, a, k | field, bias field, Langevin shape, pinning      | A/m     |
/// | M, M_irr, M_s   | magnetisation, irreversible part, saturation    | A/m     |
/// | c, α̃            | reversibility, effective coupling               | —       |
/// | λ, λ_s          | strain, saturation magnetostriction             | —       |
/// | g_v             | field per command volt                          | A/m/V   |
/// | τ, T            | coil time constant, sample time                 | s       |
/// | ℓ               | active rod length                               | m       |
///
/// Step convention: `step(u)` holds u for one period and returns y at the END of the period;
/// `output()` is the last returned value (0 after reset()). No direct feedthrough.
/// A non-finite u raises `Fault::non_finite_input` for that step and the last finite u is held;
/// the output stays finite. `step` is noexcept, heap-free and O(substeps): two Langevin
/// evaluations (one exp each) per substep. Substeps longer than h = a/2 in H make the
/// explicit step overshoot (|M| > M_s), so a period whose field moves further than
/// substeps · h takes ⌈|ΔH|/h⌉ steps instead, at most `max_substeps` (1024); and the commanded
/// field is clamped to ±max(512 h, 2|H_bias|) (±1.8 MA/m, ≈ ±220 V with the preset), raising
/// `Fault::saturated`. With the preset, 4 substeps cover a command change of 1.75 V per sample.
/// `reset()` costs a fixed 2000 Heun steps (the initial curve); it is not a per-sample function.
///
/// Keep |u| where H stays positive (above −H_bias/g_v ≈ −5 V with the preset): through H = 0
/// the strain folds into a "butterfly" (λ ∝ M²) and the actuator's gain changes sign.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <type_traits>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl::sim {

/// Parameters of `JilesAthertonActuator` (units as in the file comment). The defaults are the
/// starting values of Dapino, Smith & Flatau (2000) for the magnetic part and the thesis rig's
/// bias; the calibrated preset is `terfenol_actuator` (sim/presets/terfenol.hpp).
template <Scalar S>
struct JilesAthertonParams {
  S saturation_magnetisation = S(7.65e5);     ///< M_s [A/m], > 0
  S anhysteretic_shape = S(7012);             ///< a [A/m], > 0
  S pinning = S(3942);                        ///< k [A/m], > 0
  S reversibility = S(0.18);                  ///< c, in [0, 1]
  S coupling = S(-0.01);                      ///< α̃ (includes prestress; < 0 under compression)
  S saturation_magnetostriction = S(1005e-6); ///< λ_s, > 0
  S bias_field = S(39.8e3);                   ///< H_bias [A/m] (500 Oe magnet), finite
  S field_per_volt = S(7.7e3);                ///< g_v [A/m per V], finite, ≠ 0
  S coil_time_constant = S(0);                ///< τ = L/R [s], ≥ 0 (0: no lag)
  S rod_length = S(0.10);                     ///< ℓ [m], > 0
  S natural_frequency_hz = S(0);              ///< mechanics f_n [Hz], ≥ 0 (0: none)
  S damping_ratio = S(0.7);                   ///< ζ, > 0 (used when f_n > 0)
  S sample_time = S(0);                       ///< T [s], > 0
  int substeps = 4;                           ///< Heun steps per sample, 1..1024
};

namespace detail {

/// L(x) = coth x − 1/x and L'(x) = 1/x² − 1/sinh² x, with the series near 0.
template <Scalar S>
struct Langevin {
  S value, slope;
};

template <Scalar S>
[[nodiscard]] inline Langevin<S> langevin(S x) noexcept {
  constexpr S small = std::is_same_v<S, float> ? S(0.5) : S(0.1);
  const S ax = std::abs(x);
  if (ax < small) {
    const S x2 = x * x;
    const S value = x * (S(1) / S(3) + x2 * (S(-1) / S(45) + x2 * (S(2) / S(945) + x2 * (S(-1) / S(4725)))));
    const S slope = S(1) / S(3) + x2 * (S(-1) / S(15) + x2 * (S(2) / S(189) + x2 * (S(-7) / S(4725))));
    return {value, slope};
  }
  // coth|x| = (1 + e)/(1 − e) and 1/sinh²|x| = 4e/(1 − e)² with e = exp(−2|x|): one exp.
  const S e = std::exp(S(-2) * ax);
  const S inv = S(1) / (S(1) - e);
  const S coth = (S(1) + e) * inv;
  const S inv_x = S(1) / x;
  const S value = (x < S(0) ? -coth : coth) - inv_x;
  const S slope = inv_x * inv_x - S(4) * e * inv * inv;
  return {value, slope};
}

/// Closed-form ZOH of ÿ = ω² (v − y) − 2ζω ẏ: x(k+1) = Φ x(k) + Γ v(k), x = (y, ẏ).
/// e^{At} = e^{μt} [ C(t) I + S(t) (A − μI) ], μ = tr A / 2 = −ζω, d² = μ² − det A = ω²(ζ² − 1),
/// C = cosh(dt) and S = sinh(dt)/d (cos, sin for d² < 0; series for small |d|t);
/// Γ = A⁻¹(Φ − I)B = (I − Φ)(1, 0)ᵀ since A⁻¹B = −(1, 0)ᵀ.
struct SecondOrderZoh {
  double phi[2][2];
  double gamma[2];
};

[[nodiscard]] inline SecondOrderZoh second_order_zoh(double omega, double zeta, double t) noexcept {
  const double mu = -zeta * omega;
  const double d2 = omega * omega * (zeta * zeta - 1.0);
  const double z = d2 * t * t;  // (d t)², signed
  double c = 0, s = 0;
  if (std::abs(z) < 1e-6) {
    c = 1.0 + z / 2.0 + z * z / 24.0;
    s = t * (1.0 + z / 6.0 + z * z / 120.0);
  } else if (d2 > 0) {
    const double d = std::sqrt(d2);
    c = std::cosh(d * t);
    s = std::sinh(d * t) / d;
  } else {
    const double d = std::sqrt(-d2);
    c = std::cos(d * t);
    s = std::sin(d * t) / d;
  }
  const double e = std::exp(mu * t);
  // A − μI = [[−μ, 1], [−ω², −2ζω − μ]] = [[ζω, 1], [−ω², −ζω]].
  SecondOrderZoh z_out{};
  z_out.phi[0][0] = e * (c + s * zeta * omega);
  z_out.phi[0][1] = e * s;
  z_out.phi[1][0] = e * s * (-omega * omega);
  z_out.phi[1][1] = e * (c - s * zeta * omega);
  z_out.gamma[0] = 1.0 - z_out.phi[0][0];
  z_out.gamma[1] = -z_out.phi[1][0];
  return z_out;
}

}  // namespace detail

/// The state of a `JilesAthertonActuator`, visible for logging; `reset` restores it.
template <Scalar S>
struct JilesAthertonState {
  S field = 0;              ///< H [A/m] at the end of the last period
  S magnetisation = 0;      ///< M [A/m]
  S irreversible = 0;       ///< M_irr [A/m]
  S static_output = 0;      ///< y_s [µm], the strain's displacement before the mechanics
  S position = 0;           ///< y [µm]
  S velocity = 0;           ///< ẏ [µm/s]
  S u_held = 0;             ///< the last finite command [V]
};

template <Scalar S>
class JilesAthertonActuator {
 public:
  using scalar_type = S;
  using Params = JilesAthertonParams<S>;
  using State = JilesAthertonState<S>;
  /// The most Heun steps one sample takes (large field jumps, see `step`).
  static constexpr int max_substeps = 1024;

  /// Validates every parameter (Error names it and the rule) and starts at rest (reset()).
  [[nodiscard]] static Result<JilesAthertonActuator> make(const Params& p) noexcept {
    constexpr std::string_view who = "JilesAthertonActuator";
    const auto positive = [&](std::string_view name, S v) -> Status {
      if (!is_finite(v)) return make_error(ErrorCode::non_finite, who, ": ", name, " = ", v, " must be finite");
      if (!(v > S(0))) return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v, " must be > 0");
      return {};
    };
    const auto finite = [&](std::string_view name, S v) -> Status {
      if (!is_finite(v)) return make_error(ErrorCode::non_finite, who, ": ", name, " = ", v, " must be finite");
      return {};
    };
    MAGCTL_TRY(positive("saturation_magnetisation", p.saturation_magnetisation));
    MAGCTL_TRY(positive("anhysteretic_shape", p.anhysteretic_shape));
    MAGCTL_TRY(positive("pinning", p.pinning));
    MAGCTL_TRY(finite("reversibility", p.reversibility));
    if (p.reversibility < S(0) || p.reversibility > S(1))
      return make_error(ErrorCode::invalid_argument, who, ": reversibility = ", p.reversibility, " must be in [0, 1]");
    MAGCTL_TRY(finite("coupling", p.coupling));
    const double ms = p.saturation_magnetisation;
    if (p.coupling > S(0) && !(double(p.pinning) > 2.0 * double(p.coupling) * ms))
      return make_error(ErrorCode::invalid_argument, who, ": coupling = ", p.coupling, " > 0 needs pinning = ",
                        p.pinning, " > 2 coupling saturation_magnetisation = ", 2.0 * double(p.coupling) * ms,
                        " (dM_irr/dH would divide by zero)");
    if (p.coupling > S(0) &&
        !(double(p.coupling) * double(p.reversibility) * ms / (3.0 * double(p.anhysteretic_shape)) < 1.0))
      return make_error(ErrorCode::invalid_argument, who, ": coupling = ", p.coupling,
                        " > 0 needs coupling reversibility saturation_magnetisation / (3 anhysteretic_shape) < 1 "
                        "(the total slope dM/dH would be unbounded)");
    MAGCTL_TRY(positive("saturation_magnetostriction", p.saturation_magnetostriction));
    MAGCTL_TRY(finite("bias_field", p.bias_field));
    MAGCTL_TRY(finite("field_per_volt", p.field_per_volt));
    if (p.field_per_volt == S(0))
      return make_error(ErrorCode::invalid_argument, who, ": field_per_volt = 0: the command would do nothing");
    MAGCTL_TRY(finite("coil_time_constant", p.coil_time_constant));
    if (p.coil_time_constant < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": coil_time_constant = ", p.coil_time_constant,
                        " must be >= 0");
    MAGCTL_TRY(positive("rod_length", p.rod_length));
    MAGCTL_TRY(finite("natural_frequency_hz", p.natural_frequency_hz));
    if (p.natural_frequency_hz < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": natural_frequency_hz = ", p.natural_frequency_hz,
                        " must be >= 0 (0: no mechanics)");
    if (p.natural_frequency_hz > S(0)) MAGCTL_TRY(positive("damping_ratio", p.damping_ratio));
    MAGCTL_TRY(positive("sample_time", p.sample_time));
    if (p.substeps < 1 || p.substeps > 1024)
      return make_error(ErrorCode::invalid_argument, who, ": substeps = ", p.substeps, " must be in 1..1024");

    JilesAthertonActuator plant;
    plant.params_ = p;
    const double t = p.sample_time;
    plant.coil_decay_ = p.coil_time_constant > S(0) ? S(std::exp(-t / double(p.coil_time_constant))) : S(0);
    plant.um_per_m2_ = S(1e6 * double(p.rod_length) * 1.5 * double(p.saturation_magnetostriction) / (ms * ms));
    // The strain is um_per_m2 M², M ≤ M_s: M_s² must be finite in S, and the coefficient must
    // not underflow (M_s = 1e308 would give a plant that never moves).
    const S ms2 = p.saturation_magnetisation * p.saturation_magnetisation;
    if (!is_finite(ms2) || !is_finite(plant.um_per_m2_) || !(plant.um_per_m2_ >= std::numeric_limits<S>::min()))
      return make_error(ErrorCode::invalid_argument, who, ": saturation_magnetisation = ", p.saturation_magnetisation,
                        " with saturation_magnetostriction = ", p.saturation_magnetostriction, " and rod_length = ",
                        p.rod_length, " gives M_s^2 = ", ms2, " and a strain per M^2 of ", plant.um_per_m2_,
                        " um: M_s^2 must be finite and the strain coefficient a normal number");
    plant.inv_a_ = S(1) / p.anhysteretic_shape;
    plant.ms_over_a_ = p.saturation_magnetisation / p.anhysteretic_shape;
    plant.h_step_ = p.anhysteretic_shape / S(2);
    plant.field_limit_ = std::max(S(max_substeps / 2) * plant.h_step_, S(2) * std::abs(p.bias_field));
    plant.mechanics_ = p.natural_frequency_hz > S(0);
    if (plant.mechanics_) {
      const auto z = detail::second_order_zoh(2.0 * 3.14159265358979323846 * double(p.natural_frequency_hz),
                                              double(p.damping_ratio), t);
      if (!(std::isfinite(z.phi[0][0]) && std::isfinite(z.phi[0][1]) && std::isfinite(z.phi[1][0]) &&
            std::isfinite(z.phi[1][1])))
        return make_error(ErrorCode::non_finite, who, ": the mechanics' transition matrix overflows (f_n = ",
                          p.natural_frequency_hz, " Hz, T = ", p.sample_time, " s)");
      for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 2; ++j) plant.phi_[i][j] = S(z.phi[i][j]);
        plant.gamma_[i] = S(z.gamma[i]);
      }
    }
    plant.reset();
    return plant;
  }

  /// Holds u for one period; returns y [µm] at its end.
  S step(S u) noexcept {
    faults_ = Fault::none;
    if (is_finite(u)) {
      state_.u_held = u;
    } else {
      faults_ = Fault::non_finite_input;
      u = state_.u_held;
    }
    S h_cmd = params_.bias_field + params_.field_per_volt * u;
    if (!(std::abs(h_cmd) <= field_limit_)) {
      h_cmd = h_cmd > S(0) ? field_limit_ : -field_limit_;
      faults_ |= Fault::saturated;
    }
    const S h0 = state_.field;
    const S h1 = h_cmd + (h0 - h_cmd) * coil_decay_;
    // More substeps when the field jumps further than substeps · h_step_ in one period (an
    // explicit step much longer than a or k overshoots: |M| > M_s); at most max_substeps.
    const S jumps = std::abs(h1 - h0) / h_step_;
    const int n = jumps > S(params_.substeps)
                      ? (jumps < S(max_substeps) ? static_cast<int>(std::ceil(jumps)) : max_substeps)
                      : params_.substeps;
    integrate(h0, h1, n);
    state_.field = h1;
    const S ys_prev = state_.static_output;
    const S ys = static_displacement(state_.magnetisation);
    state_.static_output = ys;
    if (mechanics_) {
      const S v = S(0.5) * (ys_prev + ys);
      const S y = phi_[0][0] * state_.position + phi_[0][1] * state_.velocity + gamma_[0] * v;
      const S w = phi_[1][0] * state_.position + phi_[1][1] * state_.velocity + gamma_[1] * v;
      state_.position = y;
      state_.velocity = w;
    } else {
      state_.position = ys;
    }
    return state_.position;
  }

  /// The demagnetised rod, magnetised along the initial curve up to H_bias (2000 Heun steps),
  /// then u = 0: output() = 0, the mechanics at rest.
  void reset() noexcept {
    state_ = State{};
    faults_ = Fault::none;
    if (params_.bias_field != S(0)) integrate(S(0), params_.bias_field, 2000);
    state_.field = params_.bias_field;
    m_rest_ = state_.magnetisation;
    state_.static_output = S(0);
    state_.position = S(0);
    state_.velocity = S(0);
  }

  [[nodiscard]] S output() const noexcept { return state_.position; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] S field() const noexcept { return state_.field; }                ///< H [A/m]
  [[nodiscard]] S magnetisation() const noexcept { return state_.magnetisation; }  ///< M [A/m]
  [[nodiscard]] S irreversible_magnetisation() const noexcept { return state_.irreversible; }
  /// λ = (3/2)(λ_s/M_s²) M², the absolute strain (not relative to the rest point).
  [[nodiscard]] S strain() const noexcept {
    const S m = state_.magnetisation / params_.saturation_magnetisation;
    return S(1.5) * params_.saturation_magnetostriction * m * m;
  }
  /// The strain's displacement y_s [µm] before the mechanics (= output() without mechanics).
  [[nodiscard]] S static_output() const noexcept { return state_.static_output; }
  [[nodiscard]] const State& state() const noexcept { return state_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

  /// The anhysteretic magnetisation M_s L(x) for an effective field H_e [A/m] (for tests, plots).
  [[nodiscard]] S anhysteretic(S effective_field) const noexcept {
    return params_.saturation_magnetisation * detail::langevin(effective_field * inv_a_).value;
  }

 private:
  JilesAthertonActuator() = default;

  struct Slopes {
    S m, irr;
  };

  [[nodiscard]] S static_displacement(S m) const noexcept { return um_per_m2_ * (m - m_rest_) * (m + m_rest_); }

  [[nodiscard]] Slopes slopes(S h, S m, S m_irr, S delta) const noexcept {
    const S c = params_.reversibility;
    const S alpha = params_.coupling;
    const auto l = detail::langevin((h + alpha * m) * inv_a_);
    const S m_an = params_.saturation_magnetisation * l.value;
    const S dm_an = ms_over_a_ * l.slope;  // dM_an/dH_e
    const S diff = m_an - m_irr;
    S d_irr = S(0);
    if (delta * diff > S(0)) d_irr = diff / (delta * params_.pinning - alpha * diff);
    const S dm = ((S(1) - c) * d_irr + c * dm_an) / (S(1) - alpha * c * dm_an);
    return {dm, d_irr};
  }

  /// Heun along H from h0 to h1 in n equal steps (H monotone over the interval).
  void integrate(S h0, S h1, int n) noexcept {
    if (h1 == h0) return;
    const S delta = h1 > h0 ? S(1) : S(-1);
    const S dh = (h1 - h0) / S(n);
    S m = state_.magnetisation;
    S m_irr = state_.irreversible;
    for (int i = 0; i < n; ++i) {
      const S h = h0 + dh * S(i);
      const Slopes k1 = slopes(h, m, m_irr, delta);
      const S m_p = m + dh * k1.m;
      const S irr_p = m_irr + dh * k1.irr;
      const Slopes k2 = slopes(h + dh, m_p, irr_p, delta);
      m += S(0.5) * dh * (k1.m + k2.m);
      m_irr += S(0.5) * dh * (k1.irr + k2.irr);
    }
    state_.magnetisation = m;
    state_.irreversible = m_irr;
  }

  Params params_{};
  S coil_decay_ = 0;
  S um_per_m2_ = 0;
  S inv_a_ = 0;
  S ms_over_a_ = 0;
  S m_rest_ = 0;
  S h_step_ = 1;       ///< the longest H step a substep takes before more are added: a/2
  S field_limit_ = 0;  ///< |H_c| is clamped here (Fault::saturated): max(512 h_step_, 2|H_bias|)
  bool mechanics_ = false;
  S phi_[2][2] = {{0, 0}, {0, 0}};
  S gamma_[2] = {0, 0};
  State state_{};
  Fault faults_ = Fault::none;
};

}  // namespace magctl::sim
