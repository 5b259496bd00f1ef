#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string_view>
#include <type_traits>
#include <vector>
#include <complex>

#include "control/smc_fixture.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_sector.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/timing.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace magctl;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

static_assert(ControlLaw<SlidingSectorLaw<double, 2>>);
static_assert(ControlLaw<SlidingSectorLaw<float, 2>>);
static_assert(ControlLaw<SlidingSectorLaw<double, 5>>);
static_assert(ControlLaw<SlidingSectorLaw<float, up_to<8>>>);
static_assert(Controller<ObserverController<LuenbergerObserver<double, 2>, SlidingSectorLaw<double, 2>>>);
static_assert(Controller<ObserverController<LuenbergerObserver<float, 2>, SlidingSectorLaw<float, 2>>>);

namespace {

constexpr double T = 1.0 / 4000;

/// The error system written out in double: x̃ = [I(k−1), e(k−1)], x̃⁺ = Φ x̃ + Γ v (trapezoid).
struct ErrorSystem {
  Mat<double, 2, 2> phi;
  Vec<double, 2> gam;
  Mat<double, 2, 2> q;
  ErrorSystem(double lambda, double qe, bool trapezoid = true) {
    const double w0 = trapezoid ? T / 2 : T, w1 = trapezoid ? T / 2 : 0;
    phi << 1, w1, 0, 0;
    gam << w0, 1;
    q << lambda * lambda, 0, 0, qe;
  }
};

template <class S, int N>
Mat<double, 2, 2> p_of(const SlidingSectorLaw<S, N>& law) {
  return law.design().P.template cast<double>();
}

double quad(const Mat<double, 2, 2>& m, const Vec<double, 2>& x) { return x.dot(m * x); }

/// The correction by the quadratic formula: the root of smaller magnitude of
/// h v² + 2 g v + c = 0 with c = ΔV₀ + γ x̃ᵀQx̃ (0 when c ≤ 0), all in double.
double oracle_v(const ErrorSystem& es, const Mat<double, 2, 2>& P, double gamma, const Vec<double, 2>& x) {
  const Vec<double, 2> fx = es.phi * x;
  const double c = quad(P, fx) - quad(P, x) + gamma * quad(es.q, x);
  if (c <= 0) return 0;
  const double g = es.gam.dot(P * fx), h = es.gam.dot(P * es.gam);
  const double r1 = (-g + std::sqrt(g * g - h * c)) / h, r2 = (-g - std::sqrt(g * g - h * c)) / h;
  return std::abs(r1) < std::abs(r2) ? r1 : r2;
}

template <class S>
LawContext<S, 2> context(S r, S e, const Vec<S, 2>& xh, bool valid = true) {
  return LawContext<S, 2>{r, e, S(0), xh, S(0), valid, true};
}

// ---- closed loops on the thesis's model: 20 µm, 50 Hz at 4 kHz ----------------------------

constexpr double amplitude_um = 20;
double ref(long k) { return amplitude_um * std::sin(2 * std::numbers::pi * 50 * double(k) / 4000); }

/// The thesis's model with its input gain scaled by g (g = 1: the plant is the model).
template <class S>
DiscreteStateSpace<S, 2> scaled_model(double g) {
  const auto m = smc_test::thesis_model<S>();
  return made(DiscreteStateSpace<S, 2>::make(m.A(), (m.B() * S(g)).eval(), m.C(), (m.D() * S(g)).eval(),
                                             m.sample_time()));
}

/// Al Janaideh's example Prandtl–Ishlinskii operator (IEEE CSM 2023) with weights ×5, as in
/// tests/guarantees/glitch_test.cpp: 41 µm at 4 V.
template <class S>
sim::PrandtlIshlinskiiParams<S, 8> hysteresis() {
  const double r[] = {0, 0.45, 0.9, 1.35, 1.8, 2.25, 2.7};
  const double p[] = {0.72, 0.6, 0.48, 0.36, 0.24, 0.12, 0.012};
  sim::PrandtlIshlinskiiParams<S, 8> out{};
  out.operators = 7;
  for (std::size_t j = 0; j < 7; ++j) {
    out.thresholds[j] = S(r[j]);
    out.weights[j] = S(5 * p[j]);
  }
  return out;
}

/// y = L(H(u)/g): the hysteresis H (V → µm) scaled by 1/g into the model L.
template <class S>
struct HystereticPlant {
  using scalar_type = S;
  sim::PrandtlIshlinskii<S, 8> h;
  DiscretePlant<S, 2> linear;
  S g;
  S step(S u) noexcept { return linear.step(h.step(u) / g); }
  [[nodiscard]] S output() const noexcept { return linear.output(); }
};

template <class S>
SlidingSectorParams<S> sector_params(double lambda = 1e4, double gamma = 0.5) {
  SlidingSectorParams<S> p;
  p.lambda = S(lambda);
  p.decrease = S(gamma);
  return p;
}

template <class S>
SlidingSectorLaw<S, 2> sector_law(const SlidingSectorParams<S>& p = sector_params<S>()) {
  return made(SlidingSectorLaw<S, 2>::make(smc_test::thesis_model<S>(), p));
}

/// The fixed-gain SMC of docs/control.md: K = 2, λ = 10, boundary layer 2φ*, φ* = D K (2/T + 2λ).
template <class S>
SlidingModeLaw<S, 2, Saturation> fixed_gain_law() {
  const auto m = smc_test::thesis_model<S>();
  const double phi = 2 * double(m.D()(0, 0)) * 2 * (2 / T + 2 * 10);
  SlidingModeParams<S> p;
  p.surface.lambda = S(10);
  p.switching = {S(2), S(phi)};
  return made(SlidingModeLaw<S, 2, Saturation>::make(m, p));
}

template <class S, class Law>
auto controller(const Law& law, bool fast_observer, double range = 0) {
  const auto m = smc_test::thesis_model<S>();
  const Vec<S, 2> L = fast_observer ? smc_test::fast_observer_gain(m) : smc_test::thesis_observer_gain(m);
  ObserverControllerOptions o;
  if (range > 0) o.measurement_range = {-range, range};
  return made(make_observer_controller(made(LuenbergerObserver<S, 2>::make(m, L)), law,
                                       smc_test::mou::command_limits<S>(), o));
}

struct Track {
  double rms = 0, max_abs = 0, u_max = 0;
  bool finite = true;
};

/// u = c.step(r(k + p), y); y = plant.step(u), p = required_preview(h, 0) (the plant is stepped
/// here, adding no delay the model does not count); RMS and max |e| over [from, n).
template <class C, class P, class F>
Track track(C& c, P& plant, long n, long from, F&& on_sample) {
  using S = typename C::scalar_type;
  const int preview = required_preview(c.horizon(), 0);
  Track out;
  double sum = 0;
  S y = plant.output();
  for (long k = 0; k < n; ++k) {
    const S u = c.step(S(ref(k + preview)), y);
    y = plant.step(u);
    const double e = ref(k) - double(y);
    out.finite = out.finite && std::isfinite(double(u)) && std::abs(double(u)) <= 4;
    on_sample(k, e);
    if (k >= from) {
      sum += e * e;
      out.max_abs = std::max(out.max_abs, std::abs(e));
      out.u_max = std::max(out.u_max, std::abs(double(u)));
    }
  }
  out.rms = std::sqrt(sum / double(n - from));
  return out;
}

template <class C, class P>
Track track(C& c, P& plant, long n, long from) {
  return track(c, plant, n, from, [](long, double) {});
}

const char* name_of(float) { return "float"; }
const char* name_of(double) { return "double"; }

}  // namespace

TEMPLATE_TEST_CASE("P solves the Riccati equation of the error system; the sector is |sigma| <= delta",
                   "[control][sliding_sector]", float, double) {
  using S = TestType;
  for (const double lambda : {10.0, 1000.0, 4000.0}) {
    for (const bool trapezoid : {true, false}) {
      auto p = sector_params<S>(lambda, 0.5);
      p.integration = trapezoid ? Integration::trapezoid : Integration::rectangle;
      const auto law = sector_law<S>(p);
      const ErrorSystem es(lambda, 1, trapezoid);
      const Mat<double, 2, 2> P = p_of(law);
      // Q + ΦᵀPΦ − ΦᵀPΓ (ΓᵀPΓ + 1)⁻¹ ΓᵀPΦ − P = 0
      const Vec<double, 2> pg = P * es.gam;
      const Mat<double, 2, 2> res = es.q + es.phi.transpose() * P * es.phi -
                                    (es.phi.transpose() * pg) * (pg.transpose() * es.phi) / (es.gam.dot(pg) + 1) - P;
      INFO("lambda = " << lambda << (trapezoid ? " trapezoid" : " rectangle"));
      CHECK(res.cwiseAbs().maxCoeff() <= tol<S>(1e-12, 1e-6) * P.cwiseAbs().maxCoeff());
      CHECK(P(0, 0) > 0);
      CHECK(P.determinant() > 0);  // positive definite
      // ΔV₀ = σ² − x̃ᵀQx̃ with σ = ΓᵀPΦx̃/√(h + 1): checked on a grid of states.
      const double h = es.gam.dot(pg);
      for (int i = -3; i <= 3; ++i) {
        for (int j = -3; j <= 3; ++j) {
          const Vec<double, 2> x(1e-4 * i, 0.7 * j);
          const Vec<double, 2> fx = es.phi * x;
          const double sigma = pg.dot(fx) / std::sqrt(h + 1);
          const double dv0 = quad(P, fx) - quad(P, x);
          CHECK(dv0 == Approx(sigma * sigma - quad(es.q, x)).epsilon(tol<S>(1e-9, 1e-4)).margin(tol<S>(1e-9, 1e-4) * quad(P, x)));
          // inside ⇔ σ² ≤ (1 − γ) x̃ᵀQx̃, where the law adds nothing
          const double margin = sigma * sigma - 0.5 * quad(es.q, x);
          if (std::abs(margin) > 1e-3 * quad(P, x)) {
            CHECK(law.in_sector(S(x(0)), S(x(1))) == (margin < 0));
          }
        }
      }
    }
  }
}

TEMPLATE_TEST_CASE("Inside the sector the command is the equivalent control (r - C x)/D; outside, Ueq - v/D with "
                   "v the smaller root of dV = -gamma x'Qx",
                   "[control][sliding_sector]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const double D = double(model.D()(0, 0));
  const Vec<double, 2> C = model.C().row(0).transpose().template cast<double>();
  const double gamma = 0.5, lambda = 1000;
  auto law = sector_law<S>(sector_params<S>(lambda, gamma));
  const ErrorSystem es(lambda, 1);
  const Mat<double, 2, 2> P = p_of(law);
  // The surface's state written out: I after the first sample is 0 (trapezoid), then
  // I(k) = I(k−1) + T/2 (e(k−1) + e(k)).
  double I = 0, e_prev = 0;
  int inside = 0, outside = 0;
  for (int k = 0; k < 600; ++k) {
    // Alternating errors leave the trapezoid integral where it is (at 0 first: inside the
    // sector); a slow sine with an offset winds it up (outside); alternating again afterwards.
    const double e = k < 200   ? 3 * ((k % 2) ? -1.0 : 1.0) + 0.01 * std::sin(0.1 * k)
                     : k < 400 ? 3 * std::sin(0.07 * k) + 2
                               : 3 * ((k % 2) ? -1.0 : 1.0);
    if (k > 0) I += T / 2 * (e_prev + e);
    e_prev = e;
    const Vec<S, 2> xh(S(std::sin(0.02 * k)), S(std::cos(0.03 * k)));
    const double r = ref(k);
    const double ueq = (r - C.dot(xh.template cast<double>())) / D;
    const S u = law.step(context(S(r), S(e), xh));
    const double v = oracle_v(es, P, gamma, Vec<double, 2>(I, e));
    INFO("k = " << k << " x = [" << I << ", " << e << "], v = " << v);
    REQUIRE(double(law.surface().integral()) == Approx(I).epsilon(tol<S>(1e-12, 1e-5)).margin(tol<S>(1e-15, 1e-8)));
    if (v == 0) {
      ++inside;
      CHECK(double(u) == Approx(ueq).epsilon(tol<S>(1e-13, 1e-5)).margin(tol<S>(1e-13, 1e-5)));
      CHECK(law.last_correction() == S(0));
    } else {
      ++outside;
      CHECK(double(law.last_correction()) == Approx(v).epsilon(tol<S>(1e-8, 2e-3)).margin(tol<S>(1e-10, 1e-4)));
      CHECK(double(u) == Approx(ueq - v / D).epsilon(tol<S>(1e-8, 2e-3)).margin(tol<S>(1e-10, 1e-4)));
    }
  }
  std::printf("sliding_sector_test (%s): %d samples inside the sector, %d outside\n", name_of(S{}), inside, outside);
  CHECK(inside > 50);
  CHECK(outside > 50);
  // A sample without a valid error folds nothing in: the state holds, and so does v.
  const S held = law.last_correction();
  const double I_held = double(law.surface().integral());
  (void)law.step(context(S(0), std::numeric_limits<S>::quiet_NaN(), Vec<S, 2>::Zero().eval(), false));
  CHECK(double(law.surface().integral()) == I_held);
  CHECK(law.last_correction() == held);
  law.reset();
  CHECK(law.surface().integral() == S(0));
  CHECK(law.last_correction() == S(0));
}

TEMPLATE_TEST_CASE("On the nominal error system V falls by at least gamma x'Qx every sample, inside and outside",
                   "[control][sliding_sector]", float, double) {
  using S = TestType;
  for (const double gamma : {0.1, 0.5, 1.0}) {
    const double lambda = 1000;
    auto law = sector_law<S>(sector_params<S>(lambda, gamma));
    const ErrorSystem es(lambda, 1);
    const Mat<double, 2, 2> P = p_of(law);
    // A disturbance builds an error state (10 samples of e = 4 µm, 5 of −9), then the loop is
    // nominal: the error the command produces is the v it asked for, e(k) = v(k).
    const Vec<S, 2> xh = Vec<S, 2>::Zero();
    S e = S(0);
    int outside = 0, n = 0;
    for (int k = 0; k < 3000; ++k) {
      if (k < 10) e = S(4);
      else if (k < 15) e = S(-9);
      (void)law.step(context(S(0), e, xh));
      const Vec<double, 2> x(double(law.surface().integral()), double(law.surface().error()));
      const double v = double(law.last_correction());
      if (k >= 15) {
        const Vec<double, 2> xn = es.phi * x + es.gam * v;
        const double dv = quad(P, xn) - quad(P, x);
        INFO("gamma = " << gamma << " k = " << k << " x = [" << x(0) << ", " << x(1) << "] v = " << v);
        CHECK(dv <= -gamma * quad(es.q, x) + tol<S>(1e-9, 2e-3) * quad(P, x) + 1e-30);
        if (quad(P, x) > 1e-20) CHECK(dv < 0);
        outside += v != 0 ? 1 : 0;
        ++n;
      }
      e = S(v);  // e(k) = v(k) on the nominal model
    }
    const double v0 = double(law.surface().error());
    std::printf("sliding_sector_test (%s): gamma %.1f: %d of %d nominal samples outside the sector, final |e| %.3g\n",
                name_of(S{}), gamma, outside, n, std::abs(v0));
    CHECK(outside > 0);
    CHECK(std::abs(double(law.surface().integral())) < tol<S>(1e-12, 1e-6));
  }
}

TEMPLATE_TEST_CASE("D = 0 (horizon 3): the law predicts the errors on their way, V falls along the prediction, "
                   "and the surface then follows it",
                   "[control][sliding_sector]", float, double) {
  using S = TestType;
  const auto model = smc_test::mou::faithful_state_space<S>();  // 5 states, D = 0, ρ = 3
  const double gamma = 0.5, lambda = 1e4;
  auto law = made(SlidingSectorLaw<S, 5>::make(model, sector_params<S>(lambda, gamma)));
  REQUIRE(law.horizon() == 3);
  constexpr int h = 3;
  const ErrorSystem es(lambda, 1);
  const Mat<double, 2, 2> P = p_of(law);
  // The nominal loop written out: the command of step k produces e(k + h) = v(k), which the
  // law receives at step k + h + 1; a disturbance in the first 15 steps builds a state.
  std::array<double, 4000> v_of{};
  std::array<Vec<double, 2>, 4000> pred{};
  const Vec<S, 5> xh = Vec<S, 5>::Constant(S(0.1));
  S u_prev = S(0);
  int outside = 0;
  for (int k = 0; k < 400; ++k) {
    const int src = k - 1 - h;  // the step whose command made e(k − 1)
    const double e = (src >= 0 ? v_of[std::size_t(src)] : 0.0) + (k < 15 ? 5.0 * std::cos(0.3 * k) : 0.0);
    const S u = law.step(LawContext<S, 5>{S(ref(k + h)), S(e), S(0), xh, u_prev, k > 0, true});
    u_prev = u;
    v_of[std::size_t(k)] = double(law.last_correction());
    pred[std::size_t(k)] = Vec<double, 2>(double(law.predicted_state()[0]), double(law.predicted_state()[1]));
    if (k > 20) {
      const Vec<double, 2>& x = pred[std::size_t(k - 1)];
      const double v = v_of[std::size_t(k - 1)];
      const Vec<double, 2> xn = es.phi * x + es.gam * v;
      INFO("k = " << k);
      // the prediction advances as the error system does ...
      CHECK((pred[std::size_t(k)] - xn).norm() <= tol<S>(1e-9, 1e-3) * xn.norm() + tol<S>(1e-18, 1e-9));
      // ... V falls along it by at least γ x̃ᵀQx̃ ...
      CHECK(quad(P, xn) - quad(P, x) <= -gamma * quad(es.q, x) + tol<S>(1e-9, 2e-3) * quad(P, x) + 1e-30);
      outside += v != 0 ? 1 : 0;
    }
    if (k > 20 + h) {
      // ... and h samples later the surface holds what was predicted.
      const Vec<double, 2>& x = pred[std::size_t(k - h)];
      const Vec<double, 2> now(double(law.surface().integral()), double(law.surface().error()));
      CHECK((now - x).norm() <= tol<S>(1e-9, 1e-3) * x.norm() + tol<S>(1e-18, 1e-9));
    }
  }
  CHECK(outside > 10);

  // The closed loop on the model (observer poles 0.4 … 0.6, designed in double as an offline
  // step would) with the preview required_preview(3, 0): tracks to rounding.
  std::array<std::complex<double>, 5> z{};
  for (int i = 0; i < 5; ++i) z[static_cast<std::size_t>(i)] = std::complex<double>(0.4 + 0.05 * i, 0);
  const Vec<S, 5> gain =
      made(place_observer_poles<double, 5>(smc_test::mou::faithful_state_space<double>(), z)).template cast<S>();
  auto make_c = [&](auto lw) {
    return made(make_observer_controller<Sampling::command_first, 8>(made(LuenbergerObserver<S, 5>::make(model, gain)),
                                                                     lw, smc_test::mou::command_limits<S>()));
  };
  Vec<S, 5> x0;
  x0 << S(1), S(-1), S(0.2), S(0.1), S(-0.1);
  auto c = make_c(law);
  auto plant = made(DiscretePlant<S, 5>::make(model, x0));
  const Track t = track(c, plant, 8000, 4000);
  const double ulp = double(std::numeric_limits<S>::epsilon()) * amplitude_um;
  CHECK(t.finite);
  CHECK(t.max_abs <= 300 * ulp);
  // A 10 % weaker plant: beside pure equivalent control (the same loop with v = 0).
  const auto weak = made(DiscreteStateSpace<S, 5>::make(model.A(), (model.B() * S(0.9)).eval(), model.C(), model.D(),
                                                        model.sample_time()));
  auto c1 = make_c(law);
  SlidingModeParams<S> zp;
  zp.switching.gain = S(0);
  auto c2 = make_c(made(SlidingModeLaw<S, 5>::make(model, zp)));
  auto p1 = made(DiscretePlant<S, 5>::make(weak)), p2 = made(DiscretePlant<S, 5>::make(weak));
  const Track a = track(c1, p1, 8000, 4000), b = track(c2, p2, 8000, 4000);
  std::printf("sliding_sector_test (%s): D = 0, h = 3: plant = model max |e| %.3g um (%.1f ulp x amplitude); "
              "model x 0.9: steady RMS sector %.4g um (max %.4g), pure Ueq %.4g um\n",
              name_of(S{}), t.max_abs, t.max_abs / ulp, a.rms, a.max_abs, b.rms);
  CHECK(a.finite);
  CHECK(a.rms < b.rms);
}

TEMPLATE_TEST_CASE("SlidingSectorLaw refuses invalid parameters, naming the parameter", "[control][sliding_sector]",
                   float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  const auto model = smc_test::thesis_model<S>();
  auto refused = [&](const SlidingSectorParams<S>& p, std::string_view name) {
    auto r = SlidingSectorLaw<S, 2>::make(model, p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    INFO(r.error().what());
    CHECK(mentions(r.error(), "SlidingSectorLaw"));
    CHECK(mentions(r.error(), name));
  };
  const S overflowing = std::is_same_v<S, float> ? S(1e20) : static_cast<S>(1e200);  // λ² beyond safe_magnitude
  for (S bad : {S(0), S(-1), nan, inf, overflowing}) {
    auto p = sector_params<S>();
    p.lambda = bad;
    refused(p, "lambda = ");
  }
  for (S bad : {S(0), S(-1), nan, inf}) {
    auto p = sector_params<S>();
    p.error_weight = bad;
    refused(p, "error_weight = ");
  }
  for (S bad : {S(0), S(-0.5), S(1.5), nan, inf}) {
    auto p = sector_params<S>();
    p.decrease = bad;
    refused(p, "decrease = ");
  }
  for (S bad : {S(0), S(-1), nan, inf}) {
    auto p = sector_params<S>();
    p.sample_time = bad;
    refused(p, "sample_time = ");
  }
  auto p = sector_params<S>();
  p.sample_time = S(0.001);  // the model's is 1/4000
  refused(p, "differs from the model's sample_time");
  p = sector_params<S>();
  p.integration = static_cast<Integration>(7);
  refused(p, "integration");
  // The boundary values are accepted: γ = 1 (the sector is the hyperplane), a tiny λ.
  p = sector_params<S>(1000, 1.0);
  CHECK(SlidingSectorLaw<S, 2>::make(model, p).ok());
  p = sector_params<S>(1e-3, 0.5);
  CHECK(SlidingSectorLaw<S, 2>::make(model, p).ok());
}

TEMPLATE_TEST_CASE("Thesis model, plant = model: a 20 um 50 Hz sine is tracked; sum e^2 <= V(k0)/(gamma q_e)",
                   "[control][sliding_sector][thesis]", float, double) {
  using S = TestType;
  const auto model = smc_test::thesis_model<S>();
  const double gamma = 0.5;
  auto c = controller<S>(sector_law<S>(sector_params<S>(1e4, gamma)), true);
  // The plant starts away from the estimate: the observer (z = 0.5, 0.6) sees it within 200
  // samples, leaving an error state that the law then removes.
  auto plant = made(DiscretePlant<S, 2>::make(model, Vec<S, 2>(S(0.8), S(-0.5))));
  constexpr long k0 = 200;
  double v0 = 0, energy = 0, early = 0;
  const Track t = track(c, plant, 8000, 4000, [&](long k, double e) {
    if (k == k0) v0 = double(c.law().lyapunov(c.law().surface().integral(), c.law().surface().error()));
    if (k >= k0) energy += e * e;
    if (k < 20) early = std::max(early, std::abs(e));
  });
  // From k0 on x̂ = x to within 0.6^200 (the observer's error is gone) and the loop is the
  // nominal error system: V(k+1) − V(k) ≤ −γ q_e e(k−1)², so Σ_{k ≥ k0} e(k)² ≤ V(k0)/(γ q_e),
  // plus rounding (a few ulp of the amplitude per sample).
  const double ulp = double(std::numeric_limits<S>::epsilon()) * amplitude_um;
  const double bound = v0 / (gamma * 1.0) + 8000 * (300 * ulp) * (300 * ulp);
  std::printf("sliding_sector_test (%s): plant = model: early max |e| %.3g um, sum e^2 from k0 %.3g <= %.3g; "
              "steady RMS %.3g um, max %.3g um (%.1f ulp x amplitude)\n",
              name_of(S{}), early, energy, bound, t.rms, t.max_abs, t.max_abs / ulp);
  CHECK(t.finite);
  CHECK(early > 1e3 * ulp);  // the initial state was seen
  CHECK(energy <= bound);
  // After the error state has decayed (x̃ → 0, since Σ x̃ᵀQx̃ < ∞) only rounding is left.
  CHECK(t.max_abs <= 300 * ulp);
}

namespace {

/// RMS of pure equivalent control's steady error on a plant g × the model, from
/// e = (1 − g)/(1 + g H(z)) r, H(z) = C (zI − A)⁻¹ L (docs/control.md, "Caveat"), at 50 Hz.
template <class S>
double predicted_ueq_rms(double g, const Vec<S, 2>& L) {
  const auto m = smc_test::thesis_model<double>();
  using Cx = std::complex<double>;
  const Cx z = std::polar(1.0, 2 * std::numbers::pi * 50 * T);
  Eigen::Matrix<Cx, 2, 2> zi = -m.A().template cast<Cx>();
  zi(0, 0) += z;
  zi(1, 1) += z;
  const Eigen::Matrix<Cx, 2, 1> x = zi.inverse() * L.template cast<double>().template cast<Cx>();
  const Cx H = m.C().row(0).template cast<Cx>() * x;
  return std::abs(Cx(1 - g) / (Cx(1) + g * H)) * amplitude_um / std::sqrt(2.0);
}

}  // namespace

TEMPLATE_TEST_CASE("Model error: steady RMS beside the fixed-gain SMC and pure equivalent control on the same plant",
                   "[control][sliding_sector][thesis]", float, double) {
  using S = TestType;
  const auto m = smc_test::thesis_model<S>();
  for (const bool fast : {true, false}) {
    for (const double g : {0.9, 1.1}) {
      if (!fast && g > 1) continue;  // the thesis's observer loses the loop for g > 1.00015 (docs/control.md)
      auto lin = [&] { return made(DiscretePlant<S, 2>::make(scaled_model<S>(g))); };
      auto p1 = lin(), p2 = lin(), p3 = lin();
      auto c1 = controller<S>(sector_law<S>(), fast);
      auto c2 = controller<S>(fixed_gain_law<S>(), fast);
      SlidingModeParams<S> z;
      z.switching.gain = S(0);
      auto c3 = controller<S>(made(SlidingModeLaw<S, 2>::make(m, z)), fast);
      const Track a = track(c1, p1, 8000, 4000), b = track(c2, p2, 8000, 4000), d = track(c3, p3, 8000, 4000);
      const double pred =
          predicted_ueq_rms<S>(g, fast ? smc_test::fast_observer_gain(m) : smc_test::thesis_observer_gain(m));
      std::printf("sliding_sector_test (%s): %s observer, plant gain %.2f: steady RMS sector %.4g um (max %.4g), "
                  "fixed-gain SMC %.4g um (max %.4g), pure Ueq %.4g um (predicted %.4g)\n",
                  name_of(S{}), fast ? "fast" : "thesis's", g, a.rms, a.max_abs, b.rms, b.max_abs, d.rms, pred);
      INFO((fast ? "fast" : "thesis's") << " observer, g = " << g);
      CHECK(a.finite);
      CHECK(d.rms == Approx(pred).epsilon(0.01));  // the harness reproduces the formula
      // The sector's correction is integral action on e (v = −k_I I on e = 0, k_I ≈ 10³/s at
      // the defaults, above 2π·50): it must do better than the inverse alone.
      CHECK(a.rms < 0.5 * pred);
    }
  }
}

TEMPLATE_TEST_CASE("Hysteretic plant (Prandtl-Ishlinskii): bounded, and with a fast observer within 1 um RMS of a "
                   "20 um sine, beside the fixed-gain SMC",
                   "[control][sliding_sector][thesis]", float, double) {
  using S = TestType;
  // y = L(H(u)/g), g = 7.56 (the model's feedthrough D, µm/V): H is the model's input with
  // hysteresis and about 20 % more gain on the 2.6 V loop a 20 µm sine needs.
  const auto pi = hysteresis<S>();
  // Bounded whatever the law does: |u| ≤ 4 V, so |H(u)| ≤ Σ p_j (4 − r_j) and
  // |y| ≤ |H|max/g · Σ_k |h_k| (h_0 = D, h_k = C A^(k−1) B); |e| ≤ 20 µm + that.
  double h_max = 0;
  for (int j = 0; j < pi.operators; ++j) h_max += double(pi.weights[j]) * (4 - double(pi.thresholds[j]));
  const auto md = smc_test::thesis_model<double>();
  double l1 = std::abs(md.D()(0, 0));
  Vec<double, 2> ak = md.B().col(0);
  for (int k = 1; k < 40000; ++k) {
    l1 += std::abs(md.C().row(0).dot(ak));
    ak = (md.A() * ak).eval();
  }
  const double e_bound = amplitude_um + h_max / 7.56 * l1;
  // The fast observer with the default λ = 10⁴; the thesis's observer (slower than the plant,
  // which the 20 % stronger gain puts beyond its margin, docs/control.md "Caveat") with λ = 3000.
  for (const bool fast : {true, false}) {
    auto hp = [] {
      return HystereticPlant<S>{made(sim::PrandtlIshlinskii<S, 8>::make(hysteresis<S>())),
                                made(DiscretePlant<S, 2>::make(smc_test::thesis_model<S>())), S(7.56)};
    };
    auto p1 = hp(), p2 = hp();
    auto c1 = controller<S>(sector_law<S>(sector_params<S>(fast ? 1e4 : 3000, 0.5)), fast);
    auto c2 = controller<S>(fixed_gain_law<S>(), fast);
    double e_max = 0;
    const Track a = track(c1, p1, 8000, 4000, [&](long, double e) { e_max = std::max(e_max, std::abs(e)); });
    const Track b = track(c2, p2, 8000, 4000);
    std::printf("sliding_sector_test (%s): %s observer, hysteretic plant: steady RMS sector %.4g um (max %.4g), "
                "fixed-gain SMC %.4g um (max %.4g); max |e| over the run %.3g um (bound %.4g)\n",
                name_of(S{}), fast ? "fast" : "thesis's", a.rms, a.max_abs, b.rms, b.max_abs, e_max, e_bound);
    INFO((fast ? "fast" : "thesis's") << " observer");
    CHECK(a.finite);  // |u| <= 4 V, finite, at every sample
    CHECK(e_max <= e_bound);
    // With the fast observer: within 1 µm RMS, 5 % of the amplitude (the level the thesis's
    // experiments reached and called not acceptable, §5.2.2).
    if (fast) CHECK(a.rms <= 1.0);
  }
}

TEMPLATE_TEST_CASE("A glitch on y (1e8, NaN) with a measurement range: output finite and limited, error back within "
                   "400 samples",
                   "[control][sliding_sector]", float, double) {
  using S = TestType;
  constexpr long glitch_at = 2000, window_begin = glitch_at + 400, window_end = glitch_at + 800;
  const auto run = [&](S glitch, bool with_glitch, bool& ok, bool& flagged) {
    auto c = controller<S>(sector_law<S>(), true, 200);  // ±200 µm sensor range
    auto plant = made(DiscretePlant<S, 2>::make(scaled_model<S>(0.9)));  // 10 % weaker: a real error
    S y = plant.output();
    double sum = 0;
    ok = true;
    flagged = false;
    for (long k = 0; k < window_end; ++k) {
      const bool now = with_glitch && k == glitch_at;
      const S u = c.step(S(ref(k)), now ? glitch : y);
      ok = ok && std::isfinite(u) && std::abs(u) <= S(4);
      if (now) flagged = has(c.faults(), Fault::out_of_range | Fault::non_finite_input);
      y = plant.step(u);
      const double e = ref(k) - double(y);
      if (k >= window_begin) sum += e * e;
    }
    return std::sqrt(sum / double(window_end - window_begin));
  };
  bool ok = false, flagged = false;
  const double nominal = run(S(0), false, ok, flagged);
  CHECK(ok);
  for (const S glitch : {S(1e8), std::numeric_limits<S>::quiet_NaN()}) {
    const double after = run(glitch, true, ok, flagged);
    std::printf("sliding_sector_test (%s): glitch %g on y: RMS %.4g um 400-800 samples after, %.4g um without\n",
                name_of(S{}), double(glitch), after, nominal);
    INFO("glitch " << glitch);
    CHECK(ok);
    CHECK(flagged);
    CHECK(after <= 2 * nominal);
  }
}

TEST_CASE("SlidingSectorLaw and its controller: step() is noexcept and never allocates", "[control][sliding_sector]") {
  auto law = sector_law<double>();
  auto c = controller<double>(sector_law<double>(), true, 200);
  const Vec<double, 2> xh(0.1, -0.2);
  const LawContext<double, 2> ctx{1.0, 0.5, 0.0, xh, 0.0, true, true};
  static_assert(noexcept(law.step(ctx)));
  static_assert(noexcept(c.step(1.0, 2.0)));
  auto plant = made(DiscretePlant<double, 2>::make(scaled_model<double>(0.9)));
  double y = 0, sink = 0;
  magctl::test::start_counting_allocations();
  for (int k = 0; k < 2000; ++k) {
    const double y_in = k % 97 == 0 ? std::numeric_limits<double>::quiet_NaN() : (k % 131 == 0 ? 1e8 : y);
    const double u = c.step(ref(k), y_in);
    y = plant.step(u);
    sink += u + law.step(LawContext<double, 2>{ref(k), std::sin(0.1 * k), 0.0, xh, u, k % 7 != 0, k % 5 != 0});
  }
  c.reset();
  law.reset();
  const long counted = magctl::test::stop_counting_allocations();
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(counted == 0);
  magctl::test::start_counting_allocations();
  auto* probe = new std::vector<double>(10, sink);
  asm volatile("" : : "g"(probe) : "memory");  // keep the probe: an unused new/delete pair may be elided
  CHECK(magctl::test::stop_counting_allocations() > 0);
  delete probe;
#else
  (void)counted;
  (void)sink;
#endif
}
