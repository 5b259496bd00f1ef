#pragma once
/// \file model/detail/eigenvalues.hpp
/// Eigenvalues of a small real square matrix, for `poles(sys)`, `Polynomial::roots()` and the
/// ZOH inverse's check: range scaling, balancing, reduction to upper Hessenberg form by
/// Householder reflections, then the Francis double-shift QR iteration on the Hessenberg matrix.
///
///     range:      A ← 2⁻ᵉ A when max|aᵢⱼ| lies outside [smlnum, bignum], smlnum = √(min normal)/ε,
///                 bignum = 1/smlnum (LAPACK xGEEV's rule); the eigenvalues are multiplied back
///                 by 2ᵉ (exact). Without it the iteration's squares and products overflow for
///                 entries ≳ 1e154 (double) / 1e19 (float) and underflow for ≲ 1e-154 / 1e-19.
///     balance:    D⁻¹ A D, D a diagonal of powers of 2 (exact), rows and columns of similar norm
///     Hessenberg: Qᵀ A Q = H, Q = P₁ … P_{n−2},  P_k = I − v vᵀ/h  (Householder)
///     QR:         H ← Zᵀ H Z, Z from the double shift (the two eigenvalues of the trailing 2×2),
///                 with an exceptional shift every 10 steps; a subdiagonal that is
///                 negligible beside its diagonal neighbours splits the matrix (deflation)
///
/// Sources: Parlett & Reinsch, "Balancing a matrix for calculation of eigenvalues and
/// eigenvectors", Numer. Math. 13 (1969); Golub & Van Loan, *Matrix Computations*, 4th ed.,
/// §7.4–7.5 (Hessenberg reduction, Francis QR step); Wilkinson & Reinsch, *Handbook for
/// Automatic Computation II* (1971), procedure hqr; Anderson et al., *LAPACK Users' Guide*,
/// 3rd ed. (1999), dgeev (the range scaling). The same algorithm as LAPACK's dgeev
/// (eigenvalues only) and Eigen's RealSchur, written once per scalar type on a column-major
/// array, so that it compiles in a fraction of a second instead of instantiating Eigen's
/// solver per matrix size (≈ 8 s each with GCC at -O1). Backward stable: the computed
/// eigenvalues are exact for a matrix within a few ε‖A‖ of A. O(n³) (≈ 10 n³ flops), noexcept,
/// no heap: the caller provides the n×n array (overwritten) and the n-element outputs.

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "magctl/core/types.hpp"

namespace magctl::detail {

/// Eigenvalues of the n×n column-major matrix `a` (overwritten), into re[0..n) and im[0..n):
/// a complex pair is stored as two consecutive entries (im > 0 first). `is_hessenberg`: a is
/// already upper Hessenberg (a companion matrix), skip the reduction. False if the QR iteration
/// did not converge (60 steps for one eigenvalue, exceptional shifts every 10) or the input
/// is not finite — then re and im hold NaN — or an eigenvalue lies beyond the range of S
/// (|λ| > max, possible only for max|aᵢⱼ| within a factor n of it) — then it holds ±inf.
template <Scalar S>
[[nodiscard]] bool real_eigenvalues(S* a, Index n, bool is_hessenberg, S* re, S* im) noexcept {
  const auto at = [a, n](Index i, Index j) -> S& { return a[i + j * n]; };
  const S nan = std::numeric_limits<S>::quiet_NaN();
  for (Index k = 0; k < n; ++k) re[k] = im[k] = nan;
  S anrm = 0;
  for (Index k = 0; k < n * n; ++k) {
    if (!std::isfinite(a[k])) return false;
    anrm = std::max(anrm, std::abs(a[k]));
  }
  // Range scaling by a power of two (exact, except for entries that become subnormal, which
  // are below ε·max|aᵢⱼ| and so within the backward error anyway).
  const S smlnum = std::sqrt(std::numeric_limits<S>::min()) / std::numeric_limits<S>::epsilon();
  const S bignum = S(1) / smlnum;
  int range_exp = 0;
  if (anrm > S(0) && (anrm < smlnum || anrm > bignum)) {
    range_exp = std::ilogb(anrm);
    for (Index k = 0; k < n * n; ++k) a[k] = std::ldexp(a[k], -range_exp);
  }

  // Balancing (Parlett–Reinsch, radix 2: exact). Bounded sweeps: it converges in a few.
  for (int sweep = 0; sweep < 100; ++sweep) {
    bool done = true;
    for (Index i = 0; i < n; ++i) {
      S c = 0, r = 0;
      for (Index j = 0; j < n; ++j) {
        if (j == i) continue;
        c += std::abs(at(j, i));
        r += std::abs(at(i, j));
      }
      if (c == S(0) || r == S(0)) continue;
      S g = r / S(2), f = S(1);
      const S s = c + r;
      while (c < g && f < S(0x1p60)) {
        f *= S(2);
        c *= S(4);
      }
      g = r * S(2);
      while (c > g && f > S(0x1p-60)) {
        f /= S(2);
        c /= S(4);
      }
      if ((c + r) / f < S(0.95) * s) {
        done = false;
        for (Index j = 0; j < n; ++j) at(i, j) /= f;
        for (Index j = 0; j < n; ++j) at(j, i) *= f;
      }
    }
    if (done) break;
  }

  // Householder reduction to upper Hessenberg form; re[] is the workspace for v.
  if (!is_hessenberg) {
    S* v = re;
    for (Index k = 0; k + 2 < n; ++k) {
      S scale = 0;
      for (Index i = k + 1; i < n; ++i) scale += std::abs(at(i, k));
      if (scale == S(0)) continue;
      S h = 0;
      for (Index i = k + 1; i < n; ++i) {
        v[i] = at(i, k) / scale;
        h += v[i] * v[i];
      }
      S g = std::sqrt(h);
      if (v[k + 1] > S(0)) g = -g;
      h -= v[k + 1] * g;  // vᵀv / 2 once v[k+1] −= g
      v[k + 1] -= g;
      for (Index j = k + 1; j < n; ++j) {  // from the left: rows k+1 …, column k set below
        S f = 0;
        for (Index i = k + 1; i < n; ++i) f += v[i] * at(i, j);
        f /= h;
        for (Index i = k + 1; i < n; ++i) at(i, j) -= f * v[i];
      }
      for (Index i = 0; i < n; ++i) {  // from the right: columns k+1 …
        S f = 0;
        for (Index j = k + 1; j < n; ++j) f += at(i, j) * v[j];
        f /= h;
        for (Index j = k + 1; j < n; ++j) at(i, j) -= f * v[j];
      }
      at(k + 1, k) = scale * g;
      for (Index i = k + 2; i < n; ++i) at(i, k) = S(0);
    }
    for (Index k = 0; k < n; ++k) re[k] = nan;
  }

  // Francis double-shift QR on the Hessenberg matrix (Wilkinson & Reinsch's hqr).
  S norm = 0;
  for (Index i = 0; i < n; ++i)
    for (Index j = (i > 0 ? i - 1 : 0); j < n; ++j) norm += std::abs(at(i, j));
  Index nn = n - 1;
  S t = 0;  // accumulated exceptional shifts
  while (nn >= 0) {
    int its = 0;
    Index l;
    do {
      for (l = nn; l >= 1; --l) {  // a negligible subdiagonal splits off the block l … nn
        S s = std::abs(at(l - 1, l - 1)) + std::abs(at(l, l));
        if (s == S(0)) s = norm;
        if (std::abs(at(l, l - 1)) + s == s) {
          at(l, l - 1) = S(0);
          break;
        }
      }
      if (l < 0) l = 0;
      S x = at(nn, nn);
      if (l == nn) {  // one real eigenvalue
        re[nn] = x + t;
        im[nn] = S(0);
        --nn;
      } else {
        S y = at(nn - 1, nn - 1);
        S w = at(nn, nn - 1) * at(nn - 1, nn);
        if (l == nn - 1) {  // a 2×2 block: a real pair or a complex pair
          const S p = S(0.5) * (y - x);
          const S q = p * p + w;
          S z = std::sqrt(std::abs(q));
          x += t;
          if (q >= S(0)) {
            z = p + (p >= S(0) ? std::abs(z) : -std::abs(z));
            re[nn - 1] = re[nn] = x + z;
            if (z != S(0)) re[nn] = x - w / z;
            im[nn - 1] = im[nn] = S(0);
          } else {
            re[nn - 1] = re[nn] = x + p;
            im[nn - 1] = z;
            im[nn] = -z;
          }
          nn -= 2;
        } else {
          if (its == 60) {
            for (Index k = 0; k < n; ++k) re[k] = im[k] = nan;
            return false;
          }
          if (its % 10 == 0 && its > 0) {  // exceptional shift every 10 steps
            t += x;
            for (Index i = 0; i <= nn; ++i) at(i, i) -= x;
            const S s = std::abs(at(nn, nn - 1)) + std::abs(at(nn - 1, nn - 2));
            y = x = S(0.75) * s;
            w = S(-0.4375) * s * s;
          }
          ++its;
          Index m;
          S p = 0, q = 0, r = 0, z;
          for (m = nn - 2; m >= l; --m) {  // where the double-shift bulge can start
            z = at(m, m);
            r = x - z;
            const S s0 = y - z;
            p = (r * s0 - w) / at(m + 1, m) + at(m, m + 1);
            q = at(m + 1, m + 1) - z - r - s0;
            r = at(m + 2, m + 1);
            const S s = std::abs(p) + std::abs(q) + std::abs(r);
            p /= s;
            q /= s;
            r /= s;
            if (m == l) break;
            const S u = std::abs(at(m, m - 1)) * (std::abs(q) + std::abs(r));
            const S v = std::abs(p) * (std::abs(at(m - 1, m - 1)) + std::abs(z) + std::abs(at(m + 1, m + 1)));
            if (u + v == v) break;
          }
          for (Index i = m + 2; i <= nn; ++i) {
            at(i, i - 2) = S(0);
            if (i != m + 2) at(i, i - 3) = S(0);
          }
          for (Index k = m; k <= nn - 1; ++k) {  // chase the bulge
            if (k != m) {
              p = at(k, k - 1);
              q = at(k + 1, k - 1);
              r = (k != nn - 1) ? at(k + 2, k - 1) : S(0);
              x = std::abs(p) + std::abs(q) + std::abs(r);
              if (x != S(0)) {
                p /= x;
                q /= x;
                r /= x;
              }
            }
            S s = std::sqrt(p * p + q * q + r * r);
            if (p < S(0)) s = -s;
            if (s == S(0)) continue;
            if (k == m) {
              if (l != m) at(k, k - 1) = -at(k, k - 1);
            } else {
              at(k, k - 1) = -s * x;
            }
            p += s;
            x = p / s;
            y = q / s;
            z = r / s;
            q /= p;
            r /= p;
            for (Index j = k; j <= nn; ++j) {  // rows k, k+1, k+2
              p = at(k, j) + q * at(k + 1, j);
              if (k != nn - 1) {
                p += r * at(k + 2, j);
                at(k + 2, j) -= p * z;
              }
              at(k + 1, j) -= p * y;
              at(k, j) -= p * x;
            }
            const Index imax = nn < k + 3 ? nn : k + 3;
            for (Index i = l; i <= imax; ++i) {  // columns k, k+1, k+2
              p = x * at(i, k) + y * at(i, k + 1);
              if (k != nn - 1) {
                p += z * at(i, k + 2);
                at(i, k + 2) -= p * r;
              }
              at(i, k + 1) -= p * q;
              at(i, k) -= p;
            }
          }
        }
      }
    } while (l < nn - 1);
  }
  for (Index k = 0; k < n; ++k)
    if (!std::isfinite(re[k]) || !std::isfinite(im[k])) return false;
  if (range_exp != 0) {
    for (Index k = 0; k < n; ++k) {
      re[k] = std::ldexp(re[k], range_exp);
      im[k] = std::ldexp(im[k], range_exp);
    }
    for (Index k = 0; k < n; ++k)
      if (!std::isfinite(re[k]) || !std::isfinite(im[k])) return false;
  }
  return true;
}

}  // namespace magctl::detail
