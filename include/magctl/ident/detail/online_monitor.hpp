#pragma once
/// \file ident/detail/online_monitor.hpp
/// What the online estimators (ident/online_arx.hpp, ident/online_pi.hpp) share: the per-sample
/// status flags, the persistent-excitation monitor, the innovation (glitch) gate and the sample
/// range gate. The equations are documented in ident/online_arx.hpp; this file holds the code.
///
/// Excitation monitor. The forgetting-weighted mean information matrix of the regressors,
///
///     R(t) = μ R(t−1) + (1 − μ) φ(t) φ(t)ᵀ,   R(0) = 0,
///
/// is tested each sample for
///   (1) power: R_ii ≥ min_power for the "input" components i (the regressor entries that the
///       input drives: u-lags in ARX, the linear term in PI), and
///   (2) richness: λ_min(C) > ε for the correlation matrix C = D^{−1/2} R D^{−1/2}, D = diag R,
///       decided exactly by the LDLᵀ factorisation of R − εD, which is congruent to C − εI
///       (all pivots > 0 iff λ_min(C) > ε): O(p³/6) multiply-adds, p divisions, no square
///       roots, no eigenvalues, no heap.
/// (1) carries the units of the signal, (2) is dimensionless: C is unchanged by a scaling of
/// any regressor component, so one ε serves volts and micrometres alike.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include <Eigen/Core>

#include "magctl/core/types.hpp"

namespace magctl::ident {

/// What one `update` of an online estimator did (bit flags; several may be set).
enum class OnlineFlag : std::uint8_t {
  none = 0,
  updated = 1u << 0,          ///< the sample was folded into the recursive estimator
  frozen = 1u << 1,           ///< the regressor was not persistently exciting: no update
  projected = 1u << 2,        ///< the updated estimate was not physical: the published one was kept (ARX) or projected (PI)
  skipped = 1u << 3,          ///< a non-finite or out-of-range sample: not used (ARX: the lag history restarts)
  glitch = 1u << 4,           ///< the prediction error exceeded the innovation gate: sample rejected
  filling = 1u << 5,          ///< too little history for a regressor, or still in the warm-up
  ill_conditioned = 1u << 6,  ///< the recursive least squares refused the update (overflow, lost definiteness)
};

[[nodiscard]] constexpr OnlineFlag operator|(OnlineFlag a, OnlineFlag b) noexcept {
  return static_cast<OnlineFlag>(static_cast<std::uint8_t>(a) | static_cast<std::uint8_t>(b));
}
[[nodiscard]] constexpr OnlineFlag operator&(OnlineFlag a, OnlineFlag b) noexcept {
  return static_cast<OnlineFlag>(static_cast<std::uint8_t>(a) & static_cast<std::uint8_t>(b));
}
constexpr OnlineFlag& operator|=(OnlineFlag& a, OnlineFlag b) noexcept { return a = a | b; }
/// True if any flag of `mask` is set in `flags`.
[[nodiscard]] constexpr bool has(OnlineFlag flags, OnlineFlag mask) noexcept { return (flags & mask) != OnlineFlag::none; }

/// Counts of what the estimator did since construction or `reset()` (for logging).
struct OnlineCounts {
  std::int64_t samples = 0;    ///< update() calls
  std::int64_t updates = 0;    ///< samples folded into the estimator
  std::int64_t frozen = 0;     ///< samples not used for lack of excitation
  std::int64_t projected = 0;  ///< updates whose estimate was not physical
  std::int64_t skipped = 0;    ///< non-finite or out-of-range samples
  std::int64_t glitches = 0;   ///< samples rejected by the innovation gate
};

/// The largest sample magnitude the online estimators accept by default: 2^(max_exponent/4)
/// (2^256 in double, 2^32 in float), so that φφᵀ, its window sum and φᵀPφ stay finite.
template <Scalar S>
[[nodiscard]] inline S online_max_magnitude() noexcept {
  return std::ldexp(S(1), std::numeric_limits<S>::max_exponent / 4);
}

namespace detail {

/// The persistent-excitation monitor of the file comment, over P regressor components of
/// which [InLo, InHi) are the input-driven ones whose power is checked.
template <Scalar S, int P>
class ExcitationMonitor {
 public:
  using Vector = Vec<S, P>;
  using Matrix = Mat<S, P, P>;

  ExcitationMonitor() noexcept = default;
  ExcitationMonitor(S mu, S min_power, S min_excitation, int in_lo, int in_hi) noexcept
      : mu_(mu), min_power_(min_power), eps_(min_excitation), in_lo_(in_lo), in_hi_(in_hi) {
    reset();
  }

  void reset() noexcept {
    r_.setZero();
    excited_ = false;
  }

  /// Folds φ into R and re-tests (1) and (2).
  bool update(const Vector& phi) noexcept {
    const S g = S(1) - mu_;
    for (int j = 0; j < P; ++j)
      for (int i = j; i < P; ++i) r_(i, j) = mu_ * r_(i, j) + g * (phi[i] * phi[j]);
    excited_ = test();
    return excited_;
  }

  [[nodiscard]] bool excited() const noexcept { return excited_; }
  /// The smallest windowed mean power R_ii over the input-driven components.
  [[nodiscard]] S input_power() const noexcept {
    S m = std::numeric_limits<S>::infinity();
    for (int i = in_lo_; i < in_hi_; ++i) m = std::min(m, r_(i, i));
    return m;
  }
  /// R (lower triangle stored; mirrored here).
  [[nodiscard]] Matrix information() const noexcept {
    Matrix m = r_.template selfadjointView<Eigen::Lower>();
    return m;
  }

 /// λ_min of the correlation matrix C (0 if a diagonal entry is 0), by bisection on the
  /// Cholesky test to 1e-9 (C has unit diagonal, so 0 ≤ λ_min ≤ 1): 30 factorisations, for
  /// logging and for choosing min_excitation, not for the per-sample path.
  [[nodiscard]] S correlation_min_eigenvalue() const noexcept {
    W lo = W(0), hi = W(1);
    if (!exceeds(lo)) return S(0);
    for (int it = 0; it < 30; ++it) {
      const W mid = (lo + hi) / W(2);
      if (exceeds(mid)) lo = mid; else hi = mid;
    }
    return S(lo);
  }

 private:
  // In at least double: float's 24 bits would blur ε = 1e-4 on a 10-component matrix.
  using W = std::conditional_t<(sizeof(S) < sizeof(double)), double, S>;

  bool test() const noexcept {
    if (!(input_power() >= min_power_)) return false;
    return exceeds(W(eps_));
  }

  /// True iff λ_min(C) > eps. C − εI = D^{−1/2}(R − εD)D^{−1/2} is congruent to R − εD, so
  /// the test is an LDLᵀ factorisation of R − εD with every pivot > 0: no square roots, one
  /// division per pivot, and no normalisation of R.
  bool exceeds(W eps) const noexcept {
    std::array<W, P * P> l{};  // l[i*P + k] = L(i, k) d_k (unit L times the pivot: one product less)
    std::array<W, P> inv_d{};
    for (int j = 0; j < P; ++j) {
      const auto uj = static_cast<std::size_t>(j);
      W d = (W(1) - eps) * W(r_(j, j));
      for (int k = 0; k < j; ++k) d -= l[uj * P + static_cast<std::size_t>(k)] * l[uj * P + static_cast<std::size_t>(k)] * inv_d[static_cast<std::size_t>(k)];
      if (!(d > W(0)) || !std::isfinite(d)) return false;
      inv_d[uj] = W(1) / d;
      for (int i = j + 1; i < P; ++i) {
        const auto ui = static_cast<std::size_t>(i);
        W v = W(r_(i, j));
        for (int k = 0; k < j; ++k) v -= l[ui * P + static_cast<std::size_t>(k)] * l[uj * P + static_cast<std::size_t>(k)] * inv_d[static_cast<std::size_t>(k)];
        l[ui * P + uj] = v;
      }
    }
    return true;
  }

  S mu_ = S(0.99), min_power_ = S(0), eps_ = S(0);
  int in_lo_ = 0, in_hi_ = 0;
  Matrix r_ = Matrix::Zero();
  bool excited_ = false;
};

/// The innovation gate: a sample whose a-priori error e has e² > k² s² is a glitch, where s² is
/// the forgetting-weighted mean of the accepted squared errors, s²(t) = ν s²(t−1) + (1 − ν) e².
/// At most `max_run` consecutive samples are rejected: an error that is still large after that
/// is a change of the plant, not a glitch; it is let through and s² restarts from it, so the
/// estimator tracks the change.
template <Scalar S>
class InnovationGate {
 public:
  InnovationGate() noexcept = default;
  InnovationGate(S k, int max_run, S nu, int warmup) noexcept : k2_(k * k), nu_(nu), max_run_(max_run), warmup_(warmup) {}

  void reset() noexcept {
    s2_ = S(0);
    seen_ = 0;
    run_ = 0;
  }

  /// True if e is to be rejected; otherwise e² is folded into the scale.
  bool reject(S e) noexcept {
    const S e2 = e * e;
    const S bound = k2_ * s2_;  // NaN for k = inf and s² = 0: the comparison below is false
    if (seen_ >= warmup_ && e2 > bound) {
      if (run_ < max_run_) {
        ++run_;
        return true;
      }
      s2_ = e2;  // persisted: the plant changed
    } else {
      s2_ = seen_ == 0 ? e2 : nu_ * s2_ + (S(1) - nu_) * e2;
    }
    run_ = 0;
    ++seen_;
    return false;
  }

  [[nodiscard]] S scale() const noexcept { return std::sqrt(s2_); }

 private:
  S k2_ = std::numeric_limits<S>::infinity();
  S nu_ = S(0.99);
  S s2_ = S(0);
  int max_run_ = 0, warmup_ = 0;
  std::int64_t seen_ = 0;
  int run_ = 0;
};

}  // namespace detail
}  // namespace magctl::ident
