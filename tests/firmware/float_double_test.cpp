// Float against double: the thesis's composed controller (examples/firmware) in
// closed loop with the thesis's plant, 15/20/30 µm at 50 Hz with sensor noise, once with every
// component in float and once in double. What a Cortex-M4F computes in hardware is good enough
// if the float loop's RMS tracking error is within 1 % (relative) of the double loop's.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "../../examples/firmware/thesis_controller.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"

namespace {

namespace mou = magctl::presets::mou2002;

/// RMS of r − y over the last second of 1.25 s at 4 kHz; the noise sequence is the same for
/// both scalars (drawn in double, then rounded to S).
template <class S>
double rms_tracking_error(double amplitude_um, unsigned seed) {
  auto controller = firmware::make_thesis_controller<S>().value();
  auto plant = magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()).value();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  const int n = 5000, settle = 1000, h = controller.horizon();
  double ss = 0;
  S y = plant.output();
  for (int k = 0; k < n; ++k) {
    const auto r = [&](int i) { return amplitude_um * std::sin(2 * std::numbers::pi * 50.0 * i / 4000.0); };
    const S u = controller.step(S(r(k + h)), S(double(y) + noise(rng)));
    y = plant.step(u);
    if (k >= settle) ss += (r(k) - double(y)) * (r(k) - double(y));
  }
  return std::sqrt(ss / (n - settle));
}

}  // namespace

TEST_CASE("float and double closed loops track alike on the thesis plant", "[firmware][float]") {
  for (double amplitude : {15.0, 20.0, 30.0}) {
    const double e_double = rms_tracking_error<double>(amplitude, 7);
    const double e_float = rms_tracking_error<float>(amplitude, 7);
    std::printf("amplitude %4.0f um: RMS error double %.6f um, float %.6f um, relative difference %.2e\n",
                amplitude, e_double, e_float, std::abs(e_float - e_double) / e_double);
    CHECK(std::isfinite(e_float));
    CHECK(std::abs(e_float - e_double) <= 0.01 * e_double);
  }
}
