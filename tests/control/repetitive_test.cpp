#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdlib>
#include <limits>
#include <new>
#include <numbers>
#include <random>
#include <type_traits>
#include <utility>
#include <vector>

#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/repetitive.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/model/analysis.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

// step(), set_period() and rephase() must not reach operator new (support/counting_new.hpp).
#include "support/counting_new.hpp"

using namespace magctl;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::tol;

namespace {

constexpr double pi = std::numbers::pi;

/// u = kp (r − y); raises `saturated` while `saturate` is set (a test double for the freeze).
template <class S>
struct Gain {
  using scalar_type = S;
  S kp = 0;
  bool saturate = false;
  Fault f = Fault::none;
  S last = 0;
  S step(S r, S y) noexcept {
    const S u = kp * (r - y);
    if (!std::isfinite(u)) {  // hold, as every magctl controller does
      f = Fault::non_finite_input;
      return last;
    }
    f = saturate ? Fault::saturated : Fault::none;
    return last = u;
  }
  [[nodiscard]] Fault faults() const noexcept { return f; }
  void reset() noexcept { f = Fault::none; }
};
static_assert(Controller<Gain<double>>);
static_assert(Controller<Repetitive<Gain<double>>>);
static_assert(Controller<Repetitive<Pid<float>, float, 128, 2>>);

/// The memory written out with whole histories: x(t) = u_rc(t) + kr e(t + m),
/// u_rc(k) = clamp(Σ_i q_|i| x(k − N + i)), x at a real time by linear interpolation; u_rc is 0
/// before 0, so x(−m … −1) = kr e(0 … m−1), and x is 0 before −m. x[i] holds x(i − m).
struct NaiveMemory {
  double n, kr, limit;
  int m;
  std::vector<double> q;  // q0 … qH
  std::vector<double> x, urc;
  double x_at(double t) const {
    const double fl = std::floor(t);
    const double fr = t - fl;
    const auto get = [&](double t) {
      const double i = t + m;
      return i < 0 || i >= static_cast<double>(x.size()) ? 0.0 : x[static_cast<std::size_t>(i)];
    };
    return (1 - fr) * get(fl) + fr * get(fl + 1);
  }
  double step(double e) {
    const auto k = static_cast<double>(urc.size());
    const int h = static_cast<int>(q.size()) - 1;
    double acc = 0;
    for (int i = -h; i <= h; ++i) acc += q[static_cast<std::size_t>(std::abs(i))] * x_at(k - n + i);
    const double u = std::clamp(acc, -limit, limit);
    urc.push_back(u);
    const long t = static_cast<long>(urc.size()) - 1 - m;  // x(k − m) is complete now
    {
      const double past = t < 0 ? 0.0 : urc[static_cast<std::size_t>(t)];
      x.push_back(std::clamp(past + kr * e, -limit, limit));  // anti-windup: never past the limit
    }
    return u;
  }
};

// The thesis's plant as identified (5 states, 3-sample dead time, D = 0) under a PI.
template <class S>
struct Loop {
  DiscretePlant<S, 5> plant = made(DiscretePlant<S, 5>::make(presets::mou2002::faithful_state_space<S>()));
  [[nodiscard]] S y() const { return plant.model().C().row(0).dot(plant.state()); }
  void apply(S u) { (void)plant.step(u); }
};

template <class S>
PidParams<S> loop_pid() {
  return {.kp = S(0.01), .ki = S(20), .sample_time = S(1) / S(4000)};
}

// The oracle's pieces, written out independently of the memory: G(e^{jθ}) of the loop's plant
// (model/analysis.hpp) and C(e^{jθ}) of `loop_pid` (Tustin integral: ki T/2 (1 + z⁻¹)/(1 − z⁻¹)).
std::pair<std::complex<double>, std::complex<double>> loop_response(double th) {
  static const auto g = presets::mou2002::faithful_state_space<double>();
  const std::complex<double> gz = frequency_response(g, std::min(th * 4000 / (2 * pi), 2000.0)).value();
  const std::complex<double> zi = std::polar(1.0, -th);
  const std::complex<double> c = 0.01 + 20.0 / 4000 / 2 * (1.0 + zi) / (1.0 - zi);
  return {gz, c};
}

// The periodic disturbance at the plant input of the learning tests: 0.5 V at the fundamental,
// 0.2 V at the third harmonic (N = 80: 50 and 150 Hz).
double loop_disturbance(int k, double n) {
  const double th = 2 * pi * k / n;
  return 0.5 * std::sin(th) + 0.2 * std::sin(3 * th + 1);
}

double rms(const std::vector<double>& v, std::size_t from, std::size_t to) {
  double s = 0;
  for (std::size_t i = from; i < to; ++i) s += v[i] * v[i];
  return std::sqrt(s / static_cast<double>(to - from));
}

}  // namespace

TEMPLATE_TEST_CASE("Repetitive: the memory equation against one written out with whole histories", "[repetitive]",
                   float, double) {
  using S = TestType;
  struct Case { double n; int m; double limit; };
  const Case cases[] = {{80, 0, 1e9}, {80, 3, 1e9}, {4000.0 / 47.0, 2, 1e9}, {12.5, 1, 0.8}};
  // Q = 1 (QHalf = 0), [0.25 0.5 0.25] (1), the binomial [1 4 6 4 1]/16 (2).
  magctl::test::for_each_constant<std::size_t{0}, std::size_t{1}, std::size_t{2}>([&](auto half) {
    constexpr std::size_t H = decltype(half)::value;
    std::array<S, H + 1> q{};
    std::vector<double> qd;
    if constexpr (H == 0) qd = {1.0};
    if constexpr (H == 1) qd = {0.5, 0.25};
    if constexpr (H == 2) qd = {0.375, 0.25, 0.0625};
    for (std::size_t i = 0; i <= H; ++i) q[i] = S(qd[i]);
    for (const Case& c : cases) {
      CAPTURE(H, c.n, c.m);
      RepetitiveParams<S, H> p{.period = S(c.n), .gain = S(0.3), .lead = c.m, .q = q, .limit = S(c.limit)};
      auto rc = made(Repetitive<Gain<S>, S, 256, H>::make(Gain<S>{S(0.1)}, p));
      NaiveMemory naive{static_cast<double>(S(c.n)), 0.3, static_cast<double>(S(c.limit)), c.m, qd, {}, {}};
      std::mt19937_64 gen(7);
      std::uniform_real_distribution<double> d(-1, 1);
      double worst = 0;
      for (int k = 0; k < 1000; ++k) {
        const S r = S(std::sin(2 * pi * k / c.n) + 0.2 * d(gen));
        const S y = S(0.3 * d(gen));
        const S u = rc.step(r, y);
        const double u_naive = naive.step(static_cast<double>(r) - static_cast<double>(y));
        worst = std::max(worst, std::abs(static_cast<double>(rc.learned_output()) - u_naive));
        REQUIRE(static_cast<double>(u) == Approx(0.1 * (static_cast<double>(r) - static_cast<double>(y)) +
                                                 static_cast<double>(rc.learned_output())).margin(tol<S>(1e-12, 1e-5)));
      }
      CHECK(worst < tol<S>(1e-12, 2e-4));
    }
  });
}

TEMPLATE_TEST_CASE("Repetitive: make and set_params refuse bad parameters, naming them", "[repetitive]", float, double) {
  using S = TestType;
  using R = Repetitive<Gain<S>, S, 128, 1>;
  const RepetitiveParams<S, 1> good{.period = 80, .gain = S(0.1), .lead = 2};
  REQUIRE(R::make(Gain<S>{}, good).ok());
  auto bad = [&](auto edit, std::string_view what) {
    RepetitiveParams<S, 1> p = good;
    edit(p);
    auto r = R::make(Gain<S>{}, p);
    REQUIRE_FALSE(r.ok());
    INFO(r.error().what());
    CHECK(mentions(r.error(), what));
  };
  bad([](auto& p) { p.period = 129; }, "MaxPeriod = 128");
  bad([](auto& p) { p.period = 3; }, "period = 3");
  bad([](auto& p) { p.period = std::numeric_limits<S>::quiet_NaN(); }, "period");
  bad([](auto& p) { p.gain = -1; }, "gain = -1");
  bad([](auto& p) { p.lead = 79; }, "lead = 79");
  bad([](auto& p) { p.lead = -1; }, "lead = -1");
  bad([](auto& p) { p.q = {S(0.5), S(0.3)}; }, "(0, 1]");  // Q(1) = 1.1
  bad([](auto& p) { p.q = {S(0.5), S(-0.25)}; }, "must lie in (0, 1]");
  CHECK(R::make(Gain<S>{}, [&] { auto p = good; p.q = {S(0.49), S(0.245)}; return p; }()).ok());  // Q(1) = 0.98: a leak
  bad([](auto& p) { p.q = {S(2), S(-0.5)}; }, "|Q|");
  bad([](auto& p) { p.limit = 0; }, "limit");
  auto rc = made(R::make(Gain<S>{}, good));
  RepetitiveParams<S, 1> p = good;
  p.lead = 200;
  CHECK_FALSE(rc.set_params(p).ok());
  CHECK(rc.params().lead == 2);
  CHECK_FALSE(rc.set_period(S(1000)).ok());
  CHECK(rc.params().period == S(80));
}

TEMPLATE_TEST_CASE("Repetitive: a learned periodic disturbance leaves the noise floor", "[repetitive]",
                   float, double) {
  using S = TestType;
  // d at the plant input: 0.5 V at 50 Hz and 0.2 V at 150 Hz; sensor noise σ = 0.02 µm. A
  // narrow Q = [0.02 0.96 0.02] leaks little at the harmonics (lead m = 3 keeps the design
  // stable with it: margin 0.13 by control/repetitive_design.hpp).
  const double n = 80, sigma = 0.02, kr = 0.1, qa = 0.02;
  const int m = 3;
  Loop<S> loop;
  auto rc = made(Repetitive<Pid<S>>::make(made(Pid<S>::make(loop_pid<S>())),
                                          {.period = S(n), .gain = S(kr), .lead = m, .q = {S(1 - 2 * qa), S(qa)}}));
  auto pid_alone = made(Pid<S>::make(loop_pid<S>()));
  Loop<S> loop_alone;
  std::mt19937_64 gen(11);
  std::normal_distribution<double> noise(0, sigma);
  const int periods = 400;
  std::vector<double> e, e_alone;
  for (int k = 0; k < periods * 80; ++k) {
    const S d = S(loop_disturbance(k, n));
    const S v = S(noise(gen));
    const S y = loop.y(), y_alone = loop_alone.y();
    loop.apply(rc.step(S(0), y + v) + d);
    loop_alone.apply(pid_alone.step(S(0), y_alone + v) + d);
    e.push_back(-static_cast<double>(y));
    e_alone.push_back(-static_cast<double>(y_alone));
  }
  const std::size_t end = e.size(), from = end - 100 * 80;
  const double ss = rms(e, from, end), ss_alone = rms(e_alone, from, end);

  // The oracle, from frequency responses (model/analysis.hpp and the PI written out here). The
  // memory is linear, u_rc = M e_m with M = kr z^m Q z^−N/(1 − Q z^−N), so the noise reaches
  // y_true through T = G(C + M)/(1 + G(C + M)): floor² = σ²/π ∫₀^π |T|² dθ (Parseval, on a grid
  // fine enough for the memory's notches at every harmonic); each disturbance harmonic leaves
  // |G S_rc| d_h with S_rc = S (1 − Q)/(1 − Q (1 − kr e^{jθm} P)) at z^N = 1.
  const auto resp = loop_response;
  double t2 = 0, t2_fb = 0;
  const int grid = 200000;
  for (int i = 1; i <= grid; ++i) {  // midpoint rule on (0, π)
    const double th = pi * (i - 0.5) / grid;
    const auto [gz, c] = resp(th);
    const double qv = 1 - 2 * qa + 2 * qa * std::cos(th);
    const std::complex<double> qzn = qv * std::polar(1.0, -th * n);
    const std::complex<double> mem = kr * std::polar(1.0, th * m) * qzn / (1.0 - qzn);
    t2 += std::norm(gz * (c + mem) / (1.0 + gz * (c + mem))) / grid;
    t2_fb += std::norm(gz * c / (1.0 + gz * c)) / grid;
  }
  const double floor = sigma * std::sqrt(t2), floor_fb = sigma * std::sqrt(t2_fb);
  double leak2 = 0;
  for (auto [h, amp] : {std::pair{1, 0.5}, std::pair{3, 0.2}}) {
    const double th = 2 * pi * h / n;
    const auto [gz, c] = resp(th);
    const std::complex<double> s = 1.0 / (1.0 + gz * c), p = gz * s;
    const double qv = 1 - 2 * qa + 2 * qa * std::cos(th);
    const std::complex<double> s_rc = s * (1 - qv) / (1.0 - qv * (1.0 - kr * std::polar(1.0, th * m) * p));
    leak2 += std::norm(gz * s_rc * amp) / 2;
  }
  const double predicted = std::sqrt(floor * floor + leak2);
  INFO("steady-state rms " << ss << " um, PI alone " << ss_alone << ", noise floor " << floor << " (feedback alone "
                           << floor_fb << "), Q leak "
                           << std::sqrt(leak2) << ", predicted " << predicted);
  CHECK(ss_alone > 0.5);               // the PI alone leaves the disturbance: ~ 1 um
  CHECK(std::sqrt(leak2) < floor);     // the design leaves the noise as the limit
  CHECK(ss < 1.1 * predicted);
  CHECK(ss > 0.9 * predicted);  // nothing beats the noise
  CHECK(ss < ss_alone / 20);
}

TEMPLATE_TEST_CASE("Repetitive: a leaky Q (Q(1) = 0.9) leaves the predicted residual at each harmonic", "[repetitive]",
                   float, double) {
  using S = TestType;
  // The loop of the previous case without noise, Q = 0.9 [0.02 0.96 0.02]: the memory no longer
  // cancels a harmonic; it leaves |G S (1 − Q)/(1 − Q (1 − kr e^{jθm} P))| d_h of it.
  const double n = 80, kr = 0.1, qa = 0.02, rho = 0.9;
  const int m = 3;
  Loop<S> loop;
  auto rc = made(Repetitive<Pid<S>>::make(made(Pid<S>::make(loop_pid<S>())),
                                          {.period = S(n), .gain = S(kr), .lead = m,
                                           .q = {S(rho * (1 - 2 * qa)), S(rho * qa)}}));
  std::vector<double> e;
  for (int k = 0; k < 200 * 80; ++k) {
    const S y = loop.y();
    loop.apply(rc.step(S(0), y) + S(loop_disturbance(k, n)));
    e.push_back(-static_cast<double>(y));
  }
  const double ss = rms(e, e.size() - 20 * 80, e.size());
  double predicted2 = 0, alone2 = 0;
  for (auto [h, amp] : {std::pair{1, 0.5}, std::pair{3, 0.2}}) {
    const double th = 2 * pi * h / n;
    const auto [gz, c] = loop_response(th);
    const std::complex<double> sens = 1.0 / (1.0 + gz * c), p = gz * sens;
    const double qv = rho * (1 - 2 * qa + 2 * qa * std::cos(th));
    const std::complex<double> s_rc = sens * (1 - qv) / (1.0 - qv * (1.0 - kr * std::polar(1.0, th * m) * p));
    predicted2 += std::norm(gz * s_rc * amp) / 2;
    alone2 += std::norm(gz * sens * amp) / 2;
  }
  const double predicted = std::sqrt(predicted2), alone = std::sqrt(alone2);
  INFO("steady rms " << ss << " um, predicted " << predicted << ", PI alone (predicted) " << alone);
  CHECK(ss == Approx(predicted).epsilon(0.02));
  CHECK(predicted < alone / 3);  // still learns most of it
  CHECK(predicted > 0.01);       // and the leak is visible: the test can tell
}

TEMPLATE_TEST_CASE("Repetitive: a fractional period (4000/47 samples) converges", "[repetitive]", float, double) {
  using S = TestType;
  const double n = 4000.0 / 47.0;
  Loop<S> loop;
  auto rc = made(Repetitive<Pid<S>>::make(made(Pid<S>::make(loop_pid<S>())),
                                          {.period = S(n), .gain = S(0.05), .lead = 2}));
  std::vector<double> e;
  for (int k = 0; k < 200 * 86; ++k) {
    const S r = S(20 * std::sin(2 * pi * k / n));
    const S y = loop.y();
    loop.apply(rc.step(r, y));
    e.push_back(static_cast<double>(r - y));
  }
  const double first = rms(e, 86, 20 * 86), last = rms(e, e.size() - 20 * 86, e.size());
  INFO("rms periods 1-20: " << first << " um, last 20 periods: " << last << " um");
  CHECK(last < 0.02 * first);
  CHECK(last < tol<S>(0.05, 0.06));  // 0.25 % of 20 um
}

TEMPLATE_TEST_CASE("Repetitive: set_period and rephase change the pattern without a jump", "[repetitive]", float,
                   double) {
  using S = TestType;
  Loop<S> loop;
  auto rc = made(Repetitive<Pid<S>>::make(made(Pid<S>::make(loop_pid<S>())),
                                          {.period = S(80), .gain = S(0.05), .lead = 2}));
  double phase = 0, n = 80, max_du = 0, du_switch = 0, prev_urc = 0;
  std::vector<double> e;
  const int learn = 150 * 80;
  for (int k = 0; k < learn + 150 * 86; ++k) {
    if (k == learn) {  // 50 Hz → 47 Hz, phase-continuous reference
      REQUIRE(rc.set_period(S(4000.0 / 47.0)).ok());
      n = 4000.0 / 47.0;
    }
    const S r = S(20 * std::sin(phase));
    phase += 2 * pi / n;
    const S y = loop.y();
    loop.apply(rc.step(r, y));
    const double urc = static_cast<double>(rc.learned_output());
    if (k > learn - 80 && k < learn) max_du = std::max(max_du, std::abs(urc - prev_urc));
    if (k == learn) du_switch = std::abs(urc - prev_urc);
    prev_urc = urc;
    e.push_back(static_cast<double>(r - y));
  }
  INFO("largest |du_rc| per sample over the last period before: " << max_du << " V, at the switch: " << du_switch);
  CHECK(du_switch < 1.2 * max_du);  // the remapped period continues the old one
  CHECK(rms(e, e.size() - 20 * 86, e.size()) < tol<S>(0.05, 0.06));

  // A phase jump of 20 samples: r(k) becomes r(k + 20). The plant's state cannot jump, so some
  // transient is physical; announced by rephase, the memory plays the new phase at once, and the
  // error over the next period is far below that of a memory left at the old phase.
  const int shift = 20;
  phase += 2 * pi * shift / n;
  auto rc_late = rc;  // the same controller and plant, told nothing
  Loop<S> loop_late = loop;
  rc.rephase(shift);
  std::vector<double> after, after_late;
  for (int k = 0; k < 6 * 86; ++k) {
    const S r = S(20 * std::sin(phase));
    phase += 2 * pi / n;
    const S y = loop.y(), y_late = loop_late.y();
    loop.apply(rc.step(r, y));
    loop_late.apply(rc_late.step(r, y_late));
    after.push_back(static_cast<double>(r - y));
    after_late.push_back(static_cast<double>(r - y_late));
  }
  const double first = rms(after, 0, 86), first_late = rms(after_late, 0, 86);
  const double settled = rms(after, 5 * 86, 6 * 86);
  INFO("rms over the period after the jump: " << first << " um with rephase, " << first_late << " um without; period 6: "
                                              << settled << " um");
  CHECK(first < 0.25 * first_late);
  CHECK(settled < 0.25);  // the plant's slow pole (0.985) still settling
}

TEMPLATE_TEST_CASE("Repetitive: faults freeze learning; the memory stays bounded", "[repetitive]", float, double) {
  using S = TestType;
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  auto make = [] {
    return made(Repetitive<Gain<S>>::make(Gain<S>{S(0.1)}, {.period = S(20), .gain = S(0.5), .lead = 1, .limit = S(2)}));
  };
  auto a = make(), b = make();
  std::vector<double> ua, ub;
  bool limited = false;
  double largest = 0;
  for (int k = 0; k < 400; ++k) {
    const S r = S(std::sin(2 * pi * k / 20));
    const bool glitch = k >= 100 && k < 103;
    const S ya = glitch ? S(nan) : S(0);
    b.set_learning(!glitch);  // the twin: learning off by hand for the same samples, y finite
    const S u = a.step(r, ya);
    (void)b.step(r, S(0));
    CHECK(std::isfinite(static_cast<double>(u)));
    CHECK(has(a.faults(), Fault::non_finite_input) == glitch);
    CHECK(std::abs(static_cast<double>(a.learned_output())) <= 2.0);
    largest = std::max(largest, std::abs(static_cast<double>(a.learned_output())));
    limited = limited || has(a.faults(), Fault::saturated);
    ua.push_back(static_cast<double>(a.learned_output()));
    ub.push_back(static_cast<double>(b.learned_output()));
  }
  CHECK(ua == ub);  // the glitch taught nothing: both memories are the same, sample for sample
  // e = sin never vanishes here (y = 0): the memory would settle at Q kr/(1 − Q) ≈ 20 times the
  // error (Q(2π/20) = 0.976), far beyond the limit; it stops there and says so.
  CHECK(limited);
  CHECK(largest == 2.0);

  // The wrapped controller saturated for longer than one period (⌈N⌉ = 20): frozen.
  auto c = make();
  c.controller().saturate = true;
  for (int k = 0; k < 20; ++k) {
    (void)c.step(S(1), S(0));
    CHECK_FALSE(c.frozen());
  }
  (void)c.step(S(1), S(0));
  CHECK(c.frozen());
  CHECK_FALSE(c.learning());
  // Frozen = replaying through Q with nothing added: the same as learning switched off by hand.
  auto d = make();
  d.controller().saturate = true;
  for (int k = 0; k < 21; ++k) (void)d.step(S(1), S(0));
  d.controller().saturate = false;
  d.set_learning(false);
  for (int k = 0; k < 60; ++k) {
    (void)c.step(S(1), S(0));
    (void)d.step(S(1), S(0));
    CHECK(c.learned_output() == d.learned_output());
  }
  d.set_learning(true);
  CHECK(d.learning());
  c.controller().saturate = false;
  (void)c.step(S(1), S(0));
  CHECK_FALSE(c.frozen());
  c.reset();
  CHECK(c.state().tick == 0);
  auto fresh = make();
  CHECK(c.step(S(0.5), S(0.1)) == fresh.step(S(0.5), S(0.1)));
}

TEMPLATE_TEST_CASE("Repetitive: step, set_period and rephase do not allocate", "[repetitive]", float, double) {
  using S = TestType;
  auto rc = made(Repetitive<Pid<S>>::make(made(Pid<S>::make(loop_pid<S>())), {.period = S(80), .gain = S(0.05), .lead = 2}));
  magctl::test::CountingNew guard;
  S acc = 0;
  for (int k = 0; k < 10000; ++k) acc += rc.step(S(std::sin(k * 0.01)), k == 500 ? S(NAN) : S(0.1));
  (void)rc.set_period(S(85.1));
  rc.rephase(-7);
  for (int k = 0; k < 1000; ++k) acc += rc.step(S(1), S(0));
  CHECK(guard.count() == 0);
  CHECK(std::isfinite(static_cast<double>(acc)));
}

TEST_CASE("Repetitive wraps any controller: the thesis's observer + sliding-mode controller", "[repetitive]") {
  // control.md's controller on the delay-free model (D ≠ 0): observer poles z = 0.5, λ = 10,
  // K = 2 V in a boundary layer 2 φ*; the loop y = plant.step(c.step(r, y)).
  namespace mou = presets::mou2002;
  const auto model = mou::delay_free_state_space<double>();
  const std::array<std::complex<double>, 2> poles{0.5, 0.5};
  auto obs = made(LuenbergerObserver<double, 2>::make(model, made(place_observer_poles(model, poles))));
  const double k_sw = 2, lambda = 10, t = model.sample_time();
  const double phi = 2 * model.D()(0, 0) * k_sw * (2 / t + 2 * lambda);
  auto law = made(SlidingModeLaw<double, 2, Saturation>::make(
      model, {.surface = {.lambda = lambda}, .switching = {.gain = k_sw, .boundary_layer = phi}}));
  const auto smc = made(make_observer_controller(obs, law, mou::command_limits<double>()));
  static_assert(Controller<Repetitive<std::remove_cvref_t<decltype(smc)>>>);

  auto run = [&](double kr, std::vector<double>& u_out) {
    auto rc = made(make_repetitive<128>(smc, {.period = 80, .gain = kr, .lead = 0, .limit = 4}));
    auto plant = made(DiscretePlant<double, 2>::make(model));
    double y = plant.output();
    std::vector<double> block(8, 0.0);
    for (long k = 0; k < 8 * 800; ++k) {
      const double r = 20 * std::sin(2 * pi * static_cast<double>(k) / 80);
      block[static_cast<std::size_t>(k / 800)] += (r - y) * (r - y) / 800;
      const double u = rc.step(r, y);
      u_out.push_back(u);
      y = plant.step(u);
    }
    for (double& b : block) b = std::sqrt(b);
    return block;
  };
  std::vector<double> u_memory, u_none, u_alone;
  const std::vector<double> learned = run(0.05, u_memory);
  const std::vector<double> none = run(0.0, u_none);
  // kr = 0 and an empty memory: the wrapped controller's own commands, sample for sample.
  auto alone = smc;
  auto plant = made(DiscretePlant<double, 2>::make(model));
  double y = plant.output();
  for (long k = 0; k < 8 * 800; ++k) {
    const double u = alone.step(20 * std::sin(2 * pi * static_cast<double>(k) / 80), y);
    u_alone.push_back(u);
    y = plant.step(u);
  }
  CHECK(u_none == u_alone);
  INFO("rms per 10 periods, SMC alone " << none[7] << " um; with the memory " << learned[0] << " -> " << learned[7]);
  CHECK(none[7] > 1.0);                 // the boundary-layer SMC lags: ~1.1 um
  CHECK(learned[7] < 0.05 * none[7]);   // the memory removes 95 % of it within 2 s
  for (std::size_t i = 1; i < 5; ++i) CHECK(learned[i] < learned[i - 1]);
}

TEST_CASE("Repetitive: with preview p the memory learns r(k) - y(k) from the reference received p ticks earlier",
          "[control][repetitive]") {
  // A (preview 0) is given r(k); B (preview p) is given r(k + p), as an observer-based law with a
  // horizon needs it. The wrapped controllers output 0, so u is the memory alone: B's memory must
  // equal A's sample for sample. r = y = 0 for k < p, so A learns nothing B cannot know.
  const int p = 3;
  const double n = 40;
  auto r = [&](long k) { return k < p ? 0.0 : 2.0 * std::sin(2 * pi * double(k) / n) + 0.5 * std::cos(6 * pi * double(k) / n); };
  auto y = [&](long k) { return k < p ? 0.0 : 0.3 * std::sin(2 * pi * double(k) / n + 0.4); };
  RepetitiveParams<double> base{.period = n, .gain = 0.4, .lead = 2};
  auto a = made(make_repetitive<64>(Gain<double>{}, base));
  RepetitiveParams<double> withp = base;
  withp.preview = p;
  auto b = made(make_repetitive<64>(Gain<double>{}, withp));
  double largest = 0;
  for (long k = 0; k < 6 * long(n); ++k) {
    const double ua = a.step(r(k), y(k));
    const double ub = b.step(r(k + p), y(k));
    REQUIRE(ub == Approx(ua).margin(1e-12));
    largest = std::max(largest, std::abs(ua));
  }
  CHECK(largest > 0.5);  // the memory did learn

  // A preview switched on mid-run: for the next p ticks no r(k) has been received (the caller
  // now sends r(k + p)), so nothing may be learned — as A fed e = 0 on those ticks.
  const long t0 = 2 * long(n) + 7;
  auto a2 = made(make_repetitive<64>(Gain<double>{}, base));
  auto b2 = made(make_repetitive<64>(Gain<double>{}, base));
  for (long k = 0; k < 6 * long(n); ++k) {
    if (k == t0) REQUIRE(b2.set_params(withp).ok());
    const bool gap = k >= t0 && k < t0 + p;
    const double ua = a2.step(r(k), gap ? r(k) : y(k));
    const double ub = b2.step(k < t0 ? r(k) : r(k + p), y(k));
    REQUIRE(ub == Approx(ua).margin(1e-12));
  }
  // A preview beyond the reference ring is refused, naming the rule.
  withp.preview = max_repetitive_preview + 1;
  auto bad = make_repetitive<64>(Gain<double>{}, withp);
  REQUIRE_FALSE(bad.ok());
  CHECK(mentions(bad.error(), "preview"));
}
