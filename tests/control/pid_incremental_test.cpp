#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <string_view>
#include <type_traits>

#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::mentions;
using magctl::test::near;

namespace {

template <class S>
IncrementalPid<S> make_inc(const IncrementalPidParams<S>& p) {
  return magctl::test::made(IncrementalPid<S>::make(p));
}

}  // namespace

TEMPLATE_TEST_CASE("IncrementalPid gains are the thesis's K0, K1, K2", "[control][pid_incremental]", float, double) {
  using S = TestType;
  // The experiment's PID: Kp = 0.45, Ki = 0, Kd = 1e−5, T = 1/4000 s: Kd/T = 0.04.
  auto thesis = make_inc<S>({.kp = S(0.45), .ki = 0, .kd = S(1e-5), .sample_time = S(1.0 / 4000)});
  CHECK(thesis.k0() == near(S(0.49)));
  CHECK(thesis.k1() == near(S(-0.53)));
  CHECK(thesis.k2() == near(S(0.04)));
  // With Ki = 4: Ki T/2 = 0.0005 in K0 and K1 (the trapezoidal rule).
  auto with_i = make_inc<S>({.kp = S(0.45), .ki = 4, .kd = S(1e-5), .sample_time = S(1.0 / 4000)});
  CHECK(with_i.k0() == near(S(0.4905)));
  CHECK(with_i.k1() == near(S(-0.5295)));
  CHECK(with_i.k2() == near(S(0.04)));
  // Σ K = Ki T: a constant error moves u by Ki T e per sample.
  CHECK(with_i.k0() + with_i.k1() + with_i.k2() == near(S(0.001)));
}

TEMPLATE_TEST_CASE("IncrementalPid matches hand computation on a step sequence", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  // kp = 1, ki T/2 = 0.5, kd/T = 1: K0 = 2.5, K1 = −2.5, K2 = 1.
  auto pid = make_inc<S>({.kp = 1, .ki = 10, .kd = S(0.1), .sample_time = S(0.1)});
  const S e[] = {1, 1, 2, 0, -1};
  // Δu = 2.5 e(k) − 2.5 e(k−1) + e(k−2): 2.5, 0, 3.5, −4, −0.5, accumulated:
  const S expected[] = {S(2.5), S(2.5), 6, 2, S(1.5)};
  for (int k = 0; k < 5; ++k) CHECK(pid.step(e[k], S(0)) == near(expected[k]));
}

TEMPLATE_TEST_CASE("IncrementalPid equals the positional form while unsaturated", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  const S t = S(1.0 / 4000);
  auto inc = make_inc<S>({.kp = S(0.45), .ki = 50, .kd = S(1e-5), .sample_time = t});
  auto pos = Pid<S, AntiWindup::none>::make(
                 {.kp = S(0.45), .ki = 50, .kd = S(1e-5), .sample_time = t, .integral_rule = IntegralRule::trapezoidal})
                 .value();
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> noise(-1, 1);
  double worst = 0, scale = 0;
  for (int k = 0; k < 4000; ++k) {
    const S r = S(30 * std::sin(2 * 3.141592653589793 * 50 * k / 4000.0));
    const S y = S(0.9) * r + S(noise(gen));
    const S ff = S(0.1 * noise(gen));
    const S a = inc.step(r, y, ff);
    const S b = pos.step(r, y, ff);
    worst = std::max(worst, std::abs(double(a) - double(b)));
    scale = std::max(scale, std::abs(double(b)));
  }
  CAPTURE(worst, scale);
  CHECK(scale > 1);
  CHECK(worst <= (std::is_same_v<S, float> ? 1e-4 : 1e-11) * scale);
}

TEMPLATE_TEST_CASE("IncrementalPid does not wind up: it leaves the limit on the first reversed sample",
                   "[control][pid_incremental]", float, double) {
  using S = TestType;
  const S kp = 1, kd = S(0.001), t = S(0.01);
  auto pid = make_inc<S>({.kp = kp, .ki = 10, .kd = kd, .sample_time = t, .limits = {S(-2), S(2)}});
  for (int k = 0; k < 500; ++k) (void)pid.step(S(1), S(0));  // a positional PI would hold I ≈ 50 here
  CHECK(pid.output() == S(2));
  CHECK(pid.state().u_prev == S(2));
  CHECK(has(pid.faults(), Fault::saturated));
  // e = −1 after e = +1, +1: Δu = −K0 + K1 + K2 = −2 kp − 2 kd/T.
  const S u = pid.step(S(-1), S(0));
  CHECK(u == near(S(2) - 2 * kp - 2 * kd / t));
  CHECK_FALSE(has(pid.faults(), Fault::saturated));
}

TEMPLATE_TEST_CASE("IncrementalPid rate limit accumulates the limited output", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  auto pid = make_inc<S>({.kp = 0, .ki = 100, .sample_time = S(0.01), .max_rate = S(0.1)});
  for (int k = 0; k < 50; ++k) {
    REQUIRE(pid.step(S(1), S(0)) == near(S(0.1) * S(k + 1)));
    REQUIRE(has(pid.faults(), Fault::rate_limited));
  }
  // Reversal from the applied 5.0 (a positional integrator would stand at 49.5): the first
  // trapezoidal increment averages +1 and −1 (Δu = 0), the next is −Ki T = −1, rate-limited.
  CHECK(pid.step(S(-1), S(0)) == near(S(5)));
  CHECK(pid.step(S(-1), S(0)) == near(S(4.9)));
}

TEMPLATE_TEST_CASE("IncrementalPid gain changes are bumpless by construction", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  const S t = S(0.01);
  auto pid = make_inc<S>({.kp = 1, .ki = 10, .kd = S(0.001), .sample_time = t});
  S u = 0;
  for (int k = 0; k < 50; ++k) u = pid.step(S(1), S(0.5));
  SECTION("constant error: only Ki T e") {
    REQUIRE(pid.set_params({.kp = 3, .ki = 20, .kd = S(0.002), .sample_time = t}).ok());
    CHECK(pid.step(S(1), S(0.5)) - u == near(S(20) * t * S(0.5)));
  }
  SECTION("an invalid change is refused and changes nothing") {
    auto twin = pid;
    auto status = pid.set_params({.kp = 3, .ki = -20, .sample_time = t});
    REQUIRE_FALSE(status.ok());
    CHECK(status.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(status.error(), "ki = -20"));
    CHECK(pid.params().kp == S(1));
    for (int k = 0; k < 10; ++k) CHECK(pid.step(S(1), S(0.1) * S(k)) == twin.step(S(1), S(0.1) * S(k)));
  }
}

TEMPLATE_TEST_CASE("IncrementalPid manual to automatic transfer is bumpless", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  auto pid = make_inc<S>({.kp = 1, .ki = 10, .kd = S(0.1), .sample_time = S(0.1), .limits = {S(-4), S(4)}});
  (void)pid.step(S(1), S(0));
  REQUIRE(pid.set_manual(S(1.5)).ok());
  const S y[] = {S(0.2), S(0.4), S(0.5)};
  for (S yk : y) CHECK(pid.step(S(1), yk) == S(1.5));
  pid.set_auto();
  CHECK(pid.mode() == ControlMode::automatic);
  // The error history kept running in manual: e(k−1) = 0.5, e(k−2) = 0.6; K = 2.5, −2.5, 1.
  const S u = pid.step(S(1), S(0.6));  // e = 0.4
  CHECK(u == near(S(1.5) + S(2.5) * S(0.4) - S(2.5) * S(0.5) + S(1) * S(0.6)));
  CHECK_FALSE(pid.set_manual(std::numeric_limits<S>::infinity()).ok());
}

TEMPLATE_TEST_CASE("IncrementalPid holds its output on non-finite inputs and recovers", "[control][pid_incremental]",
                   float, double) {
  using S = TestType;
  const IncrementalPidParams<S> params{.kp = 1, .ki = 10, .kd = S(0.01), .sample_time = S(0.01), .limits = {S(-4), S(4)}};
  auto pid = make_inc(params);
  auto twin = make_inc(params);
  S u = 0;
  for (int k = 0; k < 10; ++k) {
    u = pid.step(S(1), S(0.05) * S(k));
    (void)twin.step(S(1), S(0.05) * S(k));
  }
  const auto before = pid.state();
  constexpr S nan = std::numeric_limits<S>::quiet_NaN();
  constexpr S inf = std::numeric_limits<S>::infinity();
  const S bad[][3] = {{nan, 0, 0}, {0, inf, 0}, {0, 0, -inf}, {0, std::numeric_limits<S>::max(), 0}};
  for (const auto& b : bad) {
    CHECK(pid.step(b[0], b[1], b[2]) == u);
    CHECK(has(pid.faults(), Fault::non_finite_input));
    CHECK(pid.state().u_prev == before.u_prev);
    CHECK(pid.state().e1 == before.e1);
    CHECK(pid.state().e2 == before.e2);
    CHECK(pid.state().ff_prev == before.ff_prev);
  }
  for (int k = 10; k < 30; ++k) {
    CHECK(pid.step(S(1), S(0.05) * S(k)) == twin.step(S(1), S(0.05) * S(k)));
    CHECK(pid.faults() == Fault::none);
  }
}

TEMPLATE_TEST_CASE("IncrementalPid reset starts from rest at u0", "[control][pid_incremental]", float, double) {
  using S = TestType;
  auto pid = make_inc<S>({.kp = 1, .ki = 10, .sample_time = S(0.1), .limits = {S(-4), S(4)}});
  for (int k = 0; k < 5; ++k) (void)pid.step(S(1), S(0));
  pid.reset(S(0.7));
  CHECK(pid.output() == S(0.7));
  CHECK(pid.state().e1 == S(0));
  CHECK(pid.step(S(1), S(0)) == near(S(0.7) + S(1.5)));  // u0 + K0 e, K0 = 1 + 0.5
  pid.reset(S(9));
  CHECK(pid.output() == S(4));  // clamped into the limits
}

TEMPLATE_TEST_CASE("IncrementalPid refuses invalid parameters, naming them", "[control][pid_incremental]", float,
                   double) {
  using S = TestType;
  const IncrementalPidParams<S> base{.kp = 1, .ki = 1, .kd = S(0.01), .sample_time = S(0.001)};
  REQUIRE(IncrementalPid<S>::make(base).ok());
  struct Case {
    void (*edit)(IncrementalPidParams<S>&);
    ErrorCode code;
    std::string_view name;
  };
  const Case cases[] = {
      {[](IncrementalPidParams<S>& p) { p.kp = -1; }, ErrorCode::invalid_argument, "kp = -1"},
      {[](IncrementalPidParams<S>& p) { p.ki = -1; }, ErrorCode::invalid_argument, "ki"},
      {[](IncrementalPidParams<S>& p) { p.kd = std::numeric_limits<S>::quiet_NaN(); }, ErrorCode::non_finite, "kd"},
      {[](IncrementalPidParams<S>& p) { p.sample_time = -1; }, ErrorCode::invalid_argument, "sample_time"},
      {[](IncrementalPidParams<S>& p) { p.limits = {1, -1}; }, ErrorCode::invalid_argument, "limits.lo = 1"},
      {[](IncrementalPidParams<S>& p) { p.max_rate = -1; }, ErrorCode::invalid_argument, "max_rate"},
  };
  for (const Case& c : cases) {
    auto p = base;
    c.edit(p);
    auto made = IncrementalPid<S>::make(p);
    REQUIRE_FALSE(made.ok());
    INFO(made.error().what());
    CHECK(made.error().code == c.code);
    CHECK(mentions(made.error(), "IncrementalPid: "));
    CHECK(mentions(made.error(), c.name));
  }
}

TEMPLATE_TEST_CASE("IncrementalPid: coefficients that overflow are refused; samples outside measurement_range held out",
                   "[control][pid_incremental]", float, double) {
  using S = TestType;
  const S big = std::is_same_v<S, float> ? S(1e30) : static_cast<S>(1e308);
  IncrementalPidParams<S> p{.kp = 1, .ki = 1, .kd = big, .sample_time = S(1e-4)};
  auto r = IncrementalPid<S>::make(p);
  REQUIRE_FALSE(r.ok());
  INFO(r.error().what());
  CHECK(mentions(r.error(), "kd = "));
  CHECK(mentions(r.error(), "overflow"));
  p.kd = S(0.001);
  p.measurement_range = {S(-100), S(100)};
  auto pid = IncrementalPid<S>::make(p).value();
  (void)pid.step(S(1), S(0));
  const S held = pid.output();
  const auto state = pid.state();
  CHECK(pid.step(S(1), S(-1e12)) == held);
  CHECK(pid.faults() == Fault::out_of_range);
  CHECK(pid.state().e1 == state.e1);
  CHECK(pid.step(S(1), std::numeric_limits<S>::infinity()) == held);
  CHECK(has(pid.faults(), Fault::non_finite_input));
}
