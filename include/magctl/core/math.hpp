#pragma once
/// \file core/math.hpp
/// Sign, saturation and finiteness: the small nonlinearities every control law uses.
///
/// All functions are `noexcept`, branch-light and allocation-free. Finiteness checks use
/// `std::isfinite`, which is why magctl must never be built with `-ffast-math`.

#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "magctl/core/types.hpp"

#if defined(__FAST_MATH__)
#error "magctl must not be compiled with -ffast-math: it removes every NaN/infinity guard"
#endif

namespace magctl {

/// sgn(x): −1, 0 or +1 (sgn(0) = 0, as in the sliding-mode literature).
template <Scalar S>
[[nodiscard]] constexpr S sign(S x) noexcept {
  return static_cast<S>((S(0) < x) - (x < S(0)));
}

/// Clamps `x` into [lo, hi]. Requires lo ≤ hi (validated where the limits are made).
template <Scalar S>
[[nodiscard]] constexpr S clamp(S x, S lo, S hi) noexcept {
  return x < lo ? lo : (hi < x ? hi : x);
}

/// The unit saturation sat(x) = clamp(x, −1, 1), the boundary-layer replacement for sgn.
template <Scalar S>
[[nodiscard]] constexpr S sat(S x) noexcept {
  return clamp(x, S(-1), S(1));
}

/// True if `x` is neither NaN nor infinite.
template <Scalar S>
[[nodiscard]] inline bool is_finite(S x) noexcept {
  return std::isfinite(x);
}

/// True if every coefficient of an Eigen expression is finite.
template <class Derived>
[[nodiscard]] inline bool is_finite(const Eigen::MatrixBase<Derived>& m) noexcept {
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m.coeff(i, j))) return false;
  return true;
}

namespace detail {

/// M x + b u (+ l y): the fixed-size affine maps of the per-sample paths, written as one
/// multiply-add per term so that every compiler contracts them to FMAs and inlines them (GCC
/// may call the general Eigen product assignment out of line; clang does not fuse across
/// Eigen's expression nodes). The result is computed into a new vector: x may alias it.
/// The result type keeps x's capacity (MaxRowsAtCompileTime): a run-time-size x (`up_to<Max>`)
/// gives an inline vector of the same capacity, never a heap one; a fixed x a fixed one.
template <class X>
using AffineResult = Eigen::Matrix<typename X::Scalar, X::RowsAtCompileTime, 1, Eigen::ColMajor,
                                   X::MaxRowsAtCompileTime, 1>;
template <class X>
[[gnu::always_inline]] inline void size_like(AffineResult<X>& out, const X& x) noexcept {
  if constexpr (X::RowsAtCompileTime == Eigen::Dynamic) {
    out.resize(x.size());
  } else {
    (void)out;
    (void)x;
  }
}
template <class M, class X, class B>
[[nodiscard, gnu::always_inline]] inline auto affine(const M& m, const X& x, const B& b,
                                                    typename X::Scalar u) noexcept {
  using S = typename X::Scalar;
  AffineResult<X> out;
  size_like<X>(out, x);
  for (Index i = 0; i < x.size(); ++i) {
    S acc = b.coeff(i) * u;
    for (Index j = 0; j < x.size(); ++j) acc = m.coeff(i, j) * x.coeff(j) + acc;
    out.coeffRef(i) = acc;
  }
  return out;
}
template <class M, class X, class B, class L>
[[nodiscard, gnu::always_inline]] inline auto affine(const M& m, const X& x, const B& b, typename X::Scalar u,
                                                    const L& l, typename X::Scalar y) noexcept {
  using S = typename X::Scalar;
  AffineResult<X> out;
  size_like<X>(out, x);
  for (Index i = 0; i < x.size(); ++i) {
    S acc = b.coeff(i) * u + l.coeff(i) * y;
    for (Index j = 0; j < x.size(); ++j) acc = m.coeff(i, j) * x.coeff(j) + acc;
    out.coeffRef(i) = acc;
  }
  return out;
}
/// k r − g·x with one multiply-add per term.
template <class G, class X>
[[nodiscard, gnu::always_inline]] inline typename X::Scalar scaled_minus_dot(typename X::Scalar k, typename X::Scalar r,
                                                                           const G& g, const X& x) noexcept {
  using S = typename X::Scalar;
  S acc = k * r;
  for (Index j = 0; j < x.size(); ++j) acc = acc - g.coeff(j) * x.coeff(j);
  return acc;
}

}  // namespace detail

/// Symmetric limits [lo, hi] with validation left to the factory that owns them.
template <Scalar S>
struct Limits {
  S lo = -std::numeric_limits<S>::infinity();
  S hi = std::numeric_limits<S>::infinity();

  [[nodiscard]] constexpr S apply(S x) const noexcept { return clamp(x, lo, hi); }
  [[nodiscard]] constexpr bool contains(S x) const noexcept { return lo <= x && x <= hi; }
  [[nodiscard]] constexpr bool valid() const noexcept { return !(hi < lo) && lo == lo && hi == hi; }
};

}  // namespace magctl
