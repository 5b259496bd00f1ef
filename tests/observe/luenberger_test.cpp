// Luenberger observer: both forms against naive implementations written here, the error decay
// rate on the thesis's plant against the closed form of a repeated-pole matrix power, the
// D u term of the innovation, faults, and refused gains.
//
// Closed form used for the decay rate. If F (2×2) has the double eigenvalue ρ, Cayley–Hamilton
// gives (F − ρI)² = 0, so with Nf = F − ρI
//     Fᵏ = (ρI + Nf)ᵏ = ρᵏ I + k ρᵏ⁻¹ Nf                         (binomial, Nf² = 0)
//     ‖e(k)‖ ≤ (ρᵏ + k ρᵏ⁻¹ ‖Nf‖) ‖e0‖ ≤ k ρᵏ (1 + ‖Nf‖/ρ) ‖e0‖   for k ≥ 1
//     ‖e(k)‖ ≥ k ρᵏ⁻¹ ‖Nf e0‖ − ρᵏ ‖e0‖                          (not faster than designed)
// Rounding injects about δ per step, which the stable error dynamics sum to at most
//     δ Σⱼ ‖Fʲ‖ ≤ δ (1/(1 − ρ) + ‖Nf‖/(1 − ρ)²)                  (the "floor" below).

#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "magctl/core/concepts.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::for_each_constant;
using cd = std::complex<double>;

namespace {

constexpr double a1 = -1.2872, a2 = 0.29768;
constexpr double n0 = 7.56088, n1 = -7.5816, n2 = 0.2708;
constexpr double T = 1.0 / 4000.0;
constexpr double c1 = n1 - n0 * a1, c2 = n2 - n0 * a2;  // controllable canonical realisation
constexpr double pi = 3.14159265358979323846;

template <class S>
DiscreteStateSpace<S, 2> thesis_plant(double d = n0) {
  Mat<S, 2, 2> A;
  A << S(-a1), S(-a2), S(1), S(0);
  Mat<S, 1, 2> C;
  C << S(c1), S(c2);
  return DiscreteStateSpace<S, 2>::make(A, Mat<S, 2, 1>(S(1), S(0)), C, Mat<S, 1, 1>::Constant(S(d)), S(T)).value();
}

// The identification input of eq. 3.7: 2 sin(2π·40 t) + sin(2π·60 t + π/3).
double eq37(int k) { return 2 * std::sin(2 * pi * 40 * k * T) + std::sin(2 * pi * 60 * k * T + pi / 3); }

// Coefficient matching for A = [[α, β], [1, 0]]: [c1 c2; c2 βc1−αc2] [l1; l2] = [α + φ1; φ2 + β].
Eigen::Vector2d matched_gain(double phi1, double phi2) {
  const double alpha = -a1, beta = -a2;
  Eigen::Matrix2d m;
  m << c1, c2, c2, beta * c1 - alpha * c2;
  return m.inverse() * Eigen::Vector2d(alpha + phi1, phi2 + beta);
}

Eigen::Matrix2d thesis_A() {
  Eigen::Matrix2d A;
  A << -a1, -a2, 1, 0;
  return A;
}
Eigen::RowVector2d thesis_C() { return {c1, c2}; }

template <class S>
Vec<S, 2> gain_for(const DiscreteStateSpace<S, 2>& sys, std::vector<cd> poles, ObserverForm form) {
  std::vector<std::complex<S>> p;
  for (const cd& z : poles) p.emplace_back(S(z.real()), S(z.imag()));
  return place_observer_poles(sys, p, form).value();
}

double spectral_radius2(const Eigen::Matrix2d& F) {
  const cd half = F.trace() / 2, disc = std::sqrt(cd(half * half - F.determinant()));
  return std::max(std::abs(half + disc), std::abs(half - disc));
}

template <class S>
Eigen::Vector2d dbl(const Vec<S, 2>& v) {
  return v.template cast<double>();
}

// Per-step rounding injection δ for states of size X, input U, output Y, gain G (see the top).
template <class S>
double rounding_delta(double X, double U, double Y, double G) {
  return 8 * double(std::numeric_limits<S>::epsilon()) * (2 * X + U + G * (Y + 3 * X + 8 * U));
}

}  // namespace

TEMPLATE_TEST_CASE("LuenbergerObserver models the Observer concept", "[observe][luenberger]", float, double) {
  STATIC_REQUIRE(Observer<LuenbergerObserver<TestType, 2>>);
  STATIC_REQUIRE(Observer<LuenbergerObserver<TestType, 1>>);
  STATIC_REQUIRE(LuenbergerObserver<TestType, 3>::state_dim == 3);
  STATIC_REQUIRE(Observer<LuenbergerObserver<TestType, 2, ObserverForm::current>>);
  // The form is the type's: predictor by default, static constexpr.
  STATIC_REQUIRE(LuenbergerObserver<TestType, 2>::form() == ObserverForm::predictor);
  STATIC_REQUIRE(LuenbergerObserver<TestType, 2, ObserverForm::current>::form() == ObserverForm::current);
}

TEMPLATE_TEST_CASE("Both forms match naive implementations of their equations", "[observe][luenberger]", float,
                   double) {
  using S = TestType;
  for (double d : {n0, 0.0}) {
    const auto sys = thesis_plant<S>(d);
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      const auto gain = gain_for(sys, {cd(0.6, 0.3), cd(0.6, -0.3)}, form);
      auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain).value();
      const Eigen::Vector2d x0(3, -2);
      obs.reset(x0.cast<S>());
      auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(10), S(8))).value();

      const Eigen::Matrix2d A = thesis_A();
      const Eigen::Vector2d B(1, 0), g = dbl<S>(gain);
      const Eigen::RowVector2d C = thesis_C();
      Eigen::Vector2d prior = x0, post = x0;  // naive x̂(k|k−1) and x̂(k|k)
      double max_x = 1;
      bool ok = true;
      for (int k = 0; k < 600 && ok; ++k) {
        const S u = S(eq37(k));
        const S y = plant.step(u) + S(0.3 * std::sin(1.7 * k));  // measurement noise
        obs.step(u, y);
        const double ud = double(u), yd = double(y);
        if (form == ObserverForm::predictor) {
          prior = A * prior + B * ud + g * (yd - C.dot(prior) - d * ud);
          post = prior;
        } else {
          post = prior + g * (yd - C.dot(prior) - d * ud);
          prior = A * post + B * ud;
        }
        max_x = std::max(max_x, prior.cwiseAbs().maxCoeff());
        // rounding of S, summed by error dynamics with spectral radius |0.6 ± 0.3j| = 0.67
        const double tol = 200 * double(std::numeric_limits<S>::epsilon()) * max_x / (1 - 0.68);
        const double e1 = (dbl<S>(obs.estimate()) - post).cwiseAbs().maxCoeff();
        const double e2 = (dbl<S>(obs.prediction()) - prior).cwiseAbs().maxCoeff();
        ok = e1 <= tol && e2 <= tol;
        INFO("d = " << d << " form " << to_string(form) << " k = " << k << " |estimate − naive| = " << e1
                    << " |prediction − naive| = " << e2 << " tol " << tol);
        CHECK(ok);
      }
    });
  }
}

TEMPLATE_TEST_CASE("correct() then predict() is step(); estimate() between them never uses u(k)",
                   "[observe][luenberger][protocol]", float, double) {
  using S = TestType;
  for (double d : {n0, 0.0}) {
    const auto sys = thesis_plant<S>(d);
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      const auto gain = gain_for(sys, {0.8, 0.7}, form);
      auto a = LuenbergerObserver<S, 2, form>::make(sys, gain).value();
      auto b = a;
      CHECK(a.estimate_uses_current_measurement() == (form == ObserverForm::current && d == 0.0));
      auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(4), S(1))).value();
      for (int k = 0; k < 200; ++k) {
        const S u = S(eq37(k));
        const S y = plant.step(u);
        const Vec<S, 2> prior = b.prediction();
        b.correct(y);
        const Vec<S, 2> between = b.estimate();
        if (form == ObserverForm::predictor || d != 0.0) {
          CHECK(between == prior);  // x̂(k|k−1): nothing of sample k
        } else {                    // x̂(k|k) = x̄ + M (y − C x̄), computed here
          const S innov = y - sys.C().row(0).dot(prior);
          const Vec<S, 2> want = prior + gain * innov;
          CHECK((between - want).cwiseAbs().maxCoeff() <= 8 * std::numeric_limits<S>::epsilon() * (1 + want.norm()));
        }
        b.predict(u);
        a.step(u, y);
        REQUIRE(a.estimate() == b.estimate());  // bitwise: the same operations
        REQUIRE(a.prediction() == b.prediction());
      }
    });
  }
}

TEMPLATE_TEST_CASE("advance(u, y, true) is step(u, y); advance(u, y, false) is the model-only prediction",
                   "[observe][luenberger][protocol]", float, double) {
  using S = TestType;
  for (double d : {n0, 0.0}) {
    const auto sys = thesis_plant<S>(d);
    const Eigen::Matrix2d A = thesis_A();
    const Eigen::Vector2d B(1, 0);
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      INFO("d = " << d << ", " << to_string(form) << " form");
      auto fused = LuenbergerObserver<S, 2, form>::make(sys, gain_for(sys, {0.7, 0.6}, form)).value();
      fused.reset(Vec<S, 2>(S(2), S(-1)));
      auto stepped = fused;  // the checked whole sample
      auto split = fused;    // correct(); predict() — or predict() alone when y is not valid
      auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(6), S(3))).value();
      int model_only = 0;
      for (int k = 0; k < 300; ++k) {
        const S u = S(eq37(k));
        const S y = plant.step(u);
        const bool y_valid = k % 13 != 5;  // the caller's verdict on y
        const Eigen::Vector2d before = dbl<S>(fused.prediction());
        fused.advance(u, y, y_valid);
        CHECK(fused.faults() == Fault::none);  // advance raises nothing of its own
        if (y_valid) {
          stepped.step(u, y);
          split.correct(y);
          split.predict(u);
          // bitwise: the same operations as the checked paths
          REQUIRE(fused.prediction() == stepped.prediction());
          REQUIRE(fused.estimate() == stepped.estimate());
          REQUIRE(fused.prediction() == split.prediction());
          REQUIRE(fused.estimate() == split.estimate());
        } else {
          // No measurement: x̂(k+1|k) = A x̂(k|k−1) + B u(k) in both forms (the current form's
          // x̂(k|k) is then its prior x̂(k|k−1)).
          ++model_only;
          split.predict(u);
          stepped.step(u, std::numeric_limits<S>::quiet_NaN());  // the checked path drops a bad y
          REQUIRE(fused.prediction() == split.prediction());
          REQUIRE(fused.prediction() == stepped.prediction());
          const Eigen::Vector2d want = A * before + B * double(u);
          const double scale = 1 + want.cwiseAbs().maxCoeff();
          CHECK((dbl<S>(fused.prediction()) - want).cwiseAbs().maxCoeff() <=
                8 * double(std::numeric_limits<S>::epsilon()) * scale);
          stepped = fused;  // step() raised its flag; carry on from the same state
        }
      }
      CHECK(model_only > 10);
    });
  }
}

TEMPLATE_TEST_CASE("predict() without correct() is a model-only prediction; the last correct() wins",
                   "[observe][luenberger][protocol]", float, double) {
  using S = TestType;
  const auto sys = thesis_plant<S>();
  for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
    constexpr ObserverForm form = decltype(observer_form)::value;
    auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain_for(sys, {0.5, 0.5}, form)).value();
    obs.reset(Vec<S, 2>(S(2), S(-1)));
    const Vec<S, 2> x = obs.prediction();
    obs.predict(S(0.5));
    const Vec<S, 2> want = sys.A() * x + sys.B().col(0) * S(0.5);
    CHECK((obs.prediction() - want).norm() <= 4 * std::numeric_limits<S>::epsilon() * want.norm());
    CHECK(obs.innovation() == S(0));

    auto twice = obs;
    auto once = obs;
    twice.correct(S(123));
    twice.correct(S(7));
    twice.predict(S(0.1));
    once.correct(S(7));
    once.predict(S(0.1));
    CHECK(twice.prediction() == once.prediction());
    CHECK(twice.estimate() == once.estimate());
  });
}

TEMPLATE_TEST_CASE("The error decays at the designed rate on the thesis's plant (repeated poles)",
                   "[observe][luenberger][thesis]", float, double) {
  using S = TestType;
  const auto sys = thesis_plant<S>();
  const Eigen::Matrix2d A = thesis_A();
  const Eigen::RowVector2d C = thesis_C();

  struct Case {
    double rho;
    int steps;
    bool run_in_float;
  };
  // 0.9: a fast observer; e^{−5T}: the thesis's poles −5, −5 mapped to 4 kHz (its discrete
  // equivalent). In float the latter's floor (δ/(1−ρ)² with 1−ρ = 1.25e-3) swamps the error.
  const double zT = std::exp(-5 * T);
  for (const Case& cs : {Case{0.9, 300, true}, Case{zT, 8000, false}}) {
    if (sizeof(S) == 4 && !cs.run_in_float) continue;
    const double rho = cs.rho;
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      INFO("rho = " << rho << ", " << to_string(form) << " form");
      // The observer starts at 0, the plant at x0, chosen per form so that the initial error has
      // a sizeable component along F − ρI (the k ρᵏ term the rate test is about).
      const Eigen::Vector2d x0 = form == ObserverForm::predictor ? Eigen::Vector2d(-10, 20) : Eigen::Vector2d(20, 15);
      const Vec<S, 2> gain = form == ObserverForm::predictor
                                 ? place_observer_poles_from_s(sys, std::array<std::complex<S>, 2>{S(std::log(rho) / T),
                                                                                                 S(std::log(rho) / T)})
                                       .value()
                                 : gain_for(sys, {rho, rho}, form);
      auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain).value();
      auto plant = DiscretePlant<S, 2>::make(sys, x0.cast<S>()).value();

      // The reference gain and error matrix, by coefficient matching in double.
      const Eigen::Vector2d L = matched_gain(-2 * rho, rho * rho);
      Eigen::Matrix2d F;
      Eigen::Vector2d e0;
      if (form == ObserverForm::predictor) {
        F = A - L * C;
        e0 = x0;  // e(0) = x(0) − x̂(0|−1)
      } else {
        const Eigen::Vector2d M = A.inverse() * L;  // eig(A − M C A) = eig(A − L C)
        F = A - M * (C * A);
        e0 = (Eigen::Matrix2d::Identity() - M * C) * x0;  // ẽ(0) = (I − M C)(x(0) − x̄(0))
      }
      const Eigen::Matrix2d Nf = F - rho * Eigen::Matrix2d::Identity();
      REQUIRE((Nf * Nf).norm() <= 1e-9 * (1 + Nf.norm()));  // the Jordan structure the closed form needs
      const double norm_n = Nf.norm(), bound_c = (1 + norm_n / rho) * e0.norm();
      REQUIRE((Nf * e0).norm() > 0.02 * e0.norm());  // e0 is not an eigenvector: the k ρᵏ term is present
      const double delta = rounding_delta<S>(100, 3, 400, dbl<S>(gain).norm());
      const double floor = delta * (1 / (1 - rho) + norm_n / ((1 - rho) * (1 - rho)));

      int checked_lower = 0;
      for (int k = 0; k <= cs.steps; ++k) {
        const S u = S(eq37(k));
        const Vec<S, 2> x_k = plant.state();
        const S y = plant.step(u);  // plant.state() is now x(k+1)
        obs.step(u, y);
        // Predictor: estimate() = x̂(k+1|k), error index k+1. Current: x̂(k|k), error index k.
        const int j = form == ObserverForm::predictor ? k + 1 : k;
        const Eigen::Vector2d x_true = dbl<S>(form == ObserverForm::predictor ? plant.state() : x_k);
        const Eigen::Vector2d e = x_true - dbl<S>(obs.estimate());
        const double rj = std::pow(rho, j);
        const Eigen::Vector2d closed = rj * e0 + (j == 0 ? 0.0 : j * std::pow(rho, j - 1)) * (Nf * e0);
        if (sizeof(S) == 8) {
          INFO("j = " << j << " e = " << e.transpose() << " closed form " << closed.transpose());
          REQUIRE((e - closed).norm() <= 1e-7 * e0.norm() + floor);
        }
        if (j >= 1) {
          const double upper = bound_c * j * rj;
          INFO("j = " << j << " |e| = " << e.norm() << " bound " << upper << " floor " << floor);
          REQUIRE(e.norm() <= upper * (1 + 1e-6) + floor);
          const double lower = j * std::pow(rho, j - 1) * (Nf * e0).norm() - rj * e0.norm();
          if (lower > 10 * floor) {
            REQUIRE(e.norm() >= lower * (1 - 1e-3) - floor);
            ++checked_lower;
          }
        }
      }
      CHECK(checked_lower > 10);
    });
  }
}

TEMPLATE_TEST_CASE("The innovation includes D u: with D != 0 the estimate converges; without D u it does not",
                   "[observe][luenberger][thesis]", float, double) {
  using S = TestType;
  const auto sys = thesis_plant<S>();  // D = 7.56088 (the model as realised, erratum 9 aside)
  const double w = 2 * pi * 50 * T;    // 50 Hz at 4 kHz: 80 samples per period
  const double amp = 3;                // 3 V, the identification's working point
  const int steps = 1600;

  for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
    constexpr ObserverForm form = decltype(observer_form)::value;
    INFO(to_string(form) << " form");
    const Vec<S, 2> gain = gain_for(sys, {0.9, 0.9}, form);
    auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain).value();
    auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(5), S(5))).value();
    double max_x = 0, final_err = 0;
    for (int k = 0; k < steps; ++k) {
      const S u = S(amp * std::sin(w * k));
      const Vec<S, 2> x = plant.state();  // x(k)
      const S y = plant.step(u);
      obs.step(u, y);
      const Vec<S, 2> truth = form == ObserverForm::predictor ? plant.state() : x;
      max_x = std::max(max_x, double(x.cwiseAbs().maxCoeff()));
      if (k == steps - 1) final_err = (dbl<S>(truth) - dbl<S>(obs.estimate())).norm();
    }
    const double floor = rounding_delta<S>(max_x, amp, 400, dbl<S>(gain).norm()) * (10 + 200);
    INFO("final error " << final_err << " floor " << floor << " max state " << max_x);
    CHECK(final_err <= floor);
    CHECK(final_err <= 1e-3 * max_x);
  });

  // The thesis's eq. 4.3 innovation, y − C x̂, written naively: e(k+1) = F e(k) − L D u(k), so the
  // error settles into a sinusoid of amplitude |((zI − F)⁻¹ L)_i| · D · 3 at z = e^{jωT}.
  const Vec<S, 2> gain = gain_for(sys, {0.9, 0.9}, ObserverForm::predictor);
  const Eigen::Vector2d L = dbl<S>(gain);
  const Eigen::Matrix2d A = thesis_A(), F = A - L * thesis_C();
  const Eigen::Vector2d B(1, 0);
  auto plant = DiscretePlant<S, 2>::make(sys).value();
  Eigen::Vector2d xh = Eigen::Vector2d::Zero();
  Eigen::Vector2d peak = Eigen::Vector2d::Zero();
  for (int k = 0; k < steps; ++k) {
    const S u = S(amp * std::sin(w * k));
    const S y = plant.step(u);
    xh = A * xh + B * double(u) + L * (double(y) - thesis_C().dot(xh));  // D u omitted
    if (k >= steps - 160) peak = peak.cwiseMax((dbl<S>(plant.state()) - xh).cwiseAbs());
  }
  const cd z = std::exp(cd(0, w));
  Eigen::Matrix2cd zi_f = z * Eigen::Matrix2cd::Identity() - F.cast<cd>();
  const Eigen::Vector2cd G = zi_f.inverse() * L.cast<cd>();
  for (int i = 0; i < 2; ++i) {
    const double predicted = std::abs(G(i)) * n0 * amp;
    INFO("state " << i << ": naive error amplitude " << peak(i) << ", predicted " << predicted);
    CHECK(peak(i) == Approx(predicted).epsilon(0.01));
    CHECK(peak(i) > 1.0);  // it does not converge
  }
}

TEMPLATE_TEST_CASE("A finite but absurd measurement (the type's largest) never poisons the state", "[observe][luenberger][faults]",
                   float, double) {
  using S = TestType;
  const S huge = std::numeric_limits<S>::max();  // 1e308 in double, 3e38 in float
  const auto sys = thesis_plant<S>();
  for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
    constexpr ObserverForm form = decltype(observer_form)::value;
    INFO(to_string(form) << " form");
    for (const bool ranged : {false, true}) {
      INFO("measurement range set: " << ranged);
      auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain_for(sys, {0.8, 0.8}, form)).value();
      if (ranged) REQUIRE(obs.set_measurement_range(S(-100), S(100)));
      auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(10), S(-5))).value();
      double err = 0;
      for (int k = 0; k < 700; ++k) {
        const S u = S(eq37(k));
        const Vec<S, 2> x = plant.state();
        const S y = plant.step(u);
        const bool glitch = k == 300;
        obs.step(u, glitch ? huge : y);
        REQUIRE(is_finite(obs.estimate()));  // never inf or NaN: before the fix, inf for good
        if (glitch) CHECK(obs.faults() != Fault::none);
        if (glitch && ranged) CHECK(has(obs.faults(), Fault::out_of_range));
        const Vec<S, 2> truth = form == ObserverForm::predictor ? plant.state() : x;
        err = (dbl<S>(truth) - dbl<S>(obs.estimate())).norm();
      }
      // The range drops the sample; without it the overflowing update is not taken: either way
      // the estimate is back at the truth (poles 0.8: 400 samples shrink an error by 1e-38).
      CHECK(err < 1e-2);
    }
  });
  auto obs = LuenbergerObserver<S, 2>::make(sys, gain_for(sys, {0.8, 0.8}, ObserverForm::predictor)).value();
  CHECK_FALSE(obs.set_measurement_range(S(1), S(-1)));
  CHECK_FALSE(obs.set_measurement_range(std::numeric_limits<S>::quiet_NaN(), S(1)));
}

TEMPLATE_TEST_CASE("Non-finite measurements and inputs are held out of the state", "[observe][luenberger][faults]",
                   float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  for (double d : {n0, 0.0}) {
    const auto sys = thesis_plant<S>(d);
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      INFO("d = " << d << ", " << to_string(form) << " form");
      auto obs = LuenbergerObserver<S, 2, form>::make(sys, gain_for(sys, {0.8, 0.8}, form)).value();
      auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(10), S(-5))).value();
      CHECK(obs.faults() == Fault::none);
      double err = 0;
      for (int k = 0; k < 700; ++k) {
        const S u = S(eq37(k));
        const Vec<S, 2> x = plant.state();
        const S y = plant.step(u);
        const bool bad_y = k >= 100 && k < 105, bad_u = k == 200 || k == 201;
        const S y_in = bad_y ? (k == 102 ? -inf : nan) : y;
        const S u_in = bad_u ? (k == 200 ? inf : nan) : u;

        auto model_only = obs;
        model_only.predict(u_in);  // what a sample without a measurement gives
        const Vec<S, 2> before = obs.prediction();
        obs.correct(y_in);
        CHECK(has(obs.faults(), Fault::non_finite_input) == bad_y);
        obs.predict(u_in);
        CHECK(has(obs.faults(), Fault::non_finite_input) == (bad_y || bad_u));
        REQUIRE(is_finite(obs.estimate()));
        REQUIRE(is_finite(obs.prediction()));
        if (bad_y) {
          CHECK(obs.prediction() == model_only.prediction());
          CHECK(obs.estimate() == model_only.estimate());
          CHECK(obs.innovation() == S(0));
        }
        if (bad_u) CHECK(obs.prediction() == before);  // held
        const Vec<S, 2> truth = form == ObserverForm::predictor ? plant.state() : x;
        err = (dbl<S>(truth) - dbl<S>(obs.estimate())).norm();
        if (k == 199) CHECK(err < 1e-2);
      }
      CHECK(obs.faults() == Fault::none);  // recovered
      CHECK(err < 1e-2);
    });
  }
  SECTION("reset with a non-finite state") {
    const auto sys = thesis_plant<S>();
    auto obs = LuenbergerObserver<S, 2>::make(sys, gain_for(sys, {0.8, 0.8}, ObserverForm::predictor)).value();
    obs.reset(Vec<S, 2>(nan, S(1)));
    CHECK(has(obs.faults(), Fault::non_finite_input));
    CHECK(obs.estimate() == Vec<S, 2>::Zero());
    obs.reset(Vec<S, 2>(S(1), S(2)));
    CHECK(obs.faults() == Fault::none);
    CHECK(obs.estimate() == Vec<S, 2>(S(1), S(2)));
    CHECK(obs.prediction() == Vec<S, 2>(S(1), S(2)));
  }
}

TEMPLATE_TEST_CASE("Gains whose error dynamics do not converge are refused", "[observe][luenberger][errors]", float,
                   double) {
  using S = TestType;
  const auto sys = thesis_plant<S>();
  const Eigen::Matrix2d A = thesis_A();
  const Eigen::RowVector2d C = thesis_C();

  SECTION("unstable gains, both forms") {
    const Vec<S, 2> bad(S(10), S(0));
    REQUIRE(spectral_radius2(A - dbl<S>(bad) * C) >= 1);
    REQUIRE(spectral_radius2(A - dbl<S>(bad) * (C * A)) >= 1);
    for_each_constant<ObserverForm::predictor, ObserverForm::current>([&](auto observer_form) {
      constexpr ObserverForm form = decltype(observer_form)::value;
      auto r = LuenbergerObserver<S, 2, form>::make(sys, bad);
      REQUIRE_FALSE(r.ok());
      CHECK(r.error().code == ErrorCode::unstable);
      CHECK_THAT(std::string(r.error().what()), Catch::Contains("spectral radius") && Catch::Contains(">= 1"));
      CHECK_THAT(std::string(r.error().what()),
                 Catch::Contains(form == ObserverForm::predictor ? "A - L C" : "A - M C A"));
    });
  }
  SECTION("a gain stable in one form may not be in the other") {
    // L for poles 0.2, 0.2 used as M: A − L C A.
    const Vec<S, 2> L = gain_for(sys, {0.2, 0.2}, ObserverForm::predictor);
    const double rho_cur = spectral_radius2(A - dbl<S>(L) * (C * A));
    auto r = LuenbergerObserver<S, 2, ObserverForm::current>::make(sys, L);
    CHECK(r.ok() == (rho_cur < 1));
    auto p = LuenbergerObserver<S, 2>::make(sys, L);
    REQUIRE(p.ok());
    // A double pole moves by about √(κ ε ‖L‖‖C‖) under rounding.
    CHECK(double(p->error_spectral_radius()) ==
          Approx(0.2).margin(5 * std::sqrt(200 * double(std::numeric_limits<S>::epsilon()))));
  }
  SECTION("non-finite gain") {
    auto r = LuenbergerObserver<S, 2>::make(sys, Vec<S, 2>(std::numeric_limits<S>::quiet_NaN(), S(0)));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::non_finite);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("gain"));
  }
  SECTION("set_gain is all or nothing") {
    const Vec<S, 2> good = gain_for(sys, {0.5, 0.6}, ObserverForm::predictor);
    auto obs = LuenbergerObserver<S, 2>::make(sys, good).value();
    auto plant = DiscretePlant<S, 2>::make(sys, Vec<S, 2>(S(1), S(1))).value();
    for (int k = 0; k < 10; ++k) {
      const S u = S(eq37(k));
      obs.step(u, plant.step(u));
    }
    const Vec<S, 2> est = obs.estimate();
    const S rho = obs.error_spectral_radius();
    auto st = obs.set_gain(Vec<S, 2>(S(10), S(0)));
    REQUIRE_FALSE(st.ok());
    CHECK(st.error().code == ErrorCode::unstable);
    CHECK(obs.gain() == good);
    CHECK(obs.estimate() == est);
    CHECK(obs.error_spectral_radius() == rho);
    const Vec<S, 2> other = gain_for(sys, {0.3, 0.3}, ObserverForm::predictor);
    REQUIRE(obs.set_gain(other).ok());
    CHECK(obs.gain() == other);
    CHECK(obs.estimate() == est);  // bumpless: the state is kept
  }
}

TEMPLATE_TEST_CASE("A one-state observer has error e(k) = (a - l c)^k e(0)", "[observe][luenberger]", float, double) {
  using S = TestType;
  // x(k+1) = 0.5 x + u, y = x: L = 0.3 gives a − l c = 0.2.
  const auto sys = DiscreteStateSpace<S, 1>::make(Mat<S, 1, 1>::Constant(S(0.5)), Mat<S, 1, 1>::Constant(S(1)),
                                                  Mat<S, 1, 1>::Constant(S(1)), Mat<S, 1, 1>::Zero(), S(0.01))
                       .value();
  auto obs = LuenbergerObserver<S, 1>::make(sys, Vec<S, 1>::Constant(S(0.3))).value();
  CHECK(double(obs.error_spectral_radius()) == Approx(0.2));
  auto plant = DiscretePlant<S, 1>::make(sys, Vec<S, 1>::Constant(S(1))).value();
  for (int k = 0; k < 12; ++k) {
    const S u = S(std::cos(0.3 * k));
    obs.step(u, plant.step(u));
    const double e = double(plant.state()(0) - obs.estimate()(0));
    CHECK(e == Approx(std::pow(0.2, k + 1)).margin(16 * std::numeric_limits<S>::epsilon() * (1 + std::abs(double(plant.state()(0))))));
  }
}
