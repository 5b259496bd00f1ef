#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "magctl/ident/data.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::ident;
using magctl::test::mentions;

namespace {
template <class S>
std::vector<S> ramp(std::size_t n) {
  std::vector<S> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<S>(0.5 * static_cast<double>(i % 17) - 3.0);
  return v;
}
}  // namespace

TEMPLATE_TEST_CASE("check_signals accepts clean data of the same length", "[ident][data]", float, double) {
  using S = TestType;
  const auto u = ramp<S>(100), y = ramp<S>(100);
  CHECK(check_signals<S>(u, y, 100, "test").ok());
  CHECK(check_signals<S>(u, y, 0, "test").ok());
}

TEMPLATE_TEST_CASE("check_signals refuses different lengths, naming both", "[ident][data]", float, double) {
  using S = TestType;
  const auto u = ramp<S>(100), y = ramp<S>(99);
  const auto st = check_signals<S>(u, y, 10, "fit_arx");
  REQUIRE_FALSE(st.ok());
  CHECK(st.error().code == ErrorCode::size_mismatch);
  CHECK(mentions(st.error(), "fit_arx"));
  CHECK(mentions(st.error(), "100"));
  CHECK(mentions(st.error(), "99"));
}

TEMPLATE_TEST_CASE("check_signals refuses too few samples, naming the minimum", "[ident][data]", float, double) {
  using S = TestType;
  const auto u = ramp<S>(12), y = ramp<S>(12);
  CHECK(check_signals<S>(u, y, 12, "w").ok());  // exactly the minimum is enough
  const auto st = check_signals<S>(u, y, 13, "w");
  REQUIRE_FALSE(st.ok());
  CHECK(st.error().code == ErrorCode::insufficient_data);
  CHECK(mentions(st.error(), "12 samples"));
  CHECK(mentions(st.error(), "13"));
}

TEMPLATE_TEST_CASE("check_signals names the signal and the index of a non-finite sample", "[ident][data]", float,
                   double) {
  using S = TestType;
  // Indices on both sides of the 4096-sample blocks of the vectorised scan.
  for (std::size_t k : {std::size_t(0), std::size_t(17), std::size_t(4095), std::size_t(4096), std::size_t(9999)}) {
    auto u = ramp<S>(10000), y = ramp<S>(10000);
    u[k] = std::numeric_limits<S>::quiet_NaN();
    auto st = check_signals<S>(u, y, 10, "fit_fir");
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().code == ErrorCode::non_finite);
    CHECK(mentions(st.error(), "u[" + std::to_string(k) + "]"));
    CHECK(mentions(st.error(), "nan"));

    u[k] = S(1);
    y[k] = -std::numeric_limits<S>::infinity();
    st = check_signals<S>(u, y, 10, "fit_fir");
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().code == ErrorCode::non_finite);
    CHECK(mentions(st.error(), "y[" + std::to_string(k) + "]"));
    CHECK(mentions(st.error(), "-inf"));
  }
}

TEMPLATE_TEST_CASE("The first of several bad samples is the one reported", "[ident][data]", float, double) {
  using S = TestType;
  auto u = ramp<S>(50), y = ramp<S>(50);
  u[30] = std::numeric_limits<S>::infinity();
  u[8] = std::numeric_limits<S>::quiet_NaN();
  const auto st = check_signals<S>(u, y, 10, "x");
  REQUIRE_FALSE(st.ok());
  CHECK(mentions(st.error(), "u[8]"));
}

TEMPLATE_TEST_CASE("A constant input is refused as non-exciting", "[ident][data]", float, double) {
  using S = TestType;
  std::vector<S> u(1000, S(1.5));
  auto st = check_excitation<S>(u, "fit_arx");
  REQUIRE_FALSE(st.ok());
  CHECK(st.error().code == ErrorCode::rank_deficient);
  CHECK(mentions(st.error(), "constant"));
  CHECK(mentions(st.error(), "1.5"));

  std::vector<S> zeros(10, S(0));
  CHECK(check_excitation<S>(zeros, "x").error().code == ErrorCode::rank_deficient);
  CHECK(is_constant<S>(std::span<const S>{}));

  // One sample that differs by far more than rounding makes it exciting (a step).
  u[999] = S(2.5);
  CHECK(check_excitation<S>(u, "x").ok());
  // A difference of one ulp is rounding, not excitation.
  std::vector<S> nearly(100, S(1));
  nearly[50] = std::nextafter(S(1), S(2));
  CHECK(is_constant<S>(nearly));
}
