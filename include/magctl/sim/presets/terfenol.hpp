#pragma once
/// \file sim/presets/terfenol.hpp
/// The calibrated Terfenol-D actuator of the thesis rig (Etrema AA-140J, 500 Oe magnet bias,
/// command in volts, displacement in µm) as `JilesAthertonActuator` parameters.
///
/// Regenerate with: `magctl-calibrate` (examples/calibrate), which prints this function's
/// calibrated lines and the targets beside the model's values. docs/plants.md has the table.
///
/// | parameter                      | value          | status                                        |
/// |--------------------------------|----------------|-----------------------------------------------|
/// | M_s                            | 7.65·10⁵ A/m   | Dapino, Smith & Flatau 2000 (recalled)        |
/// | a                              | 7012 A/m       | same (recalled)                               |
/// | α̃                              | −0.01          | same (recalled)                               |
/// | λ_s                            | 1005·10⁻⁶      | same (recalled)                               |
/// | H_bias                         | 39.8 kA/m      | 500 Oe magnet, thesis (read)                  |
/// | ℓ                              | 0.10 m         | assumed (the thesis's figure is missing)      |
/// | f_n, ζ                         | 1 kHz, 0.7     | assumed placeholder (no datasheet)            |
/// | k                              | 6341 A/m       | calibrated (start 3942, Dapino et al.)        |
/// | c                              | 0.269          | calibrated (start 0.18, Dapino et al.)        |
/// | g_v                            | 7985 A/m/V     | calibrated (start 7.7 kA/m/V)                 |
/// | τ                              | 24 µs          | calibrated (L/R unknown); ≪ T: no effect at 4 kHz |
///
/// Targets (thesis, 4 kHz) beside the model (magctl-calibrate --check; tests/sim/
/// terfenol_preset_test.cpp measures them independently):
///
/// | target                                   | thesis       | tolerance   | model           |
/// |------------------------------------------|--------------|-------------|-----------------|
/// | gain, 50 Hz, 3 V sine                    | 11.1 µm/V    | ±3 %        | 11.10 µm/V      |
/// | phase, same                              | −15°         | ±3°         | −15.0°          |
/// | loop width, ±11 V sweep in 1 V steps     | ≈ 100 µm     | ≥ 20 µm     | 29.3 µm         |
/// | field width of the loop at y = 0         | ≈ 130 Oe (published) | 65–260 Oe | 128 Oe    |
/// | amplitude, 50 Hz, 1 / 2 / 3 V            | faster than linear | ratios > 2, > 1.5 | 6.1 / 17.6 / 32.4 µm |
///
/// Phase convention: y(k) is the value step(u(k)) returns (the displacement at the end of the
/// period u(k) is held), against u(k) = A sin(2π f kT).

#include "magctl/core/types.hpp"
#include "magctl/sim/jiles_atherton.hpp"

namespace magctl::sim {

/// The calibrated actuator at sample time `sample_time` [s] (4 substeps per sample).
template <Scalar S>
[[nodiscard]] constexpr JilesAthertonParams<S> terfenol_actuator(S sample_time) noexcept {
  JilesAthertonParams<S> p{};
  p.saturation_magnetisation = S(7.65e5);
  p.anhysteretic_shape = S(7012);
  p.coupling = S(-0.01);
  p.saturation_magnetostriction = S(1005e-6);
  p.bias_field = S(39.8e3);
  p.rod_length = S(0.10);
  p.natural_frequency_hz = S(1000);
  p.damping_ratio = S(0.7);
  // calibrated (magctl-calibrate):
  p.pinning = S(6341.05);
  p.reversibility = S(0.26924);
  p.field_per_volt = S(7985.01);
  p.coil_time_constant = S(2.38154e-05);
  p.sample_time = sample_time;
  p.substeps = 4;
  return p;
}

}  // namespace magctl::sim
