#pragma once
/// \file ident/detail/pem_initial.hpp
/// The initial estimate of prediction-error minimisation (ident/pem.hpp; Ljung, System
/// Identification, 2nd ed., §10.4; Söderström & Stoica, System Identification, §7.4), in the
/// differenced domain (w = ∇ᵈy, v = ∇ᵈu):
/// - B, F (Box–Jenkins, output error): ARX(nf, nb, nk) by `fit_arx`, then Steiglitz–McBride
///   iterations — refit ARX on u and y filtered by 1/F̂ — which converge to the output-error
///   estimate when the noise is white.
/// - C, D: from the plant residual r = w − μ − B/F v: AR(nd) by least squares when nc = 0,
///   otherwise Hannan–Rissanen (a long AR fit gives ê, then regress r on past r and ê).
/// - ARMAX: `fit_arx` for A, B, μ; with nc > 0 Hannan–Rissanen with a long ARX fit.
/// Start values of F, C, D are made stable by reflecting roots r → 1/r̄ (`pem_stabilize`).
///
/// Every regression is solved by the equilibrated least-squares core (`fit_arx`, or
/// `pem_least_squares` for the Hannan–Rissanen regressions), every residual by the one
/// prediction-error recursion of ident/predict.hpp. `T` is the working precision (double).

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/ident/detail/least_squares.hpp"
#include "magctl/ident/pem_types.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::ident::detail {

/// Moves every root of the monic p with |r| ≥ rmax to 1/r̄ (or onto radius rmax if that is
/// still too large): the start values of F, C, D must be stable. Reflection keeps the shape
/// of |P(e^{jω})| (it scales it by the constant |r|).
template <Scalar T>
void pem_stabilize(Polynomial<T>& p, T rmax) {
  if (p.size() <= 1) return;
  if (schur_stable<T>(std::span<const T>(p.coeffs().data(), static_cast<std::size_t>(p.size())), rmax)) return;
  const auto roots = p.roots();
  std::vector<std::complex<T>> c(1, {T(1), T(0)});
  for (Index i = 0; i < roots.size(); ++i) {
    std::complex<T> r = roots[i];
    const T mag = std::abs(r);
    if (mag >= rmax) r = (mag > T(1) ? std::min(T(1) / mag, rmax) : rmax) * (r / mag);
    c.push_back({T(0), T(0)});
    for (std::size_t k = c.size() - 1; k >= 1; --k) c[k] -= r * c[k - 1];
  }
  std::vector<T> re(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) re[i] = c[i].real();
  if (auto q = Polynomial<T>::make(std::span<const T>(re)); q.ok()) p = q.value();
}

/// min ‖y − Xθ‖ by the equilibrated least-squares core (initial estimates only).
template <Scalar T>
[[nodiscard]] Result<Eigen::Matrix<T, Eigen::Dynamic, 1>> pem_least_squares(
    const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& x, const Eigen::Matrix<T, Eigen::Dynamic, 1>& y,
    std::string_view who) {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  const Index p = x.cols();
  const Matrix factor = ls_factor<T>(x.rows(), p + 1, [&](Index first, Index m, Matrix& block) {
    block.topLeftCorner(m, p) = x.middleRows(first, m);
    block.col(p).head(m) = y.segment(first, m);
  });
  const LsSolution<T> ls = solve_equilibrated<T>(factor, p, x.rows());
  if (ls.outcome == LsOutcome::zero_column)
    return make_error(ErrorCode::rank_deficient, who, ": start regression column ", ls.zero_column,
                      " is identically zero; the data do not determine these orders");
  if (ls.outcome != LsOutcome::solved)
    return make_error(ErrorCode::rank_deficient, who, ": rank-deficient start regression: numerical rank ", ls.rank, " of ",
                      p, " (singular value ratio ", ls.sv_ratio, " <= ", ls.tolerance,
                      "); excite more frequencies or lower the orders");
  if (!is_finite(ls.theta)) return make_error(ErrorCode::non_finite, who, ": the initial estimate overflowed");
  return ls.theta;
}

/// z = A w − μ − B/F vk of `m` (its C, D are ignored: the equation error of an ARX model, or
/// the plant residual of a Box–Jenkins one), by the prediction-error recursion.
template <Scalar T>
[[nodiscard]] Result<std::vector<T>> pem_equation_error(PolyModel<T> m, const std::vector<T>& w,
                                                        const std::vector<T>& vk, std::string_view who) {
  m.c = m.d = Polynomial<T>{};
  std::vector<T> z(w.size());
  MAGCTL_TRY(prediction_error_recursion(
      m, w.size(), [&](std::size_t t) { return w[t]; }, [&](std::size_t t) { return vk[t]; },
      [&](std::size_t t, T, T zt, T) { z[t] = zt; }, who));
  return z;
}

/// 1 + tail[0] q⁻¹ + …; the constant 1 if `tail` does not fit a polynomial.
template <Scalar T>
[[nodiscard]] Polynomial<T> monic_or_one(std::span<const T> tail) noexcept {
  auto p = Polynomial<T>::monic(tail);
  return p.ok() ? p.value() : Polynomial<T>{};
}

/// 1 + 0 q⁻¹ + … + 0 q⁻ⁿ: the neutral start of an order-n noise polynomial.
template <Scalar T>
[[nodiscard]] Polynomial<T> neutral(int n) noexcept {
  const std::vector<T> zeros(static_cast<std::size_t>(n), T(0));
  return monic_or_one<T>(zeros);
}

/// AR(nd) or ARMA(nc, nd) of a residual series r: D r = C e (Hannan–Rissanen when nc > 0).
template <Scalar T>
[[nodiscard]] Status pem_noise_start(const std::vector<T>& r, int nc, int nd, Polynomial<T>& c, Polynomial<T>& d,
                                     std::string_view who) {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  c = d = Polynomial<T>{};
  if (nc == 0 && nd == 0) return {};
  const auto n = static_cast<Index>(r.size());
  std::vector<T> ehat = r;  // innovations: r itself when there is no MA part
  Index start = nd;
  if (nc > 0) {
    Index order = std::max<Index>(20, 3 * (nc + nd));
    order = std::min<Index>(order, n / 10);
    if (order < 1) order = 1;
    Matrix x(n - order, order);
    Vector y(n - order);
    for (Index t = order; t < n; ++t) {
      for (Index i = 0; i < order; ++i) x(t - order, i) = -r[std::size_t(t - 1 - i)];
      y[t - order] = r[std::size_t(t)];
    }
    auto ar = pem_least_squares<T>(x, y, who);
    if (!ar.ok()) return ar.error();
    for (Index t = 0; t < n; ++t) {  // ê = A_long r (the long AR model may exceed a Polynomial)
      T e = r[std::size_t(t)];
      for (Index i = 0; i < order && t - 1 - i >= 0; ++i) e += (*ar)[i] * r[std::size_t(t - 1 - i)];
      ehat[std::size_t(t)] = e;
    }
    start = order + std::max(nc, nd);
  }
  const Index rows = n - start;
  if (rows <= nc + nd) return make_error(ErrorCode::insufficient_data, who, ": too few samples for the noise model");
  Matrix x(rows, nc + nd);
  Vector y(rows);
  for (Index t = start; t < n; ++t) {
    for (int i = 0; i < nd; ++i) x(t - start, i) = -r[std::size_t(t - 1 - i)];
    for (int i = 0; i < nc; ++i) x(t - start, nd + i) = ehat[std::size_t(t - 1 - i)];
    y[t - start] = r[std::size_t(t)];
  }
  auto th = pem_least_squares<T>(x, y, who);
  if (!th.ok()) return th.error();
  d = monic_or_one<T>(std::span<const T>(th->data(), static_cast<std::size_t>(nd)));
  c = monic_or_one<T>(std::span<const T>(th->data() + nd, static_cast<std::size_t>(nc)));
  return {};
}

/// The initial estimate of the file comment, as θ = [a, b, c, d, f, μ?]. `vk` is v delayed
/// by nk (0 before).
template <Scalar T>
[[nodiscard]] Result<Eigen::Matrix<T, Eigen::Dynamic, 1>> pem_initial(const std::vector<T>& v, const std::vector<T>& w,
                                                                      const std::vector<T>& vk, const PemOrders& o,
                                                                      const PemOptions& opt, std::string_view who) {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  const T rmax = T(1) - T(std::max(10.0 * opt.stability_margin, 1e-4));
  const auto n = static_cast<Index>(w.size());
  PolyModel<T> m;  // a, b, c, d, f and μ of the start
  auto from_arx = [&](const ArxFit<T>& fit, Polynomial<T>& den) {
    den = fit.model.a;
    m.b = fit.model.b;
    m.intercept = fit.model.intercept;
  };

  if (o.nb == 0) {
    // Pure ARIMA: w − μ = C/D e; μ from the mean, C and D by Hannan–Rissanen (AR(nd) when nc = 0).
    if (o.intercept) {
      T mean = T(0);
      for (const T x : w) mean += x;
      m.intercept = mean / T(n);
    }
    std::vector<T> r(w.size());
    for (std::size_t t = 0; t < w.size(); ++t) r[t] = w[t] - m.intercept;
    if (!pem_noise_start<T>(r, o.nc, o.nd, m.c, m.d, who).ok()) {
      m.c = neutral<T>(o.nc);
      m.d = neutral<T>(o.nd);
    }
  } else if (o.na > 0) {
    // ARMAX family.
    auto arx = fit_arx<T>(v, w, ArxOrders{o.na, o.nb, o.nk, o.intercept});
    if (!arx.ok()) return arx.error();
    from_arx(arx.value(), m.a);
    if (o.nc > 0) {
      // Hannan–Rissanen: a long ARX model gives the innovations ê.
      Result<ArxFit<T>> longfit = make_error(ErrorCode::insufficient_data, who, ": no long ARX model");
      for (int order = std::max(20, 3 * (o.na + o.nc)); order >= o.na + o.nc && !longfit.ok(); order /= 2)
        longfit = fit_arx<T>(v, w, ArxOrders{order, std::max(order, o.nb), o.nk, o.intercept});
      bool have_c = false;
      if (longfit.ok()) {
        const auto& lm = longfit->model;
        auto ehat = pem_equation_error<T>(lm, w, vk, who);
        const Index start = std::max<Index>(lm.a.order(), Index(o.nk) + lm.b.size() - 1) +
                            std::max<Index>({o.na, Index(o.nk) + o.nb - 1, o.nc});
        const int p = o.na + o.nb + o.nc + (o.intercept ? 1 : 0);
        if (ehat.ok() && n - start > 2 * p) {
          Matrix x(n - start, p);
          Vector y(n - start);
          for (Index t = start; t < n; ++t) {
            const Index row = t - start;
            for (int i = 0; i < o.na; ++i) x(row, i) = -w[std::size_t(t - 1 - i)];
            for (int j = 0; j < o.nb; ++j) x(row, o.na + j) = vk[std::size_t(t - j)];
            for (int i = 0; i < o.nc; ++i) x(row, o.na + o.nb + i) = (*ehat)[std::size_t(t - 1 - i)];
            if (o.intercept) x(row, p - 1) = T(1);
            y[row] = w[std::size_t(t)];
          }
          auto th = pem_least_squares<T>(x, y, who);
          if (th.ok()) {
            auto take = [&](int off, int count) {
              return std::span<const T>(th->data() + off, static_cast<std::size_t>(count));
            };
            m.a = monic_or_one<T>(take(0, o.na));
            if (auto b = Polynomial<T>::make(take(o.na, o.nb)); b.ok()) m.b = b.value();
            m.c = monic_or_one<T>(take(o.na + o.nb, o.nc));
            if (o.intercept) m.intercept = (*th)[p - 1];
            have_c = true;
          }
        }
      }
      if (!have_c) m.c = neutral<T>(o.nc);  // no long model: start from C = 1
    }
  } else {
    // Box–Jenkins family: ARX start, then Steiglitz–McBride for B/F.
    auto arx = fit_arx<T>(v, w, ArxOrders{o.nf, o.nb, o.nk, o.intercept});
    if (!arx.ok()) return arx.error();
    from_arx(arx.value(), m.f);
    if (o.nf > 0) {
      pem_stabilize(m.f, rmax);
      std::vector<T> vf(w.size()), wf(w.size());
      const Polynomial<T> one;
      for (int it = 0; it < opt.init_iterations; ++it) {
        if (!filter(one, m.f, std::span<const T>(v), std::span<T>(vf)).ok() ||
            !filter(one, m.f, std::span<const T>(w), std::span<T>(wf)).ok())
          break;
        auto sm = fit_arx<T>(vf, wf, ArxOrders{o.nf, o.nb, o.nk, o.intercept});
        if (!sm.ok()) break;
        const Polynomial<T> f_old = m.f;
        from_arx(sm.value(), m.f);
        pem_stabilize(m.f, rmax);
        T change = T(0);
        for (Index i = 0; i < m.f.size(); ++i) change = std::max(change, std::abs(m.f[i] - f_old[i]));
        if (change < T(1e-10)) break;
      }
    }
    if (o.nc > 0 || o.nd > 0) {
      // A noise start that cannot be computed (e.g. r ≡ 0 on noise-free data) falls back to
      // C = D = 1; whether the data determine C and D is then the Jacobian's verdict.
      auto r = pem_equation_error<T>(m, w, vk, who);
      if (!r.ok() || !pem_noise_start<T>(*r, o.nc, o.nd, m.c, m.d, who).ok()) {
        m.c = neutral<T>(o.nc);
        m.d = neutral<T>(o.nd);
      }
    }
  }
  pem_stabilize(m.c, rmax);
  pem_stabilize(m.d, rmax);
  pem_stabilize(m.f, rmax);

  Vector theta(o.parameters());
  Index k = 0;
  for (int i = 0; i < o.na; ++i) theta[k++] = m.a[i + 1];
  for (int j = 0; j < o.nb; ++j) theta[k++] = m.b[j];
  for (int i = 0; i < o.nc; ++i) theta[k++] = m.c[i + 1];
  for (int i = 0; i < o.nd; ++i) theta[k++] = m.d[i + 1];
  for (int i = 0; i < o.nf; ++i) theta[k++] = m.f[i + 1];
  if (o.intercept) theta[k++] = m.intercept;
  if (!is_finite(theta)) return make_error(ErrorCode::non_finite, who, ": the initial estimate is not finite");
  return theta;
}

}  // namespace magctl::ident::detail
