// The model layer's own kernels at the edges of the floating-point range and on non-normal
// matrices: eigenvalues of matrices scaled far from 1, float models' poles and stability, the
// zero-order-hold matrix exponential of triangular and Jordan matrices, and the rank report
// of a matrix that is not finite.
//
// Oracles: matrices built as X J X⁻¹ from a real Schur or Jordan block J with known
// eigenvalues and a unimodular integer X (so X J X⁻¹ is exact in binary), then scaled by
// α; closed-form exponentials of triangular matrices and Jordan blocks, written out here.

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <vector>

#include <catch2/catch.hpp>

#include "magctl/model/analysis.hpp"
#include "magctl/model/discretise.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::made;
using magctl::test::mentions;
using cd = std::complex<double>;

namespace {

// X D X⁻¹, X = [1 0 0; 1 1 0; 0 1 1] (X⁻¹ = [1 0 0; −1 1 0; 1 −1 1]), D = [−1 2 0; −2 −1 0; 0 0 −3]:
// eigenvalues −1 ± 2j and −3, every entry a small integer.
Eigen::Matrix3d schur_similar() {
  Eigen::Matrix3d x, xi, d;
  x << 1, 0, 0, 1, 1, 0, 0, 1, 1;
  xi << 1, 0, 0, -1, 1, 0, 1, -1, 1;
  d << -1, 2, 0, -2, -1, 0, 0, 0, -3;
  return x * d * xi;
}

// X J X⁻¹ with J = λ I + N the 3×3 Jordan block of λ (N: ones on the superdiagonal).
Eigen::Matrix3d jordan_similar(double lambda) {
  Eigen::Matrix3d x, xi, j;
  x << 1, 0, 0, 1, 1, 0, 0, 1, 1;
  xi << 1, 0, 0, -1, 1, 0, 1, -1, 1;
  j << lambda, 1, 0, 0, lambda, 1, 0, 0, lambda;
  return x * j * xi;
}

template <class S>
ContinuousStateSpace<S, 3> continuous_of(const Eigen::Matrix3d& a) {
  return made(ContinuousStateSpace<S, 3>::make(a.cast<S>(), Vec<S, 3>::Ones(), RowVec<S, 3>::Ones(),
                                               Mat<S, 1, 1>::Zero()));
}

template <class S>
DiscreteStateSpace<S, 3> discrete_of(const Eigen::Matrix3d& a) {
  return made(DiscreteStateSpace<S, 3>::make(a.cast<S>(), Vec<S, 3>::Ones(), RowVec<S, 3>::Ones(),
                                             Mat<S, 1, 1>::Zero(), S(1)));
}

// The largest relative distance from each wanted value to its nearest computed one.
template <class P>
double worst_relative_miss(const P& got, const std::vector<cd>& want) {
  double worst = 0;
  for (const cd& w : want) {
    double best = std::numeric_limits<double>::infinity();
    for (Index i = 0; i < got.size(); ++i) {
      const cd g(double(got[i].real()), double(got[i].imag()));
      best = std::min(best, std::abs(g - w) / std::abs(w));
    }
    worst = std::max(worst, best);  // NaN-safe: a NaN pole leaves best infinite
  }
  return worst;
}

}  // namespace

TEMPLATE_TEST_CASE("poles and stability of matrices scaled far from 1 (scaled into range first)",
                   "[model][numerics]", float, double) {
  using S = TestType;
  // Entries at 1e154 (double) and 1e19 (float) and beyond overflow the QR iteration's squares;
  // at 1e-200 (double) and 1e-30 (float) they underflow. Eigenvalues scale with the matrix.
  const std::vector<double> scales = std::is_same_v<S, float>
                                         ? std::vector<double>{1e19, 1e25, 1e30, 1e-25, 1e-30, 1e-35}
                                         : std::vector<double>{1e154, 1e200, 1e300, 1e-160, 1e-200, 1e-300};
  const double tol = test::tol<S>(1e-12, 2e-5);
  for (const double alpha : scales) {
    INFO("alpha = " << alpha);
    const Eigen::Matrix3d a = alpha * schur_similar();
    const std::vector<cd> want{alpha * cd(-1, 2), alpha * cd(-1, -2), alpha * cd(-3, 0)};
    const auto c = continuous_of<S>(a);
    CHECK(worst_relative_miss(poles(c), want) <= tol);
    CHECK(is_stable(c));
    CHECK(made(stability(c)));
    const auto d = discrete_of<S>(a);
    CHECK(worst_relative_miss(poles(d), want) <= tol);
    CHECK(is_stable(d) == (alpha < 0.3));  // |z| = √5 α and 3 α
  }
}

TEMPLATE_TEST_CASE("an eigenvalue beyond the range of double is an Error, not a verdict", "[model][numerics]",
                   float, double) {
  using S = TestType;
  // [v v; v v] has eigenvalues 0 and 2v. In double, v = max/1.5 makes 2v (the trace) overflow:
  // nothing can be said, an Error. A float model is computed in double, where 2v is finite and
  // positive: a verdict (unstable), and its pole is +inf in float.
  const S v = std::numeric_limits<S>::max() / S(1.5);
  const auto c = made(ContinuousStateSpace<S, 2>::make(Mat<S, 2, 2>::Constant(v), Vec<S, 2>::Ones(),
                                                       RowVec<S, 2>::Ones(), Mat<S, 1, 1>::Zero()));
  const auto d = made(DiscreteStateSpace<S, 2>::make(Mat<S, 2, 2>::Constant(v), Vec<S, 2>::Ones(),
                                                     RowVec<S, 2>::Ones(), Mat<S, 1, 1>::Zero(), S(1)));
  CHECK_FALSE(is_stable(c));
  CHECK_FALSE(is_stable(d));
  if constexpr (std::is_same_v<S, double>) {
    const auto r = stability(c);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK(mentions(r.error(), "eigenvalue"));
    CHECK_FALSE(stability(d).ok());
  } else {
    CHECK_FALSE(made(stability(c)));
    CHECK_FALSE(made(stability(d)));
    const auto p = poles(c);
    CHECK((p[0].real() == std::numeric_limits<S>::infinity() || p[1].real() == std::numeric_limits<S>::infinity()));
  }
  // Halved, [v/2 v/2; v/2 v/2] is in range: eigenvalues 0 and v.
  const auto half = made(ContinuousStateSpace<S, 2>::make(Mat<S, 2, 2>::Constant(v / S(2)), Vec<S, 2>::Ones(),
                                                          RowVec<S, 2>::Ones(), Mat<S, 1, 1>::Zero()));
  const auto p = poles(half);
  const double hi = std::max(double(p[0].real()), double(p[1].real()));
  CHECK(hi == Approx(double(v)).epsilon(test::tol<S>(1e-14, 1e-6)));
  CHECK_FALSE(made(stability(half)));  // s = v > 0: a verdict, unstable
}

TEMPLATE_TEST_CASE("float models' poles and stability are computed in double", "[model][numerics]", float, double) {
  using S = TestType;
  // A 3×3 Jordan block at 0.75 (exact in float): an eigenvalue error δ of the iteration shows as
  // δ^(1/3), ≈ 4e-3 in float arithmetic, ≈ 6e-6 in double.
  const auto d = discrete_of<S>(jordan_similar(0.75));
  const auto p = poles(d);
  for (Index i = 0; i < p.size(); ++i) {
    INFO("pole " << i << " = " << p[i]);
    CHECK(std::abs(std::complex<double>(p[i]) - cd(0.75, 0)) < 1e-4);
  }
  // |z| = 0.75 < 1 − 0.2495 = 0.7505: stable by that margin, unstable by 0.2505.
  CHECK(is_stable(d, S(0.2495)));
  CHECK_FALSE(is_stable(d, S(0.2505)));
  const auto c = continuous_of<S>(jordan_similar(-0.75));
  CHECK(is_stable(c, S(0.7495)));
  CHECK(made(stability(c, S(0.7495))));
  CHECK_FALSE(is_stable(c, S(0.7505)));
}

TEMPLATE_TEST_CASE("ZOH of non-normal matrices: triangular and Jordan blocks against their closed forms",
                   "[model][numerics][discretise]", float, double) {
  using S = TestType;
  const double rel = test::tol<S>(1e-13, 1e-6);
  SECTION("A = [-1 1e8; 0 -2], B = [0; 1], T = 1") {
    Mat<S, 2, 2> A;
    A << S(-1), S(1e8), S(0), S(-2);
    const auto sys = made(ContinuousStateSpace<S, 2>::make(A, Vec<S, 2>(S(0), S(1)), RowVec<S, 2>(S(1), S(0)),
                                                           Mat<S, 1, 1>::Zero()));
    const auto d = made(discretise_zoh(sys, S(1)));
    const double e1 = std::exp(-1.0), e2 = std::exp(-2.0);
    CHECK(double(d.A()(0, 0)) == Approx(e1).epsilon(rel));
    CHECK(double(d.A()(0, 1)) == Approx(1e8 * (e1 - e2)).epsilon(rel));
    CHECK(double(d.A()(1, 0)) == 0.0);
    CHECK(double(d.A()(1, 1)) == Approx(e2).epsilon(rel));
    // B_d = ∫₀¹ e^{Aτ} dτ B = [1e8 ((1 − e⁻¹) − (1 − e⁻²)/2); (1 − e⁻²)/2].
    CHECK(double(d.B()(0)) == Approx(1e8 * ((1 - e1) - (1 - e2) / 2)).epsilon(rel));
    CHECK(double(d.B()(1)) == Approx((1 - e2) / 2).epsilon(rel));
  }
  SECTION("Jordan blocks: triangular with a large coupling, and full by a similarity") {
    // J = λI + μN (3×3): e^{JT} = e^{λT} (I + μT N + (μT)²/2 N²); X J X⁻¹ has e^{XJX⁻¹T} = X e^{JT} X⁻¹.
    // The full matrix is taken with μ = 10. At μ = 1e4 scaling and squaring itself fails on it
    // (error ≈ 100 % of max|e^{AT}|; Eigen's .exp() 34 %; 1e-6 at μ = 1e3) although e^{AT} is
    // not that sensitive (an ε‖A‖ perturbation moves it by ≈ 1e-7 relative, by 60-digit
    // arithmetic): the squarings of a matrix with ‖R‖² ≫ ‖R²‖ amplify rounding. A known limit.
    const double lambda = -1, T = 0.5;
    Eigen::Matrix3d x, xi, n = Eigen::Matrix3d::Zero();
    x << 1, 0, 0, 1, 1, 0, 0, 1, 1;
    xi << 1, 0, 0, -1, 1, 0, 1, -1, 1;
    n(0, 1) = n(1, 2) = 1;
    for (const bool similar : {false, true}) {
      INFO("by a similarity: " << similar);
      const double mu = similar ? 10.0 : 1e4;
      const Eigen::Matrix3d j = lambda * Eigen::Matrix3d::Identity() + mu * n;
      const Eigen::Matrix3d ej =
          std::exp(lambda * T) * (Eigen::Matrix3d::Identity() + mu * T * n + (mu * T) * (mu * T) / 2 * n * n);
      const Eigen::Matrix3d a = similar ? Eigen::Matrix3d(x * j * xi) : j;
      const Eigen::Matrix3d want = similar ? Eigen::Matrix3d(x * ej * xi) : ej;
      const auto d = made(discretise_zoh(continuous_of<S>(a), S(T)));
      const double scale = want.cwiseAbs().maxCoeff();
      for (int r = 0; r < 3; ++r)
        for (int col = 0; col < 3; ++col) {
          INFO("entry (" << r << ", " << col << ")");
          CHECK(std::abs(double(d.A()(r, col)) - want(r, col)) <= rel * scale);
        }
    }
  }
}

TEMPLATE_TEST_CASE("rank_report refuses a matrix with NaN or Inf, naming the entry", "[model][numerics][analysis]",
                   float, double) {
  using S = TestType;
  Mat<S, 3, 2> m;
  m << S(1), S(2), S(3), S(4), S(5), S(6);
  REQUIRE(made(rank_report(m)).rank == 2);
  m(1, 0) = std::numeric_limits<S>::quiet_NaN();
  const auto r = rank_report(m);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::non_finite);
  CHECK(mentions(r.error(), "(1, 0)"));
  m(1, 0) = S(3);
  m(2, 1) = -std::numeric_limits<S>::infinity();
  const auto ri = rank_report(m);
  REQUIRE_FALSE(ri.ok());
  CHECK(mentions(ri.error(), "(2, 1)"));
}
