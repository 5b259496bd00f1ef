// Eigen's own heap check, made independent of NDEBUG: an Eigen allocation while
// set_is_malloc_allowed(false) is in force is counted instead of asserted.
#define EIGEN_RUNTIME_NO_MALLOC
static int g_eigen_assert_failures = 0;
#define eigen_assert(x)                   \
  do {                                    \
    if (!(x)) ++g_eigen_assert_failures; \
  } while (false)

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "magctl/core/concepts.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/transfer_function.hpp"

using namespace magctl;

static_assert(Plant<DelayedPlant<float, 2>>);
static_assert(Plant<DelayedPlant<double, 3, 8>>);

namespace {

/// Naive difference equation y(t) = Σ b_i u(t−nk−i) − Σ_{i≥1} f_i y(t−i) (F monic), from rest.
std::vector<double> difference_equation(const std::vector<double>& b, const std::vector<double>& f, int nk,
                                        const std::vector<double>& u) {
  std::vector<double> y(u.size(), 0.0);
  for (std::size_t t = 0; t < u.size(); ++t) {
    double acc = 0;
    for (std::size_t i = 0; i < b.size(); ++i) {
      const long k = static_cast<long>(t) - nk - static_cast<long>(i);
      if (k >= 0) acc += b[i] * u[static_cast<std::size_t>(k)];
    }
    for (std::size_t i = 1; i < f.size(); ++i)
      if (t >= i) acc -= f[i] * y[t - i];
    y[t] = acc;
  }
  return y;
}

std::vector<double> test_input(std::size_t n) {
  std::vector<double> u(n);
  for (std::size_t t = 0; t < n; ++t) u[t] = (t == 0 ? 1.0 : 0.0) + 0.5 * std::sin(0.37 * double(t)) - (t % 7 == 3 ? 0.8 : 0.0);
  return u;
}

template <class S>
Polynomial<S> poly(std::initializer_list<double> c) {
  std::vector<S> v;
  for (double x : c) v.push_back(static_cast<S>(x));
  return Polynomial<S>::make(std::span<const S>(v.data(), v.size())).value();
}

template <class S>
double tol() { return std::is_same_v<S, float> ? 2e-4 : 1e-10; }

}  // namespace

TEMPLATE_TEST_CASE("Controllable form of the thesis's model gives C = [2.1508 -1.9799], D = 7.5609 (erratum 2)",
                   "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  auto r = realise<2>(b, f, 0, S(1.0 / 4000));
  REQUIRE(r.ok());
  const auto& sys = r->system;
  CHECK(r->dead_time == 0);
  // Companion matrix with −f in the first row, B = e1.
  CHECK(sys.A()(0, 0) == Approx(1.2872));
  CHECK(sys.A()(0, 1) == Approx(-0.29768));
  CHECK(sys.A()(1, 0) == S(1));
  CHECK(sys.A()(1, 1) == S(0));
  CHECK(sys.B()(0, 0) == S(1));
  CHECK(sys.B()(1, 0) == S(0));
  // c_i = b_i − b0 f_i, written out: −7.5816 + 7.56088·1.2872 and 0.2708 − 7.56088·0.29768.
  CHECK(sys.C()(0, 0) == Approx(-7.5816 + 7.56088 * 1.2872).epsilon(1e-6));
  CHECK(sys.C()(0, 1) == Approx(0.2708 - 7.56088 * 0.29768).epsilon(1e-6));
  // ... which rounds to the values docs/thesis.md, correction 2 derives,
  CHECK(sys.C()(0, 0) == Approx(2.1508).margin(5e-5));
  CHECK(sys.C()(0, 1) == Approx(-1.9799).margin(5e-5));
  CHECK(sys.D()(0, 0) == Approx(7.5609).margin(5e-5));
  // ... and not to the printed C = [2.1628 −1.9827], D = 7.5615.
  CHECK(std::abs(sys.C()(0, 0) - S(2.1628)) > S(0.01));
  CHECK(std::abs(sys.C()(0, 1) - S(-1.9827)) > S(0.002));
  CHECK(std::abs(sys.D()(0, 0) - S(7.5615)) > S(5e-4));
  CHECK(sys.sample_time() == S(1.0 / 4000));
}

TEMPLATE_TEST_CASE("Observable form is the dual of the controllable form", "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({0.5, -0.2, 0.3, 0.1});
  const auto f = poly<S>({1, -0.9, 0.2, -0.05});
  const auto c = realise<3>(b, f, 0, S(1)).value().system;
  const auto o = realise<3>(b, f, 0, S(1), CanonicalForm::observable).value().system;
  CHECK(o.A().isApprox(c.A().transpose()));
  CHECK(o.B().isApprox(c.C().transpose()));
  CHECK(o.C().isApprox(c.B().transpose()));
  CHECK(o.D()(0, 0) == c.D()(0, 0));
  CHECK(o.C()(0, 0) == S(1));
  CHECK(o.A()(2, 0) == Approx(0.05));
  CHECK(o.A()(0, 1) == S(1));
}

TEMPLATE_TEST_CASE("A realisation's response equals the transfer function's difference equation",
                   "[model][realisation]", float, double) {
  using S = TestType;
  const std::vector<double> bd = {7.56088, -7.5816, 0.2708};
  const std::vector<double> fd = {1, -1.2872, 0.29768};
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  const auto u = test_input(200);
  for (int nk : {0, 1, 3}) {
    const auto y_ref = difference_equation(bd, fd, nk, u);
    // Impulse response too: the Markov parameters D, CB, CAB, ... delayed by nk.
    std::vector<double> imp(60, 0.0);
    imp[0] = 1;
    const auto h_ref = difference_equation(bd, fd, nk, imp);
    for (auto form : {CanonicalForm::controllable, CanonicalForm::observable}) {
      auto plant = DelayedPlant<S, 2>::make(realise<2>(b, f, nk, S(1.0 / 4000), form).value()).value();
      const double scale = 30;  // |y| reaches ~ 25 here: compare relative to that
      for (std::size_t t = 0; t < u.size(); ++t) {
        INFO("nk = " << nk << ", t = " << t);
        CHECK(double(plant.step(S(u[t]))) == Approx(y_ref[t]).margin(tol<S>() * scale));
      }
      plant.reset();
      for (std::size_t t = 0; t < imp.size(); ++t)
        CHECK(double(plant.step(S(imp[t]))) == Approx(h_ref[t]).margin(tol<S>() * scale));
    }
  }
}

TEMPLATE_TEST_CASE("Three delay states equal the delay line, state for state", "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  const S T = S(1.0 / 4000);
  auto with_line = DelayedPlant<S, 2>::make(realise<2>(b, f, 3, T).value()).value();
  const auto big = realise_with_delay_states<2, 3>(b, f, T).value();
  STATIC_REQUIRE(std::remove_cvref_t<decltype(big)>::states == 5);
  CHECK(big.D()(0, 0) == S(0));  // no direct feedthrough once the dead time is inside
  auto with_states = DiscretePlant<S, 5>::make(big).value();
  // A third version: the plain canonical form of order 5 of q⁻³B/F (B with three leading
  // zeros, F zero-padded): a different basis, the same input-output map.
  const auto b5 = poly<S>({0, 0, 0, 7.56088, -7.5816, 0.2708});
  const auto f5 = poly<S>({1, -1.2872, 0.29768, 0, 0, 0});
  auto canonical5 = DiscretePlant<S, 5>::make(realise<5>(b5, f5, 0, T).value().system).value();
  const auto y_ref = difference_equation({7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, 3, test_input(150));
  const auto u = test_input(150);
  for (std::size_t t = 0; t < u.size(); ++t) {
    const S y1 = with_line.step(S(u[t]));
    const S y2 = with_states.step(S(u[t]));
    const S y3 = canonical5.step(S(u[t]));
    CHECK(y1 == Approx(y2).margin(1e-5));
    CHECK(double(y3) == Approx(y_ref[t]).margin(tol<S>() * 30));
    CHECK(double(y1) == Approx(y_ref[t]).margin(tol<S>() * 30));
    // The first two states are the plant's; the others hold the pending inputs.
    CHECK(with_states.state()(0) == Approx(with_line.state()(0)).margin(1e-5));
    CHECK(with_states.state()(1) == Approx(with_line.state()(1)).margin(1e-5));
    for (int i = 0; i < 3; ++i) CHECK(with_states.state()(2 + i) == with_line.pending(i));
  }
  // Nk = 0 is the identity.
  const auto same = append_input_delay<0>(realise<2>(b, f, 0, T).value().system);
  CHECK(same.D()(0, 0) == b[0]);
}

TEMPLATE_TEST_CASE("Short polynomials are zero-padded; F is normalised by f0", "[model][realisation]", float, double) {
  using S = TestType;
  const S T = S(0.01);
  // First-order system in a 3-state realisation: y(t) = 0.8 y(t−1) + 0.5 u(t−1).
  auto r = realise<3>(poly<S>({0, 0.5}), poly<S>({1, -0.8}), 0, T);
  REQUIRE(r.ok());
  auto p = DiscretePlant<S, 3>::make(r->system).value();
  double y = 0, u_prev = 0;
  for (int t = 0; t < 40; ++t) {
    const double u = t % 5 == 0 ? 1.0 : -0.25;
    y = 0.8 * y + 0.5 * u_prev;
    u_prev = u;
    CHECK(double(p.step(S(u))) == Approx(y).margin(1e-5));
  }
  // 2B/2F is B/F; exact trailing zeros do not count towards the order.
  const auto a = realise<2>(poly<S>({1, 0.5}), poly<S>({1, -0.5, 0.06}), 0, T).value().system;
  const auto c = realise<2>(poly<S>({2, 1, 0, 0}), poly<S>({2, -1, 0.12, 0}), 0, T).value().system;
  CHECK(c.A().isApprox(a.A()));
  CHECK(c.C().isApprox(a.C()));
  CHECK(c.D()(0, 0) == Approx(a.D()(0, 0)));
}

TEMPLATE_TEST_CASE("realise accepts a TransferFunction", "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  const auto tf = TransferFunction<S>::make(b, f, 3).value();
  auto r = realise<2>(tf, S(1.0 / 4000));
  REQUIRE(r.ok());
  CHECK(r->dead_time == 3);
  const auto direct = realise<2>(b, f, 3, S(1.0 / 4000)).value();
  CHECK(r->system.A() == direct.system.A());
  CHECK(r->system.C() == direct.system.C());
  // Same output sample for sample as the transfer function itself.
  auto tf_sim = tf;
  auto plant = DelayedPlant<S, 2>::make(r.value()).value();
  const auto u = test_input(80);
  for (double uk : u) CHECK(plant.step(S(uk)) == Approx(tf_sim.step(S(uk))).margin(1e-3));
}

TEMPLATE_TEST_CASE("realise and DelayedPlant refuse bad input", "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  // Orders too big for N.
  auto e1 = realise<1>(b, f, 0, S(1));
  REQUIRE_FALSE(e1.ok());
  CHECK(e1.error().code == ErrorCode::size_mismatch);
  CHECK(e1.error().what().find("denominator order 2") != std::string_view::npos);
  auto e2 = realise<2>(poly<S>({1, 2, 3, 4}), f, 0, S(1));
  REQUIRE_FALSE(e2.ok());
  CHECK(e2.error().code == ErrorCode::size_mismatch);
  CHECK(e2.error().what().find("numerator order 3") != std::string_view::npos);
  CHECK(realise_with_delay_states<1, 3>(b, f, S(1)).error().code == ErrorCode::size_mismatch);
  // f0 = 0, negative dead time, bad sample times.
  CHECK(realise<2>(b, poly<S>({0, 1, 0.5}), 0, S(1)).error().code == ErrorCode::invalid_argument);
  CHECK(realise<2>(b, f, -1, S(1)).error().code == ErrorCode::invalid_argument);
  CHECK(realise<2>(b, f, 0, S(0)).error().code == ErrorCode::invalid_argument);
  CHECK(realise<2>(b, f, 0, S(-1)).error().code == ErrorCode::invalid_argument);
  CHECK(realise<2>(b, f, 0, std::numeric_limits<S>::quiet_NaN()).error().code == ErrorCode::non_finite);
  // f0 so small that B/f0 overflows.
  {
    const S tiny = std::numeric_limits<S>::denorm_min();
    const auto f_tiny = Polynomial<S>::make({tiny, S(1), S(0.5)}).value();
    CHECK(realise<2>(b, f_tiny, 0, S(1)).error().code == ErrorCode::non_finite);
  }
  // Dead time beyond the delay line's capacity.
  const auto r = realise<2>(b, f, 9, S(1)).value();
  auto e3 = DelayedPlant<S, 2, 8>::make(r);
  REQUIRE_FALSE(e3.ok());
  CHECK(e3.error().code == ErrorCode::invalid_argument);
  CHECK(e3.error().what().find("MaxDelay = 8") != std::string_view::npos);
  CHECK(DelayedPlant<S, 2, 8>::make(r.system, -1).error().code == ErrorCode::invalid_argument);
  CHECK(DelayedPlant<S, 2, 16>::make(r).ok());
}

TEMPLATE_TEST_CASE("DelayedPlant::step is noexcept and heap-free", "[model][realisation]", float, double) {
  using S = TestType;
  const auto b = poly<S>({7.56088, -7.5816, 0.2708});
  const auto f = poly<S>({1, -1.2872, 0.29768});
  auto plant = DelayedPlant<S, 2>::make(realise<2>(b, f, 3, S(1.0 / 4000)).value()).value();
  STATIC_REQUIRE(noexcept(plant.step(S(1))));
  g_eigen_assert_failures = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  S acc = 0;
  for (int k = 0; k < 100; ++k) acc += plant.step(S(k % 3));
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_eigen_assert_failures == 0);
  CHECK(is_finite(acc));
}
