#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string_view>

#include "control/smc_fixture.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::mentions;
using magctl::test::tol;

namespace {

/// max |S| over the second half of a run of the normalised sliding dynamics
///     Ṡ = −w + ρ(t),  ρ(t) = ρ0 sin(ω t)  (|ρ̇| ≤ C = ρ0 ω),
/// integrated with the same explicit Euler step as the controller: S(k+1) = S(k) + T(ρ − w(k)).
template <class S, class W>
double sliding_accuracy(W&& w_of_s, double T, double seconds) {
  const double rho0 = 2, omega = 3;
  double s = 0.5;  // start off the surface
  const long n = long(seconds / T);
  double worst = 0;
  for (long k = 0; k < n; ++k) {
    const double w = double(w_of_s(S(s)));
    s += T * (rho0 * std::sin(omega * double(k) * T) - w);
    if (k > n / 2) worst = std::max(worst, std::abs(s));
  }
  return worst;
}

}  // namespace

TEMPLATE_TEST_CASE("SuperTwisting follows its explicit recursion", "[control][super_twisting]", float, double) {
  using S = TestType;
  SuperTwistingParams<S> p;
  p.k1 = S(1.7);
  p.k2 = S(40);
  p.integrator_limit = S(0.5);
  p.sample_time = S(0.001);
  auto sta = SuperTwisting<S>::make(p).value();
  double v = 0;
  bool clamped = false;
  for (int k = 0; k < 400; ++k) {
    const double s = std::sin(0.05 * k) + 0.2 * std::cos(0.9 * k);
    const bool integrate = k % 50 != 7;
    const double sg = (s > 0) - (s < 0);
    const double w = 1.7 * std::sqrt(std::abs(s)) * sg + v;  // w(k) uses v(k)
    if (integrate) v = std::clamp(v + 0.001 * 40 * sg, -0.5, 0.5);
    clamped = clamped || std::abs(v) == 0.5;
    CHECK(double(sta.step(S(s), integrate)) == Approx(w).epsilon(tol<S>(1e-12, 1e-5)).margin(1e-6));
    CHECK(double(sta.integral_state()) == Approx(v).epsilon(tol<S>(1e-12, 1e-5)).margin(1e-6));
  }
  CHECK(clamped);  // the test reached the integrator limit
  sta.reset();
  CHECK(sta.integral_state() == S(0));
}

TEMPLATE_TEST_CASE("SuperTwisting refuses invalid gains and checks Levant's conditions", "[control][super_twisting]",
                   float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  auto refused = [](SuperTwistingParams<S> p, std::string_view name) {
    auto r = SuperTwisting<S>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    INFO(r.error().what());
    CHECK(mentions(r.error(), name));
  };
  for (S bad : {S(0), S(-1), nan, inf}) {
    SuperTwistingParams<S> p;
    p.k1 = bad;
    refused(p, "k1 = ");
    p = {};
    p.k2 = bad;
    refused(p, "k2 = ");
  }
  SuperTwistingParams<S> p;
  p.integrator_limit = S(0);
  refused(p, "integrator_limit");
  p.integrator_limit = nan;
  refused(p, "integrator_limit");
  p = {};
  p.sample_time = S(-1);
  refused(p, "sample_time");
  p = {};
  p.perturbation_bound = S(-1);
  refused(p, "perturbation_bound");
  // C = 1: k2 must exceed 1, and k1² ≥ 4 (k2 + 1)/(k2 − 1): k2 = 2 → k1 ≥ √12 = 3.464.
  p = {};
  p.perturbation_bound = S(1);
  p.k2 = S(1);
  p.k1 = S(100);
  refused(p, "k2 = ");
  p.k2 = S(2);
  p.k1 = S(3.4);
  refused(p, "k1 = ");
  p.k1 = S(3.47);
  CHECK(SuperTwisting<S>::make(p).ok());

  const auto model = smc_test::thesis_model<S>();
  SuperTwistingLawParams<S> lp;
  lp.switching.k2 = S(0);
  auto r = SuperTwistingLaw<S, 2>::make(model, lp);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "SuperTwistingLaw: k2"));
  lp = {};
  lp.surface.sample_time = S(1);
  CHECK(mentions(SuperTwistingLaw<S, 2>::make(model, lp).error(), "surface.sample_time"));
  // The term's own T (it integrates v) must be the model's as well.
  lp = {};
  lp.switching.sample_time = S(0.001);
  r = SuperTwistingLaw<S, 2>::make(model, lp);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "switching.sample_time"));
  CHECK(mentions(r.error(), "differs"));
  lp = {};
  lp.switching.perturbation_bound = S(1);
  lp.switching.k2 = S(2);
  lp.switching.k1 = S(3.4);  // below √12: Levant's condition checked inside the law too
  CHECK(mentions(SuperTwistingLaw<S, 2>::make(model, lp).error(), "SuperTwistingLaw: k1 = "));
}

TEMPLATE_TEST_CASE("Sliding accuracy: super-twisting |S| = O(T^2), the relay |S| = O(T)", "[control][super_twisting]",
                   float, double) {
  using S = TestType;
  // ρ0 = 2, ω = 3: |ρ| ≤ 2 and C = |ρ̇| ≤ 6. Levant's sufficient conditions with k2 = 10 > 6:
  // k1² ≥ 4·6·16/4 = 96 → k1 = 10. The relay needs K > |ρ| = 2: K = 3.
  const double T1 = 1e-3, T2 = T1 / 4;
  auto sta_accuracy = [](double T) {
    SuperTwistingParams<S> p;
    p.k1 = S(10);
    p.k2 = S(10);
    p.perturbation_bound = S(6);
    p.sample_time = S(T);
    auto sta = SuperTwisting<S>::make(p).value();
    return sliding_accuracy<S>([&](S s) { return sta.step(s); }, T, 6.0);
  };
  auto relay_accuracy = [](double T) {
    return sliding_accuracy<S>([](S s) { return S(3) * sign(s); }, T, 6.0);
  };
  const double sta1 = sta_accuracy(T1), sta2 = sta_accuracy(T2);
  const double relay1 = relay_accuracy(T1), relay2 = relay_accuracy(T2);
  std::printf("super_twisting_test (%s): max|S| super-twisting %.3g (T) -> %.3g (T/4), ratio %.1f; relay %.3g -> %.3g, "
              "ratio %.1f\n",
              std::is_same_v<S, float> ? "float" : "double", sta1, sta2, sta1 / sta2, relay1, relay2, relay1 / relay2);
  CHECK(sta1 < relay1);
  // Quartering T: O(T²) divides by 16, O(T) by 4.
  CHECK(sta1 / sta2 >= 10);
  CHECK(relay1 / relay2 <= 6);
  CHECK(relay1 / relay2 >= 3);
  // Absolute: the relay's band is one step of K + |ρ| ≤ 5, i.e. 5 T.
  CHECK(relay1 <= 5 * T1 * 1.001);
}

TEMPLATE_TEST_CASE("Super-twisting on the thesis model: continuous command, far less variation than the relay",
                   "[control][super_twisting][thesis]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const Vec<S, 2> L = smc_test::thesis_observer_gain(model);
  auto run = [&](auto law, double& tv, double& e_max, double& v_max) {
    auto c = make_observer_controller(LuenbergerObserver<S, 2>::make(model, L).value(), law,
                                      smc_test::mou::command_limits<S>())
                 .value();
    auto plant = DiscretePlant<S, 2>::make(model).value();
    S u_prev = S(0);
    tv = e_max = v_max = 0;
    smc_test::run_command_first(c, plant, 6000, [&](const smc_test::Sample<S>& sm) {
      CHECK(std::abs(sm.u) <= S(4));
      if (sm.k >= 2000) {
        tv += std::abs(double(sm.u) - double(u_prev));
        e_max = std::max(e_max, std::abs(double(sm.r) - double(sm.y)));
        if constexpr (requires { c.law().twisting(); })
          v_max = std::max(v_max, std::abs(double(c.law().twisting().integral_state())));
      }
      u_prev = sm.u;
    });
  };
  SuperTwistingLawParams<S> p;
  p.switching.k1 = S(1e-3);
  p.switching.k2 = S(100);
  p.switching.integrator_limit = S(1);
  SlidingModeParams<S> rp;
  rp.switching.gain = S(1);
  double tv_sta, e_sta, v_sta, tv_relay, e_relay, v_relay;
  run(SuperTwistingLaw<S, 2>::make(model, p).value(), tv_sta, e_sta, v_sta);
  run(SlidingModeLaw<S, 2>::make(model, rp).value(), tv_relay, e_relay, v_relay);
  std::printf("super_twisting_test (%s): thesis model, TV super-twisting %.1f vs relay K = 1 %.1f (factor %.1f); "
              "max |e| %.3g vs %.3g um; max |v| %.3g\n",
              std::is_same_v<S, float> ? "float" : "double", tv_sta, tv_relay, tv_relay / tv_sta, e_sta, e_relay, v_sta);
  CHECK(v_sta <= 1);
  CHECK(tv_relay / tv_sta > 5);
  CHECK(e_sta < 0.1 * e_relay);
}
