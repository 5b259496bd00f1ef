#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string_view>
#include <type_traits>

#include "control/smc_fixture.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_type;
using magctl::test::mentions;
using magctl::test::tol;
using smc_test::reference;

TEMPLATE_TEST_CASE("VariableGainSwitching computes eq. 4.27 with gain bounds", "[control][variable_gain]", float,
                   double) {
  using S = TestType;
  VariableGainParams<S> p;
  p.a = S(1.5);
  p.gain_min = S(0.2);
  p.gain_max = S(3);
  for_each_type<Sign, Saturation>([&](auto layer) {
    using Layer = typename decltype(layer)::type;
    p.boundary_layer = S(0.5);
    auto sw = VariableGainSwitching<S, Layer>::make(p).value();
    CHECK(sw.gain() == S(0.2));  // K_min before the first step
    for (int k = 0; k < 200; ++k) {
      const double s = 2 * std::sin(0.37 * k), up = 3 * std::cos(0.11 * k), um = 2 * std::sin(0.05 * k);
      const double K = std::clamp(1.5 * std::abs(up - um), 0.2, 3.0);  // eq. 4.27, bounded
      const double psi = std::is_same_v<Layer, Sign> ? (s > 0) - (s < 0) : std::clamp(s / 0.5, -1.0, 1.0);
      const S term = sw.step(S(s), S(up), S(um));
      INFO(Layer::name << " k = " << k);
      CHECK(double(sw.gain()) == Approx(K).epsilon(tol<S>(1e-14, 1e-6)));
      CHECK(double(term) == Approx(K * psi).epsilon(tol<S>(1e-13, 1e-5)).margin(1e-6));
    }
  });
}

TEMPLATE_TEST_CASE("The time-varying boundary layer follows the gain through a first-order filter",
                   "[control][variable_gain]", float, double) {
  using S = TestType;
  VariableGainParams<S> p;
  p.a = S(1);
  p.gain_min = S(0);
  p.gain_max = S(4);
  p.boundary_layer = S(2);        // φ_max
  p.boundary_layer_min = S(0.1);  // φ_min
  p.layer_bandwidth = S(200);
  p.sample_time = S(0.00025);
  auto sw = VariableGainSwitching<S, TimeVaryingLayer>::make(p).value();
  const double alpha = 0.00025 * 200 / (1 + 0.00025 * 200);
  double phi = 0.1;  // starts at φ_min
  for (int k = 0; k < 300; ++k) {
    const double s = std::sin(0.2 * k), up = k < 150 ? 3.0 : 0.5, um = 0;
    const double K = std::clamp(std::abs(up - um), 0.0, 4.0);
    const double target = std::clamp(2.0 * K / 4.0, 0.1, 2.0);
    phi += alpha * (target - phi);
    const S term = sw.step(S(s), S(up), S(um));
    CHECK(double(sw.boundary_layer()) == Approx(phi).epsilon(tol<S>(1e-12, 1e-5)));
    CHECK(double(term) == Approx(K * std::clamp(s / phi, -1.0, 1.0)).epsilon(tol<S>(1e-12, 1e-4)).margin(1e-6));
    CHECK(sw.boundary_layer() >= S(0.1));
    CHECK(sw.boundary_layer() <= S(2));
  }
  sw.reset();
  CHECK(sw.boundary_layer() == S(0.1));
}

TEMPLATE_TEST_CASE("Variable-gain parameters are validated, naming the parameter", "[control][variable_gain]", float,
                   double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  // The layer is a type: `layer` names the VariableGainSwitching<S, Layer> that must refuse p.
  auto refused = []<class Layer = Sign>(VariableGainParams<S> p, std::string_view name,
                                        std::type_identity<Layer> = {}) {
    auto r = VariableGainSwitching<S, Layer>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    INFO(r.error().what());
    CHECK(mentions(r.error(), name));
  };
  VariableGainParams<S> p;
  for (S a : {S(0.999), S(0), S(-1), nan, inf}) {
    p = {};
    p.a = a;
    refused(p, "a = ");
  }
  p = {};
  p.gain_min = S(-0.1);
  refused(p, "gain_min K_min");
  p = {};
  p.gain_min = S(5);
  p.gain_max = S(4);
  refused(p, "must be <= gain_max K_max");
  p = {};
  p.gain_max = inf;
  refused(p, "gain_max K_max");
  constexpr std::type_identity<Saturation> fixed_layer{};
  constexpr std::type_identity<TimeVaryingLayer> time_varying{};
  p = {};
  p.boundary_layer = S(0);
  refused(p, "boundary_layer phi", fixed_layer);
  p = {};
  p.boundary_layer_min = S(0);
  refused(p, "boundary_layer_min", time_varying);
  p.boundary_layer_min = S(3);
  p.boundary_layer = S(2);
  refused(p, "must be <= boundary_layer phi_max", time_varying);
  p = {};
  p.layer_bandwidth = S(-1);
  refused(p, "layer_bandwidth", time_varying);
  p = {};
  p.gain_max = S(0);
  refused(p, "gain_max K_max", time_varying);
  CHECK(VariableGainSwitching<S>::make(p).ok());  // K_max = 0 is a valid bound without a layer to scale
  p = {};
  p.sample_time = S(0);
  refused(p, "sample_time");
  p = {};
  p.gain_min = S(2);
  p.gain_max = S(2);  // K_min = K_max: a fixed gain, accepted
  CHECK(VariableGainSwitching<S>::make(p).ok());

  const auto model = smc_test::thesis_model<S>();
  VariableGainSmcParams<S> lp;
  lp.switching.sample_time = S(0.001);
  auto r = VariableGainSlidingModeLaw<S, 2>::make(model, lp);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "switching.sample_time"));
  lp = {};
  lp.switching.a = S(0.5);
  r = VariableGainSlidingModeLaw<S, 2>::make(model, lp);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "VariableGainSlidingModeLaw: a = "));
  lp = {};
  lp.surface.lambda = S(-10);
  CHECK(mentions(VariableGainSlidingModeLaw<S, 2>::make(model, lp).error(), "lambda"));
  // The layer's rules apply inside the law too.
  lp = {};
  lp.switching.layer_bandwidth = S(0);
  auto tv = VariableGainSlidingModeLaw<S, 2, TimeVaryingLayer>::make(model, lp);
  REQUIRE_FALSE(tv.ok());
  CHECK(mentions(tv.error(), "VariableGainSlidingModeLaw: layer_bandwidth"));
  // How Um is computed is a type (NominalModel, NominalObserver): anything else fails to compile
  // (tests/compile_fail/nominal_policy.cpp), so there is no run-time value to refuse.
}

TEMPLATE_TEST_CASE("Um is the equivalent control of the nominal model run in parallel (or Ueq)", "[control][variable_gain]",
                   float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  for_each_type<NominalModel, NominalObserver>([&](auto nominal) {
    using Nominal = typename decltype(nominal)::type;
    constexpr bool with_model = std::is_same_v<Nominal, NominalModel>;
    VariableGainSmcParams<S> p;
    p.switching.gain_max = S(3);
    auto law = VariableGainSlidingModeLaw<S, 2, Sign, Nominal>::make(model, p).value();
    // Oracle for NominalModel, in double: x_m(k+1) = A x_m + B Um, Um = (r − C x_m)/D.
    const Mat<double, 2, 2> A = model.A().template cast<double>();
    const Vec<double, 2> B = model.B().col(0).template cast<double>();
    const Vec<double, 2> C = model.C().row(0).transpose().template cast<double>();
    const double D = model.D()(0, 0);
    Vec<double, 2> xm = Vec<double, 2>::Zero();
    double u_prev = 0;
    for (int k = 0; k < 400; ++k) {
      const Vec<S, 2> xh(S(std::sin(0.02 * k)), S(std::cos(0.03 * k)));
      const double r = reference(k);
      const double ueq = (r - C.dot(xh.template cast<double>())) / D;
      double um = ueq;
      if (with_model) {
        um = (r - C.dot(xm)) / D;
        xm = (A * xm + B * um).eval();
      }
      const LawContext<S, 2> ctx{S(r), S(0.01 * std::sin(0.5 * k)), S(0), xh, S(u_prev), true, true};
      const S u = law.step(ctx);
      const double K = std::clamp(1.0 * std::abs(u_prev - um), 0.0, 3.0);
      INFO("k = " << k << " nominal model = " << with_model);
      CHECK(double(law.last_nominal_control()) == Approx(um).epsilon(tol<S>(1e-10, 1e-3)).margin(tol<S>(1e-12, 1e-4)));
      CHECK(double(law.switching().gain()) == Approx(K).epsilon(tol<S>(1e-9, 1e-3)).margin(tol<S>(1e-12, 1e-4)));
      const double s = law.surface().value();
      CHECK(double(u) == Approx(ueq + K * ((s > 0) - (s < 0))).epsilon(tol<S>(1e-10, 1e-3)).margin(1e-4));
      u_prev = double(u);
    }
    // x_m is the nominal model's state with NominalModel; NominalObserver keeps none.
    CHECK((double(law.nominal_state().norm()) == Approx(xm.norm()).epsilon(tol<S>(1e-9, 1e-3))));
    if (!with_model) CHECK(law.nominal_state() == Vec<S, 2>::Zero());
  });
}

namespace {

struct VgResult {
  double tv = 0, k_min = 1e300, k_max = 0, at_max = 0, phi_min = 1e300, phi_max = 0, e_max = 0;
  long n = 0;
};

template <class S, class Layer, class Nominal>
VgResult run_vg(VariableGainSmcParams<S> p, long settle, long measure) {
  const auto model = smc_test::thesis_model<S>();
  auto obs = LuenbergerObserver<S, 2>::make(model, smc_test::thesis_observer_gain(model)).value();
  auto c = make_observer_controller(obs, VariableGainSlidingModeLaw<S, 2, Layer, Nominal>::make(model, p).value(),
                                    smc_test::mou::command_limits<S>())
               .value();
  auto plant = DiscretePlant<S, 2>::make(model).value();
  VgResult res;
  S u_prev = S(0);
  smc_test::run_command_first(c, plant, settle + measure, [&](const smc_test::Sample<S>& sm) {
    const double K = c.law().switching().gain();
    const double phi = c.law().switching().boundary_layer();
    CHECK(std::abs(sm.u) <= S(4));
    if (sm.k >= settle) {
      res.tv += std::abs(double(sm.u) - double(u_prev));
      res.k_min = std::min(res.k_min, K);
      res.k_max = std::max(res.k_max, K);
      res.at_max += K == double(p.switching.gain_max) ? 1 : 0;
      res.phi_min = std::min(res.phi_min, phi);
      res.phi_max = std::max(res.phi_max, phi);
      res.e_max = std::max(res.e_max, std::abs(double(sm.r) - double(sm.y)));
      ++res.n;
    }
    u_prev = sm.u;
  });
  return res;
}

}  // namespace

TEMPLATE_TEST_CASE("Variable gain on the thesis model: K stays in its bounds, a > 1 drives it to K_max, a layer "
                   "that follows K removes the chattering",
                   "[control][variable_gain][thesis]", float, double) {
  using S = TestType;
  const double D = smc_test::thesis_model<S>().D()(0, 0), T = 1.0 / 4000, lambda = 10;
  for_each_type<NominalModel, NominalObserver>([&](auto nominal) {
    using Nominal = typename decltype(nominal)::type;
    constexpr bool with_model = std::is_same_v<Nominal, NominalModel>;
    VariableGainSmcParams<S> p;
    p.switching.a = S(1.2);
    p.switching.gain_min = S(0.05);
    p.switching.gain_max = S(1);
    const auto relay = run_vg<S, Sign, Nominal>(p, 2000, 4000);
    INFO("nominal model = " << with_model);
    CHECK(relay.k_min >= 0.05);
    CHECK(relay.k_max <= 1.0);
    // U(k−1) carries K(k−1) sgn S(k−1), so K(k) ≈ a (K(k−1) ± |ΔUm|): with a = 1.2 the gain
    // sits at K_max on most samples.
    CHECK(relay.at_max >= 0.9 * double(relay.n));
    // The relay's ±D K error (see sliding_mode_test): at most D K_max.
    CHECK(relay.e_max <= D * 1.0 * (1 + tol<S>(1e-9, 2e-3)));

    // Time-varying layer: φ = φ_max K/K_max filtered; φ_max twice the relay band at K_max.
    const double phi_star = D * 1.0 * (2 / T + 2 * lambda);
    p.switching.boundary_layer = S(2 * phi_star);
    p.switching.boundary_layer_min = S(100);
    p.switching.layer_bandwidth = S(200);
    const auto layer = run_vg<S, TimeVaryingLayer, Nominal>(p, 2000, 4000);
    CHECK(layer.phi_min >= 100);
    CHECK(layer.phi_max <= 2 * phi_star * (1 + 1e-6));
    const double factor = relay.tv / layer.tv;
    std::printf("variable_gain_smc_test (%s, Um from %s): TV relay %.1f, time-varying layer %.1f, factor %.2f; "
                "K in [%.3g, %.3g], phi in [%.4g, %.4g]\n",
                std::is_same_v<S, float> ? "float" : "double",
                with_model ? "nominal model" : "observer", relay.tv, layer.tv, factor, layer.k_min, layer.k_max,
                layer.phi_min, layer.phi_max);
    CHECK(factor > 2);
  });
}
