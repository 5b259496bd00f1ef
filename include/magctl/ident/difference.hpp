#pragma once
/// \file ident/difference.hpp
/// Differencing of a recorded signal, the ∇ᵈ of ARIMA(X) models (Box & Jenkins, *Time Series
/// Analysis*, ch. 4 and 11):
///
///     ∇ᵈx(t) = Σ_{k=0}^{d} ∇_k x(t − k),   ∇ = 1 − q⁻¹,  ∇_k = (−1)ᵏ C(d, k)
///
/// (the coefficients are `differencing<S>(d)` of model/polynomial.hpp). From measured samples
/// only, ∇ᵈx(t) exists for t ≥ d: a record of N samples has N − d differences (none if N ≤ d).
///
/// | function                          | use                         | cost           | allocates |
/// |-----------------------------------|-----------------------------|----------------|-----------|
/// | `detail::difference_at(∇, x, t)`  | one sample, t ≥ d (trusted) | O(d)           | no        |
/// | `difference(x, d, out)`           | a record into a span        | O(N·d)         | no        |
/// | `difference(x, d)`                | a record into a new vector  | O(N·d)         | N − d     |
///
/// The prediction error (ident/predict.hpp), prediction-error minimisation (ident/pem.hpp) and
/// the identify tool (ARIMAX regressions) all difference through these.
///
/// Errors: d outside [0, default_max_coeffs − 1] → `invalid_argument`; an output span whose
/// length is not max(N − d, 0) → `size_mismatch`; an output overlapping the input →
/// `invalid_argument`. Non-finite samples are differenced like any other (the caller checks).

#include <algorithm>
#include <cstddef>
#include <span>
#include <string_view>
#include <type_traits>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::ident {

namespace detail {

/// ∇ᵈx(t) with ∇ᵈ = `nabla` (d = nabla.order()); requires t ≥ d. noexcept, O(d), no heap.
template <Scalar S, int MaxCoeffs>
[[nodiscard]] S difference_at(const Polynomial<S, MaxCoeffs>& nabla, std::span<const S> x, std::size_t t) noexcept {
  S acc = S(0);
  for (Index k = 0; k < nabla.size(); ++k) acc += nabla[k] * x[t - static_cast<std::size_t>(k)];
  return acc;
}

/// ∇ᵈ's coefficients, with a message that names the caller.
template <Scalar S>
[[nodiscard]] Result<Polynomial<S>> difference_operator(int d, std::string_view who) noexcept {
  if (d < 0 || d >= default_max_coeffs)
    return make_error(ErrorCode::invalid_argument, who, ": differencing order d = ", d, " must be in [0, ",
                      default_max_coeffs - 1, "]");
  return differencing<S>(d);
}

}  // namespace detail

/// out[t] = ∇ᵈx(t + d) for t = 0 … N − d − 1 (file comment); `out` is left untouched on error.
template <Scalar S>
[[nodiscard]] Status difference(std::type_identity_t<std::span<const S>> x, int d,
                                std::type_identity_t<std::span<S>> out) noexcept {
  constexpr std::string_view who = "difference";
  auto del = detail::difference_operator<S>(d, who);
  if (!del.ok()) return del.error();
  const std::size_t n = x.size() > static_cast<std::size_t>(d) ? x.size() - static_cast<std::size_t>(d) : 0;
  if (out.size() != n)
    return make_error(ErrorCode::size_mismatch, who, ": ", x.size(), " samples have ", n, " differences of order ", d,
                      ", but the output holds ", out.size());
  if (magctl::detail::overlaps<S>(x.data(), x.size(), out.data(), out.size()))
    return make_error(ErrorCode::invalid_argument, who, ": the output span overlaps the input; pass a separate buffer");
  for (std::size_t t = 0; t < n; ++t) out[t] = detail::difference_at(*del, x, t + static_cast<std::size_t>(d));
  return {};
}

/// ∇ᵈx(t) for t = d … N − 1 as a new vector of N − d samples (empty if N ≤ d).
template <Scalar S>
[[nodiscard]] Result<std::vector<S>> difference(std::type_identity_t<std::span<const S>> x, int d) {
  std::vector<S> out(x.size() > static_cast<std::size_t>(std::max(d, 0)) ? x.size() - static_cast<std::size_t>(d) : 0);
  MAGCTL_TRY(difference<S>(x, d, std::span<S>(out)));
  return out;
}

}  // namespace magctl::ident
