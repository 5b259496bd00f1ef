#pragma once
/// \file core/result.hpp
/// `Error{code, message}`, `make_error`, `Result<T>`, `Status` and `MAGCTL_TRY`: how
/// construction-time failures are returned (see core/error.hpp). Nothing here throws.

#include <cstdlib>
#include <optional>
#include <string_view>
#include <type_traits>
#include <utility>

#include "magctl/core/error_code.hpp"
#include "magctl/core/message.hpp"

namespace magctl {

/// What went wrong and where: `code` for programs, `message` for people.
struct Error {
  ErrorCode code = ErrorCode::invalid_argument;
  Message message;

  [[nodiscard]] std::string_view what() const noexcept { return message.view(); }
};

/// Makes an error whose message is the concatenation of `parts` (strings and numbers).
template <class... Parts>
[[nodiscard]] Error make_error(ErrorCode code, const Parts&... parts) noexcept {
  Error e{code, {}};
  (e.message << ... << parts);
  return e;
}

namespace detail {
[[noreturn]] inline void bad_result_access() noexcept { std::abort(); }
}  // namespace detail

/// Either a value or an `Error`. Accessing the value of a failed result aborts (no exceptions):
/// check `ok()` first.
template <class T>
class [[nodiscard]] Result {
 public:
  using value_type = T;

  Result(T value) noexcept(std::is_nothrow_move_constructible_v<T>)  // NOLINT: implicit by design
      : value_(std::move(value)) {}
  Result(Error error) noexcept : error_(std::move(error)) {}  // NOLINT: implicit by design

  [[nodiscard]] bool ok() const noexcept { return value_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }

  [[nodiscard]] T& value() & noexcept {
    if (!ok()) detail::bad_result_access();
    return *value_;
  }
  [[nodiscard]] const T& value() const& noexcept {
    if (!ok()) detail::bad_result_access();
    return *value_;
  }
  [[nodiscard]] T&& value() && noexcept {
    if (!ok()) detail::bad_result_access();
    return std::move(*value_);
  }
  T* operator->() noexcept { return &value(); }
  const T* operator->() const noexcept { return &value(); }
  T& operator*() & noexcept { return value(); }
  const T& operator*() const& noexcept { return value(); }

  /// The error; meaningful only when `!ok()`.
  [[nodiscard]] const Error& error() const noexcept { return error_; }

 private:
  std::optional<T> value_;
  Error error_{};
};

/// Success or an `Error`, for operations that produce no value.
template <>
class [[nodiscard]] Result<void> {
 public:
  Result() noexcept = default;
  Result(Error error) noexcept : failed_(true), error_(std::move(error)) {}  // NOLINT

  [[nodiscard]] bool ok() const noexcept { return !failed_; }
  explicit operator bool() const noexcept { return ok(); }
  [[nodiscard]] const Error& error() const noexcept { return error_; }

 private:
  bool failed_ = false;
  Error error_{};
};

using Status = Result<void>;

}  // namespace magctl

/// Returns the error of a failed `Result`-valued expression from the enclosing function.
#define MAGCTL_TRY(expr)                              \
  do {                                                \
    if (auto magctl_try_r_ = (expr); !magctl_try_r_.ok()) \
      return magctl_try_r_.error();                   \
  } while (false)
