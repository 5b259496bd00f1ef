#include <catch2/catch.hpp>

#include <limits>
#include <string>

#include "magctl/core/error.hpp"

using namespace magctl;

TEST_CASE("Message formats text, integers and reals without allocating", "[core][error]") {
  CHECK(std::string((Message{} << "n = " << 42).view()) == "n = 42");
  CHECK(std::string((Message{} << -7).view()) == "-7");
  CHECK(std::string((Message{} << 0.5).view()) == "0.5");
  CHECK(std::string((Message{} << 1.2872).view()) == "1.2872");
  CHECK(std::string((Message{} << -0.001).view()) == "-0.001");
  CHECK(std::string((Message{} << 2.0e14).view()) == "2e14");
  CHECK(std::string((Message{} << 1.23456789e-7).view()) == "1.23457e-7");
  CHECK(std::string((Message{} << 9.9999999e5).view()) == "1000000");
  CHECK(std::string((Message{} << 9.9999999e6).view()) == "1e7");
  CHECK(std::string((Message{} << 1.0 / 0.0).view()) == "inf");
  CHECK(std::string((Message{} << std::nan("")).view()) == "nan");
  // Subnormal doubles (10^-324 itself underflows: the formatter scales first).
  CHECK(std::string((Message{} << std::numeric_limits<double>::denorm_min()).view()) == "4.94066e-324");
  CHECK(std::string((Message{} << -2.5e-310).view()) == "-2.5e-310");
  CHECK(std::string((Message{} << std::numeric_limits<double>::max()).view()) == "1.79769e308");
}

TEST_CASE("Message formats long double as double, with bounds beyond double's range", "[core][error]") {
  CHECK(std::string((Message{} << 0.5L).view()) == "0.5");
  CHECK(std::string((Message{} << -1.2872L).view()) == "-1.2872");
  CHECK(std::string((Message{} << 0.0L).view()) == "0");
  CHECK(std::string((Message{} << std::numeric_limits<long double>::infinity()).view()) == "inf");
  CHECK(std::string((Message{} << -std::numeric_limits<long double>::infinity()).view()) == "-inf");
  CHECK(std::string((Message{} << std::numeric_limits<long double>::quiet_NaN()).view()) == "nan");
  CHECK(std::string((Message{}.append(3.14159265358979L, 3)).view()) == "3.14");
  if constexpr (std::numeric_limits<long double>::max_exponent > std::numeric_limits<double>::max_exponent) {
    // x86's 80-bit long double: 1e400 and 1e-400 have no double.
    CHECK(std::string((Message{} << 1e400L).view()) == ">1.79769e308");
    CHECK(std::string((Message{} << -1e400L).view()) == "<-1.79769e308");
    CHECK(std::string((Message{} << 1e-400L).view()) == "<4.94066e-324");
    CHECK(std::string((Message{} << -1e-400L).view()) == ">-4.94066e-324");
  }
}

TEST_CASE("Message truncates at its capacity and stays terminated", "[core][error]") {
  Message m;
  for (int i = 0; i < 100; ++i) m << "abcdef";
  CHECK(m.size() == Message::capacity);
  CHECK(m.c_str()[Message::capacity] == '\0');
}

TEST_CASE("Result carries a value or an error", "[core][error]") {
  Result<int> good = 3;
  REQUIRE(good.ok());
  CHECK(*good == 3);
  Result<int> bad = make_error(ErrorCode::invalid_argument, "gain kp = ", -1.5, " must be >= 0");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::invalid_argument);
  CHECK(std::string(bad.error().what()) == "gain kp = -1.5 must be >= 0");
  CHECK(to_string(ErrorCode::rank_deficient) == "rank deficient");
}

namespace {
Status check_positive(double x) {
  if (x <= 0) return make_error(ErrorCode::invalid_argument, "x = ", x, " must be > 0");
  return {};
}
Status check_both(double a, double b) {
  MAGCTL_TRY(check_positive(a));
  MAGCTL_TRY(check_positive(b));
  return {};
}
}  // namespace

TEST_CASE("MAGCTL_TRY propagates the first error", "[core][error]") {
  CHECK(check_both(1, 2).ok());
  auto r = check_both(1, -2);
  REQUIRE_FALSE(r.ok());
  CHECK(std::string(r.error().what()) == "x = -2 must be > 0");
}
