#pragma once
/// \file core/detail/number_format.hpp
/// The real-number formatters of `Message` (core/message.hpp): about `sig` significant
/// digits. Two implementations, chosen by `MAGCTL_TERSE_ERRORS` (see
/// core/error.hpp for what changes): the default formats in double with `std::log10`,
/// `std::pow` and `std::llround`; the terse one in float, with no libm call, no double
/// operation, kept out of line (GCC/Clang `noinline`): one copy each per program.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string_view>
#if !defined(MAGCTL_TERSE_ERRORS)
#include <cmath>
#else
#include <bit>
#endif

#include "magctl/core/message.hpp"

namespace magctl {

#if !defined(MAGCTL_TERSE_ERRORS)

/// Appends a real number with about `sig` significant digits ("1.234e-05", "inf", "nan").
inline Message& Message::append(double value, int sig) noexcept {
  if (std::isnan(value)) return append("nan");
  if (std::isinf(value)) return append(value < 0 ? "-inf" : "inf");
  if (value < 0) {
    append("-");
    value = -value;
  }
  if (value == 0.0) return append("0");
  int exponent = static_cast<int>(std::floor(std::log10(value)));
  // 10^exponent underflows below 1e-308 (subnormal values): scale by 1e300 first.
  double mantissa = exponent < -300 ? value * 1e300 / std::pow(10.0, exponent + 300) : value / std::pow(10.0, exponent);
  if (mantissa >= 10.0) {  // guard log10 rounding
    mantissa /= 10.0;
    ++exponent;
  }
  const bool plain = exponent >= -4 && exponent < sig;
  int decimals = plain ? sig - 1 - exponent : sig - 1;
  decimals = decimals < 0 ? 0 : (decimals > 15 ? 15 : decimals);
  unsigned long long scale = 1;
  for (int i = 0; i < decimals; ++i) scale *= 10;
  auto rounded = static_cast<unsigned long long>(std::llround((plain ? value : mantissa) * static_cast<double>(scale)));
  if (!plain && rounded >= 10 * scale) {  // 9.9999995 rounds up to 10.0
    rounded /= 10;
    ++exponent;
  }
  append(static_cast<long long>(rounded / scale));
  auto frac = rounded % scale;
  if (frac != 0) {
    char fd[16];
    for (int i = decimals - 1; i >= 0; --i) {
      fd[i] = static_cast<char>('0' + frac % 10);
      frac /= 10;
    }
    int len = decimals;
    while (len > 0 && fd[len - 1] == '0') --len;
    append(".");
    append(std::string_view(fd, static_cast<std::size_t>(len)));
  }
  if (!plain) {
    append("e");
    append(static_cast<long long>(exponent));
  }
  return *this;
}

inline Message& Message::append(float value, int sig) noexcept { return append(static_cast<double>(value), sig); }

#else  // MAGCTL_TERSE_ERRORS

/// Appends a real number with about `sig` significant digits (1 … 7), computed in float
/// without libm (MAGCTL_TERSE_ERRORS, see the file comment). A double is narrowed to float;
/// one beyond float's range is written as a bound (">3.40282e38", "<1.4013e-45").
[[gnu::noinline]] inline Message& Message::append(double value, int sig) noexcept {
  const auto bits = std::bit_cast<std::uint64_t>(value);
  const auto biased = static_cast<unsigned>(bits >> 52) & 0x7ffu;
  const bool negative = (bits >> 63) != 0;
  const bool nonzero = (bits << 1) != 0;
  if (biased != 0x7ffu && biased >= 1023u + 128u)  // finite and |value| >= 2^128
    return append(negative ? "<-" : ">").append(3.40282347e38f, sig);
  if (nonzero && biased < 1023u - 150u)  // 0 < |value| < 2^-150: would narrow to 0
    return append(negative ? ">-" : "<").append(1.40129846e-45f, sig);
  return append(static_cast<float>(value), sig);
}

/// Appends a real number with about `sig` significant digits (1 … 7) in float arithmetic.
[[gnu::noinline]] inline Message& Message::append(float value, int sig) noexcept {
  if (value != value) return append("nan");
  if (value < 0.0f) {
    append("-");
    value = -value;
  }
  if (value > 3.40282347e38f) return append("inf");
  if (value == 0.0f) return append("0");
  sig = sig < 1 ? 1 : (sig > 7 ? 7 : sig);
  // 10^k is exact in float for k <= 10, so each step below rounds once.
  constexpr float pow10[11] = {1e0f, 1e1f, 1e2f, 1e3f, 1e4f, 1e5f, 1e6f, 1e7f, 1e8f, 1e9f, 1e10f};
  int exponent = 0;
  while (value >= 1e10f) {
    value /= 1e10f;
    exponent += 10;
  }
  while (value < 1e-10f) {  // subnormals included: at most 4 times
    value *= 1e10f;
    exponent -= 10;
  }
  if (value >= 1.0f) {
    int k = 0;
    while (k < 10 && value >= pow10[k + 1]) ++k;
    value /= pow10[k];
    exponent += k;
  } else {
    int k = 1;
    while (k < 10 && value * pow10[k] < 1.0f) ++k;
    value *= pow10[k];
    exponent -= k;
  }
  if (value >= 10.0f) {  // rounding of the scaling reached 10
    value /= 10.0f;
    ++exponent;
  }
  const bool plain = exponent >= -4 && exponent < sig;
  std::uint32_t scale = 1;
  for (int i = 1; i < sig; ++i) scale *= 10;
  const float scaled = value * static_cast<float>(scale);  // < 10^7 < 2^24: integers are exact
  auto digits = static_cast<std::uint32_t>(scaled);
  if (scaled - static_cast<float>(digits) >= 0.5f) ++digits;
  if (digits >= 10 * scale) {  // 9.9999995 rounds up to 10.0
    digits /= 10;
    ++exponent;
  }
  char d[7];
  for (int i = sig - 1; i >= 0; --i) {
    d[i] = static_cast<char>('0' + digits % 10);
    digits /= 10;
  }
  int len = sig;  // significant digits without trailing zeros
  while (len > 1 && d[len - 1] == '0') --len;
  const auto put = [this](const char* from, int n) { append(std::string_view(from, static_cast<std::size_t>(n))); };
  if (!plain) {
    put(d, 1);
    if (len > 1) {
      append(".");
      put(d + 1, len - 1);
    }
    append("e");
    return append(static_cast<long long>(exponent));
  }
  if (exponent < 0) {
    append("0.");
    for (int i = 1; i < -exponent; ++i) append("0");
    put(d, len);
    return *this;
  }
  // exponent + 1 integer digits (zeros beyond the significant ones), then the fraction
  put(d, exponent + 1 < sig ? exponent + 1 : sig);
  for (int i = sig; i <= exponent; ++i) append("0");
  if (len > exponent + 1) {
    append(".");
    put(d + exponent + 1, len - exponent - 1);
  }
  return *this;
}

#endif

/// Narrows to double. A finite value that double cannot hold is written as a bound, as the terse
/// formatter writes a double beyond float: ">1.79769e308", "<4.94066e-324" (terse: clamped to
/// the largest or smallest double, which that formatter then writes as float's bound).
/// Comparisons only, no libm; where long double is double (Cortex-M) no bound is ever taken.
inline Message& Message::append(long double value, int sig) noexcept {
  double narrow = static_cast<double>(value);
  const bool finite = value - value == 0.0L;
  const bool negative = value < 0.0L;
  const bool overflow = finite && narrow - narrow != 0.0;      // rounded to ±inf
  const bool underflow = finite && value != 0.0L && narrow == 0.0;  // rounded to zero
#if !defined(MAGCTL_TERSE_ERRORS)
  if (overflow) return append(negative ? "<-" : ">").append(std::numeric_limits<double>::max(), sig);
  if (underflow) return append(negative ? ">-" : "<").append(std::numeric_limits<double>::denorm_min(), sig);
#else
  if (overflow) narrow = negative ? -std::numeric_limits<double>::max() : std::numeric_limits<double>::max();
  if (underflow) narrow = negative ? -std::numeric_limits<double>::denorm_min() : std::numeric_limits<double>::denorm_min();
#endif
  return append(narrow, sig);
}

}  // namespace magctl
