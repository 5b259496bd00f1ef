#pragma once
/// \file model/discretise.hpp
/// Continuous ↔ discrete state-space mappings: zero-order hold and Tustin (bilinear), with
/// their inverses.
///
/// Zero-order hold (input held constant over each sample period T):
///
///     A_d = e^{AT},   B_d = ∫₀ᵀ e^{Aτ} dτ B,   C_d = C,   D_d = D
///     computed as  exp(⎡A B⎤ T) = ⎡A_d B_d⎤        (Van Loan's block trick)
///                      ⎣0 0⎦      ⎣ 0   I ⎦
///
/// Inverse: the principal matrix logarithm of that block matrix, divided by T. It is real and
/// unique when no eigenvalue of A_d lies on the closed negative real axis (which includes 0);
/// otherwise there is no real continuous model the samples came from (or it is not unique),
/// and the inverse refuses. The round trip c2d∘d2c is the identity for |Im λ(A)| T < π.
///
/// Tustin, s ← (2/T')(z − 1)/(z + 1), with T' = T, or T' = 2 tan(ω₀T/2)/ω₀ with prewarping at
/// ω₀ (then the discrete frequency response equals the continuous one exactly at ω₀):
///
///     M = (I − A T'/2)⁻¹,  A_d = M (I + A T'/2),  B_d = M B T',  C_d = C M,  D_d = D + C M B T'/2
///
/// Inverse (closed form, needs A_d + I invertible, i.e. no discrete pole at z = −1):
///
///     W = (A_d + I)⁻¹,  A = (2/T') (A_d − I) W,  B = (2/T') W B_d,  C = 2 C_d W,  D = D_d − C_d W B_d
///
/// Sources: Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, 3rd ed., §4.3.3
/// (ZOH via the matrix exponential) and §6.3.2 (Tustin, prewarping); Åström & Wittenmark,
/// *Computer-Controlled Systems*, 3rd ed., §2.3 (sampling), §8.2 (Tustin); Van Loan, "Computing
/// integrals involving the matrix exponential", IEEE TAC 23 (1978); Higham, "The scaling and
/// squaring method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26 (2005).
///
/// | symbol      | size | meaning                              |
/// |-------------|------|--------------------------------------|
/// | A, A_d      | N×N  | continuous / discrete state matrix   |
/// | B, B_d      | N×M  | input matrix                         |
/// | C, D        | P×N, P×M | output matrix, feedthrough       |
/// | T           | —    | sample time, s (finite, > 0)         |
///
/// Implementation. The matrix exponential is Higham's scaling and squaring with the [13/13]
/// Padé approximant (the algorithm of MATLAB's `expm`; always degree 13, double-precision
/// accuracy), heap-free; the LU solves are the complete-pivoting kernel of model/detail/
/// dense.hpp. Both compile once per scalar type and size in a fraction of a second, where
/// Eigen's `.exp()` and FullPivLU cost 5–10 s per size with GCC at -O1. The logarithm is
/// Eigen's unsupported MatrixFunctions `.log()` (Schur–Parlett with inverse scaling and
/// squaring), evaluated on a dynamic-size copy: it allocates (std::list of eigenvalue clusters)
/// in any case, and one instantiation then serves every size (≈ 30 s of compile time each).
/// All arithmetic runs in at least double precision (float models are widened and the result
/// rounded once). Everything except the ZOH inverse is heap-free for fixed sizes; all functions
/// are O(N³) and never throw.
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <type_traits>

#include <Eigen/Core>
#include <unsupported/Eigen/MatrixFunctions>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/detail/dense.hpp"
#include "magctl/model/detail/eigenvalues.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

namespace detail {

template <Scalar S>
[[nodiscard]] Status check_sample_time(const char* who, S t) noexcept {
  if (!is_finite(t)) return make_error(ErrorCode::non_finite, who, ": sample_time = ", t, " must be finite");
  if (!(t > S(0))) return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", t, " must be > 0");
  return {};
}

/// inv = x⁻¹ (inv holds I on entry); false when x is singular by FullPivLU's rule.
template <class W, int N>
[[nodiscard]] bool inverse_in_place(Mat<W, N, N> x, Mat<W, N, N>& inv) noexcept {
  std::array<Index, N> perm{};
  return solve_full_pivot(x.data(), N, inv.data(), N, perm.data());
}

/// The 1-norm of a K×K matrix.
template <class W, int K>
[[nodiscard]] W norm_1(const Mat<W, K, K>& x) noexcept {
  return x.cwiseAbs().colwise().sum().maxCoeff();
}

/// e^X by scaling and squaring with the [13/13] Padé approximant (Higham 2005, the degree
/// MATLAB's expm uses for all but small norms; used here for every norm: one extra product at
/// most, and no per-degree code). The number of squarings s is Al-Mohy & Higham's (2009,
/// Algorithm 5.1 for degree 13): from η = min(max(d₆, d₈), max(d₈, d₁₀)), d_k = ‖X^k‖₁^{1/k}
/// (exact norms here: K is small), s = ⌈log₂(η/θ₁₃)⌉ ≥ 0, plus ℓ = ⌈log₂(α/u)/26⌉ ≥ 0 with
/// α = |c₂₇| ‖|X/2^s|²⁷‖₁ / ‖X/2^s‖₁, the leading term of the backward error. For a
/// non-normal X (‖X^k‖^{1/k} ≪ ‖X‖) this takes far fewer squarings than ‖X‖₁/θ₁₃ would —
/// each one doubles the rounding error: the ZOH block of [−1 1e8; 0 −2] needs 2 instead of 25.
template <class W, int K>
[[nodiscard]] Mat<W, K, K> expm_pade13(const Mat<W, K, K>& x) noexcept {
  constexpr W b[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
                       129060195264000.0,   10559470521600.0,    670442572800.0,     33522128640.0,
                       1323241920.0,        40840800.0,          960960.0,           16380.0,
                       182.0,               1.0};
  constexpr W theta13 = W(5.371920351148152);
  constexpr W log2_c27 = W(-116.447004251763);  // log₂((13!)² / (26! 27!))
  const W norm1 = norm_1<W, K>(x);
  if (!std::isfinite(norm1)) return Mat<W, K, K>::Constant(std::numeric_limits<W>::quiet_NaN());
  int s = 0;
  if (norm1 > theta13) {
    s = std::max(0, static_cast<int>(std::ceil(std::log2(norm1 / theta13))));  // Higham 2005: an upper bound
    const Mat<W, K, K> x2 = x * x, x4 = x2 * x2, x6 = x4 * x2, x8 = x4 * x4, x10 = x8 * x2;
    const W d6 = std::pow(norm_1<W, K>(x6), W(1) / 6), d8 = std::pow(norm_1<W, K>(x8), W(1) / 8);
    const W d10 = std::pow(norm_1<W, K>(x10), W(1) / 10);
    const W eta = std::min(std::max(d6, d8), std::max(d8, d10));
    if (std::isfinite(eta))  // else a power overflowed: keep the bound
      s = std::min(s, std::max(0, static_cast<int>(std::ceil(std::log2(eta / theta13)))));
  }
  {
    // ℓ: ‖|X/2^s|²⁷‖₁ = max of 1ᵀ|X/2^s|²⁷, by 27 vector products rescaled as they go (no overflow).
    const Mat<W, K, K> ax = (x * std::ldexp(W(1), -s)).cwiseAbs();
    const W an = norm_1<W, K>(ax);
    if (an > W(0)) {
      Eigen::Matrix<W, 1, K> v = Eigen::Matrix<W, 1, K>::Ones();
      W log2_norm = 0;
      for (int k = 0; k < 27; ++k) {
        const Eigen::Matrix<W, 1, K> next = v * ax;
        const W mx = next.maxCoeff();
        if (!(mx > W(0))) {
          log2_norm = -std::numeric_limits<W>::infinity();
          break;
        }
        v = next / mx;
        log2_norm += std::log2(mx);
      }
      const W log2_u = std::log2(std::numeric_limits<W>::epsilon() / W(2));
      const W log2_alpha = log2_c27 + log2_norm - std::log2(an);
      if (std::isfinite(log2_alpha))
        s += std::max(0, static_cast<int>(std::ceil((log2_alpha - log2_u) / W(26))));
    }
  }
  const Mat<W, K, K> a = x * std::ldexp(W(1), -s);
  const Mat<W, K, K> I = Mat<W, K, K>::Identity();
  const Mat<W, K, K> a2 = a * a, a4 = a2 * a2, a6 = a4 * a2;
  const Mat<W, K, K> u_inner = a6 * (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * I;
  const Mat<W, K, K> u = a * u_inner;
  const Mat<W, K, K> v = a6 * (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * I;
  Mat<W, K, K> den = v - u, r = u + v;
  // Row pivoting only: for a triangular A, V − U is triangular and stays so (a column exchange
  // would mix a large off-diagonal entry into the pivots: 4.5 % error on [−1 1e8; 0 −2]).
  (void)solve_partial_pivot(den.data(), K, r.data(), K);  // V − U is invertible for ‖A‖₁ ≤ θ₁₃
  for (int i = 0; i < s; ++i) {
    const Mat<W, K, K> sq = r * r;
    r = sq;
  }
  return r;
}

/// Tustin with effective period `tp` (T, or the prewarped 2 tan(ω₀T/2)/ω₀), result at period `t`.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<DiscreteStateSpace<S, N, M, P>> tustin(const ContinuousStateSpace<S, N, M, P>& sys,
                                                            WorkScalar<S> tp, S t, const char* who) noexcept {
  using W = WorkScalar<S>;
  const Mat<W, N, N> I = Mat<W, N, N>::Identity();
  const Mat<W, N, N> A = sys.A().template cast<W>();
  const Mat<W, N, M> B = sys.B().template cast<W>();
  const Mat<W, P, N> C = sys.C().template cast<W>();
  const Mat<W, P, M> D = sys.D().template cast<W>();
  Mat<W, N, N> Mi = I;
  if (!inverse_in_place<W, N>(I - A * (tp / W(2)), Mi))
    return make_error(ErrorCode::rank_deficient, who, ": I - A T/2 is singular (A has an eigenvalue at 2/T = ",
                      2.0 / static_cast<double>(tp), " 1/s); the bilinear map is undefined");
  const Mat<W, N, N> Ad = Mi * (I + A * (tp / W(2)));
  const Mat<W, N, M> Bd = Mi * B * tp;
  const Mat<W, P, N> Cd = C * Mi;
  const Mat<W, P, M> Dd = D + Cd * B * (tp / W(2));
  return DiscreteStateSpace<S, N, M, P>::make(Ad.template cast<S>(), Bd.template cast<S>(), Cd.template cast<S>(),
                                              Dd.template cast<S>(), t);
}

template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<ContinuousStateSpace<S, N, M, P>> inverse_tustin(const DiscreteStateSpace<S, N, M, P>& sys,
                                                                      WorkScalar<S> tp, const char* who) noexcept {
  using W = WorkScalar<S>;
  const Mat<W, N, N> I = Mat<W, N, N>::Identity();
  const Mat<W, N, N> Ad = sys.A().template cast<W>();
  const Mat<W, N, M> Bd = sys.B().template cast<W>();
  const Mat<W, P, N> Cd = sys.C().template cast<W>();
  const Mat<W, P, M> Dd = sys.D().template cast<W>();
  Mat<W, N, N> Wi = I;
  if (!inverse_in_place<W, N>(Ad + I, Wi))
    return make_error(ErrorCode::rank_deficient, who,
                      ": A_d + I is singular (a discrete pole at z = -1); no continuous model maps to it");
  const Mat<W, N, N> A = (Ad - I) * Wi * (W(2) / tp);
  const Mat<W, N, M> B = Wi * Bd * (W(2) / tp);
  const Mat<W, P, N> C = Cd * Wi * W(2);
  const Mat<W, P, M> D = Dd - Cd * Wi * Bd;
  return ContinuousStateSpace<S, N, M, P>::make(A.template cast<S>(), B.template cast<S>(), C.template cast<S>(),
                                                D.template cast<S>());
}

template <Scalar S>
[[nodiscard]] Result<WorkScalar<S>> prewarped_period(const char* who, S t, S prewarp_hz) noexcept {
  using W = WorkScalar<S>;
  if (!is_finite(prewarp_hz) || !(prewarp_hz > S(0)) || !(W(prewarp_hz) * W(t) < W(0.5)))
    return make_error(ErrorCode::invalid_argument, who, ": prewarp_hz = ", prewarp_hz,
                      " must be in (0, Nyquist = ", 0.5 / static_cast<double>(t), " Hz)");
  const W w0 = W(2) * std::numbers::pi_v<W> * W(prewarp_hz);
  return W(2) * std::tan(w0 * W(t) / W(2)) / w0;
}

}  // namespace detail

/// Zero-order-hold equivalent of `sys` at sample time T (seconds). Heap-free for fixed sizes.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<DiscreteStateSpace<S, N, M, P>> discretise_zoh(const ContinuousStateSpace<S, N, M, P>& sys,
                                                                    S sample_time) noexcept {
  MAGCTL_TRY(detail::check_sample_time("discretise_zoh", sample_time));
  using W = detail::WorkScalar<S>;
  Mat<W, N + M, N + M> aug = Mat<W, N + M, N + M>::Zero();
  aug.template topLeftCorner<N, N>() = sys.A().template cast<W>() * W(sample_time);
  aug.template topRightCorner<N, M>() = sys.B().template cast<W>() * W(sample_time);
  const Mat<W, N + M, N + M> e = detail::expm_pade13<W, N + M>(aug);
  if (!is_finite(e))
    return make_error(ErrorCode::non_finite, "discretise_zoh: exp(A T) overflows (sample_time = ", sample_time,
                      " is too long for the fastest unstable mode)");
  const Mat<W, N, N> Ad = e.template topLeftCorner<N, N>();
  const Mat<W, N, M> Bd = e.template topRightCorner<N, M>();
  return DiscreteStateSpace<S, N, M, P>::make(Ad.template cast<S>(), Bd.template cast<S>(), sys.C(), sys.D(),
                                              sample_time);
}

/// The continuous model whose ZOH equivalent is `sys` (principal matrix logarithm).
/// Refuses (ErrorCode::invalid_argument) when A_d has an eigenvalue that is zero or on the
/// negative real axis. Offline: allocates inside Eigen's matrix logarithm.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<ContinuousStateSpace<S, N, M, P>> continuous_from_zoh(const DiscreteStateSpace<S, N, M, P>& sys) noexcept {
  using W = detail::WorkScalar<S>;
  const Mat<W, N, N> Ad = sys.A().template cast<W>();
  // Eigenvalues whose imaginary part is below this (relative) bound count as real: a real
  // matrix's real eigenvalue comes back with a tiny imaginary part only for defective pairs.
  const W real_tol = std::sqrt(std::numeric_limits<S>::epsilon());
  const W scale = std::max(W(1), Ad.cwiseAbs().maxCoeff());
  Mat<W, N, N> work = Ad;
  std::array<W, N> re{}, im{};
  if (!detail::real_eigenvalues(work.data(), N, /*is_hessenberg=*/false, re.data(), im.data()))
    return make_error(ErrorCode::not_converged, "continuous_from_zoh: eigenvalues of A_d did not converge");
  for (Index i = 0; i < N; ++i) {
    const std::complex<W> z(re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]);
    if (std::abs(z) <= real_tol * scale)
      return make_error(ErrorCode::invalid_argument, "continuous_from_zoh: A_d has an eigenvalue at z = 0 (|z| = ",
                        static_cast<double>(std::abs(z)), "): log(A_d) does not exist");
    if (z.real() < W(0) && std::abs(z.imag()) <= real_tol * std::abs(z))
      return make_error(ErrorCode::invalid_argument, "continuous_from_zoh: A_d has an eigenvalue z = ",
                        static_cast<double>(z.real()),
                        " on the negative real axis: no real principal logarithm");
  }
  const W t = W(sys.sample_time());
  Mat<W, N + M, N + M> aug = Mat<W, N + M, N + M>::Identity();
  aug.template topLeftCorner<N, N>() = Ad;
  aug.template topRightCorner<N, M>() = sys.B().template cast<W>();
  // Eigen's Schur–Parlett logarithm, on a dynamic matrix: one instantiation serves every size
  // (it allocates in any case).
  const Eigen::Matrix<W, Eigen::Dynamic, Eigen::Dynamic> dyn = aug;
  const Mat<W, N + M, N + M> l = dyn.log();
  if (!is_finite(l))
    return make_error(ErrorCode::non_finite, "continuous_from_zoh: the matrix logarithm is not finite");
  const Mat<W, N, N> A = l.template topLeftCorner<N, N>() / t;
  const Mat<W, N, M> B = l.template topRightCorner<N, M>() / t;
  return ContinuousStateSpace<S, N, M, P>::make(A.template cast<S>(), B.template cast<S>(), sys.C(), sys.D());
}

/// Tustin (bilinear) equivalent at sample time T. Heap-free for fixed sizes.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<DiscreteStateSpace<S, N, M, P>> discretise_tustin(const ContinuousStateSpace<S, N, M, P>& sys,
                                                                       S sample_time) noexcept {
  MAGCTL_TRY(detail::check_sample_time("discretise_tustin", sample_time));
  return detail::tustin(sys, detail::WorkScalar<S>(sample_time), sample_time, "discretise_tustin");
}

/// Tustin with prewarping at `prewarp_hz` (0 < f₀ < 1/(2T)): exact frequency response at f₀.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<DiscreteStateSpace<S, N, M, P>> discretise_tustin(const ContinuousStateSpace<S, N, M, P>& sys,
                                                                       S sample_time, S prewarp_hz) noexcept {
  MAGCTL_TRY(detail::check_sample_time("discretise_tustin", sample_time));
  auto tp = detail::prewarped_period("discretise_tustin", sample_time, prewarp_hz);
  if (!tp.ok()) return tp.error();
  return detail::tustin(sys, tp.value(), sample_time, "discretise_tustin");
}

/// Inverse Tustin (closed form). Refuses when A_d has an eigenvalue at −1.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<ContinuousStateSpace<S, N, M, P>> continuous_from_tustin(const DiscreteStateSpace<S, N, M, P>& sys) noexcept {
  return detail::inverse_tustin(sys, detail::WorkScalar<S>(sys.sample_time()), "continuous_from_tustin");
}

/// Inverse of the prewarped Tustin map at `prewarp_hz`.
template <Scalar S, int N, int M, int P>
[[nodiscard]] Result<ContinuousStateSpace<S, N, M, P>> continuous_from_tustin(const DiscreteStateSpace<S, N, M, P>& sys,
                                                                              S prewarp_hz) noexcept {
  auto tp = detail::prewarped_period("continuous_from_tustin", sys.sample_time(), prewarp_hz);
  if (!tp.ok()) return tp.error();
  return detail::inverse_tustin(sys, tp.value(), "continuous_from_tustin");
}

}  // namespace magctl
