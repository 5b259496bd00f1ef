// LearningController: the feedback equation written out, held-out samples, deadbeat learning on
// a pure-delay plant (analysis: with L = 1, m = d, Q = 1 the loop |Q(1 − z^m L z^−d)| = 0), the
// guard on one more sample of delay than designed (|1 − e^{−jω}| > 1 for ω > π/3: the memory
// diverges there), and no heap in the step.
#include <catch2/catch.hpp>

#include <cmath>
#include <deque>
#include <limits>
#include <memory>
#include <numbers>

#include "magctl/control/learning_controller.hpp"
#include "support/counting_new.hpp"

namespace {

using magctl::Fault;
using magctl::has;
using Ctl = magctl::LearningController<double, 512, 8, 1>;

Ctl::Params base() {
  Ctl::Params p;
  p.sample_time = 1e-3;
  p.u_min = -10;
  p.u_max = 10;
  p.y_min = -100;
  p.y_max = 100;
  return p;
}

Ctl::Params memory(int lead) {
  Ctl::Params p = base();
  p.memory = true;
  p.period = 50;
  p.lead = lead;
  p.filter_taps = 1;
  p.filter[0] = 1;
  p.q = {1, 0};  // Q ≡ 1
  return p;
}

/// y(k + 1) = u(k − d): a pure delay of d + 1 samples from command to measurement.
struct DelayPlant {
  explicit DelayPlant(int d) : line(static_cast<std::size_t>(d), 0.0) {}
  double step(double u) {
    line.push_back(u);
    const double y = line.front();
    line.pop_front();
    return y;
  }
  std::deque<double> line;
};

double reference(int k) { return 3 * std::sin(2 * std::numbers::pi * k / 50.0) + std::cos(6 * std::numbers::pi * k / 50.0); }

}  // namespace

TEST_CASE("LearningController: feedback u = u0 + kp e(k) + ki sum_{j<k} e(j), written out") {
  auto p = base();
  p.kp = 0.5;
  p.ki = 0.1;
  p.u_bias = 1;
  auto c = Ctl::make(p);
  REQUIRE(c);
  const double e[] = {1, -2, 0.5, 3, 0};
  double sum = 0;
  for (double ek : e) {
    const double u = c->step(ek, 0);  // y = 0: e = r
    CHECK(u == Approx(1 + 0.5 * ek + 0.1 * sum).margin(1e-12));
    sum += ek;
  }
}

TEST_CASE("LearningController: a measurement outside the range or non-finite is held out and flagged") {
  auto p = base();
  p.ki = 0.1;
  auto c = Ctl::make(p);
  REQUIRE(c);
  (void)c->step(1, 0);
  const double integral = c->state().integral;
  const double u_before = c->step(1, 0.5);
  const double u_glitch = c->step(1, 1e8);
  CHECK(has(c->faults(), Fault::out_of_range));
  CHECK(u_glitch == Approx(u_before - 0.1 * 0.5 + 0.1 * 0.5).margin(1e-12));  // the last feedback part kept
  CHECK(c->state().integral == Approx(integral + 0.1 * 0.5));                  // nothing learned from the glitch
  (void)c->step(1, std::numeric_limits<double>::quiet_NaN());
  CHECK(has(c->faults(), Fault::non_finite_input));
  const double u_nan = c->step(1, std::numeric_limits<double>::infinity());
  CHECK(std::isfinite(u_nan));
  (void)c->step(1, 0.5);
  CHECK(c->faults() == Fault::none);
  // A reference beyond the range (a glitch of the reference's source) is held out too.
  const double before = c->state().integral;
  (void)c->step(1e300, 0.5);
  CHECK(has(c->faults(), Fault::out_of_range));
  CHECK(c->state().integral == before);
}

TEST_CASE("LearningController: refuses parameters that break their rules") {
  auto p = memory(3);
  p.lead = 49;  // > floor(N) − H − 1 = 48
  CHECK_FALSE(Ctl::make(p));
  p = memory(3);
  p.q = {1, 0.1};  // Q(1) = 1.2
  CHECK_FALSE(Ctl::make(p));
  p = memory(3);
  p.kp = 1e308;
  CHECK_FALSE(Ctl::make(p));
  p = memory(3);
  p.period = 600;  // > MaxPeriod
  CHECK_FALSE(Ctl::make(p));
}

TEST_CASE("LearningController: with L = 1, m = d + 1 and Q = 1 a pure-delay plant is learned in one period") {
  const int d = 2;
  auto c = Ctl::make(memory(d + 1));
  REQUIRE(c);
  DelayPlant plant(d);
  double y = 0, worst_late = 0;
  for (int k = 0; k < 400; ++k) {
    const double r = reference(k);
    const double u = c->step(r, y);
    if (k >= 150) worst_late = std::max(worst_late, std::abs(r - y));
    y = plant.step(u);
  }
  CHECK(worst_late < 1e-9);
  CHECK_FALSE(c->guard_tripped());
}

TEST_CASE("LearningController: the guard trips on one more sample of delay and leaves the feedback's level") {
  const int designed = 2;
  auto c = Ctl::make(memory(designed + 1));
  REQUIRE(c);
  DelayPlant plant(designed + 1);  // one sample more than the lead assumes
  double y = 0, e2 = 0, r2 = 0;
  int tripped_at = -1;
  const int n = 50 * 200;
  for (int k = 0; k < n; ++k) {
    const double r = reference(k);
    const double u = c->step(r, y);
    if (tripped_at < 0 && c->guard_tripped()) tripped_at = k;
    if (k >= n - 50 * 20) {
      e2 += (r - y) * (r - y);
      r2 += r * r;
    }
    y = plant.step(u);
    REQUIRE(std::abs(u) <= 10);
  }
  REQUIRE(tripped_at > 0);
  CHECK(has(c->faults(), Fault::guard_tripped));
  // Without feedback (kp = ki = 0) the feedback alone leaves e = r: the loop ends within 20 % of it.
  const double ratio = std::sqrt(e2 / r2);
  CHECK(ratio > 0.8);
  CHECK(ratio < 1.2);
}

TEST_CASE("LearningController: a slow drift (an actuator warming up) does not trip the guard") {
  // y(k + 1) = g(k) u(k − d) + o(k): the offset grows as 3 (k/K)² (the rod's expansion as the
  // coil's power rises) and the gain falls 20 % over K samples; the command stays inside its
  // limits (|u| ≤ (4.2 + 3) / 0.8 = 9). The memory (L = 0.5, Q = 1) follows the drift with a lag:
  // per period the offset moves by Δ = o'(k) N = 6 k N / K², and the error it leaves settles
  // near Δ / (0.5 g) — 0.0075 at the end (0.003 / 0.4). Its energy grows about 16-fold from the
  // first quarter to the end, slowly: a drift, not a divergence (the old rule, growth over
  // `guard_periods` periods to 4 E_min, tripped here and left the feedback alone: e ≈ r + o).
  const int designed = 2, n_period = 50, total = 100000;
  auto params = memory(designed + 1);
  params.guard_floor = 1e-6;  // a sensor noise of 0.001 RMS, as commissioning sets it (its σ²)
  auto c = Ctl::make(params);
  REQUIRE(c);
  std::deque<double> line(static_cast<std::size_t>(designed), 0.0);
  double y = 0, e2 = 0;
  int late = 0;
  for (int k = 0; k < total; ++k) {
    const double r = reference(k);
    const double u = c->step(r, y);
    REQUIRE(std::abs(u) < 9.5);
    if (k >= total - 20 * n_period) {
      e2 += (r - y) * (r - y);
      ++late;
    }
    const double x = static_cast<double>(k) / total;
    line.push_back(u);
    y = (1 - 0.2 * x) * line.front() + 3 * x * x;
    line.pop_front();
  }
  CHECK_FALSE(c->guard_tripped());
  const double rms = std::sqrt(e2 / late);
  CHECK(rms < 0.015);  // 2x the lag estimate
}

TEST_CASE("LearningController: step allocates nothing") {
  auto c = std::make_unique<Ctl>(Ctl::make(memory(3)).value());
  DelayPlant plant(2);
  double y = 0;
  magctl::test::CountingNew guard;
  for (int k = 0; k < 1000; ++k) y = plant.line.back() + 0 * c->step(reference(k), y);
  CHECK(guard.count() == 0);
}
