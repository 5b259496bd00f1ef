#pragma once
/// \file ident/predict.hpp
/// Simulation, one-step-ahead prediction and prediction errors of a polynomial model
/// (`PolyModel`, MATLAB/Octave `idpoly` convention, Box–Jenkins family):
///
///     A(q) w(t) = B(q)/F(q) v(t − nk) + μ + C(q)/D(q) e(t),   w = ∇ᵈy, v = ∇ᵈu, ∇ = 1 − q⁻¹
///
/// **Prediction error** (Ljung, *System Identification*, 2nd ed., 1999, §3.2, eq. 3.20 and
/// §4.2 eq. 4.34 generalised to the Box–Jenkins form; Box & Jenkins, *Time Series Analysis*,
/// ch. 11 for the transfer-function model with differencing):
///
///     ε(t) = D(q)/C(q) · [ A(q) w(t) − μ − B(q)/F(q) v(t − nk) ]
///     ŷ(t | t−1) = y(t) − ε(t)
///
/// which for d = 0 is the predictor ŷ = [1 − D A / C] y + D B /(C F) u(t − nk) + (D/C) μ of
/// Ljung eq. 4.34 (ε is the same for y and for ∇ᵈy, since ∇ᵈy(t) − y(t) is known at t − 1).
/// The intercept μ is a constant in the equation for ∇ᵈy (SAS's MU): an offset of y when
/// d = 0 (divided by A(1) for ARX/ARMAX forms), a drift when d = 1.
///
/// **Simulation** (noise-free, e = 0), from rest:
///
///     y_sim(t) = 1/A(q) · [ B(q)/F(q) u(t − nk) + μ/∇ᵈ 1(t) ]
///
/// ∇ᵈ cancels between the two sides for the input path (from rest, (1/∇ᵈ)∇ᵈ u = u), so the
/// differencing leaves only the intercept term: μ for d = 0, the ramp μ(t + 1) for d = 1,
/// μ(t + 1)(t + 2)/2 for d = 2. With d > 0 the level of y is a random walk that no simulation
/// can reproduce: a simulation fit of an ARIMAX model measures shape, not level.
///
/// **Initial conditions** (both functions start from rest; nothing is estimated):
/// - simulation: u(t) = 0 and all filter states are 0 for t < 0;
/// - prediction: the differenced signals w(t) = ∇ᵈy(t), v(t) = ∇ᵈu(t) are formed from
///   measured samples only, so they exist for t ≥ d; every filter (B/F, A, D/C) starts from
///   rest at t = d, and v(t − nk) = 0 while t − nk < d. The first d samples carry no
///   prediction: there ε(t) = 0 and ŷ(t) = y(t). For d = 0 this is "y(t) = u(t) = 0 for t < 0".
///   Data generated from rest by the same model are predicted exactly (ε = e).
///   The transients this convention causes on real data decay with the roots of F and C.
///
/// | argument | size     | meaning                                              |
/// |----------|----------|------------------------------------------------------|
/// | model    | —        | A, C, D, F monic; B any; nk ≥ 0; d ≥ 0; μ finite     |
/// | u        | N        | input u(0 … N−1)                                     |
/// | y        | N        | measured output (predict, residuals)                 |
/// | out      | N        | y_sim, ŷ(t|t−1) or ε(t); must not overlap u or y     |
///
/// Complexity O(N · (na + nb + nc + nd + nf + d)); no heap: each filter is a
/// `TransferFunction` with inline state, the data are read through spans. Every function
/// runs the recursion twice — once to check that it stays finite, once to write — so that on
/// any error the output span is left untouched.
///
/// Errors (`Status`): lengths differ → `size_mismatch`; a NaN/inf sample → `non_finite`
/// naming the signal and index; a non-monic A, C, D or F, nk < 0, d < 0, a non-finite
/// intercept or an output overlapping an input → `invalid_argument`; a recursion that
/// overflows (an unstable F, A or C on a long record) → `non_finite` naming the sample.

#include <algorithm>
#include <array>
#include <cstddef>
#include <span>
#include <string_view>
#include <type_traits>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/difference.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/transfer_function.hpp"

namespace magctl::ident {

namespace detail {

/// One rational stage of a predictor; dead time is applied by indexing, so MaxDelay = 0.
template <Scalar S>
using PredictorStage = TransferFunction<S, default_max_coeffs, 0>;

/// Checks the parts of a `PolyModel` that its aggregate type cannot enforce.
template <Scalar S>
[[nodiscard]] Status check_model(const PolyModel<S>& m, std::string_view who) noexcept {
  const struct {
    const Polynomial<S>* p;
    const char* name;
  } monic[] = {{&m.a, "A"}, {&m.c, "C"}, {&m.d, "D"}, {&m.f, "F"}};
  for (const auto& [p, name] : monic)
    if (!p->is_monic())
      return make_error(ErrorCode::invalid_argument, who, ": ", name, "(q) must be monic, its leading coefficient is ",
                        (*p)[0]);
  if (m.nk < 0) return make_error(ErrorCode::invalid_argument, who, ": dead time nk = ", m.nk, " must be >= 0");
  if (m.diff < 0 || m.diff >= default_max_coeffs)
    return make_error(ErrorCode::invalid_argument, who, ": differencing order d = ", m.diff, " must be in [0, ",
                      default_max_coeffs - 1, "]");
  if (!is_finite(m.intercept)) return make_error(ErrorCode::invalid_argument, who, ": the intercept is not finite");
  return {};
}

template <Scalar S>
[[nodiscard]] Status check_output(std::span<const S> in, std::span<S> out, const char* in_name,
                                  std::string_view who) noexcept {
  if (out.size() != in.size())
    return make_error(ErrorCode::size_mismatch, who, ": the output has ", out.size(), " samples, ", in_name, " has ",
                      in.size());
  if (magctl::detail::overlaps<S>(in.data(), in.size(), out.data(), out.size()))
    return make_error(ErrorCode::invalid_argument, who, ": the output span overlaps ", in_name,
                      "; pass a separate buffer");
  return {};
}

/// The one prediction-error recursion of ident/ (file comment), on signals already
/// differenced: for τ = 0 … n − 1, with w(τ) = `w_at(τ)` and the delayed input v(τ − nk) =
/// `v_at(τ)`,
///
///     x = B/F v(τ − nk),   z = A w − μ − x,   ε = D/C z,
///
/// each handed to `sink(τ, x, z, ε)`. Every filter starts from rest at τ = 0. Stops with
/// `non_finite` at the first z or ε that is not finite, naming sample τ + `offset`.
/// noexcept, O(n · (na + nb + nc + nd + nf)), no heap. Used by `residuals`/`predict` (through
/// `run_prediction_error`) and by prediction-error minimisation (ident/pem.hpp).
template <Scalar S, class W, class V, class Sink>
[[nodiscard]] Status prediction_error_recursion(const PolyModel<S>& m, std::size_t n, W&& w_at, V&& v_at,
                                                Sink&& sink, std::string_view who, std::size_t offset = 0) noexcept {
  auto bf = PredictorStage<S>::make(m.b, m.f, 0);
  if (!bf.ok()) return bf.error();
  auto aw = PredictorStage<S>::make(m.a, Polynomial<S>{}, 0);
  if (!aw.ok()) return aw.error();
  auto dc = PredictorStage<S>::make(m.d, m.c, 0);
  if (!dc.ok()) return dc.error();
  for (std::size_t t = 0; t < n; ++t) {
    const S x = bf->step(v_at(t));
    const S z = aw->step(w_at(t)) - m.intercept - x;
    if (!is_finite(z))
      return make_error(ErrorCode::non_finite, who, ": the recursion overflowed at sample ", t + offset,
                        " (is F unstable?)");
    const S e = dc->step(z);
    if (!is_finite(e))
      return make_error(ErrorCode::non_finite, who, ": the prediction error overflowed at sample ", t + offset,
                        " (is C unstable?)");
    sink(t, x, z, e);
  }
  return {};
}

/// Runs ε(t) of the file comment for t = 0 … N−1 on the measured u, y and hands each to
/// `sink(t, ε)`: ε(t) = 0 for t < d, then the recursion on w = ∇ᵈy, v = ∇ᵈu, differenced
/// sample by sample (no copy). Inputs are validated by the caller.
template <Scalar S, class Sink>
[[nodiscard]] Status run_prediction_error(const PolyModel<S>& m, std::span<const S> u, std::span<const S> y,
                                          Sink&& sink, std::string_view who) noexcept {
  auto nabla = difference_operator<S>(m.diff, who);
  if (!nabla.ok()) return nabla.error();
  const Polynomial<S>& del = nabla.value();
  const auto d = static_cast<std::size_t>(m.diff);
  const auto nk = static_cast<std::size_t>(m.nk);
  const std::size_t head = std::min(d, y.size());
  for (std::size_t t = 0; t < head; ++t) sink(t, S(0));
  return prediction_error_recursion(
      m, y.size() - head, [&](std::size_t t) { return difference_at(del, y, t + d); },
      [&](std::size_t t) { return t >= nk ? difference_at(del, u, t + d - nk) : S(0); },
      [&](std::size_t t, S, S, S e) { sink(t + d, e); }, who, d);
}

/// The checks and the two passes of `residuals` and `predict`: validate, run the recursion
/// once to see that it stays finite, then once more handing each ε(t) to `write(t, ε)`.
template <Scalar S, class Write>
[[nodiscard]] Status checked_prediction_error(const PolyModel<S>& model, std::span<const S> u, std::span<const S> y,
                                              std::span<S> out, Write&& write, std::string_view who) noexcept {
  MAGCTL_TRY(check_model(model, who));
  MAGCTL_TRY(check_signals<S>(u, y, 0, who));
  MAGCTL_TRY(check_output<S>(y, out, "y", who));
  MAGCTL_TRY(check_output<S>(u, out, "u", who));
  MAGCTL_TRY(run_prediction_error(model, u, y, [](std::size_t, S) {}, who));
  return run_prediction_error(model, u, y, write, who);
}

/// Runs y_sim(t) of the file comment and hands each to `sink(t, y_sim)`.
template <Scalar S, class Sink>
[[nodiscard]] Status run_simulation(const PolyModel<S>& m, std::span<const S> u, Sink&& sink,
                                    std::string_view who) noexcept {
  auto bf = PredictorStage<S>::make(m.b, m.f, 0);
  if (!bf.ok()) return bf.error();
  auto ia = PredictorStage<S>::make(Polynomial<S>{}, m.a, 0);
  if (!ia.ok()) return ia.error();
  const auto nk = static_cast<std::size_t>(m.nk);
  // drift[j] = μ integrated j times from t = 0 (drift[0] = μ).
  std::array<S, default_max_coeffs> drift{};
  for (std::size_t t = 0; t < u.size(); ++t) {
    drift[0] = m.intercept;
    for (int j = 1; j <= m.diff; ++j) drift[static_cast<std::size_t>(j)] += drift[static_cast<std::size_t>(j - 1)];
    const S x = bf->step(t >= nk ? u[t - nk] : S(0));
    const S ys = ia->step(x + drift[static_cast<std::size_t>(m.diff)]);
    if (!is_finite(x) || !is_finite(ys))
      return make_error(ErrorCode::non_finite, who, ": the simulation overflowed at sample ", t,
                        " (is F or A unstable?)");
    sink(t, ys);
  }
  return {};
}

}  // namespace detail

/// Noise-free simulation y_sim = 1/A · [B/F u(t − nk) + μ/∇ᵈ] from rest (file comment).
/// `y_out` is left untouched on error.
template <Scalar S>
[[nodiscard]] Status simulate(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                              std::type_identity_t<std::span<S>> y_out) noexcept {
  constexpr std::string_view who = "simulate";
  MAGCTL_TRY(detail::check_model(model, who));
  MAGCTL_TRY(detail::check_output<S>(u, y_out, "u", who));
  for (std::size_t t = 0; t < u.size(); ++t)
    if (!is_finite(u[t]))
      return make_error(ErrorCode::non_finite, who, ": input u sample ", t, " is not finite");
  MAGCTL_TRY(detail::run_simulation(model, u, [](std::size_t, S) {}, who));
  return detail::run_simulation(model, u, [&](std::size_t t, S v) { y_out[t] = v; }, who);
}

/// Prediction errors ε(t) = D/C [A ∇ᵈy − μ − B/F ∇ᵈu(t − nk)] from rest (file comment);
/// ε(t) = 0 for t < d. `e_out` is left untouched on error.
template <Scalar S>
[[nodiscard]] Status residuals(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                               std::type_identity_t<std::span<const S>> y,
                               std::type_identity_t<std::span<S>> e_out) noexcept {
  return detail::checked_prediction_error<S>(model, u, y, e_out, [&](std::size_t t, S e) { e_out[t] = e; },
                                             "residuals");
}

/// One-step-ahead prediction ŷ(t | t−1) = y(t) − ε(t) from rest (file comment);
/// ŷ(t) = y(t) for t < d. `yhat_out` is left untouched on error.
template <Scalar S>
[[nodiscard]] Status predict(const PolyModel<S>& model, std::type_identity_t<std::span<const S>> u,
                             std::type_identity_t<std::span<const S>> y,
                             std::type_identity_t<std::span<S>> yhat_out) noexcept {
  return detail::checked_prediction_error<S>(
      model, u, y, yhat_out, [&](std::size_t t, S e) { yhat_out[t] = y[t] - e; }, "predict");
}

/// Number of free parameters of a model: na + nb + nc + nd + nf, plus 1 if the intercept was
/// estimated (a `PolyModel` cannot tell a fitted zero intercept from an absent one). Used by
/// the information criteria.
template <Scalar S>
[[nodiscard]] int parameter_count(const PolyModel<S>& m, bool intercept_estimated) noexcept {
  return m.a.order() + static_cast<int>(m.b.size()) + m.c.order() + m.d.order() + m.f.order() +
         (intercept_estimated ? 1 : 0);
}

}  // namespace magctl::ident
