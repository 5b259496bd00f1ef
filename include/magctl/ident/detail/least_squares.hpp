#pragma once
/// \file ident/detail/least_squares.hpp
/// The equilibrated least-squares core of ident/: every linear least-squares problem
/// min ‖y − Xθ‖ of the layer (ARX/FIR fits, the streaming estimator, the initial estimates of
/// PEM, PEM's Gauss–Newton step) is solved here, the same way and with the same
/// conditioning check.
///
/// 1. `ls_factor`: the augmented matrix [X y] (rows × (p+1)) is reduced chunk by chunk
///    (`ls_chunk_rows` rows at a time, stacked under the running triangular factor) by
///    Householder reflections (`householder_fold`), so X is never formed whole: memory is
///    O(chunk·p). The result is the (p+1)×(p+1) upper-triangular [R z; 0 ρ] with X = QR,
///    z = Q₁ᵀy, ρ = ‖y − Xθ̂‖ (Golub & Van Loan, Matrix Computations, 4th ed., §5.2, §6.5.3).
/// 2. `solve_equilibrated`: with D = diag(‖X e_j‖) = diag(‖R e_j‖) (no pass over the data),
///    X D⁻¹ = Q (R D⁻¹); its singular values σ_1 ≥ … ≥ σ_p are those of the p×p matrix R D⁻¹
///    (JacobiSVD; p ≤ 48), and its 2-norm condition number is σ_1/σ_p. Equilibration removes
///    pure unit effects (volts against micrometres); what remains is the genuine collinearity
///    of the regressors.
/// 3. The rank decision. The numerical rank of X D⁻¹ is the number of σ_i above
///
///        τ = max(rows, p) · ε · σ_1         (`ls_rank_tolerance`)
///
///    — the rule of numpy.linalg.matrix_rank and MATLAB's rank (Golub & Van Loan, §5.5, the
///    rank-deficient least-squares problem and numerical rank): a singular value below the
///    backward error of the factorisation, ‖δX‖ ≲ rows·ε·‖X‖ for Householder QR of `rows`
///    rows (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., ch. 19), cannot
///    be told from zero. The tolerance grows with the record because the rounding does: the
///    computed R of an exactly rank-deficient X (a single-sine input with three lags of u) has
///    σ_p/σ_1 ≈ ε·√rows, not 0 (measured: 3·10⁻¹⁶ at 200 rows, 1.3·10⁻¹³ at 10⁵), so the fixed
///    limit used before (condition ≤ 0.01/ε, i.e. σ_p/σ_1 ≥ 2.2·10⁻¹⁴) accepted it from about
///    10⁴ rows on and returned b ~ 10⁷; max(rows, p)·ε stays a factor √rows above it. A rank
///    below p, or a zero column, is an outcome, not a solution: the caller words the error
///    for its own problem (the rank found, p, σ_p/σ_1 and τ are in the solution). Otherwise
///
///        θ̂ = R⁻¹ z,   R⁻¹ = D⁻¹ (R D⁻¹)⁻¹,   cov θ̂ = σ² R⁻¹ R⁻ᵀ
///
///    and the caller forms σ̂² from ρ² and its own degrees of freedom. ε is the working
///    precision's: float fits on long records accept only mild collinearity (10⁴ rows:
///    condition ≤ 840); use double data for those.
///
/// Offline code: allocates O(chunk·p + p²); O(rows·p²) flops, p + 1 square roots per chunk.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <Eigen/Core>
#include <Eigen/SVD>

#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"

namespace magctl::ident::detail {

/// Rows of a regression chunk (fits in L1/L2 with p ≤ 8).
inline constexpr Index ls_chunk_rows = 512;

/// The relative rank tolerance max(rows, p)·ε of the file comment: σ_i ≤ τ·σ_1 counts as zero.
template <Scalar S>
[[nodiscard]] constexpr S ls_rank_tolerance(Index rows, Index p) noexcept {
  return S(std::max<Index>({rows, p, Index(1)})) * std::numeric_limits<S>::epsilon();
}

/// Folds m new regression rows into an upper-triangular factor by Householder reflections:
/// with [R; A] = Q [R'; 0], R' replaces R. `r` is p1×p1 column-major with a non-negative
/// diagonal (kept so: the reflector maps R(k,k) to +‖·‖); `a` holds the rows column-major
/// (leading dimension lda) and is overwritten. Reflector k acts on row k of R and the m rows
/// only (R's zero rows below k are skipped), and uses u0 = R(k,k) − ‖·‖ computed as
/// −σ/(R(k,k) + ‖·‖), which cannot cancel. Cost: p1 square roots and p1 divisions per call,
/// ≈ 2 m p1² flops. `P1`/`Rows` may be fixed (the streaming estimator) or Eigen::Dynamic.
template <Scalar S, int P1, int Rows>
inline void householder_fold(S* r, Index p1_runtime, S* a, Index lda, Index m_runtime) noexcept {
  using Col = Eigen::Map<Eigen::Matrix<S, Rows, 1>>;
  const Index p1 = P1 == Eigen::Dynamic ? p1_runtime : Index(P1);
  const Index m = Rows == Eigen::Dynamic ? m_runtime : Index(Rows);
  for (Index k = 0; k < p1; ++k) {
    Col v(a + k * lda, m);
    const S sigma = v.squaredNorm();
    if (sigma == S(0)) continue;  // nothing to annihilate in this column
    S& rkk = r[k + k * p1];
    const S x0 = rkk;
    const S norm = std::sqrt(x0 * x0 + sigma);
    rkk = norm;
    if (k + 1 == p1) break;  // the last column only carries the residual norm
    const S u0 = -sigma / (x0 + norm);
    const S beta = S(-1) / (norm * u0);  // 2 / (u0² + σ)
    for (Index j = k + 1; j < p1; ++j) {
      Col c(a + j * lda, m);
      S& rkj = r[k + j * p1];
      const S s = beta * (u0 * rkj + v.dot(c));
      rkj -= s * u0;
      c.noalias() -= s * v;
    }
  }
}

/// The triangular factor [R z; 0 ρ] of the augmented `rows` × `p1` matrix [X y]. `fill(first,
/// m, block)` writes rows first … first + m − 1 of [X y] into the top m rows of `block`
/// (a chunk × p1 column-major matrix; rows below m are ignored).
template <Scalar S, class Fill>
[[nodiscard]] Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> ls_factor(Index rows, Index p1, Fill&& fill) {
  using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  const Index chunk = std::min(ls_chunk_rows, rows);
  Matrix block(chunk, p1);
  Matrix r = Matrix::Zero(p1, p1);
  for (Index first = 0; first < rows; first += chunk) {
    const Index m = std::min(chunk, rows - first);
    fill(first, m, block);
    householder_fold<S, Eigen::Dynamic, Eigen::Dynamic>(r.data(), p1, block.data(), chunk, m);
  }
  return r;
}

/// What `solve_equilibrated` found.
enum class LsOutcome : std::uint8_t {
  solved,           ///< θ̂, R⁻¹, ρ and the condition number are set
  zero_column,      ///< column `zero_column` of X is identically zero (or not finite)
  rank_deficient,   ///< numerical rank < p: σ_p ≤ τ σ_1 (`rank`, `sv_ratio`, `tolerance` set)
};

/// The solution of an equilibrated least-squares problem (file comment).
template <Scalar S>
struct LsSolution {
  using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

  LsOutcome outcome = LsOutcome::solved;
  Index zero_column = -1;  ///< the first zero column (outcome zero_column)
  S condition{};           ///< 2-norm condition σ_1/σ_p of X D⁻¹ (solved, rank_deficient)
  Index rank = 0;          ///< numerical rank: σ_i > τ σ_1 (solved: p)
  S sv_ratio{};            ///< σ_p/σ_1 of X D⁻¹
  S tolerance{};           ///< τ/σ_1 = max(rows, p)·ε
  Vector scale;            ///< D: the column norms ‖X e_j‖
  Vector theta;            ///< argmin ‖y − Xθ‖
  Matrix r_inv;            ///< R⁻¹ (upper triangular): cov θ̂ = σ² R⁻¹R⁻ᵀ
  S rho{};                 ///< ‖y − Xθ̂‖
};

/// Solves the least-squares problem of `rows` regression rows whose augmented factor
/// [R z; 0 ρ] ((p+1)×(p+1), upper triangle used, row signs arbitrary) is `factor`, refusing a
/// numerical rank below p (file comment).
template <Scalar S, class Derived>
[[nodiscard]] LsSolution<S> solve_equilibrated(const Eigen::MatrixBase<Derived>& factor, Index p, Index rows) {
  using Matrix = typename LsSolution<S>::Matrix;
  using Vector = typename LsSolution<S>::Vector;
  LsSolution<S> s;
  Matrix r = factor.derived().topLeftCorner(p, p).template triangularView<Eigen::Upper>();
  const Vector z = factor.derived().col(p).head(p);
  s.rho = std::abs(factor.derived()(p, p));
  s.tolerance = ls_rank_tolerance<S>(rows, p);

  s.scale.resize(p);
  for (Index j = 0; j < p; ++j) {
    s.scale[j] = r.col(j).head(j + 1).norm();  // ‖X e_j‖ = ‖R e_j‖
    if (!(s.scale[j] > S(0)) || !is_finite(s.scale[j])) {
      s.outcome = LsOutcome::zero_column;
      s.zero_column = j;
      return s;
    }
  }
  for (Index j = 0; j < p; ++j) r.col(j) /= s.scale[j];

  Eigen::JacobiSVD<Matrix, Eigen::NoQRPreconditioner> svd(r);  // r is square: no QR step
  const Vector sv = svd.singularValues();
  s.sv_ratio = sv[0] > S(0) ? sv[p - 1] / sv[0] : S(0);
  s.condition = sv[p - 1] > S(0) ? sv[0] / sv[p - 1] : std::numeric_limits<S>::infinity();
  s.rank = 0;
  for (Index i = 0; i < p; ++i)
    if (sv[i] > s.tolerance * sv[0]) ++s.rank;
  if (s.rank < p || !is_finite(s.condition)) {
    s.outcome = LsOutcome::rank_deficient;
    return s;
  }
  const auto tri = r.template triangularView<Eigen::Upper>();
  s.theta = tri.solve(z).cwiseQuotient(s.scale);
  s.r_inv = s.scale.cwiseInverse().asDiagonal() * tri.solve(Matrix::Identity(p, p));
  return s;
}

}  // namespace magctl::ident::detail
