#pragma once
/// \file sim/detail/nnls.hpp
/// Non-negative least squares, min ‖A x − b‖₂ subject to x ≥ 0, by the active-set algorithm of
/// Lawson & Hanson, *Solving Least Squares Problems*, Prentice-Hall 1974 (SIAM reprint 1995),
/// ch. 23, algorithm NNLS:
///
///     x = 0, P = ∅ (passive: free), Z = {1…n} (active: held at 0)
///     loop:  w = Aᵀ(b − A x); stop when Z = ∅ or max_{j∈Z} w_j ≤ τ       (KKT reached)
///            move t = argmax_{j∈Z} w_j to P
///            inner: s = argmin ‖A_P s_P − b‖, s_Z = 0
///                   if every s_j > 0 (j ∈ P): x = s, done
///                   α = min_{j∈P, s_j≤0} x_j / (x_j − s_j);  x += α (s − x)
///                   move every j ∈ P with x_j ≤ 0 to Z
///
/// At the solution the Karush–Kuhn–Tucker conditions hold: x ≥ 0, w = Aᵀ(b − Ax) ≤ τ, and
/// w_j = 0 where x_j > 0. τ = 10 (n + 1) ε ‖A‖_F ‖b‖ stands for the rounding of w.
///
/// `nnls_triangular` takes the problem already reduced by QR, A = Q R and z = Qᵀb (first n
/// rows): ‖A x − b‖² = ‖R x − z‖² + const, so the iterations work on n×n data however long the
/// record. Offline: allocates O(n²) per iteration; the subproblems are solved by
/// column-pivoted Householder QR. Double precision throughout.

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>

namespace magctl::sim::detail {

struct NnlsSolution {
  Eigen::VectorXd x;          ///< the minimiser, x ≥ 0
  Eigen::VectorXd gradient;   ///< w = Aᵀ(b − A x) at x (≤ τ on the active set, ≈ 0 on the passive)
  double tolerance = 0;       ///< τ
  int iterations = 0;         ///< outer iterations (columns freed)
  bool converged = false;     ///< false: stopped at the iteration cap (3n)
};

/// Lawson–Hanson NNLS on min ‖A x − b‖, x ≥ 0 (see the file comment).
[[nodiscard]] inline NnlsSolution nnls(const Eigen::MatrixXd& a, const Eigen::VectorXd& b) {
  const Eigen::Index n = a.cols();
  NnlsSolution out;
  out.x = Eigen::VectorXd::Zero(n);
  out.tolerance = 10.0 * double(n + 1) * std::numeric_limits<double>::epsilon() * a.norm() * b.norm();
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  const int max_outer = 3 * int(n) + 10;
  Eigen::VectorXd s(n);
  const auto solve_passive = [&](Eigen::VectorXd& dst) {
    std::vector<Eigen::Index> cols;
    for (Eigen::Index j = 0; j < n; ++j)
      if (passive[static_cast<std::size_t>(j)]) cols.push_back(j);
    Eigen::MatrixXd ap(a.rows(), Eigen::Index(cols.size()));
    for (std::size_t c = 0; c < cols.size(); ++c) ap.col(Eigen::Index(c)) = a.col(cols[c]);
    const Eigen::VectorXd sp = ap.colPivHouseholderQr().solve(b);
    dst.setZero();
    for (std::size_t c = 0; c < cols.size(); ++c) dst(cols[c]) = sp(Eigen::Index(c));
  };
  for (;;) {
    out.gradient = a.transpose() * (b - a * out.x);
    Eigen::Index t = -1;
    double best = out.tolerance;
    for (Eigen::Index j = 0; j < n; ++j)
      if (!passive[static_cast<std::size_t>(j)] && out.gradient(j) > best) {
        best = out.gradient(j);
        t = j;
      }
    if (t < 0) {
      out.converged = true;
      break;
    }
    if (out.iterations >= max_outer) break;
    ++out.iterations;
    passive[static_cast<std::size_t>(t)] = true;
    for (int inner = 0; inner <= int(n) + 1; ++inner) {
      solve_passive(s);
      bool feasible = true;
      for (Eigen::Index j = 0; j < n; ++j)
        if (passive[static_cast<std::size_t>(j)] && !(s(j) > 0)) feasible = false;
      if (feasible) {
        out.x = s;
        break;
      }
      double alpha = 1;
      Eigen::Index blocking = -1;
      for (Eigen::Index j = 0; j < n; ++j)
        if (passive[static_cast<std::size_t>(j)] && !(s(j) > 0)) {
          const double den = out.x(j) - s(j);
          const double aj = den > 0 ? out.x(j) / den : 0.0;
          if (blocking < 0 || aj < alpha) {
            alpha = aj;
            blocking = j;
          }
        }
      out.x += alpha * (s - out.x);
      out.x(blocking) = 0;  // exactly: rounding must not leave the blocking variable at +1e-17
      for (Eigen::Index j = 0; j < n; ++j)
        if (passive[static_cast<std::size_t>(j)] && out.x(j) <= 0) {
          out.x(j) = 0;
          passive[static_cast<std::size_t>(j)] = false;
        }
    }
  }
  return out;
}

/// NNLS on the QR-reduced problem: R (n×n upper triangular), z = (Qᵀ b) first n rows.
[[nodiscard]] inline NnlsSolution nnls_triangular(const Eigen::MatrixXd& r, const Eigen::VectorXd& z) {
  return nnls(r, z);
}

}  // namespace magctl::sim::detail
