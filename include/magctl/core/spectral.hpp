#pragma once
/// \file core/spectral.hpp
/// Heap-free polynomial stability (`schur_stable`) and spectral radius of small square
/// matrices (`spectral_radius_of`), for validation in factories that must also run in firmware
/// (Eigen's eigenvalue solvers instantiate blocked Householder code with dynamic temporaries,
/// which references malloc even for 2×2 inputs, and cost seconds to compile).
///
/// `schur_stable(a, ρ)`: every root of a[0] zⁿ + a[1] zⁿ⁻¹ + … + a[n] strictly inside
/// |z| < ρ, by the Schur–Cohn test in its step-down (Levinson) form: for the monic
/// polynomial scaled to p(ρ z)/(a[0] ρⁿ), with coefficients w[0] = 1, w[1], …, w[m],
///     k_m = w[m],  |k_m| < 1 required,  w'[i] = (w[i] − k_m w[m−i]) / (1 − k_m²), i = 1 … m−1,
/// down to m = 1 (Åström & Wittenmark, Computer-Controlled Systems, §3.3, the Schur–Cohn–Jury
/// test; the recursion is Levinson's step-down of reflection coefficients). O(n²), noexcept,
/// no heap.
///
/// `spectral_radius_of(A)`: the characteristic polynomial by the Faddeev–LeVerrier recursion
///     M₁ = I, c_{n−1} = −tr(A),  M_k = A M_{k−1} + c_{n−k+1} I,  c_{n−k} = −tr(A M_k)/k,
/// then `schur_stable` and bisection on ρ (Gantmacher, Theory of Matrices (1959) §IV.4 for the
/// recursion). Complexity O(n⁴ + 60 n²) for an n×n matrix; intended for n ≲ 8 (the recursion
/// loses accuracy for large, badly scaled matrices). noexcept, no heap.
///
/// Both analyse float input in double. With `MAGCTL_FLOAT_SPECTRAL` defined (opt-in, the same
/// way in every translation unit; for a firmware image on a core without a double FPU, so it
/// links no soft-float double arithmetic) float stays float: `schur_stable<float>` runs its
/// recursion in float, and float matrices of size 1×1 and 2×2 are analysed in float. The 2×2
/// result is then an upper bound, not an estimate: the closed form is evaluated with fused
/// multiply-adds (Kahan's determinant) and the rounding-error bound of the discriminant is
/// added before the square root, so the value is never below the true spectral radius, and a
/// stability check ρ < 1 stays conservative. The price: a repeated or nearly repeated
/// eigenvalue is over-estimated by up to ≈ √(4u(t²/4 + |det|)) (u = 2⁻²⁴; ≈ 7e−4 for
/// eigenvalues near 1), separated ones by a few u; an input whose t² or det overflows float
/// gives +inf. Larger float matrices are still analysed in double (bisection on a float
/// characteristic polynomial could not certify a margin); double input is unaffected.
/// (`MAGCTL_TERSE_ERRORS` changes only the formatting of errors, see core/error.hpp.)

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <type_traits>

#include <Eigen/Core>

#include "magctl/core/types.hpp"

namespace magctl {

namespace detail {

/// Coefficients c₀ … c_{n−1} of det(zI − A) = zⁿ + c_{n−1} zⁿ⁻¹ + … + c₀ (c_n = 1 implied).
template <Scalar S, int N>
[[nodiscard]] std::array<S, N + 1> characteristic_polynomial(const Mat<S, N, N>& a) noexcept {
  std::array<S, N + 1> c{};
  c[N] = S(1);
  Mat<S, N, N> m = Mat<S, N, N>::Identity();
  for (int k = 1; k <= N; ++k) {
    const Mat<S, N, N> am = a * m;
    c[N - k] = -am.trace() / S(k);
    m = am;
    m.diagonal().array() += c[N - k];
  }
  return c;
}

/// The working type of the spectral routines for input S (see the file comment).
template <Scalar S>
using SpectralWork =
#if defined(MAGCTL_FLOAT_SPECTRAL)
    S;
#else
    std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;
#endif

/// `schur_stable` with the capacity as a parameter: degree ≤ MaxDegree, a work array of
/// MaxDegree + 1 W on the stack. Input as `schur_stable`'s (checked here).
template <class W, std::size_t MaxDegree, Scalar S>
[[nodiscard]] bool schur_stable_upto(std::span<const S> a, S radius) noexcept {
  if (a.empty() || a.size() - 1 > MaxDegree) return false;
  const std::size_t n = a.size() - 1;
  const W lead = static_cast<W>(a[0]);
  const W r = static_cast<W>(radius);
  if (!(lead != W(0)) || !std::isfinite(lead) || !(r > W(0)) || !std::isfinite(r)) return false;
  std::array<W, MaxDegree + 1> w{};
  w[0] = W(1);
  for (std::size_t i = 1; i <= n; ++i) {
    w[i] = static_cast<W>(a[i]) / lead;
    if (!std::isfinite(w[i])) return false;
  }
  // p(ρ z)/ρⁿ: w[i] /= ρⁱ, one factor 1/ρ at a time, so an intermediate overflows only if the
  // scaled coefficient does (and then a root lies outside: |w[i]| ≤ C(n, i) inside).
  const W inv_r = W(1) / r;
  if (inv_r != W(1)) {
    for (std::size_t i = 1; i <= n; ++i)
      for (std::size_t j = i; j <= n; ++j) w[j] *= inv_r;
  }
  for (std::size_t m = n; m >= 1; --m) {
    const W k = w[m];
    if (!(std::abs(k) < W(1))) return false;  // also false for NaN (overflow above)
    const W inv_den = W(1) / ((W(1) - k) * (W(1) + k));
    for (std::size_t i = 1; 2 * i <= m; ++i) {  // symmetric pairs; i = m − i writes one value twice
      const W lo = w[i], hi = w[m - i];
      w[i] = (lo - k * hi) * inv_den;
      w[m - i] = (hi - k * lo) * inv_den;
    }
  }
  return true;
}

#if defined(MAGCTL_FLOAT_SPECTRAL)
/// Upper bound on the spectral radius of [a b; c d] in float arithmetic (MAGCTL_FLOAT_SPECTRAL;
/// see the file comment). With h = (a + d)/2, det = ad − bc and disc = h² − det, the
/// eigenvalues are h ± √disc. Computed h, det (Kahan's algorithm, error ≤ 2u|det|: Jeannerod,
/// Louvet & Muller, Math. Comp. 82, 2013) and disc (one fma) give
///     |disc − disc_exact| ≤ 2u h² + 2u |det| + u |disc| + O(u²) < slack
/// with slack = 4u (h² + |det|) + u |disc| + FLT_MIN (the last term covers underflow). Then
///     real pair:    ρ = |h| + √disc_exact ≤ |h| + √(max(disc, 0) + slack)
///     complex pair: ρ = √det_exact        ≤ √(max(det, 0) + slack)
/// and the larger of the two, times 1 + 8u for the roundings of |h|, the sum and the square
/// roots, bounds ρ whichever case holds. Entries whose products overflow give +inf.
[[nodiscard]] inline float spectral_radius_bound_2x2(float a, float b, float c, float d) noexcept {
  constexpr float u = 0x1p-24f;
  constexpr float tiny = 0x1p-126f;  // FLT_MIN
  const float h = (a + d) * 0.5f;
  const float w = b * c;
  const float det = std::fma(a, d, -w) + std::fma(-b, c, w);  // Kahan: ad − w plus (w − bc)
  const float disc = std::fma(h, h, -det);
  const float slack = 4.0f * u * (h * h + std::abs(det)) + u * std::abs(disc) + tiny;
  const float real_pair = std::abs(h) + std::sqrt(std::max(disc, 0.0f) + slack);
  const float complex_pair = std::sqrt(std::max(det, 0.0f) + slack);
  const float bound = std::max(real_pair, complex_pair) * (1.0f + 8.0f * u);
  // Finite entries give NaN only through overflow (inf − inf): no finite bound exists then.
  return bound == bound ? bound : std::numeric_limits<float>::infinity();
}
#endif

}  // namespace detail

/// Largest degree `schur_stable` accepts (its work array, 65 numbers, lives on the stack).
inline constexpr std::size_t schur_stable_max_degree = 64;

/// True if every root of a[0] zⁿ + a[1] zⁿ⁻¹ + … + a[n] (n = a.size() − 1) lies strictly
/// inside |z| < radius. For a polynomial in q⁻¹, a[0] + a[1] q⁻¹ + … + a[n] q⁻ⁿ (model/
/// polynomial.hpp's convention), these are the roots of zⁿ P(z⁻¹): stable for radius 1.
/// a[0] need not be 1 (the test divides by it). False when a is empty, n > 64
/// (`schur_stable_max_degree`), a[0] == 0 (the degree is not n), a coefficient is not finite,
/// or radius is not positive and finite; a constant (n = 0) has no roots: true.
/// O(n²) multiplications and n + 1 divisions, noexcept, no heap; float input is tested in
/// double unless MAGCTL_FLOAT_SPECTRAL. A root within rounding of the circle may go either way.
template <Scalar S>
[[nodiscard]] bool schur_stable(std::span<const S> a, S radius = S(1)) noexcept {
  return detail::schur_stable_upto<detail::SpectralWork<S>, schur_stable_max_degree>(a, radius);
}

/// max |λᵢ(A)|, heap-free (see the file comment), computed in double for float input
/// (unless MAGCTL_FLOAT_SPECTRAL: then 1×1 and 2×2 float matrices give an upper bound in float).
/// n ≤ 2 use the closed form; larger n bisect: relative accuracy ≈ 1e−12 for well-scaled
/// matrices with simple eigenvalues, while a repeated eigenvalue (a multiple root of the
/// characteristic polynomial) is resolved to ≈ 1e−6 only — enough for the stability checks
/// of factories, not for analysis. Non-finite input gives NaN.
template <Scalar S, int N>
[[nodiscard]] S spectral_radius_of(const Mat<S, N, N>& a_in) noexcept {
  // float inputs are analysed in double: a repeated eigenvalue is resolved to about √ε of the
  // working precision, and √ε(float) ≈ 3e−4 would blur a stability margin of 1e−3.
  using W = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;
  if (!a_in.allFinite()) return std::numeric_limits<S>::quiet_NaN();
#if defined(MAGCTL_FLOAT_SPECTRAL)
  if constexpr (std::is_same_v<S, float> && N == 1) {
    return std::abs(a_in(0, 0));
  } else if constexpr (std::is_same_v<S, float> && N == 2) {
    return detail::spectral_radius_bound_2x2(a_in(0, 0), a_in(0, 1), a_in(1, 0), a_in(1, 1));
  }
#endif
  const Mat<W, N, N> a = a_in.template cast<W>();
  if constexpr (N == 1) {
    return static_cast<S>(std::abs(a(0, 0)));
  } else if constexpr (N == 2) {
    // z² − t z + d: closed form (a double root is resolved to √ε of double, as by any method).
    const W t = a(0, 0) + a(1, 1), d = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
    const W disc = t * t / 4 - d;
    if (disc < W(0)) return static_cast<S>(std::sqrt(std::max(d, W(0))));
    const W root = std::sqrt(disc);
    return static_cast<S>(std::max(std::abs(t / 2 + root), std::abs(t / 2 - root)));
  }
  const auto c = detail::characteristic_polynomial<W, N>(a);
  W hi = W(0);
  for (int i = 0; i < N; ++i) hi = std::max(hi, std::abs(c[i]));
  hi = W(1) + hi;  // Cauchy's bound on every root
  if (!std::isfinite(hi)) return std::numeric_limits<S>::quiet_NaN();
  // descending coefficients for schur_stable: z^N + c_{N−1} z^{N−1} + … + c₀
  std::array<W, N + 1> desc{};
  for (int i = 0; i <= N; ++i) desc[static_cast<std::size_t>(i)] = c[static_cast<std::size_t>(N - i)];
  W lo = W(0);
  for (int it = 0; it < 200 && hi - lo > std::numeric_limits<W>::epsilon() * 4 * hi; ++it) {
    const W rho = (lo + hi) / 2;
    if (rho <= lo || rho >= hi) break;
    if (detail::schur_stable_upto<W, static_cast<std::size_t>(N)>(std::span<const W>(desc), rho)) hi = rho;
    else lo = rho;
  }
  return static_cast<S>(hi);
}

}  // namespace magctl
