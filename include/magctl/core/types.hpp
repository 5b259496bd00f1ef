#pragma once
/// \file core/types.hpp
/// The scalar concept and the Eigen aliases every layer spells its types with.
///
/// A dimension is either a compile-time size N ≥ 1 or a *capacity*: `up_to<Max>` (stored as
/// the negative number −Max) is a run-time size between 0 and Max, held inline (Eigen's
/// MaxRows/MaxCols), never on the heap. `Vec<S, N>`, `Mat<S, R, C>` and `RowVec<S, N>` map
///
/// | dimension      | Eigen type (rows shown; columns alike)                      |
/// |----------------|-------------------------------------------------------------|
/// | N ≥ 1          | `Matrix<S, N, …>`, exactly the fixed-size type              |
/// | up_to<Max>     | `Matrix<S, Dynamic, …, Options, Max, …>`: size set at run time |
///
/// so a component templated on `int N` is the fixed-size one for N ≥ 1 (the same type, the
/// same code) and a run-time-order one for N = up_to<Max>. Code that needs N as a number asks
/// `is_capacity<N>` and `capacity<N>` (the maximum), and the object for its run-time size.
/// (Eigen's `Dynamic` is −1, i.e. `up_to<1>` here: these aliases never make a heap matrix.)
/// `VecMax`/`MatMax` are the older spelling of the same capacity types.

#include <concepts>
#include <cstddef>

#include <Eigen/Core>

namespace magctl {

/// Real scalar types magctl computes in: `float` (what a Cortex-M4F has in hardware) and `double`.
template <class S>
concept Scalar = std::floating_point<S>;

using Index = Eigen::Index;

/// A run-time size of at most Max (Max ≥ 1), as a dimension of `Vec`, `Mat`, `RowVec` and of
/// the components templated on a state dimension: `DiscreteStateSpace<S, up_to<8>>`.
template <int Max>
  requires(Max >= 1)
inline constexpr int up_to = -Max;

/// True if the dimension N is a capacity (`up_to<Max>`), false for a compile-time size.
template <int N>
inline constexpr bool is_capacity = N < 0;

/// The largest size a dimension holds: N itself, or Max for `up_to<Max>`.
template <int N>
inline constexpr int capacity = N < 0 ? -N : N;

namespace detail {
/// The Eigen compile-time size of a magctl dimension.
template <int N>
inline constexpr int eigen_size = N < 0 ? Eigen::Dynamic : N;
/// Eigen's default storage order for an R×C matrix, judged on the capacities (what its
/// static checks look at): row-major for a single row, column-major otherwise.
template <int R, int C>
inline constexpr int eigen_options = (capacity<R> == 1 && capacity<C> != 1) ? Eigen::RowMajor : Eigen::ColMajor;
}  // namespace detail

template <Scalar S, int R, int C>
using Mat = Eigen::Matrix<S, detail::eigen_size<R>, detail::eigen_size<C>, detail::eigen_options<R, C>, capacity<R>,
                          capacity<C>>;

template <Scalar S, int N>
using Vec = Mat<S, N, 1>;

template <Scalar S, int N>
using RowVec = Mat<S, 1, N>;

/// A column vector of runtime length at most `Max`, stored inline (never on the heap).
template <Scalar S, int Max>
using VecMax = Eigen::Matrix<S, Eigen::Dynamic, 1, Eigen::ColMajor, Max, 1>;

/// A matrix of runtime size at most `MaxR`×`MaxC`, stored inline (never on the heap).
template <Scalar S, int MaxR, int MaxC>
using MatMax = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxR, MaxC>;

/// A zero vector of dimension N and run-time size n (n is ignored for a fixed N).
template <Scalar S, int N>
[[nodiscard]] inline Vec<S, N> zero_vector(Index n) noexcept {
  if constexpr (is_capacity<N>) {
    return Vec<S, N>::Zero(n);
  } else {
    (void)n;
    return Vec<S, N>::Zero();
  }
}

/// A zero R×C matrix of run-time size rows×cols (ignored for fixed dimensions).
template <Scalar S, int R, int C>
[[nodiscard]] inline Mat<S, R, C> zero_matrix(Index rows, Index cols) noexcept {
  if constexpr (is_capacity<R> || is_capacity<C>) {
    return Mat<S, R, C>::Zero(rows, cols);
  } else {
    (void)rows;
    (void)cols;
    return Mat<S, R, C>::Zero();
  }
}

}  // namespace magctl
