// The Jiles–Atherton actuator (sim/jiles_atherton.hpp): each property against an oracle that
// does not use the plant's code — the Langevin function in long double from cosh/sinh, an
// implicit anhysteretic solved by bisection, the continuous step response of a second-order
// system, symmetry and return-point properties of the model, and a 1024-substep reference.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <numbers>
#include <type_traits>
#include <vector>

#include "magctl/core/concepts.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace magctl;
using namespace magctl::sim;
using namespace magctl::test;

static_assert(Plant<JilesAthertonActuator<double>>);
static_assert(Plant<JilesAthertonActuator<float>>);

namespace {

constexpr double sample_time = 1.0 / 4000.0;

/// L(x) = coth x − 1/x in long double from cosh and sinh (no series, no shared code).
long double langevin_ref(long double x) { return std::cosh(x) / std::sinh(x) - 1.0L / x; }

/// The bare magnetic model: no bias, no coil lag, no mechanics, H = 10 kA/m per volt.
template <class S>
JilesAthertonParams<S> bare(int substeps = 16) {
  JilesAthertonParams<S> p{};
  p.bias_field = S(0);
  p.field_per_volt = S(1e4);
  p.sample_time = S(sample_time);
  p.substeps = substeps;
  return p;
}

template <class S>
std::vector<double> sine_record(JilesAthertonParams<S> p, double amplitude, double frequency, int periods) {
  auto plant = made(JilesAthertonActuator<S>::make(p));
  const int per = static_cast<int>(std::lround(1.0 / (frequency * sample_time)));
  std::vector<double> y;
  for (int k = 0; k < periods * per; ++k)
    y.push_back(double(plant.step(S(amplitude * std::sin(2 * std::numbers::pi * k / per)))));
  return y;
}

double max_difference(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

}  // namespace

TEMPLATE_TEST_CASE("JilesAtherton: the Langevin function, series and closed form, matches coth x - 1/x", "[sim]",
                   float, double) {
  using S = TestType;
  // x = 1e-6 against the series x/3 − x³/45: coth x − 1/x cancels 12 digits there even in long double.
  CHECK(double(magctl::sim::detail::langevin(S(1e-6)).value) == Approx(1e-6 / 3 - 1e-18 / 45).epsilon(tol<S>(1e-14, 1e-6)));
  for (const double x : {1e-3, 0.05, 0.0999, 0.1001, 0.3, 0.4999, 0.5001, 1.0, 3.0, 20.0, 300.0}) {
    for (const double sx : {x, -x}) {
      const auto l = magctl::sim::detail::langevin(S(sx));
      const long double ref = langevin_ref(sx);
      // L'(x) = 1/x² − 1/sinh² x, by a central difference of the long double closed form.
      const long double h = 1e-5L * std::max(1.0L, std::abs(static_cast<long double>(sx)));
      const long double slope_ref = sx < 1e-2 && sx > -1e-2
                                        ? 1.0L / 3.0L - sx * sx / 15.0L
                                        : (langevin_ref(sx + h) - langevin_ref(sx - h)) / (2 * h);
      INFO("x = " << sx);
      CHECK(double(l.value) == Approx(double(ref)).epsilon(tol<S>(1e-12, 2e-6)));
      CHECK(double(l.slope) == Approx(double(slope_ref)).epsilon(tol<S>(1e-8, 2e-5)).margin(tol<S>(1e-12, 1e-6)));
    }
  }
  CHECK(magctl::sim::detail::langevin(S(0)).value == S(0));
  CHECK(magctl::sim::detail::langevin(S(0)).slope == Approx(1.0 / 3.0));
}

TEMPLATE_TEST_CASE("JilesAtherton: with c = 1 the magnetisation is the anhysteretic curve", "[sim]", float, double) {
  using S = TestType;
  // c = 1: M = M_an(H + α̃M), whatever k; with α̃ = 0 this is M_s L(H/a) in closed form, with
  // α̃ ≠ 0 the implicit equation, solved here by bisection in long double.
  for (const double alpha : {0.0, -0.01, 0.002}) {
    auto p = bare<S>(32);
    p.reversibility = S(1);
    p.pinning = S(alpha > 0 ? 5000 : 1);  // small k (with c = 1 k has no weight; α̃ > 0 needs k > 2α̃M_s)
    p.coupling = S(alpha);
    auto plant = made(JilesAthertonActuator<S>::make(p));
    const long double ms = 7.65e5L, a = 7012.0L;
    double worst = 0;
    for (int k = 1; k <= 400; ++k) {  // up to 8 V = 80 kA/m, slowly, then back down to 0
      const double u = k <= 200 ? 0.04 * k : 0.04 * (400 - k);
      plant.step(S(u));
      const long double h = 1e4L * u;
      long double lo = -ms, hi = ms;  // M − M_s L((H + α̃M)/a) is increasing in M for these α̃
      for (int it = 0; it < 200; ++it) {
        const long double mid = (lo + hi) / 2;
        const long double he = h + alpha * mid;
        const long double f = mid - (he == 0 ? 0.0L : ms * langevin_ref(he / a));
        (f > 0 ? hi : lo) = mid;
      }
      worst = std::max(worst, double(std::abs(double(plant.magnetisation()) - double((lo + hi) / 2))));
    }
    INFO("alpha = " << alpha << ", worst |M - M_an| = " << worst << " A/m");
    CHECK(worst < tol<S>(5.0, 50.0));  // of M_s = 7.65e5 A/m: 7e-6 (double), 7e-5 (float)
  }
}

TEMPLATE_TEST_CASE("JilesAtherton: the major loop is odd-symmetric and closes", "[sim]", float, double) {
  using S = TestType;
  // Bias 0: the loop between ±H_max must satisfy M_descending(H) = −M_ascending(−H) once the
  // initial curve is left behind, and a second cycle must retrace the first (return point).
  auto plant = made(JilesAthertonActuator<S>::make(bare<S>(8)));
  const int per = 400;
  std::vector<double> m;
  for (int k = 0; k < 4 * per; ++k) {
    plant.step(S(3.0 * std::sin(2 * std::numbers::pi * k / per)));  // ±30 kA/m: below saturation
    m.push_back(double(plant.magnetisation()));
  }
  double asymmetry = 0, retrace = 0, width = 0;
  for (int k = 0; k < per / 2; ++k) {
    asymmetry = std::max(asymmetry, std::abs(m[2 * per + k] + m[2 * per + per / 2 + k]));
    retrace = std::max(retrace, std::abs(m[2 * per + k] - m[3 * per + k]));
    width = std::max(width, std::abs(m[2 * per + k] - m[2 * per + per / 2 - k]));  // same H, both branches
  }
  INFO("asymmetry " << asymmetry << " A/m, retrace " << retrace << " A/m, M width " << width << " A/m");
  CHECK(width > 1e4);  // it is a loop, not a curve
  CHECK(asymmetry < tol<S>(20.0, 200.0));
  CHECK(retrace < tol<S>(20.0, 200.0));
}

TEST_CASE("JilesAtherton: a slowly rising field gives a monotone response", "[sim]") {
  // The preset from rest, 0 → 4 V in 4000 samples: M, the static strain and the displacement
  // after the mechanics never decrease (the guard keeps dM_irr/dH ≥ 0 for δ = +1).
  auto plant = made(JilesAthertonActuator<double>::make(terfenol_actuator(sample_time)));
  double m_prev = plant.magnetisation(), ys_prev = 0, y_prev = 0;
  for (int k = 1; k <= 4000; ++k) {
    const double y = plant.step(4.0 * k / 4000);
    REQUIRE(plant.magnetisation() >= m_prev);
    REQUIRE(plant.static_output() >= ys_prev);
    REQUIRE(y >= y_prev - 1e-12);
    m_prev = plant.magnetisation();
    ys_prev = plant.static_output();
    y_prev = y;
  }
  CHECK(y_prev > 30.0);  // it did move: tens of µm at 4 V
}

TEMPLATE_TEST_CASE("JilesAtherton: the mechanics' step response is the second-order one", "[sim]", float, double) {
  using S = TestType;
  // τ = 0 and a step of u: the static displacement reaches its final value Y at the end of the
  // first period and stays (H is constant afterwards), so the held input is Y/2 over [0, T)
  // (the period's mean) and Y after. The continuous response is Y (s(t)/2 + s(t − T)/2) with
  // s(t) = 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t); its peak overshoot is e^{−πζ/√(1−ζ²)}.
  for (const double zeta : {0.1, 0.3, 0.7}) {
    auto p = terfenol_actuator<S>(S(sample_time));
    p.coil_time_constant = S(0);
    p.natural_frequency_hz = S(10);
    p.damping_ratio = S(zeta);
    auto plant = made(JilesAthertonActuator<S>::make(p));
    const double w = 2 * std::numbers::pi * 10, wd = w * std::sqrt(1 - zeta * zeta);
    const auto s = [&](double t) {
      return t <= 0 ? 0.0
                    : 1 - std::exp(-zeta * w * t) * (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t));
    };
    double peak = 0, big_y = 0, worst = 0;
    for (int k = 0; k < 2000; ++k) {
      const double y = double(plant.step(S(1)));
      big_y = double(plant.static_output());
      const double t = (k + 1) * sample_time;
      worst = std::max(worst, std::abs(y - big_y * (s(t) / 2 + s(t - sample_time) / 2)));
      peak = std::max(peak, y);
    }
    const double overshoot = peak / big_y - 1;
    const double expected = std::exp(-std::numbers::pi * zeta / std::sqrt(1 - zeta * zeta));
    INFO("zeta = " << zeta << ", Y = " << big_y << " um, worst " << worst << " um");
    CHECK(worst < tol<S>(1e-9, 1e-4) * big_y);
    // The half-sample average lowers the peak by about (1 − cos(ω_d T/2))(1 + M_p)/M_p relative:
    // at f_n = 10 Hz, 7e-4 for ζ = 0.7 (less for smaller ζ).
    CHECK(overshoot == Approx(expected).epsilon(2e-3));
  }
}

TEMPLATE_TEST_CASE("JilesAtherton: zero input gives exactly zero output", "[sim]", float, double) {
  using S = TestType;
  auto plant = made(JilesAthertonActuator<S>::make(terfenol_actuator(S(sample_time))));
  CHECK(plant.output() == S(0));
  CHECK(double(plant.field()) == Approx(39.8e3));
  for (int k = 0; k < 1000; ++k) REQUIRE(plant.step(S(0)) == S(0));
  // After a cycle the rod is at another point of the loop: u = 0 is no longer y = 0 (remanence)…
  for (int k = 0; k < 80; ++k) plant.step(S(3 * std::sin(2 * std::numbers::pi * k / 80.0)));
  plant.step(S(0));
  // …and reset() brings back the rest state exactly.
  plant.reset();
  CHECK(plant.output() == S(0));
  for (int k = 0; k < 10; ++k) REQUIRE(plant.step(S(0)) == S(0));
}

TEMPLATE_TEST_CASE("JilesAtherton: a non-finite command is flagged and the last finite one held", "[sim]", float, double) {
  using S = TestType;
  auto plant = made(JilesAthertonActuator<S>::make(terfenol_actuator(S(sample_time))));
  auto twin = plant;
  const S inf = std::numeric_limits<S>::infinity();
  for (const S bad : {std::numeric_limits<S>::quiet_NaN(), inf, -inf}) {
    plant.step(S(1.5));
    twin.step(S(1.5));
    CHECK(plant.faults() == Fault::none);
    const S y = plant.step(bad);
    const S y_twin = twin.step(S(1.5));
    CHECK(has(plant.faults(), Fault::non_finite_input));
    CHECK(std::isfinite(y));
    CHECK(y == y_twin);
    CHECK(plant.step(S(-1)) == twin.step(S(-1)));
    CHECK(plant.faults() == Fault::none);
  }
}

TEMPLATE_TEST_CASE("JilesAtherton: large field jumps stay physical; absurd commands saturate", "[sim]", float, double) {
  using S = TestType;
  // |M| ≤ M_s holds for the model (M_an and M_irr are bounded by M_s). ±11 V alternating every
  // sample moves H by 176 kA/m per period: 4 fixed substeps of 44 kA/m (6a) overshot to 2.7 M_s
  // before the step count adapted; now every period keeps |M| < M_s.
  for (const double big : {4.0, 11.0, 50.0, 1e30}) {
    auto plant = made(JilesAthertonActuator<S>::make(terfenol_actuator(S(sample_time))));
    double worst = 0;
    bool saturated = false;
    for (int k = 0; k < 200; ++k) {
      const S y = plant.step(S(k % 2 == 0 ? big : -big));
      REQUIRE(std::isfinite(y));
      saturated = saturated || has(plant.faults(), Fault::saturated);
      worst = std::max(worst, std::abs(double(plant.magnetisation())) / 7.65e5);
    }
    INFO("+-" << big << " V: max |M|/M_s = " << worst);
    CHECK(worst < 1.0);
    CHECK(saturated == (big > 250));  // the clamp is at ±256 a = ±1.8 MA/m ≈ ±220 V with the preset
  }
}

TEST_CASE("JilesAtherton: substeps converge at second order; 4 are within 0.01 um at 50 Hz", "[sim]") {
  // Against 1024 substeps, 3 V at 50 Hz over 3 periods. Heun is second order in the H step, so
  // doubling the substeps divides the error by about 4 (accepted: by more than 3).
  const auto with = [](int n) {
    auto p = terfenol_actuator(sample_time);
    p.substeps = n;
    return sine_record(p, 3.0, 50.0, 3);
  };
  const auto ref = with(1024);
  double previous = max_difference(with(1), ref);
  for (const int n : {2, 4, 8, 16}) {
    const double e = max_difference(with(n), ref);
    INFO("substeps " << n << ": max |y - y_1024| = " << e << " um (previous " << previous << ")");
    CHECK(e < previous / 3);
    if (n == 4) CHECK(e < 0.01);  // measured 0.004 um; the output amplitude is 32 um
    previous = e;
  }
}

TEST_CASE("JilesAtherton: float follows double within 0.01 um over 100 periods", "[sim]") {
  // Measured 0.0025 um at 3 V, 50 Hz, 100 periods (8000 samples) with 4 substeps.
  const auto d = sine_record(terfenol_actuator(sample_time), 3.0, 50.0, 100);
  const auto f = sine_record(terfenol_actuator(float(sample_time)), 3.0, 50.0, 100);
  CHECK(max_difference(f, d) < 0.01);
}

TEST_CASE("JilesAtherton: step() does not touch the heap", "[sim]") {
  auto plant = made(JilesAthertonActuator<double>::make(terfenol_actuator(sample_time)));
  auto plant_f = made(JilesAthertonActuator<float>::make(terfenol_actuator(float(sample_time))));
  double sum = 0;
  start_counting_allocations();
  for (int k = 0; k < 1000; ++k) {
    const double u = k % 97 == 0 ? std::numeric_limits<double>::quiet_NaN() : 3 * std::sin(0.0785 * k);
    sum += plant.step(u) + double(plant_f.step(float(u)));
  }
  plant.reset();
  const long counted = stop_counting_allocations();
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(counted == 0);
  // The counter does count.
  start_counting_allocations();
  std::vector<double> probe(100);
  // Keep the probe's allocation: clang elides an unused new/delete pair (allowed since C++14).
  asm volatile("" : : "g"(probe.data()) : "memory");
  CHECK(stop_counting_allocations() > 0);
#else
  (void)counted;
#endif
  CHECK(std::isfinite(sum));
}

TEST_CASE("JilesAtherton: make() names the parameter and the rule it breaks", "[sim]") {
  const auto refused = [](auto change, std::string_view name, std::string_view rule) {
    auto p = terfenol_actuator(sample_time);
    change(p);
    const auto r = JilesAthertonActuator<double>::make(p);
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(mentions(r.error(), name));
    CHECK(mentions(r.error(), rule));
  };
  using P = JilesAthertonParams<double>;
  refused([](P& p) { p.saturation_magnetisation = 0; }, "saturation_magnetisation", "> 0");
  // M_s² overflows: the strain per M² would be 0, a plant that never moves.
  refused([](P& p) { p.saturation_magnetisation = 1e308; }, "saturation_magnetisation", "M_s^2 must be finite");
  refused([](P& p) { p.anhysteretic_shape = -1; }, "anhysteretic_shape", "> 0");
  refused([](P& p) { p.pinning = std::nan(""); }, "pinning", "finite");
  refused([](P& p) { p.reversibility = 1.5; }, "reversibility", "[0, 1]");
  refused([](P& p) { p.coupling = 0.01; }, "coupling", "pinning");
  refused([](P& p) { p.field_per_volt = 0; }, "field_per_volt", "nothing");
  refused([](P& p) { p.coil_time_constant = -1e-3; }, "coil_time_constant", ">= 0");
  refused([](P& p) { p.rod_length = 0; }, "rod_length", "> 0");
  refused([](P& p) { p.natural_frequency_hz = -1; }, "natural_frequency_hz", ">= 0");
  refused([](P& p) { p.damping_ratio = 0; }, "damping_ratio", "> 0");
  refused([](P& p) { p.sample_time = 0; }, "sample_time", "> 0");
  refused([](P& p) { p.substeps = 0; }, "substeps", "1..1024");
  refused([](P& p) { p.bias_field = std::numeric_limits<double>::infinity(); }, "bias_field", "finite");
  // No mechanics (f_n = 0) does not look at ζ.
  auto p = terfenol_actuator(sample_time);
  p.natural_frequency_hz = 0;
  p.damping_ratio = 0;
  CHECK(JilesAthertonActuator<double>::make(p).ok());
}
