#pragma once
/// \file control/equivalent_control.hpp
/// The equivalent control Ueq: the input that puts the model's output exactly on the
/// reference, computed from an estimate x̂ of the model's state (thesis eq. 4.11, corrected).
///
/// Model  x(k+1) = A x(k) + B u(k),  y(k) = C x(k) + D u(k)  (SISO, N states).
///
/// - D ≠ 0 (the thesis's delay-free reading, eq. 3.10/4.10): y(k) = C x(k) + D u(k), so
///       Ueq(k) = (r(k) − C x̂(k)) / D                                  horizon h = 0
///   Thesis eq. 4.11 writes (y − 2.1628 x̂1 + 1.9827 x̂2)/7.5615 with y the *desired* output;
///   x̂ must come from an observer whose innovation includes D u (erratum 5), and x̂(k) must not
///   depend on u(k) (the controller passes x̂(k|k−1)).
/// - D = 0 (the faithful reading with dead time, relative degree ρ ≥ 1): u(k) first reaches
///   the output ρ samples later, y(k+ρ) = C A^ρ x(k) + C A^(ρ−1) B u(k) (the Markov
///   parameters C A^i B vanish for i < ρ − 1), so the one-step (ρ-step) ahead inverse is
///       Ueq(k) = (r(k+ρ) − C A^ρ x̂(k)) / (C A^(ρ−1) B)                 horizon h = ρ
///   ρ = 1 is the usual one-step-ahead inverse (C B ≠ 0); the thesis's 3-sample dead time
///   realised as delay states gives ρ = 3. The caller must supply the reference h samples
///   ahead (a known trajectory), or accept an h-sample lag.
///
/// Either way Ueq = (r(k+h) − g x̂(k)) / d with d = D or C A^(ρ−1) B and g = C or C A^ρ;
/// `make` precomputes g/d and 1/d, so the per-sample cost is N multiply-adds and no division.
///
/// Applying Ueq with x̂ = x makes the closed loop run on the model's zero dynamics
///     x(k+1) = (A − B g/d) x(k) + B r(k+h)/d,
/// whose eigenvalues are the transmission zeros of the model (plus ρ at z = 0). `make`
/// refuses a model with a zero on or outside the unit circle (non-minimum phase: the inverse
/// is unbounded) with `ErrorCode::unstable`. A Markov parameter counts as zero when it is
/// below 64 ε ‖C‖ ‖A^i‖ ‖B‖ (ε of the scalar type); D counts as zero only when it is exactly 0.
///
/// | symbol | size | meaning                                      |
/// |--------|------|----------------------------------------------|
/// | x̂      | N    | state estimate x̂(k|k−1) (observer output)    |
/// | r      | 1    | reference h samples ahead, r(k+h)            |
/// | g      | 1×N  | C (D ≠ 0) or C A^ρ (D = 0), divided by d      |
/// | d      | 1    | D or C A^(ρ−1) B: the input's gain to y(k+h)  |
///
/// N may be a capacity `up_to<Max>` (a model of run-time order).
/// `compute` is O(N), `noexcept`, allocation-free, stateless. Source: Utkin, *Sliding Modes in
/// Control and Optimization* (1992), ch. 2 (equivalent control); Slotine & Li (1991) §7.1;
/// Åström & Wittenmark, *Computer-Controlled Systems* (1997), §5.5 (one-step-ahead / deadbeat
/// inverse of a discrete model).

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

template <Scalar S, int N>
class EquivalentControl {
 public:
  using scalar_type = S;
  static constexpr int state_dim = N;
  using Model = DiscreteStateSpace<S, N, 1, 1>;

  /// Derives the inverse from the model; refuses models whose input never reaches the output
  /// within N samples (`rank_deficient`) and non-minimum-phase models (`unstable`).
  [[nodiscard]] static Result<EquivalentControl> make(const Model& model) noexcept {
    const auto& A = model.A();
    const Vec<S, N> B = model.B().col(0);
    const RowVec<S, N> C = model.C().row(0);
    const S D = model.D()(0, 0);
    EquivalentControl ec;
    RowVec<S, N> g;
    S d;
    if (D != S(0)) {
      ec.horizon_ = 0;
      g = C;
      d = D;
    } else {
      // Smallest ρ ≥ 1 with C A^(ρ−1) B ≠ 0 (relative to the norms involved).
      RowVec<S, N> cak = C;  // C A^(i)
      const Index n = model.order();
      Mat<S, N, N> ak = Mat<S, N, N>::Identity(n, n);
      int rho = 0;
      S markov = S(0);
      const S tol_scale = S(64) * std::numeric_limits<S>::epsilon() * C.norm() * B.norm();
      for (Index i = 0; i < n; ++i) {
        markov = cak.dot(B);
        if (std::abs(markov) > tol_scale * ak.norm()) {
          rho = static_cast<int>(i) + 1;
          break;
        }
        cak = (cak * A).eval();
        ak = (ak * A).eval();
      }
      if (rho == 0)
        return make_error(ErrorCode::rank_deficient,
                          "EquivalentControl: D = 0 and C A^i B = 0 for i < N = ", n,
                          ": the input never reaches the output (relative degree undefined)");
      ec.horizon_ = rho;
      g = (cak * A).eval();  // C A^ρ
      d = markov;            // C A^(ρ−1) B
    }
    ec.input_gain_ = d;
    ec.inv_gain_ = S(1) / d;
    ec.state_gain_ = g * ec.inv_gain_;
    if (!is_finite(ec.inv_gain_) || !is_finite(ec.state_gain_))
      return make_error(ErrorCode::rank_deficient, "EquivalentControl: input gain d = ", d,
                        " is too small to invert in this scalar type");
    // Zero dynamics A − B g/d must be strictly stable.
    const Mat<S, N, N> az = A - B * ec.state_gain_;
    // Heap-free (core/spectral.hpp): Eigen's EigenSolver would pull malloc into firmware.
    S worst;
    if constexpr (is_capacity<N>) {
      // n×n inside a Max×Max block diagonal [az 0; 0 0]: the same spectral radius.
      Mat<S, capacity<N>, capacity<N>> padded = Mat<S, capacity<N>, capacity<N>>::Zero();
      padded.topLeftCorner(az.rows(), az.cols()) = az;
      worst = spectral_radius_of<S, capacity<N>>(padded);
    } else {
      worst = spectral_radius_of<S, N>(az);
    }
    ec.zero_radius_ = worst;
    if (!(worst < S(1)))
      return make_error(ErrorCode::unstable, "EquivalentControl: the model has a zero with |z| = ", worst,
                        " >= 1 (non-minimum phase): inverting it would be unbounded");
    return ec;
  }

  /// Ueq(k) = (r(k+h) − g x̂(k)) / d.
  [[nodiscard, gnu::always_inline]] S compute(S reference_ahead, const Vec<S, N>& estimate) const noexcept {
    return detail::scaled_minus_dot(inv_gain_, reference_ahead, state_gain_, estimate);
  }

  /// h: how many samples ahead the reference must be (0 when D ≠ 0, else the relative degree ρ).
  [[nodiscard]] int horizon() const noexcept { return horizon_; }
  /// d = D or C A^(ρ−1) B.
  [[nodiscard]] S input_gain() const noexcept { return input_gain_; }
  /// g/d (the row that multiplies x̂).
  [[nodiscard]] const RowVec<S, N>& state_gain() const noexcept { return state_gain_; }
  /// Largest |z| of the zero dynamics A − B g/d (< 1 for every made object).
  [[nodiscard]] S zero_radius() const noexcept { return zero_radius_; }

 private:
  EquivalentControl() noexcept = default;

  RowVec<S, N> state_gain_ = zero_matrix<S, 1, N>(1, 0);
  S inv_gain_ = S(0);
  S input_gain_ = S(0);
  S zero_radius_ = S(0);
  int horizon_ = 0;
};

}  // namespace magctl
