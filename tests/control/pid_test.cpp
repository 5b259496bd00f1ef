#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/control/pid.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::mentions;
using magctl::test::near;

namespace {

template <class S, AntiWindup AW = AntiWindup::clamping>
Pid<S, AW> make_pid(const PidParams<S>& p) {
  return magctl::test::made(Pid<S, AW>::make(p));
}

template <class S>
bool same_state(const PidState<S>& a, const PidState<S>& b) {
  return a.integral == b.integral && a.derivative == b.derivative && a.e_prev == b.e_prev &&
         a.ed_prev == b.ed_prev && a.r_prev == b.r_prev && a.y_prev == b.y_prev;
}

// A naive positional PI written out here: trapezoidal integral, no anti-windup, output clamped.
template <class S>
struct NaivePi {
  S kp, ki, t, lo, hi;
  S integral = 0, e_prev = 0;
  S step(S e) {
    integral += ki * t / 2 * (e + e_prev);
    e_prev = e;
    const S v = kp * e + integral;
    return v < lo ? lo : (v > hi ? hi : v);
  }
};

}  // namespace

TEMPLATE_TEST_CASE("Pid P, I and D parts match hand computation on a step sequence", "[control][pid]", float, double) {
  using S = TestType;
  const S r[] = {1, 1, 2, 0, -1};

  SECTION("P with setpoint weight b") {
    // u = kp (b r − y), kp = 2, b = 0.5.
    auto pid = make_pid<S>({.kp = 2, .sample_time = S(0.1), .b = S(0.5)});
    const S y[] = {0, S(0.5), S(0.5), 1, 0};
    const S expected[] = {1, 0, 1, -2, -1};
    for (int k = 0; k < 5; ++k) CHECK(pid.step(r[k], y[k]) == near(expected[k]));
  }
  SECTION("I under each integration rule") {
    // ki T = 1 and e = r: backward I(k) = Σ_{j≤k} e, forward Σ_{j<k} e, trapezoidal Σ (e_j + e_{j−1})/2.
    struct Rule {
      IntegralRule rule;
      S expected[5];
    };
    const Rule rules[] = {{IntegralRule::backward_euler, {1, 2, 4, 4, 3}},
                          {IntegralRule::forward_euler, {0, 1, 2, 4, 4}},
                          {IntegralRule::trapezoidal, {S(0.5), S(1.5), 3, 4, S(3.5)}}};
    for (const Rule& rule : rules) {
      auto pid = make_pid<S>({.ki = 10, .sample_time = S(0.1), .integral_rule = rule.rule});
      for (int k = 0; k < 5; ++k) CHECK(pid.step(r[k], S(0)) == near(rule.expected[k]));
    }
  }
  SECTION("D on error, unfiltered: kd (e(k) − e(k−1))/T") {
    auto pid = make_pid<S>({.kd = S(0.1), .sample_time = S(0.1)});  // kd/T = 1
    const S expected[] = {1, 0, 1, -2, -1};
    for (int k = 0; k < 5; ++k) CHECK(pid.step(r[k], S(0)) == near(expected[k]));
  }
  SECTION("D on measurement (c = 0): −kd (y(k) − y(k−1))/T, blind to the reference") {
    auto pid = make_pid<S>({.kd = S(0.1), .sample_time = S(0.1), .c = 0});
    const S y[] = {0, 1, 3, 3, 2};
    const S expected[] = {0, -1, -2, 0, 1};
    for (int k = 0; k < 5; ++k) CHECK(pid.step(S(5) + r[k], y[k]) == near(expected[k]));
  }
  SECTION("the sum of the parts") {
    // kp = 2 → P = 2e; trapezoidal I; kd/T = 1 → D = Δe.
    auto pid = make_pid<S>({.kp = 2, .ki = 10, .kd = S(0.1), .sample_time = S(0.1)});
    const S expected[] = {S(3.5), S(3.5), 8, 2, S(0.5)};
    for (int k = 0; k < 5; ++k) CHECK(pid.step(r[k], S(0)) == near(expected[k]));
  }
}

TEMPLATE_TEST_CASE("Pid feed-forward adds to the output and leaves the state alone", "[control][pid]", float, double) {
  using S = TestType;
  auto a = make_pid<S>({.kp = 1, .ki = 5, .kd = S(0.01), .sample_time = S(0.01)});
  auto b = a;
  for (int k = 0; k < 20; ++k) {
    const S r = std::sin(S(0.3) * S(k));
    const S y = S(0.5) * std::cos(S(0.2) * S(k));
    const S ff = S(0.1) * S(k % 3);
    CHECK(a.step(r, y, ff) == near(b.step(r, y) + ff));
  }
  CHECK(same_state(a.state(), b.state()));
}

TEMPLATE_TEST_CASE("Pid derivative filter: step response equals its closed form", "[control][pid]", float, double) {
  using S = TestType;
  const S t = S(0.001), kd = S(0.02), tf = S(0.01);
  // Tustin: D(k) = bd a^k for a unit step of e_d from rest, a = (2Tf − T)/(2Tf + T), bd = 2 kd/(2Tf + T).
  const double a = (2.0 * 0.01 - 0.001) / (2.0 * 0.01 + 0.001);
  const double bd = 2.0 * 0.02 / (2.0 * 0.01 + 0.001);

  SECTION("given Tf") {
    auto pid = make_pid<S>({.kd = kd, .sample_time = t, .filter_tf = tf});
    CHECK(pid.filter_time_constant() == tf);
    double area = 0;
    for (int k = 0; k < 200; ++k) {
      const S u = pid.step(S(1), S(0));
      REQUIRE(u == near(S(bd * std::pow(a, k))));
      // The continuous filter's impulse response kd/Tf e^{−t/Tf}, sampled mid-interval.
      if (k < 30) CHECK(double(u) == Approx(0.02 / 0.01 * std::exp(-(k + 0.5) * 0.001 / 0.01)).epsilon(0.005));
      area += double(u) * 0.001;
    }
    // Σ D T = kd (1 − a^200): the derivative of a unit step carries area kd.
    CHECK(area == Approx(0.02 * (1 - std::pow(a, 200))).epsilon(1e-4));
  }
  SECTION("given N: Tf = kd/(kp N)") {
    auto pid = make_pid<S>({.kp = 1, .kd = kd, .sample_time = t, .filter_n = 2});
    CHECK(pid.filter_time_constant() == near(tf));
    for (int k = 0; k < 50; ++k) REQUIRE(pid.step(S(1), S(0)) == near(S(1 + bd * std::pow(a, k))));
  }
  SECTION("Tf = T/2 is the unfiltered backward difference") {
    auto half = make_pid<S>({.kd = kd, .sample_time = t, .filter_tf = t / 2});
    auto none = make_pid<S>({.kd = kd, .sample_time = t});
    for (int k = 0; k < 30; ++k) {
      const S e = std::sin(S(0.7) * S(k));
      CHECK(half.step(e, S(0)) == near(none.step(e, S(0))));
    }
  }
}

TEMPLATE_TEST_CASE("Pid anti-windup on a held error: integrator bounds and recovery in closed form", "[control][pid]",
                   float, double) {
  using S = TestType;
  // kp = 1, ki T = 0.1, limits ±2; e = +1 for 200 samples, then e = −1.
  const PidParams<S> base{.kp = 1, .ki = 10, .sample_time = S(0.01), .limits = {S(-2), S(2)}};
  auto run = [&](auto& pid, S& integral_max) {
    integral_max = 0;
    for (int k = 0; k < 200; ++k) {
      (void)pid.step(S(1), S(0));
      integral_max = std::max(integral_max, std::abs(pid.state().integral));
    }
    int saturated_after_reversal = 0;
    for (int k = 0; k < 400; ++k) {
      const S u = pid.step(S(-1), S(0));
      if (u == S(2)) ++saturated_after_reversal;
    }
    return saturated_after_reversal;
  };

  // No anti-windup: the naive PI written in the test, and the Pid with AntiWindup::none.
  auto none = make_pid<S, AntiWindup::none>(base);
  NaivePi<S> naive{1, 10, S(0.01), -2, 2};
  for (int k = 0; k < 600; ++k) {
    const S r = k < 200 ? S(1) : S(-1);
    REQUIRE(none.step(r, S(0)) == near(naive.step(r)));
  }
  // I(199) = 0.05 + 0.1·199 = 19.95; after the reversal I falls by 0.1 per sample and the
  // output stays at +2 while −1 + I > 2: 170 samples.
  none.reset();
  S i_none = 0;
  const int stuck_none = run(none, i_none);
  CHECK(i_none == Approx(19.95).epsilon(1e-4));
  CHECK(stuck_none == 170);

  // Clamping: integration stops once v would exceed 2, so I ≤ hi − kp e = 1 (here 0.95); the
  // first reversed sample gives v = −1 + 0.95 = −0.05, inside the limits at once.
  auto clamping = make_pid<S, AntiWindup::clamping>(base);
  STATIC_REQUIRE(std::is_same_v<decltype(clamping), Pid<S>>);  // clamping is the default
  S i_clamp = 0;
  const int stuck_clamp = run(clamping, i_clamp);
  CHECK(i_clamp <= S(1));
  CHECK(i_clamp == near(S(0.95)));
  CHECK(stuck_clamp == 0);

  // Back-calculation, kt = 20/s: I settles where ki T e + kt T (hi − v) = 0, i.e.
  // I* = hi − kp e − ki T e + (ki/kt) e = 2 − 1 − 0.1 + 0.5 = 1.4.
  auto bc_params = base;
  bc_params.kt = 20;
  auto back = make_pid<S, AntiWindup::back_calculation>(bc_params);
  for (int k = 0; k < 200; ++k) (void)back.step(S(1), S(0));
  CHECK(back.state().integral == near(S(1.4)));
  CHECK(has(back.faults(), Fault::saturated));
  back.reset();
  S i_back = 0;
  const int stuck_back = run(back, i_back);
  CHECK(i_back <= S(1.4) + S(1e-4));
  CHECK(stuck_back == 0);
}

TEMPLATE_TEST_CASE("Pid anti-windup recovers faster than a naive PI in a saturated loop", "[control][pid]", float,
                   double) {
  using S = TestType;
  // First-order plant y(k+1) = 0.95 y(k) + 0.05 u(k) (DC gain 1), u limited to ±1.2, r = 2 is
  // out of reach for 300 samples (the integrator winds up), then r = 0.
  const S kp = S(0.5), ki = 20, t = S(0.01);
  auto recovery = [&](auto&& controller) {
    S y = 0;
    for (int k = 0; k < 300; ++k) y = S(0.95) * y + S(0.05) * controller(S(2), y);
    for (int k = 0; k < 3000; ++k) {
      if (std::abs(y) < S(0.05)) return k;
      y = S(0.95) * y + S(0.05) * controller(S(0), y);
    }
    return 3000;
  };
  NaivePi<S> naive{kp, ki, t, S(-1.2), S(1.2)};
  const int k_naive = recovery([&](S r, S y) { return naive.step(r - y); });
  auto clamping = make_pid<S>({.kp = kp, .ki = ki, .sample_time = t, .limits = {S(-1.2), S(1.2)}});
  const int k_clamp = recovery([&](S r, S y) { return clamping.step(r, y); });
  auto back = make_pid<S, AntiWindup::back_calculation>({.kp = kp,
                                                          .ki = ki,
                                                          .sample_time = t,
                                                          .kt = ki / kp,  // Tt = Ti = kp/ki, a common choice for a PI
                                                          .limits = {S(-1.2), S(1.2)}});
  const int k_back = recovery([&](S r, S y) { return back.step(r, y); });
  CAPTURE(k_naive, k_clamp, k_back);
  CHECK(k_naive < 3000);
  CHECK(k_clamp * 10 < k_naive);  // measured: 232 vs 16 (clamping) and 17 (back-calculation)
  CHECK(k_back * 10 < k_naive);
}

TEMPLATE_TEST_CASE("Pid clamping also holds the integrator while rate limited", "[control][pid]", float, double) {
  using S = TestType;
  // ki T = 1, output slewing at 0.1 per sample: a naive integrator would reach 100 after 100
  // samples of e = 1; with clamping it never runs ahead of the output by more than one increment.
  auto pid = make_pid<S>({.ki = 100, .sample_time = S(0.01), .max_rate = S(0.1)});
  S u_prev = 0;
  int rate_limited = 0;
  for (int k = 0; k < 100; ++k) {
    const S u = pid.step(S(1), S(0));
    REQUIRE(u - u_prev <= S(0.1) + S(1e-5));
    REQUIRE(pid.state().integral <= u + S(1) + S(1e-4));
    rate_limited += has(pid.faults(), Fault::rate_limited) ? 1 : 0;
    u_prev = u;
  }
  CHECK(rate_limited > 80);
  CHECK(pid.state().integral < S(10));  // a naive integrator: 99.5
}

TEMPLATE_TEST_CASE("Pid setpoint weights act on the reference only", "[control][pid]", float, double) {
  using S = TestType;
  SECTION("b scales the proportional reaction to the reference, not to the measurement") {
    auto weighted = make_pid<S>({.kp = 2, .sample_time = S(0.01), .b = S(0.25)});
    auto plain = make_pid<S>({.kp = 2, .sample_time = S(0.01)});
    CHECK(weighted.step(S(1), S(0)) == near(S(0.5)));  // kp b Δr
    CHECK(plain.step(S(1), S(0)) == near(S(2)));
    weighted.reset();
    plain.reset();
    CHECK(weighted.step(S(0), S(1)) == near(plain.step(S(0), S(1))));  // −kp Δy either way
  }
  SECTION("b changes the transient, not the steady state, of a loop with integral action") {
    for (S b : {S(0), S(1)}) {
      auto pid = make_pid<S>({.kp = S(0.5), .ki = 20, .sample_time = S(0.01), .b = b});
      S y = 0, u = 0;
      for (int k = 0; k < 3000; ++k) {
        u = pid.step(S(1), y);
        if (k == 0) CHECK(u == near(S(0.5) * b + S(0.1)));  // kp b r + ki T/2 e
        y = S(0.95) * y + S(0.05) * u;
      }
      CHECK(y == Approx(1).margin(1e-4));
    }
  }
  SECTION("c = 1 kicks on a reference step, c = 0 does not") {
    auto on_error = make_pid<S>({.kd = S(0.1), .sample_time = S(0.01)});
    auto on_measurement = make_pid<S>({.kd = S(0.1), .sample_time = S(0.01), .c = 0});
    CHECK(on_error.step(S(1), S(0)) == near(S(10)));  // kd/T Δr
    CHECK(on_measurement.step(S(1), S(0)) == S(0));
    CHECK(on_measurement.step(S(1), S(0.5)) == near(S(-5)));  // −kd/T Δy
  }
}

TEMPLATE_TEST_CASE("Pid gain changes are bumpless", "[control][pid]", float, double) {
  using S = TestType;
  const S t = S(0.01);
  auto pid = make_pid<S>({.kp = 1, .ki = 10, .kd = S(0.001), .sample_time = t});
  S u = 0;
  for (int k = 0; k < 50; ++k) u = pid.step(S(1), S(0.5));  // e = 0.5 held
  const PidParams<S> stronger{.kp = 3, .ki = 20, .kd = S(0.002), .sample_time = t};

  SECTION("constant error: only the integral moves") {
    REQUIRE(pid.set_params(stronger).ok());
    CHECK(pid.params().kp == S(3));
    const S u_next = pid.step(S(1), S(0.5));
    // New ki T e = 0.1; an unadjusted switch would jump by (3 − 1)·0.5 more.
    CHECK(u_next - u == near(S(20) * t * S(0.5)));
  }
  SECTION("changing error: the step is what the new gains give for the error change alone") {
    REQUIRE(pid.set_params(stronger).ok());
    const S e0 = S(0.5), e1 = S(0.7);  // y drops to 0.3
    const S u_next = pid.step(S(1), S(0.3));
    const S expected = S(3) * (e1 - e0) + S(20) * t / 2 * (e1 + e0) + S(0.002) / t * (e1 - e0);
    CHECK(u_next - u == near(expected));
  }
  SECTION("changing b and c does not kick") {
    auto p = pid.params();
    p.b = S(0.5);
    p.c = 0;
    REQUIRE(pid.set_params(p).ok());
    CHECK(pid.step(S(1), S(0.5)) - u == near(S(10) * t * S(0.5)));
  }
  SECTION("an invalid change is refused and changes nothing") {
    auto twin = pid;
    auto bad = stronger;
    bad.kt = -1;
    auto status = pid.set_params(bad);
    REQUIRE_FALSE(status.ok());
    CHECK(status.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(status.error(), "kt"));
    CHECK(pid.params().kp == S(1));
    CHECK(same_state(pid.state(), twin.state()));
    for (int k = 0; k < 10; ++k) CHECK(pid.step(S(1), S(0.1) * S(k)) == twin.step(S(1), S(0.1) * S(k)));
  }
  SECTION("new limits keep the last output, clamped") {
    auto p = pid.params();
    p.limits = {S(-0.5), S(0.5)};
    REQUIRE(pid.set_params(p).ok());
    CHECK(pid.output() == S(0.5));
    CHECK(pid.step(S(1), S(0.5)) == S(0.5));
    CHECK(has(pid.faults(), Fault::saturated));
  }
}

TEMPLATE_TEST_CASE("Pid manual to automatic transfer is bumpless", "[control][pid]", float, double) {
  using S = TestType;
  const S kp = 1, ki = 10, t = S(0.01);
  auto pid = make_pid<S>({.kp = kp, .ki = ki, .kd = S(0.001), .sample_time = t, .limits = {S(-4), S(4)}});
  for (int k = 0; k < 20; ++k) (void)pid.step(S(1), S(0));
  REQUIRE(pid.set_manual(S(1.5)).ok());
  CHECK(pid.mode() == ControlMode::manual);
  S y = 0;
  for (int k = 0; k < 30; ++k) {
    y = S(0.2) + S(0.01) * S(k);
    CHECK(pid.step(S(1), y) == S(1.5));
  }
  // While in manual the integrator tracks the output: I = u − P − D.
  const S d_last = S(0.001) / t * (-S(0.01));  // e_d fell by 0.01 in the last sample
  CHECK(pid.state().integral == near(S(1.5) - kp * (S(1) - y) - d_last));
  pid.set_auto();
  const S e_prev = S(1) - y;
  const S y_next = y + S(0.01);
  const S e = S(1) - y_next;
  const S u = pid.step(S(1), y_next);
  // The first automatic output moves from 1.5 only by what the error change gives.
  const S expected = S(1.5) + kp * (e - e_prev) + ki * t / 2 * (e + e_prev) + S(0.001) / t * (e - e_prev) - d_last;
  CHECK(u == near(expected));
  // An integrator left at its automatic value (1.95) would have jumped by about 1.
  CHECK(std::abs(u - S(1.5)) < S(0.1));

  SECTION("the manual output is limited too") {
    auto slow = make_pid<S>({.kp = 1, .sample_time = t, .limits = {S(-4), S(4)}, .max_rate = S(0.5)});
    REQUIRE(slow.set_manual(S(9)).ok());
    const S expected_ramp[] = {S(0.5), 1, S(1.5), 2, S(2.5), 3, S(3.5), 4, 4};
    for (S x : expected_ramp) CHECK(slow.step(S(0), S(0)) == near(x));
    CHECK(has(slow.faults(), Fault::saturated));
    auto bad = slow.set_manual(std::numeric_limits<S>::quiet_NaN());
    REQUIRE_FALSE(bad.ok());
    CHECK(bad.error().code == ErrorCode::non_finite);
    CHECK(slow.step(S(0), S(0)) == S(4));  // still the old manual value
  }
}

TEMPLATE_TEST_CASE("Pid holds its output on non-finite inputs and recovers", "[control][pid]", float, double) {
  using S = TestType;
  constexpr S nan = std::numeric_limits<S>::quiet_NaN();
  constexpr S inf = std::numeric_limits<S>::infinity();
  const PidParams<S> params{.kp = 10, .ki = 10, .kd = S(0.001), .sample_time = S(0.01), .limits = {S(-4), S(4)}};
  auto pid = make_pid(params);
  auto twin = make_pid(params);  // sees only the finite samples
  auto r_of = [](int k) { return S(0.3) * std::sin(S(0.1) * S(k)); };
  auto y_of = [](int k) { return S(0.2) * std::sin(S(0.1) * S(k) - S(0.5)); };
  S u = 0;
  for (int k = 0; k < 10; ++k) {
    u = pid.step(r_of(k), y_of(k));
    (void)twin.step(r_of(k), y_of(k));
  }
  const PidState<S> before = pid.state();
  struct Bad {
    S r, y, ff;
  };
  const S huge = std::numeric_limits<S>::max();
  const Bad bad[] = {{nan, 0, 0}, {0, inf, 0}, {0, -inf, 0}, {0, 0, nan}, {0, huge, 0} /* kp y overflows */};
  for (const Bad& b : bad) {
    const S held = pid.step(b.r, b.y, b.ff);
    CHECK(held == u);
    CHECK(is_finite(held));
    CHECK(std::abs(held) <= S(4));
    CHECK(has(pid.faults(), Fault::non_finite_input));
    CHECK(same_state(pid.state(), before));
  }
  for (int k = 10; k < 40; ++k) {
    CHECK(pid.step(r_of(k), y_of(k)) == twin.step(r_of(k), y_of(k)));
    CHECK_FALSE(has(pid.faults(), Fault::non_finite_input));
  }
}

TEMPLATE_TEST_CASE("Pid reset returns to the state it was made in", "[control][pid]", float, double) {
  using S = TestType;
  const PidParams<S> params{.kp = 1, .ki = 10, .kd = S(0.01), .sample_time = S(0.01), .filter_tf = S(0.02)};
  auto fresh = make_pid(params);
  auto used = make_pid(params);
  for (int k = 0; k < 30; ++k) (void)used.step(S(1), S(0.1) * S(k));
  REQUIRE(used.set_manual(S(2)).ok());
  (void)used.step(S(1), S(0));
  used.reset();
  CHECK(used.mode() == ControlMode::automatic);
  CHECK(same_state(used.state(), fresh.state()));
  for (int k = 0; k < 30; ++k) CHECK(used.step(S(1), S(0.05) * S(k)) == fresh.step(S(1), S(0.05) * S(k)));
  // reset(u0) starts from the operating point u0 (the thesis's u0).
  used.reset(S(0.7));
  CHECK(used.output() == S(0.7));
  CHECK(used.step(S(0), S(0)) == near(S(0.7)));
}

TEMPLATE_TEST_CASE("Pid refuses invalid parameters, naming them", "[control][pid]", float, double) {
  using S = TestType;
  constexpr S nan = std::numeric_limits<S>::quiet_NaN();
  const PidParams<S> base{.kp = 1, .ki = 1, .kd = S(0.01), .sample_time = S(0.001)};
  REQUIRE(Pid<S>::make(base).ok());
  struct Case {
    void (*edit)(PidParams<S>&);
    ErrorCode code;
    std::string_view name;
  };
  const Case cases[] = {
      {[](PidParams<S>& p) { p.kp = -1; }, ErrorCode::invalid_argument, "kp = -1"},
      {[](PidParams<S>& p) { p.ki = -0.5; }, ErrorCode::invalid_argument, "ki = -0.5"},
      {[](PidParams<S>& p) { p.kd = -1; }, ErrorCode::invalid_argument, "kd"},
      {[](PidParams<S>& p) { p.kp = std::numeric_limits<S>::infinity(); }, ErrorCode::non_finite, "kp"},
      {[](PidParams<S>& p) { p.sample_time = 0; }, ErrorCode::invalid_argument, "sample_time"},
      {[](PidParams<S>& p) { p.sample_time = nan; }, ErrorCode::non_finite, "sample_time"},
      {[](PidParams<S>& p) { p.filter_tf = -0.01; }, ErrorCode::invalid_argument, "filter_tf"},
      {[](PidParams<S>& p) { p.filter_tf = 0.0004; }, ErrorCode::invalid_argument, "filter_tf"},  // < T/2
      {[](PidParams<S>& p) { p.filter_n = 1000; }, ErrorCode::invalid_argument, "filter_n"},  // Tf = 1e-5 < T/2
      {[](PidParams<S>& p) { p.filter_n = -1; }, ErrorCode::invalid_argument, "filter_n"},
      {[](PidParams<S>& p) { p.kp = 0, p.filter_n = 5; }, ErrorCode::invalid_argument, "filter_n"},
      {[](PidParams<S>& p) { p.filter_n = 5, p.filter_tf = 0.01; }, ErrorCode::invalid_argument, "filter_tf"},
      {[](PidParams<S>& p) { p.b = 1.5; }, ErrorCode::invalid_argument, "b = 1.5"},
      {[](PidParams<S>& p) { p.c = -1; }, ErrorCode::invalid_argument, "c = -1"},
      {[](PidParams<S>& p) { p.kt = -1; }, ErrorCode::invalid_argument, "kt = -1"},
      {[](PidParams<S>& p) { p.kt = 2000; }, ErrorCode::invalid_argument, "kt"},  // kt T > 1
      {[](PidParams<S>& p) { p.limits = {4, -4}; }, ErrorCode::invalid_argument, "limits.lo = 4"},
      {[](PidParams<S>& p) { p.limits = {-4, std::numeric_limits<S>::quiet_NaN()}; }, ErrorCode::non_finite,
       "limits.hi"},
      {[](PidParams<S>& p) { p.max_rate = 0; }, ErrorCode::invalid_argument, "max_rate"},
  };
  for (const Case& c : cases) {
    PidParams<S> p = base;
    c.edit(p);
    auto made = Pid<S>::make(p);
    REQUIRE_FALSE(made.ok());
    INFO(made.error().what());
    CHECK(made.error().code == c.code);
    CHECK(mentions(made.error(), "Pid: "));
    CHECK(mentions(made.error(), c.name));
  }
  // Back-calculation (now a type) needs a tracking gain: kt = 0 is refused for it alone.
  {
    auto made = Pid<S, AntiWindup::back_calculation>::make(base);
    REQUIRE_FALSE(made.ok());
    CHECK(made.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(made.error(), "Pid: "));
    CHECK(mentions(made.error(), "kt"));
    CHECK(Pid<S, AntiWindup::none>::make(base).ok());
  }
  // Boundary values that are allowed.
  PidParams<S> edge = base;
  edge.filter_tf = S(0.0005);  // exactly T/2
  edge.kt = S(1000);           // exactly 1/T
  edge.b = 0;
  edge.c = 1;
  CHECK(Pid<S, AntiWindup::back_calculation>::make(edge).ok());
}

TEMPLATE_TEST_CASE("Pid propose evaluates the next request without changing anything", "[control][pid]", float,
                   double) {
  using S = TestType;
  auto pid = make_pid<S>({.kp = 2, .ki = 10, .kd = S(0.01), .sample_time = S(0.01), .filter_tf = S(0.02),
                          .limits = {S(-100), S(100)}});
  for (int k = 0; k < 20; ++k) {
    const S r = std::sin(S(0.2) * S(k)), y = S(0.3) * std::cos(S(0.1) * S(k)), ff = S(0.01) * S(k);
    const PidState<S> before = pid.state();
    const S v = pid.propose(r, y, ff);
    CHECK(pid.propose(r, y, ff) == v);
    CHECK(same_state(pid.state(), before));
    CHECK(pid.step(r, y, ff) == near(v));
  }
  CHECK(std::isnan(pid.propose(std::numeric_limits<S>::quiet_NaN(), S(0))));
  REQUIRE(pid.set_manual(S(1.5)).ok());
  CHECK(pid.propose(S(0), S(0)) == S(1.5));
}

TEMPLATE_TEST_CASE("Pid: coefficients that overflow are refused; samples outside measurement_range are held out",
                   "[control][pid]", float, double) {
  using S = TestType;
  const S big = std::is_same_v<S, float> ? S(1e30) : static_cast<S>(1e308);
  SECTION("kd = 1e308 (today: 0 V on every sample), kp, ki alike") {
    for (int which = 0; which < 3; ++which) {
      PidParams<S> p{.kp = 1, .ki = 1, .kd = S(0.001), .sample_time = S(1e-4)};
      (which == 0 ? p.kd : which == 1 ? p.kp : p.ki) = big;
      const auto r = Pid<S>::make(p);
      REQUIRE_FALSE(r.ok());
      INFO(r.error().what());
      CHECK(mentions(r.error(), which == 0 ? "kd = " : which == 1 ? "kp = " : "ki = "));
      CHECK(mentions(r.error(), "overflow"));
    }
    PidParams<S> p{.kp = 1, .sample_time = S(1e-4)};
    p.measurement_range = {S(1), S(-1)};
    const auto r = Pid<S>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "measurement_range"));
  }
  SECTION("an r or y outside the range: out_of_range, output and state held; NaN: non_finite_input") {
    const PidParams<S> base{.kp = S(0.5), .ki = 20, .sample_time = S(0.01), .limits = {S(-4), S(4)},
                            .measurement_range = {S(-100), S(100)}};
    auto pid = Pid<S>::make(base).value();
    auto twin = pid;  // never sees the glitches
    for (int k = 0; k < 50; ++k) {
      const S r = S(std::sin(0.2 * k)), y = S(0.3 * std::sin(0.2 * k - 0.4));
      const S u = pid.step(r, y);
      CHECK(u == twin.step(r, y));
      if (k % 10 == 5) {
        const S held = pid.output();
        const auto state = pid.state().integral;
        CHECK(pid.step(r, S(1e3)) == held);
        CHECK(pid.faults() == Fault::out_of_range);
        CHECK(pid.step(S(-1e8), y) == held);
        CHECK(pid.faults() == Fault::out_of_range);
        CHECK(pid.step(r, std::numeric_limits<S>::quiet_NaN()) == held);
        CHECK(has(pid.faults(), Fault::non_finite_input));
        CHECK(pid.state().integral == state);
      }
    }
    // At the range's edge a sample is accepted.
    (void)pid.step(S(100), S(-100));
    CHECK_FALSE(has(pid.faults(), Fault::out_of_range));
  }
}
