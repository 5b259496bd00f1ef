#pragma once
/// \file core/result.hpp
/// `Error{code, message}`, `make_error`, `Result<T>`, `Status` and `MAGCTL_TRY`: how
/// construction-time failures are returned (see core/error.hpp). Nothing here throws.
///
/// **Accessing the value of a failed `Result`** (`value()`, `*`, `->`) is a bug of the caller;
/// it aborts. Before aborting, a hosted build writes the error to stderr,
///
///     magctl: value() of a failed Result: invalid argument: Pid: kp = -1 must be >= 0
///
/// so that the bug names itself. `MAGCTL_REPORT_BAD_ACCESS` selects this: by default 1 on an
/// operating system (`__unix__`, `__APPLE__`, `_WIN32`) unless `MAGCTL_TERSE_ERRORS` is
/// defined, else 0 — a bare-metal image (examples/firmware) links no stdio and just aborts.
/// Define it to 0 or 1 to choose (the same in every translation unit of a program).

#include <cstdlib>
#include <optional>
#include <string_view>
#include <type_traits>
#include <utility>

#include "magctl/core/error_code.hpp"
#include "magctl/core/message.hpp"

#if !defined(MAGCTL_REPORT_BAD_ACCESS)
#if !defined(MAGCTL_TERSE_ERRORS) && (defined(__unix__) || defined(__APPLE__) || defined(_WIN32))
#define MAGCTL_REPORT_BAD_ACCESS 1
#else
#define MAGCTL_REPORT_BAD_ACCESS 0
#endif
#endif
#if MAGCTL_REPORT_BAD_ACCESS
#include <cstdio>
#endif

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
#if MAGCTL_REPORT_BAD_ACCESS
/// Writes `error` to stderr and aborts. Out of line and cold: `value()` stays a test and a call.
[[noreturn, gnu::cold, gnu::noinline]] inline void bad_result_access(const Error& error) noexcept {
  const auto put = [](std::string_view text) { (void)std::fwrite(text.data(), 1, text.size(), stderr); };
  put("magctl: value() of a failed Result: ");
  put(to_string(error.code));
  put(": ");
  put(error.what());
  put("\n");
  (void)std::fflush(stderr);
  std::abort();
}
#else
/// Aborts (no stdio: see the file comment).
[[noreturn]] inline void bad_result_access(const Error&) noexcept { std::abort(); }
#endif
}  // namespace detail

/// Either a value or an `Error`. Accessing the value of a failed result aborts (no exceptions;
/// a hosted build first prints the error, see the file comment): check `ok()` first.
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
    if (!ok()) detail::bad_result_access(error_);
    return *value_;
  }
  [[nodiscard]] const T& value() const& noexcept {
    if (!ok()) detail::bad_result_access(error_);
    return *value_;
  }
  [[nodiscard]] T&& value() && noexcept {
    if (!ok()) detail::bad_result_access(error_);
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
