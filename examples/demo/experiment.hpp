#pragma once
// The thesis's experiment in simulation, the way a user would run it on the rig (docs/results.md):
// excite the actuator, identify a linear model from the record, design the controllers from the
// identified model (never from the true plant), tune, and run every controller on the hysteretic
// Jiles–Atherton actuator with sensor noise, 16-bit converters and one sample of computation delay.
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <functional>
#include <numbers>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include <magctl/control/compensated.hpp>
#include <magctl/control/design.hpp>
#include <magctl/control/observer_controller.hpp>
#include <magctl/control/pid.hpp>
#include <magctl/control/repetitive.hpp>
#include <magctl/control/repetitive_design.hpp>
#include <magctl/control/sliding_mode.hpp>
#include <magctl/control/super_twisting.hpp>
#include <magctl/control/variable_gain_smc.hpp>
#include <magctl/ident/fit_metrics.hpp>
#include <magctl/ident/pem.hpp>
#include <magctl/model/presets/mou2002.hpp>
#include <magctl/model/realisation.hpp>
#include <magctl/observe/luenberger.hpp>
#include <magctl/observe/pole_placement.hpp>
#include <magctl/sim/closed_loop.hpp>
#include <magctl/sim/jiles_atherton.hpp>
#include <magctl/sim/metrics.hpp>
#include <magctl/sim/pi_fit.hpp>
#include <magctl/sim/prandtl_ishlinskii.hpp>
#include <magctl/sim/presets/terfenol.hpp>
#include <magctl/sim/reference.hpp>
#include <magctl/tune/tune.hpp>

namespace demo {

using namespace magctl;
namespace mou = presets::mou2002;

inline constexpr double fs = 4000;
inline constexpr double T = 1.0 / fs;
inline constexpr double f_ref = 50;
inline constexpr double u_max = 4;            ///< V, the thesis's command limit
inline constexpr int max_states = 8;          ///< capacity of the identified models' realisations
inline constexpr int pi_operators = 16;

using Actuator = sim::JilesAthertonActuator<double>;
using Model = DiscreteStateSpace<double, up_to<max_states>>;
using PiInverse = sim::PrandtlIshlinskiiInverse<double, pi_operators>;

/// The rig's loop: 0.02 µm sensor noise, the 16-bit A/D and D/A over ±10 V, one sample of
/// computation delay, ±4 V at the amplifier.
struct Rig {
  double noise_um = 0.02;
  int delay = 1;
  double duration_s = 3.0;
  std::uint64_t seed = 7;
};

[[nodiscard]] inline sim::LoopOptions<double> loop_options(const Rig& rig, long samples, int preview) {
  sim::LoopOptions<double> o;
  o.sample_time = T;
  o.samples = samples;
  o.preview = preview;
  o.delay = rig.delay;
  o.noise_std = rig.noise_um;
  o.seed = rig.seed;
  o.adc = sim::mou2002_adc<double>();
  o.dac = sim::mou2002_dac<double>();
  o.u_limit = u_max;
  return o;
}

[[nodiscard]] inline Result<Actuator> make_actuator() { return Actuator::make(sim::terfenol_actuator<double>(T)); }

/// A reference given as a function of the sample index.
template <class F>
struct Signal {
  using scalar_type = double;
  F f;
  long k = 0;
  double step() noexcept { return f(k++); }
  void reset() noexcept { k = 0; }
};
template <class F>
Signal<F> signal(F f) { return Signal<F>{std::move(f)}; }

/// An open-loop record (u(k), y(k + 1)): y(k + 1) is the first measurement u(k) moves.
struct Record {
  std::vector<double> u, y;
};

template <Plant P, sim::Reference R>
[[nodiscard]] Result<Record> record(P& plant, R& input, long samples, const Rig& rig) {
  std::vector<double> u(std::size_t(samples + 1)), y(std::size_t(samples + 1));
  auto o = loop_options(rig, samples + 1, 0);
  o.delay = 0;
  o.dac.reset();  // the excitation is the amplifier's voltage itself
  o.u_limit = std::numeric_limits<double>::infinity();
  sim::Recorder<double> rec;
  rec.r = u;
  rec.y_measured = y;
  plant.reset();
  input.reset();
  auto s = sim::run_open_loop(plant, input, o, rec);
  if (!s) return s.error();
  Record out;
  out.u.assign(u.begin(), u.end() - 1);
  out.y.assign(y.begin() + 1, y.end());
  return out;
}

/// The identified linear model and how well it simulates its record.
struct Identified {
  ident::PolyModel<double> poly;
  double fit_percent = 0;
  Model sys;
};

/// Output error B/F u(t − nk) with an intercept, the structure of the thesis's eq. 3.9 (there:
/// nb = 3, nf = 2, nk = 3 by SAS PROC ARIMA), on the record after `skip` samples.
[[nodiscard]] inline Result<Identified> identify(const Record& r, ident::PemOrders orders, long skip) {
  const std::span<const double> u(r.u.data() + skip, r.u.size() - std::size_t(skip));
  const std::span<const double> y(r.y.data() + skip, r.y.size() - std::size_t(skip));
  auto fit = ident::fit_pem<double>(u, y, orders);
  if (!fit) return fit.error();
  auto fp = ident::fit_percent<double>(fit->model, u, y);
  if (!fp) return fp.error();
  auto sys = realise_minimal<max_states>(fit->model, T);
  if (!sys) return sys.error();
  return Identified{fit->model, *fp, *sys};
}

/// B(z)/F(z) z^−nk at f [Hz].
[[nodiscard]] inline std::complex<double> response(std::span<const double> b, std::span<const double> f, int nk,
                                                   double hz) {
  const std::complex<double> zi = std::polar(1.0, -2 * std::numbers::pi * hz * T);
  std::complex<double> num = 0, den = 0, p = 1;
  for (double c : b) num += c * p, p *= zi;
  p = 1;
  for (double c : f) den += c * p, p *= zi;
  return num / den * std::pow(zi, nk);
}
[[nodiscard]] inline std::complex<double> response(const ident::PolyModel<double>& m, double hz) {
  return response(std::span<const double>(m.b.coeffs().data(), std::size_t(m.b.size())),
                  std::span<const double>(m.f.coeffs().data(), std::size_t(m.f.size())), m.nk, hz);
}

/// Fits a modified Prandtl–Ishlinskii model (cubic output) to a quasi-static record and inverts it.
struct Compensation {
  sim::PiFit<double, pi_operators> fit;
  PiInverse inverse;
};
[[nodiscard]] inline Result<Compensation> fit_compensation(const Record& r, double max_threshold, int degree = 3) {
  std::array<double, pi_operators> thr{};
  for (int j = 0; j < pi_operators; ++j) thr[std::size_t(j)] = max_threshold * j / pi_operators;
  auto fit = sim::fit_prandtl_ishlinskii<double, pi_operators>(r.u, r.y, thr, {.polynomial_degree = degree});
  if (!fit) return fit.error();
  auto inv = PiInverse::make(fit->params);
  if (!inv) return inv.error();
  return Compensation{*fit, *inv};
}

/// The actuator behind the inverse: v [µm] → PI⁻¹ → u [V] → actuator. What a controller in
/// `InverseCompensated` with gain 1 drives; identified as a plant of its own.
struct CompensatedActuator {
  using scalar_type = double;
  Actuator plant;
  PiInverse inverse;
  double step(double v) noexcept { return plant.step(std::clamp(inverse.step(v), -u_max, u_max)); }
  [[nodiscard]] double output() const noexcept { return plant.output(); }
  void reset() noexcept {
    plant.reset();
    inverse.reset();
  }
};

/// The actuator behind an amplifier whose gain is off by `input_gain` (1: nominal): the gain
/// uncertainty a robust tuning is asked to tolerate, applied to the nominal actuator (a spec, not
/// knowledge of a particular perturbed plant).
struct GainedActuator {
  using scalar_type = double;
  Actuator plant;
  double input_gain = 1;
  double step(double u) noexcept { return plant.step(input_gain * u); }
  [[nodiscard]] double output() const noexcept { return plant.output(); }
  void reset() noexcept { plant.reset(); }
};
/// Makes a `GainedActuator` (a tuning scenario's plant).
struct MakeGainedActuator {
  double input_gain = 1;
  [[nodiscard]] Result<GainedActuator> operator()() const {
    auto a = make_actuator();
    if (!a) return a.error();
    return GainedActuator{std::move(*a), input_gain};
  }
};

/// RMS and max error in the two windows of docs/results.md, and the loop's effort.
struct Metrics {
  sim::TrackingMetrics<double> early;   ///< from t = 0.1 s
  sim::TrackingMetrics<double> steady;  ///< the last second
  bool diverged = false;
};

/// Runs controller `c` on `plant` tracking A sin(2π 50 t) (or `reference` when given); `trace`
/// (optional) receives every sample.
template <Plant P, Controller C, sim::Reference R>
[[nodiscard]] Result<Metrics> run(P& plant, C& c, int preview, R& reference, double amplitude, double fundamental_hz,
                                  const Rig& rig, const std::function<void(const sim::LoopSample<double>&)>& trace = {}) {
  const long n = std::lround(rig.duration_s * fs);
  sim::MetricOptions<double> mo{.window = sim::from(0.1), .amplitude = amplitude, .fundamental_hz = fundamental_hz,
                                .u_limit = u_max};
  auto early = sim::MetricAccumulator<double>::make(mo, T);
  mo.window = sim::last(1.0, rig.duration_s);
  auto steady = sim::MetricAccumulator<double>::make(mo, T);
  if (!early || !steady) return !early ? early.error() : steady.error();
  plant.reset();
  c.reset();
  auto sink = [&](const sim::LoopSample<double>& s) noexcept {
    (*early)(s);
    (*steady)(s);
    if (trace) trace(s);
  };
  auto sum = sim::run_closed_loop(plant, c, reference, loop_options(rig, n, preview), sink);
  if (!sum) return sum.error();
  return Metrics{early->result(), steady->result(), sum->diverged};
}

/// Tracking A sin(2π f t).
template <Plant P, Controller C>
[[nodiscard]] Result<Metrics> run(P& plant, C& c, int preview, double amplitude, const Rig& rig,
                                  const std::function<void(const sim::LoopSample<double>&)>& trace = {},
                                  double hz = f_ref) {
  auto ref = sim::Sine<double>::make({.amplitude = amplitude, .frequency_hz = hz, .sample_time = T});
  if (!ref) return ref.error();
  return run(plant, c, preview, *ref, amplitude, hz, rig, trace);
}

}  // namespace demo

namespace demo {

/// u = r/g: the actuator driven open loop at the identified model's gain g at 50 Hz.
struct OpenLoop {
  using scalar_type = double;
  double inverse_gain = 0;
  [[nodiscard]] double step(double r, double /*y*/) noexcept { return std::clamp(r * inverse_gain, -u_max, u_max); }
  void reset() noexcept {}
  [[nodiscard]] Fault faults() const noexcept { return Fault::none; }
};

inline constexpr Limits<double> command_limits{-u_max, u_max};
/// The command range [µm] of a controller designed on the compensated model (its output is a
/// displacement the inverse turns into volts): the range `suggest_sliding_mode` is given for that
/// model, beyond the ±32 µm the actuator reaches at ±4 V, so that the compensator's ±4 V clamp,
/// not the law's, limits the volts.
inline constexpr Limits<double> displacement_limits{-60, 60};

using Observer = LuenbergerObserver<double, up_to<max_states>>;

/// An observer-based controller of the library on `sys`: the observer with gain `l`, then `law`.
template <class Law>
[[nodiscard]] auto observer_based(const Model& sys, const Vec<double, up_to<max_states>>& l, Law law,
                                  Limits<double> limits = command_limits) {
  auto obs = Observer::make(sys, l);
  using C = std::remove_cvref_t<decltype(make_observer_controller<Sampling::command_first, max_states>(obs.value(), law, limits).value())>;
  if (!obs) return Result<C>(obs.error());
  return make_observer_controller<Sampling::command_first, max_states>(*obs, std::move(law), limits);
}

/// The thesis's PID as run on the rig: kp = 0.45, ki = 0, kd = 1e−5 (§4.2's experiment gains).
[[nodiscard]] inline Result<Pid<double>> thesis_pid() {
  return Pid<double>::make({.kp = 0.45, .ki = 0, .kd = 1e-5, .sample_time = T, .limits = command_limits});
}

/// The thesis's fixed-gain law with its experiment's λ = 10, K = 9.5 (relay switching) and its
/// observer poles s = −5 (each state), on the identified model.
[[nodiscard]] inline auto thesis_smc(const Model& sys) {
  std::array<double, max_states> s_poles{};
  s_poles.fill(-5.0);
  auto l = place_observer_poles_from_s(sys, std::span<const double>(s_poles.data(), std::size_t(sys.order())));
  SlidingModeParams<double> p;
  p.surface.lambda = 10;
  p.surface.sample_time = T;
  p.switching.gain = 9.5;
  using Law = SlidingModeLaw<double, up_to<max_states>, Sign>;
  auto law = Law::make(sys, p);
  using C = std::remove_cvref_t<decltype(observer_based(sys, l.value(), law.value()).value())>;
  if (!l) return Result<C>(l.error());
  if (!law) return Result<C>(law.error());
  return observer_based(sys, *l, *law);
}

/// The boundary-layer law as `suggest_sliding_mode` designs it from the model.
[[nodiscard]] inline auto boundary_layer_smc(const Model& sys, const SlidingModeSuggestion<double, up_to<max_states>>& d,
                                             Limits<double> limits = command_limits) {
  auto l = place_observer_poles(sys, d.poles());
  using Law = SlidingModeLaw<double, up_to<max_states>, Saturation>;
  auto law = Law::make(sys, d.params);
  using C = std::remove_cvref_t<decltype(observer_based(sys, l.value(), law.value(), limits).value())>;
  if (!l) return Result<C>(l.error());
  if (!law) return Result<C>(law.error());
  return observer_based(sys, *l, *law, limits);
}

/// The thesis's variable switching gain (eq. 4.24–4.27), K = a|U − Um| with a = 1, bounded by
/// twice the suggested K, in the suggested boundary layer.
[[nodiscard]] inline auto variable_gain_smc(const Model& sys, const SlidingModeSuggestion<double, up_to<max_states>>& d,
                                            Limits<double> limits = command_limits) {
  auto l = place_observer_poles(sys, d.poles());
  VariableGainSmcParams<double> p;
  p.surface = d.params.surface;
  p.switching.a = 1;
  p.switching.gain_min = 0;
  p.switching.gain_max = 2 * d.params.switching.gain;
  p.switching.boundary_layer = d.params.switching.boundary_layer;
  p.switching.sample_time = T;
  using Law = VariableGainSlidingModeLaw<double, up_to<max_states>, Saturation>;
  auto law = Law::make(sys, p);
  using C = std::remove_cvref_t<decltype(observer_based(sys, l.value(), law.value(), limits).value())>;
  if (!l) return Result<C>(l.error());
  if (!law) return Result<C>(law.error());
  return observer_based(sys, *l, *law, limits);
}

/// Super-twisting on the suggested surface (Levant 1993). k1 is matched to the boundary layer the
/// suggestion found stable: at |S| = φ the term k1√|S| equals K, the layer's output at its edge
/// (k1 = K/√φ), so the sampled loop keeps the layer's slope; k2 = 1.1 Δ̇ (Levant's k2 > C,
/// input-referred) with Δ̇ = 2πf·K the rate of a model error of size K at f = 50 Hz. `scale`
/// multiplies k2; the integrator is bounded by the command range's upper limit.
[[nodiscard]] inline auto super_twisting_smc(const Model& sys, const SlidingModeSuggestion<double, up_to<max_states>>& d,
                                             double scale = 1, Limits<double> limits = command_limits) {
  auto l = place_observer_poles(sys, d.poles());
  const double k = d.params.switching.gain;
  SuperTwistingLawParams<double> p;
  p.surface = d.params.surface;
  p.switching.k1 = k / std::sqrt(d.params.switching.boundary_layer);
  p.switching.k2 = scale * 1.1 * 2 * std::numbers::pi * f_ref * k;
  p.switching.integrator_limit = limits.hi;
  p.switching.sample_time = T;
  using Law = SuperTwistingLaw<double, up_to<max_states>>;
  auto law = Law::make(sys, p);
  using C = std::remove_cvref_t<decltype(observer_based(sys, l.value(), law.value(), limits).value())>;
  if (!l) return Result<C>(l.error());
  if (!law) return Result<C>(law.error());
  return observer_based(sys, *l, *law, limits);
}

/// The tuned controller's parameters: log10 λ, log10 K, log10 φ and the observer speed s_o
/// (observer poles z = exp(−s_o λ T), as suggest_sliding_mode places them).
struct TunedSmc {
  double lambda = 0, gain = 0, boundary_layer = 0, observer_speed = 0;
};

/// The period memory of docs/repetitive.md on a 50 Hz reference at 4 kHz (N = 80), learning gain
/// kr, phase lead m, Q = [1/4, 1/2, 1/4], the reference preview the wrapped controller gets.
struct Learning {
  double gain = 0;  ///< kr, in the wrapped controller's output unit per µm
  int lead = 0;     ///< m, samples
  double limit = 0; ///< |u_rc| bound
  double period = fs / f_ref;  ///< N, samples
  double q0 = 0.5;             ///< Q = ρ [q1, q0, q1], q1 = (1 − q0)/2: 0.5 is [1/4, 1/2, 1/4], 1 is Q = ρ
  double dc = 1;               ///< ρ = Q(1): 1 holds a constant, below 1 the memory leaks
  [[nodiscard]] std::array<double, 2> q() const noexcept { return {dc * q0, dc * (1 - q0) / 2}; }
};
template <Controller C>
[[nodiscard]] auto with_learning(C c, const Learning& l, int preview) {
  RepetitiveParams<double> p;
  p.period = l.period;
  p.gain = l.gain;
  p.lead = l.lead;
  p.limit = l.limit;
  p.preview = preview;
  p.q = l.q();
  return make_repetitive<256>(std::move(c), p);
}

/// The boundary-layer law with parameters `x` on the compensated model, its command a
/// displacement [µm] for the inverse (the feedback part of `compensated_smc`).
[[nodiscard]] inline auto compensated_feedback(const Model& sys, const TunedSmc& x) {
  SlidingModeParams<double, SwitchingParams<double>> p;
  p.surface.lambda = x.lambda;
  p.surface.sample_time = T;
  p.switching.gain = x.gain;
  p.switching.boundary_layer = x.boundary_layer;
  std::array<std::complex<double>, max_states> z{};
  for (int i = 0; i < int(sys.order()); ++i)
    z[std::size_t(i)] = std::exp(-x.observer_speed * x.lambda * T * (1.0 + 0.05 * i));  // distinct poles
  auto l = place_observer_poles(sys, std::span<const std::complex<double>>(z.data(), std::size_t(sys.order())));
  using Law = SlidingModeLaw<double, up_to<max_states>, Saturation>;
  auto law = Law::make(sys, p);
  // The law's command is a displacement [µm] the inverse turns into volts: its limits are the
  // inverse's range, the volts are limited by the compensator.
  const Limits<double> v_limits{-1e3, 1e3};
  using C = std::remove_cvref_t<decltype(observer_based(sys, l.value(), law.value(), v_limits).value())>;
  if (!l) return Result<C>(l.error());
  if (!law) return Result<C>(law.error());
  return observer_based(sys, *l, *law, v_limits);
}

/// The boundary-layer law with parameters `x` on the compensated model, behind the inverse; with
/// a period memory in front of the inverse when `learning` is given.
template <bool Learn = false>
[[nodiscard]] inline auto compensated_smc(const Model& sys, const PiInverse& inverse, const TunedSmc& x,
                                          const Learning& learning = {}, int preview = 0) {
  using Fb0 = std::remove_cvref_t<decltype(compensated_feedback(sys, x).value())>;
  using Fb = std::conditional_t<Learn, std::remove_cvref_t<decltype(with_learning(std::declval<Fb0>(), learning, 0).value())>, Fb0>;
  using C = InverseCompensated<Fb, PiInverse>;
  auto fb = compensated_feedback(sys, x);
  if (!fb) return Result<C>(fb.error());
  if constexpr (Learn) {
    auto rc = with_learning(std::move(*fb), learning, preview);
    if (!rc) return Result<C>(rc.error());
    return make_inverse_compensated(std::move(*rc), inverse, 1.0, command_limits);
  } else {
    return make_inverse_compensated(std::move(*fb), inverse, 1.0, command_limits);
  }
}

/// Controller `c`, designed on the compensated model (its output in µm), behind the inverse: the
/// actuator sees the inverse's volts, clamped to ±4 V.
template <Controller C>
[[nodiscard]] Result<InverseCompensated<C, PiInverse>> behind_inverse(C c, const PiInverse& inverse) {
  return make_inverse_compensated(std::move(c), inverse, 1.0, command_limits);
}

/// A linear controller's frequency response C(e^{jθ}) from e = r − y to u, from its impulse
/// response: stepped from reset with r = 0 and y = −ε δ(k − k0), minus its output for y = 0, over ε.
/// Exact while the controller is linear for that input (the boundary-layer law inside its layer,
/// no clamp reached) and its response has died out within the taps.
struct ImpulseResponse {
  std::vector<double> h;
  [[nodiscard]] std::complex<double> operator()(double theta) const noexcept {
    std::complex<double> c = 0;
    const std::complex<double> zi = std::polar(1.0, -theta);
    std::complex<double> p = 1;
    for (double v : h) c += v * p, p *= zi;
    return c;
  }
};
template <Controller C>
[[nodiscard]] ImpulseResponse impulse_response(C c, int taps) {
  constexpr double eps = 1e-3;
  constexpr int k0 = 8;  // past the first samples after reset (a controller may start from them)
  const auto n = static_cast<std::size_t>(taps + k0);
  std::vector<double> base(n), h(n);
  c.reset();
  for (auto& v : base) v = c.step(0, 0);
  c.reset();
  for (std::size_t k = 0; k < n; ++k) h[k] = (c.step(0, k == std::size_t(k0) ? -eps : 0) - base[k]) / eps;
  h.erase(h.begin(), h.begin() + k0);
  return {std::move(h)};
}

/// m and kr of a period memory at the controller's output, from repetitive_design.hpp on the
/// linear learning path P = G/(1 + G C): G the plant seen from the controller's output (µm per
/// unit of it; a model or a measured response), C the feedback controller's response, Q the
/// memory's own (`memory.q0`). m is `suggest_repetitive`'s on the nominal G;
/// kr the largest gain (≤ the nominal suggestion) whose margin 1 − max|Q (1 − kr e^{jωm} P)| is at
/// least `min_margin` on every G·g, g in `gains` (the gain uncertainty the memory must tolerate).
struct LearningDesign {
  Learning learning;
  double nominal_gain = 0;              ///< kr suggested for the nominal G alone
  std::vector<double> margins;          ///< at the chosen kr, one per entry of `gains`
};
[[nodiscard]] inline Result<LearningDesign> design_learning(const std::function<std::complex<double>(double)>& g,
                                                            const ImpulseResponse& c, const Learning& memory,
                                                            std::span<const double> gains, double min_margin) {
  const double period = memory.period;
  auto plant = [&g](double gain) {
    return [&g, gain](double theta) noexcept { return gain * g(theta); };
  };
  const std::array<double, 2> q = memory.q();
  RepetitiveDesignOptions<double> o;
  o.sample_rate_hz = fs;
  o.grid = 1024;
  o.min_margin = min_margin;
  auto s = suggest_repetitive<double, 1>(plant(1.0), c, period, q, o);
  if (!s) return s.error();
  LearningDesign d;
  d.nominal_gain = s->gain;
  d.learning = memory;
  d.learning.gain = s->gain;
  d.learning.lead = s->lead;
  for (double kr = s->gain; kr > 1e-3 * s->gain; kr *= 0.97) {
    d.margins.clear();
    bool ok = true;
    for (double gain : gains) {
      auto r = analyse_repetitive<double, 1>(learning_path<double>(plant(gain), c), period, kr, s->lead, q, fs, o.grid);
      if (!r) return r.error();
      d.margins.push_back(r->margin);
      ok = ok && r->margin >= min_margin;
    }
    d.learning.gain = kr;
    if (ok) return d;
  }
  return make_error(ErrorCode::unstable, "design_learning: no kr keeps margin ", min_margin, " at lead ", s->lead,
                    " on every gain");
}

/// The learning path measured: d(k) = a sin(θk) added to the output of `fb` (r = 0), through the
/// rig's one-sample delay into `plant`, y/d by a DFT over the second half of 8000 samples.
template <Controller Fb, Plant P>
[[nodiscard]] std::complex<double> measure_path(Fb fb, P plant, double theta, double a) {
  fb.reset();
  plant.reset();
  constexpr int n = 8000;
  double y = 0, u_prev = 0;
  std::complex<double> yy = 0, dd = 0;
  for (int k = 0; k < n; ++k) {
    const double d = a * std::sin(theta * k);
    const double u = fb.step(0, y) + d;
    y = plant.step(u_prev);
    u_prev = u;
    if (k >= n / 2) yy += y * std::polar(1.0, -theta * k), dd += d * std::polar(1.0, -theta * k);
  }
  return yy / dd;
}

/// G seen by a memory at `fb`'s output, measured as a user would on the rig: P = y/d by a sine of
/// `a` at θ_h = hπ/80, h = 0 … 80 (0, 25, …, 2000 Hz at 4 kHz; the two ends moved inside (0, π)),
/// then G = P/(1 − P C), C `fb`'s response; linear interpolation in between.
struct MeasuredPath {
  std::vector<std::complex<double>> g;
  [[nodiscard]] std::complex<double> operator()(double theta) const noexcept {
    const double x = std::clamp(theta / (std::numbers::pi / 80), 0.0, 80.0);
    const int i = std::min(int(x), 79);
    return g[std::size_t(i)] + (x - i) * (g[std::size_t(i + 1)] - g[std::size_t(i)]);
  }
};
template <Controller Fb, Plant P>
[[nodiscard]] MeasuredPath measure_learning_path(const Fb& fb, const P& plant, const ImpulseResponse& c, double a) {
  MeasuredPath m;
  for (int h = 0; h <= 80; ++h) {
    const double th = std::clamp(h * std::numbers::pi / 80, std::numbers::pi / 160, std::numbers::pi - 0.01);
    const auto p = measure_path(fb, plant, th, a);
    m.g.push_back(p / (1.0 - p * c(th)));
  }
  return m;
}

/// The actuator's quasi-static range: a triangle of ±`volts` at `hz`, open loop from rest, for
/// `periods` periods; the least and largest displacement after the first (the virgin curve).
struct Span {
  double lo = 0, hi = 0;  ///< µm
};
[[nodiscard]] inline Span quasi_static_span(Actuator a, double volts, double hz, int periods) {
  a.reset();
  const long per = std::lround(fs / hz);
  Span s{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (long k = 0; k < per * periods; ++k) {
    const double u = volts * 2 / std::numbers::pi * std::asin(std::sin(2 * std::numbers::pi * hz * double(k) * T));
    const double y = a.step(u);
    if (k >= per) s.lo = std::min(s.lo, y), s.hi = std::max(s.hi, y);
  }
  return s;
}

/// What clipping A sin(θ) to [lo, hi] alone costs: RMS and max of the clipped part, % of A.
struct ClipCost {
  double rms_percent = 0, max_percent = 0;
};
[[nodiscard]] inline ClipCost clipping_cost(double amplitude, Span s) {
  constexpr int n = 4000;
  double sq = 0, mx = 0;
  for (int k = 0; k < n; ++k) {
    const double r = amplitude * std::sin(2 * std::numbers::pi * k / n);
    const double e = r - std::clamp(r, s.lo, s.hi);
    sq += e * e;
    mx = std::max(mx, std::abs(e));
  }
  return {100 * std::sqrt(sq / n) / amplitude, 100 * mx / amplitude};
}

}  // namespace demo
