// The calibrated Terfenol-D preset (sim/presets/terfenol.hpp) meets the thesis's targets,
// measured here independently of magctl-calibrate: the fundamental by a least-squares fit of
// (sin, cos, 1) solved from its 3×3 normal equations (the tool projects on sin and cos), other
// warm-up and record lengths, a sweep held twice as long, and branch crossings found by scanning.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::sim;
using namespace magctl::test;

namespace {

constexpr double sample_time = 1.0 / 4000.0;
constexpr double pi = std::numbers::pi;

struct Fundamental {
  double gain, phase_deg, half_range;
};

/// y(k) = step(A sin(2π f kT)); after 8 periods, fit y ≈ p sin + q cos + r over 6 periods.
template <class S>
Fundamental fundamental(double amplitude, double frequency) {
  auto plant = made(JilesAthertonActuator<S>::make(terfenol_actuator(S(sample_time))));
  const int per = static_cast<int>(std::lround(1.0 / (frequency * sample_time)));
  std::array<std::array<double, 3>, 3> g{};
  std::array<double, 3> h{};
  double lo = 1e300, hi = -1e300;
  for (int k = 0; k < 14 * per; ++k) {
    const double phase = 2 * pi * frequency * k * sample_time;
    const double y = double(plant.step(S(amplitude * std::sin(phase))));
    if (k < 8 * per) continue;
    const std::array<double, 3> z{std::sin(phase), std::cos(phase), 1.0};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) g[i][j] += z[i] * z[j];
      h[i] += z[i] * y;
    }
    lo = std::min(lo, y);
    hi = std::max(hi, y);
  }
  // Cramer's rule on the 3×3 normal equations.
  const auto det = [](const std::array<std::array<double, 3>, 3>& m) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  const double d = det(g);
  std::array<double, 2> x{};
  for (int c = 0; c < 2; ++c) {
    auto m = g;
    for (int i = 0; i < 3; ++i) m[i][c] = h[i];
    x[c] = det(m) / d;
  }
  return {std::hypot(x[0], x[1]) / amplitude, std::atan2(x[1], x[0]) * 180 / pi, (hi - lo) / 2};
}

/// The settled output at each level of 0 → +u_max → −u_max → +u_max (levels k·step), each held
/// `hold` samples: first the descending branch (from +u_max), then the ascending one.
struct Branches {
  std::vector<double> level, down, up;
};

Branches sweep(double u_max, double step, int hold) {
  auto plant = made(JilesAthertonActuator<double>::make(terfenol_actuator(sample_time)));
  const int n = static_cast<int>(std::lround(u_max / step));
  Branches b;
  double y = 0;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j < hold; ++j) plant.step(i * step);
  for (int i = n; i >= -n; --i) {
    for (int j = 0; j < hold; ++j) y = plant.step(i * step);
    b.level.insert(b.level.begin(), i * step);
    b.down.insert(b.down.begin(), y);
  }
  for (int i = -n; i <= n; ++i) {
    for (int j = 0; j < hold; ++j) y = plant.step(i * step);
    b.up.push_back(y);
  }
  return b;
}

}  // namespace

TEMPLATE_TEST_CASE("terfenol preset: 50 Hz, 3 V: gain 11.1 um/V +-3 %, phase -15 deg +-3 deg", "[sim][preset]", float,
                   double) {
  using S = TestType;
  const auto f = fundamental<S>(3.0, 50.0);
  INFO("gain " << f.gain << " um/V, phase " << f.phase_deg << " deg");
  CHECK(f.gain == Approx(11.1).epsilon(0.03));
  CHECK(f.phase_deg == Approx(-15.0).margin(3.0));
}

TEST_CASE("terfenol preset: the amplitude grows faster than linearly with the drive", "[sim][preset]") {
  const auto a1 = fundamental<double>(1.0, 50.0).half_range;
  const auto a2 = fundamental<double>(2.0, 50.0).half_range;
  const auto a3 = fundamental<double>(3.0, 50.0).half_range;
  INFO("amplitudes " << a1 << ", " << a2 << ", " << a3 << " um");
  CHECK(a2 > 2.0 * a1);
  CHECK(a3 > 1.5 * a2);
}

TEST_CASE("terfenol preset: the +-11 V sweep in 1 V steps shows a loop tens of um wide", "[sim][preset]") {
  const auto b = sweep(11.0, 1.0, 400);  // 0.1 s per level: the coil and the mechanics settle in ms
  double width = 0;
  for (std::size_t i = 0; i < b.level.size(); ++i) width = std::max(width, std::abs(b.down[i] - b.up[i]));
  INFO("loop width " << width << " um (thesis: up to about 100 um, part of it possibly thermal drift)");
  CHECK(width >= 20.0);
  CHECK(width <= 100.0);
  // The loop closes at the ends of the sweep (same level, same state up to the return point).
  CHECK(b.down.back() == Approx(b.up.back()).margin(0.05));
}

TEST_CASE("terfenol preset: the loop's field width at the rest point is near the published 130 Oe", "[sim][preset]") {
  const auto b = sweep(11.0, 0.05, 20);
  const double g_v = terfenol_actuator(sample_time).field_per_volt;
  // Descending branch: the highest level where y is still > 0 next to one where it is ≤ 0.
  // Ascending: the highest level where y rises through 0. Widths in volts, to Oe by g_v.
  double u_down = 0, u_up = 0;
  bool found_down = false, found_up = false;
  for (std::size_t i = b.level.size() - 1; i > 0 && !found_down; --i)
    if (b.down[i] > 0 && b.down[i - 1] <= 0) {
      u_down = b.level[i - 1] + 0.05 * (0 - b.down[i - 1]) / (b.down[i] - b.down[i - 1]);
      found_down = true;
    }
  for (std::size_t i = b.level.size() - 1; i > 0 && !found_up; --i)
    if (b.up[i] >= 0 && b.up[i - 1] < 0) {
      u_up = b.level[i - 1] + 0.05 * (0 - b.up[i - 1]) / (b.up[i] - b.up[i - 1]);
      found_up = true;
    }
  REQUIRE(found_down);
  REQUIRE(found_up);
  const double oe = (u_up - u_down) * g_v * 4e-3 * pi;  // 1 Oe = 1000/(4π) A/m
  INFO("field width " << oe << " Oe (published about 130 Oe)");
  CHECK(oe > 65.0);
  CHECK(oe < 260.0);
}

TEST_CASE("terfenol preset: the +-4 V command range keeps the field positive (no butterfly)", "[sim][preset]") {
  const auto p = terfenol_actuator(sample_time);
  CHECK(p.bias_field - 4.0 * p.field_per_volt > 0);
  CHECK(p.sample_time == sample_time);
}
