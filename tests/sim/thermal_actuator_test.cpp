// The actuator that warms up (sim/thermal_actuator.hpp), against oracles that do not use its
// code: the closed-form response of the first-order thermal model, the plain Jiles–Atherton
// actuator (at T0, and made with the moved parameters at another temperature), the published
// laws written out here, and α ℓ ΔT.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/core/concepts.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "magctl/sim/thermal_actuator.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace magctl;
using namespace magctl::sim;
using namespace magctl::test;

static_assert(Plant<ThermalActuator<double>>);
static_assert(Plant<ThermalActuator<float>>);

namespace {

constexpr double sample_time = 1.0 / 4000.0;

/// The preset at the reference temperature, held at `temperature` (no self-heating).
template <class S>
ThermalActuatorParams<S> held_at(double temperature) {
  ThermalActuatorParams<S> p{};
  p.actuator = terfenol_actuator(S(sample_time));
  p.thermal.coil_resistance = S(0);
  p.thermal.ambient_temperature = S(temperature);
  p.thermal.initial_temperature = S(temperature);
  return p;
}

double command(int k) { return 3.0 * std::sin(2 * std::numbers::pi * 50.0 * k * sample_time); }

/// The first-harmonic amplitude of y over periods 8 … 13 of a 50 Hz sine, per volt.
template <class P>
double sine_gain(P& plant, double amplitude) {
  constexpr int per = 80;
  double s = 0, c = 0;
  for (int k = 0; k < 14 * per; ++k) {
    const double v = double(plant.step(amplitude * command(k) / 3.0));
    if (k < 8 * per) continue;
    const double phase = 2 * std::numbers::pi * k / per;
    s += v * std::sin(phase);
    c += v * std::cos(phase);
  }
  const double n = 6.0 * per;
  return std::hypot(2 * s / n, 2 * c / n) / amplitude;
}

}  // namespace

TEMPLATE_TEST_CASE("ThermalActuator: the temperature follows the closed-form first-order response", "[sim]", float,
                   double) {
  using S = TestType;
  ThermalActuatorParams<S> p{};
  p.actuator = terfenol_actuator(S(sample_time));
  const double r_th = 5, c_th = 40, r_coil = 5, g_i = 1.5, t_amb = 22;
  p.thermal.thermal_resistance = S(r_th);
  p.thermal.heat_capacity = S(c_th);
  p.thermal.coil_resistance = S(r_coil);
  p.thermal.current_per_volt = S(g_i);
  p.thermal.ambient_temperature = S(t_amb);
  p.thermal.initial_temperature = S(t_amb);
  auto plant = made(ThermalActuator<S>::make(p));
  const double u = 2.0, power = r_coil * (g_i * u) * (g_i * u), tau = r_th * c_th;
  const double tol = std::is_same_v<S, float> ? 1e-4 : 1e-9;
  double worst = 0;
  for (int k = 1; k <= 4000 * 30; ++k) {
    plant.step(S(u));
    const double t = k * sample_time;
    const double closed = t_amb + power * r_th * (1 - std::exp(-t / tau));
    worst = std::max(worst, std::abs(double(plant.temperature()) - closed));
  }
  INFO("largest error " << worst << " K over 30 s (rise " << power * r_th * (1 - std::exp(-30 / tau)) << " K)");
  CHECK(worst < tol);
}

TEST_CASE("ThermalActuator: an ambient step relaxes the rod with the thermal time constant", "[sim]") {
  ThermalActuatorParams<double> p = held_at<double>(20);
  p.thermal.thermal_resistance = 2;
  p.thermal.heat_capacity = 5;  // τ = 10 s
  p.thermal.ambient_step_count = 2;
  p.thermal.ambient_steps[0] = {1.0, 45.0};
  p.thermal.ambient_steps[1] = {6.0, 30.0};
  auto plant = made(ThermalActuator<double>::make(p));
  const double tau = 10;
  double worst = 0;
  for (int k = 1; k <= 4000 * 12; ++k) {
    plant.step(0.0);
    const double t = k * sample_time;
    double closed = 20;
    if (t > 1.0) closed = 45 + (20 - 45) * std::exp(-(t - 1.0) / tau);
    if (t > 6.0) {
      const double at6 = 45 + (20 - 45) * std::exp(-5.0 / tau);
      closed = 30 + (at6 - 30) * std::exp(-(t - 6.0) / tau);
    }
    worst = std::max(worst, std::abs(plant.temperature() - closed));
  }
  CHECK(worst < 1e-9);
  CHECK(plant.ambient_temperature() == 30.0);
}

TEST_CASE("ThermalActuator: at T0 without heating it is the Jiles-Atherton actuator, sample for sample", "[sim]") {
  auto thermal = made(ThermalActuator<double>::make(held_at<double>(20)));
  auto plain = made(JilesAthertonActuator<double>::make(terfenol_actuator(sample_time)));
  CHECK(thermal.output() == 0.0);
  double worst = 0;
  for (int k = 0; k < 4000; ++k) {
    const double u = k % 211 == 0 ? std::numeric_limits<double>::quiet_NaN() : command(k) + 0.5 * std::sin(0.01 * k);
    const double a = thermal.step(u);
    const double b = plain.step(u);
    worst = std::max(worst, std::abs(a - b));
    REQUIRE(thermal.faults() == plain.faults());
  }
  CHECK(worst <= 1e-12);
  CHECK(thermal.temperature() == 20.0);
}

TEST_CASE("ThermalActuator: held at 50 degC it is the Jiles-Atherton actuator with the moved parameters", "[sim]") {
  const double temp = 50, t0 = 20, tc = 380;
  const double f_m = std::pow(1 - (temp - t0) / (tc - t0), 0.5);  // β_M = 0.5
  const double f_l = 1 - (temp - t0) / (tc - t0);                 // β_λ = 1
  auto thermal = made(ThermalActuator<double>::make(held_at<double>(temp)));
  JilesAthertonParams<double> moved = terfenol_actuator(sample_time);
  moved.saturation_magnetisation *= f_m;
  moved.anhysteretic_shape *= f_m;
  moved.pinning *= f_m;
  moved.saturation_magnetostriction *= f_l;
  auto plain = made(JilesAthertonActuator<double>::make(moved));
  CHECK(thermal.magnetic_factor() == Approx(f_m).epsilon(1e-14));
  CHECK(thermal.magnetostriction_factor() == Approx(f_l).epsilon(1e-14));
  // The rest point at 50 degC relative to the one at T0: the offset, taken off before comparing.
  const double offset = thermal.output();
  CHECK(thermal.strain() == Approx(plain.strain()).epsilon(1e-12));
  double worst = 0, largest = 0;
  for (int k = 0; k < 4000; ++k) {
    const double u = command(k) + 0.5 * std::sin(0.01 * k);
    const double a = thermal.step(u) - offset;
    const double b = plain.step(u);
    worst = std::max(worst, std::abs(a - b));
    largest = std::max(largest, std::abs(b));
  }
  INFO("largest difference " << worst << " um on outputs up to " << largest << " um");
  CHECK(worst < 1e-9 * largest);
  CHECK(thermal.magnetisation() == Approx(plain.magnetisation()).epsilon(1e-12));
  CHECK(thermal.field() == Approx(plain.field()).epsilon(1e-12));
}

TEST_CASE("ThermalActuator: the strain ratio at T against T0 is the law lambda_s(T) = lambda_s0 (1 - x)", "[sim]") {
  const double t0 = 20, tc = 380;
  for (const double temp : {35.0, 50.0, 80.0}) {
    const double law = 1 - (temp - t0) / (tc - t0);
    // The saturation strain: a 200 V command (1.6 MA/m, m within 0.5 % of 1) at T and at T0.
    auto hot = made(ThermalActuator<double>::make(held_at<double>(temp)));
    auto ref = made(ThermalActuator<double>::make(held_at<double>(t0)));
    for (int k = 0; k < 400; ++k) {
      hot.step(200.0 * k / 399.0);
      ref.step(200.0 * k / 399.0);
    }
    INFO("T = " << temp << " degC");
    CHECK(hot.strain() / ref.strain() == Approx(law).epsilon(0.01));
    // The small-signal gain of a 3 V, 50 Hz sine with the magnetic law off (β_M = 0): the law
    // itself; with it on the field scaling moves the operating point a little (docs/plants.md).
    auto p = held_at<double>(temp);
    p.thermal.magnetisation_exponent = 0;
    auto lambda_only = made(ThermalActuator<double>::make(p));
    auto cold = made(ThermalActuator<double>::make(held_at<double>(t0)));
    const double g_ref = sine_gain(cold, 3.0);
    CHECK(sine_gain(lambda_only, 3.0) / g_ref == Approx(law).epsilon(1e-9));
    auto full = made(ThermalActuator<double>::make(held_at<double>(temp)));
    CHECK(sine_gain(full, 3.0) / g_ref == Approx(law).epsilon(0.03));
  }
}

TEST_CASE("ThermalActuator: the thermal expansion offset is alpha l dT", "[sim]") {
  const double temp = 50, alpha = 12e-6, rod = 0.10;
  auto p = held_at<double>(temp);
  p.thermal.magnetisation_exponent = 0;
  p.thermal.magnetostriction_exponent = 0;
  auto hot = made(ThermalActuator<double>::make(p));
  auto cold = made(ThermalActuator<double>::make(held_at<double>(20)));
  const double expected = 1e6 * alpha * rod * (temp - 20);  // 36 µm
  CHECK(hot.output() == Approx(expected).epsilon(1e-12));
  double worst = 0;
  for (int k = 0; k < 2000; ++k) {
    const double u = command(k);
    worst = std::max(worst, std::abs(hot.step(u) - cold.step(u) - expected));
  }
  CHECK(worst < 1e-9);
}

TEST_CASE("ThermalActuator: heating under drive", "[sim]") {
  // The defaults: 3 V, 50 Hz (RMS 2.12 V) → 22.5 W, warming 30 K in 62 s (docs/plants.md).
  ThermalActuatorParams<double> p{};
  p.actuator = terfenol_actuator(sample_time);
  auto plant = made(ThermalActuator<double>::make(p));
  double t30 = -1;
  for (int k = 0; k < 4000 * 70 && t30 < 0; ++k) {
    plant.step(command(k));
    if (plant.temperature() >= 50.0) t30 = (k + 1) * sample_time;
  }
  const double closed = -200.0 * std::log(1 - 30 / (22.5 * 5));
  CHECK(t30 == Approx(closed).margin(0.05));
  CHECK(t30 == Approx(62.0).margin(0.5));
}

TEST_CASE("ThermalActuator: beyond the Curie point the laws clamp and the step says so", "[sim]") {
  ThermalActuatorParams<double> p{};
  p.actuator = terfenol_actuator(sample_time);
  p.thermal.coil_resistance = 1e5;  // 2.25 MW: past Tc within a sample or two
  auto plant = made(ThermalActuator<double>::make(p));
  bool clamped = false;
  for (int k = 0; k < 400; ++k) {
    const double y = plant.step(command(k) + 1.0);
    REQUIRE(std::isfinite(y));
    clamped = clamped || has(plant.faults(), Fault::saturated);
  }
  CHECK(clamped);
  CHECK(plant.temperature() > 380.0);
}

TEST_CASE("ThermalActuator: make() rejects what is not physical", "[sim]") {
  const auto rejected = [](auto change) {
    ThermalActuatorParams<double> p{};
    p.actuator = terfenol_actuator(sample_time);
    change(p.thermal);
    return !ThermalActuator<double>::make(p).ok();
  };
  CHECK_FALSE(rejected([](auto&) {}));
  CHECK(rejected([](auto& t) { t.curie_temperature = 10; }));
  CHECK(rejected([](auto& t) { t.initial_temperature = 400; }));
  CHECK(rejected([](auto& t) { t.ambient_temperature = std::numeric_limits<double>::quiet_NaN(); }));
  CHECK(rejected([](auto& t) { t.ambient_temperature = -300; }));
  CHECK(rejected([](auto& t) { t.thermal_resistance = 0; }));
  CHECK(rejected([](auto& t) { t.heat_capacity = -1; }));
  CHECK(rejected([](auto& t) { t.coil_resistance = -1; }));
  CHECK(rejected([](auto& t) { t.magnetisation_exponent = -0.5; }));
  CHECK(rejected([](auto& t) { t.thermal_expansion = std::numeric_limits<double>::infinity(); }));
  CHECK(rejected([](auto& t) { t.ambient_step_count = 9; }));
  CHECK(rejected([](auto& t) {
    t.ambient_step_count = 2;
    t.ambient_steps[0] = {2.0, 30.0};
    t.ambient_steps[1] = {1.0, 40.0};
  }));
  CHECK(rejected([](auto& t) {
    t.ambient_step_count = 1;
    t.ambient_steps[0] = {1.0, 500.0};
  }));
  // The inner parameters are the Jiles–Atherton actuator's own checks.
  ThermalActuatorParams<double> p{};
  p.actuator = terfenol_actuator(sample_time);
  p.actuator.pinning = -1;
  CHECK_FALSE(ThermalActuator<double>::make(p).ok());
}

TEST_CASE("ThermalActuator: float follows double", "[sim]") {
  ThermalActuatorParams<double> pd{};
  pd.actuator = terfenol_actuator(sample_time);
  pd.thermal.heat_capacity = 0.5;  // warms ≈ 11 K in the run: the laws move
  ThermalActuatorParams<float> pf{};
  pf.actuator = terfenol_actuator(float(sample_time));
  pf.thermal.heat_capacity = 0.5f;
  auto d = made(ThermalActuator<double>::make(pd));
  auto f = made(ThermalActuator<float>::make(pf));
  double worst = 0;
  for (int k = 0; k < 8000; ++k) worst = std::max(worst, std::abs(d.step(command(k)) - double(f.step(float(command(k))))));
  INFO("float against double: " << worst << " um, temperature " << d.temperature() << " degC");
  CHECK(d.temperature() > 25.0);
  CHECK(worst < 0.02);
}

TEST_CASE("ThermalActuator: step() does not touch the heap", "[sim]") {
  ThermalActuatorParams<double> pd{};
  pd.actuator = terfenol_actuator(sample_time);
  pd.thermal.ambient_step_count = 1;
  pd.thermal.ambient_steps[0] = {0.1, 30.0};
  ThermalActuatorParams<float> pf{};
  pf.actuator = terfenol_actuator(float(sample_time));
  auto plant = made(ThermalActuator<double>::make(pd));
  auto plant_f = made(ThermalActuator<float>::make(pf));
  double sum = 0;
  start_counting_allocations();
  for (int k = 0; k < 1000; ++k) {
    const double u = k % 97 == 0 ? std::numeric_limits<double>::quiet_NaN() : command(k);
    sum += plant.step(u) + double(plant_f.step(float(u)));
  }
  plant.reset();
  const long counted = stop_counting_allocations();
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(counted == 0);
  start_counting_allocations();
  std::vector<double> probe(100);
  asm volatile("" : : "g"(probe.data()) : "memory");
  CHECK(stop_counting_allocations() > 0);
#else
  (void)counted;
#endif
  CHECK(std::isfinite(sum));
}
