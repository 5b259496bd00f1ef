// sim/prandtl_ishlinskii.hpp: what PiActuator and the PI factories do with magnitudes that
// overflow. Oracle: the same actuator fed only the finite samples.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <type_traits>

#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::sim::PiActuator;
using magctl::sim::PrandtlIshlinskii;
using magctl::sim::PrandtlIshlinskiiInverse;
using magctl::sim::PrandtlIshlinskiiParams;
using magctl::test::mentions;

namespace {
template <class S>
PrandtlIshlinskiiParams<S, 4> three_plays() {
  PrandtlIshlinskiiParams<S, 4> p{};
  p.operators = 3;
  p.thresholds = {S(0), S(0.5), S(1), S(0)};
  p.weights = {S(1), S(0.5), S(0.25), S(0)};
  return p;
}
}  // namespace

TEMPLATE_TEST_CASE("PiActuator: a command whose hysteresis output overflows is held out, not folded in",
                   "[sim][pi]", float, double) {
  using S = TestType;
  const auto made = [](const PrandtlIshlinskiiParams<S, 4>& h) {
    return PiActuator<S, 4>::make({.hysteresis = h, .sample_time = S(1e-4), .natural_frequency_hz = 500}).value();
  };
  auto a = made(three_plays<S>());
  auto twin = a;
  const S huge = std::numeric_limits<S>::max();  // 1.75 × max after the weights: inf
  for (int k = 0; k < 400; ++k) {
    const S u = S(std::sin(0.05 * k));
    if (k == 100) {
      const S held = a.output();
      CHECK(a.step(huge) == held);  // today: the linear stage becomes inf, then NaN for good
      CHECK(a.faults() == Fault::non_finite_input);
      CHECK(a.step(std::numeric_limits<S>::quiet_NaN()) == held);
    }
    const S y = a.step(u), y_twin = twin.step(u);
    REQUIRE(std::isfinite(y));
    // The plays forgot their history at the glitch (the play operator follows any input): after
    // one period of the input the two differ only by how far the sine fell short of ±1 at its
    // extremes, against a 1.2 µm output.
    if (k >= 100 + 130) CHECK(y == Approx(y_twin).margin(2e-3));
  }
}

TEMPLATE_TEST_CASE("PI: weights whose sum exceeds safe_magnitude are refused by every factory", "[sim][pi]", float,
                   double) {
  using S = TestType;
  auto p = three_plays<S>();
  p.weights[1] = std::numeric_limits<S>::max() / S(2);  // finite, but times any input beyond 2 it overflows
  const auto forward = PrandtlIshlinskii<S, 4>::make(p);
  REQUIRE_FALSE(forward.ok());
  INFO(forward.error().what());
  CHECK(mentions(forward.error(), "sum |weights|"));
  CHECK_FALSE(PrandtlIshlinskiiInverse<S, 4>::make(p).ok());
  CHECK_FALSE(PiActuator<S, 4>::make({.hysteresis = p, .sample_time = S(1e-4)}).ok());
  p.weights[1] = S(0.5);
  p.linear_weight = std::is_same_v<S, float> ? S(1e20) : static_cast<S>(1e308);
  CHECK_FALSE(PrandtlIshlinskii<S, 4>::make(p).ok());
}
