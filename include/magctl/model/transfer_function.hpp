#pragma once
/// \file model/transfer_function.hpp
/// A discrete single-input single-output transfer function with dead time, in the
/// MATLAB/Octave `idpoly` convention (the output-error part of a Box–Jenkins model):
///
///     y(t) = B(q)/F(q) u(t − nk)
///     F(q) = 1 + f1 q⁻¹ + … + f_nf q⁻nf,   B(q) = b0 + b1 q⁻¹ + … + b_nb−1 q⁻(nb−1)
///
/// i.e. y(t) + f1 y(t−1) + … + f_nf y(t−nf) = b0 u(t−nk) + … + b_nb−1 u(t−nk−nb+1).
/// Frequency response at f Hz, sample period T = 1/fs, ω = 2πf:
///
///     G(e^{jωT}) = B(e^{−jωT}) e^{−jωT·nk} / F(e^{−jωT}),   0 ≤ f ≤ fs/2 (else an Error)
///
/// Source: Ljung, *System Identification*, 2nd ed., §4.2 (eq. 4.37); the thesis's model
/// (Mou 2002, §3.3, PROC ARIMA `3$ (1)/(1,2)`) read as discrete time (docs/thesis.md, corrections 1, 2, 9).
///
/// | symbol | size / range                 | meaning                                       |
/// |--------|------------------------------|-----------------------------------------------|
/// | u      | scalar per sample            | input (volts in the presets)                  |
/// | y      | scalar per sample            | output (µm in the presets)                    |
/// | B      | nb ≤ MaxCoeffs coefficients  | numerator, any (b0 = 0 is extra delay)        |
/// | F      | nf + 1 ≤ MaxCoeffs           | denominator; f0 ≠ 0, normalised to f0 = 1     |
/// | nk     | 0 ≤ nk ≤ MaxDelay            | dead time in samples (a `DelayLine`)          |
/// | state  | max(nb, nf + 1) − 1 values   | transposed direct form II, plus the delay line |
///
/// Feedthrough: y(t) depends on u(t) only if nk = 0 and b0 ≠ 0. Models `Plant` (step, output,
/// reset), so the thesis's model with its dead time can drive a closed-loop simulation.
///
/// **Normalisation.** `make` accepts any f0 ≠ 0 and divides B and F by it, so
/// `denominator()` is always monic and `numerator()` is B/f0 (unchanged when f0 = 1).
///
/// **Per sample.** `step(u)` is noexcept, O(nb + nf), allocation-free. A non-finite u is
/// replaced by the last finite input (0 after `reset`) and `faults()` reports
/// `Fault::non_finite_input` for that step, so the state stays finite.
///
/// **Poles and zeros.** `poles()` are the roots of z^nf F(z⁻¹), `zeros()` those of
/// z^(nb−1) B(z⁻¹) (a zero b0 lowers the degree: those zeros are at infinity and omitted).
/// Writing G(z) = z^(nf − (nb−1) − nk) · B̃(z)/F̃(z), the dead time and any degree difference add
/// (nb − 1) + nk − nf poles at z = 0 (zeros at z = 0 if negative); these are not listed.
///
/// Storage is inline (two polynomials, three coefficient/state arrays, a delay line of
/// MaxDelay + 1 samples): no heap, ever.

#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <limits>
#include <numbers>
#include <span>

#include "magctl/core/delay_line.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/detail/frequency.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl {

template <Scalar S, int MaxCoeffs = default_max_coeffs, int MaxDelay = 16>
class TransferFunction {
  static_assert(MaxDelay >= 0, "MaxDelay is a number of samples, >= 0");

 public:
  using scalar_type = S;
  using Poly = Polynomial<S, MaxCoeffs>;
  using Roots = typename Poly::Roots;
  static constexpr int max_coeffs = MaxCoeffs;
  static constexpr int max_delay = MaxDelay;

  /// The identity G = 1 (B = 1, F = 1, nk = 0).
  TransferFunction() noexcept { (void)core_.assign(b_, f_); }

  /// y = B/F u(t − nk). Errors: f0 = 0 or nk outside [0, MaxDelay] → `invalid_argument`;
  /// a non-finite coefficient (also after dividing by a tiny f0) → `non_finite`.
  [[nodiscard]] static Result<TransferFunction> make(const Poly& b, const Poly& f, int nk) noexcept {
    if (f[0] == S(0))
      return make_error(ErrorCode::invalid_argument,
                        "TransferFunction: f0 = 0; the denominator's leading coefficient must be nonzero");
    if (nk < 0 || nk > MaxDelay)
      return make_error(ErrorCode::invalid_argument, "TransferFunction: dead time nk = ", nk,
                        " must be in [0, MaxDelay = ", MaxDelay, "]");
    for (Index i = 0; i < b.size(); ++i)
      if (!is_finite(b[i]))
        return make_error(ErrorCode::non_finite, "TransferFunction: numerator coefficient ", i, " is not finite");
    for (Index i = 0; i < f.size(); ++i)
      if (!is_finite(f[i]))
        return make_error(ErrorCode::non_finite, "TransferFunction: denominator coefficient ", i, " is not finite");

    TransferFunction tf;
    if (!tf.core_.assign(b, f))
      return make_error(ErrorCode::non_finite, "TransferFunction: dividing by f0 = ", f[0],
                        " overflows a coefficient");
    // The normalised polynomials, as the kernel holds them.
    std::array<S, MaxCoeffs> tmp{};
    for (Index i = 0; i < b.size(); ++i) tmp[static_cast<std::size_t>(i)] = tf.core_.b[static_cast<std::size_t>(i)];
    auto bn = Poly::make(std::span<const S>(tmp.data(), static_cast<std::size_t>(b.size())));
    for (Index i = 0; i < f.size(); ++i) tmp[static_cast<std::size_t>(i)] = tf.core_.a[static_cast<std::size_t>(i)];
    auto fn = Poly::make(std::span<const S>(tmp.data(), static_cast<std::size_t>(f.size())));
    if (!bn.ok()) return bn.error();
    if (!fn.ok()) return fn.error();
    auto line = Delay::make(static_cast<std::size_t>(nk));
    if (!line.ok()) return line.error();
    tf.b_ = bn.value();
    tf.f_ = fn.value();
    tf.delay_ = line.value();
    tf.nk_ = nk;
    return tf;
  }

  /// One sample: pushes u(t), returns y(t).
  [[nodiscard]] S step(S u) noexcept {
    if (is_finite(u)) {
      last_u_ = u;
      faults_ = Fault::none;
    } else {
      u = last_u_;
      faults_ = Fault::non_finite_input;
    }
    last_y_ = core_.step(delay_.step(u));
    return last_y_;
  }

  /// Back to rest: zero state, zero delayed inputs, no faults.
  void reset() noexcept {
    core_.reset();
    delay_.reset(S(0));
    last_u_ = S(0);
    last_y_ = S(0);
    faults_ = Fault::none;
  }

  /// The whole record from rest: resets, then y[t] = step(u[t]) for every t, leaving the state
  /// at the end of the record (so `step` continues it). u and y may be the same buffer.
  /// Errors (state and y untouched): lengths differ → `size_mismatch`; a non-finite u[t] →
  /// `non_finite` naming t.
  [[nodiscard]] Status simulate(std::span<const S> u, std::span<S> y) noexcept {
    if (u.size() != y.size())
      return make_error(ErrorCode::size_mismatch, "TransferFunction::simulate: input has ", u.size(),
                        " samples, output has ", y.size());
    for (std::size_t t = 0; t < u.size(); ++t)
      if (!is_finite(u[t]))
        return make_error(ErrorCode::non_finite, "TransferFunction::simulate: input sample ", t, " is not finite");
    reset();
    for (std::size_t t = 0; t < u.size(); ++t) y[t] = step(u[t]);
    return {};
  }

  [[nodiscard]] const Poly& numerator() const noexcept { return b_; }
  [[nodiscard]] const Poly& denominator() const noexcept { return f_; }
  [[nodiscard]] int delay() const noexcept { return nk_; }
  /// Number of filter states, max(nb, nf + 1) − 1 (the delay line's nk samples not counted).
  [[nodiscard]] int order() const noexcept { return core_.n; }
  /// The transposed-direct-form-II states, for logging.
  [[nodiscard]] std::span<const S> state() const noexcept {
    return std::span<const S>(core_.s.data(), static_cast<std::size_t>(core_.n));
  }
  /// The last output y(t) returned by `step` (0 at rest); with `step` and `reset` this models
  /// the `Plant` concept (core/concepts.hpp).
  [[nodiscard]] S output() const noexcept { return last_y_; }
  /// Faults of the last `step`.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }

  /// Roots of z^nf F(z⁻¹) (poles at z = 0 from dead time are not listed; see the file comment).
  [[nodiscard]] Roots poles() const noexcept { return f_.roots(); }
  /// Roots of z^(nb−1) B(z⁻¹).
  [[nodiscard]] Roots zeros() const noexcept { return b_.roots(); }
  /// Every pole strictly inside the unit circle (by `margin`).
  [[nodiscard]] bool is_stable(S margin = S(0)) const noexcept { return f_.is_stable(margin); }

  /// G(1) = B(1)/F(1), the static gain (a steady state only if the model is stable).
  /// Error `unstable` if F(1) = 0 within rounding (|F(1)| ≤ 8 ε Σ|fᵢ|): a pole at z = 1.
  [[nodiscard]] Result<S> dc_gain() const noexcept {
    const S f1 = f_.sum();
    S scale = S(0);
    for (Index i = 0; i < f_.size(); ++i) scale += std::abs(f_[i]);
    if (std::abs(f1) <= S(8) * std::numeric_limits<S>::epsilon() * scale)
      return make_error(ErrorCode::unstable, "TransferFunction: F(1) = ", f1,
                        " (a pole at z = 1, an integrator): the DC gain is infinite");
    const S g = b_.sum() / f1;
    if (!is_finite(g)) return make_error(ErrorCode::non_finite, "TransferFunction: DC gain B(1)/F(1) overflows");
    return g;
  }

  /// G(z) at an arbitrary z ≠ 0: B(z⁻¹) z^−nk / F(z⁻¹). No validation (a pole gives inf/NaN).
  [[nodiscard]] std::complex<S> evaluate(std::complex<S> z) const noexcept {
    const std::complex<S> w = S(1) / z;
    std::complex<S> wk(S(1), S(0));
    for (int i = 0; i < nk_; ++i) wk *= w;
    return b_.eval_backward(w) * wk / f_.eval_backward(w);
  }

  /// G(e^{jθ}) for θ = ωT in radians per sample: any real θ, no validation (a pole gives
  /// inf/NaN); `frequency_response` is the checked spelling in Hz.
  [[nodiscard]] std::complex<S> response_at_angle(S theta) const noexcept {
    const std::complex<S> w = std::polar(S(1), -theta);
    const std::complex<S> delay = std::polar(S(1), -theta * static_cast<S>(nk_));
    return b_.eval_backward(w) * delay / f_.eval_backward(w);
  }

  /// G(e^{jωT}) at `freq_hz` for a sample rate `sample_rate_hz`, 0 ≤ f ≤ fs/2: the rule every
  /// frequency response follows (model/detail/frequency.hpp; the state-space one in
  /// model/analysis.hpp). Errors: f or fs non-finite → `non_finite`; fs ≤ 0, f < 0 or
  /// f > fs/2 → `invalid_argument`; a pole on the evaluated point (|F(e^{−jωT})| ≤ 8 ε Σ|fᵢ|,
  /// the rule of `dc_gain`) → `unstable`; an overflowing gain → `non_finite`.
  [[nodiscard]] Result<std::complex<S>> frequency_response(S freq_hz, S sample_rate_hz) const noexcept {
    MAGCTL_TRY(detail::check_discrete_frequency("TransferFunction::frequency_response", freq_hz, sample_rate_hz));
    const S theta = S(2) * std::numbers::pi_v<S> * freq_hz / sample_rate_hz;
    const std::complex<S> w = std::polar(S(1), -theta);
    const std::complex<S> f = f_.eval_backward(w);
    S scale = S(0);
    for (Index i = 0; i < f_.size(); ++i) scale += std::abs(f_[i]);
    if (std::abs(f) <= S(8) * std::numeric_limits<S>::epsilon() * scale)
      return make_error(ErrorCode::unstable, "TransferFunction::frequency_response: a pole on the unit circle at f = ",
                        freq_hz, " Hz: the gain is infinite");
    const std::complex<S> g = b_.eval_backward(w) * std::polar(S(1), -theta * static_cast<S>(nk_)) / f;
    if (!is_finite(g.real()) || !is_finite(g.imag()))
      return make_error(ErrorCode::non_finite, "TransferFunction::frequency_response: the gain at f = ", freq_hz,
                        " Hz overflows");
    return g;
  }

  /// |G(e^{jωT})| (errors as `frequency_response`).
  [[nodiscard]] Result<S> magnitude(S freq_hz, S sample_rate_hz) const noexcept {
    const auto g = frequency_response(freq_hz, sample_rate_hz);
    if (!g.ok()) return g.error();
    return std::abs(*g);
  }
  /// arg G(e^{jωT}) in radians, wrapped to (−π, π] (errors as `frequency_response`).
  [[nodiscard]] Result<S> phase(S freq_hz, S sample_rate_hz) const noexcept {
    const auto g = frequency_response(freq_hz, sample_rate_hz);
    if (!g.ok()) return g.error();
    return std::arg(*g);
  }

 private:
  using Delay = DelayLine<S, static_cast<std::size_t>(MaxDelay)>;

  Poly b_;
  Poly f_;
  detail::Df2t<S, MaxCoeffs> core_;
  Delay delay_;
  int nk_ = 0;
  S last_u_ = S(0);
  S last_y_ = S(0);
  Fault faults_ = Fault::none;
};

}  // namespace magctl
