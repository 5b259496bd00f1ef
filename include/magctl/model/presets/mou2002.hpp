#pragma once
/// \file model/presets/mou2002.hpp
/// The models and rig constants of G. Mou, *Modeling and Control of a Magnetostrictive System
/// for High Precision Actuation at a Particular Frequency*, M.S. thesis, NCSU, 2002 —
/// as printed where that matters, and corrected as docs/thesis.md explains ("corrections").
///
/// Units: input u in volts (amplifier command), output y in µm, time in seconds.
///
/// | item                              | printed in the thesis                    | used here (corrected)                     | erratum |
/// |-----------------------------------|------------------------------------------|-------------------------------------------|---------|
/// | FIR model, eq. 3.8                | y = 2.88980 u(n) + 6.156454 u(n−4)       | same (2nd data set 2.86289, 6.23818)      | —       |
/// | transfer function, eq. 3.9        | num = [1 −1.2872 0.29768], den = [7.56…] | B = [7.56088 −7.5816 0.2708], F = [1 −1.2872 0.29768] | 2 |
/// | time base                         | continuous ("λ > 0, unstable")           | discrete, T = 1/4000 s (stated assumption) | 1, 10  |
/// | dead time                         | `3$` in the SAS code, dropped in eq. 3.10 | nk = 3                                   | 9       |
/// | A of eq. 3.10                     | [1.2972 −0.2977; 1 0]                    | [1.2872 −0.29768; 1 0]                    | 3       |
/// | C, D of eq. 3.10                  | [2.1628 −1.9827], 7.5615                 | [2.1508 −1.9799], 7.5609 (b_i − b0 f_i, b0) | 2     |
/// | observer gain H                   | h1 = 386.86, h2 = 359.86                 | H = [359.86; 386.86]                      | 4       |
/// | observer poles                    | s = −5, −5                               | same (s-plane; map by z = e^{sT})         | 4       |
/// | sensor gain                       | 217.8 µm/mV                              | 217.8 µm/V                                | 7       |
///
/// Every function returns an already validated object (the constants are finite and T > 0,
/// so the factories cannot fail); all are noexcept and heap-free.
///
/// Corrections (numbers as in docs/thesis.md), each where it bites:
///  1. The SAS PROC ARIMA model is in the backshift operator: discrete time. The thesis reads
///     eq. 3.10 as ẋ = Ax + Bu and calls it unstable; as a discrete model A's eigenvalues are
///     0.985 and 0.302 (stable), DC gain 23.9 µm/V, at 50 Hz and T = 1/4000 s ≈ 11.1 µm/V
///     at −15° (delay-free). See `transfer_numerator`, `delay_free_state_space`.
///  2. num and den are printed swapped: the poles belong to [1 −1.2872 0.29768]. The
///     controllable canonical form of the corrected pair gives C = [2.1508 −1.9799],
///     D = 7.5609, close to but not the printed [2.1628 −1.9827], 7.5615. See
///     `printed_state_space` (as printed) vs `delay_free_state_space` (derived).
///  3. Eq. 3.10 prints a11 = 1.2972; the observer algebra of §4.3 and the polynomial use
///     1.2872. Only `printed_a11` keeps 1.2972.
///  4. h1 and h2 are swapped in the text: the printed A − HC matches H = [359.86; 386.86].
///     Read as labelled, the (continuous) observer has eigenvalues −122.6 and +0.65:
///     unstable. Ackermann with 1.2872 gives H = [359.60; 386.57] on `observer_design_model`
///     (the printed a12 = −0.2977; [359.43; 386.38] with a12 = −0.29768), within 0.12 % of the
///     printed gains; the printed, rounded A − HC has eigenvalues −6.98 and −3.01 because its
///     entries are differences of numbers near 6·10⁵. The large gains come from weak
///     observability, cond(obsv) = 49.3 (52.0 for `delay_free_state_space`), from the near
///     pole–zero pair 0.985 / 0.966.
///  5. The thesis's observer (eq. 4.3) omits D u from the innovation; with D ≠ 0 it must be
///     y − C x̂ − D u (observe/luenberger.hpp does this). Nothing here depends on it.
///  6. The appendix program's bugs (sign of −1.9827 x̂2 in Ueq, a "trapezoid" that scales the
///     state by T/2, out-of-bounds initialisation, the halved D/A command, busy-waits that can
///     hang, the reference indexed one step ahead) are not reproduced: none of its code is
///     used. The converter scale `daq_counts_per_volt` = 65536/20 (the programs' `cpv`) and
///     the offset-binary reading volts = counts/cpv − 10 are taken from it; one cue-wait loop
///     divides by 3276.7 instead, a harmless slip not reproduced.
///  7. The calibration note says 217.8 µm/mV; the code multiplies volts by 217.8, so the
///     sensor gain is 217.8 µm/V (`sensor_gain_um_per_v`).
///  8. Octave's `arx(..., 'nk', k)` regresses on u(t−k−1) (its k is magctl's nk − 1), and on a
///     single-sine input the ARX regressor is rank deficient. The constants here follow
///     magctl's (MATLAB idpoly) convention: nk = 3 means u(t−3) multiplies b0.
///  9. The SAS model's `3$` is a 3-sample dead time; eq. 3.10 moved the lag-3 gain to lag 0
///     (D = 7.56, direct feedthrough). `delay_free_state_space` is that reading (corrected);
///     `faithful_realisation` (2 states + 3-sample delay line) and `faithful_state_space`
///     (5 states, D = 0) are the model as identified.
/// 10. The identification data's sample rate is never stated (the recorder keeps every 10th
///     sample). These presets assume the control loop's 4 kHz, under which the model's gain
///     at Nyquist is ≈ 6.0 µm/V and proportional loops with any delay go unstable at small
///     gains (Kp ≈ 0.17 with one sample of delay). State the delay convention and check
///     closed-loop stability before trusting a tracking figure; the model describes the
///     50 Hz working point, not the actuator's bandwidth.

#include <array>
#include <numbers>
#include <span>

#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl::presets::mou2002 {

// ---- The rig ---------------------------------------------------------------------------

/// Control-loop sample rate: PC timer 1.19318 MHz / 4000 (divisor 298), Hz.
template <Scalar S> inline constexpr S sample_rate_hz = S(4000);
/// T = 1/4000 s = 250 µs (also assumed for the identified model, erratum 10).
template <Scalar S> inline constexpr S sample_time_s = S(1) / S(4000);
/// The PC's 8253/8254 timer clock, Hz, and the divisor that gives ≈ 4 kHz.
template <Scalar S> inline constexpr S timer_clock_hz = S(1.19318e6);
inline constexpr int timer_divisor = 298;

/// Fibre-optic sensor, front slope: µm of displacement per volt of sensor output (erratum 7).
template <Scalar S> inline constexpr S sensor_gain_um_per_v = S(217.8);
/// Back slope of the same calibration curve (not used by the thesis's experiments).
template <Scalar S> inline constexpr S sensor_back_slope_um_per_v = S(1434.074);
/// DT2823 D/A and A/D: 16 bits over ±10 V, 65536 / 20 counts per volt.
template <Scalar S> inline constexpr S daq_counts_per_volt = S(3276.8);
/// Converter full scale ±10 V; the A/D is offset binary: volts = counts / 3276.8 − 10.
template <Scalar S> inline constexpr S daq_full_scale_v = S(10);
/// The amplifier command is limited to ±4 V.
template <Scalar S> inline constexpr S command_limit_v = S(4);

/// Limits [−4 V, +4 V] for a controller's output.
template <Scalar S>
[[nodiscard]] constexpr Limits<S> command_limits() noexcept {
  return {-command_limit_v<S>, command_limit_v<S>};
}

/// Working point: 50 Hz sine references of 15, 20 and 30 µm amplitude.
template <Scalar S> inline constexpr S reference_frequency_hz = S(50);
template <Scalar S> inline constexpr std::array<S, 3> reference_amplitudes_um = {S(15), S(20), S(30)};

/// Identification input, eq. 3.7: u(t) = 2 sin(2π·40 t) + 1 sin(2π·60 t + φ), φ = π/3
/// (first data set) or π/2 (second).
template <Scalar S> inline constexpr S ident_amplitude1_v = S(2);
template <Scalar S> inline constexpr S ident_frequency1_hz = S(40);
template <Scalar S> inline constexpr S ident_amplitude2_v = S(1);
template <Scalar S> inline constexpr S ident_frequency2_hz = S(60);
template <Scalar S> inline constexpr S ident_phase2_rad = std::numbers::pi_v<S> / S(3);
template <Scalar S> inline constexpr S ident_phase2_second_set_rad = std::numbers::pi_v<S> / S(2);

// ---- Time-delay (FIR) model, eq. 3.8 -----------------------------------------------------

/// y(n) = 2.88980 u(n) + 6.156454 u(n−4) (first data set, Fig. 3.2).
template <Scalar S> inline constexpr S fir_b0 = S(2.88980);
template <Scalar S> inline constexpr S fir_b4 = S(6.156454);
/// Second data set (Fig. 3.3): y(n) = 2.86289 u(n) + 6.23818 u(n−4).
template <Scalar S> inline constexpr S fir_second_b0 = S(2.86289);
template <Scalar S> inline constexpr S fir_second_b4 = S(6.23818);

/// B(q) = 2.88980 + 6.156454 q⁻⁴ (nk = 0): the FIR model as a polynomial.
template <Scalar S>
[[nodiscard]] Polynomial<S> fir_numerator() noexcept {
  return Polynomial<S>::make({fir_b0<S>, S(0), S(0), S(0), fir_b4<S>}).value();
}
/// The second data set's FIR model, B(q) = 2.86289 + 6.23818 q⁻⁴.
template <Scalar S>
[[nodiscard]] Polynomial<S> fir_second_numerator() noexcept {
  return Polynomial<S>::make({fir_second_b0<S>, S(0), S(0), S(0), fir_second_b4<S>}).value();
}

// ---- Transfer-function model (SAS PROC ARIMA, eq. 3.9) -------------------------------------

/// "num" and "den" exactly as printed — swapped (erratum 2). For the record only.
template <Scalar S> inline constexpr std::array<S, 3> printed_num = {S(1), S(-1.2872), S(0.29768)};
template <Scalar S> inline constexpr std::array<S, 3> printed_den = {S(7.56088), S(-7.5816), S(0.2708)};

/// Corrected numerator B(q) = 7.56088 − 7.5816 q⁻¹ + 0.2708 q⁻² (erratum 2).
template <Scalar S>
[[nodiscard]] Polynomial<S> transfer_numerator() noexcept {
  return Polynomial<S>::make({S(7.56088), S(-7.5816), S(0.2708)}).value();
}
/// Corrected denominator F(q) = 1 − 1.2872 q⁻¹ + 0.29768 q⁻²: poles 0.985, 0.302 (errata 1–3).
template <Scalar S>
[[nodiscard]] Polynomial<S> transfer_denominator() noexcept {
  return Polynomial<S>::make({S(1), S(-1.2872), S(0.29768)}).value();
}
/// The `3$` of `input=( 3$ (1)/(1,2) x )`: y(t) = B/F u(t − 3) (erratum 9).
inline constexpr int transfer_dead_time = 3;
/// The model's constant term, µm: y = intercept + B/F u(t − 3) + noise.
template <Scalar S> inline constexpr S transfer_intercept_um = S(0.901033);

// ---- State-space forms (eq. 3.10) ----------------------------------------------------------

/// Eq. 3.10 exactly as printed (including a11 = 1.2972, erratum 3).
template <Scalar S> inline constexpr S printed_a11 = S(1.2972);
template <Scalar S> inline constexpr S printed_a12 = S(-0.2977);
template <Scalar S> inline constexpr S printed_c1 = S(2.1628);
template <Scalar S> inline constexpr S printed_c2 = S(-1.9827);
template <Scalar S> inline constexpr S printed_d = S(7.5615);
/// The a11 the observer algebra of §4.3 uses (and the polynomial has).
template <Scalar S> inline constexpr S corrected_a11 = S(1.2872);

namespace detail {
template <Scalar S>
[[nodiscard]] DiscreteStateSpace<S, 2> discrete_2x2(S a11, S a12, S c1, S c2, S d) noexcept {
  Mat<S, 2, 2> A;
  A << a11, a12, S(1), S(0);
  const Vec<S, 2> B(S(1), S(0));
  const RowVec<S, 2> C(c1, c2);
  Mat<S, 1, 1> D;
  D << d;
  return DiscreteStateSpace<S, 2>::make(A, B, C, D, sample_time_s<S>).value();
}
template <Scalar S>
[[nodiscard]] ContinuousStateSpace<S, 2> continuous_2x2(S a11, S a12, S c1, S c2, S d) noexcept {
  Mat<S, 2, 2> A;
  A << a11, a12, S(1), S(0);
  const Vec<S, 2> B(S(1), S(0));
  const RowVec<S, 2> C(c1, c2);
  Mat<S, 1, 1> D;
  D << d;
  return ContinuousStateSpace<S, 2>::make(A, B, C, D).value();
}
}  // namespace detail

/// Eq. 3.10 as printed (A = [1.2972 −0.2977; 1 0], B = [1; 0], C = [2.1628 −1.9827],
/// D = 7.5615), read as the discrete model it is, at T = 1/4000 s.
template <Scalar S>
[[nodiscard]] DiscreteStateSpace<S, 2> printed_state_space() noexcept {
  return detail::discrete_2x2(printed_a11<S>, printed_a12<S>, printed_c1<S>, printed_c2<S>, printed_d<S>);
}

/// Eq. 3.10 as printed, read as the thesis read it: ẋ = A x + B u (erratum 1).
template <Scalar S>
[[nodiscard]] ContinuousStateSpace<S, 2> printed_continuous_state_space() noexcept {
  return detail::continuous_2x2(printed_a11<S>, printed_a12<S>, printed_c1<S>, printed_c2<S>, printed_d<S>);
}

/// The model §4.3's observer design actually works with: the continuous reading, a11 = 1.2872
/// (erratum 3), the printed a12 = −0.2977 and the printed C. The thesis's gains come from it.
template <Scalar S>
[[nodiscard]] ContinuousStateSpace<S, 2> observer_design_model() noexcept {
  return detail::continuous_2x2(corrected_a11<S>, printed_a12<S>, printed_c1<S>, printed_c2<S>, printed_d<S>);
}

/// Controllable canonical realisation of the corrected B/F with the dead time dropped, as
/// eq. 3.10 intends (erratum 9): A = [1.2872 −0.29768; 1 0], B = [1; 0],
/// C = [b1 − b0 f1, b2 − b0 f2] = [2.1508 −1.9799], D = b0 = 7.56088. T = 1/4000 s.
template <Scalar S>
[[nodiscard]] DiscreteStateSpace<S, 2> delay_free_state_space() noexcept {
  return realise<2>(transfer_numerator<S>(), transfer_denominator<S>(), 0, sample_time_s<S>).value().system;
}

/// The model as identified: `delay_free_state_space()` behind a 3-sample dead time
/// (run it with `DelayedPlant<S, 2>::make(faithful_realisation<S>())`).
template <Scalar S>
[[nodiscard]] Realisation<S, 2> faithful_realisation() noexcept {
  return realise<2>(transfer_numerator<S>(), transfer_denominator<S>(), transfer_dead_time, sample_time_s<S>)
      .value();
}

/// The model as identified, as one 5-state system: x = [x1, x2, u(k−1), u(k−2), u(k−3)], D = 0.
template <Scalar S>
[[nodiscard]] DiscreteStateSpace<S, 2 + transfer_dead_time> faithful_state_space() noexcept {
  return realise_with_delay_states<2, transfer_dead_time>(transfer_numerator<S>(), transfer_denominator<S>(),
                                                          sample_time_s<S>)
      .value();
}

// ---- Observer (§4.3) ------------------------------------------------------------------------

/// The gains as printed and labelled in the text: h1 = 386.86, h2 = 359.86 (erratum 4).
template <Scalar S> inline constexpr S printed_h1 = S(386.86);
template <Scalar S> inline constexpr S printed_h2 = S(359.86);

/// H = [h1; h2] read as labelled, [386.86; 359.86]: an unstable observer (erratum 4).
template <Scalar S>
[[nodiscard]] Vec<S, 2> printed_observer_gain_as_labelled() noexcept {
  return Vec<S, 2>(printed_h1<S>, printed_h2<S>);
}
/// H = [359.86; 386.86]: the order that reproduces the printed A − HC (erratum 4). A gain of
/// the continuous observer ẋ̂ = (A − HC) x̂ + H y + B u on `observer_design_model()`.
template <Scalar S>
[[nodiscard]] Vec<S, 2> observer_gain() noexcept {
  return Vec<S, 2>(printed_h2<S>, printed_h1<S>);
}

/// The printed A − HC of §4.3 (rounded: its eigenvalues are −6.98 and −3.01, not −5, −5).
template <Scalar S>
[[nodiscard]] Mat<S, 2, 2> printed_observer_matrix() noexcept {
  Mat<S, 2, 2> m;
  m << S(-777.018), S(713.1923), S(-835.70), S(767.027);
  return m;
}

/// Desired observer poles of §4.3, s-plane: s² + 10 s + 25.
template <Scalar S> inline constexpr std::array<S, 2> observer_s_poles = {S(-5), S(-5)};

}  // namespace magctl::presets::mou2002
