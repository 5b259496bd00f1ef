#pragma once
/// \file sim/pi_fit.hpp
/// Fitting a Prandtl–Ishlinskii model (sim/prandtl_ishlinskii.hpp) to a record (v, y): the
/// weights by non-negative least squares, and for the modified PI the output polynomial; and
/// `fit_dead_zone_pi`, the PI with dead-zone output (sim/dead_zone_pi.hpp), for shapes whose
/// least-squares polynomial turns down (documented at its declaration below).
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
/// g of the degree fits (the message names the model, the range and where g' ≤ 0).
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
#include "magctl/sim/dead_zone_pi.hpp"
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

/// The first point of a 2049-point grid on [lo, hi] where g' = (Σ c_m x^m)' is not > 0, or NaN.
[[nodiscard]] inline double first_non_increasing(const std::vector<double>& c, double lo, double hi) {
  constexpr int grid = 2048;
  for (int k = 0; k <= grid; ++k) {
    const double x = lo + (hi - lo) * double(k) / grid;
    double d = 0;
    for (std::size_t m = c.size(); m-- > 1;) d = d * x + double(m) * c[m];
    if (!(d > 0)) return x;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

[[nodiscard]] inline bool increasing_on(const std::vector<double>& c, double lo, double hi) {
  return std::isnan(first_non_increasing(c, lo, hi));
}

/// The regressors of a PI fit: Φ (column 0 the linear term unless a threshold is 0, then one
/// column per play, the plays loaded from 0 to b) and y, in double. Checks the thresholds'
/// values, the record's length against the unknowns, and that every sample is finite.
struct PiRegressors {
  Eigen::MatrixXd phi;
  Eigen::VectorXd y;
  bool zero_play = false;  ///< thresholds[0] == 0: that play is the linear term
  int cols = 0;
};

template <Scalar S>
[[nodiscard]] Result<PiRegressors> pi_regressors(const char* who, std::span<const S> v, std::span<const S> y,
                                                 std::span<const S> thresholds, S input_offset, int extra_unknowns) {
  const Index rows = Index(v.size());
  const int n = int(thresholds.size());
  for (int j = 0; j < n; ++j) {
    const S r = thresholds[std::size_t(j)];
    if (!is_finite(r)) return make_error(ErrorCode::non_finite, who, ": thresholds[", j, "] = ", r, " must be finite");
    if (r < S(0)) return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r, " must be >= 0");
    if (j > 0 && !(r > thresholds[std::size_t(j - 1)]))
      return make_error(ErrorCode::invalid_argument, who, ": thresholds[", j, "] = ", r, " must be > thresholds[", j - 1,
                        "] = ", thresholds[std::size_t(j - 1)], " (strictly ascending)");
  }
  PiRegressors out;
  out.zero_play = n > 0 && thresholds[0] == S(0);
  out.cols = n + (out.zero_play ? 0 : 1);
  if (rows < Index(out.cols + extra_unknowns + 1))
    return make_error(ErrorCode::insufficient_data, who, ": ", rows, " samples for ", out.cols + extra_unknowns,
                      " unknowns");
  for (Index k = 0; k < rows; ++k) {
    if (!is_finite(v[std::size_t(k)]))
      return make_error(ErrorCode::non_finite, who, ": v[", k, "] = ", v[std::size_t(k)], " is not finite");
    if (!is_finite(y[std::size_t(k)]))
      return make_error(ErrorCode::non_finite, who, ": y[", k, "] = ", y[std::size_t(k)], " is not finite");
  }
  const double b = double(input_offset);
  out.phi.resize(rows, out.cols);
  std::vector<double> z(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) z[std::size_t(j)] = play(b, double(thresholds[std::size_t(j)]), 0.0);
  for (Index k = 0; k < rows; ++k) {
    const double w = double(v[std::size_t(k)]) + b;
    int c = 0;
    if (!out.zero_play) out.phi(k, c++) = w;
    for (int j = 0; j < n; ++j) {
      z[std::size_t(j)] = play(w, double(thresholds[std::size_t(j)]), z[std::size_t(j)]);
      out.phi(k, c++) = z[std::size_t(j)];
    }
  }
  out.y.resize(rows);
  for (Index k = 0; k < rows; ++k) out.y(k) = double(y[std::size_t(k)]);
  return out;
}

/// Names Φ's column c: the linear term or a play's threshold.
template <Scalar S>
void name_pi_column(Message& m, Index c, std::span<const S> thresholds, bool zero_play) {
  if (!zero_play && c == 0) {
    m << "the linear term";
  } else {
    const int j = int(c) - (zero_play ? 0 : 1);
    m << "thresholds[" << j << "] = " << thresholds[std::size_t(j)];
  }
}

/// A column that never changes is a play that never moves (or an input that is constant).
template <Scalar S>
[[nodiscard]] Status check_pi_moves(const char* who, const Eigen::MatrixXd& phi, std::span<const S> v,
                                    std::span<const S> thresholds, bool zero_play) {
  for (Index c = 0; c < phi.cols(); ++c)
    if (phi.col(c).cwiseAbs().maxCoeff() == 0) {
      Error e{ErrorCode::rank_deficient, {}};
      e.message << who << ": rank deficient: ";
      name_pi_column(e.message, c, thresholds, zero_play);
      S vmax = S(0);
      for (const S vk : v) vmax = std::max(vmax, std::abs(vk));
      e.message << " never moves over the record (the input's excursion from the offset, max |v| = " << double(vmax)
                << ", does not exceed it)";
      return e;
    }
  return {};
}

/// Dependent columns: the smallest singular value of R with its columns equilibrated.
template <Scalar S>
[[nodiscard]] Status check_pi_rank(const char* who, const Eigen::MatrixXd& r, Index rows, std::span<const S> thresholds,
                                   bool zero_play) {
  const Index cols = r.cols();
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
    name_pi_column(e.message, worst, thresholds, zero_play);
    return e;
  }
  return {};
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
  auto reg = detail::pi_regressors<S>(who, v, y, thresholds, options.input_offset, d);
  if (!reg.ok()) return reg.error();
  const bool zero_play = reg->zero_play;
  const int cols = reg->cols;
  Eigen::MatrixXd phi = std::move(reg->phi);
  Eigen::VectorXd yd = std::move(reg->y);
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
  MAGCTL_TRY(detail::check_pi_moves<S>(who, phi, v, thresholds, zero_play));
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(phi);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(cols).template triangularView<Eigen::Upper>();
  MAGCTL_TRY(detail::check_pi_rank<S>(who, r, rows, thresholds, zero_play));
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
      if (const double bad = detail::first_non_increasing(c, lo, hi); !std::isnan(bad)) {
        if (it == 1) {
          double slope = 0;
          for (std::size_t m = c.size(); m-- > 1;) slope = slope * bad + double(m) * c[m];
          return make_error(ErrorCode::invalid_argument, who, ": modified PI, degree-", d,
                            " output polynomial: the least-squares g does not increase over the PI's output range [",
                            lo, ", ", hi, "] (g'(", bad, ") = ", slope,
                            "): not invertible; try fit_dead_zone_pi");
        }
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

/// Options of `fit_dead_zone_pi`.
template <Scalar S>
struct DeadZonePiFitOptions {
  int dead_zones = 16;     ///< m: breakpoints of the output map, uniform over the first stage's x range
  S input_offset = 0;      ///< b (not fitted): the plays start loaded from 0 to b
  int iterations = 100;    ///< alternations (output map, then a Gauss–Newton step of the PI weights), ≥ 0
  S min_slope = S(1e-3);   ///< the output map's slope floor, a fraction of (max y − min y)/(max x − min x)
};

/// A fitted PI with dead-zone output and how well it reproduces the record.
template <Scalar S, int MaxOperators, int MaxDeadZones>
struct DeadZonePiFit {
  DeadZonePiParams<S, MaxOperators, MaxDeadZones> params{};
  double rms_error = 0;          ///< RMS of y − model(v), units of y
  double rms_percent = 0;        ///< 100 · rms_error / ((max y − min y)/2)
  double first_stage_percent = 0;  ///< the same for the first stage (classical PI + constant)
  int iterations = 0;            ///< alternations that improved the fit
};

namespace detail {

/// The output map in its slope basis: segments [β_k, β_{k+1}), β_0 = −∞, β_{m+1} = +∞;
/// h_k(x) = ∫_0^x 1_{[β_k, β_{k+1})}, so s(x) = Σ_k σ_k h_k(x) has slope σ_k on segment k.
struct SlopeBasis {
  std::vector<double> beta;  ///< β_1 < … < β_m (finite breakpoints)
  [[nodiscard]] Index segments() const { return Index(beta.size()) + 1; }
  [[nodiscard]] double lo(Index k) const { return k == 0 ? -std::numeric_limits<double>::infinity() : beta[std::size_t(k - 1)]; }
  [[nodiscard]] double hi(Index k) const {
    return k == segments() - 1 ? std::numeric_limits<double>::infinity() : beta[std::size_t(k)];
  }
  [[nodiscard]] double h(Index k, double x) const { return std::clamp(x, lo(k), hi(k)) - std::clamp(0.0, lo(k), hi(k)); }
  [[nodiscard]] Index segment_of(double x) const {
    return Index(std::upper_bound(beta.begin(), beta.end(), x) - beta.begin());
  }
  [[nodiscard]] Eigen::MatrixXd matrix(const Eigen::VectorXd& x) const {
    Eigen::MatrixXd out(x.size(), segments());
    for (Index k = 0; k < segments(); ++k)
      for (Index i = 0; i < x.size(); ++i) out(i, k) = h(k, x(i));
    return out;
  }
};

/// min ‖A p + c − t‖ over p ≥ 0 and a free constant c (eliminated by centring), by NNLS on
/// the QR-reduced problem. Returns p (empty when NNLS did not converge) and sets c.
[[nodiscard]] inline Eigen::VectorXd nnls_with_constant(const Eigen::MatrixXd& a, const Eigen::VectorXd& t, double& c) {
  const Eigen::RowVectorXd a_mean = a.colwise().mean();
  const double t_mean = t.mean();
  Eigen::MatrixXd ac = a;
  ac.rowwise() -= a_mean;
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(ac);
  const Index n = a.cols();
  const Eigen::MatrixXd r = qr.matrixQR().topRows(n).template triangularView<Eigen::Upper>();
  const Eigen::VectorXd qt = qr.householderQ().transpose() * (t.array() - t_mean).matrix();
  const auto sol = nnls_triangular(r, qt.head(n));
  if (!sol.converged) return {};
  c = t_mean - a_mean.dot(sol.x);
  return sol.x;
}

}  // namespace detail

/// Fits a PI with dead-zone output, y ≈ c + s(Γ[v + b]) (sim/dead_zone_pi.hpp), to the record
/// (v, y), the play thresholds given. Two stages (docs/hysteresis.md, "PI with dead-zone output"):
///
///  1. p ← NNLS(Φ, y) with a free constant (the classical PI + constant); x = Φ p. The m
///     breakpoints β of the output map are placed uniformly inside [min x, max x] (one closer
///     to 0 than 10⁻⁹ of the range is dropped) and stay fixed.
///  2. Alternation, each half a bounded least-squares problem:
///       σ ← min ‖c + H(x) σ − y‖, σ_k ≥ ε      (H: the slope basis; NNLS on σ − ε)
///       p ← min ‖c + s(x) + s'(x)(Φ q − x) − y‖, q ≥ 0 (Gauss–Newton: NNLS on diag(s') Φ),
///           then p + α (q − p), α = 1, ½, … (≤ 2⁻²⁰) the first that lowers the error
///     until the RMS error improves by less than 10⁻⁹ relative or `iterations` are done.
///
/// σ_k ≥ ε > 0 keeps s strictly increasing (every partial sum of the dead-zone weights positive)
/// and p ≥ 0 the loading curve: the fitted model always has an exact inverse. The slopes are
/// converted to dead-zone weights: d_0 = the slope of the segment containing 0, d_i = the change
/// of slope across z_i = β_i outward from 0. Refused as `fit_prandtl_ishlinskii` refuses a
/// record (spans, non-finite samples, thresholds, a play that never moves, dependent plays),
/// and when the first stage's PI output is constant (all weights 0: y does not rise with v).
template <Scalar S, int MaxOperators, int MaxDeadZones>
[[nodiscard]] Result<DeadZonePiFit<S, MaxOperators, MaxDeadZones>> fit_dead_zone_pi(
    std::span<const S> v, std::span<const S> y, std::span<const S> thresholds, const DeadZonePiFitOptions<S>& options = {}) {
  constexpr const char* who = "fit_dead_zone_pi";
  const Index rows = Index(v.size());
  if (v.size() != y.size())
    return make_error(ErrorCode::size_mismatch, who, ": v has ", rows, " samples, y has ", Index(y.size()));
  if (thresholds.size() > std::size_t(MaxOperators))
    return make_error(ErrorCode::invalid_argument, who, ": ", Index(thresholds.size()), " thresholds exceed MaxOperators = ",
                      MaxOperators);
  const int m = options.dead_zones;
  if (m < 0 || m > MaxDeadZones)
    return make_error(ErrorCode::invalid_argument, who, ": dead_zones = ", m, " must be in [0, ", MaxDeadZones,
                      "] (MaxDeadZones)");
  if (options.iterations < 0)
    return make_error(ErrorCode::invalid_argument, who, ": iterations = ", options.iterations, " must be >= 0");
  if (!is_finite(options.input_offset))
    return make_error(ErrorCode::non_finite, who, ": input_offset = ", options.input_offset, " must be finite");
  if (!is_finite(options.min_slope) || !(options.min_slope > S(0)) || !(options.min_slope < S(1)))
    return make_error(ErrorCode::invalid_argument, who, ": min_slope = ", options.min_slope, " must be in (0, 1)");
  auto reg = detail::pi_regressors<S>(who, v, y, thresholds, options.input_offset, m + 2);
  if (!reg.ok()) return reg.error();
  const bool zero_play = reg->zero_play;
  const int cols = reg->cols;
  const Eigen::MatrixXd phi = std::move(reg->phi);
  const Eigen::VectorXd yd = std::move(reg->y);
  {
    Eigen::MatrixXd centred = phi;
    centred.rowwise() -= phi.colwise().mean();
    MAGCTL_TRY(detail::check_pi_moves<S>(who, centred, v, thresholds, zero_play));
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(centred);
    MAGCTL_TRY(detail::check_pi_rank<S>(who, qr.matrixQR().topRows(cols).template triangularView<Eigen::Upper>(), rows,
                                        thresholds, zero_play));
  }
  const auto nnls_failed = [&] {
    return make_error(ErrorCode::not_converged, who, ": NNLS stopped at its iteration cap");
  };

  // Stage 1: the classical PI with a free constant.
  DeadZonePiFit<S, MaxOperators, MaxDeadZones> fit;
  double c = 0;
  Eigen::VectorXd p = detail::nnls_with_constant(phi, yd, c);
  if (p.size() == 0) return nnls_failed();
  Eigen::VectorXd x = phi * p;
  const double ymin = yd.minCoeff(), ymax = yd.maxCoeff();
  const double half = 0.5 * (ymax - ymin);
  const double xlo = x.minCoeff(), xhi = x.maxCoeff();
  if (!(xhi > xlo))
    return make_error(ErrorCode::rank_deficient, who, ": the first stage (classical PI + constant) has all weights 0 "
                      "(y does not rise with v): no increasing PI output to put dead zones on");
  fit.first_stage_percent = half > 0 ? 100.0 * detail::rms(yd - x - Eigen::VectorXd::Constant(rows, c)) / half : 0.0;

  // Stage 2: the breakpoints, then the alternation.
  detail::SlopeBasis basis;
  for (int i = 1; i <= m; ++i) {
    const double z = xlo + (xhi - xlo) * double(i) / double(m + 1);
    if (std::abs(z) > 1e-9 * (xhi - xlo)) basis.beta.push_back(z);
  }
  const Index segs = basis.segments();
  const double eps = double(options.min_slope) * (ymax - ymin) / (xhi - xlo);
  Eigen::VectorXd sigma = Eigen::VectorXd::Constant(segs, eps);
  const auto map_of = [&](const Eigen::VectorXd& xs, const Eigen::VectorXd& sg) {
    Eigen::VectorXd out(xs.size());
    for (Index i = 0; i < xs.size(); ++i) {
      double acc = 0;
      for (Index k = 0; k < segs; ++k) acc += sg(k) * basis.h(k, xs(i));
      out(i) = acc;
    }
    return out;
  };
  // σ ← NNLS on σ − ε, c free; returns the RMS error.
  const auto fit_map = [&]() -> double {
    const Eigen::MatrixXd h = basis.matrix(x);
    const Eigen::VectorXd t = yd - eps * h.rowwise().sum();
    const Eigen::VectorXd tau = detail::nnls_with_constant(h, t, c);
    if (tau.size() == 0) return std::numeric_limits<double>::quiet_NaN();
    sigma = tau.array() + eps;
    return detail::rms(yd - h * sigma - Eigen::VectorXd::Constant(rows, c));
  };
  double err = fit_map();
  if (std::isnan(err)) return nnls_failed();
  Eigen::VectorXd best_p = p, best_sigma = sigma;
  double best_c = c, best_err = err;
  for (int it = 1; it <= options.iterations; ++it) {
    // Gauss–Newton on p with σ fixed: y ≈ c' + s(x) + s'(x) (Φ q − x), q ≥ 0.
    const Eigen::VectorXd s = map_of(x, sigma);
    Eigen::VectorXd slope(rows);
    for (Index i = 0; i < rows; ++i) slope(i) = sigma(basis.segment_of(x(i)));
    const Eigen::MatrixXd j = slope.asDiagonal() * phi;
    double c_gn = 0;
    const Eigen::VectorXd q = detail::nnls_with_constant(j, yd - s + slope.cwiseProduct(x), c_gn);
    if (q.size() == 0) return nnls_failed();
    bool lowered = false;
    for (double alpha = 1; alpha >= 0x1p-20; alpha /= 2) {
      const Eigen::VectorXd pa = p + alpha * (q - p);
      const Eigen::VectorXd xa = phi * pa;
      const Eigen::VectorXd r = yd - map_of(xa, sigma);
      const double ea = detail::rms((r.array() - r.mean()).matrix());
      if (ea < err) {
        p = pa;
        x = xa;
        lowered = true;
        break;
      }
    }
    if (!lowered) break;
    const double e = fit_map();
    if (std::isnan(e)) return nnls_failed();
    const bool done = !(e < err * (1 - 1e-9));
    err = e;
    if (e < best_err) {
      best_err = e;
      best_p = p;
      best_sigma = sigma;
      best_c = c;
      fit.iterations = it;
    }
    if (done) break;
  }

  // Parameters: Γ from p; the dead zones from the slopes.
  auto& out = fit.params;
  out.pi.operators = int(thresholds.size());
  int col = 0;
  out.pi.linear_weight = zero_play ? S(0) : S(best_p(col++));
  for (int jj = 0; jj < out.pi.operators; ++jj) {
    out.pi.thresholds[std::size_t(jj)] = thresholds[std::size_t(jj)];
    out.pi.weights[std::size_t(jj)] = S(best_p(col++));
  }
  out.pi.input_offset = options.input_offset;
  const Index k0 = basis.segment_of(0.0);  // the segment holding 0 (no breakpoint is 0)
  out.dead_zone_linear_weight = S(best_sigma(k0));
  out.dead_zones = int(basis.beta.size());
  for (Index i = 1; i < segs; ++i) {  // breakpoint β_i between segments i − 1 and i
    const auto ui = std::size_t(i - 1);
    out.dead_zone_thresholds[ui] = S(basis.beta[ui]);
    out.dead_zone_weights[ui] = S(i > k0 ? best_sigma(i) - best_sigma(i - 1) : best_sigma(i - 1) - best_sigma(i));
  }
  out.output_offset = S(best_c);
  // The reported error: the model as it will run (in S), on the record.
  auto model = DeadZonePi<S, MaxOperators, MaxDeadZones>::make(out);
  if (!model.ok()) return model.error();
  double sum = 0;
  for (Index k = 0; k < rows; ++k) {
    const double e = yd(k) - double(model->step(v[std::size_t(k)]));
    sum += e * e;
  }
  fit.rms_error = std::sqrt(sum / double(rows));
  fit.rms_percent = half > 0 ? 100.0 * fit.rms_error / half : 0.0;
  return fit;
}

}  // namespace magctl::sim
