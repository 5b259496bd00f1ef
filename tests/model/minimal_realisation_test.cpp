// realise_minimal over every model structure (ARX, OE, BJ, ARMAX plant parts; nb <= nf and
// nb > nf; with and without leading zeros in B; nk = 0..5), in float and double:
//   (a) the impulse response equals the difference equation F y = B u(t - nk) run directly;
//   (b) the state count equals the McMillan degree, measured independently as the rank of the
//       Hankel matrix of that impulse response (and the rule of the header comment);
//   (c) the realisation is observable and controllable (singular values, Eigen's JacobiSVD);
//   (d) place_observer_poles succeeds and A - L C has the requested eigenvalues;
//   (e) an ObserverController with a sliding-mode law runs a closed loop against a DelayedPlant
//       of the same identified model, all sizes and the dead time chosen at run time, without
//       touching the heap (operator new counted, Eigen's EIGEN_RUNTIME_NO_MALLOC armed).

#undef NDEBUG  // keep eigen_assert, and so Eigen's no-malloc check, in every build type
#define EIGEN_RUNTIME_NO_MALLOC

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

namespace {
long g_news = 0;
bool g_armed = false;
}  // namespace

// The replacements pair malloc with free on purpose (GCC cannot see that new and delete match).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t n) {
  if (g_armed) ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  if (g_armed) ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
// Catch2 allocates with nothrow new: it must come from the same malloc the deletes free into.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  if (g_armed) ++g_news;
  return std::malloc(n == 0 ? 1 : n);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  if (g_armed) ++g_news;
  return std::malloc(n == 0 ? 1 : n);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

using namespace magctl;
using magctl::test::made;

namespace {

constexpr int Max = 8;
using Dd = Eigen::MatrixXd;

/// One plant part B/den and where it sits in an identified model.
struct Shape {
  const char* name;
  ident::ModelKind kind;
  std::vector<double> b;    // B(q), leading zeros allowed
  std::vector<double> den;  // monic denominator: A (ARX, ARMAX) or F (OE, BJ)
};

// Denominators (stable): one real pole; a complex pair; three poles.
const std::vector<double> f1{1, -0.6};
const std::vector<double> f2{1, -1.2, 0.5};
const std::vector<double> f3{1, -1.5, 0.8, -0.15};  // (1 − 0.3 q⁻¹)(1 − 1.2 q⁻¹ + 0.5 q⁻²)

// Numerators whose zeros lie inside the unit circle (the sliding-mode law inverts them).
const std::vector<Shape> shapes{
    {"ARX nb=1 na=1", ident::ModelKind::arx, {0.5}, f1},
    {"ARX nb=2 na=2", ident::ModelKind::arx, {0.5, 0.3}, f2},
    {"ARX nb=4 na=1 (nb > nf)", ident::ModelKind::arx, {0.4, 0.3, 0.2, 0.1}, f1},
    {"OE nb=2 nf=2", ident::ModelKind::oe, {0.3, 0.2}, f2},
    {"OE nb=3 nf=1 with a leading zero", ident::ModelKind::oe, {0, 0.5, 0.2}, f1},
    {"BJ nb=2 nf=2", ident::ModelKind::bj, {0.2, 0.1}, f2},
    {"BJ nb=1 nf=3", ident::ModelKind::bj, {0.25}, f3},
    {"BJ nb=4 nf=2 with two leading zeros", ident::ModelKind::bj, {0, 0, 0.4, 0.1}, f2},
    {"ARMAX nb=3 na=3", ident::ModelKind::armax, {0.3, 0.2, 0.05}, f3},
    {"ARMAX nb=4 na=2 with a leading zero (nb > nf)", ident::ModelKind::armax, {0, 0.3, 0.2, 0.1}, f2},
};

template <class S>
Polynomial<S> poly(const std::vector<double>& c) {
  std::vector<S> s(c.begin(), c.end());
  return made(Polynomial<S>::make(std::span<const S>(s.data(), s.size())));
}

/// The identified model as ident/ would hand it over.
template <class S>
ident::PolyModel<S> identified(const Shape& sh, int nk) {
  ident::PolyModel<S> m;
  m.kind = sh.kind;
  m.b = poly<S>(sh.b);
  m.nk = nk;
  if (sh.kind == ident::ModelKind::arx || sh.kind == ident::ModelKind::armax) {
    m.a = poly<S>(sh.den);
    if (sh.kind == ident::ModelKind::armax) m.c = poly<S>({1, 0.4});
  } else {
    m.f = poly<S>(sh.den);
    if (sh.kind == ident::ModelKind::bj) {
      m.c = poly<S>({1, 0.3});
      m.d = poly<S>({1, -0.7});
    }
  }
  return m;
}

/// Impulse response of den(q) y = B(q) u(t − nk), by the recursion itself (long double).
std::vector<long double> impulse_by_recursion(const Shape& sh, int nk, int len) {
  std::vector<long double> y(static_cast<std::size_t>(len), 0.0L);
  for (int t = 0; t < len; ++t) {
    long double acc = 0;
    for (std::size_t i = 0; i < sh.b.size(); ++i) {
      const int tu = t - nk - static_cast<int>(i);
      if (tu == 0) acc += sh.b[i];  // u = δ
    }
    for (std::size_t i = 1; i < sh.den.size(); ++i) {
      const int ty = t - static_cast<int>(i);
      if (ty >= 0) acc -= sh.den[i] * y[static_cast<std::size_t>(ty)];
    }
    y[static_cast<std::size_t>(t)] = acc / sh.den[0];
  }
  return y;
}

/// The McMillan degree: numerical rank of the 12×12 Hankel matrix h(i + j + 1) (Kronecker).
int hankel_rank(const std::vector<long double>& h) {
  constexpr int k = 12;
  Dd H(k, k);
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) H(i, j) = static_cast<double>(h[static_cast<std::size_t>(i + j + 1)]);
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Dd>(H).singularValues();
  int r = 0;
  for (int i = 0; i < sv.size(); ++i)
    if (sv(i) > 1e-9 * sv(0)) ++r;
  return r;
}

/// The minimal order by the rule of model/realisation.hpp, counted here from the shape.
int rule_order(const Shape& sh, int nk) {
  int first = 0;
  while (sh.b[static_cast<std::size_t>(first)] == 0) ++first;
  const int nb = static_cast<int>(sh.b.size()) - first;
  const int nf = static_cast<int>(sh.den.size()) - 1;
  return std::max(nf, nk + first + nb - 1);
}

template <class S, int N>
Dd to_double(const Mat<S, N, N>& m) {
  return m.template cast<double>();
}

/// σ_min/σ_max of a matrix (1 for full rank and well scaled, ~0 when rank deficient).
double inverse_condition(const Dd& m) {
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Dd>(m).singularValues();
  return sv(sv.size() - 1) / sv(0);
}

template <class S>
struct Closed {
  double final_error = 0;
  double max_abs_u = 0;
  long news = 0;
  bool finite = true;
};

}  // namespace

TEMPLATE_TEST_CASE("realise_minimal: impulse response, minimal order, observability, observer poles, closed loop",
                   "[model][realisation][minimal]", float, double) {
  using S = TestType;
  const S T = S(0.00025);
  int cases = 0;
  for (const Shape& sh : shapes) {
    for (int nk = 0; nk <= 5; ++nk) {
      INFO(sh.name << ", nk = " << nk);
      const auto m = identified<S>(sh, nk);
      const int expected = rule_order(sh, nk);
      REQUIRE(expected <= Max);
      auto r = realise_minimal<Max>(m, T);
      INFO((r.ok() ? std::string() : std::string(r.error().what())));
      REQUIRE(r.ok());
      const auto& sys = *r;
      const int n = static_cast<int>(sys.order());
      ++cases;

      // (a) impulse response against the recursion: h(0) = D, h(k) = C A^(k−1) B.
      const int len = 40;
      const auto h = impulse_by_recursion(sh, nk, len);
      Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
      const Dd A = sys.A().template cast<double>(), B = sys.B().template cast<double>(),
               C = sys.C().template cast<double>();
      const double D = double(sys.D()(0, 0));
      const double scale = 1.0 + std::abs(double(h[static_cast<std::size_t>(nk)]));
      const double tol = std::is_same_v<S, float> ? 2e-5 : 1e-12;
      for (int t = 0; t < len; ++t) {
        const double u = t == 0 ? 1.0 : 0.0;
        const double y = (C * x)(0, 0) + D * u;
        x = (A * x + B * u).eval();
        INFO("t = " << t);
        CHECK(std::abs(y - double(h[static_cast<std::size_t>(t)])) <= tol * scale * 10);
      }

      // (b) the order is the McMillan degree (Hankel rank of the recursion's response) and the rule.
      CHECK(n == hankel_rank(impulse_by_recursion(sh, nk, 30)));
      CHECK(n == expected);
      CHECK(made(minimal_order(m.b, made(multiply(m.a, m.f)), nk)) == expected);

      // (c) observable and controllable: O and the controllability matrix have full rank.
      Dd O(n, n), K(n, n);
      O.row(0) = C;
      K.col(0) = B;
      for (int i = 1; i < n; ++i) {
        O.row(i) = O.row(i - 1) * A;
        K.col(i) = A * K.col(i - 1);
      }
      CHECK(inverse_condition(O) > 1e-8);
      CHECK(inverse_condition(K) > 1e-8);

      // (d) observer poles 0.1, 0.18, 0.26, … (distinct, real) as a span of reals.
      std::array<S, Max> poles{};
      for (int i = 0; i < n; ++i) poles[static_cast<std::size_t>(i)] = S(0.1 + 0.08 * i);
      auto L = place_observer_poles(sys, std::span<const S>(poles.data(), static_cast<std::size_t>(n)));
      INFO((L.ok() ? std::string() : std::string(L.error().what())));
      REQUIRE(L.ok());
      REQUIRE(L->size() == n);
      const Dd F = A - L->template cast<double>() * C;
      const Eigen::VectorXcd eig = Eigen::EigenSolver<Dd>(F, false).eigenvalues();
      // Eigenvalues of a companion-like matrix move as ε κ; the float gain is rounded to 2^-24.
      const double etol = std::is_same_v<S, float> ? 3e-2 : 1e-6;
      for (int i = 0; i < n; ++i) {
        double best = 1e9;
        for (int j = 0; j < n; ++j) best = std::min(best, std::abs(eig(j) - std::complex<double>(poles[std::size_t(i)])));
        INFO("requested pole " << double(poles[std::size_t(i)]));
        CHECK(best <= etol);
      }

      // (e) the observer-based sliding-mode controller against a DelayedPlant of the same model.
      auto obs = made(LuenbergerObserver<S, up_to<Max>>::make(sys, *L));
      SlidingModeParams<S> p;
      p.surface.lambda = S(40);
      p.surface.sample_time = T;
      p.surface.derivative_time_constant = S(0.002);  // ė of a 4 kHz difference would chatter
      p.switching = {S(0.02), S(200)};
      auto law = made(SlidingModeLaw<S, up_to<Max>, Saturation>::make(sys, p));
      int leading = 0;
      while (sh.b[static_cast<std::size_t>(leading)] == 0) ++leading;
      CHECK(law.horizon() == nk + leading);  // relative degree: the dead time with B's leading zeros
      auto ctl = made(make_observer_controller<Sampling::command_first, Max>(obs, law, Limits<S>{S(-20), S(20)}));
      auto plant = made(DelayedPlant<S, up_to<Max>, Max>::make(made(realise<up_to<Max>>(m, T))));
      CHECK(plant.delay() == nk);
      const S ref = S(1);
      S y = plant.output();
      double max_u = 0, last_error = 0;
      bool finite = true;
      g_news = 0;
      Eigen::internal::set_is_malloc_allowed(false);
      g_armed = true;
      for (int k = 0; k < 4000; ++k) {
        const S u = ctl.step(ref, y);
        y = plant.step(u);
        finite = finite && std::isfinite(double(u)) && std::isfinite(double(y));
        max_u = std::max(max_u, std::abs(double(u)));
        last_error = double(ref) - double(y);
      }
      g_armed = false;
      Eigen::internal::set_is_malloc_allowed(true);
      CHECK(g_news == 0);
      CHECK(finite);
      CHECK(max_u <= 20.0);
      CHECK(std::abs(last_error) <= 0.02);
    }
  }
  CHECK(cases == static_cast<int>(shapes.size()) * 6);
}

TEMPLATE_TEST_CASE("realise_minimal: the Box-Jenkins case that append_input_delay over-realises",
                   "[model][realisation][minimal]", float, double) {
  using S = TestType;
  // nb = 2, nf = 2, nk = 2: G = (b0 z + b1) / (z (z² + f1 z + f2)), three states, not four.
  const auto b = made(Polynomial<S>::make({S(0.5), S(0.3)}));
  const auto f = made(Polynomial<S>::make({S(1), S(-1.2), S(0.5)}));
  const auto four = made(realise_with_delay_states<2, 2>(b, f, S(1e-3)));
  const auto three = made(realise_minimal<Max>(b, f, 2, S(1e-3)));
  CHECK(three.order() == 3);
  for (auto form : {CanonicalForm::observable, CanonicalForm::controllable})
    CHECK(made(realise_minimal<Max>(b, f, 2, S(1e-3), form)).order() == 3);
  // Same impulse response, step by step.
  auto p4 = made(DiscretePlant<S, 4>::make(four));
  auto p3 = made(DiscretePlant<S, up_to<Max>>::make(three));
  for (int k = 0; k < 30; ++k) {
    const S u = k == 0 ? S(1) : S(0);
    CHECK(p3.step(u) == Approx(p4.step(u)).margin(1e-6));
  }
  // The 4-state model is refused, and the refusal says which mode and what to do.
  const std::array<S, 4> four_poles{S(0.2), S(0.3), S(0.4), S(0.5)};
  auto L4 = place_observer_poles(four, four_poles);
  REQUIRE_FALSE(L4.ok());
  CHECK(L4.error().code == ErrorCode::rank_deficient);
  INFO(L4.error().what());
  CHECK(test::mentions(L4.error(), "is unobservable"));
  CHECK(test::mentions(L4.error(), "the pole z = 0 is cancelled by a zero at 0"));
  CHECK(test::mentions(L4.error(), "realise with realise_minimal"));
  CHECK(place_observer_poles(three, {0.2, 0.3, 0.4}).ok());
}

TEMPLATE_TEST_CASE("realise_minimal refuses what has no minimal realisation within Max",
                   "[model][realisation][minimal][errors]", float, double) {
  using S = TestType;
  const auto b = made(Polynomial<S>::make({S(0.5), S(0.3)}));
  const auto f = made(Polynomial<S>::make({S(1), S(-1.2), S(0.5)}));
  auto big = realise_minimal<4>(b, f, 5, S(1e-3));  // needs max(2, 5 + 2 − 1) = 6 states
  REQUIRE_FALSE(big.ok());
  CHECK(big.error().code == ErrorCode::size_mismatch);
  CHECK(test::mentions(big.error(), "needs 6 states"));
  CHECK(test::mentions(big.error(), "Max = 4"));
  const auto zero = made(Polynomial<S>::make({S(0), S(0)}));
  CHECK(realise_minimal<4>(zero, f, 1, S(1e-3)).error().code == ErrorCode::invalid_argument);
  CHECK(realise_minimal<4>(b, f, -1, S(1e-3)).error().code == ErrorCode::invalid_argument);
  const auto one = made(Polynomial<S>::make({S(2)}));
  const auto gain = realise_minimal<4>(one, Polynomial<S>{}, 0, S(1e-3));
  REQUIRE_FALSE(gain.ok());
  CHECK(test::mentions(gain.error(), "static gain"));
  // A pure delay of one sample is one state; q⁻³ (leading zeros) three.
  CHECK(made(realise_minimal<4>(one, Polynomial<S>{}, 1, S(1e-3))).order() == 1);
  CHECK(made(realise_minimal<4>(made(Polynomial<S>::make({S(0), S(0), S(1)})), Polynomial<S>{}, 1, S(1e-3))).order() ==
        3);
}
