#pragma once
/// \file model/analysis.hpp
/// Poles, stability, controllability and observability, static and frequency gain of
/// state-space models.
///
/// | function                       | discrete (period T)              | continuous              |
/// |--------------------------------|----------------------------------|-------------------------|
/// | `poles(sys)`                   | eig(A)                           | eig(A)                  |
/// | `is_stable(sys, margin)`       | every \|z\| < 1 − margin         | every Re s < −margin    |
/// | `stability(sys, margin)`       | the same as a `Result<bool>`: an Error when the poles cannot be computed |
/// | `controllability_matrix(sys)`  | [B AB … Aⁿ⁻¹B]  (n × n·M)        | same                    |
/// | `observability_matrix(sys)`    | [C; CA; …; CAⁿ⁻¹]  (n·P × n)     | same                    |
/// | `rank_report(matrix)`          | numerical rank, σ_max/σ_min (one-sided Jacobi SVD); Error for a non-finite entry |
/// | `dc_gain(sys)`                 | C (I − A)⁻¹ B + D                | −C A⁻¹ B + D            |
/// | `frequency_response(sys, f)`   | C (zI − A)⁻¹ B + D, z = e^{jωT}  | same at s = jω          |
/// | `magnitude(sys, f)`, `phase(sys, f)` | \|G\|, arg G (rad) of a SISO model               |
/// | accepted f (Hz)                | 0 ≤ f ≤ 1/(2T) (Nyquist)         | f ≥ 0                   |
///
/// ω = 2π f with f in Hz. SISO models (M = P = 1) get scalars (S, std::complex<S>) from
/// `dc_gain` and `frequency_response`; MIMO models get P×M matrices. Every frequency response
/// returns a `Result`: a frequency outside the accepted range (the rule of
/// model/detail/frequency.hpp, shared with `TransferFunction::frequency_response`) or a pole
/// on the evaluated point is an Error, not a NaN or an aliased answer.
/// Sources: Kailath, *Linear Systems* (1980), §2.2–2.3 (rank tests); Franklin, Powell &
/// Workman, *Digital Control of Dynamic Systems*, §4.4 (discrete frequency response) and §8.2
/// (observability); Golub & Van Loan, *Matrix Computations*, §2.5 / §5.5 (numerical rank).
///
/// The rank report's tolerance is Eigen/LAPACK's default, max(rows, cols)·ε·σ_max unless given;
/// the condition number is σ_max/σ_min over min(rows, cols) singular values (∞ when σ_min = 0).
/// Every function takes a model of fixed order N or of run-time order n ≤ Max (N = `up_to<Max>`,
/// core/types.hpp, e.g. from `realise_minimal<Max>`): the results then have the run-time sizes
/// (n poles, an n × n·M controllability matrix) held inline with the capacity's storage.
/// Everything here is O(n³), noexcept and heap-free for both (a fixed N is the same code as
/// before capacities existed; a true `Eigen::Dynamic` matrix given to `rank_report` is copied
/// once onto the heap). The decompositions are
/// the kernels of model/detail/eigenvalues.hpp (poles) and model/detail/dense.hpp (complete-
/// pivoting LU for the gains, one-sided Jacobi for the singular values), compiled once per
/// scalar type rather than once per matrix size as Eigen's solvers would be.

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <type_traits>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/detail/dense.hpp"
#include "magctl/model/detail/eigenvalues.hpp"
#include "magctl/model/detail/frequency.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

/// Numerical rank and 2-norm condition number of a matrix.
template <Scalar S>
struct RankReport {
  int rank = 0;
  S condition_number = std::numeric_limits<S>::infinity();
  /// Full rank: rank equals min(rows, cols).
  bool full_rank = false;
};

namespace detail {

/// Singular values of `m`, largest first (one-sided Jacobi on the tall orientation,
/// model/detail/dense.hpp). Heap-free for fixed sizes and for run-time sizes with a capacity
/// (finite MaxRows/MaxCols, as `Mat<S, up_to<Max>, …>`); a true dynamic matrix is copied once.
template <class Derived>
[[nodiscard]] auto singular_values(const Eigen::MatrixBase<Derived>& m) noexcept {
  using S = typename Derived::Scalar;
  constexpr int R = Derived::RowsAtCompileTime;
  constexpr int C = Derived::ColsAtCompileTime;
  constexpr int MaxR = Derived::MaxRowsAtCompileTime;
  constexpr int MaxC = Derived::MaxColsAtCompileTime;
  if constexpr ((R == Eigen::Dynamic || C == Eigen::Dynamic) && MaxR != Eigen::Dynamic && MaxC != Eigen::Dynamic) {
    // The tall orientation has at most max(MaxR, MaxC) rows and min(MaxR, MaxC) columns.
    constexpr int MaxTall = MaxR > MaxC ? MaxR : MaxC;
    constexpr int MaxK = MaxR < MaxC ? MaxR : MaxC;
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxTall, MaxK> tall;
    if (m.rows() >= m.cols()) {
      tall = m;
    } else {
      tall = m.transpose();
    }
    Eigen::Matrix<S, Eigen::Dynamic, 1, Eigen::ColMajor, MaxK, 1> sv(tall.cols());
    jacobi_singular_values(tall.data(), tall.rows(), tall.cols(), sv.data());
    return sv;
  } else if constexpr (R == Eigen::Dynamic || C == Eigen::Dynamic) {
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> tall;
    if (m.rows() >= m.cols()) {
      tall = m;
    } else {
      tall = m.transpose();
    }
    Eigen::Matrix<S, Eigen::Dynamic, 1> sv(tall.cols());
    jacobi_singular_values(tall.data(), tall.rows(), tall.cols(), sv.data());
    return sv;
  } else {
    constexpr int K = R < C ? R : C;
    Eigen::Matrix<S, (R > C ? R : C), K> tall;
    if constexpr (R >= C) {
      tall = m;
    } else {
      tall = m.transpose();
    }
    Eigen::Matrix<S, K, 1> sv;
    jacobi_singular_values(tall.data(), tall.rows(), K, sv.data());
    return sv;
  }
}

/// A complex R×C matrix in magctl dimensions (a size, or a capacity `up_to<Max>`) with the
/// storage order of `Mat`: for fixed sizes exactly `Eigen::Matrix<std::complex<S>, R, C>`.
/// (`Mat` itself is for real scalars.)
template <Scalar S, int R, int C>
using ComplexMat = Eigen::Matrix<std::complex<S>, eigen_size<R>, eigen_size<C>, eigen_options<R, C>, capacity<R>,
                                 capacity<C>>;

}  // namespace detail

namespace detail {

/// The rank report of a finite matrix (see `rank_report`).
template <class Derived>
[[nodiscard]] RankReport<typename Derived::Scalar> rank_of_finite(const Eigen::MatrixBase<Derived>& m,
                                                                  typename Derived::Scalar tolerance) noexcept {
  using S = typename Derived::Scalar;
  const auto sv = singular_values(m);
  RankReport<S> r;
  const Index k = sv.size();
  if (k == 0) return r;
  const S smax = sv(0);
  const S smin = sv(k - 1);
  const S tol = tolerance >= S(0) ? tolerance
                                  : static_cast<S>(std::max(m.rows(), m.cols())) * std::numeric_limits<S>::epsilon() * smax;
  for (Index i = 0; i < k; ++i)
    if (sv(i) > tol) ++r.rank;
  r.condition_number = smin > S(0) ? smax / smin : std::numeric_limits<S>::infinity();
  r.full_rank = r.rank == static_cast<int>(k);
  return r;
}

/// The eigenvalues of a model's A in the work precision W (at least double), into re/im
/// (capacity entries, the first sys.order() used). False as `real_eigenvalues`: NaN entries
/// when the iteration did not converge, ±inf when an eigenvalue overflows W.
template <class Sys, class W>
[[nodiscard]] bool model_eigenvalues(const Sys& sys, std::array<W, capacity<Sys::states>>& re,
                                     std::array<W, capacity<Sys::states>>& im) noexcept {
  constexpr int N = Sys::states;
  Mat<W, N, N> a = sys.A().template cast<W>();  // n×n, contiguous column-major (a capacity's inline storage too)
  return real_eigenvalues(a.data(), sys.order(), /*is_hessenberg=*/false, re.data(), im.data());
}

/// Why the eigenvalues of A could not be had, as an Error from `who`.
template <class W, std::size_t Max>
[[nodiscard]] Error eigenvalue_error(const char* who, const std::array<W, Max>& re, const std::array<W, Max>& im,
                                     Index n) noexcept {
  for (Index i = 0; i < n; ++i)
    if (std::isnan(re[static_cast<std::size_t>(i)]) || std::isnan(im[static_cast<std::size_t>(i)]))
      return make_error(ErrorCode::not_converged, who,
                        ": the QR iteration for the eigenvalues of A did not converge (60 steps per eigenvalue)");
  return make_error(ErrorCode::non_finite, who, ": an eigenvalue of A overflows double (|lambda| > ",
                    std::numeric_limits<W>::max(), "; A's largest entries are that large, to within a factor n)");
}

}  // namespace detail

/// Rank (singular values above `tolerance`, default max(rows, cols)·ε·σ_max) and
/// condition number σ_max/σ_min of `m`, from its singular values. Heap-free for fixed sizes.
/// Error `non_finite`, naming the first such entry (row, column), for a NaN or infinite entry.
template <class Derived>
[[nodiscard]] Result<RankReport<typename Derived::Scalar>> rank_report(
    const Eigen::MatrixBase<Derived>& m, typename Derived::Scalar tolerance = typename Derived::Scalar(-1)) noexcept {
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j)))
        return make_error(ErrorCode::non_finite, "rank_report: entry (", i, ", ", j, ") = ", m(i, j),
                          " is not finite: no singular values");
  return detail::rank_of_finite(m, tolerance);
}

/// Eigenvalues of A: the poles of a state-space model (z-plane or s-plane), by range scaling,
/// balancing, Hessenberg reduction and the Francis QR iteration (model/detail/eigenvalues.hpp),
/// in at least double precision (a float model's A is widened, its poles rounded once). A
/// complex pair is two consecutive entries; NaN entries if the iteration failed, ±inf for an
/// eigenvalue beyond the range of S (`stability` tells these apart). `sys.order()` entries (a
/// run-time count for a capacity model).
template <class Sys>
  requires requires(const Sys& s) { s.A(); s.order(); typename Sys::scalar_type; }
[[nodiscard]] detail::ComplexMat<typename Sys::scalar_type, Sys::states, 1> poles(const Sys& sys) noexcept {
  using S = typename Sys::scalar_type;
  using W = detail::WorkScalar<S>;
  constexpr int N = Sys::states;
  const Index n = sys.order();
  std::array<W, capacity<N>> re{}, im{};
  (void)detail::model_eigenvalues(sys, re, im);
  detail::ComplexMat<S, N, 1> p;
  p.resize(n);  // a no-op for a fixed N (a size argument to a fixed 1×1 constructor is a value)
  for (Index i = 0; i < n; ++i)
    p[i] = std::complex<S>(static_cast<S>(re[static_cast<std::size_t>(i)]), static_cast<S>(im[static_cast<std::size_t>(i)]));
  return p;
}

/// Every pole strictly inside the circle |z| < 1 − margin, judged in at least double precision;
/// Error `invalid_argument` for a margin that is not finite or not < 1, `not_converged` /
/// `non_finite` when the eigenvalues cannot be computed (never a verdict then).
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<bool> stability(const DiscreteStateSpace<S, N, M, P>& sys, S margin = S(0)) noexcept {
  using W = detail::WorkScalar<S>;
  if (!is_finite(margin) || !(margin < S(1)))
    return make_error(ErrorCode::invalid_argument, "stability: margin = ", margin,
                      " must be finite and < 1 (the radius 1 - margin must be > 0)");
  std::array<W, capacity<N>> re{}, im{};
  if (!detail::model_eigenvalues(sys, re, im)) return detail::eigenvalue_error("stability", re, im, sys.order());
  const W radius = W(1) - W(margin);
  for (Index i = 0; i < sys.order(); ++i)
    if (!(std::hypot(re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]) < radius)) return false;
  return true;
}

/// Every pole strictly left of Re s = −margin, judged in at least double precision; Error
/// `invalid_argument` for a margin that is not finite, `not_converged` / `non_finite` when the
/// eigenvalues cannot be computed.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<bool> stability(const ContinuousStateSpace<S, N, M, P>& sys, S margin = S(0)) noexcept {
  using W = detail::WorkScalar<S>;
  if (!is_finite(margin)) return make_error(ErrorCode::invalid_argument, "stability: margin = ", margin, " must be finite");
  std::array<W, capacity<N>> re{}, im{};
  if (!detail::model_eigenvalues(sys, re, im)) return detail::eigenvalue_error("stability", re, im, sys.order());
  for (Index i = 0; i < sys.order(); ++i)
    if (!(re[static_cast<std::size_t>(i)] < -W(margin))) return false;
  return true;
}

/// Every pole strictly inside the circle |z| < 1 − margin (`stability` as a bool: false also
/// when it is an Error — use `stability` to tell "unstable" from "cannot be judged").
template <Scalar S, int N, int M, int P>
[[nodiscard]] bool is_stable(const DiscreteStateSpace<S, N, M, P>& sys, S margin = S(0)) noexcept {
  const auto r = stability(sys, margin);
  return r.ok() && *r;
}

/// Every pole strictly left of Re s = −margin (`stability` as a bool, false also on an Error).
template <Scalar S, int N, int M, int P>
[[nodiscard]] bool is_stable(const ContinuousStateSpace<S, N, M, P>& sys, S margin = S(0)) noexcept {
  const auto r = stability(sys, margin);
  return r.ok() && *r;
}

/// [B AB A²B … Aⁿ⁻¹B], n × n·M (N·M is a dimension too: up_to<Max·M> for N = up_to<Max>).
template <class Sys>
  requires requires(const Sys& s) { s.A(); s.B(); s.order(); }
[[nodiscard]] Mat<typename Sys::scalar_type, Sys::states, Sys::states * Sys::inputs> controllability_matrix(
    const Sys& sys) noexcept {
  using S = typename Sys::scalar_type;
  constexpr int N = Sys::states;
  constexpr int M = Sys::inputs;
  const Index n = sys.order();
  Mat<S, N, N * M> c;
  c.resize(n, n * M);
  Mat<S, N, M> blk = sys.B();
  for (Index i = 0; i < n; ++i) {
    c.template middleCols<M>(i * M) = blk;
    const Mat<S, N, M> next = sys.A() * blk;
    blk = next;
  }
  return c;
}

/// [C; CA; CA²; …; CAⁿ⁻¹], n·P × n.
template <class Sys>
  requires requires(const Sys& s) { s.A(); s.C(); s.order(); }
[[nodiscard]] Mat<typename Sys::scalar_type, Sys::states * Sys::outputs, Sys::states> observability_matrix(
    const Sys& sys) noexcept {
  using S = typename Sys::scalar_type;
  constexpr int N = Sys::states;
  constexpr int P = Sys::outputs;
  const Index n = sys.order();
  Mat<S, N * P, N> o;
  o.resize(n * P, n);
  Mat<S, P, N> blk = sys.C();
  for (Index i = 0; i < n; ++i) {
    o.template middleRows<P>(i * P) = blk;
    const Mat<S, P, N> next = blk * sys.A();
    blk = next;
  }
  return o;
}

/// Rank and condition number of the controllability matrix. (The model is finite; should a
/// power of A overflow, the matrix is not finite and the report says rank 0, condition ∞.)
template <class Sys>
[[nodiscard]] auto controllability(const Sys& sys) noexcept {
  return detail::rank_of_finite(controllability_matrix(sys), typename Sys::scalar_type(-1));
}

/// Rank and condition number of the observability matrix (as `controllability`).
template <class Sys>
[[nodiscard]] auto observability(const Sys& sys) noexcept {
  return detail::rank_of_finite(observability_matrix(sys), typename Sys::scalar_type(-1));
}

namespace detail {

template <Scalar S, int P, int M>
using GainType = std::conditional_t<(P == 1 && M == 1), S, Mat<S, P, M>>;

template <Scalar S, int P, int M>
using ResponseType = std::conditional_t<(P == 1 && M == 1), std::complex<S>, ComplexMat<S, P, M>>;

template <class T, class MatT>
[[nodiscard]] T scalar_or_matrix(const MatT& m) noexcept {
  if constexpr (std::is_same_v<T, typename MatT::Scalar>) {
    return m(0, 0);
  } else {
    return m;
  }
}

/// C (X)⁻¹ B + sign·D-free part; `x` = I − A (discrete) or −A (continuous).
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<GainType<S, P, M>> static_gain(const Mat<S, N, N>& x, const Mat<S, N, M>& B, const Mat<S, P, N>& C,
                                                    const Mat<S, P, M>& D, const char* what) noexcept {
  Mat<S, N, N> lu = x;
  Mat<S, N, M> xb = B;
  std::array<Index, capacity<N>> perm{};
  if (!solve_full_pivot(lu.data(), lu.rows(), xb.data(), M, perm.data()))
    return make_error(ErrorCode::rank_deficient, "dc_gain: ", what,
                      " is singular (a pole at the DC point): the static gain is infinite");
  const Mat<S, P, M> g = C * xb + D;
  if (!is_finite(g)) return make_error(ErrorCode::non_finite, "dc_gain: the static gain overflows");
  return scalar_or_matrix<GainType<S, P, M>>(g);
}

/// C (point·I − A)⁻¹ B + D at a validated frequency `freq_hz` (named in the errors). `point` is a
/// pole when the LU of point·I − A has a pivot ≤ 8 N ε (|point| + max|aᵢⱼ|) — the rule of
/// `TransferFunction::frequency_response`, |F| ≤ 8 ε Σ|fᵢ|, on the matrix's scale — or one below
/// n ε times the largest (FullPivLU's rank rule); e^{jπ} = −1 + 1.2·10⁻¹⁶ j is a pole at −1.
/// n is A's run-time order (N, or at most the capacity of N = up_to<Max>).
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<ResponseType<S, P, M>> response_at(std::complex<S> point, const Mat<S, N, N>& A,
                                                        const Mat<S, N, M>& B, const Mat<S, P, N>& C,
                                                        const Mat<S, P, M>& D, S freq_hz) noexcept {
  using Cx = std::complex<S>;
  const Index n = A.rows();
  ComplexMat<S, N, N> lu = ComplexMat<S, N, N>::Identity(n, n) * point - A.template cast<Cx>();
  ComplexMat<S, N, M> xb = B.template cast<Cx>();
  std::array<Index, capacity<N>> perm{};
  bool invertible = solve_full_pivot(lu.data(), n, xb.data(), M, perm.data());
  const S floor = static_cast<S>(8 * n) * std::numeric_limits<S>::epsilon() * (std::abs(point) + A.cwiseAbs().maxCoeff());
  for (Index k = 0; k < n; ++k)
    if (!(std::abs(lu(k, k)) > floor)) invertible = false;
  if (!invertible)
    return make_error(ErrorCode::rank_deficient, "frequency_response: a pole at f = ", freq_hz,
                      " Hz (on the unit circle, or the imaginary axis): the gain is infinite");
  const ComplexMat<S, P, M> g = C.template cast<Cx>() * xb + D.template cast<Cx>();
  if (!is_finite(g.real()) || !is_finite(g.imag()))
    return make_error(ErrorCode::non_finite, "frequency_response: the gain at f = ", freq_hz, " Hz overflows");
  return scalar_or_matrix<ResponseType<S, P, M>>(g);
}

}  // namespace detail

/// Static gain C (I − A)⁻¹ B + D; Error (rank_deficient) when a pole sits at z = 1.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<detail::GainType<S, P, M>> dc_gain(const DiscreteStateSpace<S, N, M, P>& sys) noexcept {
  return detail::static_gain<S, N, M, P>(Mat<S, N, N>::Identity(sys.order(), sys.order()) - sys.A(), sys.B(), sys.C(),
                                         sys.D(), "I - A");
}

/// Static gain −C A⁻¹ B + D; Error (rank_deficient) when a pole sits at s = 0.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<detail::GainType<S, P, M>> dc_gain(const ContinuousStateSpace<S, N, M, P>& sys) noexcept {
  return detail::static_gain<S, N, M, P>(-sys.A(), sys.B(), sys.C(), sys.D(), "A");
}

/// G(e^{jωT}) = C (e^{jωT} I − A)⁻¹ B + D at `freq_hz`, 0 ≤ f ≤ 1/(2T) (model/detail/frequency.hpp).
/// Errors: f non-finite → `non_finite`; f < 0 or above Nyquist → `invalid_argument`; a pole at
/// e^{jωT} → `rank_deficient`; an overflowing gain → `non_finite`.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<detail::ResponseType<S, P, M>> frequency_response(const DiscreteStateSpace<S, N, M, P>& sys,
                                                                       S freq_hz) noexcept {
  MAGCTL_TRY(detail::check_frequency("frequency_response", freq_hz, S(1) / (S(2) * sys.sample_time())));
  const S wt = S(2) * std::numbers::pi_v<S> * freq_hz * sys.sample_time();
  return detail::response_at<S, N, M, P>(std::polar(S(1), wt), sys.A(), sys.B(), sys.C(), sys.D(), freq_hz);
}

/// G(jω) = C (jω I − A)⁻¹ B + D at `freq_hz` ≥ 0. Errors as the discrete overload (no upper bound).
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<detail::ResponseType<S, P, M>> frequency_response(const ContinuousStateSpace<S, N, M, P>& sys,
                                                                       S freq_hz) noexcept {
  MAGCTL_TRY(detail::check_frequency("frequency_response", freq_hz, std::numeric_limits<S>::infinity()));
  const S w = S(2) * std::numbers::pi_v<S> * freq_hz;
  return detail::response_at<S, N, M, P>(std::complex<S>(S(0), w), sys.A(), sys.B(), sys.C(), sys.D(), freq_hz);
}

/// |G| at `freq_hz` of a SISO model, discrete or continuous (errors as `frequency_response`).
template <class Sys>
  requires(Sys::inputs == 1 && Sys::outputs == 1)
[[nodiscard]] Result<typename Sys::scalar_type> magnitude(const Sys& sys, typename Sys::scalar_type freq_hz) noexcept {
  const auto g = frequency_response(sys, freq_hz);
  if (!g.ok()) return g.error();
  return std::abs(*g);
}

/// arg G in radians, wrapped to (−π, π], at `freq_hz` of a SISO model (errors as `frequency_response`).
template <class Sys>
  requires(Sys::inputs == 1 && Sys::outputs == 1)
[[nodiscard]] Result<typename Sys::scalar_type> phase(const Sys& sys, typename Sys::scalar_type freq_hz) noexcept {
  const auto g = frequency_response(sys, freq_hz);
  if (!g.ok()) return g.error();
  return std::arg(*g);
}

}  // namespace magctl
