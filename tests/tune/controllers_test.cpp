// tune/controllers.hpp: tune_pid, its closed-loop stability check, and tune_sliding_mode, on
// fast linear scenarios — the thesis's model (delay-free, corrected, 4 kHz) as a DiscretePlant
// tracking a 20 µm 50 Hz sine for 0.25 s, measured over the last 0.2 s (10 whole periods).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <numbers>
#include <optional>
#include <span>
#include <vector>

#include "magctl/control/observer_controller.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "magctl/sim/reference.hpp"
#include "magctl/tune/controllers.hpp"
#include "support/check.hpp"

namespace {

using namespace magctl;
namespace mou = presets::mou2002;

constexpr double T = 1.0 / 4000;

template <class S>
magctl::Result<sim::Sine<S>> sine(double amplitude = 20) {
  typename sim::Sine<S>::Params p;
  p.amplitude = S(amplitude);
  p.frequency_hz = S(50);
  p.sample_time = S(T);
  return sim::Sine<S>::make(p);
}

/// The thesis model tracking a 50 Hz sine: 1000 samples, window [0.05 s, 0.25 s).
template <class S>
auto thesis_scenario(double amplitude = 20, double noise_std = 0) {
  sim::LoopOptions<S> loop;
  loop.sample_time = S(T);
  loop.samples = 1000;
  loop.noise_std = S(noise_std);
  loop.seed = 7;
  sim::MetricOptions<S> metrics;
  metrics.window = sim::from(S(0.05));
  metrics.amplitude = S(amplitude);
  const auto model = mou::delay_free_state_space<S>();
  return tune::make_scenario([model] { return DiscretePlant<S, 2>::make(model); },
                             [amplitude] { return sine<S>(amplitude); }, loop, metrics);
}

/// Where the PID may go: kp up to 0.5 V/µm, ki up to 3000 V/(µm s), kd up to 2e-4 V s/µm,
/// Tf from T/2 (the unfiltered difference) to 2 ms.
const tune::PidBounds pid_bounds{{0, 0.5}, {0, 3000}, {0, 2e-4}, {T / 2, 2e-3}};

template <class S>
PidParams<S> pid(double kp, double ki, double kd = 0, double tf = T / 2) {
  PidParams<S> p;
  p.kp = S(kp);
  p.ki = S(ki);
  p.kd = S(kd);
  p.sample_time = S(T);
  p.filter_tf = S(tf);
  return p;
}

/// A first-order model y = b/(1 − a q⁻¹) u as a 1-state system (A = a, B = 1, C = a b, D = b).
DiscreteStateSpace<double, 1> first_order(double a, double b) {
  Mat<double, 1, 1> A, C, D;
  A << a;
  C << a * b;
  D << b;
  Vec<double, 1> B;
  B << 1;
  return DiscreteStateSpace<double, 1>::make(A, B, C, D, T).value();
}

}  // namespace

TEST_CASE("closed_loop_radius: the roots of Dc F + q^-d Nc B, derived by hand for a first-order model", "[tune]") {
  const double a = 0.9, b = 2.0;
  const auto dm = tune::design_model(first_order(a, b), 0, 1);  // y(k) = q⁻¹ b/(1 − a q⁻¹) u
  // P only: z − a + b kp = 0, the root a − b kp.
  for (const double kp : {0.1, 0.3, 0.9}) {
    INFO("kp = " << kp);
    CHECK(tune::closed_loop_radius(pid<double>(kp, 0, 0, 0), dm) == Approx(std::abs(a - b * kp)).margin(1e-8));
  }
  // PI, trapezoidal: (z − 1)(z − a) + b (kp (z − 1) + c (z + 1)) = 0 with c = ki T/2, i.e.
  // z² + (b kp + b c − 1 − a) z + (a − b kp + b c) = 0.
  for (const auto& [kp, ki] : std::array<std::array<double, 2>, 3>{{{0.1, 200}, {0.3, 1000}, {0.05, 4000}}}) {
    INFO("kp = " << kp << ", ki = " << ki);
    const double c = ki * T / 2, p1 = b * kp + b * c - 1 - a, p0 = a - b * kp + b * c;
    const std::complex<double> disc = std::sqrt(std::complex<double>(p1 * p1 - 4 * p0));
    const double rho = std::max(std::abs((-p1 + disc) / 2.0), std::abs((-p1 - disc) / 2.0));
    CHECK(tune::closed_loop_radius(pid<double>(kp, ki, 0, 0), dm) == Approx(rho).margin(1e-8));
  }
  // Refused parameters (Tf in (0, T/2)) have no radius.
  CHECK(std::isnan(tune::closed_loop_radius(pid<double>(0.1, 1, 1e-5, T / 4), dm)));
}

TEST_CASE("closed_loop_radius agrees with suggest_pid's on the thesis model, and with the simulation", "[tune]") {
  const auto model = mou::delay_free_state_space<double>();
  const auto dm = tune::design_model(model, 0, 1);
  const auto s = suggest_pid(model, 0).value();
  CHECK(tune::closed_loop_radius(s.params, dm) == Approx(s.closed_loop_radius).epsilon(1e-7));
  const auto s_pid = suggest_pid(model, 0, PidSpec<double>{.structure = PidStructure::pid}).value();
  CHECK(tune::closed_loop_radius(s_pid.params, dm) == Approx(s_pid.closed_loop_radius).epsilon(1e-7));
  // Proportional gains just below and above the limit the check finds: the simulated loop
  // settles below it and diverges above it (no saturation in the scenario).
  double lo = 0, hi = 1;
  for (int i = 0; i < 60; ++i) {
    const double mid = (lo + hi) / 2;
    (tune::closed_loop_radius(pid<double>(mid, 0, 0, 0), dm) < 1 ? lo : hi) = mid;
  }
  INFO("critical kp = " << lo);
  CHECK(lo > 0.1);  // docs of the preset: Kp ≈ 0.17 with one sample of delay
  CHECK(lo < 0.25);
  auto sc = thesis_scenario<double>();
  sc.loop.samples = 8000;
  const auto make = [](std::span<const double> x) { return Pid<double>::make(pid<double>(x[0], 0, 0, 0)); };
  const std::vector<double> below{0.97 * lo}, above{1.03 * lo};
  const auto ev_below = tune::evaluate(std::span<const double>(below), make, sc).value();
  const auto ev_above = tune::evaluate(std::span<const double>(above), make, sc).value();
  CHECK_FALSE(ev_below.scenarios[0].diverged);
  CHECK(ev_above.scenarios[0].diverged);
}

TEST_CASE("design_model: the dead time counts; transfer function and realisation agree; the simulation confirms",
          "[tune]") {
  // The model as identified: B/F behind nk = 3 samples (DelayedPlant), + 1 for the runner.
  const auto real = mou::faithful_realisation<double>();
  const auto tf = TransferFunction<double>::make(mou::transfer_numerator<double>(), mou::transfer_denominator<double>(),
                                                 mou::transfer_dead_time)
                      .value();
  const auto from_real = tune::design_model(real, 1);
  const auto from_tf = tune::design_model(tf, T, 1);
  const auto delay_free = tune::design_model(mou::delay_free_state_space<double>(), 0, 1);
  const auto critical = [](const tune::DesignModel& dm) {
    double lo = 0, hi = 1;
    for (int i = 0; i < 60; ++i) {
      const double mid = (lo + hi) / 2;
      (tune::closed_loop_radius(pid<double>(mid, 0, 0, 0), dm) < 1 ? lo : hi) = mid;
    }
    return lo;
  };
  const double k_real = critical(from_real), k_tf = critical(from_tf), k_free = critical(delay_free);
  INFO("critical kp: realisation " << k_real << ", transfer function " << k_tf << ", delay-free " << k_free);
  CHECK(k_real == Approx(k_tf).epsilon(1e-9));
  CHECK(k_real < 0.9 * k_free);  // more delay, less gain margin
  // A P loop on the delayed plant: settles just below the critical gain, diverges just above.
  sim::LoopOptions<double> loop;
  loop.sample_time = T;
  loop.samples = 8000;
  loop.divergence_bound = 1e4;  // 500 times the reference
  sim::MetricOptions<double> metrics;
  metrics.amplitude = 20;
  const auto sc = tune::make_scenario([real] { return DelayedPlant<double, 2>::make(real.system, real.dead_time); },
                                      [] { return sine<double>(20); }, loop, metrics);
  const auto make = [](std::span<const double> x) { return Pid<double>::make(pid<double>(x[0], 0, 0, 0)); };
  const std::vector<double> below{0.97 * k_real}, above{1.03 * k_real};
  CHECK_FALSE(tune::evaluate(std::span<const double>(below), make, sc).value().scenarios[0].diverged);
  CHECK(tune::evaluate(std::span<const double>(above), make, sc).value().scenarios[0].diverged);
}

TEST_CASE("tune_pid: a bad start improves by a factor, and the tuned PID beats suggest_pid's", "[tune]") {
  const auto model = mou::delay_free_state_space<double>();
  const auto dm = tune::design_model(model, 0, 1);
  const auto sc = thesis_scenario<double>();
  tune::Options o;
  o.max_evaluations = 300;
  std::vector<std::array<double, 4>> seen;
  o.progress = [&seen](const tune::Progress& p) {
    seen.push_back({p.x[0], p.x[1], p.x[2], p.x[3]});
    return true;
  };
  // A timid start: kp = 0.01, ki = 20 — tracks the 50 Hz sine with ≈ 95 % error.
  const auto bad = tune::tune_pid(pid<double>(0.01, 20), pid_bounds, sc, o, dm);
  REQUIRE(bad.ok());
  INFO("bad start " << bad->search.start_cost << " -> " << bad->search.cost << " in " << bad->search.evaluations);
  CHECK(bad->search.start_cost > 0.5);
  CHECK(bad->search.cost < bad->search.start_cost / 20);
  CHECK(tune::closed_loop_radius(bad->params, dm) < 1);
  // Every candidate, and the result, inside the bounds.
  REQUIRE(seen.size() == std::size_t(bad->search.evaluations));
  for (const auto& x : seen) {
    CHECK((x[0] >= 0 && x[0] <= 0.5));
    CHECK((x[1] >= 0 && x[1] <= 3000));
    CHECK((x[2] >= 0 && x[2] <= 2e-4));
    CHECK((x[3] >= T / 2 && x[3] <= 2e-3));
  }
  CHECK((bad->params.kp <= 0.5 && bad->params.ki <= 3000 && bad->params.kd <= 2e-4 && bad->params.filter_tf >= T / 2));
  // The params returned are the x found: evaluated again they cost what the search said.
  const auto again = tune::evaluate(
      std::span<const double>(bad->search.x),
      [](std::span<const double> x) { return Pid<double>::make(pid<double>(x[0], x[1], x[2], x[3])); }, sc);
  REQUIRE(again.ok());
  CHECK(again->cost == bad->search.cost);

  // suggest_pid's loop-shaping start (a PI; Tf = T/2 is the same unfiltered difference as 0).
  auto start = suggest_pid(model, 0).value().params;
  start.filter_tf = T / 2;
  o.progress = {};
  const auto good = tune::tune_pid(start, pid_bounds, sc, o, dm);
  REQUIRE(good.ok());
  INFO("suggest_pid start " << good->search.start_cost << " -> " << good->search.cost);
  CHECK(good->search.cost < 0.8 * good->search.start_cost);
}

TEST_CASE("tune_pid: an unstable start and bad bounds are refused", "[tune]") {
  const auto model = mou::delay_free_state_space<double>();
  const auto dm = tune::design_model(model, 0, 1);
  const auto sc = thesis_scenario<double>();
  auto r = tune::tune_pid(pid<double>(0.4, 0), pid_bounds, sc, {}, dm);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  CHECK(test::mentions(r.error(), "spectral radius"));
  // Without a design model the same start is accepted (its runs diverge: failure cost).
  tune::Options few;
  few.max_evaluations = 3;
  auto unchecked = tune::tune_pid(pid<double>(0.4, 0), pid_bounds, sc, few);
  REQUIRE(unchecked.ok());
  CHECK(unchecked->search.start_cost == few.failure_cost);

  auto b = pid_bounds;
  b.kd = {1e-4, 0};
  r = tune::tune_pid(pid<double>(0.01, 20), b, sc, {}, dm);
  REQUIRE_FALSE(r.ok());
  CHECK(test::mentions(r.error(), "bounds of kd"));
  r = tune::tune_pid(pid<double>(0.01, 5000), pid_bounds, sc, {}, dm);
  REQUIRE_FALSE(r.ok());
  CHECK(test::mentions(r.error(), "start ki = 5000 is outside"));
  auto with_n = pid<double>(0.01, 20, 0, 0);
  with_n.filter_tf = T / 2;
  with_n.filter_n = 10;
  r = tune::tune_pid(with_n, pid_bounds, sc, {}, dm);
  REQUIRE_FALSE(r.ok());
  CHECK(test::mentions(r.error(), "filter_n"));
}

TEST_CASE("tune_pid: deterministic with sensor noise; the effort weight lowers RMS(u)", "[tune]") {
  const auto model = mou::delay_free_state_space<double>();
  const auto dm = tune::design_model(model, 0, 1);
  const auto noisy = thesis_scenario<double>(20, 0.05);
  tune::Options o;
  o.max_evaluations = 120;
  const auto r1 = tune::tune_pid(pid<double>(0.01, 20), pid_bounds, noisy, o, dm);
  const auto r2 = tune::tune_pid(pid<double>(0.01, 20), pid_bounds, noisy, o, dm);
  REQUIRE((r1.ok() && r2.ok()));
  CHECK(r1->search.x == r2->search.x);
  CHECK(r1->search.history == r2->search.history);

  // The effort trade-off on one sine is a corner: for a linear loop y = T r, u = (T/G) r, so
  //     J = RMS(e)/A + ρ_u RMS(u) ≥ ((1 − |T|) + ρ_u A |T|/|G|)/√2,
  // linear in |T|: track (|T| ≈ 1, RMS(u) = A/(|G|√2)) while ρ_u < |G|/A, stop driving (u = 0,
  // RMS(e)/A = 1/√2) above it. |G(50 Hz)| from the model's coefficients: ≈ 11.1 µm/V, so the
  // switch is at ρ_u ≈ 0.55/V for A = 20 µm.
  const std::complex<double> q = std::polar(1.0, -2 * std::numbers::pi * 50 * T);  // q⁻¹ at 50 Hz
  const double g50 = std::abs((7.56088 - 7.5816 * q + 0.2708 * q * q) / (1.0 - 1.2872 * q + 0.29768 * q * q));
  REQUIRE(g50 / 20 > 0.3);
  REQUIRE(g50 / 20 < 1.0);
  const auto sc = thesis_scenario<double>();
  const auto make = [](std::span<const double> x) { return Pid<double>::make(pid<double>(x[0], x[1], x[2], x[3])); };
  std::vector<double> u_rms, e_rel;
  for (const double w : {0.3, 1.0}) {  // below and above g50/A
    o.effort_weight = w;
    const auto r = tune::tune_pid(pid<double>(0.01, 20), pid_bounds, sc, o, dm);
    REQUIRE(r.ok());
    const auto ev = tune::evaluate(std::span<const double>(r->search.x), make, sc).value();  // ρ_u = 0: parts only
    u_rms.push_back(ev.scenarios[0].control_rms);
    e_rel.push_back(ev.scenarios[0].relative_rms_error);
  }
  INFO("RMS(u) " << u_rms[0] << " -> " << u_rms[1] << ", RMS(e)/A " << e_rel[0] << " -> " << e_rel[1]);
  CHECK(u_rms[0] == Approx(20 / (g50 * std::numbers::sqrt2)).epsilon(0.02));
  CHECK(e_rel[0] < 0.05);
  CHECK(u_rms[1] < 0.05 * u_rms[0]);
  CHECK(e_rel[1] == Approx(1 / std::numbers::sqrt2).epsilon(0.03));
}

TEST_CASE("tune_pid in float", "[tune]") {
  const auto model = mou::delay_free_state_space<float>();
  const auto dm = tune::design_model(model, 0, 1);
  tune::Options o;
  o.max_evaluations = 150;
  const auto r = tune::tune_pid(pid<float>(0.01, 20), pid_bounds, thesis_scenario<float>(), o, dm);
  REQUIRE(r.ok());
  CHECK(r->search.cost < r->search.start_cost / 10);
}

namespace {

/// The thesis's observer-based SMC on the delay-free model (examples/firmware: observer poles
/// s = −5, −5; ±4 V limits), built from the law's parameters: boundary layer (`Saturation`)
/// for SwitchingParams, `VariableGainSlidingModeLaw<…, Saturation>` for VariableGainParams.
struct SmcFactory {
  DiscreteStateSpace<double, 2> model = mou::delay_free_state_space<double>();
  Vec<double, 2> gain = place_observer_poles_from_s<double, 2>(
                            model, std::array<std::complex<double>, 2>{std::complex<double>(-5), std::complex<double>(-5)})
                            .value();
  template <class Law, class P>
  auto build(const P& p) const {
    using Obs = LuenbergerObserver<double, 2>;
    using R = decltype(make_observer_controller(std::declval<Obs>(), std::declval<Law>(), Limits<double>{-4, 4}));
    auto law = Law::make(model, p);
    if (!law.ok()) return R(law.error());
    return make_observer_controller(Obs::make(model, gain).value(), law.value(), Limits<double>{-4, 4});
  }
  auto operator()(const SlidingModeParams<double>& p) const { return build<SlidingModeLaw<double, 2, Saturation>>(p); }
  auto operator()(const VariableGainSmcParams<double>& p) const {
    return build<VariableGainSlidingModeLaw<double, 2, Saturation>>(p);
  }
};

/// The SMC scenario: the law's Ueq(k) produces the model's y(k), which this runner records as
/// y_true(k + 1) (sim/closed_loop.hpp: a DiscretePlant's step result is the next tick's
/// output), so the controller is given r(k + 1): preview 1. `plant_gain` scales B (a model
/// error the law does not know), ±4 V.
auto smc_scenario(double plant_gain, double noise_std) {
  auto sc = thesis_scenario<double>(20, noise_std);
  sc.loop.preview = 1;
  sc.loop.u_limit = 4;
  const auto b = mou::transfer_numerator<double>();
  const auto scaled = Polynomial<double>::make({plant_gain * b[0], plant_gain * b[1], plant_gain * b[2]}).value();
  const auto plant = realise<2>(scaled, mou::transfer_denominator<double>(), 0, T).value().system;
  return tune::make_scenario([plant] { return DiscretePlant<double, 2>::make(plant); }, [] { return sine<double>(20); },
                             sc.loop, sc.metrics);
}

SlidingModeParams<double> thesis_smc() {
  SlidingModeParams<double> start;
  start.surface.lambda = 10;
  start.surface.sample_time = T;
  start.switching.gain = 2;
  const double d = mou::delay_free_state_space<double>().D()(0, 0);
  start.switching.boundary_layer = 2 * d * 2 * (2 / T + 2 * 10);  // 2φ* = 2 D K (2/T + 2λ), examples/firmware
  return start;
}

}  // namespace

TEST_CASE("tune_sliding_mode: exact on the model, improves on a mismatched plant, inside the bounds", "[tune]") {
  const auto start = thesis_smc();
  const tune::SlidingModeBounds bounds{{1, 2000}, {0, 8}, {1e3, 1e6}};
  // On the model itself Ueq inverts the plant exactly and the observer starts at the state:
  // the error is rounding.
  const std::vector<double> x0{start.surface.lambda, start.switching.gain, start.switching.boundary_layer};
  const auto exact = tune::evaluate(
      std::span<const double>(x0), [&](std::span<const double>) { return SmcFactory{}(start); }, smc_scenario(1, 0));
  REQUIRE(exact.ok());
  CHECK(exact->cost < 1e-9);

  // The plant's gain 20 % below the model's, sensor noise 0.05 µm.
  const auto sc = smc_scenario(0.8, 0.05);
  tune::Options o;
  o.max_evaluations = 120;
  o.saturation_penalty = 1;
  const auto r = tune::tune_sliding_mode(start, bounds, SmcFactory{}, sc, o);
  REQUIRE(r.ok());
  INFO("SMC " << r->search.start_cost << " -> " << r->search.cost << ": lambda " << r->params.surface.lambda << ", K "
              << r->params.switching.gain << ", phi " << r->params.switching.boundary_layer);
  CHECK(r->search.cost < 0.9 * r->search.start_cost);
  CHECK((r->params.surface.lambda >= 1 && r->params.surface.lambda <= 2000));
  CHECK((r->params.switching.gain >= 0 && r->params.switching.gain <= 8));
  CHECK((r->params.switching.boundary_layer >= 1e3 && r->params.switching.boundary_layer <= 1e6));
  // The reported parameters reproduce the reported cost.
  const auto again = tune::evaluate(
      std::span<const double>(r->search.x), [&](std::span<const double>) { return SmcFactory{}(r->params); }, sc, o);
  REQUIRE(again.ok());
  CHECK(again->cost == r->search.cost);

  auto bad = bounds;
  bad.boundary_layer = {1e3, 1e4};  // the start's φ ≈ 2.4e5 is outside
  const auto refused = tune::tune_sliding_mode(start, bad, SmcFactory{}, sc, o);
  REQUIRE_FALSE(refused.ok());
  CHECK(test::mentions(refused.error(), "start boundary_layer"));
}

TEST_CASE("tune_sliding_mode: the variable-gain law tunes lambda, a, K_max and phi", "[tune]") {
  VariableGainSmcParams<double> start;
  start.surface = thesis_smc().surface;
  start.switching.a = 1.2;
  start.switching.gain_min = 0;
  start.switching.gain_max = 2;
  start.switching.boundary_layer = thesis_smc().switching.boundary_layer;
  start.switching.sample_time = T;
  tune::SlidingModeBounds bounds{{1, 2000}, {0, 8}, {1e3, 1e6}};
  bounds.a = {1, 3};
  tune::Options o;
  o.max_evaluations = 80;
  std::size_t dims = 0;
  o.progress = [&dims](const tune::Progress& p) {
    dims = p.x.size();
    return true;
  };
  const auto r = tune::tune_sliding_mode(start, bounds, SmcFactory{}, smc_scenario(0.8, 0), o);
  REQUIRE(r.ok());
  INFO("VG-SMC " << r->search.start_cost << " -> " << r->search.cost);
  CHECK(dims == 4);
  CHECK(r->search.cost <= r->search.start_cost);
  CHECK(r->params.switching.a == r->search.x[1]);
  CHECK(r->params.switching.gain_max == r->search.x[2]);
  CHECK((r->params.switching.a >= 1 && r->params.switching.a <= 3));
  bounds.a = {};  // [0, 0]: refused, named
  const auto refused = tune::tune_sliding_mode(start, bounds, SmcFactory{}, smc_scenario(0.8, 0), o);
  REQUIRE_FALSE(refused.ok());
  CHECK(test::mentions(refused.error(), "bounds of a"));
}
