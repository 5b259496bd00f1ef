#pragma once
/// \file model/detail/dense.hpp
/// Small dense kernels of the offline model code (analysis, discretisation), written once per
/// scalar type on column-major arrays instead of instantiating Eigen's blocked decompositions
/// per matrix size (FullPivLU, PartialPivLU, HouseholderQR + JacobiSVD cost 5–15 s each with
/// GCC at -O1, for 2×2 matrices as for 20×20). noexcept, no heap: callers pass the arrays.
///
/// | kernel                | what                                                  | source |
/// |-----------------------|-------------------------------------------------------|--------|
/// | `solve_full_pivot`    | A X = B by Gaussian elimination with complete pivoting; A's rank with Eigen's FullPivLU rule (pivots above n·ε·max pivot) | Golub & Van Loan §3.4.8 |
/// | `solve_partial_pivot` | A X = B by Gaussian elimination with row (partial) pivoting: keeps a triangular A triangular (no elimination, plain back substitution), where column exchanges would mix its columns | Golub & Van Loan §3.4.3 |
/// | `jacobi_singular_values` | one-sided (Hestenes) Jacobi: rotate column pairs until orthogonal; σ = column norms, largest first | Demmel & Veselić, SIAM J. Matrix Anal. Appl. 13 (1992) |
///
/// All are backward stable (partial pivoting in practice); the Jacobi singular values have high
/// relative accuracy.

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "magctl/core/types.hpp"

namespace magctl::detail {

/// The real type of a real or complex scalar.
template <class T>
struct RealOf {
  using type = T;
};
template <class T>
struct RealOf<std::complex<T>> {
  using type = T;
};

/// The precision the offline kernels compute in for a model of scalar S: at least double
/// (a float model is widened, and its results rounded once).
template <class S>
using WorkScalar = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;

/// Solves A X = B in place by LU with partial (row) pivoting: `a` (n×n, column-major,
/// overwritten by its factors), `b` (n×m, column-major, overwritten by X). Returns false when
/// a pivot is zero (then X has non-finite entries). For an upper triangular A no row is
/// exchanged and nothing is eliminated: X is A's back substitution, exact to rounding in each
/// entry however large the off-diagonal entries are. T: float, double, or std::complex of them.
template <class T>
[[nodiscard]] bool solve_partial_pivot(T* a, Index n, T* b, Index m) noexcept {
  using R = typename RealOf<T>::type;
  const auto A = [a, n](Index i, Index j) -> T& { return a[i + j * n]; };
  const auto B = [b, n](Index i, Index j) -> T& { return b[i + j * n]; };
  bool nonsingular = true;
  for (Index k = 0; k < n; ++k) {
    Index pi = k;
    R best = std::abs(A(k, k));
    for (Index i = k + 1; i < n; ++i)
      if (std::abs(A(i, k)) > best) {
        best = std::abs(A(i, k));
        pi = i;
      }
    if (pi != k) {
      for (Index j = 0; j < n; ++j) std::swap(A(k, j), A(pi, j));
      for (Index j = 0; j < m; ++j) std::swap(B(k, j), B(pi, j));
    }
    if (!(best > R(0))) {
      nonsingular = false;
      continue;
    }
    const T pivot = A(k, k);
    for (Index i = k + 1; i < n; ++i) {
      if (A(i, k) == T(0)) continue;
      const T f = A(i, k) / pivot;
      A(i, k) = f;
      for (Index j = k + 1; j < n; ++j) A(i, j) -= f * A(k, j);
      for (Index j = 0; j < m; ++j) B(i, j) -= f * B(k, j);
    }
  }
  for (Index j = 0; j < m; ++j)
    for (Index k = n - 1; k >= 0; --k) {
      T s = B(k, j);
      for (Index i = k + 1; i < n; ++i) s -= A(k, i) * B(i, j);
      B(k, j) = s / A(k, k);
    }
  return nonsingular;
}

/// Solves A X = B in place: `a` (n×n, column-major, overwritten by its LU factors), `b` (n×m,
/// column-major, overwritten by X), `col_perm` n indices of workspace. Returns true if A is
/// invertible by Eigen's FullPivLU rule: every pivot above n·ε times the largest. A singular A
/// still gives an X (non-finite entries where a pivot is zero). T: float, double, or
/// std::complex of them.
template <class T>
[[nodiscard]] bool solve_full_pivot(T* a, Index n, T* b, Index m, Index* col_perm) noexcept {
  using R = typename RealOf<T>::type;
  const auto A = [a, n](Index i, Index j) -> T& { return a[i + j * n]; };
  const auto B = [b, n](Index i, Index j) -> T& { return b[i + j * n]; };
  for (Index j = 0; j < n; ++j) col_perm[j] = j;
  for (Index k = 0; k < n; ++k) {
    Index pi = k, pj = k;
    R best = -1;
    for (Index j = k; j < n; ++j)
      for (Index i = k; i < n; ++i) {
        const R v = std::abs(A(i, j));
        if (v > best) {
          best = v;
          pi = i;
          pj = j;
        }
      }
    if (pi != k) {
      for (Index j = 0; j < n; ++j) std::swap(A(k, j), A(pi, j));
      for (Index j = 0; j < m; ++j) std::swap(B(k, j), B(pi, j));
    }
    if (pj != k) {
      for (Index i = 0; i < n; ++i) std::swap(A(i, k), A(i, pj));
      std::swap(col_perm[k], col_perm[pj]);
    }
    const T pivot = A(k, k);
    for (Index i = k + 1; i < n; ++i) {
      const T f = A(i, k) / pivot;
      A(i, k) = f;
      for (Index j = k + 1; j < n; ++j) A(i, j) -= f * A(k, j);
      for (Index j = 0; j < m; ++j) B(i, j) -= f * B(k, j);
    }
  }
  R max_pivot = 0;
  for (Index k = 0; k < n; ++k) max_pivot = std::max(max_pivot, R(std::abs(A(k, k))));
  bool invertible = true;
  for (Index k = 0; k < n; ++k)
    if (!(std::abs(A(k, k)) > static_cast<R>(n) * std::numeric_limits<R>::epsilon() * max_pivot)) invertible = false;
  // Back substitution (U Y = L⁻¹ P B), then undo the column permutation: X[perm[k]] = Y[k].
  for (Index j = 0; j < m; ++j) {
    for (Index k = n - 1; k >= 0; --k) {
      T s = B(k, j);
      for (Index i = k + 1; i < n; ++i) s -= A(k, i) * B(i, j);
      B(k, j) = s / A(k, k);
    }
  }
  for (Index k = 0; k < n; ++k) {  // apply the inverse permutation by cycles, in place
    while (col_perm[k] != k) {
      const Index t = col_perm[k];
      for (Index j = 0; j < m; ++j) std::swap(B(k, j), B(t, j));
      std::swap(col_perm[k], col_perm[t]);
    }
  }
  return invertible;
}

/// Singular values of the m×n column-major `a` (m ≥ n, overwritten), largest first, into
/// sv[0..n). One-sided Jacobi, at most 60 sweeps (it converges quadratically, in ≈ 6–10).
template <class S>
void jacobi_singular_values(S* a, Index m, Index n, S* sv) noexcept {
  const auto A = [a, m](Index i, Index j) -> S& { return a[i + j * m]; };
  S scale = 0;  // work on a / max|a| so that the column sums of squares cannot overflow
  bool finite = true;
  for (Index k = 0; k < m * n; ++k) {
    finite = finite && std::isfinite(a[k]);
    scale = std::max(scale, std::abs(a[k]));
  }
  if (!finite || scale == S(0)) {  // NaN for non-finite input, 0 for the zero matrix
    for (Index j = 0; j < n; ++j) sv[j] = finite ? S(0) : std::numeric_limits<S>::quiet_NaN();
    return;
  }
  for (Index k = 0; k < m * n; ++k) a[k] /= scale;
  const S eps = std::numeric_limits<S>::epsilon();
  for (int sweep = 0; sweep < 60; ++sweep) {
    bool rotated = false;
    for (Index p = 0; p + 1 < n; ++p)
      for (Index q = p + 1; q < n; ++q) {
        S alpha = 0, beta = 0, gamma = 0;
        for (Index i = 0; i < m; ++i) {
          alpha += A(i, p) * A(i, p);
          beta += A(i, q) * A(i, q);
          gamma += A(i, p) * A(i, q);
        }
        if (!(std::abs(gamma) > eps * std::sqrt(alpha * beta))) continue;
        rotated = true;
        const S zeta = (beta - alpha) / (S(2) * gamma);
        const S t = (zeta >= S(0) ? S(1) : S(-1)) / (std::abs(zeta) + std::sqrt(S(1) + zeta * zeta));
        const S c = S(1) / std::sqrt(S(1) + t * t), s = c * t;
        for (Index i = 0; i < m; ++i) {
          const S x = A(i, p), y = A(i, q);
          A(i, p) = c * x - s * y;
          A(i, q) = s * x + c * y;
        }
      }
    if (!rotated) break;
  }
  for (Index j = 0; j < n; ++j) {
    S ss = 0;
    for (Index i = 0; i < m; ++i) ss += A(i, j) * A(i, j);
    sv[j] = std::sqrt(ss) * scale;
  }
  for (Index j = 1; j < n; ++j)  // insertion sort, largest first (n is small)
    for (Index k = j; k > 0 && sv[k] > sv[k - 1]; --k) std::swap(sv[k], sv[k - 1]);
}

}  // namespace magctl::detail
