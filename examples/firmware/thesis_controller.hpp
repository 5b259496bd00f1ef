#pragma once
// The thesis's controller (Mou 2002, §4.3–4.4) as the firmware runs it: a Luenberger observer
// with the s-plane poles −5, −5 mapped to z = e^{sT} at 4 kHz, a sliding-mode law with
// λ = 10 and K = 2 (the thesis's simulation gain) in a boundary layer φ = 2φ*, and ±4 V limits,
// on the delay-free corrected model (presets/mou2002.hpp, errata 1–5). The same code builds
// for the host (float and double) and for the Cortex-M4F (float).
#include <array>
#include <complex>

#include <magctl/control/sliding_mode.hpp>
#include <magctl/model/presets/mou2002.hpp>
#include <magctl/observe/pole_placement.hpp>

#include "designed_controller.hpp"

namespace firmware {

/// φ* = D·K·(2/T + 2λ) is the relay band of the delay-free loop (docs/control.md): the
/// linear loop inside the layer is stable only for φ > φ*; 2φ* cuts the chatter ≈ 19×.
inline constexpr double boundary_layer_factor = 2.0;

/// The design in scalar S: the model, the observer gain placed from the s-plane poles
/// (z = e^{sT}) and the law's parameters. The host runs it in double to write the production
/// image's constants (magctl-firmware-host design); the replay image runs it on the target.
template <magctl::Scalar S>
[[nodiscard]] magctl::Result<ControllerDesign<S>> design_thesis_controller() noexcept {
  namespace mou = magctl::presets::mou2002;
  const auto model = mou::delay_free_state_space<S>();
  const std::array<std::complex<S>, 2> s_poles{std::complex<S>(S(-5)), std::complex<S>(S(-5))};
  auto gain = magctl::place_observer_poles_from_s<S, 2>(model, s_poles);
  if (!gain.ok()) return gain.error();
  ControllerDesign<S> k{};
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) k.a[i][j] = model.A()(i, j);
    k.b[i] = model.B()(i, 0);
    k.c[i] = model.C()(0, i);
    k.l[i] = (*gain)(i);
  }
  k.d = model.D()(0, 0);
  k.sample_time = mou::sample_time_s<S>;
  k.lambda = S(10);
  k.switching_gain = S(2);
  const S phi_star = k.d * k.switching_gain * (S(2) / k.sample_time + S(2) * k.lambda);
  k.boundary_layer = S(boundary_layer_factor) * phi_star;
  k.u_min = -mou::command_limit_v<S>;
  k.u_max = mou::command_limit_v<S>;
  return k;
}

/// The controller, designed and built in scalar S.
template <magctl::Scalar S>
[[nodiscard]] magctl::Result<ThesisController<S>> make_thesis_controller() noexcept {
  const auto design = design_thesis_controller<S>();
  if (!design.ok()) return design.error();
  return make_designed_controller(*design);
}

}  // namespace firmware
