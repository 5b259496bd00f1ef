#pragma once
/// \file ident/poly_model.hpp
/// The general polynomial (Box–Jenkins family) model that identification produces,
/// MATLAB/Octave `idpoly` convention:
///
///     A(q) ∇ᵈ y(t) = B(q)/F(q) ∇ᵈ u(t − nk) + C(q)/D(q) e(t) + intercept  (d = 0 usually)
///
/// with A, C, D, F monic and B = b0 + b1 q⁻¹ + … (nb coefficients). Special cases:
///
/// | model        | non-trivial polynomials |
/// |--------------|-------------------------|
/// | FIR (eq. 3.1)| B                       |
/// | ARX          | A, B                    |
/// | ARMAX        | A, B, C                 |
/// | output error | B, F                    |
/// | Box–Jenkins  | B, C, D, F              |
///
/// `diff` is the differencing order d of an ARIMAX model (∇ = 1 − q⁻¹ applied to both
/// signals); 0 for all others. The intercept enters the equation for ∇ᵈy as a constant.

#include <string_view>

#include "magctl/model/polynomial.hpp"

namespace magctl::ident {

/// The largest dead time nk (in samples) that every estimator of ident/ accepts — `fit_arx`,
/// `fit_fir`, `StreamingArx` (its MaxDelay), `fit_pem`, `fit_arima` — and the identify tool.
/// A longer delay is almost certainly a unit mistake (a delay in microseconds given as
/// samples), and a record must be longer than nk to hold a single regression row.
inline constexpr int max_dead_time = 100000;

enum class ModelKind { fir, arx, armax, oe, bj };

[[nodiscard]] constexpr std::string_view to_string(ModelKind k) noexcept {
  switch (k) {
    case ModelKind::fir: return "fir";
    case ModelKind::arx: return "arx";
    case ModelKind::armax: return "armax";
    case ModelKind::oe: return "oe";
    case ModelKind::bj: return "bj";
  }
  return "?";
}

template <Scalar S>
struct PolyModel {
  using scalar_type = S;
  using Poly = Polynomial<S>;

  ModelKind kind = ModelKind::arx;
  Poly a;          ///< A(q), monic
  Poly b;          ///< B(q) = b0 + b1 q⁻¹ + …, applied to u(t − nk)
  Poly c;          ///< C(q), monic
  Poly d;          ///< D(q), monic
  Poly f;          ///< F(q), monic
  int nk = 0;      ///< dead time in samples
  int diff = 0;    ///< differencing order (ARIMAX)
  S intercept = S(0);
};

}  // namespace magctl::ident
