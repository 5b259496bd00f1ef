#pragma once
/// \file sim/pi_fit.hpp
/// Fitting a Prandtl–Ishlinskii model (sim/prandtl_ishlinskii.hpp) to a record (v, y): the
/// weights by non-negative least squares, and for the modified PI the output polynomial.
///
/// Classical PI. With thresholds r_1 < … < r_n given, the output is linear in the weights,
///
///     y_k ≈ p0 w_k + Σ_j p_j z_j,k(w),   w = v + b,   i.e.  y ≈ Φ p
///
/// (Φ's columns are the input and each play's output over the record, the plays starting
/// loaded from 0 to b). The weights are found by min ‖Φ p − y‖ subject to p ≥ 0 — Lawson &
/// Hanson's NNLS (sim/detail/nnls.hpp), on the QR-reduced problem [R z] of [Φ y] — which keeps
/// the loading curve increasing, hence the model invertible (Al Janaideh 2023, "identification";
/// Kuhnen 2003 fits the same way). A threshold 0 in the list is the linear term: then no separate
/// p0 column is added. `output_offset` adds a free constant, y ≈ c0 + Φp (a loop whose centre is
/// not the rest point), eliminated exactly by centring Φ and y before the NNLS.
///
/// Modified PI (`polynomial_degree` d ≥ 2): y ≈ g(Φ p), g(x) = c0 + … + c_d x^d, is bilinear in
/// (p, c). It is fitted by alternation, each half an exact least-squares problem:
///
///     p ← NNLS(Φ, y);  repeat `iterations` times:
///         c ← min ‖V(Φp) c − y‖      (V: the Vandermonde matrix of x = Φp, scaled by max |x|)
///         p ← NNLS(Φ, g⁻¹(y))        (g inverted per sample on the data's x range)
///
/// stopping when the RMS error of y − g(Φp) improves by less than 1e-9 relative; the best
/// iterate is returned. g must increase over the PI outputs of the record (checked; the returned
/// domain is that range widened by `domain_margin` of its width on each side, shrunk back to the
/// data range if g does not increase there). The pair (p, c) is unique only up to x → αx: the
/// fit's scale is whatever the alternation settles at, the model's output is not affected.
///
/// Refused (Error naming the cause): spans of different lengths or too short (fewer samples
/// than unknowns + 1), non-finite data (the index), thresholds not finite, negative or not
/// strictly ascending, more thresholds than MaxOperators, a play that never moves over the record
/// (its threshold exceeds the input's excursion) or any other rank-deficient Φ (the smallest
/// equilibrated singular value and the column it loads most), an x range on which no increasing
/// g of the degree fits.
///
/// Offline: allocates O(rows · n) for Φ; O(rows · n²) flops per NNLS; the spans are read, never
/// copied.

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>
#include <Eigen/SVD>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/detail/nnls.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"

namespace magctl::sim {

/// Options of `fit_prandtl_ishlinskii`.
template <Scalar S>
struct PiFitOptions {
  int polynomial_degree = 1;  ///< 1: classical PI (g = identity); 2…5: modified PI, g fitted
  S input_offset = 0;         ///< b (not fitted): the plays start loaded from 0 to b
  int iterations = 50;        ///< alternations of the modified fit, ≥ 1
  S domain_margin = S(0.1);   ///< the returned domain: the data's x range widened by this fraction per side
  bool output_offset = false; ///< classical PI only: fit a constant c0 too, g(x) = c0 + x (a loop not centred on 0)
};

/// A fitted model and how well it reproduces the record.
template <Scalar S, int MaxOperators>
struct PiFit {
  PrandtlIshlinskiiParams<S, MaxOperators> params{};
  double rms_error = 0;     ///< RMS of y − model(v), units of y
  double rms_percent = 0;   ///< 100 · rms_error / ((max y − min y)/2)
  int iterations = 0;       ///< alternations used (0 for the classical fit)
  int active_weights = 0;   ///< weights held at 0 by the constraint
};

namespace detail {

/// ‖·‖ of a residual, root mean square.
[[nodiscard]] inline double rms(const Eigen::VectorXd& e) { return e.size() ? std::sqrt(e.squaredNorm() / double(e.size())) : 0.0; }

/// Solves g(x) = y for x in [lo, hi] (g increasing there): bisection-safeguarded Newton.
[[nodiscard]] inline double invert_increasing(const std::vector<double>& c, double y, double lo, double hi, double x0) {
  const auto g = [&](double x) {
    double a = 0;
    for (std::size_t m = c.size(); m-- > 0;) a = a * x + c[m];
    return a;
  };
  const auto dg = [&](double x) {
    double a = 0;
    for (std::size_t m = c.size(); m-- > 1;) a = a * x + double(m) * c[m];
    return a;
  };
  if (y <= g(lo)) return lo;
  if (y >= g(hi)) return hi;
  double x = std::clamp(x0, lo, hi);
  for (int it = 0; it < 100; ++it) {
    const double f = g(x) - y;
    if (f == 0) return x;
    if (f < 0) lo = x; else hi = x;
    double next = x - f / dg(x);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::abs(next - x) <= 4e-16 * std::max(std::abs(x), 1.0)) return next;
    x = next;
  }
  return x;
}

[[nodiscard]] inline bool increasing_on(const std::vector<double>& c, double lo, double hi) {
  constexpr int grid = 2048;
  for (int k = 0; k <= grid; ++k) {
    const double x = lo + (hi - lo) * double(k) / grid;
    double d = 0;
    for (std::size_t m = c.size(); m-- > 1;) d = d * x + double(m) * c[m];
    if (!(d > 0)) return false;
  }
  return true;
}

}  // namespace detail

/// Fits a PI model of the given thresholds to the record (v, y) (see the file comment).
template <Scalar S, int MaxOperators>
[[nodiscard]] Result<PiFit<S, MaxOperators>> fit_prandtl_ishlinskii(std::span<const S> v, std::span<const S> y,
                                                                    std::span<const S> thresholds,
                                                                    const PiFitOptions<S>& options = {}) {
  constexpr const char* who = "fit_prandtl_ishlinskii";
  const Index rows = Index(v.size());
  if (v.size() != y.size())
    return make_error(ErrorCode::size_mismatch, who, ": v has ", rows, " samples, y has ", Index(y.size()));
  if (thresholds.size() > std::size_t(MaxOperators))
    return make_error(ErrorCode::invalid_argument, who, ": ", Index(thresholds.size()), " thresholds exceed MaxOperators = ",
                      MaxOperators);
  const int d = options.polynomial_degree;
  if (d < 1 || d > pi_max_polynomial_degree)
    return make_error(ErrorCode::invalid_argument, who, ": polynomial_degree = ", d, " must be in [1, ",
                      pi_max_polynomial_degree, "]");
  if (options.iterations < 1)
    return make_error(ErrorCode::invalid_argument, who, ": iterations = ", options.iterations, " must be >= 1");
  if (!is_finite(options.input_offset))
    return make_error(ErrorCode::non_finite, who, ": input_offset = ", options.input_offset, " must be finite");
  if (!is_finite(options.domain_margin) || options.domain_margin < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": domain_margin = ", options.domain_margin,
                      " must be finite and >= 0");
  const int n = int(thresholds.size());
  for (int j = 0; j < n; ++j) {
    const S r = thresholds[std::size_t(j)];
    if (!is_finite(r)) return make_error(ErrorCode::non_finite, who, ": thresholds[", j, "] = ", r, " must be finite");
    if (r < S(0)) return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r, " must be >= 0");
    if (j > 0 && !(r > thresholds[std::size_t(j - 1)]))
      return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r, " must be > thresholds[", j - 1,
                        "] = ", thresholds[std::size_t(j - 1)], " (strictly ascending)");
  }
  const bool zero_play = n > 0 && thresholds[0] == S(0);
  const int cols = n + (zero_play ? 0 : 1);  // column 0: the linear term (or the threshold-0 play)
  if (rows < Index(cols + d + 1))
    return make_error(ErrorCode::insufficient_data, who, ": ", rows, " samples for ", cols + d, " unknowns");
  for (Index k = 0; k < rows; ++k) {
    if (!is_finite(v[std::size_t(k)]))
      return make_error(ErrorCode::non_finite, who, ": v[", k, "] = ", v[std::size_t(k)], " is not finite");
    if (!is_finite(y[std::size_t(k)]))
      return make_error(ErrorCode::non_finite, who, ": y[", k, "] = ", y[std::size_t(k)], " is not finite");
  }

  // Φ: the linear term, then each play's output over the record (double precision).
  const double b = double(options.input_offset);
  Eigen::MatrixXd phi(rows, cols);
  {
    std::vector<double> z(static_cast<std::size_t>(n));
    for (int j = 0; j < n; ++j) z[std::size_t(j)] = detail::play(b, double(thresholds[std::size_t(j)]), 0.0);
    for (Index k = 0; k < rows; ++k) {
      const double w = double(v[std::size_t(k)]) + b;
      int c = 0;
      if (!zero_play) phi(k, c++) = w;
      for (int j = 0; j < n; ++j) {
        z[std::size_t(j)] = detail::play(w, double(thresholds[std::size_t(j)]), z[std::size_t(j)]);
        phi(k, c++) = z[std::size_t(j)];
      }
    }
  }
  Eigen::VectorXd yd(rows);
  for (Index k = 0; k < rows; ++k) yd(k) = double(y[std::size_t(k)]);
  // A free constant c0 next to p ≥ 0: eliminated by centring Φ and y (the constant's least-squares
  // value for any p is mean(y) − mean(Φ)p), restored after the fit.
  const bool offset = options.output_offset && d == 1;
  Eigen::RowVectorXd phi_mean = Eigen::RowVectorXd::Zero(cols);
  double y_mean = 0;
  Eigen::MatrixXd phi_raw;
  if (offset) {
    phi_raw = phi;
    phi_mean = phi.colwise().mean();
    y_mean = yd.mean();
    phi.rowwise() -= phi_mean;
    yd.array() -= y_mean;
  }
  // A column that never changes is a play that never moves (or an input that is constant).
  const auto column_name = [&](Index c, Message& m) {
    if (!zero_play && c == 0) m << "the linear term";
    else {
      const int j = int(c) - (zero_play ? 0 : 1);
      m << "thresholds[" << j << "] = " << thresholds[std::size_t(j)];
    }
  };
  for (Index c = 0; c < cols; ++c)
    if (phi.col(c).cwiseAbs().maxCoeff() == 0) {
      Error e{ErrorCode::rank_deficient, {}};
      e.message << who << ": rank deficient: ";
      column_name(c, e.message);
      e.message << " never moves over the record (the input's excursion from the offset, max |v| = "
                << double(v.size() ? Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>(v.data(), rows).cwiseAbs().maxCoeff() : S(0))
                << ", does not exceed it)";
      return e;
    }
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(phi);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(cols).template triangularView<Eigen::Upper>();
  {
    Eigen::VectorXd scale = r.colwise().norm().transpose();
    const Eigen::MatrixXd eq = r * scale.cwiseInverse().asDiagonal();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(eq, Eigen::ComputeFullV);
    const auto& sv = svd.singularValues();
    const double tol = double(std::max<Index>(rows, cols)) * std::numeric_limits<double>::epsilon() * sv(0);
    if (!(sv(cols - 1) > tol)) {
      Index worst = 0;
      svd.matrixV().col(cols - 1).cwiseAbs().maxCoeff(&worst);
      Error e{ErrorCode::rank_deficient, {}};
      e.message << who << ": rank deficient: the columns of the plays are dependent (smallest equilibrated singular value "
                << sv(cols - 1) / sv(0) << " of the largest, tolerance " << tol / sv(0) << "); most involved: ";
      column_name(worst, e.message);
      return e;
    }
  }
  const auto nnls_on = [&](const Eigen::VectorXd& target) {
    const Eigen::VectorXd qt = qr.householderQ().transpose() * target;
    return detail::nnls_triangular(r, qt.head(cols));
  };

  PiFit<S, MaxOperators> fit;
  auto sol = nnls_on(yd);
  if (!sol.converged)
    return make_error(ErrorCode::not_converged, who, ": NNLS stopped after ", sol.iterations, " iterations");
  Eigen::VectorXd p = sol.x;
  Eigen::VectorXd x = phi * p;
  std::vector<double> coeffs{offset ? y_mean - phi_mean.dot(p) : 0.0, 1.0};
  if (offset) {
    phi = phi_raw;
    yd.array() += y_mean;
    x = phi * p;
  }
  double best_rms = detail::rms(yd - x - Eigen::VectorXd::Constant(rows, coeffs[0]));
  Eigen::VectorXd best_p = p;
  std::vector<double> best_c = coeffs;
  double lo = x.minCoeff(), hi = x.maxCoeff();
  if (d >= 2) {
    best_rms = std::numeric_limits<double>::infinity();
    double prev = std::numeric_limits<double>::infinity();
    for (int it = 1; it <= options.iterations; ++it) {
      // c ← least squares of y on powers of x (scaled for conditioning).
      const double sx = std::max(x.cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
      Eigen::MatrixXd vand(rows, d + 1);
      for (Index k = 0; k < rows; ++k) {
        double pw = 1;
        for (int m = 0; m <= d; ++m) {
          vand(k, m) = pw;
          pw *= x(k) / sx;
        }
      }
      const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> vqr(vand);
      if (vqr.rank() < d + 1)
        return make_error(ErrorCode::rank_deficient, who, ": the PI output takes too few distinct values to fit a degree-",
                          d, " polynomial");
      const Eigen::VectorXd a = vqr.solve(yd);
      std::vector<double> c(std::size_t(d + 1));
      for (int m = 0; m <= d; ++m) c[std::size_t(m)] = a(m) / std::pow(sx, m);
      lo = x.minCoeff();
      hi = x.maxCoeff();
      if (!detail::increasing_on(c, lo, hi)) {
        if (it == 1)
          return make_error(ErrorCode::invalid_argument, who, ": the best degree-", d,
                            " output polynomial does not increase over the PI's output range [", lo, ", ", hi,
                            "] (no invertible modified PI fits; try a lower degree)");
        break;
      }
      Eigen::VectorXd model(rows);
      for (Index k = 0; k < rows; ++k) {
        double acc = 0;
        for (int m = d; m >= 0; --m) acc = acc * x(k) + c[std::size_t(m)];
        model(k) = acc;
      }
      const double e = detail::rms(yd - model);
      if (e < best_rms) {
        best_rms = e;
        best_p = p;
        best_c = c;
        fit.iterations = it;
      }
      if (!(e < prev * (1 - 1e-9))) break;
      prev = e;
      // p ← NNLS against g⁻¹(y).
      Eigen::VectorXd target(rows);
      for (Index k = 0; k < rows; ++k) target(k) = detail::invert_increasing(c, yd(k), lo, hi, x(k));
      sol = nnls_on(target);
      if (!sol.converged)
        return make_error(ErrorCode::not_converged, who, ": NNLS stopped after ", sol.iterations, " iterations");
      p = sol.x;
      x = phi * p;
    }
    x = phi * best_p;
    lo = x.minCoeff();
    hi = x.maxCoeff();
  }

  auto& out = fit.params;
  out.operators = n;
  int c = 0;
  out.linear_weight = zero_play ? S(0) : S(best_p(c++));
  for (int j = 0; j < n; ++j) {
    out.thresholds[std::size_t(j)] = thresholds[std::size_t(j)];
    out.weights[std::size_t(j)] = S(best_p(c++));
  }
  for (Index k = 0; k < best_p.size(); ++k)
    if (best_p(k) == 0) ++fit.active_weights;
  out.input_offset = options.input_offset;
  out.output_polynomial.fill(S(0));
  for (std::size_t m = 0; m < best_c.size(); ++m) out.output_polynomial[m] = S(best_c[m]);
  if (d >= 2) {
    const double margin = double(options.domain_margin) * (hi - lo);
    const bool wide = detail::increasing_on(best_c, lo - margin, hi + margin);
    out.domain_lo = S(wide ? lo - margin : lo);
    out.domain_hi = S(wide ? hi + margin : hi);
  }
  // The reported error: the model as it will run (in S), on the record.
  auto model = PrandtlIshlinskii<S, MaxOperators>::make(out);
  if (!model.ok()) return model.error();
  double sum = 0, ymin = yd.minCoeff(), ymax = yd.maxCoeff();
  for (Index k = 0; k < rows; ++k) {
    const double e = yd(k) - double(model->step(v[std::size_t(k)]));
    sum += e * e;
  }
  fit.rms_error = std::sqrt(sum / double(rows));
  fit.rms_percent = ymax > ymin ? 100.0 * fit.rms_error / (0.5 * (ymax - ymin)) : 0.0;
  return fit;
}

}  // namespace magctl::sim
