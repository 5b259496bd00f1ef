#pragma once
/// \file core/message.hpp
/// `Message`: the fixed-capacity text of an error. Appending strings, integers and reals (the
/// real formatters are in core/detail/number_format.hpp; in double by default, in float with
/// `MAGCTL_TERSE_ERRORS`, see core/error.hpp); never allocates, truncates past the capacity.

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <type_traits>

namespace magctl {

/// A fixed-capacity, always NUL-terminated text buffer with just enough formatting for error
/// messages. Appending past the capacity truncates; it never allocates.
class Message {
 public:
  static constexpr std::size_t capacity = 240;

  constexpr Message() noexcept = default;
  constexpr Message(std::string_view text) noexcept { append(text); }  // NOLINT: implicit by design

  constexpr Message& append(std::string_view text) noexcept {
    for (char ch : text) {
      if (size_ >= capacity) break;
      buf_[size_++] = ch;
    }
    buf_[size_] = '\0';
    return *this;
  }

#if !defined(MAGCTL_TERSE_ERRORS)
  /// Appends an integer in decimal.
  constexpr Message& append(long long value) noexcept {
    char digits[24];
    int n = 0;
    unsigned long long mag = value < 0 ? 0ull - static_cast<unsigned long long>(value)
                                       : static_cast<unsigned long long>(value);
    do {
      digits[n++] = static_cast<char>('0' + mag % 10);
      mag /= 10;
    } while (mag != 0);
    if (value < 0) append("-");
    while (n > 0) {
      const char ch[1] = {digits[--n]};
      append(std::string_view(ch, 1));
    }
    return *this;
  }

  /// Appends a real number with about `sig` significant digits ("1.234e-05", "inf", "nan"),
  /// in double (core/detail/number_format.hpp).
  Message& append(double value, int sig = 6) noexcept;
  Message& append(float value, int sig = 6) noexcept;
  /// As `double`; a finite value beyond double's range is written as a bound (">1.79769e308").
  Message& append(long double value, int sig = 6) noexcept;
#else
  /// As the default, with 32-bit divisions only (a 64-bit division would link libgcc's
  /// __udivmoddi4 on 32-bit cores): the magnitude is divided by 10 in 32- and 16-bit steps.
  /// Kept out of line (GCC/Clang), like the real formatters: one copy per program.
  [[gnu::noinline]] constexpr Message& append(long long value) noexcept {
    char digits[24];
    int n = 0;
    const unsigned long long mag = value < 0 ? 0ull - static_cast<unsigned long long>(value)
                                             : static_cast<unsigned long long>(value);
    auto hi = static_cast<std::uint32_t>(mag >> 32);
    auto lo = static_cast<std::uint32_t>(mag);
    do {
      std::uint32_t r = hi % 10;
      hi /= 10;
      std::uint32_t x = (r << 16) | (lo >> 16);  // < 10 * 2^16
      const std::uint32_t q1 = x / 10;
      r = x % 10;
      x = (r << 16) | (lo & 0xFFFFu);
      lo = (q1 << 16) | (x / 10);
      digits[n++] = static_cast<char>('0' + x % 10);
    } while (hi != 0 || lo != 0);
    if (value < 0) append("-");
    while (n > 0) {
      const char ch[1] = {digits[--n]};
      append(std::string_view(ch, 1));
    }
    return *this;
  }

  /// Appends a real number with about `sig` significant digits (1 … 7), computed in float
  /// without libm, out of line (core/detail/number_format.hpp). A double is narrowed to float;
  /// one beyond float's range is written as a bound (">3.40282e38", "<1.4013e-45").
  Message& append(double value, int sig = 6) noexcept;
  Message& append(float value, int sig = 6) noexcept;
  /// Narrowed to double first (then to float, as a double is).
  Message& append(long double value, int sig = 6) noexcept;
#endif

  template <class I>
    requires(std::is_integral_v<I> && !std::is_same_v<I, bool> && !std::is_same_v<I, char>)
  constexpr Message& append(I value) noexcept {
    return append(static_cast<long long>(value));
  }

  /// Stream-like chaining: `Message{} << "k = " << k`.
  template <class T>
  Message& operator<<(const T& value) noexcept {
    if constexpr (std::is_convertible_v<const T&, std::string_view>) {
      return append(std::string_view(value));
    } else {
      return append(value);
    }
  }

  [[nodiscard]] constexpr std::string_view view() const noexcept { return {buf_, size_}; }
  [[nodiscard]] constexpr const char* c_str() const noexcept { return buf_; }
  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }

 private:
  char buf_[capacity + 1] = {};
  std::size_t size_ = 0;
};

}  // namespace magctl

#include "magctl/core/detail/number_format.hpp"
