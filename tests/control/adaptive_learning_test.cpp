// AdaptiveLearningController on a pure-delay plant y(k) = g u(k − 1 − d) (+ noise): with the
// memory L = kr, Q = 1 and the lead matched, one period multiplies the error by 1 − g kr s
// (s the gain scale): the loop learns while |1 − g kr s| < 1. The expectations follow from it:
// kr = 0.9 diverges when g rises to 2.5 (|1 − 2.25| = 1.25) unless s falls towards ρ₀/ρ̂ = 1/2.5.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <array>
#include <limits>
#include <memory>
#include <numbers>
#include <random>

#include "magctl/control/adaptive_learning.hpp"
#include "magctl/core/concepts.hpp"
#include "support/counting_new.hpp"

namespace {

using magctl::Fault;
using magctl::has;

template <class S>
using Adaptive = magctl::AdaptiveLearningController<S, 512, 8, 1, 4, 8>;

constexpr int delay = 2, period = 50;

template <class S>
typename Adaptive<S>::InnerParams inner(S kr) {
  typename Adaptive<S>::InnerParams p;
  p.sample_time = S(1e-3);
  p.u_min = -50;
  p.u_max = 50;
  p.y_min = -100;
  p.y_max = 100;
  p.memory = true;
  p.period = period;
  p.lead = delay + 1;
  p.filter_taps = 1;
  p.filter[0] = kr;
  p.q = {1, 0};  // Q ≡ 1
  p.guard_floor = S(1e-4);  // the noise's energy (σ = 0.01)
  return p;
}

template <class S>
typename Adaptive<S>::Adaptation adaptation() {
  typename Adaptive<S>::Adaptation a;
  a.na = 0;
  a.nb = 1;
  a.b[0] = 1;
  a.nk = delay + 1;  // y(k) = u(k − 1 − d): the timing rule's nk
  a.forgetting = S(0.99);
  a.update_every = period;
  a.warmup = 4 * period;
  a.max_step = S(0.25);
  a.min_ratio = S(0.5);
  a.max_ratio = S(4);
  a.min_power = S(0.01);
  return a;
}

double reference(int k) { return 3 * std::sin(2 * std::numbers::pi * k / period) + std::cos(6 * std::numbers::pi * k / period); }

/// y(k) = gain(k) u(k − 1 − d) + σ n(k), driven sample by sample.
struct Plant {
  std::array<double, delay> line{};  // u(k − 1), …, u(k − d) as a ring: no heap in the loop
  std::size_t at = 0;
  std::mt19937 gen{7};
  std::normal_distribution<double> n{0, 1};
  double sigma = 0.01;
  double step(double u, double gain) {
    const double oldest = line[at];
    line[at] = u;
    at = (at + 1) % line.size();
    return gain * oldest + sigma * n(gen);
  }
};

template <class C>
double run(C& c, int samples, double (*gain)(int), int from, double* scale_out = nullptr) {
  Plant plant;
  double y = 0, e2 = 0;
  int n = 0;
  for (int k = 0; k < samples; ++k) {
    const double r = reference(k);
    const auto u = static_cast<double>(c.step(static_cast<decltype(c.step(0, 0))>(r), static_cast<decltype(c.step(0, 0))>(y)));
    REQUIRE(std::isfinite(u));
    if (k >= from) {
      e2 += (r - y) * (r - y);
      ++n;
    }
    y = plant.step(u, gain(k));
  }
  (void)scale_out;
  return std::sqrt(e2 / n);
}

}  // namespace

static_assert(magctl::Controller<Adaptive<double>>);
static_assert(magctl::Controller<Adaptive<float>>);
static_assert(noexcept(std::declval<Adaptive<float>&>().step(0.f, 0.f)));

TEMPLATE_TEST_CASE("AdaptiveLearningController: the gain rises 2.5-fold; the fixed memory diverges, the adaptive one re-scales",
                   "", double, float) {
  using S = TestType;
  const auto gain = +[](int k) { return k < 20000 ? 1.0 : 2.5; };
  auto fixed = Adaptive<S>::Inner::make_unique(inner<S>(S(0.9)));
  REQUIRE(fixed);
  const double fixed_rms = run(**fixed, 40000, gain, 36000);
  CHECK((*fixed)->guard_tripped());
  CHECK(fixed_rms > 1.0);  // the feedback alone (kp = 0): e = r, RMS 2.3

  auto c = Adaptive<S>::make_unique(inner<S>(S(0.9)), adaptation<S>());
  REQUIRE(c);
  const double rms = run(**c, 40000, gain, 36000);
  CHECK_FALSE((*c)->inner().guard_tripped());
  CHECK((*c)->state().rho0 == Approx(1.0).epsilon(0.02));                 // the design's gain
  CHECK((*c)->state().scale == Approx(1 / 2.5).epsilon(0.03));            // s = ρ₀ / ρ̂
  CHECK((*c)->state().rho / (*c)->state().rho0 == Approx(2.5).epsilon(0.03));
  // Learned to the noise: the memory's noise gain for |1 − g kr s| = 0.1 is below 1.5 σ.
  CHECK(rms < 0.03);
}

TEST_CASE("AdaptiveLearningController: a slow gain fall is followed; the scale equals the inverse ratio") {
  const auto gain = +[](int k) { return 1.0 - 0.4 * std::min(1.0, k / 60000.0); };
  auto c = Adaptive<double>::make_unique(inner(0.5), adaptation<double>());
  REQUIRE(c);
  const double rms = run(**c, 80000, gain, 70000);
  CHECK((*c)->state().scale == Approx(1 / 0.6).epsilon(0.03));
  CHECK(rms < 0.03);
  CHECK(!has((*c)->faults(), Fault::ill_conditioned));
}

TEST_CASE("AdaptiveLearningController: 10^7 samples without excitation change nothing and stay bounded") {
  auto c = Adaptive<double>::make_unique(inner(0.5), adaptation<double>());
  REQUIRE(c);
  Plant plant;
  double y = 0, worst = 0;
  for (long k = 0; k < 10'000'000; ++k) {
    const double u = (*c)->step(0.0, y);
    worst = std::max(worst, std::abs(u));
    y = plant.step(u, 1.0);
  }
  CHECK((*c)->state().accepted == 0);  // the model output's variance never reached min_power
  CHECK((*c)->state().scale == 1.0);
  CHECK((*c)->state().rho0 == 0.0);
  CHECK(worst < 1.0);  // the memory learns noise only: |u| of the order of σ
}

TEST_CASE("AdaptiveLearningController: a glitch per 4000 samples is held out of the estimate") {
  auto c = Adaptive<double>::make_unique(inner(0.5), adaptation<double>());
  REQUIRE(c);
  Plant plant;
  double y = 0;
  int flagged = 0;
  for (int k = 0; k < 200000; ++k) {
    const double measured = k % 4000 == 3999 ? 1e8 : y;
    const double u = (*c)->step(reference(k), measured);
    REQUIRE(std::abs(u) <= 50);
    if (k % 4000 == 3999 && has((*c)->faults(), Fault::out_of_range)) ++flagged;
    y = plant.step(u, 1.0);
  }
  CHECK(flagged == 50);
  CHECK((*c)->state().rho / (*c)->state().rho0 == Approx(1.0).epsilon(0.02));
  CHECK((*c)->state().scale == Approx(1.0).epsilon(0.03));
}

TEST_CASE("AdaptiveLearningController: an implausible estimate keeps the last good scale and is flagged") {
  // The sensor's gain collapses to 0.2 (a loose mount, a failing gauge): ρ̂/ρ₀ → 0.2 < min_ratio.
  // The scale follows only while the ratio is plausible: at most 1/0.5 (one step past it).
  const auto gain = +[](int k) { return k < 20000 ? 1.0 : 0.2; };
  auto c = Adaptive<double>::make_unique(inner(0.5), adaptation<double>());
  REQUIRE(c);
  (void)run(**c, 60000, gain, 50000);
  CHECK((*c)->state().implausible);
  CHECK(has((*c)->faults(), Fault::ill_conditioned));
  CHECK((*c)->state().scale <= 2.0 * 1.25);
  CHECK((*c)->state().rho / (*c)->state().rho0 < 0.5);
}

TEST_CASE("AdaptiveLearningController: make_unique refuses what breaks a rule, naming it") {
  auto a = adaptation<double>();
  a.min_power = 0;
  auto c = Adaptive<double>::make_unique(inner(0.5), a);
  REQUIRE_FALSE(c);
  CHECK_THAT(std::string(c.error().what()), Catch::Contains("min_power"));
  a = adaptation<double>();
  a.forgetting = 0.5;
  CHECK_THAT(std::string(Adaptive<double>::make_unique(inner(0.5), a).error().what()), Catch::Contains("forgetting"));
  a = adaptation<double>();
  a.nk = 0;
  CHECK_THAT(std::string(Adaptive<double>::make_unique(inner(0.5), a).error().what()), Catch::Contains("nk"));
  a = adaptation<double>();
  a.max_ratio = 0.9;
  CHECK_THAT(std::string(Adaptive<double>::make_unique(inner(0.5), a).error().what()), Catch::Contains("max_ratio"));
  a = adaptation<double>();
  a.b[0] = std::numeric_limits<double>::quiet_NaN();
  CHECK_THAT(std::string(Adaptive<double>::make_unique(inner(0.5), a).error().what()), Catch::Contains("b[0]"));
  auto bad_inner = inner(0.5);
  bad_inner.lead = 1000;
  CHECK_THAT(std::string(Adaptive<double>::make_unique(bad_inner, adaptation<double>()).error().what()), Catch::Contains("lead"));
}

TEST_CASE("AdaptiveLearningController: step allocates nothing, re-scalings included") {
  auto c = Adaptive<double>::make_unique(inner(0.5), adaptation<double>());
  REQUIRE(c);
  Plant plant;
  double y = 0;
  for (int k = 0; k < 20000; ++k) y = plant.step((*c)->step(reference(k), y), 1.0);
  magctl::test::CountingNew guard;
  for (int k = 20000; k < 40000; ++k) y = plant.step((*c)->step(reference(k), y), k < 30000 ? 1.0 : 1.5);
  CHECK(guard.count() == 0);
  CHECK((*c)->state().rescalings > 0);
}
