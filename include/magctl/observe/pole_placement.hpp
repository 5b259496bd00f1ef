#pragma once
/// \file observe/pole_placement.hpp
/// Observer gains by pole placement for single-output systems: the gain of Ackermann's formula,
///
///     O = [ C; C A; … ; C A^{N−1} ]                         (observability matrix)
///     φ(λ) = ∏ (λ − pᵢ) = λᴺ + α₁ λ^{N−1} + … + α_N         (desired error polynomial)
///     L = φ(A) O⁻¹ e_N,   e_N = [0 … 0 1]ᵀ                   ⇒  eig(A − L C) = {pᵢ}
///
/// computed without φ(A) or O⁻¹ (which lose digits with every power of A: 0.17 off at N = 12
/// in double, 0.1–1.3 in float at N = 6…12 on a companion model with κ(O) = 1): in at least
/// double precision, from the observer Hessenberg form of (A, C) and the Newton divided
/// differences of its closed-loop eigenvector (`detail::obs::hessenberg_gain`), then rounded to
/// S and checked — the eigenvalues of A − L C it achieves, computed by the project's kernel,
/// must be the requested ones to a stated tolerance.
///
/// Current-estimate form (error dynamics A − M C A): Ackermann on the pair (A, C A),
///     M = φ(A) (O A)⁻¹ e_N = A⁻¹ L,   ⇒  eig(A − M C A) = {pᵢ}     (needs A invertible)
///
/// s-plane poles for a discrete system are mapped by z = e^{sT}, T = `sample_time()`
/// (a pair σ ± jω maps to e^{σT}(cos ωT ± j sin ωT); |ω|T > π aliases, as sampling does).
/// For a continuous system the same formula gives the continuous observer gain H with
/// eig(A − H C) = {sᵢ} — the thesis's design (§4.3: poles −5, −5 give H = [359.43; 386.38]
/// with the printed C; the thesis prints 359.86 and 386.86, labels swapped — erratum 4).
///
/// Sources: Franklin, Powell & Workman, *Digital Control of Dynamic Systems* (3rd ed.), §8.2
/// (estimator design, Ackermann's formula for the estimator; current estimator); Miminis &
/// Paige, Int. J. Control 35 (1982), and Datta, *Numerical Methods for Linear Control Systems*
/// (2004), ch. 11 (pole placement on the Hessenberg form);
/// Ogata, *Discrete-Time Control Systems* (2nd ed.), ch. 6 (pole placement, Ackermann's formula,
/// observer design); thesis §4.3.
///
/// | symbol | size | meaning                                    |
/// |--------|------|--------------------------------------------|
/// | A      | N×N  | state matrix of the system                 |
/// | C      | 1×N  | output matrix (single output)              |
/// | poles  | N    | desired eigenvalues (complex, in pairs)    |
/// | L, M, H| N    | the returned gain (column)                 |
///
/// Rules (each broken rule is an `Error` naming it):
/// - exactly N poles (`size_mismatch`), all finite (`non_finite`);
/// - complex poles come in conjugate pairs (`invalid_argument`); a pole counts as real when
///   |Im p| ≤ 100 ε max(1, |p|) and two poles pair when they are conjugate to that tolerance;
///   repeated poles are fine;
/// - the poles are stable: |z| < 1 (discrete), Re s < 0 (continuous) (`unstable`);
/// - the observability matrix (of (A, C), or (A, C A) for the current form) has a 2-norm
///   condition number κ ≤ `max_observability_condition<S>()` = 1/√ε (`rank_deficient`, naming
///   κ): the gain then carries a relative error of about κ ε ≤ √ε — half the digits of S
///   (float: κ ≤ 2896, double: κ ≤ 6.7·10⁷). κ depends on the scaling of the states;
/// - the placed poles, eig(A − L C) for the returned (rounded) gain computed in double, of the
///   matrix and of its transpose, each within `pole_tolerance<S>()` = ε^{1/3} times max(1, |p|)
///   of a requested pole (float 4.9·10⁻³, double 6.1·10⁻⁶; an m-fold pole within its m-th
///   root) (`rank_deficient`, naming the pole wanted, the one achieved, the miss and the
///   tolerance): an assignment that sensitive cannot be trusted in S.
///
/// Offline design code: O(N³), no heap (fixed-size Eigen), `noexcept`.

#include <array>
#include <cmath>
#include <complex>
#include <initializer_list>
#include <limits>
#include <span>
#include <type_traits>

#include <Eigen/Core>
#include <Eigen/SVD>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/detail/dense.hpp"
#include "magctl/model/detail/eigenvalues.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"

namespace magctl {

/// The largest condition number of the observability matrix a design accepts: 1/√ε of S.
template <Scalar S>
[[nodiscard]] inline S max_observability_condition() noexcept {
  return S(1) / std::sqrt(std::numeric_limits<S>::epsilon());
}

namespace detail::obs {

/// A real pole (im == 0) or a conjugate pair re ± j·im (im > 0); `index` is the position of
/// (the first of) its poles in the caller's list.
template <Scalar S>
struct PoleFactor {
  S re = S(0);
  S im = S(0);
  bool pair = false;
  int index = 0;
};

template <Scalar S, int N>
struct PoleFactors {
  std::array<PoleFactor<S>, N> f{};
  int count = 0;
};

enum class Plane { z, s };

inline const char* scalar_name(int bytes) noexcept { return bytes == 4 ? "float" : "double"; }

/// Checks the count, finiteness and conjugate pairing of `poles`, grouping them into factors.
template <Scalar S, int N>
[[nodiscard]] Result<PoleFactors<S, N>> pair_poles(std::span<const std::complex<S>> poles, const char* who,
                                                   int n = N) noexcept {
  if (poles.size() != static_cast<std::size_t>(n))
    return make_error(ErrorCode::size_mismatch, who, ": ", poles.size(), " poles given for a system of order ", n,
                      " (need exactly ", n, ")");
  for (std::size_t i = 0; i < poles.size(); ++i)
    if (!is_finite(poles[i].real()) || !is_finite(poles[i].imag()))
      return make_error(ErrorCode::non_finite, who, ": pole ", i, " is not finite");

  const S eps = std::numeric_limits<S>::epsilon();
  std::array<bool, N> used{};
  PoleFactors<S, N> out;
  for (int i = 0; i < n; ++i) {
    if (used[static_cast<std::size_t>(i)]) continue;
    const std::complex<S> p = poles[static_cast<std::size_t>(i)];
    const S tol = S(100) * eps * std::max(S(1), std::abs(p));
    used[static_cast<std::size_t>(i)] = true;
    if (std::abs(p.imag()) <= tol) {
      out.f[static_cast<std::size_t>(out.count++)] = {p.real(), S(0), false, i};
      continue;
    }
    int partner = -1;
    for (int j = i + 1; j < n && partner < 0; ++j)
      if (!used[static_cast<std::size_t>(j)] && std::abs(poles[static_cast<std::size_t>(j)] - std::conj(p)) <= tol)
        partner = j;
    if (partner < 0)
      return make_error(ErrorCode::invalid_argument, who, ": pole ", i, " = ", p.real(), (p.imag() < 0 ? " - " : " + "),
                        std::abs(p.imag()), "j has no complex-conjugate partner (complex poles must come in "
                        "conjugate pairs for a real gain)");
    used[static_cast<std::size_t>(partner)] = true;
    const std::complex<S> q = poles[static_cast<std::size_t>(partner)];
    out.f[static_cast<std::size_t>(out.count++)] = {(p.real() + q.real()) / S(2),
                                                    (std::abs(p.imag()) + std::abs(q.imag())) / S(2), true, i};
  }
  return out;
}

/// Refuses poles outside the stability region of `plane`.
template <Scalar S, int N>
[[nodiscard]] Status check_stable(const PoleFactors<S, N>& pf, Plane plane, const char* who) noexcept {
  for (int k = 0; k < pf.count; ++k) {
    const auto& f = pf.f[static_cast<std::size_t>(k)];
    if (plane == Plane::z) {
      const S mag = std::hypot(f.re, f.im);
      if (!(mag < S(1)))
        return make_error(ErrorCode::unstable, who, ": pole ", f.index, " has |z| = ", mag,
                          " >= 1: the observer error would not decay");
    } else if (!(f.re < S(0))) {
      return make_error(ErrorCode::unstable, who, ": pole ", f.index, " has Re s = ", f.re,
                        " >= 0: the observer error would not decay");
    }
  }
  return {};
}

/// z = e^{sT} for every factor (a pair stays a pair; ωT = π maps onto the real axis twice).
template <Scalar S, int N>
[[nodiscard]] PoleFactors<S, N> map_s_to_z(PoleFactors<S, N> pf, S sample_time) noexcept {
  for (int k = 0; k < pf.count; ++k) {
    auto& f = pf.f[static_cast<std::size_t>(k)];
    const S mag = std::exp(f.re * sample_time);
    if (f.pair) {
      const S angle = f.im * sample_time;
      f.re = mag * std::cos(angle);
      f.im = std::abs(mag * std::sin(angle));
    } else {
      f.re = mag;
    }
  }
  return pf;
}

/// The transmission zeros of the SISO model (A, b, c, d): eigenvalues of A − b c/d when d ≠ 0,
/// else the roots of c adj(zI − A) b, whose coefficients c M_k b come from the Faddeev–LeVerrier
/// recursion M₁ = I, M_k = A M_{k−1} + a_{k−1} I (a_k of det(zI − A)). For diagnostics only.
template <Scalar S, int N>
[[nodiscard]] int model_zeros(const Mat<S, N, N>& A, const Mat<S, N, 1>& b, const Mat<S, 1, N>& c, S d,
                              std::array<std::complex<S>, capacity<N>>& out) noexcept {
  const Index n = A.rows();
  constexpr int Max = capacity<N>;
  if (d != S(0)) {
    Mat<S, N, N> az = A;
    az.noalias() -= (b * c) / d;
    std::array<S, Max> re{}, im{};
    if (!magctl::detail::real_eigenvalues(az.data(), n, false, re.data(), im.data())) return 0;
    for (Index i = 0; i < n; ++i)
      out[static_cast<std::size_t>(i)] = {re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]};
    return static_cast<int>(n);
  }
  std::array<S, Max + 1> num{};  // num[k]: coefficient of z^(n−k), k = 0..n
  Mat<S, N, N> m = Mat<S, N, N>::Identity(n, n);
  for (Index k = 1; k <= n; ++k) {
    num[static_cast<std::size_t>(k)] = (c * m * b)(0, 0);
    const Mat<S, N, N> am = A * m;
    const S ak = -am.trace() / S(k);
    m = am;
    m.diagonal().array() += ak;
  }
  Index lead = 1;
  while (lead <= n && num[static_cast<std::size_t>(lead)] == S(0)) ++lead;
  if (lead > n) return 0;
  auto poly = Polynomial<S, Max + 1>::make(
      std::span<const S>(num.data() + lead, static_cast<std::size_t>(n + 1 - lead)));
  if (!poly) return 0;
  const auto r = poly->roots();
  for (Index i = 0; i < r.size(); ++i) out[static_cast<std::size_t>(i)] = r[i];
  return static_cast<int>(r.size());
}

/// Appends why (A, c) is (nearly) unobservable: the state the null direction v of O lies on,
/// and the pole–zero pair of the model (A, b, c_model, d) that is nearest (the cancelled or
/// nearly cancelled mode), with their distance, and what to do.
template <Scalar S, int N, class V>
void explain_unobservable(Error& e, const Mat<S, N, N>& A, const Mat<S, N, 1>& b, const Mat<S, 1, N>& c_model, S d,
                          const V& v, bool unobservable, bool current, const char* var) noexcept {
  const Index n = A.rows();
  constexpr int Max = capacity<N>;
  Index state = 0;
  for (Index i = 1; i < n; ++i)
    if (std::abs(v(i)) > std::abs(v(state))) state = i;
  Mat<S, N, N> work = A;
  std::array<S, Max> re{}, im{};
  if (!magctl::detail::real_eigenvalues(work.data(), n, false, re.data(), im.data())) return;
  if (current) {  // (A, C A) also fails when A is singular: a pole at 0
    for (Index i = 0; i < n; ++i)
      if (std::hypot(re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]) <=
          S(16) * std::numeric_limits<S>::epsilon() * std::max(S(1), A.norm())) {
        e.message << ": A is singular (a pole at z = 0, e.g. a dead-time state); use the predictor form";
        return;
      }
  }
  std::array<std::complex<S>, Max> zeros{};
  const int nz = model_zeros<S, N>(A, b, c_model, d, zeros);
  S best = std::numeric_limits<S>::infinity();
  std::complex<S> pole{}, zero{};
  for (Index i = 0; i < n; ++i)
    for (int j = 0; j < nz; ++j) {
      const std::complex<S> p(re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]);
      const S dist = std::abs(p - zeros[static_cast<std::size_t>(j)]);
      if (dist < best) {
        best = dist;
        pole = p;
        zero = zeros[static_cast<std::size_t>(j)];
      }
    }
  const auto put = [&](std::complex<S> z) {
    e.message << z.real();
    if (z.imag() != S(0)) e.message << (z.imag() < S(0) ? " - " : " + ") << std::abs(z.imag()) << "j";
  };
  if (unobservable) {
    e.message << ": state " << state + 1 << " is unobservable";
    if (nz > 0) {
      e.message << ": the pole " << var << " = ";
      put(pole);
      e.message << " is cancelled by a zero at ";
      put(zero);
    }
    e.message << "; realise with realise_minimal";
  } else {
    e.message << ": weakly observable (state " << state + 1 << ")";
    if (nz > 0) {
      e.message << ": pole " << var << " = ";
      put(pole);
      e.message << " and zero ";
      put(zero);
      e.message << " are " << best << " apart";
    }
  }
}

/// What `place_gain` needs to explain a refusal: the model's b, c and d (c, not C A, in the
/// current form), and the variable of its plane.
template <Scalar S, int N>
struct DiagnosisModel {
  const Mat<S, N, 1>& b;
  const Mat<S, 1, N>& c;
  S d;
  bool current;
  const char* var;
};

/// The requested poles as n complex numbers (a pair as re ± j·im) in the work precision W,
/// in Leja order: the largest first, then each maximising the product of its distances to
/// those before it (the stable order for a Newton-form recursion).
template <class W, Scalar S, int Max>
[[nodiscard]] std::array<std::complex<W>, Max> leja_poles(const PoleFactors<S, Max>& pf, Index n) noexcept {
  std::array<std::complex<W>, Max> p{};
  Index m = 0;
  for (int k = 0; k < pf.count; ++k) {
    const auto& f = pf.f[static_cast<std::size_t>(k)];
    p[static_cast<std::size_t>(m++)] = {W(f.re), W(f.im)};
    if (f.pair) p[static_cast<std::size_t>(m++)] = {W(f.re), -W(f.im)};
  }
  for (Index k = 0; k < n; ++k) {
    Index best = k;
    W best_v = -1;
    for (Index i = k; i < n; ++i) {
      W v = k == 0 ? std::abs(p[static_cast<std::size_t>(i)]) : W(1);
      for (Index j = 0; j < k; ++j) v *= std::abs(p[static_cast<std::size_t>(i)] - p[static_cast<std::size_t>(j)]);
      if (v > best_v) {
        best_v = v;
        best = i;
      }
    }
    std::swap(p[static_cast<std::size_t>(k)], p[static_cast<std::size_t>(best)]);
  }
  return p;
}

/// The observer gain k with eig(A − k c) = `poles`, computed in W (at least double):
///
/// 1. orthogonal Q (Householder) with Qᵀ cᵀ = γ e₁ and H = Qᵀ Aᵀ Q upper Hessenberg — the
///    observer Hessenberg form of (A, c), unreduced when (A, c) is observable;
/// 2. H − e₁ fᵀ has the eigenvector x(λ) with x_n = 1 and rows 2…n of (H − λI) x = 0, so
///    x_{i−1} = (λ xᵢ − Σ_{j≥i} h_{ij} x_j) / h_{i,i−1}, a polynomial in λ, and its first row
///    asks fᵀ x(λ) = (H x(λ))₁ − λ x₁(λ) at every requested pole. Written in the Newton divided
///    differences d_k = x[λ₁, …, λ_k] (the same recursion with λ xᵢ ↦ λ_k d_{k,i} + d_{k−1,i}),
///    repeated poles need no special case (the conditions become derivatives) and nothing is
///    divided by a difference of poles: fᵀ d_k = (H d_k)₁ − λ_k d_{k,1} − d_{k−1,1}, k = 1…n,
///    an n×n system (triangular in exact arithmetic), solved with partial pivoting;
/// 3. k = Q f / γ (eig(Aᵀ − cᵀ kᵀ) = eig(A − k c)).
///
/// No powers of A and no inverse of the observability matrix are formed (Ackermann's φ(A) O⁻¹
/// gives the same gain in exact arithmetic, and loses digits with every power). Sources:
/// Miminis & Paige, "An algorithm for pole assignment of time invariant linear systems", Int.
/// J. Control 35 (1982) (the Hessenberg form, one pole at a time); Datta, *Numerical Methods
/// for Linear Control Systems* (2004), ch. 11 (the Hessenberg eigenvector method). Complex
/// poles are worked in complex arithmetic; the gain is real to rounding and its real part kept.
template <class W, int N>
[[nodiscard]] Vec<W, N> hessenberg_gain(const Mat<W, N, N>& A, const Mat<W, 1, N>& c,
                                        const std::array<std::complex<W>, capacity<N>>& poles) noexcept {
  using Cx = std::complex<W>;
  constexpr int Max = capacity<N>;
  const Index n = A.rows();
  Mat<W, N, N> h = zero_matrix<W, N, N>(n, n);  // Aᵀ, element-wise (see check_achieved)
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i) h(i, j) = A(j, i);
  Mat<W, N, N> q = Mat<W, N, N>::Identity(n, n);
  std::array<W, Max> v{};
  // A reflector P = I − 2 v vᵀ/(vᵀ v) on indices first… with P x = β e_first; applied as H ← P H P, Q ← Q P.
  const auto reflect = [&](Index first, auto&& x_at) -> W {
    W scale = 0;
    for (Index i = first; i < n; ++i) scale = std::max(scale, std::abs(x_at(i)));
    if (scale == W(0)) return W(0);
    W ss = 0;
    for (Index i = first; i < n; ++i) {
      v[static_cast<std::size_t>(i)] = x_at(i) / scale;
      ss += v[static_cast<std::size_t>(i)] * v[static_cast<std::size_t>(i)];
    }
    const W x0 = v[static_cast<std::size_t>(first)];
    const W beta = -(x0 >= W(0) ? W(1) : W(-1)) * std::sqrt(ss);
    v[static_cast<std::size_t>(first)] = x0 - beta;
    const W vv = W(2) * (ss - x0 * beta);  // ‖v‖² = ss − x0² + (x0 − β)², β² = ss
    const W tau = W(2) / (vv > W(0) ? vv : W(1));
    for (Index j = 0; j < n; ++j) {  // H ← P H (rows first…)
      W f = 0;
      for (Index i = first; i < n; ++i) f += v[static_cast<std::size_t>(i)] * h(i, j);
      f *= tau;
      for (Index i = first; i < n; ++i) h(i, j) -= f * v[static_cast<std::size_t>(i)];
    }
    for (Index i = 0; i < n; ++i) {  // H ← H P, Q ← Q P (columns first…)
      W f = 0, g = 0;
      for (Index j = first; j < n; ++j) {
        f += h(i, j) * v[static_cast<std::size_t>(j)];
        g += q(i, j) * v[static_cast<std::size_t>(j)];
      }
      f *= tau;
      g *= tau;
      for (Index j = first; j < n; ++j) {
        h(i, j) -= f * v[static_cast<std::size_t>(j)];
        q(i, j) -= g * v[static_cast<std::size_t>(j)];
      }
    }
    return beta * scale;
  };
  const W gamma = reflect(0, [&](Index i) { return c(0, i); });
  for (Index k = 0; k + 2 < n; ++k) {
    const W sub = reflect(k + 1, [&](Index i) { return h(i, k); });
    h(k + 1, k) = sub;
    for (Index i = k + 2; i < n; ++i) h(i, k) = W(0);
  }
  // Divided differences: row k of `dt` is d_{k+1}ᵀ, rhs[k] its right-hand side.
  std::array<Cx, Max * Max> dt{};
  std::array<Cx, Max> prev{}, cur{}, rhs{};
  for (Index k = 0; k < n; ++k) {
    const Cx lam = poles[static_cast<std::size_t>(k)];
    cur[static_cast<std::size_t>(n - 1)] = k == 0 ? Cx(1) : Cx(0);
    for (Index i = n - 1; i >= 1; --i) {
      Cx acc = lam * cur[static_cast<std::size_t>(i)] + prev[static_cast<std::size_t>(i)];
      for (Index j = i; j < n; ++j) acc -= h(i, j) * cur[static_cast<std::size_t>(j)];
      cur[static_cast<std::size_t>(i - 1)] = acc / h(i, i - 1);
    }
    Cx r = -lam * cur[0] - prev[0];
    for (Index j = 0; j < n; ++j) r += h(0, j) * cur[static_cast<std::size_t>(j)];
    for (Index j = 0; j < n; ++j) dt[static_cast<std::size_t>(k + j * n)] = cur[static_cast<std::size_t>(j)];
    rhs[static_cast<std::size_t>(k)] = r;
    prev = cur;
  }
  (void)magctl::detail::solve_partial_pivot(dt.data(), n, rhs.data(), 1);
  Vec<W, N> f = zero_vector<W, N>(n);
  for (Index j = 0; j < n; ++j) f(j) = rhs[static_cast<std::size_t>(j)].real();
  Vec<W, N> k = q * f;
  k /= gamma;
  return k;
}

/// The largest miss |achieved − requested| a design may leave, relative to max(1, |p|), for a
/// simple pole: ε^{1/3} of S (float 4.9·10⁻³, double 6.1·10⁻⁶); a pole requested m times
/// (a Jordan block, whose computed eigenvalues split by about δ^{1/m} for a perturbation δ)
/// may miss by its m-th root.
template <Scalar S>
[[nodiscard]] inline S pole_tolerance() noexcept {
  return std::cbrt(std::numeric_limits<S>::epsilon());
}

/// Checks that eig(A − k c), computed in W from the gain rounded to S, are the requested poles
/// to `pole_tolerance<S>()`: each requested pole (in the caller's order) is matched to the
/// nearest unmatched eigenvalue.
template <Scalar S, class W, int N>
[[nodiscard]] Status check_achieved(const Mat<W, N, N>& A, const Mat<W, 1, N>& c, const Vec<S, N>& k,
                                    const PoleFactors<S, capacity<N>>& pf, const char* who,
                                    const char* pair_name) noexcept {
  constexpr int Max = capacity<N>;
  const Index n = A.rows();
  Mat<W, N, N> f = A;
  f.noalias() -= k.template cast<W>() * c;
  Mat<W, N, N> ft = zero_matrix<W, N, N>(n, n);  // (element-wise: GCC 12 misreads a transposed copy as uninitialised)
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i) ft(i, j) = f(j, i);
  std::array<W, Max> re{}, im{}, re_t{}, im_t{};
  if (!magctl::detail::real_eigenvalues(f.data(), n, false, re.data(), im.data()) ||
      !magctl::detail::real_eigenvalues(ft.data(), n, false, re_t.data(), im_t.data()))
    return make_error(ErrorCode::not_converged, who, ": the eigenvalues of the closed observer error dynamics of ",
                      pair_name, " did not converge: the gain cannot be checked");
  std::array<std::complex<W>, Max> want{};
  std::array<int, Max> index{};
  Index m = 0;
  for (int j = 0; j < pf.count; ++j) {
    const auto& g = pf.f[static_cast<std::size_t>(j)];
    index[static_cast<std::size_t>(m)] = g.index;
    want[static_cast<std::size_t>(m++)] = {W(g.re), W(g.im)};
    if (g.pair) {
      index[static_cast<std::size_t>(m)] = g.index;
      want[static_cast<std::size_t>(m++)] = {W(g.re), -W(g.im)};
    }
  }
  const W eps = W(std::numeric_limits<S>::epsilon());
  const W tol = W(pole_tolerance<S>());
  // The eigenvalues of F and of Fᵀ: the same in exact arithmetic, two rounding paths in the
  // kernel. A pole whose computed values differ by more than the tolerance is too
  // ill-conditioned to vouch for, and counts as missed.
  for (const bool transposed : {false, true}) {
    const std::array<W, Max>& r = transposed ? re_t : re;
    const std::array<W, Max>& q = transposed ? im_t : im;
    std::array<bool, Max> used{};
    for (Index i = 0; i < n; ++i) {
      const std::complex<W> p = want[static_cast<std::size_t>(i)];
      const W scale = std::max(W(1), std::abs(p));
      int mult = 0;
      for (Index j = 0; j < n; ++j)
        if (std::abs(want[static_cast<std::size_t>(j)] - p) <= W(100) * eps * scale) ++mult;
      Index best = -1;
      W dist = std::numeric_limits<W>::infinity();
      for (Index j = 0; j < n; ++j) {
        if (used[static_cast<std::size_t>(j)]) continue;
        const W d = std::abs(std::complex<W>(r[static_cast<std::size_t>(j)], q[static_cast<std::size_t>(j)]) - p);
        if (best < 0 || d < dist) {
          best = j;
          dist = d;
        }
      }
      used[static_cast<std::size_t>(best)] = true;
      const W allowed = std::pow(tol, W(1) / W(mult)) * scale;
      if (dist <= allowed) continue;
      const std::complex<W> got(r[static_cast<std::size_t>(best)], q[static_cast<std::size_t>(best)]);
      return make_error(ErrorCode::rank_deficient, who, ": the placed poles miss: pole ", index[static_cast<std::size_t>(i)],
                        " wanted ", p.real(), (p.imag() < 0 ? " - " : " + "), std::abs(p.imag()), "j, achieved ",
                        got.real(), (got.imag() < 0 ? " - " : " + "), std::abs(got.imag()), "j (miss ", dist, " > ",
                        allowed, ", tolerance eps^(1/3) = ", tol, " of ", scalar_name(static_cast<int>(sizeof(S))),
                        mult > 1 ? " to the power 1/multiplicity" : "", ", times max(1, |p|)): the assignment for ",
                        pair_name, " is too ill-conditioned");
    }
  }
  return {};
}

/// The gain for the pair (A, c) (c = C, or C A in the current form) placing `pf`: refuses a
/// pair whose observability matrix O = [c; c A; …] has κ(O) > 1/√ε of S (explaining why), then
/// computes the gain in at least double (`hessenberg_gain`), rounds it to S and checks the
/// eigenvalues it achieves (`check_achieved`). `pair_name` labels the pair in errors. N may be
/// a capacity: the order is then A's run-time size (every matrix inline).
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_gain(const Mat<S, N, N>& A, const Mat<S, 1, N>& c,
                                           const PoleFactors<S, capacity<N>>& pf, const char* who,
                                           const char* pair_name, const DiagnosisModel<S, N>& model) noexcept {
  using W = magctl::detail::WorkScalar<S>;
  const Index n = A.rows();
  Mat<S, N, N> o = zero_matrix<S, N, N>(n, n);
  o.row(0) = c;
  for (Index i = 1; i < n; ++i) o.row(i) = o.row(i - 1) * A;

  const S limit = max_observability_condition<S>();
  if (!is_finite(o))
    return make_error(ErrorCode::non_finite, who, ": the observability matrix of ", pair_name,
                      " overflowed (powers of A too large for ", scalar_name(static_cast<int>(sizeof(S))), ")");
  // O is square: a run-time-size O needs no QR preconditioner (Eigen would instantiate one,
  // a column-pivoting QR, for every dynamic size — compile time, no benefit).
  using Svd = std::conditional_t<is_capacity<N>, Eigen::JacobiSVD<Mat<S, N, N>, Eigen::NoQRPreconditioner>,
                                 Eigen::JacobiSVD<Mat<S, N, N>>>;
  Svd svd(o, Eigen::ComputeFullV);
  if (svd.info() != Eigen::Success)
    return make_error(ErrorCode::not_converged, who, ": the SVD of the observability matrix failed");
  const Vec<S, N> sv = svd.singularValues();
  const S smin = sv(n - 1);
  const S cond = smin > S(0) ? sv(0) / smin : std::numeric_limits<S>::infinity();
  if (!(cond <= limit)) {
    Error e = make_error(ErrorCode::rank_deficient, who, ": the observability matrix of ", pair_name,
                         " has condition number ", cond, " > ", limit, " (1/sqrt(eps))");
    // Unobservable when the smallest singular value is at the rounding level of the largest.
    const bool unobservable = !(cond <= S(1) / (S(16) * S(n) * std::numeric_limits<S>::epsilon()));
    explain_unobservable<S, N>(e, A, model.b, model.c, model.d, svd.matrixV().col(n - 1), unobservable,
                               model.current, model.var);
    return e;
  }

  const Mat<W, N, N> aw = A.template cast<W>();
  const Mat<W, 1, N> cw = c.template cast<W>();
  const Vec<W, N> kw = hessenberg_gain<W, N>(aw, cw, leja_poles<W>(pf, n));
  const Vec<S, N> gain = kw.template cast<S>();
  if (!is_finite(gain))
    return make_error(ErrorCode::non_finite, who, ": the gain overflowed (poles or model too large for ",
                      scalar_name(static_cast<int>(sizeof(S))), ")");
  MAGCTL_TRY((check_achieved<S, W, N>(aw, cw, gain, pf, who, pair_name)));
  return gain;
}

template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_discrete(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                               const PoleFactors<S, capacity<N>>& z, ObserverForm form,
                                               const char* who) noexcept {
  MAGCTL_TRY(check_stable(z, Plane::z, who));
  const bool current = form == ObserverForm::current;
  const DiagnosisModel<S, N> dm{sys.B(), sys.C(), sys.D()(0, 0), current, "z"};
  if (!current) return place_gain<S, N>(sys.A(), sys.C(), z, who, "(A, C)", dm);
  const Mat<S, 1, N> ca = sys.C() * sys.A();
  return place_gain<S, N>(sys.A(), ca, z, who, "(A, C A) (the current form also needs A invertible)", dm);
}

/// Real poles as complex numbers, into an array of the capacity, after checking their count.
template <Scalar S, int Max>
[[nodiscard]] Result<std::array<std::complex<S>, Max>> real_poles(std::span<const S> poles, Index n,
                                                                 const char* who) noexcept {
  if (poles.size() != static_cast<std::size_t>(n))
    return make_error(ErrorCode::size_mismatch, who, ": ", poles.size(), " poles given for a system of order ", n,
                      " (need exactly ", n, ")");
  std::array<std::complex<S>, Max> out{};
  for (std::size_t i = 0; i < poles.size(); ++i) out[i] = std::complex<S>(poles[i], S(0));
  return out;
}

}  // namespace detail::obs

/// Observer gain for a discrete system from z-plane poles: L with eig(A − L C) = `z_poles`
/// (predictor form), or M with eig(A − M C A) = `z_poles` (current form). N may be a capacity
/// `up_to<Max>`: exactly `sys.order()` poles are then needed.
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                                     std::type_identity_t<std::span<const std::complex<S>>> z_poles,
                                                     ObserverForm form = ObserverForm::predictor) noexcept {
  constexpr const char* who = "place_observer_poles";
  auto z = detail::obs::pair_poles<S, capacity<N>>(z_poles, who, static_cast<int>(sys.order()));
  if (!z.ok()) return z.error();
  return detail::obs::place_discrete(sys, *z, form, who);
}

/// As above from real poles: a braced list `{0.5, 0.5}` or a span/array of S.
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                                     std::type_identity_t<std::span<const S>> z_poles,
                                                     ObserverForm form = ObserverForm::predictor) noexcept {
  auto c = detail::obs::real_poles<S, capacity<N>>(z_poles, sys.order(), "place_observer_poles");
  if (!c) return c.error();
  return place_observer_poles(sys, std::span<const std::complex<S>>(c->data(), z_poles.size()), form);
}
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                                     std::initializer_list<std::type_identity_t<S>> z_poles,
                                                     ObserverForm form = ObserverForm::predictor) noexcept {
  return place_observer_poles(sys, std::span<const S>(z_poles.begin(), z_poles.size()), form);
}

/// Observer gain for a discrete system from s-plane poles, each mapped by z = e^{sT} with
/// T = `sys.sample_time()`; otherwise as `place_observer_poles`.
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles_from_s(
    const DiscreteStateSpace<S, N, 1, 1>& sys, std::type_identity_t<std::span<const std::complex<S>>> s_poles,
    ObserverForm form = ObserverForm::predictor) noexcept {
  constexpr const char* who = "place_observer_poles_from_s";
  auto s = detail::obs::pair_poles<S, capacity<N>>(s_poles, who, static_cast<int>(sys.order()));
  if (!s.ok()) return s.error();
  MAGCTL_TRY(detail::obs::check_stable(*s, detail::obs::Plane::s, who));
  return detail::obs::place_discrete(sys, detail::obs::map_s_to_z(*s, sys.sample_time()), form, who);
}

/// As above from real s-plane poles: a braced list, or an array such as
/// `presets::mou2002::observer_s_poles<S>`.
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles_from_s(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                                            std::type_identity_t<std::span<const S>> s_poles,
                                                            ObserverForm form = ObserverForm::predictor) noexcept {
  auto c = detail::obs::real_poles<S, capacity<N>>(s_poles, sys.order(), "place_observer_poles_from_s");
  if (!c) return c.error();
  return place_observer_poles_from_s(sys, std::span<const std::complex<S>>(c->data(), s_poles.size()), form);
}
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles_from_s(const DiscreteStateSpace<S, N, 1, 1>& sys,
                                                            std::initializer_list<std::type_identity_t<S>> s_poles,
                                                            ObserverForm form = ObserverForm::predictor) noexcept {
  return place_observer_poles_from_s(sys, std::span<const S>(s_poles.begin(), s_poles.size()), form);
}

/// Continuous observer gain H with eig(A − H C) = `s_poles` (Re s < 0), for
/// x̂' = A x̂ + B u + H (y − C x̂ − D u).
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const ContinuousStateSpace<S, N, 1, 1>& sys,
                                                     std::type_identity_t<std::span<const std::complex<S>>> s_poles) noexcept {
  constexpr const char* who = "place_observer_poles";
  auto s = detail::obs::pair_poles<S, capacity<N>>(s_poles, who, static_cast<int>(sys.order()));
  if (!s.ok()) return s.error();
  MAGCTL_TRY(detail::obs::check_stable(*s, detail::obs::Plane::s, who));
  const detail::obs::DiagnosisModel<S, N> dm{sys.B(), sys.C(), sys.D()(0, 0), false, "s"};
  return detail::obs::place_gain<S, N>(sys.A(), sys.C(), *s, who, "(A, C)", dm);
}
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const ContinuousStateSpace<S, N, 1, 1>& sys,
                                                     std::type_identity_t<std::span<const S>> s_poles) noexcept {
  auto c = detail::obs::real_poles<S, capacity<N>>(s_poles, sys.order(), "place_observer_poles");
  if (!c) return c.error();
  return place_observer_poles(sys, std::span<const std::complex<S>>(c->data(), s_poles.size()));
}
template <Scalar S, int N>
[[nodiscard]] Result<Vec<S, N>> place_observer_poles(const ContinuousStateSpace<S, N, 1, 1>& sys,
                                                     std::initializer_list<std::type_identity_t<S>> s_poles) noexcept {
  return place_observer_poles(sys, std::span<const S>(s_poles.begin(), s_poles.size()));
}

}  // namespace magctl
