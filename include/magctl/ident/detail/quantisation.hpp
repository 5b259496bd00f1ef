#pragma once
/// \file ident/detail/quantisation.hpp
/// The quantisation noise floor of a recorded signal that was printed in decimal (a CSV with
/// 6 significant digits, or with 2 decimals): the variance of the rounding error that no
/// model can explain, used by the convergence test of ident/pem.hpp.
///
/// Resolution. Each finite x ≠ 0 is the decimal r·10^(e − d + 1) with e = ⌊log10 |x|⌋ and d
/// its number of significant digits; d(x) is the smallest d ≤ `decimal_max_digits` with
/// |x·10^(d−1−e) − round(·)| ≤ 10⁻³ (a value read back from d printed digits is within a few
/// ulp of such a number; a value that is not decimal passes by chance with probability 2·10⁻³
/// per digit tried). Over the record, D = max d(x) is the printed precision and
/// K = max (d(x) − 1 − e(x)) the finest decimal place, so
///
///     Δ(x) = max(10^(e(x) − D + 1), 10^(−K))
///
/// covers both formats (%.6g: relative steps; %.2f: a fixed step 0.01). A sample needing more
/// than `decimal_max_digits` digits means the record was not printed in decimal: the floor is
/// then 0 (double rounding, ≈ 10⁻³² relative, is nobody's concern).
///
/// Variance. Rounding to a step Δ leaves an error uniform on [−Δ/2, Δ/2] when the signal
/// moves across many steps between samples — variance Δ²/12 (Widrow & Kollár, Quantization
/// Noise, 2008, ch. 4 — Sheppard's correction) — and white; the record's floor is the mean of
/// Δ(x(t))²/12. Through a model the two floors reach the prediction error as
///
///     V_q = σ_y² ‖∇ᵈ D A / C‖² + σ_u² ‖∇ᵈ D B / (C F)‖²
///
/// (ε = (D/C)(A ∇ᵈy − B/F ∇ᵈu − μ); ‖H‖² the energy of H's impulse response, computed over
/// its first min(N, 4096) samples). O(N) per signal, allocation O(4096) for the energies.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <vector>

#include "magctl/core/types.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::ident::detail {

/// More significant digits than this: not a decimal print (file comment).
inline constexpr int decimal_max_digits = 12;

/// Mean Δ²/12 of the decimal rounding of `x` (file comment); 0 if x is not decimal.
[[nodiscard]] inline double decimal_quantisation_variance(std::span<const double> x) noexcept {
  int digits = 1;          // D
  int finest = -400;       // K
  bool decimal = true;
  for (const double v : x) {
    if (!std::isfinite(v) || v == 0.0) continue;
    const int e = static_cast<int>(std::floor(std::log10(std::abs(v))));
    int d = 1;
    for (; d <= decimal_max_digits; ++d) {
      const double r = v * std::pow(10.0, double(d - 1 - e));
      if (std::abs(r - std::nearbyint(r)) <= 1e-3) break;
    }
    if (d > decimal_max_digits) {
      decimal = false;
      break;
    }
    digits = std::max(digits, d);
    finest = std::max(finest, d - 1 - e);
  }
  if (!decimal || finest == -400) return 0.0;
  const double fixed_step = std::pow(10.0, double(-finest));
  double acc = 0.0;
  std::size_t count = 0;
  for (const double v : x) {
    if (!std::isfinite(v)) continue;
    double step = fixed_step;
    if (v != 0.0) {
      const int e = static_cast<int>(std::floor(std::log10(std::abs(v))));
      step = std::max(step, std::pow(10.0, double(e - digits + 1)));
    }
    acc += step * step / 12.0;
    ++count;
  }
  return count > 0 ? acc / double(count) : 0.0;
}

/// Σ h(t)² of h = num/den · (∇ᵈ δ) over its first `length` samples (∇ᵈ of `diff`).
template <Scalar T>
[[nodiscard]] T impulse_energy(const Polynomial<T>& num, const Polynomial<T>& den, const Polynomial<T>& num2,
                               const Polynomial<T>& den2, int diff, std::size_t length) {
  std::vector<T> a(length, T(0)), b(length, T(0));
  const auto del = differencing<T>(diff);
  if (!del.ok()) return T(0);
  const Polynomial<T>& nabla = del.value();
  for (Index k = 0; k < nabla.size() && std::size_t(k) < length; ++k) a[std::size_t(k)] = nabla[k];
  if (!filter(num, den, std::span<const T>(a), std::span<T>(b)).ok()) return T(0);
  if (!filter(num2, den2, std::span<const T>(b), std::span<T>(a)).ok()) return T(0);
  T s = T(0);
  for (const T v : a) s += v * v;
  return s;
}

/// V_q of the file comment for the model m (its A, B, C, D, F), differencing order `diff`
/// and the two floors.
template <Scalar T>
[[nodiscard]] T prediction_error_floor(const PolyModel<T>& m, int diff, T var_y, T var_u, Index samples) {
  if (!(var_y > T(0)) && !(var_u > T(0))) return T(0);
  const std::size_t length = static_cast<std::size_t>(std::clamp<Index>(samples, 1, 4096));
  const Polynomial<T> one;
  const T hy = impulse_energy<T>(m.d, m.c, m.a, one, diff, length);
  const T hu = impulse_energy<T>(m.d, m.c, m.b, m.f, diff, length);
  return var_y * hy + var_u * hu;
}

}  // namespace magctl::ident::detail
