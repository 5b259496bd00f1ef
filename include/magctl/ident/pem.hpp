#pragma once
/// \file ident/pem.hpp
/// Transfer-function-with-noise models fitted by prediction-error minimisation (PEM):
/// Box–Jenkins, output error, ARMAX and ARIMAX, with an optional intercept — the family SAS
/// PROC ARIMA fitted in the thesis (Mou 2002, §3.4: `estimate p=1 input=(3$ (1)/(1,2) x)`).
///
///     A(q) w(t) = B(q)/F(q) v(t − nk) + μ + C(q)/D(q) e(t),   w = ∇ᵈy, v = ∇ᵈu
///
/// | form         | orders (MATLAB convention)            | polynomials     |
/// |--------------|---------------------------------------|-----------------|
/// | Box–Jenkins  | na = 0; nb, nc, nd, nf                | B, C, D, F      |
/// | output error | na = nc = nd = 0; nb, nf              | B, F            |
/// | ARMAX        | nd = nf = 0; na, nb, nc               | A, B, C         |
/// | ARX          | nc = nd = nf = 0 (PEM = least squares) | A, B           |
/// | ARIMAX       | any of the above with diff = d ≥ 1    | + ∇ᵈ            |
///
/// nb counts B's coefficients (b0 … b_{nb−1}); na, nc, nd, nf count the non-leading ones of
/// the monic A, C, D, F. The thesis's SAS model is BJ nb = 2, nf = 2, nk = 3, nc = 0, nd = 1
/// with an intercept (docs/pem.md; docs/thesis.md, corrections 1, 2, 9). A general form with A and F or
/// D together is refused (`invalid_argument`): it is not identifiable without care and
/// nobody needs it here.
///
/// **Criterion** (Ljung, *System Identification*, 2nd ed., 1999, §7.2, eq. 7.12 and ch. 10):
/// V(θ) = (1/N) Σ ε(t, θ)² over the N = samples − d prediction errors of `predict.hpp`
/// (from rest, zero initial conditions; ε as in `residuals`).
///
/// **Gradient** (exact; Ljung §10.3, eq. 10.42 generalised). With x = B/F v(t−nk),
/// z = A w − μ − x, ε = (D/C) z, every ∂ε/∂θ is one filtered signal, shifted:
///
///     ∂ε/∂a_i = (D/C) w(t−i)            ∂ε/∂b_j = −D/(CF) v(t−nk−j)
///     ∂ε/∂c_i = −(1/C) ε(t−i)           ∂ε/∂d_i = (1/C) z(t−i)
///     ∂ε/∂f_i = D/(CF) x(t−i)           ∂ε/∂μ   = −(D/C) 1
///
/// and ∇V = (2/N) Σ ε ∂ε/∂θ, one pass per polynomial (O(N (p + orders))).
///
/// **Optimiser.** NLopt's L-BFGS (`NLOPT_LD_LBFGS`, default) with the exact gradient, on
/// parameters *whitened by the Gauss–Newton Hessian*: at the start θ_r of each round,
/// J = ∂ε/∂θ (N × p) is factored J = QR, and the search runs in x with θ = θ_r + σ̂R⁻¹x, in
/// which the Gauss–Newton model of V is the unit sphere (the units of x are standard
/// errors) and the scaled cost (N/σ̂²)(V − V_r) ≈ ‖x − x*‖² − ‖x*‖². L-BFGS then needs a
/// handful of steps per round even when θ is badly scaled (b ≈ 7, f ≈ 1, μ ≈ 1) or nearly
/// collinear (the thesis model's pole–zero pair 0.985 / 0.966). Rounds repeat (re-whitening
/// at the new point) until the *remaining Gauss–Newton step* is below `step_tolerance`
/// standard errors in every parameter — a statistical convergence test independent of
/// NLopt's own stop reason. PEM is a nonlinear least-squares problem, for which
/// Gauss–Newton/Levenberg–Marquardt (MATLAB's `pem`) is the classic method; NLopt has none,
/// and whitened L-BFGS gets the same quadratic-model steps from NLopt's robust line search.
/// `NLOPT_LD_SLSQP` (same gradient) and the derivative-free `NLOPT_LN_BOBYQA` are options.
///
/// **Quantisation floor.** Data read from a decimal print (a CSV with 6 significant digits)
/// carry rounding errors of variance Δ²/12 per sample (Δ the printed step; Sheppard's
/// correction, Widrow & Kollár, *Quantization Noise*, ch. 4), which reach ε as
/// V_q = σ_y²‖∇ᵈDA/C‖² + σ_u²‖∇ᵈDB/(CF)‖² (ident/detail/quantisation.hpp derives Δ from the
/// digits). A near-perfect fit has V ≈ V_q, σ̂ at the rounding level, and a "remaining step"
/// that measures rounding, not the optimiser; so a cost V ≤ `quantisation_multiple` · V_q
/// (default 2) also counts as converged, and `PemFit::at_quantisation_floor` says so.
///
/// **Stability.** The predictor needs 1/C and 1/F stable; D is kept stable so that C/D is a
/// stationary noise model (nonstationarity belongs in ∇ᵈ). Every trial θ is checked by the
/// Schur–Cohn (Jury) step-down test on F, C and D with radius 1 − `stability_margin`; a
/// trial outside is *rejected*: the objective returns a large value (1e30) so that the line
/// search backs off, and the best stable point seen is what the round returns. Start values
/// are made stable by reflecting roots r → 1/r̄ (which keeps the spectrum's shape).
///
/// **Initial estimate** (Ljung §10.4; Söderström & Stoica, *System Identification*, §7.4):
/// - B, F (BJ, OE): ARX(nf, nb, nk) by `fit_arx`, then Steiglitz–McBride iterations — refit
///   ARX on u and y filtered by 1/F̂ — which converge to the output-error estimate when the
///   noise is white and give a consistent start where plain ARX is biased (the ARX bias on
///   OE data is what the tests show). An instrumental-variable start would do as well;
///   Steiglitz–McBride needs no choice of instruments and reuses `fit_arx`.
/// - C, D: from the plant residual r = w − μ − B/F v: AR(nd) by least squares when nc = 0,
///   otherwise Hannan–Rissanen (a long AR fit gives ê, then regress r on past r and ê).
/// - ARMAX: `fit_arx` for A, B, μ; with nc > 0 Hannan–Rissanen with a long ARX fit.
///
/// **Uncertainty.** cov θ̂ = σ̂² (JᵀJ)⁻¹ (Gauss–Newton / asymptotic Cramér–Rao,
/// Ljung §9.2, eq. 9.17), σ̂² = Σε²/(N − p); standard errors are the root diagonal.
///
/// | symbol | size       | meaning                                                  |
/// |--------|------------|----------------------------------------------------------|
/// | u, y   | N          | input and output records                                  |
/// | θ      | p          | [a1..a_na, b0..b_{nb−1}, c1..c_nc, d1..d_nd, f1..f_nf, μ?] |
/// | J      | (N − d)×p  | ∂ε/∂θ at θ̂                                                |
///
/// Double precision inside (NLopt works in double, and V's differences near the optimum are
/// ~1e−10 relative); float data are converted and the result is returned in S.
/// Complexity per cost+gradient evaluation O(N (p + na + nb + nc + nd + nf)); memory O(N)
/// signals (J is folded into the least-squares core 512 rows at a time, never stored whole).
/// Offline code: allocates; never throws; the only NLopt header.
///
/// Parts (ident/detail/): `pem_problem.hpp` — V(θ), its gradient and the linearisation;
/// `pem_initial.hpp` — the initial estimate; `pem_nlopt.hpp` — the whitened objective and
/// NLopt's stop codes. The types are in ident/pem_types.hpp. All are templates: including
/// this header compiles none of the fit until `fit_pem` is called.
///
/// Errors (nothing is returned half-made): invalid orders or options → `invalid_argument`;
/// u, y lengths differ → `size_mismatch`; fewer than d + lag + 4p + 10 samples →
/// `insufficient_data`; NaN/inf → `non_finite` naming the signal and index; a constant (or,
/// for d > 0, constant after differencing) input or a rank-deficient Jacobian
/// (numerical rank below p with tolerance max(N, p)·ε, ident/detail/least_squares.hpp: orders too high, a pole–zero cancellation, an input that does not excite
/// them) → `rank_deficient`; no convergence within the budget → `not_converged` with the
/// cost and the remaining step.

// NLopt is opt-in: the CMake target magctl::nlopt links it and defines MAGCTL_HAS_NLOPT.
#if !defined(MAGCTL_HAS_NLOPT)
#error "magctl: ident/pem.hpp needs NLopt: link the CMake target magctl::nlopt (target_link_libraries(app PRIVATE magctl::nlopt)); without CMake, define MAGCTL_HAS_NLOPT and link -lnlopt"
#endif
#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <span>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/detail/pem_initial.hpp"
#include "magctl/ident/detail/pem_nlopt.hpp"
#include "magctl/ident/detail/pem_problem.hpp"
#include "magctl/ident/detail/quantisation.hpp"
#include "magctl/ident/difference.hpp"
#include "magctl/ident/pem_types.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::ident {

namespace detail {

[[nodiscard]] inline Status pem_check(const PemOrders& o, const PemOptions& opt, std::string_view who) noexcept {
  const int cap = default_max_coeffs - 1;
  if (o.na < 0 || o.nc < 0 || o.nd < 0 || o.nf < 0 || o.na > cap || o.nc > cap || o.nd > cap || o.nf > cap)
    return make_error(ErrorCode::invalid_argument, who, ": na, nc, nd, nf must be in [0, ", cap, "]; got na = ", o.na,
                      ", nc = ", o.nc, ", nd = ", o.nd, ", nf = ", o.nf);
  if (o.nb < 0 || o.nb > default_max_coeffs)
    return make_error(ErrorCode::invalid_argument, who, ": nb = ", o.nb, " must be in [1, ", default_max_coeffs, "]");
  if (o.nk < 0 || o.nk > max_dead_time)
    return make_error(ErrorCode::invalid_argument, who, ": nk = ", o.nk, " must be in [0, ", max_dead_time,
                      "] (max_dead_time)");
  if (o.diff < 0 || o.diff > cap)
    return make_error(ErrorCode::invalid_argument, who, ": diff = ", o.diff, " must be in [0, ", cap, "]");
  if (o.na > 0 && (o.nf > 0 || o.nd > 0))
    return make_error(ErrorCode::invalid_argument, who, ": na = ", o.na, " together with nf = ", o.nf, " or nd = ", o.nd,
                      " is not supported; use Box-Jenkins (na = 0) or ARMAX (nd = nf = 0)");
  if (opt.max_evaluations < 1 || opt.max_rounds < 1 || opt.init_iterations < 0)
    return make_error(ErrorCode::invalid_argument, who, ": max_evaluations = ", opt.max_evaluations,
                      " and max_rounds = ", opt.max_rounds, " must be >= 1, init_iterations = ", opt.init_iterations,
                      " >= 0");
  if (!(opt.step_tolerance > 0.0) || !(opt.stall_step_tolerance >= opt.step_tolerance))
    return make_error(ErrorCode::invalid_argument, who, ": step_tolerance = ", opt.step_tolerance,
                      " must be > 0 and stall_step_tolerance = ", opt.stall_step_tolerance, " >= step_tolerance");
  if (!(opt.quantisation_multiple >= 0.0 && opt.quantisation_multiple < 1e6))
    return make_error(ErrorCode::invalid_argument, who, ": quantisation_multiple = ", opt.quantisation_multiple,
                      " must be in [0, 1e6)");
  if (!(opt.stability_margin >= 0.0 && opt.stability_margin < 0.5))
    return make_error(ErrorCode::invalid_argument, who, ": stability_margin = ", opt.stability_margin,
                      " must be in [0, 0.5)");
  return {};
}

/// fit_pem after its input checks: u, y in double (u ≡ 0 for a pure ARIMA model, nb = 0).
template <Scalar S>
[[nodiscard]] Result<PemFit<S>> fit_pem_core(const std::vector<double>& ud, const std::vector<double>& yd,
                                             const PemOrders& orders, const PemOptions& options,
                                             std::string_view who) {
  const int p = orders.parameters();
  auto differenced_u = difference<double>(ud, orders.diff);
  auto differenced_y = difference<double>(yd, orders.diff);
  if (!differenced_u.ok()) return differenced_u.error();
  if (!differenced_y.ok()) return differenced_y.error();
  const std::vector<double> v = std::move(differenced_u.value());
  std::vector<double> w = std::move(differenced_y.value());
  if (orders.nb > 0 && orders.diff > 0 && is_constant<double>(v))
    return make_error(ErrorCode::rank_deficient, who, ": the input is constant after differencing (d = ", orders.diff,
                      "), so it excites no dynamics");

  std::vector<double> vk(w.size(), 0.0);
  for (std::size_t t = static_cast<std::size_t>(orders.nk); t < w.size(); ++t) vk[t] = v[t - std::size_t(orders.nk)];
  auto start = pem_initial<double>(v, w, vk, orders, options, who);
  if (!start.ok()) {
    Error e{start.error().code, {}};
    e.message << who << ": initial estimate: " << start.error().what();
    return e;
  }
  using Problem = PemProblem<double>;
  const Problem::Layout layout{orders.na, orders.nb, orders.nc, orders.nd, orders.nf, orders.intercept};
  Problem problem(std::move(w), std::move(vk), layout, 1.0 - options.stability_margin);

  Eigen::VectorXd theta = start.value();
  const double initial_cost = problem.cost(theta.data(), nullptr);
  if (!std::isfinite(initial_cost))
    return make_error(ErrorCode::non_finite, who, ": the prediction errors of the initial estimate overflow");

  const nlopt_algorithm alg = pem_nlopt_algorithm(options.algorithm);

  PemStop stop = PemStop::initial_optimal;
  int evaluations = 0, iterations = 0, rounds = 0, stalled = 0, rejected = 0;
  // The decimal rounding of the record (a CSV print) is a noise floor no model goes below.
  const double var_y = decimal_quantisation_variance(yd), var_u = decimal_quantisation_variance(ud);
  auto floor_now = [&] { return prediction_error_floor<double>(problem.model(), orders.diff, var_y, var_u, problem.samples()); };
  bool at_floor = false;
  Result<PemLinearisation<double>> lin = pem_linearise(problem, theta, who);
  if (!lin.ok()) return lin.error();
  while (!(lin->exact || lin->step <= options.step_tolerance)) {
    if (stalled >= 2 && lin->step <= options.stall_step_tolerance) break;
    if (options.quantisation_multiple > 0.0) {
      const double q = floor_now();
      if (q > 0.0 && lin->v <= options.quantisation_multiple * q) {
        at_floor = true;
        break;
      }
    }
    if (rounds >= options.max_rounds || evaluations >= options.max_evaluations || stalled >= 2)
      return make_error(ErrorCode::not_converged, who, ": no convergence after ", rounds, " rounds and ", evaluations,
                        " evaluations (", to_string(stop), "); cost ", lin->v, ", remaining Gauss-Newton step ",
                        lin->step, " standard errors (tolerance ", options.step_tolerance, "), quantisation floor ",
                        floor_now());
    PemRound<Problem> round;
    round.problem = &problem;
    round.theta0 = theta;
    round.transform = lin->transform;
    round.scale = double(problem.samples()) / lin->sigma2;
    round.v0 = lin->v;
    round.theta.resize(p);
    round.grad_theta.resize(p);
    round.best_theta = theta;
    round.best_phi = 0.0;

    NloptHandle opt(alg, static_cast<unsigned>(p));
    if (opt.get() == nullptr) return make_error(ErrorCode::not_converged, who, ": nlopt_create failed");
    nlopt_set_min_objective(opt.get(), pem_objective<Problem>, &round);
    nlopt_set_maxeval(opt.get(), options.max_evaluations - evaluations);
    // x is in standard errors and the scaled cost in units of (step)²: tolerances follow.
    nlopt_set_ftol_abs(opt.get(), 0.01 * options.step_tolerance * options.step_tolerance);
    nlopt_set_xtol_abs1(opt.get(), 0.1 * options.step_tolerance);
    if (alg == NLOPT_LN_BOBYQA) nlopt_set_initial_step1(opt.get(), std::clamp(lin->step, 0.5, 1e3));
    std::vector<double> x(static_cast<std::size_t>(p), 0.0);
    double fval = 0.0;
    const nlopt_result res = nlopt_optimize(opt.get(), x.data(), &fval);
    stop = pem_stop_of(res);
    evaluations += round.evaluations;
    iterations += round.improvements;
    rejected += round.rejected;
    ++rounds;
    stalled = round.improvements == 0 ? stalled + 1 : 0;
    theta = round.best_theta;
    lin = pem_linearise(problem, theta, who);
    if (!lin.ok()) return lin.error();
  }

  // Assemble the result.
  PemFit<S> fit;
  fit.orders = orders;
  fit.theta = theta.cast<S>();
  fit.initial_theta = start->cast<S>();
  fit.covariance = lin->covariance.cast<S>();
  fit.std_errors = lin->covariance.diagonal().cwiseSqrt().cast<S>();
  fit.noise_variance = S(lin->sigma2);
  fit.cost = S(lin->v);
  fit.initial_cost = S(initial_cost);
  fit.remaining_step = S(lin->step);
  fit.condition_number = S(lin->condition);
  fit.samples = problem.samples();
  fit.evaluations = evaluations;
  fit.iterations = iterations;
  fit.rounds = rounds;
  fit.rejected = rejected;
  fit.quantisation_floor = S(floor_now());
  fit.at_quantisation_floor = at_floor;
  fit.stop = stop;
  fit.stop_reason = to_string(stop);

  PolyModel<S>& m = fit.model;
  const std::vector<S> th(fit.theta.data(), fit.theta.data() + p);
  auto take = [&](int off, int count) { return std::span<const S>(th.data() + off, static_cast<std::size_t>(count)); };
  const auto& lay = problem.layout();
  auto pa = Polynomial<S>::monic(take(0, lay.na));
  auto pb = input_polynomial<S>(take(lay.off_b(), lay.nb));
  auto pc = Polynomial<S>::monic(take(lay.off_c(), lay.nc));
  auto pd = Polynomial<S>::monic(take(lay.off_d(), lay.nd));
  auto pf = Polynomial<S>::monic(take(lay.off_f(), lay.nf));
  for (const auto* r : {&pa, &pb, &pc, &pd, &pf})
    if (!r->ok()) return r->error();
  m.a = pa.value();
  m.b = pb.value();
  m.c = pc.value();
  m.d = pd.value();
  m.f = pf.value();
  m.nk = orders.nk;
  m.diff = orders.diff;
  m.intercept = orders.intercept ? th[std::size_t(p - 1)] : S(0);
  if (orders.nb == 0)
    m.kind = ModelKind::bj;  // pure ARIMA: B = 0, C/D the ARMA part
  else if (orders.na > 0)
    m.kind = orders.nc > 0 ? ModelKind::armax : ModelKind::arx;
  else if (orders.nc > 0 || orders.nd > 0)
    m.kind = ModelKind::bj;
  else
    m.kind = orders.nf > 0 ? ModelKind::oe : ModelKind::fir;
  if (!is_finite(fit.theta) || !is_finite(fit.std_errors))
    return make_error(ErrorCode::non_finite, who, ": the estimate does not fit in the scalar type");
  return fit;
}

}  // namespace detail

/// Fits the prediction-error model of `orders` to u → y (file comment).
/// Call as `fit_pem<double>(u, y, orders)` when passing containers.
template <Scalar S>
[[nodiscard]] Result<PemFit<S>> fit_pem(std::type_identity_t<std::span<const S>> u,
                                        std::type_identity_t<std::span<const S>> y, const PemOrders& orders,
                                        const PemOptions& options = {}) {
  using namespace detail;
  constexpr std::string_view who = "fit_pem";
  MAGCTL_TRY(pem_check(orders, options, who));
  if (orders.nb < 1)
    return make_error(ErrorCode::invalid_argument, who, ": nb = ", orders.nb, " must be in [1, ", default_max_coeffs,
                      "]; a model without input is fit_arima's");
  const Index lag = std::max<Index>({orders.na, Index(orders.nk) + orders.nb - 1, orders.nc, orders.nd, orders.nf});
  MAGCTL_TRY(check_signals<S>(u, y, Index(orders.diff) + lag + 4 * orders.parameters() + 10, who));
  MAGCTL_TRY(check_excitation<S>(u, who));
  const std::vector<double> ud(u.begin(), u.end()), yd(y.begin(), y.end());
  return fit_pem_core<S>(ud, yd, orders, options, who);
}

/// Fits the pure ARIMA(p, d, q) model of SAS PROC ARIMA (`identify var=y(d); estimate p= q=
/// [noconstant]`; Box & Jenkins, *Time Series Analysis*, ch. 7) to the series y:
///
///     (1 + d1 q⁻¹ + … + d_p q⁻ᵖ)(∇ᵈy(t) − μ) = (1 + c1 q⁻¹ + … + c_q q⁻^q) e(t)
///
/// by the same prediction-error machinery as `fit_pem` — the Box–Jenkins form with B = 0,
/// D the autoregressive and C the moving-average polynomial, μ the mean of ∇ᵈy (SAS's MU).
/// Signs follow `idpoly`: an AR(1) w(t) = φ w(t−1) + e has d1 = −φ; SAS prints φ (its
/// AR1,1) and, for the MA part, θ with C = 1 − θ q⁻¹ (its MA1,1 is −c1). The initial estimate
/// is Hannan–Rissanen on w − mean(w) (AR(p) least squares when q = 0). The result is a
/// `PemFit` with θ = [c1..c_q, d1..d_p, μ?], orders = {na 0, nb 0, nc q, nd p, nf 0, nk 0,
/// diff d}, model.kind = bj and B = 0 (every consumer of PolyModel handles it: simulation is
/// then the mean path, prediction the ARMA predictor). Errors as `fit_pem`'s; p + q + mean
/// = 0 parameters → invalid_argument.
template <Scalar S>
[[nodiscard]] Result<PemFit<S>> fit_arima(std::type_identity_t<std::span<const S>> y, const ArimaOrders& orders,
                                          const PemOptions& options = {}) {
  using namespace detail;
  constexpr std::string_view who = "fit_arima";
  const PemOrders po = orders.pem_orders();
  MAGCTL_TRY(pem_check(po, options, who));
  if (po.parameters() == 0)
    return make_error(ErrorCode::invalid_argument, who, ": ARIMA(0, ", orders.d,
                      ", 0) without a mean has no parameter to estimate");
  const Index need = Index(orders.d) + std::max(orders.p, orders.q) + 4 * po.parameters() + 10;
  if (static_cast<Index>(y.size()) < need)
    return make_error(ErrorCode::insufficient_data, who, ": ", y.size(), " samples, but these orders need at least ",
                      need);
  if (const std::size_t i = first_non_finite(y); i < y.size())
    return make_error(ErrorCode::non_finite, who, ": y[", i, "] = ", y[i], " is not finite");
  const std::vector<double> ud(y.size(), 0.0), yd(y.begin(), y.end());
  return fit_pem_core<S>(ud, yd, po, options, who);
}

}  // namespace magctl::ident
