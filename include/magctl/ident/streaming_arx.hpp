#pragma once
/// \file ident/streaming_arx.hpp
/// Streaming ARX least squares: the same estimate as `fit_arx`, from samples that arrive one
/// at a time, in O(p²) memory whatever the record length.
///
///     y(t) = φ(t)ᵀθ + e(t),  φ(t) = [−y(t−1) … −y(t−Na), u(t−nk) … u(t−nk−Nb+1), 1?]
///
/// (the model and regressor of ident/arx.hpp, eq. 3.1 of the thesis for Na = 0). The
/// estimator keeps the upper-triangular factor of the augmented regressor [Φ y]:
///
///     [Φ y] = Q [R z; 0 ρ],   θ̂ = R⁻¹ z,   ρ² = residual sum of squares
///
/// and folds new rows into it with Householder reflections — the square-root (QR) form of
/// least squares, which never squares the condition number as the normal equations ΦᵀΦ do
/// (Golub & Van Loan, Matrix Computations, 4th ed., §6.5.3; Ljung, System Identification, 1999,
/// §11.2). Rows are buffered and folded `Block` at a time: one reflector per column and block
/// costs one square root and one division, shared by `Block` rows instead of paid per row as
/// with Givens rotations.
///
/// | symbol | size           | meaning                                              |
/// |--------|----------------|------------------------------------------------------|
/// | p      | Na+Nb(+1)      | parameters (compile time)                            |
/// | R      | (p+1)×(p+1)    | triangular factor of [Φ y], diagonal ≥ 0             |
/// | buffer | 2·(H + Block)  | raw u, y history, H = max(Na, MaxDelay + Nb − 1)     |
/// | nk     | 0 … MaxDelay   | dead time, chosen at run time                        |
///
/// `update(u, y)` is noexcept, O(1) amortised (2 stores per sample, O(Block·p²) flops every
/// Block samples), allocation-free. A non-finite u or y raises `Fault::non_finite_input` and
/// is treated as a gap: the rows completed before it are kept, the lag history restarts after
/// it (no row ever mixes samples across the gap). `solve()` folds the partial block and returns
/// the same `ArxFit` as `fit_arx` (condition number, rank-deficiency refusal and standard
/// errors as documented there); it allocates the fit's two small vectors, and the estimator
/// can keep updating afterwards. Memory: the object itself, O(p² + Block·p), independent of N.
/// Models the `Estimator` concept.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include <Eigen/Core>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/arx.hpp"

namespace magctl::ident {

template <Scalar S, int Na, int Nb, bool Intercept = false, int MaxDelay = 16, int Block = 32>
class StreamingArx {
  static_assert(Na >= 0 && Na < detail::arx_max_coeffs, "StreamingArx: Na must be in [0, 23]");
  static_assert(Nb >= 1 && Nb <= detail::arx_max_coeffs, "StreamingArx: Nb must be in [1, 24]");
  static_assert(MaxDelay >= 0 && MaxDelay <= max_dead_time, "StreamingArx: MaxDelay must be in [0, max_dead_time]");
  static_assert(Block >= 1, "StreamingArx: Block must be >= 1");

 public:
  using scalar_type = S;
  static constexpr int na = Na;
  static constexpr int nb = Nb;
  static constexpr bool intercept = Intercept;
  static constexpr int parameters = Na + Nb + (Intercept ? 1 : 0);
  static constexpr int block_rows = Block;

  /// An estimator for dead time nk (b0 multiplies u(t − nk)); 0 ≤ nk ≤ MaxDelay.
  [[nodiscard]] static Result<StreamingArx> make(int nk) noexcept {
    if (nk < 0 || nk > MaxDelay)
      return make_error(ErrorCode::invalid_argument, "StreamingArx: nk = ", nk, " must be in [0, MaxDelay = ",
                        MaxDelay, "]");
    return StreamingArx(nk);
  }

  /// Folds in one sample u(t), y(t).
  void update(S u, S y) noexcept {
    if (!(is_finite(u) && is_finite(y))) {
      faults_ |= Fault::non_finite_input;
      if (fill_ > history_) fold_pending();
      fill_ = 0;  // the lag history restarts after the gap
      return;
    }
    if (!u_varies_) {
      if (samples_ == 0) u_first_ = u;
      else if (std::abs(u - u_first_) > S(16) * std::numeric_limits<S>::epsilon() *
                                            std::max(std::abs(u), std::abs(u_first_)))
        u_varies_ = true;  // the tolerance of ident::is_constant
    }
    ub_[static_cast<std::size_t>(fill_)] = u;
    yb_[static_cast<std::size_t>(fill_)] = y;
    ++fill_;
    ++samples_;
    if (fill_ == history_ + Block) fold_pending();
  }

  /// The least-squares fit of every row so far (see ident/arx.hpp for the fields). Errors:
  /// insufficient_data (rows ≤ p), rank_deficient (constant input, zero column, numerical
  /// rank below p: a singular value ≤ `arx_rank_tolerance<S>(rows, p)` of the largest, the
  /// tolerance growing with the rows folded so far). The data-based zero-model check of
  /// `fit_arx` needs the record and is not made here (the factor-based one is); the warnings
  /// of `fit_arx` (few rows per parameter) are.
  [[nodiscard]] Result<ArxFit<S>> solve() {
    if (fill_ > history_) fold_pending();
    if (rows_ <= parameters)
      return make_error(ErrorCode::insufficient_data, "StreamingArx: ", rows_, " regression rows for ", parameters,
                        " parameters; need at least ", parameters + 1);
    if (!u_varies_)
      return make_error(ErrorCode::rank_deficient, "StreamingArx: the input u is constant (", u_first_,
                        " throughout), so it excites no dynamics");
    return detail::arx_from_factor<S>(r_, static_cast<Index>(rows_), orders(), "StreamingArx");
  }

  /// Forgets every sample (the dead time stays).
  void reset() noexcept {
    r_.setZero();
    fill_ = 0;
    samples_ = 0;
    rows_ = 0;
    u_first_ = S(0);
    u_varies_ = false;
    faults_ = Fault::none;
  }

  /// Finite samples accepted since construction or `reset()`.
  [[nodiscard]] std::int64_t samples() const noexcept { return samples_; }
  /// Regression rows formed so far (folded or waiting in the block buffer).
  [[nodiscard]] std::int64_t rows() const noexcept { return rows_ + std::max<Index>(0, fill_ - history_); }
  [[nodiscard]] int nk() const noexcept { return nk_; }
  [[nodiscard]] ArxOrders orders() const noexcept { return ArxOrders{Na, Nb, nk_, Intercept}; }
  /// Sticky since `reset()`: `non_finite_input` if a sample was skipped.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  /// The triangular factor [R z; 0 ρ] of the rows folded so far (the partial block excluded).
  [[nodiscard]] const Mat<S, parameters + 1, parameters + 1>& factor() const noexcept { return r_; }

 private:
  static constexpr int p1_ = parameters + 1;
  static constexpr int max_history_ = std::max(Na, MaxDelay + Nb - 1);
  static constexpr std::size_t buffer_size_ = static_cast<std::size_t>(max_history_ + Block);

  explicit StreamingArx(int nk) noexcept
      : nk_(nk), history_(std::max<Index>(Na, Index(nk) + Nb - 1)) {
    ub_.fill(S(0));
    yb_.fill(S(0));
    blk_.setZero();
    reset();
  }

  /// Builds the rows for buffer positions history_ … fill_−1, folds them into R and keeps the
  /// last history_ samples as the lags of the next rows.
  void fold_pending() noexcept {
    using Seg = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>;
    const Index m = fill_ - history_;
    const S* u = ub_.data();
    const S* y = yb_.data();
    const Index h = history_;
    for (int i = 0; i < Na; ++i) blk_.col(i).head(m) = -Seg(y + h - 1 - i, m);
    for (int k = 0; k < Nb; ++k) blk_.col(Na + k).head(m) = Seg(u + h - nk_ - k, m);
    if constexpr (Intercept) blk_.col(parameters - 1).head(m).setOnes();
    blk_.col(parameters).head(m) = Seg(y + h, m);
    if (m < Block) blk_.bottomRows(Block - m).setZero();  // zero rows leave R unchanged
    detail::householder_fold<S, p1_, Block>(r_.data(), p1_, blk_.data(), Block, Block);
    rows_ += m;
    std::copy(ub_.begin() + m, ub_.begin() + fill_, ub_.begin());
    std::copy(yb_.begin() + m, yb_.begin() + fill_, yb_.begin());
    fill_ = h;
  }

  Mat<S, p1_, p1_> r_;
  Eigen::Matrix<S, Block, p1_> blk_;  // column-major: each regressor is a contiguous column
  std::array<S, buffer_size_> ub_;
  std::array<S, buffer_size_> yb_;
  int nk_ = 0;
  Index history_ = 0;  // t0 = max(Na, nk + Nb − 1): samples before the first complete row
  Index fill_ = 0;     // samples in the buffers
  std::int64_t samples_ = 0;
  std::int64_t rows_ = 0;  // rows folded into r_
  S u_first_ = S(0);
  bool u_varies_ = false;
  Fault faults_ = Fault::none;
};

}  // namespace magctl::ident
