#pragma once
/// \file ident/rls.hpp
/// Recursive least squares with exponential forgetting and a trace bound, in two forms.
///
///     e(t)   = y(t) − φ(t)ᵀ θ(t−1)                          a-priori prediction error
///     K(t)   = P(t−1) φ(t) / (λ + φ(t)ᵀ P(t−1) φ(t))
///     θ(t)   = θ(t−1) + K(t) e(t)
///     P(t)   = (P(t−1) − K(t) φ(t)ᵀ P(t−1)) / λ,           P(0) = δ·I,  θ(0) = θ0
///
/// which minimises Σᵢ λ^{t−i} (y(i) − φ(i)ᵀθ)² + λᵗ (θ − θ0)ᵀ P(0)⁻¹ (θ − θ0): with λ = 1
/// and δ → ∞ it is the batch least-squares estimate (Ljung, System Identification, 2nd ed.
/// 1999, §11.2; Ljung & Söderström, Theory and Practice of Recursive Identification, 1983).
/// The memory of the estimator is about 1/(1 − λ) samples.
///
/// Rank deficiency. RLS is exempt from the rank refusal of the batch estimators (ident/arx.hpp,
/// ident/detail/least_squares.hpp), by construction rather than by omission: its criterion
/// carries the prior term λᵗ(θ − θ0)ᵀP(0)⁻¹(θ − θ0), so the problem it solves is always
/// strictly convex and θ(t) always exists. A direction the data do not excite keeps θ0 there,
/// and P keeps (or, with λ < 1, grows to the trace bound in) that direction: the
/// non-identifiability is visible in P, not refused. A caller that needs the batch verdict
/// fits the same rows with `StreamingArx`, whose `solve()` applies it.
///
/// Wind-up. With λ < 1 and poor excitation P grows like λ^{−t} in the unexcited directions
/// and the next informative sample produces a huge jump (Åström & Wittenmark, Adaptive Control,
/// 2nd ed., 1995, ch. 11). Here forgetting is applied only while trace P < trace_limit·p·δ
/// (the initial trace times `trace_limit`); above that the update uses λ = 1, which never
/// increases P. Hence trace P ≤ trace_limit·p·δ/λ at all times.
///
/// ## Two forms, one estimator (the third template parameter; default by scalar)
///
/// `CovarianceForm` (default for double) propagates P itself, symmetric by construction, with
/// the rank-one correction of each sample applied one sample late. It stores Q = P(t−1),
/// h = P(t−1)φ(t), β = 1/α(t) and σ = 1/λ(t), so that P(t) = σ (Q − β h hᵀ), and the next sample
/// needs, with r = Qφ, a = φᵀr and c = hᵀφ (all three from stored values only),
///
///     φᵀP(t)φ = σ (a − β c²),   α = λ + φᵀP(t)φ,   P(t)φ = σ (r − β c h),
///     e = (y − φᵀθ(t−2)) − c w(t−1)   (w = e/α, the step of θ along h),
///     Q ← σ (Q − β h hᵀ)
///
/// so the division that ends one sample waits for one multiplication, one subtraction and one
/// FMA of the next — not for P φ and φᵀPφ, two p-term reductions. Every product of the update
/// is h_i·h_j, so the stored matrix is exactly symmetric; the columns are padded to whole SIMD
/// registers. A numerically negative φᵀPφ (P no longer positive definite) is refused with
/// `Fault::ill_conditioned`.
///
/// `SquareRootForm` (default for float) is Potter's form, P = S Sᵀ:
///
///     f = Sᵀφ,  α = λ + fᵀf,  g = S f (= Pφ),  K = g/α,
///     S(t) = (S − γ g fᵀ)/√λ,  γ = 1/(α + √(λα))
///
/// P is symmetric positive semi-definite by construction, the factor I − γ f fᵀ has eigenvalues
/// 1 and √(λ/α) > 0, so S never becomes singular, and S's condition number is the square root of
/// P's. The covariance form subtracts nearly equal numbers where P is well determined: over
/// long runs with unexcited stretches its P loses positive definiteness in float (κ(P) reaches
/// 1/ε ≈ 10⁷ when P shrinks along the one excited direction and grows to the trace bound in the
/// others), which the square-root form survives (tested over 10⁷ float updates). Bierman,
/// Factorization Methods for Discrete Sequential Estimation, 1977.
///
/// | form             | per sample                                        | loop-carried chain             | default for |
/// |------------------|---------------------------------------------------|--------------------------------|-------------|
/// | `CovarianceForm` | ≈ 3p² multiply-adds, one division                 | division, multiply, subtract, FMA | double   |
/// | `SquareRootForm` | ≈ 3p² FMAs, one square root, two divisions        | two p-term reductions, √, ÷, FMA  | float    |
///
/// Measured (p = 6, Skylake-SP guest, docs/benchmarks.md): the covariance form takes 0.75× the
/// time of the square-root form in double; neither reaches the 20 ns that was the target.
///
/// | symbol | size | meaning                                           |
/// |--------|------|---------------------------------------------------|
/// | φ      | P    | regressor (caller-formed, e.g. the ARX φ(t))      |
/// | θ      | P    | parameter estimate                                |
/// | P      | P×P  | covariance (scaled: the noise variance is not estimated) |
///
/// `update` is noexcept, O(P²), allocation-free. A non-finite φ or y raises
/// `Fault::non_finite_input` and leaves the state untouched; a φᵀPφ that overflows or comes out
/// negative raises `Fault::ill_conditioned` likewise. Models the `Estimator` concept.

#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <type_traits>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl::ident {

/// Settings of a recursive least-squares estimator.
template <Scalar S>
struct RlsParams {
  S forgetting = S(1);            ///< λ, 0 < λ ≤ 1 (1: no forgetting)
  S initial_covariance = S(1e4);  ///< δ > 0: P(0) = δ·I (large: little trust in θ0)
  S trace_limit = S(1);           ///< ≥ 1: forgetting pauses while trace P ≥ trace_limit·p·δ (inf: never)
};

/// P itself, updated symmetric, the rank-one correction one sample late (see the file comment).
struct CovarianceForm {};
/// Potter's square-root form, P = S Sᵀ.
struct SquareRootForm {};

template <class F>
concept RlsForm = std::same_as<F, CovarianceForm> || std::same_as<F, SquareRootForm>;

/// The square-root form where the covariance form would lose definiteness (float), the
/// covariance form otherwise (double).
template <Scalar S>
using DefaultRlsForm = std::conditional_t<(std::numeric_limits<S>::digits < 53), SquareRootForm, CovarianceForm>;

namespace detail {

/// What one sample did: the a-priori error, and whether the state took it.
template <Scalar S>
struct RlsStep {
  S error;
  bool accepted;
};

/// The constants both forms derive from validated settings.
template <Scalar S>
struct RlsConstants {
  explicit RlsConstants(const RlsParams<S>& p, int n) noexcept
      : lambda(p.forgetting),
        inv_lambda(S(1) / p.forgetting),
        sqrt_lambda(std::sqrt(p.forgetting)),
        inv_sqrt_lambda(S(1) / std::sqrt(p.forgetting)),
        max_trace(p.trace_limit * S(n) * p.initial_covariance) {}
  S lambda, inv_lambda, sqrt_lambda, inv_sqrt_lambda;
  S max_trace;  // may be +inf (trace_limit = inf)
};

/// True if every φ_i and y are finite: x·0 is ±0 for finite x and NaN otherwise, and a sum
/// with a NaN is NaN (a sum of the values themselves could overflow; this cannot).
template <class Derived>
[[nodiscard]] inline bool all_finite(const Eigen::MatrixBase<Derived>& phi, typename Derived::Scalar y) noexcept {
  using S = typename Derived::Scalar;
  return (phi * S(0)).sum() + y * S(0) == S(0);
}

/// `CovarianceForm`: Q = P(t−1), h = P(t−1)φ(t), β = 1/α(t), σ = 1/λ(t), w = e(t)/α(t);
/// P(t) = σ (Q − β h hᵀ), θ(t) = θ(t−1) + w h. Q's columns are padded with zero rows to a whole
/// number of 32-byte registers.
template <Scalar S, int P>
class RlsCovarianceKernel {
  static constexpr int lanes = sizeof(S) >= 32 ? 1 : int(32 / sizeof(S));

 public:
  static constexpr int rows = (P + lanes - 1) / lanes * lanes;
  using Vector = Vec<S, P>;
  using Matrix = Mat<S, P, P>;
  using Column = Vec<S, rows>;

  explicit RlsCovarianceKernel(const RlsParams<S>& params) noexcept : k_(params, P) {}

  void reset(S delta, const Vector& theta0) noexcept {
    q_.setZero();
    q_.template topRows<P>().diagonal().setConstant(delta);
    h_.setZero();
    beta_ = S(0);
    sigma_ = S(1);
    w_ = S(0);
    theta_ = theta0;
    theta_prev_ = theta0;
  }

  RlsStep<S> update(const Vector& phi, S y) noexcept {
    const Column r = q_times<0, P>(phi);  // P(t−2)φ, from stored values only
    const S a = r.template head<P>().dot(phi);
    const S c = h_.template head<P>().dot(phi);
    const S e = (y - theta_prev_.dot(phi)) - c * w_;
    const bool forget = trace() < k_.max_trace;
    const S quad = sigma_ * (a - beta_ * (c * c));  // φᵀP(t−1)φ
    const S alpha = (forget ? k_.lambda : S(1)) + quad;
    if (!(quad >= S(0) && alpha < std::numeric_limits<S>::infinity())) return {e, false};
    const S beta = S(1) / alpha;
    const S w = e * beta;
    const Column g = sigma_ * r - (sigma_ * (c * beta_)) * h_;  // P(t−1)φ
    const S sb = sigma_ * beta_;
    for (int j = 0; j < P; ++j) q_.col(j) = sigma_ * q_.col(j) - sb * (h_ * h_[j]);
    theta_prev_ = theta_;
    theta_.noalias() += g.template head<P>() * w;
    h_ = g;
    beta_ = beta;
    w_ = w;
    sigma_ = forget ? k_.inv_lambda : S(1);
    return {e, true};
  }

  [[nodiscard]] const Vector& theta() const noexcept { return theta_; }
  [[nodiscard]] Matrix covariance() const noexcept {
    Matrix p;
    for (int j = 0; j < P; ++j)
      for (int i = 0; i < P; ++i) p(i, j) = sigma_ * (q_(i, j) - beta_ * (h_[i] * h_[j]));
    return p;
  }
  [[nodiscard]] S trace() const noexcept {
    return sigma_ * (diagonal_sum<0, P>() - beta_ * h_.template head<P>().squaredNorm());
  }
  /// The lower Cholesky factor of P (all NaN if P is not numerically positive definite).
  [[nodiscard]] Matrix factor() const noexcept {
    const Eigen::LLT<Matrix> llt(covariance());
    if (llt.info() != Eigen::Success) return Matrix::Constant(std::numeric_limits<S>::quiet_NaN());
    return llt.matrixL();
  }

 private:
  // Q·φ as a balanced sum of the columns scaled by φ_j: depth ⌈log₂ P⌉ instead of P.
  template <int Lo, int Hi>
  [[nodiscard]] Column q_times(const Vector& phi) const noexcept {
    if constexpr (Hi - Lo == 1) {
      return q_.col(Lo) * phi[Lo];
    } else {
      constexpr int mid = Lo + (Hi - Lo + 1) / 2;
      return q_times<Lo, mid>(phi) + q_times<mid, Hi>(phi);
    }
  }
  template <int Lo, int Hi>
  [[nodiscard]] S diagonal_sum() const noexcept {
    if constexpr (Hi - Lo == 1) {
      return q_(Lo, Lo);
    } else {
      constexpr int mid = Lo + (Hi - Lo + 1) / 2;
      return diagonal_sum<Lo, mid>() + diagonal_sum<mid, Hi>();
    }
  }

  RlsConstants<S> k_;
  Eigen::Matrix<S, rows, P> q_;
  Column h_;
  Vector theta_;
  Vector theta_prev_;
  S beta_ = S(0);
  S sigma_ = S(1);
  S w_ = S(0);
};

/// `SquareRootForm`: P = S Sᵀ (Potter).
template <Scalar S, int P>
class RlsSquareRootKernel {
 public:
  using Vector = Vec<S, P>;
  using Matrix = Mat<S, P, P>;

  explicit RlsSquareRootKernel(const RlsParams<S>& params) noexcept : k_(params, P) {}

  void reset(S delta, const Vector& theta0) noexcept {
    s_ = Matrix::Identity() * std::sqrt(delta);
    theta_ = theta0;
  }

  RlsStep<S> update(const Vector& phi, S y) noexcept {
    const bool forget = trace() < k_.max_trace;
    const S lambda = forget ? k_.lambda : S(1);
    const S sqrt_lambda = forget ? k_.sqrt_lambda : S(1);
    const S e = y - phi.dot(theta_);
    const Vector f = s_.transpose() * phi;
    const S alpha = lambda + f.squaredNorm();
    if (!is_finite(alpha)) return {e, false};
    const Vector g = s_ * f;  // = P φ
    const S gamma = S(1) / (alpha + sqrt_lambda * std::sqrt(alpha));
    theta_.noalias() += g * (e / alpha);
    s_.noalias() -= (gamma * g) * f.transpose();
    if (forget) s_ *= k_.inv_sqrt_lambda;
    return {e, true};
  }

  [[nodiscard]] const Vector& theta() const noexcept { return theta_; }
  /// P = S Sᵀ, formed symmetric (upper triangle computed, mirrored).
  [[nodiscard]] Matrix covariance() const noexcept {
    Matrix p;
    for (int j = 0; j < P; ++j)
      for (int i = 0; i <= j; ++i) p(i, j) = p(j, i) = s_.row(i).dot(s_.row(j));
    return p;
  }
  [[nodiscard]] S trace() const noexcept { return s_.squaredNorm(); }  // trace P = ‖S‖²_F
  [[nodiscard]] const Matrix& factor() const noexcept { return s_; }

 private:
  RlsConstants<S> k_;
  Matrix s_;
  Vector theta_;
};

}  // namespace detail

template <Scalar S, int P, RlsForm Form = DefaultRlsForm<S>>
class RecursiveLeastSquares {
  static_assert(P >= 1, "RecursiveLeastSquares: at least one parameter");
  using Kernel = std::conditional_t<std::is_same_v<Form, CovarianceForm>, detail::RlsCovarianceKernel<S, P>,
                                    detail::RlsSquareRootKernel<S, P>>;

 public:
  using scalar_type = S;
  using form_type = Form;
  static constexpr int parameters = P;
  using Vector = Vec<S, P>;
  using Matrix = Mat<S, P, P>;

  /// Validates the settings; θ(0) = theta0, P(0) = δ·I.
  [[nodiscard]] static Result<RecursiveLeastSquares> make(const RlsParams<S>& params,
                                                          const Vector& theta0 = Vector::Zero()) noexcept {
    if (!(params.forgetting > S(0) && params.forgetting <= S(1)))
      return make_error(ErrorCode::invalid_argument, "RecursiveLeastSquares: forgetting factor lambda = ",
                        params.forgetting, " must be in (0, 1]");
    if (!(params.initial_covariance > S(0)) || !is_finite(params.initial_covariance * S(P)))
      return make_error(ErrorCode::invalid_argument, "RecursiveLeastSquares: initial covariance delta = ",
                        params.initial_covariance, " must be > 0 with p*delta finite");
    if (!(params.trace_limit >= S(1)))
      return make_error(ErrorCode::invalid_argument, "RecursiveLeastSquares: trace_limit = ", params.trace_limit,
                        " must be >= 1 (a multiple of the initial trace p*delta)");
    if (!is_finite(theta0))
      return make_error(ErrorCode::non_finite, "RecursiveLeastSquares: the initial estimate theta0 is not finite");
    return RecursiveLeastSquares(params, theta0);
  }

  /// Folds in one regression y = φᵀθ + e; returns the a-priori error y − φᵀθ(t−1).
  S update(const Vector& phi, S y) noexcept {
    if (!detail::all_finite(phi, y)) {
      faults_ |= Fault::non_finite_input;
      return S(0);
    }
    const detail::RlsStep<S> step = kernel_.update(phi, y);
    if (!step.accepted) {
      faults_ |= Fault::ill_conditioned;
      return step.error;
    }
    ++samples_;
    return step.error;
  }

  [[nodiscard]] const Vector& theta() const noexcept { return kernel_.theta(); }
  /// P, exactly symmetric.
  [[nodiscard]] Matrix covariance() const noexcept { return kernel_.covariance(); }
  /// A factor S with P = S Sᵀ: Potter's S (`SquareRootForm`), or the lower Cholesky factor of
  /// P, all NaN if P is not numerically positive definite (`CovarianceForm`).
  [[nodiscard]] Matrix covariance_factor() const noexcept { return kernel_.factor(); }
  [[nodiscard]] S covariance_trace() const noexcept { return kernel_.trace(); }
  /// Updates folded in since construction or `reset()` (skipped samples not counted).
  [[nodiscard]] std::int64_t samples() const noexcept { return samples_; }
  /// Sticky since `reset()`.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const RlsParams<S>& params() const noexcept { return params_; }

  /// Back to θ(0) and P(0) = δ·I.
  void reset() noexcept { reset(theta0_); }
  /// Back to P(0) = δ·I with a new starting estimate.
  void reset(const Vector& theta0) noexcept {
    theta0_ = theta0;
    kernel_.reset(params_.initial_covariance, theta0);
    samples_ = 0;
    faults_ = Fault::none;
  }

 private:
  RecursiveLeastSquares(const RlsParams<S>& params, const Vector& theta0) noexcept
      : params_(params), kernel_(params) {
    reset(theta0);
  }

  RlsParams<S> params_;
  Kernel kernel_;
  Vector theta0_;
  std::int64_t samples_ = 0;
  Fault faults_ = Fault::none;
};

}  // namespace magctl::ident
