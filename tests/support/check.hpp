#pragma once
// Helpers shared by the test files: one definition each, included as "support/check.hpp".

#include <string_view>
#include <type_traits>
#include <utility>

#include <catch2/catch.hpp>

#include "magctl/core/error.hpp"

namespace magctl::test {

/// True if the error's message contains `what` (a parameter name, a rule, a number).
[[nodiscard]] inline bool mentions(const Error& e, std::string_view what) {
  return e.what().find(what) != std::string_view::npos;
}

/// The value of a Result that must hold one; otherwise the test fails showing the error's message.
template <class T>
[[nodiscard]] T made(Result<T> r) {
  INFO(r.error().what());
  REQUIRE(r.ok());
  return std::move(r).value();
}

/// Approx(x) to a few ulp of S: relative and absolute 2e-5 in float, 1e-12 in double.
template <class S>
[[nodiscard]] Approx near(S x) {
  return Approx(x).epsilon(std::is_same_v<S, float> ? 2e-5 : 1e-12).margin(std::is_same_v<S, float> ? 2e-5 : 1e-12);
}

/// A tolerance by scalar type: `dbl` for double, `flt` for float (rounding is 2^29 times coarser).
template <class S>
[[nodiscard]] constexpr S tol(double dbl, double flt) {
  return S(std::is_same_v<S, float> ? flt : dbl);
}

/// Calls `f(std::integral_constant<decltype(V), V>{})` for each V of `Values`, in order: a
/// loop over design-time choices that are template parameters (surface orders, observer
/// forms). In `f`, `decltype(v)::value` is the constant.
template <auto... Values, class F>
void for_each_constant(F&& f) {
  (f(std::integral_constant<decltype(Values), Values>{}), ...);
}

/// Calls `f(std::type_identity<T>{})` for each T of `Types`, in order (switching functions,
/// layers, ...). In `f`, `typename decltype(t)::type` is the type.
template <class... Types, class F>
void for_each_type(F&& f) {
  (f(std::type_identity<Types>{}), ...);
}

}  // namespace magctl::test
