#pragma once
/// \file ident/detail/pem_nlopt.hpp
/// The NLopt side of prediction-error minimisation (ident/pem.hpp): one whitened round's
/// objective, the mapping of NLopt's stop codes, and ownership of an `nlopt_opt`. NLopt's C
/// API is used (no exceptions cross it); its objective works in double.
///
/// A round starts at θ_r with the linearisation's transform T = σ̂R⁻¹ and searches in x with
/// θ = θ_r + T x; the scaled cost (N/σ̂²)(V(θ) − V(θ_r)) is what NLopt minimises, so that the
/// Gauss–Newton model of V is the unit sphere and x is in standard errors. A trial θ that the
/// problem rejects (F, C or D outside the stability radius, or ε overflowing) returns
/// `pem_rejected` with a zero gradient, so the line search backs off; the best point seen is
/// what the round returns.

// NLopt is opt-in: the CMake target magctl::nlopt links it and defines MAGCTL_HAS_NLOPT.
#if !defined(MAGCTL_HAS_NLOPT)
#error "magctl: ident/pem.hpp needs NLopt: link the CMake target magctl::nlopt (target_link_libraries(app PRIVATE magctl::nlopt)); without CMake, define MAGCTL_HAS_NLOPT and link -lnlopt"
#endif
#include <nlopt.h>

#include "magctl/detail/nlopt_handle.hpp"

#include <cmath>

#include <Eigen/Core>

#include "magctl/core/types.hpp"
#include "magctl/ident/pem_types.hpp"

namespace magctl::ident::detail {

/// The whitened objective of one round over `Problem` (a PemProblem<double>).
template <class Problem>
struct PemRound {
  using Vector = Eigen::VectorXd;
  using Matrix = Eigen::MatrixXd;
  Problem* problem = nullptr;
  Vector theta0;       ///< θ_r
  Matrix transform;    ///< T = σ̂ R⁻¹: θ = θ_r + T x
  double scale = 1.0;  ///< N / σ̂²
  double v0 = 0.0;     ///< V(θ_r)
  Vector theta, grad_theta;
  Vector best_theta;
  double best_phi = 0.0;
  int evaluations = 0;
  int improvements = 0;
  int rejected = 0;
};

/// What the objective returns for a rejected trial point.
inline constexpr double pem_rejected = 1e30;

/// NLopt objective (nlopt_func) of a `PemRound<Problem>`.
template <class Problem>
double pem_objective(unsigned n, const double* x, double* grad, void* data) noexcept {
  auto& r = *static_cast<PemRound<Problem>*>(data);
  ++r.evaluations;
  const Eigen::Map<const Eigen::VectorXd> xm(x, static_cast<Index>(n));
  r.theta = r.theta0;
  r.theta.noalias() += r.transform * xm;
  const double v = r.problem->cost(r.theta.data(), grad != nullptr ? r.grad_theta.data() : nullptr);
  if (!std::isfinite(v)) {
    ++r.rejected;
    if (grad != nullptr)
      for (unsigned i = 0; i < n; ++i) grad[i] = 0.0;
    return pem_rejected;
  }
  const double phi = r.scale * (v - r.v0);
  if (grad != nullptr) {
    Eigen::Map<Eigen::VectorXd> gm(grad, static_cast<Index>(n));
    gm.noalias() = r.transform.transpose() * r.grad_theta;
    gm *= r.scale;
  }
  if (phi < r.best_phi) {
    r.best_phi = phi;
    r.best_theta = r.theta;
    ++r.improvements;
  }
  return phi;
}

[[nodiscard]] inline PemStop pem_stop_of(nlopt_result res) noexcept {
  switch (res) {
    case NLOPT_SUCCESS:
    case NLOPT_STOPVAL_REACHED: return PemStop::success;
    case NLOPT_FTOL_REACHED: return PemStop::ftol_reached;
    case NLOPT_XTOL_REACHED: return PemStop::xtol_reached;
    case NLOPT_MAXEVAL_REACHED:
    case NLOPT_MAXTIME_REACHED: return PemStop::max_evaluations;
    case NLOPT_ROUNDOFF_LIMITED: return PemStop::roundoff_limited;
    default: return PemStop::failure;
  }
}

[[nodiscard]] inline nlopt_algorithm pem_nlopt_algorithm(PemAlgorithm a) noexcept {
  switch (a) {
    case PemAlgorithm::slsqp: return NLOPT_LD_SLSQP;
    case PemAlgorithm::bobyqa: return NLOPT_LN_BOBYQA;
    case PemAlgorithm::lbfgs: break;
  }
  return NLOPT_LD_LBFGS;
}

using magctl::detail::NloptHandle;

}  // namespace magctl::ident::detail
