#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/control/sliding_surface.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_constant;
using magctl::test::mentions;

namespace {

// A deterministic, non-smooth error sequence (so derivative and integral both matter).
double test_error(int k) { return 3.0 * std::sin(0.05 * k) + 0.7 * std::cos(0.31 * k + 1.0) + ((k % 7) - 3) * 0.05; }

}  // namespace

TEMPLATE_TEST_CASE("SlidingSurface weights are the binomial expansion of (d/dt + lambda)^m", "[control][sliding_surface]",
                   float, double) {
  using S = TestType;
  const S l = S(7);
  struct Row {
    int n;
    bool integral;
    double wi, w0, w1, w2;  // weights of ∫e, e, ė, ë
  };
  // The table of the header, written out by hand: (d/dt + λ)^(n−1) e and (d/dt + λ)^n ∫e.
  const Row rows[] = {
      {1, false, 0, 1, 0, 0},
      {1, true, 7, 1, 0, 0},
      {2, false, 0, 7, 1, 0},
      {2, true, 49, 14, 1, 0},          // thesis eq. 4.9: λ², 2λ, 1
      {3, false, 0, 49, 14, 1},
      {3, true, 343, 147, 21, 1},       // λ³, 3λ², 3λ, 1
  };
  int rows_checked = 0;
  for_each_constant<1, 2, 3>([&](auto order) {
    constexpr int n = decltype(order)::value;  // the order is the surface's template parameter
    STATIC_REQUIRE(SlidingSurface<S, n>::order == n);
    for (const auto& row : rows) {
      if (row.n != n) continue;
      SlidingSurfaceParams<S> p;
      p.lambda = l;
      p.integral = row.integral;
      auto s = SlidingSurface<S, n>::make(p);
      REQUIRE(s.ok());
      const auto w = s->weights();
      INFO("n = " << row.n << " integral = " << row.integral);
      CHECK(w[0] == Approx(row.wi));
      CHECK(w[1] == Approx(row.w0));
      CHECK(w[2] == Approx(row.w1));
      CHECK(w[3] == Approx(row.w2));
      ++rows_checked;
    }
  });
  CHECK(rows_checked == 6);
  // The default order is the thesis's n = 2.
  STATIC_REQUIRE(SlidingSurface<S>::order == 2);
}

TEMPLATE_TEST_CASE("The thesis surface on a ramp error matches its closed form", "[control][sliding_surface]", float,
                   double) {
  using S = TestType;
  // e(t) = c t, sampled at t = kT. Backward-Euler derivative filter: the fixed point of
  // d = a d + b c T is c exactly, and from d(0) = 0 it is reached as d(k) = c (1 − a^k).
  // The trapezoid integral of a ramp is exact: I = c t²/2. So
  // S(k) = c (1 − a^k) + 2λ c t + λ² c t² / 2.
  const double c = 2.5, lambda = 10, T = 1.0 / 4000, tau = 4 * T;
  for (double tc : {0.0, tau}) {
    SlidingSurfaceParams<S> p;
    p.lambda = S(lambda);
    p.derivative_time_constant = S(tc);
    p.sample_time = S(T);
    auto surf = SlidingSurface<S>::make(p).value();
    const double a = tc / (tc + T);
    for (int k = 0; k <= 400; ++k) {
      const double t = k * T;
      const S s = surf.update(S(c * t));
      const double expect = c * (1 - std::pow(a, k)) * (k > 0 ? 1.0 : 0.0) + 2 * lambda * c * t +
                            lambda * lambda * c * t * t / 2;
      // After the first sample the derivative is c (1 − a^k); at k = 0 it is 0 by definition.
      INFO("k = " << k << " tau = " << tc);
      CHECK(double(s) == Approx(expect).epsilon(std::is_same_v<S, float> ? 2e-5 : 1e-12).margin(1e-9));
    }
    CHECK(double(surf.integral()) == Approx(c * (400 * T) * (400 * T) / 2).epsilon(1e-5));
  }
}

TEMPLATE_TEST_CASE("SlidingSurface follows a naive recursion for every order and rule", "[control][sliding_surface]",
                   float, double) {
  using S = TestType;
  const double T = 1e-3, lambda = 6, tau = 2.5e-3;
  for_each_constant<1, 2, 3>([&](auto order) {
    constexpr int n = decltype(order)::value;
    for (bool integral : {false, true}) {
      for (auto rule : {Integration::trapezoid, Integration::rectangle}) {
        SlidingSurfaceParams<S> p{S(lambda), integral, S(tau), rule, S(T)};
        auto surf = SlidingSurface<S, n>::make(p).value();
        // Naive oracle, in double: the filter as τ ḋ + d = ė by backward Euler, written from
        // its defining difference equation (τ (d(k) − d(k−1))/T + d(k) = (e(k) − e(k−1))/T).
        double ep = 0, d1 = 0, d2 = 0, I = 0;
        const int m = integral ? n : n - 1;
        auto binom = [](int mm, int i) {
          double b = 1;
          for (int j = 0; j < i; ++j) b = b * (mm - j) / (j + 1);
          return b;
        };
        double worst = 0, scale = 0;
        for (int k = 0; k < 300; ++k) {
          const double e = test_error(k);
          if (k == 0) {
            d1 = d2 = 0;
            I = rule == Integration::rectangle ? T * e : 0;
          } else {
            const double d1n = (tau * d1 / T + (e - ep) / T) / (tau / T + 1);
            const double d2n = (tau * d2 / T + (d1n - d1) / T) / (tau / T + 1);
            d1 = d1n;
            d2 = d2n;
            I += rule == Integration::trapezoid ? T * (e + ep) / 2 : T * e;
          }
          ep = e;
          const double terms[4] = {I, e, d1, d2};  // D^-1, D^0, D^1, D^2
          double expect = 0;
          for (int i = 0; i <= m; ++i) {
            const int power = integral ? i - 1 : i;  // power of d/dt of the i-th term
            expect += binom(m, i) * std::pow(lambda, m - i) * terms[power + 1];
          }
          const double got = surf.update(S(e));
          worst = std::max(worst, std::abs(got - expect));
          scale = std::max(scale, std::abs(expect));
        }
        INFO("n = " << n << " integral = " << integral << " rule = " << int(rule));
        CHECK(worst <= scale * (std::is_same_v<S, float> ? 1e-4 : 1e-12));
        // ë is computed by the third-order surface only.
        if constexpr (n < 3) CHECK(surf.error_acceleration() == S(0));
        if constexpr (n == 3) CHECK(surf.error_acceleration() != S(0));
      }
    }
  });
}

TEMPLATE_TEST_CASE("SlidingSurface::error_gain is dS(k)/de(k)", "[control][sliding_surface]", float, double) {
  using S = TestType;
  SlidingSurfaceParams<S> p;
  p.lambda = S(10);
  p.derivative_time_constant = S(0.001);
  p.sample_time = S(0.00025);
  auto a = SlidingSurface<S>::make(p).value();
  auto b = a;
  for (int k = 0; k < 50; ++k) {
    a.update(S(test_error(k)));
    b.update(S(test_error(k)));
  }
  const S delta = S(1e-2);
  const S sa = a.update(S(1));
  const S sb = b.update(S(1) + delta);
  // Closed form: 2λ + 1/(τ + T) + λ² T/2.
  const double expect = 20 + 1 / (0.001 + 0.00025) + 100 * 0.00025 / 2;
  CHECK(double(a.error_gain()) == Approx(expect).epsilon(1e-5));
  CHECK(double((sb - sa) / delta) == Approx(expect).epsilon(std::is_same_v<S, float> ? 2e-2 : 1e-8));
}

TEMPLATE_TEST_CASE("SlidingSurface holds through non-finite errors and recovers", "[control][sliding_surface]", float,
                   double) {
  using S = TestType;
  SlidingSurfaceParams<S> p;
  p.derivative_time_constant = S(0.0005);
  auto with_nan = SlidingSurface<S>::make(p).value();
  auto clean = with_nan;
  const S bad[] = {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity(),
                   -std::numeric_limits<S>::infinity()};
  for (int k = 0; k < 200; ++k) {
    const S e = S(test_error(k));
    if (k % 37 == 5) {
      const S before = with_nan.value();
      const S integral = with_nan.integral();
      const S got = with_nan.update(bad[k % 3]);
      CHECK(got == before);
      CHECK(with_nan.integral() == integral);
      CHECK(has(with_nan.faults(), Fault::non_finite_input));
    }
    // A non-finite sample is as if it never arrived: the two surfaces stay identical.
    const S a = with_nan.update(e);
    const S b = clean.update(e);
    REQUIRE(a == b);
    CHECK(with_nan.faults() == Fault::none);
    CHECK(std::isfinite(a));
  }
}

TEMPLATE_TEST_CASE("SlidingSurface: integrate = false holds the integral; reset restarts", "[control][sliding_surface]",
                   float, double) {
  using S = TestType;
  auto surf = SlidingSurface<S>::make({}).value();
  std::vector<S> first;
  for (int k = 0; k < 20; ++k) first.push_back(surf.update(S(test_error(k))));
  const S held = surf.integral();
  for (int k = 0; k < 10; ++k) surf.update(S(1), false);
  CHECK(surf.integral() == held);
  CHECK(surf.error_rate() == S(0));  // constant e: the plain difference is zero
  surf.update(S(1));
  CHECK(surf.integral() == held + S(0.00025));  // trapezoid of 1 over one T

  surf.reset();
  CHECK(surf.value() == S(0));
  CHECK(surf.integral() == S(0));
  for (int k = 0; k < 20; ++k) CHECK(surf.update(S(test_error(k))) == first[static_cast<std::size_t>(k)]);
}

TEMPLATE_TEST_CASE("SlidingSurface refuses invalid parameters, naming them", "[control][sliding_surface]", float,
                   double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  auto refused = [](SlidingSurfaceParams<S> p, std::string_view name) {
    auto r = SlidingSurface<S>::make(p);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(r.error(), name));
    CHECK(mentions(r.error(), "SlidingSurface"));
  };
  for (S l : {S(0), S(-1), nan, inf}) {
    SlidingSurfaceParams<S> p;
    p.lambda = l;
    refused(p, "lambda");
  }
  // An order outside 1..3 is refused at compile time (a static_assert in SlidingSurface; see
  // tests/compile_fail/surface_order.cpp), so there is no run-time order to refuse.
  for (S t : {S(0), S(-1e-3), nan, inf}) {
    SlidingSurfaceParams<S> p;
    p.sample_time = t;
    refused(p, "sample_time");
  }
  for (S tau : {S(-1e-4), nan, inf}) {
    SlidingSurfaceParams<S> p;
    p.derivative_time_constant = tau;
    refused(p, "derivative_time_constant");
  }
  {
    // τ so large against T that τ/(τ + T) rounds to 1 (a frozen derivative).
    SlidingSurfaceParams<S> p;
    p.derivative_time_constant = std::is_same_v<S, float> ? S(1e4) : S(1e13);
    refused(p, "derivative_time_constant");
  }
  {
    SlidingSurfaceParams<S> p;
    p.integration = static_cast<Integration>(7);
    refused(p, "integration");
  }
  // The boundary of each rule is accepted.
  SlidingSurfaceParams<S> ok;
  ok.derivative_time_constant = S(0);
  CHECK(SlidingSurface<S, 3>::make(ok).ok());
}

TEMPLATE_TEST_CASE("SlidingSurface::update_finite is update for a finite error, without the test or the flag",
                   "[control][sliding_surface]", float, double) {
  using S = TestType;
  SlidingSurfaceParams<S> p;
  p.derivative_time_constant = S(0.0005);
  auto checked = SlidingSurface<S, 3>::make(p).value();
  auto unchecked = checked;
  (void)checked.update(std::numeric_limits<S>::quiet_NaN());  // raises the flag ...
  REQUIRE(has(checked.faults(), Fault::non_finite_input));
  unchecked = checked;
  for (int k = 0; k < 100; ++k) {
    const S e = S(test_error(k));
    const bool integrate = k % 9 != 4;
    const S a = unchecked.update_finite(e, integrate);
    if (k == 0) CHECK(unchecked.faults() == Fault::non_finite_input);  // ... which update_finite leaves as it was
    REQUIRE(a == checked.update(e, integrate));
    REQUIRE(unchecked.integral() == checked.integral());
    REQUIRE(unchecked.error_acceleration() == checked.error_acceleration());
  }
}

TEMPLATE_TEST_CASE("SlidingSurface refuses a lambda whose powers overflow, and bounds the integral on request",
                   "[control][sliding_surface]", float, double) {
  using S = TestType;
  SECTION("lambda = 1e200 (double) / 1e20 (float): lambda^2 beyond safe_magnitude") {
    SlidingSurfaceParams<S> p;
    p.lambda = std::is_same_v<S, float> ? S(1e20) : static_cast<S>(1e200);
    const auto r = SlidingSurface<S>::make(p);
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(mentions(r.error(), "lambda"));
    CHECK(mentions(r.error(), "overflow"));
    p.lambda = std::is_same_v<S, float> ? S(1e6) : S(1e6);  // λ = 10⁶ at T = 2.5·10⁻⁴ (λT = 250): accepted
    CHECK(SlidingSurface<S>::make(p).ok());
  }
  SECTION("bound_integral: |I| <= (w_0/w_I) e_max = 2 e_max / lambda, reached and held, then free again") {
    auto s = SlidingSurface<S>::make({.lambda = S(10), .sample_time = S(0.01)}).value();
    CHECK(s.integral_bound() == std::numeric_limits<S>::infinity());
    REQUIRE(s.bound_integral(S(5)).ok());
    CHECK(s.integral_bound() == Approx(1.0));  // 2 · 5 / 10
    CHECK_FALSE(s.bound_integral(S(0)).ok());
    CHECK_FALSE(s.bound_integral(std::numeric_limits<S>::quiet_NaN()).ok());
    for (int k = 0; k < 1000; ++k) (void)s.update_finite(S(50), true);  // a glitch held for 10 s
    CHECK(s.integral() == S(1));
    // Unclamped, I would be 0.5 · 999 ≈ 500: 500 times what any error up to e_max can offset.
    // Back from the bound at once: T/2 (−50 + 50) = 0, then T/2 (−50 − 50) = −0.5.
    (void)s.update_finite(S(-50), true);
    CHECK(s.integral() == S(1));
    (void)s.update_finite(S(-50), true);
    CHECK(s.integral() == S(0.5));
    // Below the bound the integral is the unclamped trapezoid, bit for bit.
    auto free = SlidingSurface<S>::make({.lambda = S(10), .sample_time = S(0.01)}).value();
    auto bounded = free;
    REQUIRE(bounded.bound_integral(S(1e3)).ok());
    for (int k = 0; k < 100; ++k) {
      const S e = S(std::sin(0.1 * k));
      CHECK(free.update_finite(e, true) == bounded.update_finite(e, true));
    }
  }
}
