#pragma once
/// \file model/state_space.hpp
/// Linear time-invariant state-space models, discrete and continuous, and a simulated
/// discrete SISO plant.
///
///     discrete:    x(k+1) = A x(k) + B u(k),   y(k) = C x(k) + D u(k),   sample time T
///     continuous:  ẋ(t)   = A x(t) + B u(t),   y(t) = C x(t) + D u(t)
///
/// Source: thesis §3.3, eq. 3.10 (the actuator's 2-state model); Franklin, Powell & Workman,
/// *Digital Control of Dynamic Systems*, §4.3; Åström & Wittenmark, *Computer-Controlled
/// Systems*, §2.2.
///
/// | symbol | size | meaning                       |
/// |--------|------|-------------------------------|
/// | A      | N×N  | state matrix                  |
/// | B      | N×M  | input matrix                  |
/// | C      | P×N  | output matrix                 |
/// | D      | P×M  | direct feedthrough            |
/// | x      | N    | state                         |
/// | u, y   | M, P | input, output                 |
///
/// Sizes are compile-time, except that the state dimension N of `DiscreteStateSpace`,
/// `ContinuousStateSpace` and `DiscretePlant` may be a capacity `up_to<Max>` (core/types.hpp):
/// the order n ≤ Max is then set at run time by the matrices given to `make` (`order()` says
/// it). Either way every matrix lives inside the object (no heap, ever).
/// `make` takes any Eigen matrix expression (a fixed-size matrix, a `MatrixXd`, a block) and
/// checks its size before it copies anything: A n×n, B n×M, C P×n, D P×M with n = N (or
/// 1 ≤ n ≤ Max), else an `Error` (`size_mismatch`) naming the matrix, the size expected and the
/// size given. It validates once (finite entries, finite sample time T > 0); a made model is
/// always valid. `DiscretePlant::step` is O(N²), `noexcept`, allocation-free, and has direct
/// feedthrough when D ≠ 0 (y(k) depends on u(k)).

#include <cmath>
#include <type_traits>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

namespace detail {

/// Names the first non-finite matrix of a state-space model, or succeeds.
template <class DA, class DB, class DC, class DD>
[[nodiscard]] Status check_finite_abcd(const char* who, const Eigen::MatrixBase<DA>& A,
                                       const Eigen::MatrixBase<DB>& B, const Eigen::MatrixBase<DC>& C,
                                       const Eigen::MatrixBase<DD>& D) noexcept {
  if (!is_finite(A)) return make_error(ErrorCode::non_finite, who, ": matrix A has a non-finite entry");
  if (!is_finite(B)) return make_error(ErrorCode::non_finite, who, ": matrix B has a non-finite entry");
  if (!is_finite(C)) return make_error(ErrorCode::non_finite, who, ": matrix C has a non-finite entry");
  if (!is_finite(D)) return make_error(ErrorCode::non_finite, who, ": matrix D has a non-finite entry");
  return {};
}

/// Checks the sizes of A, B, C, D against a model with state dimension N (a capacity allows any
/// order 1 ≤ n ≤ Max, taken from A), M inputs and P outputs; names the first wrong one.
template <int N, int M, int P, class DA, class DB, class DC, class DD>
[[nodiscard]] Status check_abcd_sizes(const char* who, const Eigen::MatrixBase<DA>& A, const Eigen::MatrixBase<DB>& B,
                                      const Eigen::MatrixBase<DC>& C, const Eigen::MatrixBase<DD>& D) noexcept {
  Index n = N;
  if constexpr (is_capacity<N>) {
    n = A.rows();
    if (A.rows() != A.cols())
      return make_error(ErrorCode::size_mismatch, who, ": matrix A is ", A.rows(), "x", A.cols(), ", expected square");
    if (n < 1 || n > capacity<N>)
      return make_error(ErrorCode::size_mismatch, who, ": matrix A is ", A.rows(), "x", A.cols(),
                        ", expected an order between 1 and the capacity ", capacity<N>);
  }
  const auto wrong = [&](const char* name, Index r, Index c, Index gr, Index gc) {
    return make_error(ErrorCode::size_mismatch, who, ": matrix ", name, " is ", gr, "x", gc, ", expected ", r, "x", c);
  };
  if (A.rows() != n || A.cols() != n) return wrong("A", n, n, A.rows(), A.cols());
  if (B.rows() != n || B.cols() != M) return wrong("B", n, M, B.rows(), B.cols());
  if (C.rows() != P || C.cols() != n) return wrong("C", P, n, C.rows(), C.cols());
  if (D.rows() != P || D.cols() != M) return wrong("D", P, M, D.rows(), D.cols());
  return {};
}

/// An Eigen dense expression (a matrix, a block, a product, a constant...), taken by its own
/// type so that overload resolution prefers it to a conversion into the model's matrix types.
template <class T>
concept EigenMatrix = std::is_base_of_v<Eigen::MatrixBase<T>, T>;

template <class S, class... Ds>
inline constexpr bool same_scalar = (std::is_same_v<S, typename Ds::Scalar> && ...);

}  // namespace detail

/// x(k+1) = A x(k) + B u(k), y(k) = C x(k) + D u(k), sampled every `sample_time()` seconds.
/// `states` is N (negative for a capacity `up_to<Max>`); `order()` is the number of states n.
template <Scalar S, int N, int M = 1, int P = 1>
class DiscreteStateSpace {
  static_assert((N >= 1 || is_capacity<N>) && M >= 1 && P >= 1,
                "state, input and output dimensions must be >= 1 (or a capacity up_to<Max> for the states)");

 public:
  using scalar_type = S;
  static constexpr int states = N;
  static constexpr int inputs = M;
  static constexpr int outputs = P;
  using MatA = Mat<S, N, N>;
  using MatB = Mat<S, N, M>;
  using MatC = Mat<S, P, N>;
  using MatD = Mat<S, P, M>;

  /// Validates the sizes (see the file comment), finite A, B, C, D and a finite sample time
  /// T > 0 (seconds).
  [[nodiscard]] static Result<DiscreteStateSpace> make(const MatA& A, const MatB& B, const MatC& C,
                                                       const MatD& D, S sample_time) noexcept {
    return make<MatA, MatB, MatC, MatD>(A, B, C, D, sample_time);
  }
  /// As above, from any Eigen expressions of the scalar S (sizes checked before anything is copied).
  template <detail::EigenMatrix DA, detail::EigenMatrix DB, detail::EigenMatrix DC, detail::EigenMatrix DD>
  [[nodiscard]] static Result<DiscreteStateSpace> make(const DA& A, const DB& B, const DC& C, const DD& D,
                                                       S sample_time) noexcept {
    static_assert(detail::same_scalar<S, DA, DB, DC, DD>,
                  "DiscreteStateSpace::make: the matrices must have the model's scalar type (use .cast<S>())");
    MAGCTL_TRY((detail::check_abcd_sizes<N, M, P>("DiscreteStateSpace", A, B, C, D)));
    MAGCTL_TRY(detail::check_finite_abcd("DiscreteStateSpace", A, B, C, D));
    if (!is_finite(sample_time))
      return make_error(ErrorCode::non_finite, "DiscreteStateSpace: sample_time = ", sample_time,
                        " must be finite");
    if (!(sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, "DiscreteStateSpace: sample_time = ", sample_time,
                        " must be > 0");
    return DiscreteStateSpace(MatA(A), MatB(B), MatC(C), MatD(D), sample_time);
  }

  /// n: the number of states (N, or the run-time order of a capacity model).
  [[nodiscard]] Index order() const noexcept {
    if constexpr (is_capacity<N>) {
      return a_.rows();
    } else {
      return N;
    }
  }
  [[nodiscard]] const MatA& A() const noexcept { return a_; }
  [[nodiscard]] const MatB& B() const noexcept { return b_; }
  [[nodiscard]] const MatC& C() const noexcept { return c_; }
  [[nodiscard]] const MatD& D() const noexcept { return d_; }
  /// T in seconds.
  [[nodiscard]] S sample_time() const noexcept { return t_; }

 private:
  DiscreteStateSpace(const MatA& A, const MatB& B, const MatC& C, const MatD& D, S t) noexcept
      : a_(A), b_(B), c_(C), d_(D), t_(t) {}

  MatA a_;
  MatB b_;
  MatC c_;
  MatD d_;
  S t_;
};

/// ẋ = A x + B u, y = C x + D u.
template <Scalar S, int N, int M = 1, int P = 1>
class ContinuousStateSpace {
  static_assert((N >= 1 || is_capacity<N>) && M >= 1 && P >= 1,
                "state, input and output dimensions must be >= 1 (or a capacity up_to<Max> for the states)");

 public:
  using scalar_type = S;
  static constexpr int states = N;
  static constexpr int inputs = M;
  static constexpr int outputs = P;
  using MatA = Mat<S, N, N>;
  using MatB = Mat<S, N, M>;
  using MatC = Mat<S, P, N>;
  using MatD = Mat<S, P, M>;

  /// Validates the sizes (see the file comment) and finite A, B, C, D.
  [[nodiscard]] static Result<ContinuousStateSpace> make(const MatA& A, const MatB& B, const MatC& C,
                                                         const MatD& D) noexcept {
    return make<MatA, MatB, MatC, MatD>(A, B, C, D);
  }
  /// As above, from any Eigen expressions of the scalar S (sizes checked before anything is copied).
  template <detail::EigenMatrix DA, detail::EigenMatrix DB, detail::EigenMatrix DC, detail::EigenMatrix DD>
  [[nodiscard]] static Result<ContinuousStateSpace> make(const DA& A, const DB& B, const DC& C, const DD& D) noexcept {
    static_assert(detail::same_scalar<S, DA, DB, DC, DD>,
                  "ContinuousStateSpace::make: the matrices must have the model's scalar type (use .cast<S>())");
    MAGCTL_TRY((detail::check_abcd_sizes<N, M, P>("ContinuousStateSpace", A, B, C, D)));
    MAGCTL_TRY(detail::check_finite_abcd("ContinuousStateSpace", A, B, C, D));
    return ContinuousStateSpace(MatA(A), MatB(B), MatC(C), MatD(D));
  }

  /// n: the number of states (N, or the run-time order of a capacity model).
  [[nodiscard]] Index order() const noexcept {
    if constexpr (is_capacity<N>) {
      return a_.rows();
    } else {
      return N;
    }
  }

  [[nodiscard]] const MatA& A() const noexcept { return a_; }
  [[nodiscard]] const MatB& B() const noexcept { return b_; }
  [[nodiscard]] const MatC& C() const noexcept { return c_; }
  [[nodiscard]] const MatD& D() const noexcept { return d_; }

 private:
  ContinuousStateSpace(const MatA& A, const MatB& B, const MatC& C, const MatD& D) noexcept
      : a_(A), b_(B), c_(C), d_(D) {}

  MatA a_;
  MatB b_;
  MatC c_;
  MatD d_;
};

/// A SISO discrete model run sample by sample; models the `Plant` concept.
///
/// `step(u)` returns y(k) = C x(k) + D u(k) and then advances x(k+1) = A x(k) + B u(k).
/// N may be a capacity `up_to<Max>` (the model's run-time order; the state stays inline).
/// Non-finite inputs are not screened here: a plant is a simulation of physics, and a NaN fed
/// to it is the caller's bug, which the state then shows.
template <Scalar S, int N>
class DiscretePlant {
 public:
  using scalar_type = S;
  static constexpr int states = N;
  using Model = DiscreteStateSpace<S, N, 1, 1>;

  /// A plant at rest in x = 0.
  [[nodiscard]] static Result<DiscretePlant> make(const Model& model) noexcept {
    return make(model, zero_vector<S, N>(model.order()));
  }
  /// A plant at rest in `x0`; `x0` must be finite and have the model's order.
  [[nodiscard]] static Result<DiscretePlant> make(const Model& model, const Vec<S, N>& x0) noexcept {
    if (x0.size() != model.order())
      return make_error(ErrorCode::size_mismatch, "DiscretePlant: initial state x0 has ", x0.size(),
                        " entries, the model has ", model.order(), " states");
    if (!is_finite(x0))
      return make_error(ErrorCode::non_finite, "DiscretePlant: initial state x0 has a non-finite entry");
    return DiscretePlant(model, x0);
  }

  /// y(k) = C x(k) + D u(k); x(k+1) = A x(k) + B u(k); returns y(k).
  S step(S u) noexcept {
    const auto& m = model_;
    y_ = m.C().row(0).dot(x_) + m.D()(0, 0) * u;
    Vec<S, N> next;
    next.noalias() = m.A() * x_;
    next += m.B().col(0) * u;
    x_ = next;
    return y_;
  }

  /// The last output returned by `step` (C x0 before the first step, as if u were 0).
  [[nodiscard]] S output() const noexcept { return y_; }
  /// x(k): the state the next `step` will use.
  [[nodiscard]] const Vec<S, N>& state() const noexcept { return x_; }
  [[nodiscard]] const Model& model() const noexcept { return model_; }

  /// Back to the initial state given to `make`.
  void reset() noexcept { reset(x0_); }
  /// Back to `x0` (kept as the new initial state); an `x0` whose size is not the model's
  /// order (possible only for a capacity N) resets to zero.
  void reset(const Vec<S, N>& x0) noexcept {
    if constexpr (is_capacity<N>) {
      if (x0.size() != model_.order()) {
        x0_.setZero(model_.order());
        x_ = x0_;
        y_ = S(0);
        return;
      }
    }
    x0_ = x0;
    x_ = x0;
    y_ = model_.C().row(0).dot(x_);
  }

 private:
  DiscretePlant(const Model& model, const Vec<S, N>& x0) noexcept : model_(model) { reset(x0); }

  Model model_;
  Vec<S, N> x0_;
  Vec<S, N> x_;
  S y_ = S(0);
};

}  // namespace magctl
