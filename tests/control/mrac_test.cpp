// ModelReferenceAdaptiveController: a naive implementation of the header's equations (full
// histories, freeze windows written as index ranges) run on the same random inputs; the gains'
// convergence to the matching values computed by hand from the Diophantine identity on
// first-order plants (d = 1 and d = 2); the thesis's model at 4 kHz with one sample of loop delay
// tracking a 50 Hz, 20 µm sine to within the dead zone δ (the bound the header derives for d = 1),
// before and after the plant's gain drops by 30 %, against the fixed-gain controller whose error
// after the drop is predicted from the closed loop's transfer function; the same with bounded
// noise, to within δ + N̄; behind an exact hysteresis inverse, as on the linear model alone;
// 10⁶ samples of r = 0 with bounded noise (and a glitch per 4000 samples) during which the
// Lyapunov function V never rises and θ stays in its box; refused parameters; set_params; no
// heap in the step.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdint>
#include <deque>
#include <limits>
#include <numbers>
#include <random>
#include <type_traits>
#include <utility>
#include <vector>

#include "magctl/control/compensated.hpp"
#include "magctl/control/mrac.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/timing.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "support/check.hpp"
#include "support/counting_new.hpp"

namespace {

using magctl::Fault;
using magctl::has;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;
namespace mou = magctl::presets::mou2002;

template <class S, int NR, int NS, int MaxDelay = 4>
using Mrac = magctl::ModelReferenceAdaptiveController<S, NR, NS, MaxDelay>;

/// V = Σ (θ_i − θ*_i)² / w_i, in double.
template <class A, class B, class W>
double lyapunov(const A& theta, const B& star, const W& w) {
  double v = 0;
  for (std::size_t i = 0; i < theta.size(); ++i) {
    const double e = double(theta[i]) - double(star[i]);
    v += e * e / double(w[i]);
  }
  return v;
}

/// y(k + 1) = a y(k) + b u(k − d + 1): A = 1 − a q⁻¹, B = b, dead time d ≥ 1.
template <class S>
struct FirstOrderPlant {
  S a, b;
  int d;
  S y = 0;
  std::deque<S> line{};
  S step(S u) {
    line.push_back(u);
    if (static_cast<int>(line.size()) < d) return y;  // u(k − d + 1) not yet there: u = 0
    const S ud = line.front();
    line.pop_front();
    y = a * y + b * ud;
    return y;
  }
};

// ---------------------------------------------------------------------------------------------
// The naive implementation: the header's equations with whole histories.

template <class S>
struct NaiveMrac {
  int nr, ns, d;
  S a1, a2;
  std::vector<S> theta, theta0, lo, hi, w;
  S gamma, alpha, delta, sigma, ulo, uhi, ylo, yhi;
  std::vector<S> u, y, r_prev;  // u(j), y(j) as used (substituted), previews
  std::vector<bool> bad_y, clipped;
  S r_last = 0, u_last = 0;

  S at(const std::vector<S>& v, long j) const { return j < 0 ? S(0) : v[static_cast<std::size_t>(j)]; }
  std::vector<S> phi(long j) const {  // φ(j) = [u(j) … u(j−nr+1), y(j) … y(j−ns+1)]
    std::vector<S> p;
    for (int i = 0; i < nr; ++i) p.push_back(at(u, j - i));
    for (int i = 0; i < ns; ++i) p.push_back(at(y, j - i));
    return p;
  }
  S step(S r, S ym) {
    const long k = static_cast<long>(y.size());
    if (!(std::isfinite(r) && r >= ylo && r <= yhi)) r = r_last;
    const bool ok = std::isfinite(ym) && ym >= ylo && ym <= yhi;
    const std::vector<S> pd = phi(k - d);  // u(j < 0) = y(j < 0) = 0
    S pred = 0;
    for (std::size_t i = 0; i < pd.size(); ++i) pred += theta[i] * pd[i];
    const S yk = ok ? ym : std::clamp(pred - a1 * at(y, k - 1) - a2 * at(y, k - 2), ylo, yhi);
    y.push_back(yk);
    bad_y.push_back(!ok);
    const S eps = (yk + a1 * at(y, k - 1) + a2 * at(y, k - 2)) - pred;
    const long window = std::max(2, d + std::max(nr, ns) - 1) + 1;
    bool frozen = k < window;
    for (long j = std::max(0L, k - window + 1); j <= k; ++j) frozen = frozen || bad_y[static_cast<std::size_t>(j)];
    for (long j = std::max(0L, k - d - nr + 1); j <= k - 1; ++j) frozen = frozen || clipped[static_cast<std::size_t>(j)];
    if (!frozen && std::abs(eps) > delta && gamma > 0) {
      S n2 = alpha;
      for (std::size_t i = 0; i < pd.size(); ++i) n2 += w[i] * pd[i] * pd[i];
      for (std::size_t i = 0; i < pd.size(); ++i)
        theta[i] = std::clamp(theta[i] + gamma * eps / n2 * w[i] * pd[i] - sigma * (theta[i] - theta0[i]), lo[i], hi[i]);
    }
    // θᵀ [u(k), u(k−1) …, y(k) …] = Bm r(k + d)
    S rest = 0;
    for (int i = 1; i < nr; ++i) rest += theta[static_cast<std::size_t>(i)] * at(u, k - i);
    for (int j = 0; j < ns; ++j) rest += theta[static_cast<std::size_t>(nr + j)] * at(y, k - j);
    const S v = ((S(1) + a1 + a2) * r - rest) / theta[0];
    const S uk = std::clamp(v, ulo, uhi);
    u.push_back(uk);
    clipped.push_back(uk != v);
    r_last = r;
    u_last = uk;
    return uk;
  }
};

template <class S, int NR, int NS>
typename Mrac<S, NR, NS>::Params random_params(std::mt19937& g) {
  std::uniform_real_distribution<double> un(-1, 1);
  typename Mrac<S, NR, NS>::Params p;
  p.delay = 1 + static_cast<int>(g() % 3);
  p.model_a = {S(-0.6 + 0.2 * un(g)), S(0.05 * un(g))};
  // A box that keeps the command recursion R(q⁻¹) u = … stable (|r1| + |r2| < r0) and the
  // command mostly inside its limits, so that updates, dead zone and clips all occur.
  for (std::size_t i = 0; i < p.size; ++i) {
    const S half = i < NR ? S(0.3) : S(0.5);
    p.theta_min[i] = -half;
    p.theta_max[i] = half;
    p.theta0[i] = S(0.2 * un(g));
    p.weights[i] = S(0.5 + 0.4 * un(g));
  }
  p.theta_min[0] = S(0.8);
  p.theta_max[0] = S(2);
  p.theta0[0] = S(1);
  p.gain = S(0.8);
  p.normalisation = S(0.5);
  p.dead_zone = S(0.02);
  p.leakage = S(0.01);
  p.limits = {S(-1.5), S(1.5)};
  p.measurement_range = {S(-10), S(10)};
  return p;
}

// ---------------------------------------------------------------------------------------------
// The thesis's model (model/presets/mou2002.hpp, delay-free reading, 4 kHz) stepped after the
// command: u = c.step(r, y); y = plant.step(g u) — one sample of loop delay, nk = d = 1.

constexpr double fs = 4000;
constexpr double amplitude = 20;
constexpr double f0 = 50;
double sine(long k) { return amplitude * std::sin(2 * std::numbers::pi * f0 * double(k) / fs); }

// θ* from the Diophantine identity with Am = 1, d = 1 (F = 1): R = B, S = q(1 − A) =
// [1.2872, −0.29768]. A = 1 − 1.2872 q⁻¹ + 0.29768 q⁻², B = 7.56088 − 7.5816 q⁻¹ + 0.2708 q⁻².
constexpr std::array<double, 5> thesis_star = {7.56088, -7.5816, 0.2708, 1.2872, -0.29768};

template <class S>
typename Mrac<S, 3, 2>::Params thesis_params() {
  typename Mrac<S, 3, 2>::Params p;
  p.delay = 1;
  p.model_a = {S(0), S(0)};  // one-step reference model: ym = r
  p.theta0 = {S(5), S(-5), S(0), S(1), S(0)};  // a rough guess, 34 % low on B
  p.theta_min = {S(2), S(-20), S(-2), S(0), S(-2)};
  p.theta_max = {S(20), S(0), S(2), S(3), S(2)};
  // Γ scales the regressor: commands ≈ 2 V, measurements ≈ 20 µm.
  p.weights = {S(0.25), S(0.25), S(0.25), S(0.0025), S(0.0025)};
  p.gain = S(1);
  p.normalisation = S(1);
  p.dead_zone = S(0.05);  // µm
  p.limits = mou::command_limits<S>();
  p.measurement_range = {S(-100), S(100)};
  return p;
}

}  // namespace

TEMPLATE_TEST_CASE("Mrac: models Controller; step is noexcept", "[mrac]", float, double) {
  using C = Mrac<TestType, 3, 2>;
  STATIC_REQUIRE(magctl::Controller<C>);
  STATIC_REQUIRE(noexcept(std::declval<C&>().step(TestType(0), TestType(0))));
}

TEMPLATE_TEST_CASE("Mrac: every sample equals the naive implementation of the equations", "[mrac]", float, double) {
  using S = TestType;
  std::mt19937 g(7);
  for (int trial = 0; trial < 6; ++trial) {
    auto p = random_params<S, 3, 2>(g);
    auto c = made(Mrac<S, 3, 2>::make(p));
    NaiveMrac<S> n{3, 2, p.delay, p.model_a[0], p.model_a[1], {}, {}, {}, {}, {}, p.gain, p.normalisation, p.dead_zone,
                   p.leakage, p.limits.lo, p.limits.hi, p.measurement_range.lo, p.measurement_range.hi, {}, {}, {}, {}, {}};
    for (std::size_t i = 0; i < p.size; ++i) {
      n.theta.push_back(p.theta0[i]);
      n.theta0.push_back(p.theta0[i]);
      n.lo.push_back(p.theta_min[i]);
      n.hi.push_back(p.theta_max[i]);
      n.w.push_back(p.weights[i]);
    }
    std::uniform_real_distribution<double> un(-1, 1);
    int updates = 0, clips = 0;
    const int n_samples = 600;
    for (int k = 0; k < n_samples; ++k) {
      S r = S(un(g)), y = S(un(g));
      if (k % 61 == 30) r = S(8);  // a step the limits clip
      if (k % 97 == 50) y = S(1e8);
      if (k % 131 == 70) y = std::numeric_limits<S>::quiet_NaN();
      if (k % 173 == 90) r = std::numeric_limits<S>::infinity();
      const auto before = c.theta();
      const S u = c.step(r, y);
      const S u_naive = n.step(r, y);
      REQUIRE(u == Approx(u_naive).epsilon(tol<S>(1e-9, 2e-3)).margin(tol<S>(1e-9, 2e-3)));
      for (std::size_t i = 0; i < p.size; ++i)
        REQUIRE(c.theta()[i] == Approx(n.theta[i]).epsilon(tol<S>(1e-9, 2e-3)).margin(tol<S>(1e-9, 2e-3)));
      updates += c.theta() != before;
      clips += has(c.faults(), Fault::saturated);
    }
    // The inputs exercised adaptation, the dead zone and the clip freeze.
    INFO("updates " << updates << ", clipped samples " << clips);
    CHECK(updates > n_samples / 4);
    CHECK(clips > 0);
  }
}

TEMPLATE_TEST_CASE("Mrac: on a first-order plant the gains converge to the matching values", "[mrac]", float, double) {
  using S = TestType;
  // y(k + 1) = 0.9 y(k) + 0.5 u(k − d + 1), Am = 1 − 0.5 q⁻¹ (p = 0.5, Bm = 0.5).
  //  d = 1: Am = A + q⁻¹ G  →  G = 0.9 − 0.5 = 0.4, R = B:  θ* = [0.5, 0.4].
  //  d = 2: Am = A (1 + f1 q⁻¹) + q⁻² G  →  f1 = 0.9 − 0.5 = 0.4, G = 0.9 · 0.4 = 0.36,
  //         R = B F = 0.5 + 0.2 q⁻¹:  θ* = [0.5, 0.2, 0.36].
  const auto square = [](long k) { return ((k / 20) % 2 == 0 ? 1.0 : -1.0) + 0.3 * std::sin(0.05 * double(k)); };
  SECTION("d = 1") {
    typename Mrac<S, 1, 1>::Params p;
    p.delay = 1;
    p.model_a = {S(-0.5), S(0)};
    p.theta0 = {S(1.5), S(0)};
    p.theta_min = {S(0.05), S(-2)};
    p.theta_max = {S(5), S(2)};
    p.limits = {S(-100), S(100)};
    auto c = made(Mrac<S, 1, 1>::make(p));
    FirstOrderPlant<S> plant{S(0.9), S(0.5), 1};
    const std::array<double, 2> star = {0.5, 0.4};
    const int preview = magctl::required_preview(c.horizon(), 0);
    CHECK(preview == 1);
    S y = 0;
    double v_prev = lyapunov(c.theta(), star, p.weights);
    for (long k = 0; k < 20000; ++k) {
      y = plant.step(c.step(S(square(k + preview)), y));
      const double v = lyapunov(c.theta(), star, p.weights);
      REQUIRE(v <= v_prev * (1 + tol<S>(1e-12, 1e-5)) + tol<S>(1e-15, 1e-9));  // σ = δ = 0, no noise
      v_prev = v;
    }
    INFO("d = 1: theta " << c.theta()[0] << ", " << c.theta()[1]);
    CHECK(c.theta()[0] == Approx(0.5).margin(tol<S>(1e-8, 1e-4)));
    CHECK(c.theta()[1] == Approx(0.4).margin(tol<S>(1e-8, 1e-4)));
  }
  SECTION("d = 2") {
    typename Mrac<S, 2, 1>::Params p;
    p.delay = 2;
    p.model_a = {S(-0.5), S(0)};
    p.theta0 = {S(1.5), S(0), S(0)};
    p.theta_min = {S(0.05), S(-2), S(-2)};
    p.theta_max = {S(5), S(2), S(2)};
    p.limits = {S(-100), S(100)};
    auto c = made(Mrac<S, 2, 1>::make(p));
    FirstOrderPlant<S> plant{S(0.9), S(0.5), 2};
    const int preview = magctl::required_preview(c.horizon(), 0);
    CHECK(preview == 2);
    S y = 0;
    double worst_late = 0, model_late = 0;
    for (long k = 0; k < 40000; ++k) {
      const S u = c.step(S(square(k + preview)), y);
      if (k >= 39000) {
        worst_late = std::max(worst_late, std::abs(double(y) - double(c.state().model_output)));
        model_late = std::max(model_late, std::abs(double(c.state().model_output)));
      }
      y = plant.step(u);
    }
    INFO("d = 2: theta " << c.theta()[0] << ", " << c.theta()[1] << ", " << c.theta()[2] << "; max |y - ym| late "
                         << worst_late);
    CHECK(c.theta()[0] == Approx(0.5).margin(tol<S>(1e-6, 1e-3)));
    CHECK(c.theta()[1] == Approx(0.2).margin(tol<S>(1e-6, 1e-3)));
    CHECK(c.theta()[2] == Approx(0.36).margin(tol<S>(1e-6, 1e-3)));
    // The output follows the reference model (ym is aligned with y; it is not a flat line).
    CHECK(model_late > 0.9);
    CHECK(worst_late < tol<S>(1e-6, 2e-3));
  }
}

namespace {

struct ThesisRun {
  double worst_before = 0;      // max |r − y| over the last 0.5 s before the drop
  double worst_after_drop = 0;  // max |r − y| over the first 0.1 s after it
  double worst_end = 0;         // max |r − y| over the last 0.5 s
  double amp_end = 0;           // 50 Hz amplitude of r − y over the last 10 periods
  double rms_end = 0;
  long updates_before = 0;      // adapting samples before the drop
  double max_n2 = 0;            // max α + φᵀΓφ seen before the drop
  double v0 = 0;
  long last_out_before = -1, last_out_after = -1;  // the last sample with |r − y| > δ before / after the drop
  bool v_monotone_before = true;
  bool clipped = false;
  std::array<double, 5> theta_before{}, theta_end{};
};

template <class S>
ThesisRun run_thesis(const typename Mrac<S, 3, 2>::Params& p, long drop_at, long n) {
  auto c = made(Mrac<S, 3, 2>::make(p));
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  const int preview = magctl::required_preview(c.horizon(), 0);
  ThesisRun out;
  out.v0 = lyapunov(p.theta0, thesis_star, p.weights);
  double v_prev = out.v0;
  double sa = 0, ca = 0, e2 = 0;
  S y = plant.output();
  std::array<double, 5> phi{};  // φ(k − 1) for the normalisation: [u(k−1), u(k−2), u(k−3), y(k−1), y(k−2)]
  for (long k = 0; k < n; ++k) {
    const double e = sine(k) - double(y);
    if (k < drop_at && k >= drop_at - 2000) out.worst_before = std::max(out.worst_before, std::abs(e));
    if (std::abs(e) > double(p.dead_zone) + 1e-6) (k < drop_at ? out.last_out_before : out.last_out_after) = k;
    if (k >= drop_at && k < drop_at + 400) out.worst_after_drop = std::max(out.worst_after_drop, std::abs(e));
    if (k >= n - 2000) out.worst_end = std::max(out.worst_end, std::abs(e));
    if (k >= n - 800) {
      const double w = 2 * std::numbers::pi * f0 * double(k) / fs;
      sa += e * std::sin(w);
      ca += e * std::cos(w);
      e2 += e * e;
    }
    double n2 = double(p.normalisation);
    for (std::size_t i = 0; i < 5; ++i) n2 += double(p.weights[i]) * phi[i] * phi[i];
    const auto before = c.theta();
    const S u = c.step(S(sine(k + preview)), y);
    out.clipped = out.clipped || has(c.faults(), Fault::saturated);
    if (k < drop_at) {
      if (c.theta() != before) {
        ++out.updates_before;
        out.max_n2 = std::max(out.max_n2, n2);
      }
      const double v = lyapunov(c.theta(), thesis_star, p.weights);
      if (v > v_prev * (1 + double(tol<S>(1e-12, 1e-5))) + double(tol<S>(1e-14, 1e-9))) out.v_monotone_before = false;
      v_prev = v;
    }
    if (k == drop_at - 1)
      for (std::size_t i = 0; i < 5; ++i) out.theta_before[i] = double(c.theta()[i]);
    phi = {double(u), phi[0], phi[1], double(y), phi[3]};
    const S g = k + 1 >= drop_at ? S(0.7) : S(1);  // the actuator 30 % weaker from sample drop_at on
    y = plant.step(g * u);
  }
  for (std::size_t i = 0; i < 5; ++i) out.theta_end[i] = double(c.theta()[i]);
  out.amp_end = 2.0 / 800 * std::hypot(sa, ca);
  out.rms_end = std::sqrt(e2 / 800);
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("Mrac: the thesis's model tracks 50 Hz, 20 um to within the dead zone, also after a 30 % gain drop",
                   "[mrac]", float, double) {
  using S = TestType;
  const auto p = thesis_params<S>();
  const double delta = double(p.dead_zone);
  const long drop = 8000, n = 16000;  // 2 s nominal, 2 s with the gain 0.7
  const ThesisRun a = run_thesis<S>(p, drop, n);

  // Bound (header, d = 1, one-step model): while unclipped, r(k) − y(k) = −ε(k), and a noise-free
  // run has finitely many adapting samples, after which |ε| ≤ δ. So |r − y| ≤ δ in steady state.
  const double round = tol<S>(1e-9, 2e-4);
  CHECK_FALSE(a.clipped);
  CHECK(a.worst_before <= delta + round);
  CHECK(a.worst_end <= delta + round);
  CHECK(a.worst_after_drop > 4 * delta);  // the drop did disturb the loop; the adaptation restored it
  CHECK(a.v_monotone_before);             // V = |θ − θ*|²_Γ⁻¹ never rose (σ = 0, no noise)
  // The count bound: updates ≤ V(0) max(α + φᵀΓφ) / (γ (2 − γ) δ²).
  const double gam = double(p.gain);
  CHECK(double(a.updates_before) <= a.v0 * a.max_n2 / (gam * (2 - gam) * delta * delta));
  CHECK(a.updates_before > 10);

  // The fixed-gain baseline: γ = 0 with θ0 = θ*, exact for the nominal plant. After the drop its
  // loop is (A + 0.7 q⁻¹ S) y = 0.7 r with A + q⁻¹ S = 1, i.e. D = 1 − 0.3 q⁻¹ S(q⁻¹), and
  // e = (1 − 0.7/D(e^{jω})) r.
  auto fixed = p;
  fixed.gain = S(0);
  for (std::size_t i = 0; i < 5; ++i) fixed.theta0[i] = S(thesis_star[i]);
  const ThesisRun b = run_thesis<S>(fixed, drop, n);
  const double w = 2 * std::numbers::pi * f0 / fs;
  const std::complex<double> z1 = std::polar(1.0, -w);
  const std::complex<double> dz = 1.0 - 0.3 * (1.2872 * z1 - 0.29768 * z1 * z1);
  const double predicted = amplitude * std::abs(1.0 - 0.7 / dz);
  CHECK(b.worst_before < tol<S>(1e-6, 2e-3));            // exact before the drop
  CHECK(b.amp_end == Approx(predicted).epsilon(0.01));   // ≈ 0.473 µm after it
  CHECK(b.amp_end > 5 * a.worst_end);                    // the adaptive loop does better
  // The adaptation moved r0 down with the gain (r0 ∝ b0 in every matching θ).
  CHECK(a.theta_end[0] < a.theta_before[0]);

  INFO("adaptive: worst |e| before drop " << a.worst_before << ", first 0.1 s after " << a.worst_after_drop
                                          << ", last 0.5 s " << a.worst_end << ", rms " << a.rms_end
                                          << "; last |e| > delta at sample " << a.last_out_before << " and "
                                          << a.last_out_after << "; updates " << a.updates_before << " (bound "
                                          << a.v0 * a.max_n2 / (gam * (2 - gam) * delta * delta) << ")");
  INFO("fixed: amplitude after drop " << b.amp_end << " (predicted " << predicted << ")");
  INFO("theta before drop " << a.theta_before[0] << " " << a.theta_before[1] << " " << a.theta_before[2] << " "
                            << a.theta_before[3] << " " << a.theta_before[4] << "; end " << a.theta_end[0] << " "
                            << a.theta_end[1] << " " << a.theta_end[2] << " " << a.theta_end[3] << " "
                            << a.theta_end[4]);
  CHECK(true);
}

namespace {

struct NoiseRun {
  bool in_box = true;
  bool v_monotone = true;
  bool output_ok = true;
  long flagged = 0, glitches = 0, updates = 0, late_updates = 0;
  double v_start = 0, v_max = 0, drift = 0, late_drift = 0, max_component = 0;
};

/// 10⁶ samples of r = 0 with |n| ≤ 0.01 µm on y and, if `glitch`, one of 1e8, NaN, +inf in place
/// of y every 4000 samples. `converge_first`: 1 s of the sine (noise-free) first, so that θ
/// starts where tracking left it; otherwise θ starts at θ0. "late": from sample 4000 on, after
/// the transient of the reference's change.
template <class S>
NoiseRun run_noise(const typename Mrac<S, 3, 2>::Params& p, bool glitch, bool converge_first, long n = 1000000) {
  auto c = made(Mrac<S, 3, 2>::make(p));
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  std::mt19937_64 g(2024);
  std::uniform_real_distribution<double> noise(-0.01, 0.01);
  S y = plant.output();
  if (converge_first)
    for (long k = 0; k < 4000; ++k) y = plant.step(c.step(S(sine(k + 1)), y));
  NoiseRun out;
  const auto start = c.theta();
  auto late = start;
  const long updates0 = c.state().updates;
  long updates_late0 = updates0;
  out.v_start = lyapunov(start, thesis_star, p.weights);
  double v_prev = out.v_start;
  out.v_max = out.v_start;
  const S bad[3] = {S(1e8), std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity()};
  for (long k = 0; k < n; ++k) {
    if (k == 4000) {
      late = c.theta();
      updates_late0 = c.state().updates;
    }
    S ym = y + S(noise(g));
    const bool is_glitch = glitch && k % 4000 == 1999;
    if (is_glitch) ym = bad[(k / 4000) % 3];
    const S u = c.step(S(0), ym);
    if (is_glitch) {
      ++out.glitches;
      out.flagged += has(c.faults(), Fault::out_of_range) || has(c.faults(), Fault::non_finite_input);
    }
    if (!(std::isfinite(u) && u >= p.limits.lo && u <= p.limits.hi)) out.output_ok = false;
    const auto& th = c.theta();
    for (std::size_t i = 0; i < 5; ++i)
      if (!(th[i] >= p.theta_min[i] && th[i] <= p.theta_max[i])) out.in_box = false;
    const double v = lyapunov(th, thesis_star, p.weights);
    if (v > v_prev * (1 + double(tol<S>(1e-12, 1e-5))) + double(tol<S>(1e-14, 1e-9))) out.v_monotone = false;
    out.v_max = std::max(out.v_max, v);
    v_prev = v;
    y = plant.step(u);
  }
  out.updates = c.state().updates - updates0;
  out.late_updates = c.state().updates - updates_late0;
  out.drift = std::sqrt(lyapunov(c.theta(), start, p.weights));  // |θ(n) − θ(0)| in the Γ⁻¹ norm
  out.late_drift = std::sqrt(lyapunov(c.theta(), late, p.weights));
  for (std::size_t i = 0; i < 5; ++i)
    out.max_component = std::max(out.max_component, std::abs(double(c.theta()[i]) - double(start[i])));
  return out;
}

}  // namespace

TEMPLATE_TEST_CASE("Mrac: 10^6 samples of r = 0 with bounded noise: theta stays in its box and does not drift",
                   "[mrac]", float, double) {
  using S = TestType;
  auto p = thesis_params<S>();
  // Regression Am y(k) = θ*ᵀφ(k − 1) + w(k), w = n(k) − S*(q⁻¹) n(k − 1):
  // |w| ≤ w̄ = (1 + 1.2872 + 0.29768) · 0.01 = 0.0258488 µm. V cannot rise when δ ≥ 2 w̄/(2 − γ);
  // at θ = θ*, ε = w, so with δ > w̄ no sample adapts at all.
  const double wbar = (1 + 1.2872 + 0.29768) * 0.01;
  p.dead_zone = S(1.02 * 2 * wbar / (2 - double(p.gain)));  // 0.0527 µm
  SECTION("from the gains the sine left") {
    const NoiseRun a = run_noise<S>(p, false, true);
    CHECK(a.in_box);
    CHECK(a.output_ok);
    CHECK(a.v_monotone);
    CHECK(a.v_max <= a.v_start * (1 + tol<S>(1e-9, 1e-4)));
    CHECK(a.drift <= 2 * std::sqrt(a.v_start));  // |θ − θ(0)| ≤ |θ − θ*| + |θ(0) − θ*|, V non-increasing
    INFO("from the sine's gains: drift " << a.drift << " (" << a.updates << " updates), after the first 4000 samples "
                                          << a.late_drift << " (" << a.late_updates << " updates); sqrt V(0) "
                                          << std::sqrt(a.v_start));
    CHECK(a.late_updates == 0);
  }
  SECTION("from theta*, with a glitch (1e8, NaN, inf) every 4000 samples") {
    for (std::size_t i = 0; i < 5; ++i) p.theta0[i] = S(thesis_star[i]);
    const NoiseRun a = run_noise<S>(p, true, false);
    CHECK(a.glitches == 250);
    CHECK(a.flagged == a.glitches);
    CHECK(a.in_box);
    CHECK(a.output_ok);
    CHECK(a.updates == 0);
    CHECK(a.drift == 0);
  }
  SECTION("from theta*: without the dead zone the noise moves theta (for comparison)") {
    for (std::size_t i = 0; i < 5; ++i) p.theta0[i] = S(thesis_star[i]);
    p.dead_zone = S(0);
    const NoiseRun a = run_noise<S>(p, false, false);
    CHECK(a.in_box);  // the projection still holds it
    CHECK(a.updates > 900000);
    INFO("no dead zone, from theta*: drift " << a.drift << ", max sqrt V " << std::sqrt(a.v_max) << ", largest |dtheta_i| "
                                             << a.max_component);
    CHECK(a.drift > 0.1);
  }
}

namespace {

// Al Janaideh's example Prandtl–Ishlinskii hysteresis (IEEE CSM 2023), weights × 5: 41 µm at 4 V.
template <class S>
magctl::sim::PrandtlIshlinskiiParams<S, 8> hysteresis() {
  const double r[] = {0, 0.45, 0.9, 1.35, 1.8, 2.25, 2.7};
  const double w[] = {0.72, 0.6, 0.48, 0.36, 0.24, 0.12, 0.012};
  magctl::sim::PrandtlIshlinskiiParams<S, 8> out{};
  out.operators = 7;
  for (std::size_t j = 0; j < 7; ++j) {
    out.thresholds[j] = S(r[j]);
    out.weights[j] = S(5 * w[j]);
  }
  return out;
}

/// y = L(H(u)/g): the hysteresis H (V → µm) scaled by 1/g into the thesis's linear model L.
template <class S>
struct HystereticThesisPlant {
  magctl::sim::PrandtlIshlinskii<S, 8> h;
  magctl::DiscretePlant<S, 2> linear;
  S g;
  S step(S u) { return linear.step(h.step(u) / g); }
  [[nodiscard]] S output() const { return linear.output(); }
};

/// u = c.step(r(k + h), y); y = plant.step(u), 3 s of the 50 Hz, 20 µm sine: outputs seen.
template <class C, class P>
std::vector<double> track(C& c, P& plant, long n = 12000) {
  using S = typename C::scalar_type;
  std::vector<double> ys;
  S y = plant.output();
  const int preview = magctl::required_preview(c.horizon(), 0);
  for (long k = 0; k < n; ++k) {
    ys.push_back(double(y));
    y = plant.step(c.step(S(sine(k + preview)), y));
  }
  return ys;
}

}  // namespace

TEMPLATE_TEST_CASE("Mrac: with bounded measurement noise the sine is tracked to within delta + the noise bound",
                   "[mrac]", float, double) {
  // With |n| ≤ N̄ and δ = c · 2w̄/(2 − γ), c > 1, each adapting sample lowers V by at least
  // γ(2 − γ)(1 − 1/c) δ²/(α + φᵀΓφ): finitely many adapt. For d = 1, Am = 1 the identity
  // ε(k) = y_meas(k) − r(k) holds with the measured y, so after the last update
  // |r − y_meas| ≤ δ and |r − y| ≤ δ + N̄ for the plant's true output.
  using S = TestType;
  auto p = thesis_params<S>();
  const double nbar = 0.01, c = 1.02, wbar = (1 + 1.2872 + 0.29768) * nbar;
  const double delta = c * 2 * wbar / (2 - double(p.gain));
  p.dead_zone = S(delta);
  auto mrac = made(Mrac<S, 3, 2>::make(p));
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  std::mt19937_64 g(99);
  std::uniform_real_distribution<double> noise(-nbar, nbar);
  S y = plant.output();
  double worst = 0, n2max = 0;
  long last_update = -1;
  std::array<double, 5> phi{};
  const long n = 40000;  // 10 s
  for (long k = 0; k < n; ++k) {
    if (k >= n - 4000) worst = std::max(worst, std::abs(sine(k) - double(y)));
    const S ym = y + S(noise(g));
    double n2 = double(p.normalisation);
    for (std::size_t i = 0; i < 5; ++i) n2 += double(p.weights[i]) * phi[i] * phi[i];
    const long before = mrac.state().updates;
    const S u = mrac.step(S(sine(k + 1)), ym);
    if (mrac.state().updates != before) {
      last_update = k;
      n2max = std::max(n2max, n2);
    }
    phi = {double(u), phi[0], phi[1], double(ym), phi[3]};
    y = plant.step(u);
  }
  const double gam = double(p.gain);
  const double bound = lyapunov(p.theta0, thesis_star, p.weights) * n2max / (gam * (2 - gam) * (1 - 1 / c) * delta * delta);
  INFO("noisy tracking: " << mrac.state().updates << " updates (bound " << bound << "), the last at sample "
                          << last_update << "; max |r - y| over the last 1 s " << worst << " um (bound "
                          << delta + nbar << ")");
  CHECK(double(mrac.state().updates) <= bound);
  CHECK(last_update < n - 4000);
  CHECK(worst <= delta + nbar + tol<S>(1e-9, 2e-4));
}

TEMPLATE_TEST_CASE("Mrac behind a hysteresis inverse (InverseCompensated) adapts as on the linear model alone",
                   "[mrac]", float, double) {
  // Nealis & Smith's arrangement: the adaptive law in front of an inverse of the hysteresis.
  // With the exact inverse, u = H⁻¹(g v) gives H(u)/g = v: the loop the MRAC sees is the
  // linear model's, sample for sample up to rounding (the oracle: the MRAC on L alone).
  using S = TestType;
  const S g = S(7.56);
  const auto p = thesis_params<S>();
  auto on_linear = made(Mrac<S, 3, 2>::make(p));
  auto linear = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  const auto y_linear = track(on_linear, linear);

  auto comp = made(magctl::make_inverse_compensated(made(Mrac<S, 3, 2>::make(p)),
                                                    made(magctl::sim::PrandtlIshlinskiiInverse<S, 8>::make(hysteresis<S>())), g));
  STATIC_REQUIRE(magctl::Controller<decltype(comp)>);
  HystereticThesisPlant<S> plant{made(magctl::sim::PrandtlIshlinskii<S, 8>::make(hysteresis<S>())),
                                 made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>())), g};
  const auto y_comp = track(comp, plant);

  auto plain = made(Mrac<S, 3, 2>::make(p));
  HystereticThesisPlant<S> plant2{made(magctl::sim::PrandtlIshlinskii<S, 8>::make(hysteresis<S>())),
                                  made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>())), g};
  const auto y_plain = track(plain, plant2);

  double d = 0, e_lin = 0, e_comp = 0, e_plain = 0;
  for (long k = 0; k < 12000; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    d = std::max(d, std::abs(y_comp[i] - y_linear[i]));
    if (k >= 10000) {
      e_lin = std::max(e_lin, std::abs(sine(k) - y_linear[i]));
      e_comp = std::max(e_comp, std::abs(sine(k) - y_comp[i]));
      e_plain = std::max(e_plain, std::abs(sine(k) - y_plain[i]));
    }
  }
  INFO("max |y_comp - y_linear| " << d << " um; max |e| over the last 0.5 s: linear " << e_lin << ", compensated "
                                  << e_comp << ", no inverse " << e_plain << " um");
  CHECK(d <= tol<S>(1e-6, 0.05));
  CHECK(e_comp <= double(p.dead_zone) + tol<S>(1e-6, 2e-3));
  CHECK(e_plain > e_comp);
}

TEMPLATE_TEST_CASE("Mrac: an invalid measurement or a clipped output freezes the adaptation", "[mrac]", float, double) {
  using S = TestType;
  auto p = thesis_params<S>();
  p.dead_zone = S(0);
  auto c = made(Mrac<S, 3, 2>::make(p));
  CHECK(c.freeze_window() == std::max(2, 1 + 3 - 1) + 1);  // W = 4
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  S y = plant.output();
  for (long k = 0; k < 200; ++k) y = plant.step(c.step(S(sine(k + 1)), y));
  const auto theta = c.theta();
  const S u = c.step(S(sine(201)), S(1e8));
  CHECK(has(c.faults(), Fault::out_of_range));
  CHECK(std::isfinite(u));
  CHECK(c.theta() == theta);
  CHECK(c.state().hold == c.freeze_window() - 1);
  (void)c.step(S(sine(202)), std::numeric_limits<S>::quiet_NaN());
  CHECK(has(c.faults(), Fault::non_finite_input));
  CHECK(c.theta() == theta);
  // A reference the sensor cannot reach is replaced by the last one.
  (void)c.step(S(1e6), S(0));
  CHECK(has(c.faults(), Fault::out_of_range));
  CHECK(c.state().reference == S(sine(202)));
  // A clipped output: frozen for d + NR − 1 = 3 samples after it.
  auto q = thesis_params<S>();
  q.dead_zone = S(0);
  q.limits = {S(-0.5), S(0.5)};
  auto d = made(Mrac<S, 3, 2>::make(q));
  for (int k = 0; k < 10; ++k) (void)d.step(S(0.01 * k), S(0));
  (void)d.step(S(50), S(0));
  CHECK(has(d.faults(), Fault::saturated));
  CHECK(d.output() == S(0.5));
  const auto held = d.theta();
  for (int k = 0; k < 3; ++k) {
    CHECK(d.state().hold > 0);
    (void)d.step(S(0), S(1));  // would adapt (|ε| > 0)
    CHECK(d.theta() == held);
  }
}

TEMPLATE_TEST_CASE("Mrac: reset returns to the initial state", "[mrac]", float, double) {
  using S = TestType;
  auto c = made(Mrac<S, 3, 2>::make(thesis_params<S>()));
  std::vector<S> first;
  for (int k = 0; k < 300; ++k) first.push_back(c.step(S(sine(k + 1)), S(0.5 * sine(k))));
  c.reset();
  CHECK(c.theta() == thesis_params<S>().theta0);
  for (int k = 0; k < 300; ++k) REQUIRE(c.step(S(sine(k + 1)), S(0.5 * sine(k))) == first[static_cast<std::size_t>(k)]);
}

TEMPLATE_TEST_CASE("Mrac: set_params is all or nothing and keeps the learned gains inside the new box", "[mrac]",
                   float, double) {
  using S = TestType;
  auto p = thesis_params<S>();
  auto c = made(Mrac<S, 3, 2>::make(p));
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  S y = plant.output();
  for (long k = 0; k < 2000; ++k) y = plant.step(c.step(S(sine(k + 1)), y));
  const auto learned = c.theta();
  auto bad = p;
  bad.gain = S(3);
  const auto st = c.set_params(bad);
  REQUIRE_FALSE(st.ok());
  CHECK(mentions(st.error(), "gain"));
  CHECK(c.theta() == learned);
  CHECK(c.params().gain == p.gain);
  auto narrow = p;
  narrow.theta_max[0] = S(5.5);  // below the learned r0 (≈ 5.7)
  REQUIRE(learned[0] > S(5.5));
  REQUIRE(c.set_params(narrow).ok());
  CHECK(c.theta()[0] == S(5.5));
  for (std::size_t i = 1; i < 5; ++i) CHECK(c.theta()[i] == learned[i]);
  CHECK(c.state().hold == c.freeze_window());
  c.reset();
  CHECK(c.theta() == narrow.theta0);
}

TEST_CASE("Mrac: make refuses parameters that break their rules, naming them") {
  using C = Mrac<double, 3, 2>;
  const auto refused = [](C::Params p, const char* name) {
    auto r = C::make(p);
    REQUIRE_FALSE(r);
    INFO(r.error().what());
    CHECK(mentions(r.error(), name));
  };
  const auto good = thesis_params<double>();
  REQUIRE(C::make(good));
  auto p = good;
  p.delay = 0;
  refused(p, "delay");
  p = good;
  p.delay = 5;  // > MaxDelay = 4
  refused(p, "delay");
  p = good;
  p.model_a = {-2.1, 1.2};
  refused(p, "model_a");
  p = good;
  p.model_a = {-1.5, 0.4};  // |a1| = 1.5 ≥ 1 + a2: a pole at 1.1
  refused(p, "model_a");
  p = good;
  p.gain = 2;
  refused(p, "gain");
  p = good;
  p.gain = -0.1;
  refused(p, "gain");
  p = good;
  p.normalisation = 0;
  refused(p, "normalisation");
  p = good;
  p.dead_zone = std::numeric_limits<double>::quiet_NaN();
  refused(p, "dead_zone");
  p = good;
  p.leakage = 1;
  refused(p, "leakage");
  p = good;
  p.theta_min[2] = 3;  // > theta_max[2] = 2
  refused(p, "theta_min[2]");
  p = good;
  p.theta_max[4] = std::numeric_limits<double>::infinity();
  refused(p, "theta_max[4]");
  p = good;
  p.theta0[3] = 5;  // outside [0, 3]
  refused(p, "theta0[3]");
  p = good;
  p.theta_min[0] = -1;  // r0's interval contains 0
  p.theta0[0] = 1;
  refused(p, "theta_min[0]");
  p = good;
  p.weights[1] = 0;
  refused(p, "weights[1]");
  p = good;
  p.limits = {1, 1};
  refused(p, "limits");
  p = good;
  p.limits = {-std::numeric_limits<double>::infinity(), 4};
  refused(p, "limits");
  p = good;
  p.measurement_range = {5, -5};
  refused(p, "measurement_range");
}

TEMPLATE_TEST_CASE("Mrac: step allocates nothing", "[mrac]", float, double) {
  using S = TestType;
  auto c = made(Mrac<S, 3, 2>::make(thesis_params<S>()));
  auto plant = made(magctl::DiscretePlant<S, 2>::make(mou::delay_free_state_space<S>()));
  S y = plant.output();
  long n = 0;
  {
    magctl::test::CountingNew guard;
    for (long k = 0; k < 20000; ++k) {
      S ym = y;
      if (k % 500 == 7) ym = std::numeric_limits<S>::quiet_NaN();
      y = plant.step(c.step(S(sine(k + 1)), ym));
    }
    n = guard.count();
  }
  CHECK(n == 0);
  CHECK(c.state().updates > 0);
}
