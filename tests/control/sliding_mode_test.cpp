#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string_view>
#include <vector>

#include "control/smc_fixture.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/model/polynomial.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_type;
using magctl::test::mentions;
using magctl::test::tol;
using smc_test::reference;

namespace {

template <class S>
DiscreteStateSpace<S, 2> model_with(S a11, S a12, S c1, S c2, S d) {
  Mat<S, 2, 2> A;
  A << a11, a12, S(1), S(0);
  Mat<S, 1, 1> D;
  D << d;
  return DiscreteStateSpace<S, 2>::make(A, Vec<S, 2>(S(1), S(0)), RowVec<S, 2>(c1, c2), D, S(0.00025)).value();
}

}  // namespace

TEMPLATE_TEST_CASE("switching functions follow their definitions", "[control][sliding_mode]", float, double) {
  using S = TestType;
  const S inv_phi = S(0.5);  // φ = 2
  for (S s : {S(-7), S(-2), S(-0.3), S(0), S(0.3), S(2), S(7)}) {
    CHECK(Sign::apply(s, inv_phi) == (s > 0 ? S(1) : (s < 0 ? S(-1) : S(0))));
    const S sat_expect = s / 2 > 1 ? S(1) : (s / 2 < -1 ? S(-1) : s / 2);
    CHECK(Saturation::apply(s, inv_phi) == Approx(sat_expect));
    CHECK(Tanh::apply(s, inv_phi) == Approx(std::tanh(double(s) / 2)));
  }
  STATIC_REQUIRE(SwitchingFunction<Sign> && SwitchingFunction<Saturation> && SwitchingFunction<Tanh>);
  STATIC_REQUIRE(!Sign::uses_boundary_layer && Saturation::uses_boundary_layer && Tanh::uses_boundary_layer);
  STATIC_REQUIRE(std::is_same_v<typename FixedGainSwitching<S>::function_type, Sign>);  // the thesis's relay by default
  auto sw = FixedGainSwitching<S, Saturation>::make({S(9.5), S(4)}).value();
  CHECK(sw.term(S(1)) == Approx(9.5 / 4));
  CHECK(sw.term(S(-100)) == Approx(-9.5));
}

TEMPLATE_TEST_CASE("FixedGainSwitching and SlidingModeLaw refuse invalid parameters", "[control][sliding_mode]", float,
                   double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  for (S k : {S(-1), S(-1e-6), nan, inf}) {
    auto r = FixedGainSwitching<S>::make({k, S(1)});
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(r.error(), "gain K"));
  }
  for (S phi : {S(0), S(-1), nan, inf, std::numeric_limits<S>::denorm_min()}) {
    auto r = FixedGainSwitching<S, Saturation>::make({S(1), phi});
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "boundary_layer phi"));
  }
  CHECK(FixedGainSwitching<S, Tanh>::make({S(0), S(1e-3)}).ok());  // K = 0 is pure Ueq

  const auto model = smc_test::thesis_model<S>();
  SlidingModeParams<S> p;
  p.surface.lambda = S(0);
  auto r = SlidingModeLaw<S, 2>::make(model, p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "lambda"));
  p = {};
  p.switching.gain = S(-2);
  r = SlidingModeLaw<S, 2>::make(model, p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "SlidingModeLaw: gain K"));
  p = {};
  p.switching.boundary_layer = S(0);
  CHECK(mentions(SlidingModeLaw<S, 2>::make(model, p).error(), "boundary_layer"));
  p = {};
  p.surface.sample_time = S(0.001);
  r = SlidingModeLaw<S, 2>::make(model, p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "surface.sample_time"));
}

TEMPLATE_TEST_CASE("EquivalentControl inverts the model for D != 0 and D = 0", "[control][sliding_mode]", float,
                   double) {
  using S = TestType;
  // D ≠ 0: u = (r − C x̂)/D — thesis eq. 4.11 with the corrected C, D.
  const auto model = smc_test::thesis_model<S>();
  auto eq = EquivalentControl<S, 2>::make(model).value();
  CHECK(eq.horizon() == 0);
  const Vec<S, 2> x(S(1.5), S(-0.25));
  const S r = S(12);
  const double c1 = model.C()(0, 0), c2 = model.C()(0, 1), d = model.D()(0, 0);
  CHECK(double(eq.compute(r, x)) == Approx((12 - c1 * 1.5 - c2 * -0.25) / d).epsilon(tol<S>(1e-14, 1e-6)));
  // The zero dynamics are the numerator's roots 0.9656 and 0.0371 (B = 7.56088 − 7.5816 q⁻¹ + 0.2708 q⁻²).
  CHECK(double(eq.zero_radius()) == Approx(0.96565).epsilon(1e-4));

  // D = 0, C B ≠ 0: one-step-ahead inverse u = (r(k+1) − C A x̂)/(C B).
  const auto m1 = model_with<S>(S(1.2872), S(-0.29768), S(2.15076), S(-1.97992), S(0));
  auto eq1 = EquivalentControl<S, 2>::make(m1).value();
  CHECK(eq1.horizon() == 1);
  CHECK(double(eq1.input_gain()) == Approx(2.15076));
  const Vec<S, 2> ax = m1.A() * x;
  const double cax = 2.15076 * double(ax(0)) - 1.97992 * double(ax(1));
  CHECK(double(eq1.compute(r, x)) == Approx((12 - cax) / 2.15076).epsilon(tol<S>(1e-13, 1e-5)));

  // D = 0, C B = 0, C A B ≠ 0: relative degree 2, u = (r(k+2) − C A² x̂)/(C A B).
  const auto m2 = model_with<S>(S(0.5), S(-0.1), S(0), S(3), S(0));
  auto eq2 = EquivalentControl<S, 2>::make(m2).value();
  CHECK(eq2.horizon() == 2);
  CHECK(double(eq2.input_gain()) == Approx(3.0));  // C A B = [0 3]·[0.5; 1] = 3

  // The faithful model: 3-sample dead time as delay states, D = 0 → ρ = 3.
  auto eq5 = EquivalentControl<S, 5>::make(smc_test::mou::faithful_state_space<S>()).value();
  CHECK(eq5.horizon() == 3);
  CHECK(double(eq5.input_gain()) == Approx(7.56088).epsilon(1e-5));
}

TEMPLATE_TEST_CASE("EquivalentControl refuses models it cannot invert", "[control][sliding_mode]", float, double) {
  using S = TestType;
  // Non-minimum phase: numerator zero at z = 2 (C = [1 −2] in controllable form, D = 0 → zero −c2/c1 = 2).
  auto r = EquivalentControl<S, 2>::make(model_with<S>(S(0.5), S(-0.06), S(1), S(-2), S(0)));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  CHECK(mentions(r.error(), "non-minimum phase"));
  // D ≠ 0 with a zero outside: y = (1 + 0 q⁻¹ − 3 q⁻²)... A − B C/D has |z| > 1.
  r = EquivalentControl<S, 2>::make(model_with<S>(S(0), S(0), S(0), S(-3), S(1)));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  // The input never reaches the output: C = 0, D = 0.
  r = EquivalentControl<S, 2>::make(model_with<S>(S(0.5), S(0), S(0), S(0), S(0)));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::rank_deficient);
}

TEMPLATE_TEST_CASE("SlidingModeLaw::step is Ueq + K psi(S) of its context", "[control][sliding_mode]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  for_each_type<Sign, Saturation, Tanh>([&](auto fn) {
    using Psi = typename decltype(fn)::type;
    SlidingModeParams<S> p;
    p.switching = {S(2), S(50)};
    auto law = SlidingModeLaw<S, 2, Psi>::make(model, p).value();
    auto surface = SlidingSurface<S>::make(p.surface).value();  // an independent copy as oracle
    const auto eq = EquivalentControl<S, 2>::make(model).value();
    for (int k = 0; k < 100; ++k) {
      const Vec<S, 2> x(S(std::sin(0.1 * k)), S(std::cos(0.07 * k)));
      const S e = S(0.01 * std::sin(0.3 * k));
      const S r = S(reference(k));
      const LawContext<S, 2> ctx{r, e, r - e, x, S(0), true, true};
      const S u = law.step(ctx);
      const S s = surface.update(e);
      const double psi = std::is_same_v<Psi, Sign>         ? (s > 0) - (s < 0)
                         : std::is_same_v<Psi, Saturation> ? std::clamp(double(s) / 50, -1.0, 1.0)
                                                           : std::tanh(double(s) / 50);
      INFO(Psi::name << " k = " << k);
      CHECK(double(u) == Approx(double(eq.compute(r, x)) + 2 * psi).epsilon(tol<S>(1e-12, 1e-5)).margin(1e-5));
      CHECK(law.last_equivalent_control() == eq.compute(r, x));
    }
  });
}

TEMPLATE_TEST_CASE("SlidingModeLaw<S, 2, Tanh>::step is Ueq + K tanh(S/phi), both written out here",
                   "[control][sliding_mode]", float, double) {
  using S = TestType;
  // Oracle in double, independent of EquivalentControl and SlidingSurface: the thesis's surface
  // with the plain difference and the trapezoid, S = ė + 2λe + λ²∫e (eq. 4.9, τ = 0), and the
  // D ≠ 0 inverse Ueq = (r − C x̂)/D (eq. 4.11, corrected).
  const auto model = smc_test::thesis_model<S>();
  const double K = 3, phi = 40, lambda = 10, T = 1.0 / 4000;
  SlidingModeParams<S> p;
  p.surface.lambda = S(lambda);
  p.switching = {S(K), S(phi)};
  auto law = SlidingModeLaw<S, 2, Tanh>::make(model, p).value();
  const double c1 = model.C()(0, 0), c2 = model.C()(0, 1), d = model.D()(0, 0);
  double e_prev = 0, integral = 0, s_min = 0, s_max = 0;
  for (int k = 0; k < 200; ++k) {
    const Vec<S, 2> x(S(0.5 * std::sin(0.1 * k)), S(0.4 * std::cos(0.07 * k)));
    const double e = 0.2 * std::sin(0.15 * k) + 0.05 * ((k % 5) - 2);  // S/φ spans about ±3
    const double r = reference(k);
    const double de = k == 0 ? 0 : (e - e_prev) / T;
    integral += k == 0 ? 0 : T * (e + e_prev) / 2;
    e_prev = e;
    const double surface = de + 2 * lambda * e + lambda * lambda * integral;
    s_min = std::min(s_min, surface / phi);
    s_max = std::max(s_max, surface / phi);
    const double ueq = (r - c1 * double(x(0)) - c2 * double(x(1))) / d;
    const S u = law.step(LawContext<S, 2>{S(r), S(e), S(r - e), x, S(0), true, true});
    INFO("k = " << k << " S/phi = " << surface / phi);
    CHECK(double(law.surface().value()) == Approx(surface).epsilon(tol<S>(1e-10, 2e-4)).margin(tol<S>(1e-9, 1e-3)));
    CHECK(double(u) == Approx(ueq + K * std::tanh(surface / phi)).epsilon(tol<S>(1e-10, 1e-4)).margin(tol<S>(1e-9, 1e-4)));
    CHECK(double(law.last_equivalent_control()) == Approx(ueq).epsilon(tol<S>(1e-12, 1e-5)).margin(1e-6));
  }
  // The run reached both the tanh's linear middle and its saturated tails.
  CHECK(s_min < -2);
  CHECK(s_max > 2);
}

TEMPLATE_TEST_CASE("SlidingModeLaw::set_switching is all or nothing", "[control][sliding_mode]", float, double) {
  using S = TestType;
  auto law = SlidingModeLaw<S, 2, Tanh>::make(smc_test::thesis_model<S>(), {}).value();
  CHECK_FALSE(law.set_switching({S(-1), S(1)}).ok());
  CHECK(law.params().switching.gain == S(2));
  CHECK(law.switching().switching().params().gain == S(2));
  REQUIRE(law.set_switching({S(9.5), S(3)}).ok());
  CHECK(law.params().switching.gain == S(9.5));
  CHECK(law.params().switching.boundary_layer == S(3));
  // The term in use has the new gain and layer: K tanh(S/φ) at S = 3 is 9.5 tanh(1).
  CHECK(double(law.switching().switching().term(S(3))) == Approx(9.5 * std::tanh(1.0)).epsilon(tol<S>(1e-12, 1e-6)));
  // The switching function itself is the law's type, not a parameter that can change.
  STATIC_REQUIRE(std::is_same_v<typename std::remove_cvref_t<decltype(law.switching().switching())>::function_type, Tanh>);
}

// ---- Behaviour on the thesis's model ------------------------------------------------------
//
// With the observer converged on the perfect model (x̂(k|k−1) = x(k)) and D ≠ 0, the command
// u(k) = Ueq(k) + K ψ(S(k−1)) puts the output at
//     y(k) = C x(k) + D u(k) = r(k) + D K ψ(S(k−1)),   i.e.  e(k) = −D K ψ(S(k−1)).
// The switching term reaches the error directly, one sample after the S it was computed from.
// With ψ = sgn this is a period-2 limit cycle: e = ∓E, E = D K, alternating every sample.
// On it the filtered difference settles at |ė| = 2E/(2τ + T) (b(1 − z⁻¹)/(1 − a z⁻¹) at
// z = −1 is 2/(2τ + T)), the trapezoid integral stops moving (its increments T/2 (e(k) + e(k−1))
// vanish), so
//     |S(k)| = E (2/(2τ + T) + 2λ) ± λ² |I|  =: φ* ± λ²|I|.
// That is the band. With ψ = sat(S/φ) the loop inside the layer is linear:
//     e = −γ q⁻¹ S,  γ = D K / φ,  S = W(q) e,
// stable iff the roots of (1 − q⁻¹)(1 − a q⁻¹) + γ q⁻¹ N(q⁻¹) lie inside the unit circle
// (W = N / ((1 − q⁻¹)(1 − a q⁻¹))). A root crosses z = −1 exactly at γ W(−1) = 1, φ = φ*: the
// layer must be wider than the relay's own chattering band.

namespace {

/// Spectral radius of the in-layer loop for the thesis surface (n = 2, integral, trapezoid).
double in_layer_radius(double D, double K, double phi, double lambda, double tau, double T) {
  const double a = tau / (tau + T), b = 1 / (tau + T);
  const double wI = lambda * lambda, w0 = 2 * lambda, w1 = 1;
  auto mul = [](std::vector<double> p, std::vector<double> q) {
    std::vector<double> r(p.size() + q.size() - 1, 0.0);
    for (std::size_t i = 0; i < p.size(); ++i)
      for (std::size_t j = 0; j < q.size(); ++j) r[i + j] += p[i] * q[j];
    return r;
  };
  auto add = [](std::vector<double> p, const std::vector<double>& q) {
    if (p.size() < q.size()) p.resize(q.size(), 0.0);
    for (std::size_t i = 0; i < q.size(); ++i) p[i] += q[i];
    return p;
  };
  auto scale = [](std::vector<double> p, double s) {
    for (auto& c : p) c *= s;
    return p;
  };
  const std::vector<double> one_m_q{1, -1}, one_m_aq{1, -a}, trap{T / 2, T / 2};
  std::vector<double> num = scale(mul(trap, one_m_aq), wI);
  num = add(num, scale(mul(one_m_q, one_m_aq), w0));
  num = add(num, scale(mul(one_m_q, one_m_q), w1 * b));
  const double gamma = D * K / phi;
  std::vector<double> qnum(num.size() + 1, 0.0);  // q⁻¹ N
  for (std::size_t i = 0; i < num.size(); ++i) qnum[i + 1] = gamma * num[i];
  const auto charp = add(mul(one_m_q, one_m_aq), qnum);
  return double(Polynomial<double>::make(std::span<const double>(charp.data(), charp.size())).value().spectral_radius());
}

template <class S>
struct LoopResult {
  double tv = 0;          // Σ|u(k) − u(k−1)| over the measured window
  double e_max = 0;       // max |e|
  double s_min = 1e300, s_max = 0;  // range of |S|
  double i_max = 0;       // max |∫e|
  double relation = 0;    // max |e(k) + D K ψ(S(k−1))|, the exact relation above
  bool alternates = true; // sgn S flips every sample
  int saturated = 0;
};

template <class S, class Psi>
LoopResult<S> run_smc(S K, S phi, S tau, long settle, long measure) {
  const auto model = smc_test::thesis_model<S>();
  auto obs = LuenbergerObserver<S, 2>::make(model, smc_test::thesis_observer_gain(model)).value();
  SlidingModeParams<S> p;
  p.surface.lambda = S(10);
  p.surface.derivative_time_constant = tau;
  p.switching = {K, phi};
  auto law = SlidingModeLaw<S, 2, Psi>::make(model, p).value();
  auto c = make_observer_controller(obs, law, smc_test::mou::command_limits<S>()).value();
  auto plant = DiscretePlant<S, 2>::make(model).value();  // at rest, like the observer: converged
  const double D = model.D()(0, 0);
  LoopResult<S> res;
  S u_prev = S(0), s_prev = S(0);
  smc_test::run_command_first(c, plant, settle + measure, [&](const smc_test::Sample<S>& sm) {
    // The law's surface holds S(k−1) when u(k) is computed (its newest error is e(k−1)).
    const S s_used = c.law().surface().value();
    if (sm.k >= settle) {
      const double e = double(sm.r) - double(sm.y);
      const double psi = Psi::apply(s_used, S(1) / phi);
      if (!has(c.faults(), Fault::saturated)) res.relation = std::max(res.relation, std::abs(e + D * double(K) * psi));
      else ++res.saturated;
      res.e_max = std::max(res.e_max, std::abs(e));
      res.tv += std::abs(double(sm.u) - double(u_prev));
      res.s_min = std::min(res.s_min, std::abs(double(s_used)));
      res.s_max = std::max(res.s_max, std::abs(double(s_used)));
      res.i_max = std::max(res.i_max, std::abs(double(c.law().surface().integral())));
      if (sm.k > settle && !(s_used * s_prev < S(0))) res.alternates = false;
    }
    u_prev = sm.u;
    s_prev = s_used;
  });
  return res;
}

}  // namespace

TEMPLATE_TEST_CASE("Relay SMC on the thesis model: e = -D K sgn S(k-1) and |S| stays in the derived band",
                   "[control][sliding_mode][thesis]", float, double) {
  using S = TestType;
  const double D = smc_test::thesis_model<S>().D()(0, 0), T = 1.0 / 4000, lambda = 10;
  struct Case {
    double K, tau;
  };
  // K = 1 keeps Ueq ± K inside ±4 V on the 30 µm sine (|Ueq| ≤ 2.7 V); τ = 0 is the thesis's
  // plain difference, τ = 1 ms a filtered one.
  for (Case cs : {Case{1.0, 0.0}, Case{0.5, 0.0}, Case{1.0, 0.001}}) {
    const auto res = run_smc<S, Sign>(S(cs.K), S(1), S(cs.tau), 2000, 4000);
    const double E = D * cs.K;
    const double phi_star = E * (2 / (2 * cs.tau + T) + 2 * lambda);
    const double slack = lambda * lambda * res.i_max;
    INFO("K = " << cs.K << " tau = " << cs.tau << ": |S| in [" << res.s_min << ", " << res.s_max << "], band "
                << phi_star << " +- " << slack << ", |e| max " << res.e_max << " (E = " << E << ")");
    CHECK(res.saturated == 0);
    // float: the loop's rounding (2.06e-3 measured with the observer gain placed on the Hessenberg
    // form, which is nearer the double gain than Ackermann's was; 2e-3 before).
    CHECK(res.relation <= E * tol<S>(1e-9, 3e-3));
    CHECK(res.e_max <= E * (1 + tol<S>(1e-9, 3e-3)));
    CHECK(res.alternates);
    CHECK(res.s_max <= (phi_star + slack) * (1 + tol<S>(1e-9, 2e-3)));
    CHECK(res.s_min >= (phi_star - slack) * (1 - tol<S>(1e-9, 2e-3)));
  }
}

TEMPLATE_TEST_CASE("The thesis's K = 2 under the 4 V limit: |e| <= D K, clipped or not", "[control][sliding_mode][thesis]",
                   float, double) {
  using S = TestType;
  const double D = smc_test::thesis_model<S>().D()(0, 0);
  const auto res = run_smc<S, Sign>(S(2), S(1), S(0), 2000, 4000);
  // u = clamp(Ueq ± K) lies between Ueq and Ueq ± K while |Ueq| < 4 V, so |e| = D |u − Ueq| ≤ D K.
  CHECK(res.saturated > 0);  // Ueq + 2 exceeds 4 V near the peaks of the 30 µm sine
  CHECK(res.e_max <= D * 2 * (1 + tol<S>(1e-9, 2e-3)));
  CHECK(res.e_max >= D * 2 * (1 - tol<S>(1e-9, 2e-3)));  // and the relay's ±D K is reached
}

TEMPLATE_TEST_CASE("A boundary layer wider than the relay band removes the chattering and cuts the total variation",
                   "[control][sliding_mode][thesis]", float, double) {
  using S = TestType;
  const double D = smc_test::thesis_model<S>().D()(0, 0), T = 1.0 / 4000, lambda = 10, K = 1;
  const double phi_star = D * K * (2 / T + 2 * lambda);
  // The in-layer loop: stable for φ = 2 φ*, unstable for φ = φ*/2 (the root at z = −1 moves out).
  CHECK(in_layer_radius(D, K, 2 * phi_star, lambda, 0, T) < 1);
  CHECK(in_layer_radius(D, K, 0.5 * phi_star, lambda, 0, T) > 1);
  CHECK(in_layer_radius(D, K, 0.999 * phi_star, lambda, 0, T) > 1);
  CHECK(in_layer_radius(D, K, 1.001 * phi_star, lambda, 0, T) < 1);

  const long settle = 2000, measure = 4000;  // 1 s: fifty periods of the 50 Hz sine
  const auto relay = run_smc<S, Sign>(S(K), S(1), S(0), settle, measure);
  const auto wide = run_smc<S, Saturation>(S(K), S(2 * phi_star), S(0), settle, measure);
  const auto smooth = run_smc<S, Tanh>(S(K), S(2 * phi_star), S(0), settle, measure);
  const auto narrow = run_smc<S, Saturation>(S(K), S(0.5 * phi_star), S(0), settle, measure);

  // Predicted ratio: the relay moves u by ≈ 2K every sample, the layer leaves u ≈ Ueq, a sine of
  // amplitude U = 30 µm / |G(50 Hz)| ≈ 2.7 V whose variation over one second is 4 U f.
  // TV_relay / TV_layer ≈ (2 K f_s) / (4 U f) ≈ 8000 / 541 ≈ 14.8.
  const double U = 30.0 / 11.09;
  const double predicted = (2 * K * 4000) / (4 * U * 50);
  const double factor = relay.tv / wide.tv;
  std::printf("sliding_mode_test: TV relay %.1f, sat(S/phi) %.1f (factor %.2f), tanh %.1f (factor %.2f), "
              "narrow layer %.1f; predicted factor %.1f; relay |S| band [%.4g, %.4g], phi* %.4g (%s)\n",
              relay.tv, wide.tv, factor, smooth.tv, relay.tv / smooth.tv, narrow.tv, predicted, relay.s_min,
              relay.s_max, phi_star, std::is_same_v<S, float> ? "float" : "double");
  CHECK(factor >= 0.8 * predicted);
  CHECK(relay.tv / smooth.tv >= 0.8 * predicted);
  CHECK(wide.e_max <= 1e-3 * smc_test::amplitude_um);  // the layer also removes the ±D K error
  CHECK(narrow.tv >= 0.5 * relay.tv);                  // a layer inside the band does not help
}
