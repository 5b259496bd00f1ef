// control/design.hpp: the suggested PID and sliding-mode parameters, each run in closed loop on
// the model it was designed for (and on a 5 % stronger actuator for the sliding mode), against
// predictions computed here from the loop equations (frequency response / phasor solve), not
// from the helper's own numbers.

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include "magctl/control/design.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::made;
using magctl::test::mentions;

namespace {

using Cx = std::complex<double>;
using Vd = std::vector<double>;
constexpr double fs = 4000, ts = 1 / fs, f_ref = 50, amplitude = 20;  // Hz, s, Hz, µm
constexpr double pi = std::numbers::pi;
constexpr int settle = 2000;   // 0.5 s (the slowest closed-loop root here has |z| < 0.98)
constexpr int measure = 2000;  // 0.5 s = 25 periods of 80 samples
constexpr int period = 80;

// ---- The three plants: y = B/F u(t − nk), T = 1/4000 s -------------------------------------
struct PlantDef {
  const char* name;
  Vd b, f;
  int nk;
};

PlantDef thesis(int nk) {  // presets/mou2002.hpp, corrected (docs/thesis.md)
  return {nk == 0 ? "thesis, delay-free (D = 7.56)" : "thesis, 3-sample dead time",
          {7.56088, -7.5816, 0.2708}, {1, -1.2872, 0.29768}, nk};
}
PlantDef damped() {  // poles 0.9, 0.75 (67 Hz, 183 Hz), zero −0.7, DC gain 10 µm/V, 1 sample dead time
  const double k = 10 * (1 - 1.65 + 0.675) / 1.7;
  return {"well damped, D = 0, 1 sample dead time", {0, k, 0.7 * k}, {1, -1.65, 0.675}, 1};
}
PlantDef resonant() {  // 300 Hz, ζ = 0.05 (peak ≈ 10× the DC gain), zero −0.5, DC gain 10 µm/V
  const double wn = 2 * pi * 300, zeta = 0.05;
  const double r = std::exp(-zeta * wn * ts), th = wn * std::sqrt(1 - zeta * zeta) * ts;
  const Vd f = {1, -2 * r * std::cos(th), r * r};
  const double k = 10 * (f[0] + f[1] + f[2]) / 1.5;
  return {"lightly damped 300 Hz resonance, D = 0", {0, k, 0.5 * k}, f, 0};
}

template <class S>
Polynomial<S> poly(const Vd& c) {
  std::vector<S> s(c.begin(), c.end());
  return made(Polynomial<S>::make(std::span<const S>(s.data(), s.size())));
}

// ---- Loop algebra written out here ------------------------------------------------------------
Vd conv(const Vd& a, const Vd& b) {
  Vd c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}
Vd add(Vd a, const Vd& b) {
  if (a.size() < b.size()) a.resize(b.size(), 0.0);
  for (std::size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  return a;
}
Vd shift(const Vd& a, int d) {  // q^(−d) a
  Vd r(static_cast<std::size_t>(d), 0.0);
  r.insert(r.end(), a.begin(), a.end());
  return r;
}
Cx eval(const Vd& p, Cx w) {  // p(q⁻¹ = w)
  Cx acc = 0;
  for (std::size_t i = p.size(); i-- > 0;) acc = acc * w + p[i];
  return acc;
}

// The positional Pid's law (control/pid.hpp) with the trapezoidal integral and the Tustin
// derivative filter, as Nc/Dc in q⁻¹: kp + (ki T/2)(1 + q⁻¹)/(1 − q⁻¹) + bd (1 − q⁻¹)/(1 − ad q⁻¹).
struct PidPolys {
  Vd num, den;
};
PidPolys pid_polys(double kp, double ki, double kd, double tf) {
  const double tfe = tf > 0 ? tf : ts / 2;
  const double ad = (2 * tfe - ts) / (2 * tfe + ts), bd = 2 * kd / (2 * tfe + ts);
  const Vd di = {1, -1}, dd = {1, -ad};
  const Vd den = conv(di, dd);
  Vd num = {kp * den[0], kp * den[1], kp * den[2]};
  num = add(num, conv({ki * ts / 2, ki * ts / 2}, dd));
  num = add(num, conv({bd, -bd}, di));
  return {num, den};
}

// 50 Hz component of x over a whole number of periods: complex amplitude (x ≈ Re(a e^{jωkT})·…).
double sine_amplitude(const std::vector<double>& x) {
  double c = 0, s = 0;
  for (std::size_t k = 0; k < x.size(); ++k) {
    const double ph = 2 * pi * f_ref * ts * static_cast<double>(k);
    c += x[k] * std::cos(ph);
    s += x[k] * std::sin(ph);
  }
  return 2 * std::hypot(c, s) / static_cast<double>(x.size());
}
double rms(const std::vector<double>& x) {
  double s = 0;
  for (double v : x) s += v * v;
  return std::sqrt(s / static_cast<double>(x.size()));
}
double total_variation_per_period(const std::vector<double>& u) {
  double tv = 0;
  for (std::size_t k = 1; k < u.size(); ++k) tv += std::abs(u[k] - u[k - 1]);
  return tv * period / static_cast<double>(u.size() - 1);
}
double reference(long k) { return amplitude * std::sin(2 * pi * f_ref * ts * static_cast<double>(k)); }

// Measured RMS figures, printed once per scalar type for docs/design.md.
void report(const char* what, const char* model, const char* scalar, double rms_um, double extra) {
  std::printf("design_test: %-5s %-42s %-6s RMS error %.5g um  (%.5g)\n", what, model, scalar, rms_um, extra);
}

// ---- PID ----------------------------------------------------------------------------------------
template <class S>
void check_pid(const PlantDef& pd) {
  INFO(pd.name);
  const char* sname = std::is_same_v<S, float> ? "float" : "double";
  const auto real = made(realise<2>(poly<S>(pd.b), poly<S>(pd.f), pd.nk, S(ts)));
  const auto sug = made(suggest_pid(real, PidSpec<S>{.limits = {S(-4), S(4)}}));
  const auto& p = sug.params;
  CAPTURE(p.kp, p.ki, p.kd, p.filter_tf, sug.crossover_hz, sug.phase_margin_deg, sug.max_sensitivity);
  const int d = pd.nk + 1;  // dead time + the loop's sample (u(k) acts on y from k + 1)
  CHECK(sug.loop_delay == d);

  // The loop L = q^(−d) C B/F, from the PID's equations and the plant's polynomials.
  const auto c = pid_polys(double(p.kp), double(p.ki), double(p.kd), double(p.filter_tf));
  const auto loop = [&](double f_hz) {
    const Cx w = std::polar(1.0, -2 * pi * f_hz * ts);
    return eval(c.num, w) / eval(c.den, w) * eval(pd.b, w) / eval(pd.f, w) * std::pow(w, d);
  };
  // The rule itself: |L| = 1 at the crossover it reports, with the phase margin it reports (≥ 45°).
  const Cx lc = loop(double(sug.crossover_hz));
  CHECK(std::abs(lc) == Approx(1).epsilon(std::is_same_v<S, float> ? 1e-4 : 1e-9));
  CHECK(180 + std::arg(lc) * 180 / pi == Approx(double(sug.phase_margin_deg)).margin(1e-3));
  CHECK(double(sug.phase_margin_deg) >= 45 - 1e-3);
  // Ms on a grid of our own (linear in frequency, 4000 points), below the spec's 2.
  double ms = 0;
  for (int i = 1; i <= 4000; ++i) ms = std::max(ms, 1 / std::abs(1.0 + loop(fs / 2 * i / 4000.0)));
  CHECK(ms <= 2.0 * 1.001);
  CHECK(ms == Approx(double(sug.max_sensitivity)).epsilon(0.02));
  // Stability: roots of Dc F + q^(−d) Nc B by QR on the companion matrix (the helper uses Schur–Cohn).
  const Vd chp = add(conv(c.den, pd.f), shift(conv(c.num, pd.b), d));
  const double radius = made(Polynomial<double>::make(std::span<const double>(chp.data(), chp.size()))).spectral_radius();
  CHECK(radius < 1);
  CHECK(radius == Approx(double(sug.closed_loop_radius)).epsilon(1e-5));
  const double predicted = amplitude * std::abs(1.0 / (1.0 + loop(f_ref)));

  // The same parameters are valid with back-calculation (kt within (0, 1/T]).
  CHECK(p.kt > 0);
  CHECK(double(p.kt) * ts <= 1);
  CHECK(Pid<S, AntiWindup::back_calculation>::make(p).ok());
  CHECK(p.limits.lo == S(-4));
  CHECK(p.limits.hi == S(4));

  // Closed loop: u = pid.step(r, y); y = plant.step(u) against the model behind its dead time.
  auto pid = made(Pid<S>::make(p));
  auto plant = made(DelayedPlant<S, 2>::make(real));
  S y = plant.output();
  std::vector<double> e, u;
  double peak = 0;
  for (long k = 0; k < settle + measure; ++k) {
    const S r = S(reference(k));
    const S uk = pid.step(r, y);
    if (k >= settle) {
      e.push_back(double(r) - double(y));  // y(k): the output produced by u(k − 1), ...
      u.push_back(double(uk));
    }
    peak = std::max(peak, std::abs(double(y)));
    y = plant.step(uk);
  }
  const double a_meas = sine_amplitude(e);
  const double r_meas = rms(e);
  CAPTURE(predicted, a_meas, r_meas, peak);
  CHECK(peak < 3 * amplitude);                                  // bounded
  CHECK(a_meas == Approx(predicted).epsilon(0.01));             // the linear prediction, within 1 %
  CHECK(r_meas == Approx(predicted / std::sqrt(2.0)).epsilon(0.01));  // settled: nothing but the 50 Hz error
  CHECK(std::all_of(u.begin(), u.end(), [](double v) { return std::abs(v) < 4; }));  // never limited
  report("PID", pd.name, sname, r_meas, predicted);
}

// ---- Sliding mode -------------------------------------------------------------------------------
template <class S, int N>
struct SmcModel {
  DiscreteStateSpace<S, N> model;
  const char* name;
};

// Phasor solve of the loop [plant g·G, observer, Ueq, surface, ψ = S/φ] at 50 Hz, double: the
// linear closed loop when |S| < φ and nothing is limited. Returns (E, U) for R = 1.
template <int N>
std::pair<Cx, Cx> smc_phasors(const DiscreteStateSpace<double, N>& m, const Eigen::Matrix<double, N, 1>& l, double g,
                              double lambda, double k_over_phi) {
  const Cx z = std::polar(1.0, 2 * pi * f_ref * ts);
  const Cx zi = 1.0 / z;
  const auto& A = m.A();
  const Eigen::Matrix<double, N, 1> B = m.B().col(0);
  const Eigen::Matrix<double, 1, N> C = m.C().row(0);
  const double D = m.D()(0, 0);
  // Ueq's row and input gain from the model: h = 0 with D ≠ 0, else the first i with C A^(i−1) B ≠ 0.
  int h = 0;
  double dgain = D;
  Eigen::Matrix<double, 1, N> geq = C;
  if (D == 0) {
    Eigen::Matrix<double, 1, N> ca = C;
    for (int i = 1; i <= N; ++i) {
      const double markov = (ca * B).value();
      if (std::abs(markov) > 1e-12) {
        h = i;
        dgain = markov;
        geq = ca * A;
        break;
      }
      ca = ca * A;
    }
  }
  // The surface S = ė + 2λe + λ²∫e with the backward difference and the trapezoid.
  const Cx hs = (1.0 - zi) / ts + 2 * lambda + lambda * lambda * ts / 2 * (1.0 + zi) / (1.0 - zi);
  const Cx sw = std::abs(dgain) * k_over_phi * zi * hs;  // |d| (K/φ) z⁻¹ H: u's response to e
  // Unknowns v = [X_p (N), X̂ (N), U]; rows as below, solved by Gaussian elimination with
  // partial pivoting (n = 2N + 1 ≤ 11).
  constexpr int n = 2 * N + 1;
  std::vector<std::vector<Cx>> a(n, std::vector<Cx>(n + 1, 0.0));  // [matrix | right-hand side]
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      // x_p: z X_p − A X_p − B U = 0
      a[i][j] = (i == j ? z : 0.0) - A(i, j);
      // observer: z X̂ = A X̂ + B U + L (Y − C X̂ − D U), Y = g (C X_p + D U)
      a[N + i][j] = -g * l(i) * C(j);
      a[N + i][N + j] = (i == j ? z : 0.0) - A(i, j) + l(i) * C(j);
    }
    a[i][2 * N] = -B(i);
    a[N + i][2 * N] = -(B(i) - l(i) * D) - g * D * l(i);
  }
  // law: U + (g_eq/d) X̂ + (|d| (K/φ) z⁻¹ H / d) Y = (z^h + |d| (K/φ) z⁻¹ H) R / d
  for (int j = 0; j < N; ++j) {
    a[2 * N][j] = sw * g / dgain * C(j);
    a[2 * N][N + j] = geq(j) / dgain;
  }
  a[2 * N][2 * N] = 1.0 + sw * g * D / dgain;
  a[2 * N][n] = (std::pow(z, h) + sw) / dgain;
  for (int c = 0; c < n; ++c) {
    int piv = c;
    for (int r = c + 1; r < n; ++r)
      if (std::abs(a[r][c]) > std::abs(a[piv][c])) piv = r;
    std::swap(a[c], a[piv]);
    for (int r = c + 1; r < n; ++r) {
      const Cx f = a[r][c] / a[c][c];
      for (int k = c; k <= n; ++k) a[r][k] -= f * a[c][k];
    }
  }
  std::vector<Cx> v(n);
  for (int r = n - 1; r >= 0; --r) {
    Cx acc = a[r][n];
    for (int k = r + 1; k < n; ++k) acc -= a[r][k] * v[k];
    v[r] = acc / a[r][r];
  }
  Cx y = g * D * v[2 * N];
  for (int j = 0; j < N; ++j) y += g * C(j) * v[j];
  return {1.0 - y, v[2 * N]};
}

struct SmcRun {
  double amp_e, rms_e, amp_u, tv, max_abs_s, peak_y;
  bool limited;
};

template <int H, class S, int N, class Psi = Saturation>
SmcRun run_smc(const DiscreteStateSpace<S, N>& model, const Vec<S, N>& gain, const SlidingModeParams<S>& params,
               S plant_gain) {
  auto obs = made(LuenbergerObserver<S, N>::make(model, gain));
  auto law = made(SlidingModeLaw<S, N, Psi>::make(model, params));
  auto smc = made(make_observer_controller<Sampling::command_first, H>(obs, law, Limits<S>{S(-4), S(4)}));
  Mat<S, 1, N> c = model.C() * plant_gain;
  Mat<S, 1, 1> dd = model.D() * plant_gain;
  auto plant = made(DiscretePlant<S, N>::make(made(DiscreteStateSpace<S, N>::make(model.A(), model.B(), c, dd, model.sample_time()))));
  const int h = smc.horizon();
  S y = plant.output();
  std::vector<double> e, u;
  SmcRun out{};
  for (long k = 0; k < settle + measure; ++k) {
    const S uk = smc.step(S(reference(k + h)), y);
    y = plant.step(uk);  // y(k), produced with u(k)
    out.peak_y = std::max(out.peak_y, std::abs(double(y)));
    if (k >= settle) {
      e.push_back(reference(k) - double(y));
      u.push_back(double(uk));
      out.max_abs_s = std::max(out.max_abs_s, std::abs(double(smc.law().surface().value())));
      out.limited = out.limited || has(smc.faults(), Fault::saturated);
    }
  }
  out.amp_e = sine_amplitude(e);
  out.rms_e = rms(e);
  out.amp_u = sine_amplitude(u);
  out.tv = total_variation_per_period(u);
  return out;
}

template <class S, int N>
void check_smc(const DiscreteStateSpace<double, N>& md, const char* name) {
  INFO(name);
  const char* sname = std::is_same_v<S, float> ? "float" : "double";
  const auto model = made(DiscreteStateSpace<S, N>::make(md.A().template cast<S>(), md.B().template cast<S>(),
                                                         md.C().template cast<S>(), md.D().template cast<S>(), S(ts)));
  const auto sug = made(suggest_sliding_mode(model, SlidingModeSpec<S>{.limits = {S(-4), S(4)}}));
  const auto& sp = sug.params;
  CAPTURE(sp.surface.lambda, sp.switching.gain, sp.switching.boundary_layer, sug.critical_boundary_layer, sug.horizon);
  CHECK(sp.switching.gain == Approx(1.5 * 0.05 * 4).epsilon(1e-6));  // K = (1 + η) Δ, Δ = 5 % of 4 V
  CHECK(sp.switching.boundary_layer == Approx(2 * double(sug.critical_boundary_layer)).epsilon(1e-6));
  for (std::size_t i = 0; i < sug.observer_poles.size(); ++i) {
    const auto z = sug.observer_poles[i];
    CHECK(std::abs(z) < 1);
    CHECK(z.imag() == 0);
    if (i > 0) CHECK(z.real() < sug.observer_poles[i - 1].real());  // distinct
  }
  // The observer from the suggested poles (placed in double: Ackermann's conditioning check
  // refuses float for the 5-state model), run in S.
  std::array<Cx, N> zd{};
  for (int i = 0; i < N; ++i) zd[static_cast<std::size_t>(i)] = Cx(double(sug.observer_poles[static_cast<std::size_t>(i)].real()), 0);
  const Eigen::Matrix<double, N, 1> ld = made(place_observer_poles<double, N>(md, zd));
  const Vec<S, N> l = ld.template cast<S>();

  // (a) 5 % stronger actuator than modelled: what K and the layer are for. Linear regime
  // predicted by the phasor solve; the measured error must match it.
  const double g = 1.05;
  const double k_over_phi = double(sp.switching.gain) / double(sp.switching.boundary_layer);
  const auto [ep, up] = smc_phasors<N>(md, ld, g, double(sp.surface.lambda), k_over_phi);
  const SmcRun run = run_smc<4>(model, l, sp, S(g));
  CAPTURE(std::abs(ep) * amplitude, run.amp_e, run.rms_e, run.amp_u, run.tv, run.max_abs_s, run.peak_y);
  CHECK(run.peak_y < 3 * amplitude);
  CHECK_FALSE(run.limited);
  CHECK(run.max_abs_s < double(sp.switching.boundary_layer));  // inside the layer: the loop is linear
  CHECK(run.amp_e == Approx(std::abs(ep) * amplitude).epsilon(std::is_same_v<S, float> ? 0.03 : 0.005));
  CHECK(run.amp_u == Approx(std::abs(up) * amplitude).epsilon(0.005));
  CHECK(run.rms_e == Approx(run.amp_e / std::sqrt(2.0)).epsilon(std::is_same_v<S, float> ? 0.05 : 0.01));
  // No chattering: a sampled sinusoid of amplitude a varies by at most 4a per period.
  CHECK(run.tv <= 4 * run.amp_u * 1.01);
  // Without switching (K = 0) the same plant leaves the observer-based inverse's error (docs/control.md).
  const auto [e0, u0] = smc_phasors<N>(md, ld, g, double(sp.surface.lambda), 0.0);
  (void)u0;
  report("SMC", name, sname, run.rms_e, std::abs(e0) * amplitude / std::sqrt(2.0));

  // (b) The boundary the helper derived is the real one: at φ = φ*/2 the same loop chatters.
  SlidingModeParams<S> narrow = sp;
  narrow.switching.boundary_layer = S(0.5 * double(sug.critical_boundary_layer));
  const SmcRun chat = run_smc<4>(model, l, narrow, S(g));
  CAPTURE(chat.tv, chat.amp_u, chat.max_abs_s);
  CHECK(chat.tv > 1.5 * 4 * chat.amp_u);
  CHECK(chat.max_abs_s > double(narrow.switching.boundary_layer));
  // and at 1.2 φ* it does not.
  SlidingModeParams<S> wide = sp;
  wide.switching.boundary_layer = S(1.2 * double(sug.critical_boundary_layer));
  const SmcRun calm = run_smc<4>(model, l, wide, S(g));
  CHECK(calm.tv <= 4 * calm.amp_u * 1.01);

  // (c) The nominal plant: the equivalent control tracks exactly once the observer has
  // converged; what is left after 0.5 s is the start-up transient of the layer's integral mode
  // (a root near 1 − |d|(K/φ)λ²T·T: 10⁻³ per sample for h = 3), not a steady error.
  const SmcRun nominal = run_smc<4>(model, l, sp, S(1));
  CHECK(nominal.rms_e < 1e-4 * amplitude);
  report("SMC=", name, sname, nominal.rms_e, 0);
}

DiscreteStateSpace<double, 2> delay_free(const PlantDef& pd) {
  return made(realise<2>(poly<double>(pd.b), poly<double>(pd.f), 0, ts)).system;
}

}  // namespace

TEMPLATE_TEST_CASE("suggest_pid: stable, the predicted error on three models", "[control][design]", float, double) {
  check_pid<TestType>(thesis(0));
  check_pid<TestType>(thesis(3));
  check_pid<TestType>(damped());
  check_pid<TestType>(resonant());
}

TEMPLATE_TEST_CASE("suggest_sliding_mode: inside the layer, no chatter, the predicted error", "[control][design]", float,
                   double) {
  using S = TestType;
  check_smc<S, 2>(delay_free(thesis(0)), "thesis, delay-free (D = 7.56, h = 0)");
  check_smc<S, 5>(presets::mou2002::faithful_state_space<double>(), "thesis, 3 delay states (D = 0, h = 3)");
  const PlantDef dm = damped();
  check_smc<S, 3>(append_input_delay<1>(delay_free(dm)), "well damped, 1 delay state (h = 2)");
  check_smc<S, 2>(delay_free(resonant()), "resonant (D = 0, h = 1)");
}

TEMPLATE_TEST_CASE("suggest_pid: a transfer function with dead time gives what its realisation gives",
                   "[control][design]", float, double) {
  using S = TestType;
  const PlantDef pd = thesis(3);
  const auto tf = made(TransferFunction<S>::make(poly<S>(pd.b), poly<S>(pd.f), pd.nk));
  const auto real = made(realise<2>(poly<S>(pd.b), poly<S>(pd.f), pd.nk, S(ts)));
  const auto a = made(suggest_pid(tf, S(ts)));
  const auto b = made(suggest_pid(real));
  // The realisation's B/F comes back through det(zI − A + BC) − det(zI − A) + D det(zI − A):
  // the same polynomials up to rounding, so the same grid point and nearly the same gains.
  CHECK(a.crossover_hz == b.crossover_hz);
  CHECK(a.params.kp == Approx(b.params.kp).epsilon(1e-4).margin(1e-9));
  CHECK(a.params.ki == Approx(b.params.ki).epsilon(1e-4));
  CHECK(a.loop_delay == 4);
}

TEST_CASE("critical_boundary_layer: the closed form for D != 0, and the rules", "[control][design]") {
  // h = 0, n = 2 with integral, τ = 0: φ* = D K (2/T + 2λ) (docs/control.md, "The relay's band").
  for (double lambda : {10.0, 300.0, 1500.0}) {
    const SlidingSurfaceParams<double> sp{.lambda = lambda, .sample_time = ts};
    const double phi = made(critical_boundary_layer(sp, 0, 7.56088, 2.0));
    CHECK(phi == Approx(7.56088 * 2 * (2 / ts + 2 * lambda)).epsilon(1e-9));
  }
  // With a derivative filter τ: φ* = D K (2/(2τ + T) + 2λ).
  const SlidingSurfaceParams<double> sf{.lambda = 100, .derivative_time_constant = 3 * ts, .sample_time = ts};
  CHECK(made(critical_boundary_layer(sf, 0, 2.0, 1.0)) == Approx(2.0 * (2 / (7 * ts) + 200)).epsilon(1e-9));
  // h = 1, τ = 0, λ → 0: P = (1 − q⁻¹) + g q⁻² ((1 − q⁻¹)²/T) / (1 − q⁻¹) → z³ − z² + (g/T)(z − 1)·… — here
  // checked against a direct root scan of Den + g q⁻² Num written out.
  const double lam = 200;
  const SlidingSurfaceParams<double> s1{.lambda = lam, .sample_time = ts};
  const double phi1 = made(critical_boundary_layer(s1, 1, 1.0, 1.0));
  const double gstar = 1 / phi1;
  const auto radius_at = [&](double gg) {
    // Den = 1 − q⁻¹; Num = (1 − q⁻¹)²/T + 2λ(1 − q⁻¹) + λ² T/2 (1 + q⁻¹)
    const Vd num = add(add(Vd{1 / ts, -2 / ts, 1 / ts}, Vd{2 * lam, -2 * lam}), Vd{lam * lam * ts / 2, lam * lam * ts / 2});
    Vd ch = add(Vd{1, -1}, shift(Vd{gg * num[0], gg * num[1], gg * num[2]}, 2));
    return made(Polynomial<double>::make(std::span<const double>(ch.data(), ch.size()))).spectral_radius();
  };
  CHECK(radius_at(0.99 * gstar) < 1);
  CHECK(radius_at(1.01 * gstar) > 1);

  auto bad = critical_boundary_layer(SlidingSurfaceParams<double>{.sample_time = ts}, -1, 1.0, 1.0);
  REQUIRE_FALSE(bad.ok());
  CHECK(mentions(bad.error(), "horizon"));
  bad = critical_boundary_layer(SlidingSurfaceParams<double>{.sample_time = ts}, 0, 0.0, 1.0);
  REQUIRE_FALSE(bad.ok());
  CHECK(mentions(bad.error(), "input_gain"));
}

TEMPLATE_TEST_CASE("suggest_pid and suggest_sliding_mode refuse what they cannot handle", "[control][design]", float,
                   double) {
  using S = TestType;
  // An unstable model (pole at 1.1).
  auto unstable = made(realise<2>(poly<S>({1, 0.5}), poly<S>({1, -1.1}), 0, S(ts)));
  auto r = suggest_pid(unstable);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unstable);
  // Zero DC gain (a zero at z = 1).
  auto zero_dc = made(realise<2>(poly<S>({1, -1}), poly<S>({1, -0.5}), 0, S(ts)));
  r = suggest_pid(zero_dc);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "DC gain"));
  // Negative DC gain.
  r = suggest_pid(made(realise<2>(poly<S>({-1}), poly<S>({1, -0.5}), 0, S(ts))));
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "negative"));
  // Spec values.
  const auto ok_model = made(realise<2>(poly<S>({0, 1}), poly<S>({1, -0.9}), 1, S(ts)));
  CHECK(suggest_pid(ok_model).ok());
  CHECK(mentions(suggest_pid(ok_model, PidSpec<S>{.phase_margin_deg = S(95)}).error(), "phase_margin_deg"));
  CHECK(mentions(suggest_pid(ok_model, PidSpec<S>{.max_sensitivity = S(1)}).error(), "max_sensitivity"));
  CHECK(mentions(suggest_pid(ok_model, PidSpec<S>{.loop_delay = -1}).error(), "loop_delay"));
  CHECK(mentions(suggest_pid(ok_model, PidSpec<S>{.crossover_hz = S(2500)}).error(), "Nyquist"));
  // A sensitivity peak no loop with a phase margin of 45° can keep (Ms ≥ 1/(2 sin(45°/2)) = 1.31).
  auto hard = suggest_pid(ok_model, PidSpec<S>{.max_sensitivity = S(1.0001), .structure = PidStructure::pi});
  REQUIRE_FALSE(hard.ok());
  CHECK(hard.error().code == ErrorCode::not_converged);

  // Structure: on the well-damped model the default uses a derivative; PI forbids it.
  {
    const PlantDef dm = damped();
    const auto rd = made(realise<2>(poly<S>(dm.b), poly<S>(dm.f), dm.nk, S(ts)));
    const auto full = made(suggest_pid(rd));
    const auto pi_only = made(suggest_pid(rd, PidSpec<S>{.structure = PidStructure::pi}));
    CHECK(full.params.kd > 0);
    CHECK(full.params.filter_tf >= S(ts / 2));
    CHECK(pi_only.params.kd == 0);
    CHECK(pi_only.params.ki > 0);
    CHECK(pi_only.params.ki < full.params.ki);  // the derivative's lead buys integral gain
    CHECK(double(pi_only.max_sensitivity) <= 2.0);
  }

  // Sliding mode: no range and no bound; non-minimum-phase model; a layer margin that chatters.
  const auto m = made(realise<2>(poly<S>({S(7.56088), S(-7.5816), S(0.2708)}), poly<S>({1, S(-1.2872), S(0.29768)}), 0,
                                 S(ts)))
                     .system;
  auto s = suggest_sliding_mode(m);
  REQUIRE_FALSE(s.ok());
  CHECK(mentions(s.error(), "disturbance_bound"));
  CHECK(suggest_sliding_mode(m, SlidingModeSpec<S>{.disturbance_bound = S(0.1)}).ok());
  CHECK(mentions(suggest_sliding_mode(m, SlidingModeSpec<S>{.disturbance_bound = S(0.1), .layer_margin = S(0.9)}).error(),
                 "layer_margin"));
  CHECK(mentions(suggest_sliding_mode(m, SlidingModeSpec<S>{.error_bandwidth_hz = S(1000), .disturbance_bound = S(0.1)})
                     .error(),
                 "lambda T"));
  const auto nmp = made(realise<2>(poly<S>({1, -2}), poly<S>({1, -0.5}), 0, S(ts))).system;  // zero at 2
  auto sn = suggest_sliding_mode(nmp, SlidingModeSpec<S>{.disturbance_bound = S(0.1)});
  REQUIRE_FALSE(sn.ok());
  CHECK(sn.error().code == ErrorCode::unstable);
}

TEMPLATE_TEST_CASE("A run-time-order model (realise_minimal) gets the fixed-size model's suggestions",
                   "[control][design]", float, double) {
  using S = TestType;
  namespace mou = magctl::presets::mou2002;
  // The thesis's model with its 3-sample dead time, two ways: the fixed 5-state preset
  // (controllable form + delay chain) and realise_minimal<8> (observable form, order 5 found
  // at run time). λ, K, φ*, h and the input gain C A^(h−1) B are invariant under a change of
  // state basis, and so are the characteristic polynomials behind suggest_pid.
  const auto fixed = mou::faithful_state_space<S>();
  const auto b = Polynomial<S>::make({S(7.56088), S(-7.5816), S(0.2708)}).value();
  const auto f = Polynomial<S>::make({S(1), S(-1.2872), S(0.29768)}).value();
  const auto dyn = realise_minimal<8>(b, f, 3, mou::sample_time_s<S>).value();
  REQUIRE(dyn.order() == 5);
  const SlidingModeSpec<S> spec{.limits = mou::command_limits<S>()};
  const auto sf = suggest_sliding_mode(fixed, spec).value();
  const auto sd = suggest_sliding_mode(dyn, spec).value();
  const double tol = std::is_same_v<S, float> ? 1e-3 : 1e-9;
  CHECK(sd.horizon == sf.horizon);
  CHECK(double(sd.input_gain) == Approx(double(sf.input_gain)).epsilon(tol));
  CHECK(double(sd.params.surface.lambda) == Approx(double(sf.params.surface.lambda)).epsilon(tol));
  CHECK(double(sd.params.switching.gain) == Approx(double(sf.params.switching.gain)).epsilon(tol));
  CHECK(double(sd.critical_boundary_layer) == Approx(double(sf.critical_boundary_layer)).epsilon(tol));
  REQUIRE(sd.poles().size() == 5);
  REQUIRE(sf.poles().size() == 5);
  for (std::size_t i = 0; i < 5; ++i) CHECK(sd.poles()[i] == sf.poles()[i]);
  // Same for the PID (the 5 states carry the dead time: 0 samples beside them).
  const auto pf = suggest_pid(fixed, 0, PidSpec<S>{.limits = mou::command_limits<S>()}).value();
  const auto pd = suggest_pid(dyn, 0, PidSpec<S>{.limits = mou::command_limits<S>()}).value();
  CHECK(double(pd.params.kp) == Approx(double(pf.params.kp)).epsilon(1e-6).margin(1e-9));
  CHECK(double(pd.params.ki) == Approx(double(pf.params.ki)).epsilon(1e-6));
  CHECK(double(pd.crossover_hz) == Approx(double(pf.crossover_hz)).epsilon(1e-6));
  // And the observer built from them runs (no heap: the capacity types are inline).
  auto gain = place_observer_poles(dyn, sd.poles());
  REQUIRE(gain.ok());
  CHECK(LuenbergerObserver<S, up_to<8>>::make(dyn, *gain).ok());
}
