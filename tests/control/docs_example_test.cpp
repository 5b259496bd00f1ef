// The thesis's controller as docs/control.md writes it ("The thesis's controller in a few
// lines"), so that the documented code compiles and does what the page says: the boundary
// layer φ = 2φ* tracks the perfect model to rounding, and the thesis's relay with K = 9.5
// chatters to an error larger than the reference itself.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <complex>
#include <numbers>
#include <type_traits>

#include "control/smc_fixture.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"

using namespace magctl;

namespace {

struct Errors {
  double max_last_period;  // max |r − y| over the last 80 samples (one period of 50 Hz)
  double rms_last_second;  // RMS of r − y over the last 4000 samples
};

template <class C>
Errors run(C& smc, const DiscreteStateSpace<typename C::scalar_type, 2>& model, double g = 1) {
  using S = typename C::scalar_type;
  // A plant g times as strong as the model (g = 1: the model itself).
  using Model = DiscreteStateSpace<S, 2>;
  const typename Model::MatB b = model.B() * S(g);
  const typename Model::MatD d = model.D() * S(g);
  auto plant = DiscretePlant<S, 2>::make(Model::make(model.A(), b, model.C(), d, model.sample_time()).value()).value();
  const long n = 8000;  // 2 s
  double max_e = 0, ss = 0;
  S y = plant.output();
  for (long k = 0; k < n; ++k) {
    y = plant.step(smc.step(S(smc_test::reference(k)), y));
    const double e = smc_test::reference(k) - double(y);
    if (k >= n - 80) max_e = std::max(max_e, std::abs(e));
    if (k >= n - 4000) ss += e * e;
  }
  return {max_e, std::sqrt(ss / 4000)};
}

}  // namespace

TEMPLATE_TEST_CASE("docs/control.md's thesis controller tracks the model; the relay with K = 9.5 does worse than none",
                   "[control][docs]", float, double) {
  using S = TestType;
  // ---- as in docs/control.md (with S for double) ----
  namespace mou = magctl::presets::mou2002;
  const auto model = mou::delay_free_state_space<S>();                         // corrected, D ≠ 0
  const std::array<std::complex<S>, 2> poles{std::complex<S>(-5), std::complex<S>(-5)};  // s-plane, §4.3
  auto obs = LuenbergerObserver<S, 2>::make(model, place_observer_poles_from_s<S, 2>(model, poles).value()).value();
  const S K = 2, lambda = 10, T = model.sample_time();
  const S phi = 2 * model.D()(0, 0) * K * (2 / T + 2 * lambda);  // 2 φ*
  auto law = SlidingModeLaw<S, 2, Saturation>::make(
                 model, {.surface = {.lambda = lambda}, .switching = {.gain = K, .boundary_layer = phi}})
                 .value();
  auto smc = make_observer_controller(obs, law, mou::command_limits<S>()).value();  // ±4 V
  // ----
  static_assert(std::is_same_v<typename decltype(smc)::limiter_type, AmplitudeLimiter<S>>);
  const Errors layer = run(smc, model);
  // Inside the layer the loop is linear and stable (φ > φ*), so on the perfect model the error
  // decays to the rounding of the model inverse with the thesis's slow observer: thousands of
  // ulp of the 30 µm amplitude (docs/control.md), far below these bounds.
  const double bound = std::is_same_v<S, float> ? 0.05 : 1e-6;
  CHECK(layer.max_last_period < bound);

  auto relay = make_observer_controller(
                   obs, SlidingModeLaw<S, 2>::make(model, {.surface = {.lambda = lambda}, .switching = {.gain = S(9.5)}})
                            .value(),
                   mou::command_limits<S>())
                   .value();
  const Errors chatter = run(relay, model);
  // e(k) = −D K sgn S(k−1) inside the limits: an error of the order of D K = 72 µm, clipped by
  // ±4 V; its RMS exceeds that of the reference itself (30/√2 µm), i.e. no control at all.
  CHECK(chatter.rms_last_second > smc_test::amplitude_um / std::sqrt(2.0));
  CHECK(chatter.max_last_period <= double(model.D()(0, 0)) * 9.5 * 1.001);
}

namespace {

// docs/control.md, "Start here", with S for double; returns the controller or the first error.
template <Scalar S>
auto start_here() {
  namespace mou = magctl::presets::mou2002;
  using Ctl = decltype(make_observer_controller(
      LuenbergerObserver<S, 2>::make(mou::delay_free_state_space<S>(), Vec<S, 2>::Zero()).value(),
      SlidingModeLaw<S, 2, Saturation>::make(mou::delay_free_state_space<S>(), {}).value(),
      mou::command_limits<S>()));
  // ---- as in docs/control.md ----
  const auto model = mou::delay_free_state_space<S>();                // 4 kHz, D = 7.56
  const std::array<std::complex<S>, 2> poles{S(0.5), S(0.5)};         // z-plane observer poles
  auto gain = place_observer_poles(model, poles);
  if (!gain) return Ctl(gain.error());                                 // says why, and what to do
  auto obs = LuenbergerObserver<S, 2>::make(model, *gain);
  const S K = 2, lambda = 10, T = model.sample_time();
  const S phi = 2 * model.D()(0, 0) * K * (2 / T + 2 * lambda);       // 2 φ*
  auto law = SlidingModeLaw<S, 2, Saturation>::make(
      model, {.surface = {.lambda = lambda}, .switching = {.gain = K, .boundary_layer = phi}});
  if (!obs || !law) return Ctl(!obs ? obs.error() : law.error());
  auto smc = make_observer_controller(*obs, *law, mou::command_limits<S>());   // ±4 V
  // ----
  return smc;
}

}  // namespace

TEMPLATE_TEST_CASE("docs/control.md's start-here controller: rounding on the model, the predicted error on a 10 % gain error",
                   "[control][docs]", float, double) {
  using S = TestType;
  namespace mou = magctl::presets::mou2002;
  const auto model = mou::delay_free_state_space<S>();
  auto made = start_here<S>();
  REQUIRE(made.ok());
  auto smc = *made;
  // g = 1: the loop inverts the model exactly; only rounding is left.
  const Errors exact = run(smc, model);
  CHECK(exact.max_last_period < (std::is_same_v<S, float> ? 2e-3 : 1e-9));

  // g ≠ 1: the law makes C x̂ + D u = r, so the innovation is −e and, for a plant g·G,
  // e = (1 − g)/(1 + g H(z)) r with H(z) = C (zI − A)⁻¹ L (docs/control.md, "Caveat"). H is
  // evaluated here in complex double from the placed gain, independently of the simulation.
  const auto md = mou::delay_free_state_space<double>();
  const std::array<std::complex<double>, 2> poles{0.5, 0.5};
  const Vec<double, 2> L = place_observer_poles(md, poles).value();
  const std::complex<double> z = std::polar(1.0, 2 * std::numbers::pi * 50 / 4000);
  const std::complex<double> a11 = z - md.A()(0, 0), a12 = -md.A()(0, 1), a21 = -md.A()(1, 0), a22 = z - md.A()(1, 1);
  const std::complex<double> det = a11 * a22 - a12 * a21;
  const std::complex<double> w0 = (a22 * L(0) - a12 * L(1)) / det, w1 = (-a21 * L(0) + a11 * L(1)) / det;
  const std::complex<double> H = md.C()(0, 0) * w0 + md.C()(0, 1) * w1;
  for (double g : {0.9, 1.1}) {
    smc.reset();
    const Errors off = run(smc, model, g);
    const double predicted = std::abs((1 - g) / (1.0 + g * H)) * smc_test::amplitude_um / std::sqrt(2.0);
    CAPTURE(g, off.rms_last_second, predicted);
    CHECK(off.rms_last_second == Approx(predicted).epsilon(0.02));
    CHECK(off.rms_last_second < 0.02 * smc_test::amplitude_um);  // < 2 % of the amplitude
  }
}
