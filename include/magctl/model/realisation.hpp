#pragma once
/// \file model/realisation.hpp
/// State-space realisations of a discrete transfer function with dead time,
///
///     y(t) = B(q)/F(q) · u(t − nk),   B = b0 + b1 q⁻¹ + … + bN q⁻ᴺ,   F = 1 + f1 q⁻¹ + … + fN q⁻ᴺ
///
/// i.e. G(z) = (b0 zᴺ + b1 zᴺ⁻¹ + … + bN) / (zᴺ + f1 zᴺ⁻¹ + … + fN) · z⁻ⁿᵏ. The delay-free part
/// is biproper: D = b0 and the strictly proper remainder has numerator coefficients
/// cᵢ = bᵢ − b0 fᵢ (i = 1..N). Source: Franklin, Powell & Workman, *Digital Control of Dynamic
/// Systems*, §4.3 (canonical forms); Kailath, *Linear Systems*, §2.1. The thesis's eq. 3.10 is
/// the controllable form of its model (docs/thesis.md, corrections 2, 3, 9).
///
/// Controllable canonical form (companion matrix with F in its first row):
///
///     A = ⎡−f1 −f2 … −fN⎤   B = ⎡1⎤   C = [c1 c2 … cN]   D = b0
///         ⎢ 1   0  …  0 ⎥       ⎢0⎥
///         ⎢    ⋱      ⋮ ⎥       ⎢⋮⎥
///         ⎣ 0  …   1  0 ⎦       ⎣0⎦
///
/// Observable canonical form (the dual): A_o = Aᵀ, B_o = Cᵀ, C_o = Bᵀ = [1 0 … 0], D = b0.
///
/// Dead time nk, two ways:
/// - `realise<N>(b, f, nk, T)` returns the N-state realisation of B/F and `dead_time = nk`
///   beside it; `DelayedPlant` runs it behind a fixed-capacity `DelayLine`.
/// - `realise_with_delay_states<N, Nk>(b, f, T)` returns one (N+Nk)-state model: the N plant
///   states followed by the delay chain ξ = [u(k−1), …, u(k−Nk)], with D = 0 when Nk > 0.
///
/// - `realise_minimal<Max>(b, f, nk, T)` (or from an identified model with members a, b, f, nk,
///   such as `ident::PolyModel`) returns the *minimal* realisation of q⁻ⁿᵏ B/F, dead time
///   included, as a `DiscreteStateSpace<S, up_to<Max>>` whose order is decided at run time.
///
/// ## The minimal order with dead time (what `realise_minimal` builds)
/// Trim B and F: F = f0 + … + f_nf q⁻ⁿᶠ with f_nf ≠ 0 (nf = ord F); B's first nonzero
/// coefficient is b_j, its last b_m. Leading zeros are dead time: nk' = nk + j, and
/// B' = b_j + … + b_m q⁻⁽ᵐ⁻ʲ⁾ has nb' = m − j + 1 coefficients (MATLAB's nb after trimming),
/// b'_0 ≠ 0. In z, with d = max(nf, nk' + nb' − 1),
///
///     G(z) = q⁻ⁿᵏ' B'/F = z^(d−nk'−nb'+1) (b'_0 z^(nb'−1) + … + b'_(nb'−1)) / (z^(d−nf) (f0 z^nf + … + f_nf))
///
/// Both brackets are nonzero at z = 0 (b'_(nb'−1) = b_m ≠ 0, f_nf ≠ 0), and one of the two
/// powers of z is z⁰ (d is the larger of the two exponents it is made from), so numerator and
/// denominator share no root at z = 0: the denominator's degree d is the McMillan degree, the
/// minimal number of states, unless B' and F share a root elsewhere (a cancellation of the
/// identified model itself, not of its structure). Hence
///
///     n_min = max(nf, nk' + nb' − 1)          (nk' = nk + leading zeros, nb' = trimmed count)
///
/// Read as a count: B'/F alone has nf states, and when nb' ≤ nf its numerator in z,
/// b'_0 z^nf + … + b'_(nb'−1) z^(nf−nb'+1), has nf − nb' + 1 roots at z = 0. Each of the nk'
/// delays adds a pole at z = 0 and each of those zeros cancels one, so
///
///     n_min = nf + max(0, nk' − (nf − nb' + 1))      (nb' ≤ nf)
///
/// — the statement "N + nk − (nf − nb + 1) where that applies" with N = nf: nf + nk − (nf − nb + 1)
/// = nk + nb − 1 when nk > nf − nb + 1, and nf otherwise. As nf − nb' + 1 ≥ 1, the delay-free
/// part always absorbs at least one delay. With nb' − 1 > nf (a long numerator) n_min = nk' + nb' − 1: the FIR part dominates.
/// Examples: BJ nb = 2, nf = 2, nk = 2: 3 states; nb = 1, nf = 3, nk = 2: 3; ARX nb = 4,
/// na = 1, nk = 1: 4.
///
/// `append_input_delay` on an nf-state realisation instead has nf + nk states; with nk ≥ 1 and
/// nb ≤ nf (Box–Jenkins nb = 2, nf = 2, nk = 2: 4 states, minimal 3) B's zeros at z = 0
/// cancel min(nk, nf − nb + 1) of the delay poles, and the extra states are unobservable (controllable form) or
/// uncontrollable (observable form): observer design on that model fails.
///
/// `realise_minimal` builds the companion form of order n_min for the numerator
/// q⁻ⁿᵏ' B' and the denominator F padded with zeros to degree n_min. Its default form is the
/// observable one: its observability matrix is unit lower triangular (O = [C; C A; …] with
/// C = e₁ᵀ and A's superdiagonal of ones), so pole placement for an observer is well
/// conditioned whatever B is. With nk' ≥ 1 its input vector is [g1 … g_n]ᵀ, g_i = b'_(i−nk'):
/// u enters states nk' … nk' + nb' − 1, and states 1 … nk' − 1 carry it to the output
/// (y = x1) one sample each — they are the dead-time states; D = b'_0 when nk' = 0, else 0.
/// The controllable form is minimal too (on coprime B', F) but its observability matrix
/// depends on B's zeros and may be far worse conditioned.
/// Refusals: F or B all zero, f0 = 0, nk < 0, a static gain (n_min = 0: no state), and
/// n_min > Max (`size_mismatch`, naming the order needed and Max).
///
/// | symbol | size      | meaning                                   |
/// |--------|-----------|-------------------------------------------|
/// | N      | —         | order: compile time (max(ord F, ord B) ≤ N) or `up_to<Max>` (run time, max(ord F, ord B)) |
/// | A      | N×N       | companion matrix of F                     |
/// | B, C   | N×1, 1×N  | input / output vectors                    |
/// | D      | 1×1       | b0 (delay-free part)                      |
///
/// F is normalised by f0 (which must be nonzero); exact trailing zeros of B and F do not count
/// towards their order; orders below N are zero-padded (a non-minimal but exact realisation).
/// Every function here is `noexcept` and heap-free; realisation is O(N²), `DelayedPlant::step`
/// is O(N²) and allocation-free.

#include <algorithm>
#include <array>
#include <concepts>
#include <cstddef>
#include <type_traits>
#include <utility>

#include "magctl/core/delay_line.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

/// Which companion structure `realise` builds.
enum class CanonicalForm { controllable, observable };

/// An N-state realisation of B(q)/F(q) and the input dead time that stays outside it.
template <Scalar S, int N>
struct Realisation {
  DiscreteStateSpace<S, N, 1, 1> system;  ///< y = B/F applied to the delayed input; D = b0
  int dead_time = 0;                      ///< nk: samples between u and the input of `system`
};

namespace detail {

template <Scalar S, int MaxCoeffs>
[[nodiscard]] int effective_order(const Polynomial<S, MaxCoeffs>& p) noexcept {
  int n = p.order();
  while (n > 0 && p[n] == S(0)) --n;
  return n;
}

/// The n-state companion realisation of (bn[0] + bn[1] z⁻¹ + … + bn[n] z⁻ⁿ)/(1 + fn[1] z⁻¹ + …
/// + fn[n] z⁻ⁿ) into a model with state dimension N (n = N, or n ≤ Max for a capacity).
/// bn and fn hold n + 1 numbers, F monic. The caller has checked everything but finiteness.
template <int N, Scalar S>
[[nodiscard]] Result<DiscreteStateSpace<S, N, 1, 1>> companion_realisation(const S* bn, const S* fn, Index n,
                                                                          S sample_time, CanonicalForm form) noexcept {
  using Sys = DiscreteStateSpace<S, N, 1, 1>;
  typename Sys::MatA A = zero_matrix<S, N, N>(n, n);
  typename Sys::MatB Bv = zero_matrix<S, N, 1>(n, 1);
  typename Sys::MatC Cv = zero_matrix<S, 1, N>(1, n);
  typename Sys::MatD Dv;
  Dv(0, 0) = bn[0];
  RowVec<S, N> c = zero_matrix<S, 1, N>(1, n);
  for (Index i = 1; i <= n; ++i) c(i - 1) = bn[i] - bn[0] * fn[i];
  if (form == CanonicalForm::controllable) {
    for (Index j = 0; j < n; ++j) A(0, j) = -fn[j + 1];
    for (Index i = 1; i < n; ++i) A(i, i - 1) = S(1);
    Bv(0, 0) = S(1);
    Cv = c;
  } else {
    for (Index i = 0; i < n; ++i) A(i, 0) = -fn[i + 1];
    for (Index i = 0; i + 1 < n; ++i) A(i, i + 1) = S(1);
    Bv = c.transpose();
    Cv(0, 0) = S(1);
  }
  return Sys::make(A, Bv, Cv, Dv, sample_time);
}

/// B/F (delay-free) in the chosen canonical form, sampled every `sample_time`. For a fixed N
/// the order is N (zero-padded); for a capacity `up_to<Max>` it is max(ord F, ord B, 1) ≤ Max.
template <int N, Scalar S, int MaxCoeffs>
[[nodiscard]] Result<DiscreteStateSpace<S, N, 1, 1>> realise_delay_free(const Polynomial<S, MaxCoeffs>& b,
                                                                       const Polynomial<S, MaxCoeffs>& f,
                                                                       S sample_time, CanonicalForm form) noexcept {
  static_assert(N >= 1 || is_capacity<N>, "a realisation has at least one state");
  if (f[0] == S(0))
    return make_error(ErrorCode::invalid_argument,
                      "realise: leading denominator coefficient f0 = 0 must be nonzero (F(q) = f0 + f1 q^-1 + ...)");
  const int nf = effective_order(f);
  const int nb = effective_order(b);
  const int n = is_capacity<N> ? std::max({nf, nb, 1}) : N;
  if (nf > capacity<N>)
    return make_error(ErrorCode::size_mismatch, "realise: denominator order ", nf,
                      is_capacity<N> ? " exceeds the capacity Max = " : " exceeds the state dimension N = ",
                      capacity<N>);
  if (nb > capacity<N>)
    return make_error(ErrorCode::size_mismatch, "realise: numerator order ", nb,
                      is_capacity<N> ? " exceeds the capacity Max = " : " exceeds the state dimension N = ",
                      capacity<N>, " (B needs nb <= nf + 1 coefficients)");
  // Normalise so that F is monic; zero-pad both to n + 1 coefficients.
  std::array<S, capacity<N> + 1> fn{};
  std::array<S, capacity<N> + 1> bn{};
  const S f0 = f[0];
  for (int i = 0; i <= nf; ++i) fn[static_cast<std::size_t>(i)] = f[i] / f0;
  for (int i = 0; i <= nb; ++i) bn[static_cast<std::size_t>(i)] = b[i] / f0;
  fn[0] = S(1);
  return companion_realisation<N>(bn.data(), fn.data(), n, sample_time, form);
}

}  // namespace detail

/// The N-state realisation of B(q)/F(q) in `form`, with the dead time `nk` kept beside it.
/// The state-space part has D = b0 (direct feedthrough from its own, delayed, input).
template <int N, Scalar S, int MaxCoeffs>
[[nodiscard]] Result<Realisation<S, N>> realise(const Polynomial<S, MaxCoeffs>& b, const Polynomial<S, MaxCoeffs>& f,
                                                int nk, S sample_time,
                                                CanonicalForm form = CanonicalForm::controllable) noexcept {
  if (nk < 0) return make_error(ErrorCode::invalid_argument, "realise: dead time nk = ", nk, " must be >= 0");
  auto sys = detail::realise_delay_free<N>(b, f, sample_time, form);
  if (!sys.ok()) return sys.error();
  return Realisation<S, N>{std::move(sys).value(), nk};
}

/// Any transfer-function type with numerator(), denominator() (Polynomials) and delay()
/// (e.g. `TransferFunction` of model/transfer_function.hpp), realised as above.
template <int N, class Tf>
  requires requires(const Tf& t) {
    t.numerator();
    t.denominator();
    { t.delay() } -> std::convertible_to<int>;
  }
[[nodiscard]] auto realise(const Tf& tf,
                           typename std::remove_cvref_t<decltype(tf.numerator())>::scalar_type sample_time,
                           CanonicalForm form = CanonicalForm::controllable) noexcept {
  return realise<N>(tf.numerator(), tf.denominator(), static_cast<int>(tf.delay()), sample_time, form);
}

/// Appends Nk input-delay states to a SISO model: x̃ = [x; ξ], ξ(k) = [u(k−1), …, u(k−Nk)],
///
///     x(k+1) = A x + B ξ_Nk,   ξ1(k+1) = u(k),   ξi(k+1) = ξi−1(k),   y = C x + D ξ_Nk
///
/// so that y(k) = sys(u(k − Nk)); the result has D = 0 when Nk > 0. Nk = 0 returns `sys`.
template <int Nk, Scalar S, int N>
[[nodiscard]] DiscreteStateSpace<S, N + Nk, 1, 1> append_input_delay(const DiscreteStateSpace<S, N, 1, 1>& sys) noexcept {
  static_assert(Nk >= 0, "a dead time is >= 0 samples");
  using Out = DiscreteStateSpace<S, N + Nk, 1, 1>;
  if constexpr (Nk == 0) {
    return sys;
  } else {
    typename Out::MatA A = Out::MatA::Zero();
    typename Out::MatB Bv = Out::MatB::Zero();
    typename Out::MatC Cv = Out::MatC::Zero();
    typename Out::MatD Dv = Out::MatD::Zero();
    A.template topLeftCorner<N, N>() = sys.A();
    A.template block<N, 1>(0, N + Nk - 1) = sys.B();
    for (int i = 1; i < Nk; ++i) A(N + i, N + i - 1) = S(1);
    Bv(N, 0) = S(1);
    Cv.template leftCols<N>() = sys.C();
    Cv(0, N + Nk - 1) = sys.D()(0, 0);
    // Entries are copies of finite entries, zeros and ones: make cannot fail.
    return Out::make(A, Bv, Cv, Dv, sys.sample_time()).value();
  }
}

/// y(t) = B(q)/F(q) u(t − Nk) as one (N+Nk)-state model (plant states first, then the delay
/// chain); equals `DelayedPlant` on `realise<N>(b, f, Nk, T)` state for state.
template <int N, int Nk, Scalar S, int MaxCoeffs>
[[nodiscard]] Result<DiscreteStateSpace<S, N + Nk, 1, 1>> realise_with_delay_states(
    const Polynomial<S, MaxCoeffs>& b, const Polynomial<S, MaxCoeffs>& f, S sample_time,
    CanonicalForm form = CanonicalForm::controllable) noexcept {
  static_assert(Nk >= 0, "a dead time is >= 0 samples");
  auto sys = detail::realise_delay_free<N>(b, f, sample_time, form);
  if (!sys.ok()) return sys.error();
  return append_input_delay<Nk>(sys.value());
}

namespace detail {

/// The structure of q⁻ⁿᵏ B/F after trimming (see "The minimal order with dead time").
struct MinimalStructure {
  int order = 0;          ///< n_min = max(nf, nk' + nb' − 1)
  int dead_time = 0;      ///< nk' = nk + leading zeros of B
  int leading_zeros = 0;  ///< j: B's zeros before its first nonzero coefficient
  int nb = 0;             ///< nb': B's coefficients from the first to the last nonzero one
  int nf = 0;             ///< ord F after trimming trailing zeros
};

template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<MinimalStructure> minimal_structure(const Polynomial<S, MaxCoeffs>& b,
                                                         const Polynomial<S, MaxCoeffs>& f, int nk,
                                                         const char* who) noexcept {
  if (nk < 0) return make_error(ErrorCode::invalid_argument, who, ": dead time nk = ", nk, " must be >= 0");
  if (f[0] == S(0))
    return make_error(ErrorCode::invalid_argument, who,
                      ": leading denominator coefficient f0 = 0 must be nonzero (F(q) = f0 + f1 q^-1 + ...)");
  if (!is_finite(b.coeffs()) || !is_finite(f.coeffs()))
    return make_error(ErrorCode::non_finite, who, ": B or F has a non-finite coefficient");
  MinimalStructure m;
  int j = 0;
  while (j < static_cast<int>(b.size()) && b[j] == S(0)) ++j;
  if (j == static_cast<int>(b.size()))
    return make_error(ErrorCode::invalid_argument, who, ": B(q) is zero: the input never reaches the output");
  m.leading_zeros = j;
  m.nb = effective_order(b) - j + 1;
  m.nf = effective_order(f);
  m.dead_time = nk + j;
  m.order = std::max(m.nf, m.dead_time + m.nb - 1);
  return m;
}

}  // namespace detail

/// n_min = max(nf, nk' + nb' − 1), the number of states of the minimal realisation of
/// q⁻ⁿᵏ B/F (see the file comment): use it to choose the capacity of `realise_minimal`.
template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<int> minimal_order(const Polynomial<S, MaxCoeffs>& b, const Polynomial<S, MaxCoeffs>& f,
                                        int nk) noexcept {
  auto m = detail::minimal_structure(b, f, nk, "minimal_order");
  if (!m) return m.error();
  return m->order;
}

/// The minimal realisation of y(t) = B(q)/F(q) u(t − nk), dead time included, with its order
/// n_min ≤ Max decided at run time (see the file comment for the rule and its derivation).
template <int Max, Scalar S, int MaxCoeffs>
[[nodiscard]] Result<DiscreteStateSpace<S, up_to<Max>, 1, 1>> realise_minimal(
    const Polynomial<S, MaxCoeffs>& b, const Polynomial<S, MaxCoeffs>& f, int nk, S sample_time,
    CanonicalForm form = CanonicalForm::observable) noexcept {
  constexpr const char* who = "realise_minimal";
  auto st = detail::minimal_structure(b, f, nk, who);
  if (!st) return st.error();
  const int n = st->order;
  if (n == 0)
    return make_error(ErrorCode::invalid_argument, who,
                      ": B/F is a static gain (nf = 0, nb = 1, nk = 0): a state-space model needs a state");
  if (n > Max)
    return make_error(ErrorCode::size_mismatch, who, ": the minimal realisation needs ", n,
                      " states (nf = ", st->nf, ", nb = ", st->nb, ", dead time ", st->dead_time,
                      " with B's leading zeros), more than the capacity Max = ", Max);
  std::array<S, static_cast<std::size_t>(Max) + 1> fn{};
  std::array<S, static_cast<std::size_t>(Max) + 1> gn{};
  const S f0 = f[0];
  for (int i = 0; i <= st->nf; ++i) fn[static_cast<std::size_t>(i)] = f[i] / f0;
  fn[0] = S(1);
  for (int i = 0; i < st->nb; ++i)
    gn[static_cast<std::size_t>(st->dead_time + i)] = b[st->leading_zeros + i] / f0;
  return detail::companion_realisation<up_to<Max>>(gn.data(), fn.data(), n, sample_time, form);
}

/// The plant part of an identified model (members a, b, f, nk as in `ident::PolyModel`):
/// y = B/(A F) u(t − nk). The noise part (C, D), the differencing ∇ᵈ (which cancels from the
/// input–output map) and the intercept do not enter.
template <class Model>
concept IdentifiedModel = requires(const Model& m) {
  m.a;
  m.b;
  m.f;
  { m.nk } -> std::convertible_to<int>;
  multiply(m.a, m.f);
};

/// `realise_minimal` of an identified model's plant part B/(A F) with its dead time.
template <int Max, IdentifiedModel Model>
[[nodiscard]] auto realise_minimal(const Model& m, typename Model::scalar_type sample_time,
                                   CanonicalForm form = CanonicalForm::observable) noexcept
    -> Result<DiscreteStateSpace<typename Model::scalar_type, up_to<Max>, 1, 1>> {
  auto den = multiply(m.a, m.f);
  if (!den) return den.error();
  return realise_minimal<Max>(m.b, *den, static_cast<int>(m.nk), sample_time, form);
}

/// `realise<N>` of an identified model's plant part B/(A F), dead time kept beside it (for a
/// `DelayedPlant`); N may be `up_to<Max>` so that neither the order nor nk is a template argument.
template <int N, IdentifiedModel Model>
[[nodiscard]] auto realise(const Model& m, typename Model::scalar_type sample_time,
                           CanonicalForm form = CanonicalForm::controllable) noexcept
    -> Result<Realisation<typename Model::scalar_type, N>> {
  auto den = multiply(m.a, m.f);
  if (!den) return den.error();
  return realise<N>(m.b, *den, static_cast<int>(m.nk), sample_time, form);
}

/// A SISO discrete plant behind an input dead time: y(k) = plant(u(k − d)), 0 ≤ d ≤ MaxDelay.
/// Models the `Plant` concept. The delay line starts filled with zeros (input at rest).
/// N may be a capacity `up_to<Max>`: with `realise<up_to<Max>>(model, T)` the order and the
/// dead time of an identified model are both run-time values.
template <Scalar S, int N, int MaxDelay = 16>
class DelayedPlant {
  static_assert(MaxDelay >= 0, "MaxDelay is a number of samples");

 public:
  using scalar_type = S;
  static constexpr int states = N;
  static constexpr int max_delay = MaxDelay;
  using Model = DiscreteStateSpace<S, N, 1, 1>;

  /// The plant at rest (x = 0) behind `delay` samples of dead time.
  [[nodiscard]] static Result<DelayedPlant> make(const Model& model, int delay) noexcept {
    return make(model, delay, zero_vector<S, N>(model.order()));
  }
  [[nodiscard]] static Result<DelayedPlant> make(const Model& model, int delay, const Vec<S, N>& x0) noexcept {
    if (delay < 0 || delay > MaxDelay)
      return make_error(ErrorCode::invalid_argument, "DelayedPlant: delay = ", delay,
                        " must be in [0, MaxDelay = ", MaxDelay, "]");
    auto plant = DiscretePlant<S, N>::make(model, x0);
    if (!plant.ok()) return plant.error();
    auto line = DelayLine<S, static_cast<std::size_t>(MaxDelay)>::make(static_cast<std::size_t>(delay));
    if (!line.ok()) return line.error();
    return DelayedPlant(std::move(plant).value(), std::move(line).value());
  }
  [[nodiscard]] static Result<DelayedPlant> make(const Realisation<S, N>& r) noexcept {
    return make(r.system, r.dead_time);
  }
  [[nodiscard]] static Result<DelayedPlant> make(const Realisation<S, N>& r, const Vec<S, N>& x0) noexcept {
    return make(r.system, r.dead_time, x0);
  }

  /// Pushes u(k) into the delay line and steps the plant with u(k − d); returns y(k).
  S step(S u) noexcept { return plant_.step(line_.step(u)); }
  [[nodiscard]] S output() const noexcept { return plant_.output(); }
  /// The plant's state x(k) (the inputs waiting in the line are `pending(i)`).
  [[nodiscard]] const Vec<S, N>& state() const noexcept { return plant_.state(); }
  /// u(k − 1 − i) for i < delay(): the inputs still in the line, newest first.
  [[nodiscard]] S pending(int i) const noexcept { return line_.past(static_cast<std::size_t>(i)); }
  [[nodiscard]] int delay() const noexcept { return static_cast<int>(line_.delay()); }
  [[nodiscard]] const Model& model() const noexcept { return plant_.model(); }

  /// Plant back to its initial state, delay line back to zeros.
  void reset() noexcept {
    plant_.reset();
    line_.reset();
  }

 private:
  DelayedPlant(DiscretePlant<S, N> plant, DelayLine<S, static_cast<std::size_t>(MaxDelay)> line) noexcept
      : plant_(std::move(plant)), line_(std::move(line)) {}

  DiscretePlant<S, N> plant_;
  DelayLine<S, static_cast<std::size_t>(MaxDelay)> line_;
};

}  // namespace magctl
