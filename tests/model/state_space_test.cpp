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

#include "magctl/core/concepts.hpp"
#include "magctl/model/state_space.hpp"

using namespace magctl;

static_assert(Plant<DiscretePlant<float, 2>>);
static_assert(Plant<DiscretePlant<double, 3>>);

namespace {
template <class S>
DiscreteStateSpace<S, 2> example_model() {
  Mat<S, 2, 2> A;
  A << S(0.9), S(0.1), S(-0.2), S(0.7);
  Vec<S, 2> B(S(1), S(0.5));
  RowVec<S, 2> C(S(2), S(-1));
  Mat<S, 1, 1> D;
  D << S(0.25);
  return DiscreteStateSpace<S, 2>::make(A, B, C, D, S(0.001)).value();
}
}  // namespace

TEMPLATE_TEST_CASE("DiscreteStateSpace keeps what it was made with", "[model][state_space]", float, double) {
  using S = TestType;
  const auto sys = example_model<S>();
  CHECK(sys.A()(1, 0) == S(-0.2));
  CHECK(sys.B()(1, 0) == S(0.5));
  CHECK(sys.C()(0, 1) == S(-1));
  CHECK(sys.D()(0, 0) == S(0.25));
  CHECK(sys.sample_time() == S(0.001));
  STATIC_REQUIRE(DiscreteStateSpace<S, 2>::states == 2);
  STATIC_REQUIRE(DiscreteStateSpace<S, 2, 3, 4>::inputs == 3);
  STATIC_REQUIRE(DiscreteStateSpace<S, 2, 3, 4>::outputs == 4);
}

TEMPLATE_TEST_CASE("DiscreteStateSpace refuses bad input", "[model][state_space]", float, double) {
  using S = TestType;
  const auto good = example_model<S>();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  using Sys = DiscreteStateSpace<S, 2>;
  auto A = good.A();
  A(1, 1) = nan;
  auto r = Sys::make(A, good.B(), good.C(), good.D(), S(1));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
  CHECK(r.error().what().find("matrix A") != std::string_view::npos);
  auto B = good.B();
  B(0, 0) = inf;
  CHECK(Sys::make(good.A(), B, good.C(), good.D(), S(1)).error().code == ErrorCode::non_finite);
  auto C = good.C();
  C(0, 0) = -inf;
  CHECK(Sys::make(good.A(), good.B(), C, good.D(), S(1)).error().what().find("matrix C") != std::string_view::npos);
  auto D = good.D();
  D(0, 0) = nan;
  CHECK(Sys::make(good.A(), good.B(), good.C(), D, S(1)).error().what().find("matrix D") != std::string_view::npos);
  for (S t : {S(0), S(-1e-3)}) {
    auto e = Sys::make(good.A(), good.B(), good.C(), good.D(), t);
    REQUIRE_FALSE(e.ok());
    CHECK(e.error().code == ErrorCode::invalid_argument);
    CHECK(e.error().what().find("sample_time") != std::string_view::npos);
  }
  CHECK(Sys::make(good.A(), good.B(), good.C(), good.D(), nan).error().code == ErrorCode::non_finite);
  CHECK(Sys::make(good.A(), good.B(), good.C(), good.D(), inf).error().code == ErrorCode::non_finite);

  using CSys = ContinuousStateSpace<S, 2>;
  CHECK(CSys::make(good.A(), good.B(), good.C(), good.D()).ok());
  CHECK(CSys::make(A, good.B(), good.C(), good.D()).error().code == ErrorCode::non_finite);
  CHECK(CSys::make(good.A(), good.B(), good.C(), D).error().code == ErrorCode::non_finite);
}

TEMPLATE_TEST_CASE("DiscretePlant::step follows the state recursion", "[model][state_space]", float, double) {
  using S = TestType;
  const auto sys = example_model<S>();
  auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(1), S(-1))).value();
  // Output before any step: C x0 = 2·1 − 1·(−1) = 3.
  CHECK(plant.output() == Approx(3.0));
  // Closed form written out element by element.
  double x1 = 1, x2 = -1;
  const double u[] = {1.0, -0.5, 0.0, 2.0, 0.3, 0.0, 0.0, -1.0};
  for (double uk : u) {
    const double y = 2 * x1 - 1 * x2 + 0.25 * uk;
    const double n1 = 0.9 * x1 + 0.1 * x2 + 1.0 * uk;
    const double n2 = -0.2 * x1 + 0.7 * x2 + 0.5 * uk;
    x1 = n1;
    x2 = n2;
    const S yk = plant.step(static_cast<S>(uk));
    CHECK(yk == Approx(y).epsilon(1e-5));
    CHECK(plant.output() == yk);
    CHECK(plant.state()(0) == Approx(x1).epsilon(1e-5));
    CHECK(plant.state()(1) == Approx(x2).epsilon(1e-5));
  }
  plant.reset();
  CHECK(plant.state()(0) == S(1));
  CHECK(plant.state()(1) == S(-1));
  plant.reset(Vec<S, 2>::Zero());
  CHECK(plant.output() == S(0));
  CHECK(plant.step(S(4)) == Approx(1.0));  // only D u
  plant.reset();                            // the new x0 = 0 is kept
  CHECK(plant.state().isZero());
}

TEMPLATE_TEST_CASE("DiscretePlant refuses a non-finite initial state", "[model][state_space]", float, double) {
  using S = TestType;
  auto r = DiscretePlant<S, 2>::make(example_model<S>(), Vec<S, 2>(S(0), std::numeric_limits<S>::quiet_NaN()));
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
}

TEMPLATE_TEST_CASE("DiscretePlant::step is noexcept and heap-free", "[model][state_space]", float, double) {
  using S = TestType;
  auto plant = DiscretePlant<S, 2>::make(example_model<S>()).value();
  STATIC_REQUIRE(noexcept(plant.step(S(1))));
  g_eigen_assert_failures = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  S acc = 0;
  for (int k = 0; k < 100; ++k) acc += plant.step(S(k % 3));
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_eigen_assert_failures == 0);
  CHECK(is_finite(acc));
}

TEMPLATE_TEST_CASE("make takes any Eigen matrix, run-time sized included, and checks its size before copying",
                   "[model][state_space][errors][capacity]", float, double) {
  using S = TestType;
  using X = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  X A(2, 2), B(2, 1), C(1, 2), D(1, 1);
  A << S(0.5), S(0.1), S(0), S(0.3);
  B << S(1), S(0);
  C << S(1), S(2);
  D << S(0);
  g_eigen_assert_failures = 0;
  const auto sys = DiscreteStateSpace<S, 2>::make(A, B, C, D, S(0.01));
  REQUIRE(sys.ok());
  CHECK(sys->A()(0, 1) == S(0.1));
  CHECK(sys->C()(0, 1) == S(2));
  CHECK(sys->order() == 2);
  const auto named = [](const auto& r, const char* text) {
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::size_mismatch);
    INFO(r.error().what());
    CHECK(r.error().what().find(text) != std::string_view::npos);
  };
  named(DiscreteStateSpace<S, 2>::make(X::Zero(3, 3), B, C, D, S(0.01)), "matrix A is 3x3, expected 2x2");
  named(DiscreteStateSpace<S, 2>::make(A, X::Zero(3, 1), C, D, S(0.01)), "matrix B is 3x1, expected 2x1");
  named(DiscreteStateSpace<S, 2>::make(A, B, X::Zero(1, 3), D, S(0.01)), "matrix C is 1x3, expected 1x2");
  named(DiscreteStateSpace<S, 2>::make(A, B, C, X::Zero(2, 2), S(0.01)), "matrix D is 2x2, expected 1x1");
  named(ContinuousStateSpace<S, 2>::make(A, B, X::Zero(0, 0), D), "matrix C is 0x0, expected 1x2");
  // A capacity model takes its order from A, up to the capacity.
  const auto cap = DiscreteStateSpace<S, up_to<4>>::make(A, B, C, D, S(0.01));
  REQUIRE(cap.ok());
  CHECK(cap->order() == 2);
  named(DiscreteStateSpace<S, up_to<4>>::make(X::Zero(5, 5), X::Zero(5, 1), X::Zero(1, 5), D, S(0.01)),
        "expected an order between 1 and the capacity 4");
  named(DiscreteStateSpace<S, up_to<4>>::make(X::Zero(2, 3), B, C, D, S(0.01)), "expected square");
  named(DiscreteStateSpace<S, up_to<4>>::make(A, X::Zero(3, 1), C, D, S(0.01)), "matrix B is 3x1, expected 2x1");
  CHECK(g_eigen_assert_failures == 0);  // no Eigen size assertion fired: the sizes were checked first
}

TEMPLATE_TEST_CASE("A capacity plant (up_to<Max>) steps as the fixed-size plant, without the heap",
                   "[model][state_space][capacity]", float, double) {
  using S = TestType;
  Mat<S, 3, 3> A;
  A << S(0.9), S(0.1), S(0), S(0), S(0.5), S(0.2), S(0), S(0), S(0.3);
  const Mat<S, 3, 1> B(S(1), S(0.5), S(0.25));
  const Mat<S, 1, 3> C(S(1), S(-1), S(2));
  const Mat<S, 1, 1> D = Mat<S, 1, 1>::Constant(S(0.1));
  auto fixed = DiscretePlant<S, 3>::make(DiscreteStateSpace<S, 3>::make(A, B, C, D, S(1)).value()).value();
  const auto model = DiscreteStateSpace<S, up_to<6>>::make(A, B, C, D, S(1)).value();
  auto cap = DiscretePlant<S, up_to<6>>::make(model).value();
  CHECK(cap.state().size() == 3);
  CHECK(DiscretePlant<S, up_to<6>>::make(model, Vec<S, up_to<6>>::Zero(2)).error().code == ErrorCode::size_mismatch);
  g_eigen_assert_failures = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 50; ++k) {
    const S u = S(std::sin(0.3 * k));
    const S yf = fixed.step(u), yc = cap.step(u);
    CHECK(yc == Approx(yf).epsilon(std::is_same_v<S, float> ? 1e-5 : 1e-13).margin(1e-6));
  }
  cap.reset();
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_eigen_assert_failures == 0);
  CHECK(cap.state().isZero());
}
