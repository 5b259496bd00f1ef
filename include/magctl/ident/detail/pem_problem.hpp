#pragma once
/// \file ident/detail/pem_problem.hpp
/// The prediction-error problem of ident/pem.hpp in the differenced domain: the criterion
/// V(θ) = (1/n) Σ ε(t, θ)², its exact gradient, and its linearisation at θ (the Gauss–Newton
/// step, the covariance and the whitening transform of a round).
///
/// ε is computed by `prediction_error_recursion` (ident/predict.hpp), the one prediction-error
/// recursion of ident/, on w = ∇ᵈy and the delayed input v(t − nk); the filtered signals of
/// the gradient by `filter` (model/filter.hpp). With x = B/F v(t−nk), z = A w − μ − x,
/// ε = (D/C) z (Ljung, System Identification, 2nd ed., §10.3, eq. 10.42 generalised):
///
///     ∂ε/∂a_i = (D/C) w(t−i)            ∂ε/∂b_j = −D/(CF) v(t−nk−j)
///     ∂ε/∂c_i = −(1/C) ε(t−i)           ∂ε/∂d_i = (1/C) z(t−i)
///     ∂ε/∂f_i = D/(CF) x(t−i)           ∂ε/∂μ   = −(D/C) 1
///
/// The Jacobian J = ∂ε/∂θ is never formed whole: the linearisation folds [J ε] chunk by chunk
/// into the equilibrated least-squares core (ident/detail/least_squares.hpp), whose solution
/// of J s ≈ ε is minus the Gauss–Newton step and whose R⁻¹ gives cov θ̂ = σ̂² R⁻¹R⁻ᵀ.
/// `T` is the working precision (double: NLopt's).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <span>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/types.hpp"
#include "magctl/ident/detail/least_squares.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::ident::detail {

/// B from its coefficients; B = 0 (one zero coefficient) when there are none (nb = 0: a pure
/// ARIMA model, which has no input path).
template <Scalar T>
[[nodiscard]] Result<Polynomial<T>> input_polynomial(std::span<const T> coeffs) noexcept {
  if (coeffs.empty()) return Polynomial<T>::make({T(0)});
  return Polynomial<T>::make(coeffs);
}

/// The prediction-error problem in the differenced domain (length n = N − d).
template <Scalar T>
class PemProblem {
 public:
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

  /// Where each polynomial's coefficients sit in θ = [a, b, c, d, f, μ?].
  struct Layout {
    int na = 0, nb = 1, nc = 0, nd = 0, nf = 0;
    bool mu = false;
    [[nodiscard]] int p() const noexcept { return na + nb + nc + nd + nf + (mu ? 1 : 0); }
    [[nodiscard]] int off_b() const noexcept { return na; }
    [[nodiscard]] int off_c() const noexcept { return na + nb; }
    [[nodiscard]] int off_d() const noexcept { return na + nb + nc; }
    [[nodiscard]] int off_f() const noexcept { return na + nb + nc + nd; }
  };

  /// w = ∇ᵈy and vk(t) = ∇ᵈu(t − nk) (0 for t < nk); F, C, D must stay inside `radius`.
  PemProblem(std::vector<T> w, std::vector<T> vk, Layout layout, T radius)
      : w_(std::move(w)), vk_(std::move(vk)), n_(static_cast<Index>(w_.size())), lay_(layout), radius_(radius) {
    for (auto* buf : {&x_, &z_, &eps_, &tmp_, &sa_, &sb_, &sc_, &sd_, &sf_, &smu_}) buf->assign(w_.size(), T(0));
    ones_.assign(w_.size(), T(1));
  }

  [[nodiscard]] Index samples() const noexcept { return n_; }
  [[nodiscard]] const Layout& layout() const noexcept { return lay_; }
  [[nodiscard]] const std::vector<T>& w() const noexcept { return w_; }
  [[nodiscard]] const std::vector<T>& eps() const noexcept { return eps_; }
  /// The polynomials of the last θ evaluated (cost, jacobian_factor).
  [[nodiscard]] const PolyModel<T>& model() const noexcept { return m_; }

  /// Splits θ into the polynomials (leading 1 on A, C, D, F); false if θ holds a non-finite
  /// coefficient.
  [[nodiscard]] bool unpack(const T* th) noexcept {
    auto take = [&](int off, int count) { return std::span<const T>(th + off, static_cast<std::size_t>(count)); };
    auto a = Polynomial<T>::monic(take(0, lay_.na));
    auto b = input_polynomial<T>(take(lay_.off_b(), lay_.nb));
    auto c = Polynomial<T>::monic(take(lay_.off_c(), lay_.nc));
    auto d = Polynomial<T>::monic(take(lay_.off_d(), lay_.nd));
    auto f = Polynomial<T>::monic(take(lay_.off_f(), lay_.nf));
    if (!a.ok() || !b.ok() || !c.ok() || !d.ok() || !f.ok()) return false;
    m_.a = a.value();
    m_.b = b.value();
    m_.c = c.value();
    m_.d = d.value();
    m_.f = f.value();
    m_.intercept = lay_.mu ? th[lay_.p() - 1] : T(0);
    return is_finite(m_.intercept);
  }

  /// F, C and D of the last `unpack` inside radius 1 − margin.
  [[nodiscard]] bool stable() const noexcept {
    return stable_inside(m_.f) && stable_inside(m_.c) && stable_inside(m_.d);
  }

  /// V(θ) (+inf for a rejected or overflowing θ); the gradient too if grad ≠ nullptr.
  T cost(const T* th, T* grad) noexcept {
    constexpr T rejected = std::numeric_limits<T>::infinity();
    if (!unpack(th) || !stable()) return rejected;
    const auto st = prediction_error_recursion(
        m_, w_.size(), [&](std::size_t t) { return w_[t]; }, [&](std::size_t t) { return vk_[t]; },
        [&](std::size_t t, T x, T z, T e) {
          x_[t] = x;
          z_[t] = z;
          eps_[t] = e;
        },
        "fit_pem");
    if (!st.ok()) return rejected;
    T ss = T(0);
    for (const T e : eps_) ss += e * e;
    if (!std::isfinite(ss)) return rejected;
    if (grad != nullptr) {
      if (!derivative_signals()) return rejected;
      const int p = lay_.p();
      for (int k = 0; k < p; ++k) {
        const auto [sig, lag, sign] = column(k);
        T acc = T(0);
        for (Index t = lag; t < n_; ++t) acc += eps_[std::size_t(t)] * (*sig)[std::size_t(t - lag)];
        grad[k] = T(2) * sign * acc / T(n_);
      }
    }
    return ss / T(n_);
  }

  /// The triangular factor of [J ε] at θ (least_squares.hpp's `ls_factor`), and ε(θ) in
  /// eps(); false if θ is rejected or ε overflows.
  [[nodiscard]] bool jacobian_factor(const T* th, Matrix& factor) noexcept {
    if (!std::isfinite(cost(th, nullptr)) || !derivative_signals()) return false;
    const int p = lay_.p();
    factor = ls_factor<T>(n_, p + 1, [&](Index first, Index m, Matrix& block) {
      for (int k = 0; k < p; ++k) {
        const auto [sig, lag, sign] = column(k);
        for (Index i = 0; i < m; ++i) {
          const Index t = first + i;
          block(i, k) = t >= lag ? sign * (*sig)[std::size_t(t - lag)] : T(0);
        }
      }
      for (Index i = 0; i < m; ++i) block(i, p) = eps_[std::size_t(first + i)];
    });
    return is_finite(factor);
  }

 private:
  struct Column {
    const std::vector<T>* signal;
    Index lag;
    T sign;
  };

  [[nodiscard]] bool stable_inside(const Polynomial<T>& p) const noexcept {
    return schur_stable<T>(std::span<const T>(p.coeffs().data(), static_cast<std::size_t>(p.size())), radius_);
  }

  /// ∂ε/∂θ_k(t) = sign · signal(t − lag) (file comment).
  [[nodiscard]] Column column(int k) const noexcept {
    if (k < lay_.off_b()) return {&sa_, k + 1, T(1)};
    if (k < lay_.off_c()) return {&sb_, k - lay_.off_b(), T(-1)};
    if (k < lay_.off_d()) return {&sc_, k - lay_.off_c() + 1, T(-1)};
    if (k < lay_.off_f()) return {&sd_, k - lay_.off_d() + 1, T(1)};
    if (k < lay_.off_f() + lay_.nf) return {&sf_, k - lay_.off_f() + 1, T(1)};
    return {&smu_, 0, T(-1)};
  }

  /// out = num/den · in from rest.
  [[nodiscard]] static bool filtered(const Polynomial<T>& num, const Polynomial<T>& den, const std::vector<T>& in,
                                     std::vector<T>& out) noexcept {
    return filter(num, den, std::span<const T>(in), std::span<T>(out)).ok();
  }

  /// The filtered signals of the gradient, from x, z, ε of the last cost().
  [[nodiscard]] bool derivative_signals() noexcept {
    const Polynomial<T> one;
    bool ok = true;
    if (lay_.na > 0) ok = ok && filtered(m_.d, m_.c, w_, sa_);
    ok = ok && filtered(m_.d, m_.c, vk_, tmp_) && filtered(one, m_.f, tmp_, sb_);
    if (lay_.nc > 0) ok = ok && filtered(one, m_.c, eps_, sc_);
    if (lay_.nd > 0) ok = ok && filtered(one, m_.c, z_, sd_);
    if (lay_.nf > 0) ok = ok && filtered(m_.d, m_.c, x_, tmp_) && filtered(one, m_.f, tmp_, sf_);
    if (lay_.mu) ok = ok && filtered(m_.d, m_.c, ones_, smu_);
    return ok;
  }

  std::vector<T> w_, vk_, ones_;
  Index n_;
  Layout lay_;
  T radius_;
  PolyModel<T> m_;
  std::vector<T> x_, z_, eps_, tmp_, sa_, sb_, sc_, sd_, sf_, smu_;
};

/// What a round's linearisation says about θ.
template <Scalar T>
struct PemLinearisation {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  T v{};            ///< V(θ)
  T sigma2{};       ///< Σε²/(N − p)
  Matrix transform; ///< σ̂ R⁻¹: θ = θ_r + T x
  Matrix covariance;///< σ̂² (JᵀJ)⁻¹ = σ̂² R⁻¹R⁻ᵀ
  T step{};         ///< max |GN step_i| / SE_i
  T condition{};    ///< 2-norm condition of the column-equilibrated J
  bool exact = false;  ///< ε ≡ 0 to rounding
};

/// Linearises the problem at θ (file comment). Errors: ε overflows → non_finite; a zero
/// Jacobian column or a numerical rank below p (tolerance max(N, p)·ε, least_squares.hpp) →
/// rank_deficient.
template <Scalar T>
[[nodiscard]] Result<PemLinearisation<T>> pem_linearise(PemProblem<T>& pr, const typename PemProblem<T>::Vector& theta,
                                                        std::string_view who) {
  using Matrix = typename PemProblem<T>::Matrix;
  using Vector = typename PemProblem<T>::Vector;
  const Index p = theta.size();
  const Index n = pr.samples();
  Matrix factor;
  if (!pr.jacobian_factor(theta.data(), factor))
    return make_error(ErrorCode::non_finite, who, ": the prediction errors overflow at the current estimate");
  const Eigen::Map<const Vector> eps(pr.eps().data(), n);
  PemLinearisation<T> lin;
  const T ss = eps.squaredNorm();
  lin.v = ss / T(n);
  lin.sigma2 = ss / T(n - p);
  T ww = T(0);
  for (const T v : pr.w()) ww += v * v;
  lin.exact = ss <= T(1e-26) * std::max(ww, std::numeric_limits<T>::min());

  const LsSolution<T> ls = solve_equilibrated<T>(factor, p, n);
  if (ls.outcome == LsOutcome::zero_column)
    return make_error(ErrorCode::rank_deficient, who, ": parameter ", ls.zero_column,
                      " has no influence on the prediction errors (a zero Jacobian column); the data do not "
                      "determine it");
  if (ls.outcome == LsOutcome::rank_deficient)
    return make_error(ErrorCode::rank_deficient, who, ": rank-deficient Jacobian: numerical rank ", ls.rank, " of ", p,
                      " (singular value ratio ", ls.sv_ratio, " <= max(N, p)*eps = ", ls.tolerance,
                      "); orders too high (pole-zero cancellation) or too few input frequencies: lower them");
  lin.condition = ls.condition;
  const T sigma = std::sqrt(lin.sigma2);
  lin.covariance = lin.sigma2 * ls.r_inv * ls.r_inv.transpose();
  lin.transform = lin.exact ? Matrix(ls.r_inv) : Matrix(sigma * ls.r_inv);
  // The least-squares solution of J s ≈ ε is minus the Gauss–Newton step −(JᵀJ)⁻¹Jᵀε.
  lin.step = T(0);
  if (!lin.exact)
    for (Index j = 0; j < p; ++j) lin.step = std::max(lin.step, std::abs(ls.theta[j]) / std::sqrt(lin.covariance(j, j)));
  return lin;
}

}  // namespace magctl::ident::detail
