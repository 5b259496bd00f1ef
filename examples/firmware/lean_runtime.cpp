// Three pieces of the C run-time replaced in the commissioned image (commissioned.cpp), each of
// which would pull in kilobytes the image never runs. Linked before the libraries, so the
// archive members they replace are not linked at all; firmware_commissioned_size measures what
// is left and firmware_commissioned_qemu_matches_host runs the code that uses them.
//
// - __aeabi_f2lz (float → int64, truncating; LearningController::derive rounds the period up to
//   an int64): libgcc's goes through software double (__aeabi_f2d, __aeabi_dmul, __aeabi_dsub,
//   __aeabi_d2uiz: ≈ 2.3 KB with the rest of libgcc's soft-float objects on a core whose FPU is
//   single precision). This one is exact: it shifts the significand.
// - __aeabi_l2f (int64 → float), in the same way: libgcc's shares an object with its software
//   float addition (≈ 0.5 KB). Rounded to nearest, ties to even, as libgcc's.
// - __kernel_rem_pio2f (newlib's Payne–Hanek reduction, with its 792-byte table of 2/π and
//   scalbnf: ≈ 2.7 KB): newlib's cosf/sinf call it only for |x| > 2^7 π/2 ≈ 201; below, they
//   reduce by Cody–Waite and are unchanged. LearningController::check evaluates cos(i θ) for
//   i ≤ QHalf, θ ≤ π, and the image tabulates sin over one period, so |x| ≤ 16 π here. A larger
//   argument ends the program with status 134 (startup.cpp's abort) instead of a wrong value.
#include <cstdint>
#include <cstdlib>

extern "C" {

// The run-time ABI's helpers take their arguments by the base procedure call standard (in core
// registers) also in a hard-float program.
[[gnu::pcs("aapcs")]] long long __aeabi_f2lz(float x) {
  const auto bits = __builtin_bit_cast(std::uint32_t, x);
  const bool negative = (bits >> 31) != 0;
  const int exponent = static_cast<int>((bits >> 23) & 0xFFu) - 127;  // x = 1.m · 2^exponent
  if (exponent < 0) return 0;                                         // |x| < 1, ±0, subnormals
  if (exponent >= 63) return negative ? INT64_MIN : INT64_MAX;        // beyond int64, ±inf, NaN: saturated
  const std::uint64_t significand = (bits & 0x7FFFFFu) | 0x800000u;
  const std::uint64_t magnitude = exponent >= 23 ? significand << (exponent - 23) : significand >> (23 - exponent);
  return negative ? -static_cast<long long>(magnitude) : static_cast<long long>(magnitude);
}

// int64 → float, rounded to nearest, ties to even (the guard divides by the period's length, an
// int64, once a period): libgcc's sits in one object with its software float addition (≈ 0.5 KB).
[[gnu::pcs("aapcs")]] float __aeabi_l2f(long long x) {
  if (x == 0) return 0.0f;
  const bool negative = x < 0;
  std::uint64_t m = negative ? 0 - static_cast<std::uint64_t>(x) : static_cast<std::uint64_t>(x);
  int exponent = 63 - __builtin_clzll(m);  // m = 1.f · 2^exponent
  if (exponent > 23) {                     // round away the low exponent − 23 bits
    const int drop = exponent - 23;
    const std::uint64_t rest = m & ((std::uint64_t{1} << drop) - 1), half = std::uint64_t{1} << (drop - 1);
    m >>= drop;
    if (rest > half || (rest == half && (m & 1u) != 0)) ++m;
    if (m == (std::uint64_t{1} << 24)) {  // rounded up to the next power of two
      m >>= 1;
      ++exponent;
    }
  } else {
    m <<= 23 - exponent;
  }
  const auto bits = (negative ? 0x80000000u : 0u) | (static_cast<std::uint32_t>(exponent + 127) << 23) |
                    (static_cast<std::uint32_t>(m) & 0x7FFFFFu);
  return __builtin_bit_cast(float, bits);
}

int __kernel_rem_pio2f(float*, float*, int, int, int, const std::int32_t*) { std::abort(); }

}  // extern "C"
