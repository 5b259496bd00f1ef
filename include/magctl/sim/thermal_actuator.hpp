#pragma once
/// \file sim/thermal_actuator.hpp
/// The Terfenol-D actuator that warms up: a `JilesAthertonActuator` with a lumped thermal state
/// heated by its coil, whose temperature moves the magnetic parameters and expands the rod.
/// docs/plants.md, "The actuator that warms up", has every coefficient with its source.
///
/// Per sample period T, with u(k) held over [kT, (k+1)T):
///
///  1. Ambient: a step of the list (time t_j, ambient T_a,j) applies from the first period that
///     starts at or after t_j (sample n_j = ⌈t_j/T⌉).
///  2. Heat, C_th dθ/dt = P − (θ − T_a)/R_th with P = R_coil (g_i u)² held over the period,
///     discretised exactly (first-order ZOH):
///
///         θ(k+1) = T_a + (θ(k) − T_a) e^{−T/τ_th} + P R_th (1 − e^{−T/τ_th}),   τ_th = R_th C_th
///
///  3. Magnetics at θ = θ(k+1), the temperature at the end of the period (the one `temperature()`
///     reports). With the reduced temperature x = (θ − T0)/(Tc − T0) and the laws
///
///         f_M(θ) = (1 − x)^β_M,   f_λ(θ) = (1 − x)^β_λ
///
///     the Jiles–Atherton parameters are M_s = f_M M_s0, a = f_M a0, k = f_M k0 (α̃, c fixed) and
///     λ_s = f_λ λ_s0, the T0 values being the inner actuator's parameters.
///     How, without changing the inner actuator's parameters (it has no setter, and make() would
///     re-run its initial curve and lose the hysteresis state): in the reduced variables
///     m = M/M_s, h = H/f_M, the Jiles–Atherton equations with these parameters are those of the
///     T0 parameters exactly (every field in them — a, k, α̃ M_s — scales by f_M), and the
///     strain (3/2) λ_s m² depends on m alone. So the inner actuator runs at the T0 parameters on
///     the reduced field: its command is chosen so its commanded field is (H_bias + g_v u)/f_M,
///
///         u_in = q u + (H_bias/g_v)(q − 1),   q = f_M(θ_init)/f_M(θ)
///
///     (it is made with bias H_bias/f_M(θ_init) and field per volt g_v/f_M(θ_init), so its
///     initial curve is the rod's at the initial temperature), and its strain is scaled by f_λ.
///     At constant temperature this is the Jiles–Atherton actuator with the moved parameters
///     (tested sample for sample). A temperature change at a constant field moves the reduced
///     field, and the hysteresis is integrated along it as along any other field change.
///  4. Output, the displacement from the rod at rest (u = 0) at T0, in µm:
///
///         y = f_λ y_in + 10⁶ ℓ (f_λ λ_rest,in − λ_rest,0) + 10⁶ α ℓ (θ − T0)
///
///     y_in is the inner output (relative to its own rest, through its mechanics), λ_rest,in its
///     rest strain at the T0 magnitude, λ_rest,0 the rest strain at T0 (an actuator made once in
///     make()), α the thermal expansion. The two offset terms skip the mechanics: they move at
///     the thermal rate, seconds, far below f_n.
///
/// | quantity     | meaning                                              | unit     |
/// |--------------|------------------------------------------------------|----------|
/// | u, y         | command (input), displacement from the T0 rest point | V, µm    |
/// | θ, T_a       | rod temperature (lumped), ambient                    | °C       |
/// | T0, Tc       | reference temperature of the inner params, Curie     | °C       |
/// | β_M, β_λ     | exponents of the magnetic and magnetostriction laws  | —        |
/// | α            | thermal expansion of the rod                         | 1/K      |
/// | g_i, R_coil  | coil current per command volt, coil resistance       | A/V, Ω   |
/// | R_th, C_th   | thermal resistance to ambient, heat capacity         | K/W, J/K |
///
/// Step convention as the inner actuator's: `step(u)` returns y at the END of the period;
/// `output()` is the last one (after reset(): the offset at the initial temperature, 0 when it
/// is T0). No direct feedthrough. A non-finite u raises `Fault::non_finite_input`, and the
/// last finite u is held (it also heats). A temperature at or beyond Tc clamps the laws at
/// 1 − x = 10⁻³ and raises `Fault::saturated`. `step` is noexcept, heap-free, O(1) beyond the
/// inner step: the thermal update (in double, a few
/// multiply-adds) and two pow. Scalar: float or double.

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <utility>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/jiles_atherton.hpp"

namespace magctl::sim {

/// An ambient change: from `time` [s] on, the ambient is `temperature` [°C].
template <Scalar S>
struct AmbientStep {
  S time = 0;
  S temperature = 20;
};

/// The thermal part of `ThermalActuator` (units as in the file comment). The defaults are those
/// of docs/plants.md: Tc, α and the form of the laws published, R_coil g_i², R_th and C_th
/// calibrated so a 3 V, 50 Hz drive warms the rod by about 30 K in a minute.
template <Scalar S>
struct ThermalParams {
  static constexpr int max_ambient_steps = 8;
  S reference_temperature = S(20);     ///< T0 [°C]: the temperature the inner params hold at
  S curie_temperature = S(380);        ///< Tc [°C], > T0
  S magnetisation_exponent = S(0.5);   ///< β_M (M_s, a, k), ≥ 0 (0: no dependence)
  S magnetostriction_exponent = S(1);  ///< β_λ (λ_s), ≥ 0 (1: linear; 0: no dependence)
  S thermal_expansion = S(12e-6);      ///< α [1/K], finite
  S current_per_volt = S(1);           ///< g_i [A/V], finite
  S coil_resistance = S(5);            ///< R_coil [Ω], ≥ 0 (0: no self-heating)
  S thermal_resistance = S(5);         ///< R_th [K/W], > 0
  S heat_capacity = S(40);             ///< C_th [J/K], > 0
  S ambient_temperature = S(20);       ///< T_a at t = 0 [°C]
  S initial_temperature = S(20);       ///< θ(0) [°C]
  std::array<AmbientStep<S>, max_ambient_steps> ambient_steps{};  ///< the first `ambient_step_count`
  int ambient_step_count = 0;          ///< 0 … max_ambient_steps, times ascending, ≥ 0
};

template <Scalar S>
struct ThermalActuatorParams {
  JilesAthertonParams<S> actuator{};  ///< at the reference temperature T0
  ThermalParams<S> thermal{};
};

/// The state of a `ThermalActuator` beyond the inner actuator's (`actuator().state()`).
template <Scalar S>
struct ThermalState {
  /// θ [°C] at the end of the last period. Kept in double for either scalar: a sample's change
  /// is 10⁻⁶ of τ_th's range, below float's resolution (float lost 0.04 K in 30 s).
  double temperature = 0;
  double ambient = 0;         ///< T_a [°C] over the last period
  S u_held = 0;               ///< the last finite command [V]
  std::int64_t sample = 0;    ///< periods stepped since reset()
  int next_ambient_step = 0;  ///< index of the next ambient step not yet applied
  S output = 0;               ///< y [µm]
};

template <Scalar S>
class ThermalActuator {
 public:
  using scalar_type = S;
  using Params = ThermalActuatorParams<S>;
  using State = ThermalState<S>;
  using Inner = JilesAthertonActuator<S>;
  static constexpr int max_ambient_steps = ThermalParams<S>::max_ambient_steps;

  /// Validates the thermal parameters (the inner ones by `JilesAthertonActuator::make`) and
  /// starts at rest at the initial temperature (reset()).
  [[nodiscard]] static Result<ThermalActuator> make(const Params& p) noexcept {
    constexpr std::string_view who = "ThermalActuator";
    const ThermalParams<S>& th = p.thermal;
    const auto finite = [&](std::string_view name, S v) -> Status {
      if (!is_finite(v)) return make_error(ErrorCode::non_finite, who, ": ", name, " = ", v, " must be finite");
      return {};
    };
    const auto positive = [&](std::string_view name, S v) -> Status {
      MAGCTL_TRY(finite(name, v));
      if (!(v > S(0))) return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v, " must be > 0");
      return {};
    };
    const auto nonnegative = [&](std::string_view name, S v) -> Status {
      MAGCTL_TRY(finite(name, v));
      if (!(v >= S(0))) return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v, " must be >= 0");
      return {};
    };
    const auto below_curie = [&](std::string_view name, S v) -> Status {
      MAGCTL_TRY(finite(name, v));
      if (!(v > S(-273.15)) || !(v < th.curie_temperature))
        return make_error(ErrorCode::invalid_argument, who, ": ", name, " = ", v,
                          " degC must be above -273.15 and below curie_temperature = ", th.curie_temperature);
      return {};
    };
    MAGCTL_TRY(finite("reference_temperature", th.reference_temperature));
    MAGCTL_TRY(finite("curie_temperature", th.curie_temperature));
    if (!(th.curie_temperature > th.reference_temperature))
      return make_error(ErrorCode::invalid_argument, who, ": curie_temperature = ", th.curie_temperature,
                        " must be above reference_temperature = ", th.reference_temperature);
    MAGCTL_TRY(below_curie("reference_temperature", th.reference_temperature));
    MAGCTL_TRY(nonnegative("magnetisation_exponent", th.magnetisation_exponent));
    MAGCTL_TRY(nonnegative("magnetostriction_exponent", th.magnetostriction_exponent));
    MAGCTL_TRY(finite("thermal_expansion", th.thermal_expansion));
    MAGCTL_TRY(finite("current_per_volt", th.current_per_volt));
    MAGCTL_TRY(nonnegative("coil_resistance", th.coil_resistance));
    MAGCTL_TRY(positive("thermal_resistance", th.thermal_resistance));
    MAGCTL_TRY(positive("heat_capacity", th.heat_capacity));
    MAGCTL_TRY(below_curie("ambient_temperature", th.ambient_temperature));
    MAGCTL_TRY(below_curie("initial_temperature", th.initial_temperature));
    if (th.ambient_step_count < 0 || th.ambient_step_count > max_ambient_steps)
      return make_error(ErrorCode::invalid_argument, who, ": ambient_step_count = ", th.ambient_step_count,
                        " must be in 0..", max_ambient_steps);
    for (int j = 0; j < th.ambient_step_count; ++j) {
      const auto& a = th.ambient_steps[static_cast<std::size_t>(j)];
      MAGCTL_TRY(nonnegative("ambient_steps[].time", a.time));
      if (j > 0 && !(a.time > th.ambient_steps[static_cast<std::size_t>(j - 1)].time))
        return make_error(ErrorCode::invalid_argument, who, ": ambient_steps[", j, "].time = ", a.time,
                          " must be later than the step before it");
      MAGCTL_TRY(below_curie("ambient_steps[].temperature", a.temperature));
    }
    // The inner parameters are checked, and the rest strain at T0 read, on the actuator at T0.
    auto at_t0 = Inner::make(p.actuator);
    if (!at_t0) return at_t0.error();
    const S t = p.actuator.sample_time;
    const S rod_um = S(1e6) * p.actuator.rod_length;

    const S inv_span = S(1) / (th.curie_temperature - th.reference_temperature);
    const S base0 = S(1) - (th.initial_temperature - th.reference_temperature) * inv_span;
    const S f_m0 = std::pow(base0, th.magnetisation_exponent);
    JilesAthertonParams<S> inner_params = p.actuator;
    inner_params.bias_field = p.actuator.bias_field / f_m0;
    inner_params.field_per_volt = p.actuator.field_per_volt / f_m0;
    auto inner = Inner::make(inner_params);
    if (!inner) return inner.error();

    ThermalActuator plant(std::move(*inner));
    plant.params_ = p;
    plant.inv_span_ = inv_span;
    plant.f_m0_ = f_m0;
    plant.bias_volts_ = p.actuator.bias_field / p.actuator.field_per_volt;
    plant.rest_um_in_ = rod_um * plant.inner_.strain();
    plant.rest_um_0_ = rod_um * at_t0->strain();
    plant.expansion_um_per_k_ = rod_um * th.thermal_expansion;
    const double tau = double(th.thermal_resistance) * double(th.heat_capacity);
    plant.rise_ = -std::expm1(-double(t) / tau);
    plant.r_th_ = double(th.thermal_resistance);
    plant.watts_per_v2_ = th.coil_resistance * th.current_per_volt * th.current_per_volt;
    if (!is_finite(plant.watts_per_v2_) || !is_finite(plant.expansion_um_per_k_))
      return make_error(ErrorCode::non_finite, who, ": coil_resistance current_per_volt^2 = ", plant.watts_per_v2_,
                        " W/V^2 and thermal_expansion rod_length = ", plant.expansion_um_per_k_,
                        " um/K must be finite");
    for (int j = 0; j < th.ambient_step_count; ++j) {
      const double n = std::ceil(double(th.ambient_steps[static_cast<std::size_t>(j)].time) / double(t) - 1e-9);
      plant.ambient_sample_[static_cast<std::size_t>(j)] = n < 9e18 ? static_cast<std::int64_t>(n) : std::numeric_limits<std::int64_t>::max();
    }
    plant.reset();
    return plant;
  }

  /// Holds u for one period; returns y [µm] (from the T0 rest point) at its end.
  S step(S u) noexcept {
    Fault faults = Fault::none;
    if (is_finite(u)) {
      state_.u_held = u;
    } else {
      faults = Fault::non_finite_input;
      u = state_.u_held;
    }
    const ThermalParams<S>& th = params_.thermal;
    while (state_.next_ambient_step < th.ambient_step_count &&
           state_.sample >= ambient_sample_[static_cast<std::size_t>(state_.next_ambient_step)]) {
      state_.ambient = th.ambient_steps[static_cast<std::size_t>(state_.next_ambient_step)].temperature;
      ++state_.next_ambient_step;
    }
    // θ(k+1) = θ + (1 − e^{−T/τ})(T_a + P R_th − θ): the ZOH written with expm1, exact in double.
    const double power = double(watts_per_v2_) * double(u) * double(u);
    state_.temperature += rise_ * (state_.ambient + power * r_th_ - state_.temperature);
    ++state_.sample;

    S base = S(1) - (S(state_.temperature) - th.reference_temperature) * inv_span_;
    if (!(base >= min_base)) {
      base = min_base;
      faults |= Fault::saturated;
    }
    const S f_m = std::pow(base, th.magnetisation_exponent);
    const S f_l = std::pow(base, th.magnetostriction_exponent);
    const S q = f_m0_ / f_m;
    const S y_in = inner_.step(q * u + bias_volts_ * (q - S(1)));
    faults_ = faults | inner_.faults();
    state_.output = f_l * y_in + (f_l * rest_um_in_ - rest_um_0_) +
                    expansion_um_per_k_ * (S(state_.temperature) - th.reference_temperature);
    return state_.output;
  }

  /// The inner actuator at rest (its initial curve at the initial temperature), θ = θ(0), the
  /// first ambient, sample 0; output() is the offset at θ(0).
  void reset() noexcept {
    inner_.reset();
    const ThermalParams<S>& th = params_.thermal;
    state_ = State{};
    state_.temperature = th.initial_temperature;
    state_.ambient = th.ambient_temperature;
    faults_ = Fault::none;
    const S base = S(1) - (th.initial_temperature - th.reference_temperature) * inv_span_;
    const S f_l = std::pow(base, th.magnetostriction_exponent);
    state_.output = (f_l * rest_um_in_ - rest_um_0_) +
                    expansion_um_per_k_ * (th.initial_temperature - th.reference_temperature);
  }

  [[nodiscard]] S output() const noexcept { return state_.output; }
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] S temperature() const noexcept { return S(state_.temperature); }  ///< θ [°C]
  [[nodiscard]] S ambient_temperature() const noexcept { return S(state_.ambient); }  ///< T_a [°C]
  /// f_M(θ): M_s, a and k relative to their T0 values.
  [[nodiscard]] S magnetic_factor() const noexcept { return law(params_.thermal.magnetisation_exponent); }
  /// f_λ(θ): λ_s relative to its T0 value.
  [[nodiscard]] S magnetostriction_factor() const noexcept {
    return law(params_.thermal.magnetostriction_exponent);
  }
  /// λ = (3/2)(λ_s(θ)/M_s(θ)²) M², the absolute magnetostrictive strain (no thermal expansion).
  [[nodiscard]] S strain() const noexcept { return magnetostriction_factor() * inner_.strain(); }
  /// H [A/m], the field in the rod (the inner actuator's reduced field times f_M).
  [[nodiscard]] S field() const noexcept { return magnetic_factor() * inner_.field(); }
  /// M [A/m] (the inner magnetisation times f_M: M_s(θ) m).
  [[nodiscard]] S magnetisation() const noexcept { return magnetic_factor() * inner_.magnetisation(); }
  [[nodiscard]] const State& state() const noexcept { return state_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  /// The inner actuator: T0 parameters, reduced field (see the file comment).
  [[nodiscard]] const Inner& actuator() const noexcept { return inner_; }

 private:
  static constexpr S min_base = S(1e-3);

  explicit ThermalActuator(Inner inner) noexcept : inner_(std::move(inner)) {}

  [[nodiscard]] S law(S exponent) const noexcept {
    const S base = S(1) - (S(state_.temperature) - params_.thermal.reference_temperature) * inv_span_;
    return std::pow(base >= min_base ? base : min_base, exponent);
  }

  Inner inner_;
  Params params_{};
  S inv_span_ = 0;           ///< 1/(Tc − T0)
  S f_m0_ = 1;               ///< f_M(θ(0)): the inner actuator's field scale
  S bias_volts_ = 0;         ///< H_bias/g_v [V]
  S rest_um_in_ = 0;         ///< 10⁶ ℓ λ_rest,in [µm]
  S rest_um_0_ = 0;          ///< 10⁶ ℓ λ_rest,0 [µm]
  S expansion_um_per_k_ = 0; ///< 10⁶ α ℓ [µm/K]
  double rise_ = 0;          ///< 1 − e^{−T/τ_th}
  double r_th_ = 0;          ///< R_th [K/W]
  S watts_per_v2_ = 0;       ///< R_coil g_i² [W/V²]
  std::array<std::int64_t, max_ambient_steps> ambient_sample_{};
  State state_{};
  Fault faults_ = Fault::none;
};

}  // namespace magctl::sim
