// Result<T> and Status (core/result.hpp). What happens on accessing the value of a failed
// Result (an abort, with the error on stderr in a hosted build) is checked by the probe
// tests/core/bad_result_access.cpp, run by ctest (core_result_*): a Catch2 v2 test cannot die.
#include <catch2/catch.hpp>

#include <string>
#include <utility>

#include "magctl/core/error.hpp"

using namespace magctl;

#if defined(__unix__) || defined(__APPLE__) || defined(_WIN32)
static_assert(MAGCTL_REPORT_BAD_ACCESS == 1, "a hosted build reports a bad access on stderr");
#endif

namespace {
// Move-only, counts moves: value() && must move, value() & must not.
struct Token {
  int id = 0;
  int moves = 0;
  explicit Token(int i) noexcept : id(i) {}
  Token(Token&& o) noexcept : id(o.id), moves(o.moves + 1) {}
  Token& operator=(Token&& o) noexcept {
    id = o.id;
    moves = o.moves + 1;
    return *this;
  }
  Token(const Token&) = delete;
  Token& operator=(const Token&) = delete;
};

Result<Token> make_token(int id) noexcept {
  if (id < 0) return make_error(ErrorCode::invalid_argument, "Token: id = ", id, " must be >= 0");
  return Token(id);
}
}  // namespace

TEST_CASE("Result: value(), * and -> reach the one stored value", "[core][result]") {
  auto r = make_token(7);
  REQUIRE(r.ok());
  REQUIRE(static_cast<bool>(r));
  CHECK(r.value().id == 7);
  CHECK((*r).id == 7);
  CHECK(r->id == 7);
  r->id = 8;  // a reference, not a copy
  CHECK(r.value().id == 8);
  CHECK(&r.value() == &*r);
  CHECK(&*r == r.operator->());
  const auto& cr = r;
  CHECK(&cr.value() == &r.value());
  CHECK(cr->id == 8);
  const int moves_in = r->moves;
  Token t = std::move(r).value();  // the rvalue overload moves out once
  CHECK(t.id == 8);
  CHECK(t.moves == moves_in + 1);
}

TEST_CASE("Result: a failed result holds the error and no value", "[core][result]") {
  const auto r = make_token(-3);
  CHECK_FALSE(r.ok());
  CHECK_FALSE(static_cast<bool>(r));
  CHECK(r.error().code == ErrorCode::invalid_argument);
  CHECK(std::string(r.error().what()) == "Token: id = -3 must be >= 0");
  CHECK(to_string(r.error().code) == "invalid argument");
}

TEST_CASE("Status: success or an error", "[core][result]") {
  const Status good;
  CHECK(good.ok());
  const Status bad = make_error(ErrorCode::unstable, "rho = ", 1.25);
  CHECK_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::unstable);
  CHECK(std::string(bad.error().what()) == "rho = 1.25");
}
