#pragma once
// Helpers shared by the test files: one definition each, included as "support/check.hpp".

#include <string_view>

#include "magctl/core/error.hpp"

namespace magctl::test {

/// True if the error's message contains `what` (a parameter name, a rule, a number).
[[nodiscard]] inline bool mentions(const Error& e, std::string_view what) {
  return e.what().find(what) != std::string_view::npos;
}

}  // namespace magctl::test
