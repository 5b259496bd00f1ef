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
/// | symbol | size      | meaning                                   |
/// |--------|-----------|-------------------------------------------|
/// | N      | —         | compile-time order; max(ord F, ord B) ≤ N |
/// | A      | N×N       | companion matrix of F                     |
/// | B, C   | N×1, 1×N  | input / output vectors                    |
/// | D      | 1×1       | b0 (delay-free part)                      |
///
/// F is normalised by f0 (which must be nonzero); exact trailing zeros of B and F do not count
/// towards their order; orders below N are zero-padded (a non-minimal but exact realisation).
/// Every function here is `noexcept` and heap-free; realisation is O(N²), `DelayedPlant::step`
/// is O(N²) and allocation-free.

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

/// B/F (delay-free) in the chosen canonical form, sampled every `sample_time`.
template <int N, Scalar S, int MaxCoeffs>
[[nodiscard]] Result<DiscreteStateSpace<S, N, 1, 1>> realise_delay_free(const Polynomial<S, MaxCoeffs>& b,
                                                                       const Polynomial<S, MaxCoeffs>& f,
                                                                       S sample_time, CanonicalForm form) noexcept {
  static_assert(N >= 1, "a realisation has at least one state");
  using Sys = DiscreteStateSpace<S, N, 1, 1>;
  if (f[0] == S(0))
    return make_error(ErrorCode::invalid_argument,
                      "realise: leading denominator coefficient f0 = 0 must be nonzero (F(q) = f0 + f1 q^-1 + ...)");
  const int nf = effective_order(f);
  const int nb = effective_order(b);
  if (nf > N)
    return make_error(ErrorCode::size_mismatch, "realise: denominator order ", nf,
                      " exceeds the state dimension N = ", N);
  if (nb > N)
    return make_error(ErrorCode::size_mismatch, "realise: numerator order ", nb,
                      " exceeds the state dimension N = ", N, " (B needs nb <= nf + 1 coefficients)");
  // Normalise so that F is monic; zero-pad both to N + 1 coefficients.
  std::array<S, N + 1> fn{};
  std::array<S, N + 1> bn{};
  const S f0 = f[0];
  for (int i = 0; i <= nf; ++i) fn[static_cast<std::size_t>(i)] = f[i] / f0;
  for (int i = 0; i <= nb; ++i) bn[static_cast<std::size_t>(i)] = b[i] / f0;
  fn[0] = S(1);

  typename Sys::MatA A = Sys::MatA::Zero();
  typename Sys::MatB Bv = Sys::MatB::Zero();
  typename Sys::MatC Cv = Sys::MatC::Zero();
  typename Sys::MatD Dv;
  Dv(0, 0) = bn[0];
  RowVec<S, N> c;
  for (int i = 1; i <= N; ++i)
    c(i - 1) = bn[static_cast<std::size_t>(i)] - bn[0] * fn[static_cast<std::size_t>(i)];
  if (form == CanonicalForm::controllable) {
    for (int j = 0; j < N; ++j) A(0, j) = -fn[static_cast<std::size_t>(j + 1)];
    for (int i = 1; i < N; ++i) A(i, i - 1) = S(1);
    Bv(0, 0) = S(1);
    Cv = c;
  } else {
    for (int i = 0; i < N; ++i) A(i, 0) = -fn[static_cast<std::size_t>(i + 1)];
    for (int i = 0; i + 1 < N; ++i) A(i, i + 1) = S(1);
    Bv = c.transpose();
    Cv(0, 0) = S(1);
  }
  return Sys::make(A, Bv, Cv, Dv, sample_time);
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

/// A SISO discrete plant behind an input dead time: y(k) = plant(u(k − d)), 0 ≤ d ≤ MaxDelay.
/// Models the `Plant` concept. The delay line starts filled with zeros (input at rest).
template <Scalar S, int N, int MaxDelay = 16>
class DelayedPlant {
  static_assert(MaxDelay >= 0, "MaxDelay is a number of samples");

 public:
  using scalar_type = S;
  static constexpr int states = N;
  static constexpr int max_delay = MaxDelay;
  using Model = DiscreteStateSpace<S, N, 1, 1>;

  [[nodiscard]] static Result<DelayedPlant> make(const Model& model, int delay,
                                                 const Vec<S, N>& x0 = Vec<S, N>::Zero()) noexcept {
    if (delay < 0 || delay > MaxDelay)
      return make_error(ErrorCode::invalid_argument, "DelayedPlant: delay = ", delay,
                        " must be in [0, MaxDelay = ", MaxDelay, "]");
    auto plant = DiscretePlant<S, N>::make(model, x0);
    if (!plant.ok()) return plant.error();
    auto line = DelayLine<S, static_cast<std::size_t>(MaxDelay)>::make(static_cast<std::size_t>(delay));
    if (!line.ok()) return line.error();
    return DelayedPlant(std::move(plant).value(), std::move(line).value());
  }
  [[nodiscard]] static Result<DelayedPlant> make(const Realisation<S, N>& r,
                                                 const Vec<S, N>& x0 = Vec<S, N>::Zero()) noexcept {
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
