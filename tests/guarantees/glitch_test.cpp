// Guarantee: one glitch sample — of any finite or non-finite magnitude, on the reference or on
// the measurement — never disables a controller.
//
// Every controller runs on the thesis's plant (model/presets/mou2002.hpp, the delay-free
// reading, 10 % weaker than the model so that the nominal error is the loop's own, not
// rounding; the compensated controllers on the same plant behind a Prandtl–Ishlinskii
// hysteresis) and tracks 20 µm at 50 Hz, sampled at 4 kHz. At sample k_g one input is replaced
// by a glitch g ∈ {1e3, 1e8, 1e12, 1e300, 1e308, inf, nan} (in float the two largest are inf).
// Each controller is given the sensor's measurement range, ±200 µm (ten times the reference).
// Then at every sample the output is finite and inside the ±4 V limits, the glitch sample is
// flagged (`out_of_range` or `non_finite_input`), and the RMS error over samples
// k_g + 400 … k_g + 800 is at most twice the glitch-free run's over the same window.
//
// A second table runs the same glitches with the default range (±inf, today's behaviour): a
// finite glitch is then a measurement like any other. There the output must still be finite
// and within its limits at every sample; the recovery figures are printed, not checked.

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <type_traits>
#include <vector>

#include "magctl/control/compensated.hpp"
#include "magctl/control/design.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "magctl/sim/reference.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::made;
namespace mou = magctl::presets::mou2002;
using magctl::sim::PrandtlIshlinskii;
using magctl::sim::PrandtlIshlinskiiInverse;
using magctl::sim::PrandtlIshlinskiiParams;

namespace {

constexpr double amplitude_um = 20, frequency_hz = 50, fs = 4000;
constexpr long glitch_at = 2000;                      // 0.5 s: every loop has settled
constexpr long window_begin = glitch_at + 400, window_end = glitch_at + 800;
constexpr double sensor_range_um = 200;               // the measurement range given to every controller
constexpr double plant_gain = 0.9;                    // the actuator is 10 % weaker than the model

double reference(long k) { return amplitude_um * std::sin(2 * std::numbers::pi * frequency_hz * double(k) / fs); }

enum class Channel { reference, measurement };

template <class S>
std::array<S, 7> glitches() {
  return {S(1e3), S(1e8), S(1e12), static_cast<S>(1e300), static_cast<S>(1e308), std::numeric_limits<S>::infinity(),
          std::numeric_limits<S>::quiet_NaN()};
}
constexpr std::array<const char*, 7> glitch_names{"1e3", "1e8", "1e12", "1e300", "1e308", "inf", "nan"};

/// The thesis's model, and the plant: the same dynamics with `plant_gain` times its input gain.
template <class S>
DiscreteStateSpace<S, 2> plant_model() {
  const auto m = mou::delay_free_state_space<S>();
  return made(DiscreteStateSpace<S, 2>::make(m.A(), (m.B() * S(plant_gain)).eval(), m.C(), (m.D() * S(plant_gain)).eval(),
                                             m.sample_time()));
}

/// Al Janaideh's example PI (IEEE CSM 2023) with weights ×5: 41 µm at 4 V.
template <class S>
PrandtlIshlinskiiParams<S, 8> hysteresis() {
  const double r[] = {0, 0.45, 0.9, 1.35, 1.8, 2.25, 2.7};
  const double p[] = {0.72, 0.6, 0.48, 0.36, 0.24, 0.12, 0.012};
  PrandtlIshlinskiiParams<S, 8> out{};
  out.operators = 7;
  for (std::size_t j = 0; j < 7; ++j) {
    out.thresholds[j] = S(r[j]);
    out.weights[j] = S(5 * p[j]);
  }
  return out;
}

/// y = L(H(u)/g): hysteresis H (volts → µm) scaled by 1/g into the linear plant L.
template <class S>
struct HystereticPlant {
  using scalar_type = S;
  PrandtlIshlinskii<S, 8> h;
  DiscretePlant<S, 2> linear;
  S g;
  S step(S u) noexcept { return linear.step(h.step(u) / g); }
  [[nodiscard]] S output() const noexcept { return linear.output(); }
};

template <class S>
DiscretePlant<S, 2> linear_plant() {
  return made(DiscretePlant<S, 2>::make(plant_model<S>()));
}

/// What one run showed.
struct Run {
  bool finite_and_limited = true;
  bool flagged = true;
  double rms = 0;  // over [window_begin, window_end)
};

/// u = c.step(r(k + h), y); y = plant.step(u), with one glitch at k = glitch_at on `channel`
/// (none if `glitch` is 0).
template <class C, class P>
Run run(C c, P plant, Channel channel, typename C::scalar_type glitch, bool with_glitch) {
  using S = typename C::scalar_type;
  Run out;
  int h = 0;
  if constexpr (requires { c.horizon(); }) h = c.horizon();
  S y = plant.output();
  double sum = 0;
  for (long k = 0; k < window_end; ++k) {
    S r = S(reference(k + h));
    S y_in = y;
    const bool now = with_glitch && k == glitch_at;
    if (now) (channel == Channel::reference ? r : y_in) = glitch;
    const S u = c.step(r, y_in);
    if (!(std::isfinite(u) && std::abs(u) <= S(4))) out.finite_and_limited = false;
    if (now && !has(c.faults(), Fault::non_finite_input | Fault::out_of_range)) out.flagged = false;
    y = plant.step(u);
    const double e = reference(k) - double(y);
    if (k >= window_begin) sum += e * e;
  }
  out.rms = std::sqrt(sum / double(window_end - window_begin));
  return out;
}

template <class S>
Vec<S, 2> thesis_gain(const DiscreteStateSpace<S, 2>& m) {
  const std::array<std::complex<S>, 2> s{std::complex<S>(S(-5), S(0)), std::complex<S>(S(-5), S(0))};
  return made(place_observer_poles_from_s<S, 2>(m, s));
}

/// φ* = D K (2/T + 2λ), the relay's band on the thesis model (docs/control.md).
double relay_band(double K) { return 7.56088 * K * (2 * fs + 2 * 10); }

template <class S>
Limits<S> range_of(bool ranged) {
  return ranged ? Limits<S>{S(-sensor_range_um), S(sensor_range_um)} : Limits<S>{};
}

template <class S, class Law>
auto observer_controller(const Law& law, bool ranged) {
  const auto model = mou::delay_free_state_space<S>();
  ObserverControllerOptions options;
  options.measurement_range = range_of<double>(ranged);
  return made(make_observer_controller(made(LuenbergerObserver<S, 2>::make(model, thesis_gain(model))), law,
                                       mou::command_limits<S>(), options));
}

template <class S>
auto boundary_layer_law() {
  SlidingModeParams<S> p;
  p.surface.lambda = S(10);
  p.switching = {S(2), S(2 * relay_band(2))};
  return made(SlidingModeLaw<S, 2, Saturation>::make(mou::delay_free_state_space<S>(), p));
}

template <class S>
auto variable_gain_law() {
  VariableGainSmcParams<S> p;
  p.surface.lambda = S(10);
  p.switching.a = S(1.2);
  p.switching.gain_min = S(0.05);
  p.switching.gain_max = S(1);
  p.switching.boundary_layer = S(2 * relay_band(1));
  p.switching.boundary_layer_min = S(0.05 * relay_band(1));
  return made(VariableGainSlidingModeLaw<S, 2, TimeVaryingLayer>::make(mou::delay_free_state_space<S>(), p));
}

template <class S>
auto super_twisting_law() {
  SuperTwistingLawParams<S> p;
  p.surface.lambda = S(10);
  p.switching.k1 = S(1e-3);
  p.switching.k2 = S(100);
  return made(SuperTwistingLaw<S, 2>::make(mou::delay_free_state_space<S>(), p));
}

template <class S>
PidParams<S> pid_params(bool ranged) {
  PidSpec<S> spec;
  spec.structure = PidStructure::pi;
  spec.limits = mou::command_limits<S>();
  PidParams<S> p = made(suggest_pid(mou::delay_free_state_space<S>(), 0, spec)).params;
  p.measurement_range = range_of<S>(ranged);
  return p;
}

template <class S>
IncrementalPidParams<S> incremental_params(bool ranged) {
  const PidParams<S> p = pid_params<S>(ranged);
  return {.kp = p.kp, .ki = p.ki, .kd = p.kd, .sample_time = p.sample_time, .limits = p.limits,
          .measurement_range = p.measurement_range};
}

/// One controller's row of the table: every glitch on both channels.
template <class Make, class MakePlant>
void table_row(const char* name, bool ranged, Make&& make, MakePlant&& make_plant, int& failures) {
  using C = decltype(make(ranged));
  using S = typename C::scalar_type;
  const Run nominal = run(make(ranged), make_plant(), Channel::reference, S(0), false);
  std::string line;
  char buf[64];
  for (const Channel ch : {Channel::reference, Channel::measurement}) {
    const auto gs = glitches<S>();
    for (std::size_t i = 0; i < gs.size(); ++i) {
      const Run g = run(make(ranged), make_plant(), ch, gs[i], true);
      const double ratio = g.rms / nominal.rms;
      const bool recovered = ratio <= 2;
      std::snprintf(buf, sizeof buf, " %s%s", (g.finite_and_limited ? "" : "!"),
                    recovered ? (ratio < 1.005 ? "1" : "<2") : (ratio < 1e3 ? "X" : "XX"));
      if (!recovered) std::snprintf(buf, sizeof buf, " %s%.3g", g.finite_and_limited ? "" : "!", ratio);
      line += buf;
      INFO(name << (ranged ? " (range ±200 um)" : " (default range)") << ", glitch " << glitch_names[i] << " on "
                << (ch == Channel::reference ? "r" : "y") << ": RMS " << g.rms << " um after, " << nominal.rms
                << " um nominal");
      CHECK(g.finite_and_limited);
      if (ranged) {
        CHECK(g.flagged);
        CHECK(g.rms <= 2 * nominal.rms);
      }
      if (!recovered) ++failures;
    }
    line += " |";
  }
  std::printf("glitch_test (%s, %s) %-34s nominal %.3g um:%s\n", std::is_same_v<S, float> ? "float" : "double",
              ranged ? "range +-200" : "default range", name, nominal.rms, line.c_str());
}

}  // namespace

TEMPLATE_TEST_CASE("One glitch sample on r or y: outputs finite and limited, flagged, error back within 2x in 400 samples",
                   "[guarantees][glitch][control]", float, double) {
  using S = TestType;
  for (const bool ranged : {true, false}) {
    int failures = 0;
    std::printf("glitch_test columns: r: %s | y: same | (1: ratio < 1.005, <2: within 2x, else the ratio)\n",
                "1e3 1e8 1e12 1e300 1e308 inf nan");
    const auto linear = [] { return linear_plant<S>(); };
    table_row("observer + boundary-layer SMC", ranged,
              [](bool rg) { return observer_controller<S>(boundary_layer_law<S>(), rg); }, linear, failures);
    table_row("observer + variable-gain SMC", ranged,
              [](bool rg) { return observer_controller<S>(variable_gain_law<S>(), rg); }, linear, failures);
    table_row("observer + super-twisting", ranged,
              [](bool rg) { return observer_controller<S>(super_twisting_law<S>(), rg); }, linear, failures);
    table_row("PI (suggest_pid)", ranged, [](bool rg) { return made(Pid<S>::make(pid_params<S>(rg))); }, linear,
              failures);
    table_row("incremental PI", ranged, [](bool rg) { return made(IncrementalPid<S>::make(incremental_params<S>(rg))); },
              linear, failures);
    // Compensated: the SMC designed on the model, behind the PI inverse, on the hysteretic plant.
    const S g = S(7.56);
    const auto hysteretic = [g] {
      return HystereticPlant<S>{made(PrandtlIshlinskii<S, 8>::make(hysteresis<S>())), linear_plant<S>(), g};
    };
    table_row("inverse-compensated SMC", ranged,
              [g](bool rg) {
                return made(make_inverse_compensated(observer_controller<S>(boundary_layer_law<S>(), rg),
                                                     made(PrandtlIshlinskiiInverse<S, 8>::make(hysteresis<S>())), g));
              },
              hysteretic, failures);
    table_row("inverse-compensated super-twisting", ranged,
              [g](bool rg) {
                return made(make_inverse_compensated(observer_controller<S>(super_twisting_law<S>(), rg),
                                                     made(PrandtlIshlinskiiInverse<S, 8>::make(hysteresis<S>())), g));
              },
              hysteretic, failures);
    // Feed-forward: the inverse on r (µm → V, the plant's static part gives H(u)/g = r/g), PI on the rest.
    const auto hysteretic_ff = [] {
      return HystereticPlant<S>{made(PrandtlIshlinskii<S, 8>::make(hysteresis<S>())), linear_plant<S>(), S(23.86)};
    };
    table_row("hysteresis feed-forward + PI", ranged,
              [](bool rg) {
                return made(make_hysteresis_feedforward(made(Pid<S>::make(pid_params<S>(rg))),
                                                        made(PrandtlIshlinskiiInverse<S, 8>::make(hysteresis<S>()))));
              },
              hysteretic_ff, failures);
    std::printf("glitch_test (%s, %s): %d of %d glitch runs not back within 2x\n",
                std::is_same_v<S, float> ? "float" : "double", ranged ? "range +-200" : "default range", failures,
                8 * 14);
  }
}

TEMPLATE_TEST_CASE("A reference whose level no measurement range admits is refused by its factory",
                   "[guarantees][glitch][sim]", float, double) {
  using S = TestType;
  const S big = std::is_same_v<S, float> ? S(1e30) : static_cast<S>(1e308);
  const auto refused = [](const auto& r, const char* name) {
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(magctl::test::mentions(r.error(), name));
  };
  refused(sim::Sine<S>::make({.amplitude = big, .frequency_hz = 50, .sample_time = S(2.5e-4)}), "amplitude");
  refused(sim::Sine<S>::make({.amplitude = 1, .frequency_hz = 50, .sample_time = S(2.5e-4), .offset = -big}), "offset");
  refused(sim::Square<S>::make({.amplitude = big, .frequency_hz = 50, .sample_time = S(2.5e-4)}), "amplitude");
  CHECK(sim::Sine<S>::make({.amplitude = 20, .frequency_hz = 50, .sample_time = S(2.5e-4)}).ok());
}
