#pragma once
/// \file model/polynomial.hpp
/// Polynomials in the backward shift operator q⁻¹, MATLAB/Octave `idpoly` convention:
///
///     P(q) = p0 + p1 q⁻¹ + … + pn q⁻ⁿ
///
/// A and F are monic (p0 = 1); B starts at b0 and its dead time nk is kept beside it, not as
/// leading zeros. Roots are those of zⁿ P(z⁻¹) = p0 zⁿ + p1 zⁿ⁻¹ + … + pn, so "stable" means
/// every root strictly inside the unit circle.
///
/// Storage is inline (at most `MaxCoeffs` coefficients, runtime size): no heap, ever.
///
/// Free functions below the class (all noexcept, heap-free, O(n·m) at most):
///
/// | function            | result                                   | fails when                 |
/// |---------------------|------------------------------------------|----------------------------|
/// | `multiply(p, q)`    | (p·q)(q⁻¹), the convolution of the coeffs | size p + q − 1 > MaxCoeffs, overflow |
/// | `add(p, q)`         | p + q (shorter one zero-padded)          | overflow to ±inf           |
/// | `subtract(p, q)`    | p − q                                    | overflow to ±inf           |
/// | `differencing(d)`   | ∇ᵈ = (1 − q⁻¹)ᵈ, binomial coefficients  | d < 0 or d + 1 > MaxCoeffs |

#include <algorithm>
#include <array>
#include <complex>
#include <cstddef>
#include <span>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/detail/eigenvalues.hpp"

namespace magctl {

/// Default capacity of a polynomial: orders up to 23 (24 coefficients).
inline constexpr int default_max_coeffs = 24;

template <Scalar S, int MaxCoeffs = default_max_coeffs>
class Polynomial {
  static_assert(MaxCoeffs >= 1, "a polynomial holds at least one coefficient");

 public:
  using scalar_type = S;
  static constexpr int max_coeffs = MaxCoeffs;
  using Coeffs = VecMax<S, MaxCoeffs>;
  using Roots = Eigen::Matrix<std::complex<S>, Eigen::Dynamic, 1, Eigen::ColMajor,
                              (MaxCoeffs > 1 ? MaxCoeffs - 1 : 1), 1>;

  /// The constant polynomial 1 (a monic polynomial of order 0).
  Polynomial() noexcept : c_(Coeffs::Ones(1)) {}

  /// p0 + p1 q⁻¹ + … from `coeffs`; refuses empty, oversized or non-finite input.
  [[nodiscard]] static Result<Polynomial> make(std::span<const S> coeffs) noexcept {
    if (coeffs.empty()) return make_error(ErrorCode::invalid_argument, "Polynomial: no coefficients");
    if (coeffs.size() > static_cast<std::size_t>(MaxCoeffs))
      return make_error(ErrorCode::size_mismatch, "Polynomial: ", coeffs.size(),
                        " coefficients exceed the capacity MaxCoeffs = ", MaxCoeffs);
    Polynomial p;
    p.c_.resize(static_cast<Index>(coeffs.size()));
    for (std::size_t i = 0; i < coeffs.size(); ++i) {
      if (!is_finite(coeffs[i]))
        return make_error(ErrorCode::non_finite, "Polynomial: coefficient ", i, " is not finite");
      p.c_[static_cast<Index>(i)] = coeffs[i];
    }
    return p;
  }
  [[nodiscard]] static Result<Polynomial> make(std::initializer_list<S> coeffs) noexcept {
    return make(std::span<const S>(coeffs.begin(), coeffs.size()));
  }

  /// 1 + a1 q⁻¹ + … + an q⁻ⁿ from the non-leading coefficients (A, C, D, F).
  [[nodiscard]] static Result<Polynomial> monic(std::span<const S> tail) noexcept {
    if (tail.size() + 1 > static_cast<std::size_t>(MaxCoeffs))
      return make_error(ErrorCode::size_mismatch, "Polynomial: order ", tail.size(),
                        " exceeds the capacity MaxCoeffs - 1 = ", MaxCoeffs - 1);
    Polynomial p;
    p.c_.resize(static_cast<Index>(tail.size() + 1));
    p.c_[0] = S(1);
    for (std::size_t i = 0; i < tail.size(); ++i) {
      if (!is_finite(tail[i]))
        return make_error(ErrorCode::non_finite, "Polynomial: coefficient ", i + 1, " is not finite");
      p.c_[static_cast<Index>(i + 1)] = tail[i];
    }
    return p;
  }

  /// Number of coefficients (order + 1).
  [[nodiscard]] Index size() const noexcept { return c_.size(); }
  /// Highest power of q⁻¹ present (trailing zeros included).
  [[nodiscard]] int order() const noexcept { return static_cast<int>(c_.size()) - 1; }
  [[nodiscard]] S operator[](Index i) const noexcept { return c_[i]; }
  [[nodiscard]] const Coeffs& coeffs() const noexcept { return c_; }
  [[nodiscard]] bool is_monic() const noexcept { return c_[0] == S(1); }

  /// P evaluated at q⁻¹ = w (w = e^{−jωT} for the frequency response).
  template <class T>
  [[nodiscard]] T eval_backward(const T& w) const noexcept {
    T acc = T(c_[c_.size() - 1]);
    for (Index i = c_.size() - 2; i >= 0; --i) acc = acc * w + T(c_[i]);
    return acc;
  }

  /// P(1) = Σ pᵢ, the static gain of the polynomial.
  [[nodiscard]] S sum() const noexcept { return c_.sum(); }

  /// Roots of zⁿ P(z⁻¹) with n = order(), from the eigenvalues of the companion matrix
  /// (balanced, then the Francis QR iteration: model/detail/eigenvalues.hpp). A zero leading
  /// coefficient lowers the degree: those roots are at infinity and omitted. A complex pair is
  /// two consecutive entries; NaN entries if the iteration failed (never seen for finite P).
  [[nodiscard]] Roots roots() const noexcept {
    Index lead = 0;
    while (lead < c_.size() && c_[lead] == S(0)) ++lead;
    const Index n = c_.size() - 1 - lead;
    Roots r(n > 0 ? n : 0);
    if (n <= 0) return r;
    constexpr int Max = MaxCoeffs > 1 ? MaxCoeffs - 1 : 1;
    MatMax<S, Max, Max> m = MatMax<S, Max, Max>::Zero(n, n);
    for (Index j = 0; j < n; ++j) m(0, j) = -c_[lead + 1 + j] / c_[lead];
    for (Index i = 1; i < n; ++i) m(i, i - 1) = S(1);
    std::array<S, Max> re{}, im{};
    (void)detail::real_eigenvalues(m.data(), n, /*is_hessenberg=*/true, re.data(), im.data());
    for (Index i = 0; i < n; ++i) r[i] = std::complex<S>(re[static_cast<std::size_t>(i)], im[static_cast<std::size_t>(i)]);
    return r;
  }

  /// Largest root magnitude (0 for a constant).
  [[nodiscard]] S spectral_radius() const noexcept {
    const Roots r = roots();
    S rho = S(0);
    for (Index i = 0; i < r.size(); ++i) rho = std::max(rho, std::abs(r[i]));
    return rho;
  }

  /// Every coefficient is zero: P ≡ 0, which has no roots (every z is one).
  [[nodiscard]] bool is_zero() const noexcept {
    for (Index i = 0; i < c_.size(); ++i)
      if (c_[i] != S(0)) return false;
    return true;
  }

  /// Every root of zⁿ P(z⁻¹) strictly inside |z| < 1 − margin, by the Schur–Cohn test
  /// (`schur_stable`, core/spectral.hpp): O(n²), no eigenvalues. Leading zero coefficients
  /// lower the degree as in `roots()` (roots at infinity are not counted); a nonzero constant
  /// has no roots and is stable for any margin < 1.
  ///
  /// **The zero polynomial is not stable.** P ≡ 0 has no roots to judge — as a denominator it is
  /// no filter at all (y·0 = B u), and "stable" is the promise that 1/P can be run. So
  /// `is_stable()` answers false for it, which keeps the snippet `if (den.is_stable())` a bool
  /// and safe, and `stability()` says why, as an Error. (`Polynomial::make` keeps accepting
  /// zeros: a zero numerator, or a difference p − p, is a valid polynomial; the places that use
  /// a polynomial as a denominator — `TransferFunction::make`, `filter` — refuse a0 = 0.)
  [[nodiscard]] bool is_stable(S margin = S(0)) const noexcept {
    Index lead = 0;
    while (lead < c_.size() && c_[lead] == S(0)) ++lead;
    const S radius = S(1) - margin;
    if (lead == c_.size()) return false;  // P ≡ 0: see above
    const std::span<const S> a(c_.data() + lead, static_cast<std::size_t>(c_.size() - lead));
    return detail::schur_stable_upto<detail::SpectralWork<S>, static_cast<std::size_t>(MaxCoeffs - 1)>(a, radius);
  }

  /// `is_stable(margin)` as a `Result`, for callers that must tell "unstable" from "cannot be
  /// judged": Error `invalid_argument` for the zero polynomial (no roots) and for a margin that
  /// is not finite or not < 1 (no circle |z| < 1 − margin); otherwise true or false.
  [[nodiscard]] Result<bool> stability(S margin = S(0)) const noexcept {
    if (!is_finite(margin) || !(margin < S(1)))
      return make_error(ErrorCode::invalid_argument, "Polynomial::stability: margin = ", margin,
                        " must be finite and < 1 (the radius 1 - margin must be > 0)");
    if (is_zero())
      return make_error(ErrorCode::invalid_argument, "Polynomial::stability: all ", c_.size(),
                        " coefficients are zero: the zero polynomial has no roots to judge");
    return is_stable(margin);
  }

 private:
  Coeffs c_;
};

/// p·q: the product in q⁻¹, i.e. the convolution (p * q)ₖ = Σᵢ pᵢ qₖ₋ᵢ, with
/// p.size() + q.size() − 1 coefficients. Used to combine model polynomials (A·F, D·A, ∇ᵈ·A).
template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<Polynomial<S, MaxCoeffs>> multiply(const Polynomial<S, MaxCoeffs>& p,
                                                        const Polynomial<S, MaxCoeffs>& q) noexcept {
  const Index n = p.size() + q.size() - 1;
  if (n > MaxCoeffs)
    return make_error(ErrorCode::size_mismatch, "multiply: orders ", p.order(), " + ", q.order(),
                      " give order ", n - 1, ", above the capacity MaxCoeffs - 1 = ", MaxCoeffs - 1);
  std::array<S, MaxCoeffs> c{};
  for (Index i = 0; i < p.size(); ++i)
    for (Index j = 0; j < q.size(); ++j) c[static_cast<std::size_t>(i + j)] += p[i] * q[j];
  for (Index k = 0; k < n; ++k)
    if (!is_finite(c[static_cast<std::size_t>(k)]))
      return make_error(ErrorCode::non_finite, "multiply: coefficient ", k, " of the product overflows");
  return Polynomial<S, MaxCoeffs>::make(std::span<const S>(c.data(), static_cast<std::size_t>(n)));
}

namespace detail {
template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<Polynomial<S, MaxCoeffs>> add_scaled(const Polynomial<S, MaxCoeffs>& p,
                                                          const Polynomial<S, MaxCoeffs>& q, S sign,
                                                          const char* who) noexcept {
  const Index n = std::max(p.size(), q.size());
  std::array<S, MaxCoeffs> c{};
  for (Index i = 0; i < p.size(); ++i) c[static_cast<std::size_t>(i)] += p[i];
  for (Index i = 0; i < q.size(); ++i) c[static_cast<std::size_t>(i)] += sign * q[i];
  for (Index k = 0; k < n; ++k)
    if (!is_finite(c[static_cast<std::size_t>(k)]))
      return make_error(ErrorCode::non_finite, who, ": coefficient ", k, " of the result overflows");
  return Polynomial<S, MaxCoeffs>::make(std::span<const S>(c.data(), static_cast<std::size_t>(n)));
}
}  // namespace detail

/// p + q, coefficient by coefficient; the shorter polynomial is padded with zeros. The result
/// keeps max(p.size(), q.size()) coefficients (trailing zeros are not trimmed).
template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<Polynomial<S, MaxCoeffs>> add(const Polynomial<S, MaxCoeffs>& p,
                                                   const Polynomial<S, MaxCoeffs>& q) noexcept {
  return detail::add_scaled(p, q, S(1), "add");
}

/// p − q, as `add`.
template <Scalar S, int MaxCoeffs>
[[nodiscard]] Result<Polynomial<S, MaxCoeffs>> subtract(const Polynomial<S, MaxCoeffs>& p,
                                                        const Polynomial<S, MaxCoeffs>& q) noexcept {
  return detail::add_scaled(p, q, S(-1), "subtract");
}

/// The differencing operator ∇ᵈ = (1 − q⁻¹)ᵈ of an ARIMA(X) model: coefficient k is
/// (−1)ᵏ·C(d, k). d = 0 gives the constant 1.
template <Scalar S, int MaxCoeffs = default_max_coeffs>
[[nodiscard]] Result<Polynomial<S, MaxCoeffs>> differencing(int d) noexcept {
  if (d < 0 || d + 1 > MaxCoeffs)
    return make_error(ErrorCode::invalid_argument, "differencing: order d = ", d,
                      " must be in [0, MaxCoeffs - 1 = ", MaxCoeffs - 1, "]");
  std::array<S, MaxCoeffs> c{};
  c[0] = S(1);
  // Multiply by (1 − q⁻¹) d times, in place from the top down (Pascal's rule with signs).
  for (int m = 1; m <= d; ++m)
    for (int k = m; k >= 1; --k) c[static_cast<std::size_t>(k)] -= c[static_cast<std::size_t>(k - 1)];
  return Polynomial<S, MaxCoeffs>::make(std::span<const S>(c.data(), static_cast<std::size_t>(d + 1)));
}

}  // namespace magctl
