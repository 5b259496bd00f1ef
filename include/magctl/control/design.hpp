#pragma once
/// \file control/design.hpp
/// Starting values from a model: PID gains by loop shaping, and the sliding-mode parameters
/// (λ, K, φ) with observer poles for the observer-based sliding-mode controller.
///
/// **PID** — `suggest_pid(model, spec)`. The loop is L(z) = C(z) G(z) z^(−d), d = the model's
/// dead time + `spec.loop_delay` (1 for the loop `u = c.step(r, y); y = plant.step(u)`: the
/// measurement used for u(k) was produced by u(k−1)). The controller is the library's positional
/// `Pid` with the trapezoidal integral and a Tustin-filtered derivative, whose frequency response
/// is exactly the continuous PID's at the prewarped frequency Ω = (2/T) tan(ωT/2):
///
///     C(e^{jωT}) = kp + ki/(jΩ) + kd jΩ/(1 + jΩ Tf)
///
/// Rule ("moving one point of the Nyquist curve": Åström & Hägglund, *PID Controllers: Theory,
/// Design, and Tuning*, 2nd ed., ISA 1995, the frequency-response design behind the modified
/// Ziegler–Nichols method): at a crossover ωc the loop must be L(e^{jωcT}) = e^{j(−π + φm)},
/// so the controller must be c = e^{j(−π + φm)}/G(e^{jωcT}) e^{jωc d T}, phase φc = arg c:
///
///     φc ≤ −π/2       pure I:  kp = 0, ki = Ω|c|                (phase margin > φm)
///     −π/2 < φc ≤ 0   PI:      kp = Re c, ki = −Ω Im c          (exact, two real equations)
///     0 < φc          PID:     Ti = α Td, Tf = max(Td/N, T/2); ΩTd solves arg C = φc, kp = |c|/|C/kp|
///
/// Which crossover: every ωc on a geometric grid (ratio 0.97) from `spec.crossover_hz`
/// (default 0.45 fs) down to 10⁻⁴ fs gets the gains above, and the candidate kept is the one
/// with the largest integral gain ki among those that pass every check — gains ≥ 0, the closed
/// loop's characteristic polynomial Dc F + z^(−d) Nc B Schur-stable, and the sensitivity peak
/// Ms = max |1/(1 + L)| on a 1500-point grid up to Nyquist ≤ `spec.max_sensitivity` (default 2:
/// a gain margin ≥ 2 and a phase margin ≥ 29° whatever else happens). Maximising ki under an Ms
/// bound is the MIGO criterion of Åström, Panagopoulos & Hägglund (Automatica 34(5), 1998): ki
/// sets the low-frequency loop gain, so the error at a reference frequency well below the
/// crossover. `crossover_hz` caps the bandwidth. The result carries the crossover, phase margin,
/// Ms and closed-loop spectral radius it reached. Refused (Error): an unstable model
/// (`unstable`), a zero or negative DC gain (`invalid_argument`: the PID's gains are ≥ 0), bad
/// spec values, no crossover that passes (`not_converged`).
///
/// **Sliding mode** — `suggest_sliding_mode(model, spec)` for `SlidingModeLaw<S, N, Saturation>`
/// (or `Tanh`) in an `ObserverController` with `Sampling::command_first`. With the equivalent
/// control Ueq and x̂ = x the switching term reaches the error directly, h + 1 samples later
/// (h = 0 when D ≠ 0, h = ρ the relative degree when D = 0; d = D or C A^(ρ−1) B):
///
///     e(k) = −|d| K ψ(S(k − 1 − h))
///
/// Inside the boundary layer ψ = S/φ, and S = H(q⁻¹) e = Num/Den e (the surface's filters), so
/// the loop is linear with slope g = |d| K/φ and characteristic polynomial
///
///     P_g(q⁻¹) = Den(q⁻¹) + g q^(−(1+h)) Num(q⁻¹)
///
/// It is stable for 0 < g < g*, and g* (found by bisection on the Schur–Cohn test) defines
///
///     φ* = |d| K / g*           (φ < φ*: the layer's linear loop is unstable and chatters)
///
/// For h = 0 the crossing is at z = −1 and g* = 1/H(−1), φ* = D K (2/(2τ + T) + 2λ) for the
/// thesis's surface n = 2 with integral (docs/control.md); for h ≥ 1 it moves to a complex pair
/// (docs/design.md derives both). This is the discrete quasi-sliding analysis of Gao, Wang &
/// Homaifa (IEEE TIE 42(2), 1995) applied to the library's surface and timing. The suggestion:
/// λ = 2π `error_bandwidth_hz` (default ωN/(10(1 + h)), ωN = π/T), K = (1 + η) Δ with Δ the
/// stated bound on the input-referred model error or disturbance (default 5 % of half the
/// command range), φ = m φ* (m = `layer_margin`, default 2: a gain margin of 2 inside the
/// layer), and N distinct real observer poles z_i = z0^(1 + i/4), z0 = exp(−s_o λ T) clamped to
/// [0.05, 0.95] (s_o = `observer_speed`, default 5: five times faster than the error dynamics),
/// for `place_observer_poles` (distinct poles: a repeated N-fold pole makes the gain's
/// eigenvalues move by ε^(1/N) under rounding).
///
/// Everything here is offline design: noexcept, heap-free (fixed-capacity arrays), computed in
/// double for float and double models, O(grid × order) per candidate crossover.

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>

#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"

namespace magctl {

/// Which terms `suggest_pid` may use.
enum class PidStructure : std::uint8_t {
  automatic,  ///< PI where it reaches the phase margin, PID where phase lead is needed
  pi,         ///< PI (or pure I) only
  pid,        ///< always PID with Ti = α Td (pure I where even that cannot lag enough)
};

/// What `suggest_pid` aims at. Every field has a default derived from the model or the literature.
template <Scalar S>
struct PidSpec {
  S crossover_hz = S(0);       ///< fastest crossover to try [Hz]; 0: 0.45 fs
  S phase_margin_deg = S(45);  ///< φm at the crossover, in (0, 90)
  S max_sensitivity = S(2);    ///< bound on Ms = max |1/(1 + L)|, > 1
  int loop_delay = 1;          ///< samples the loop adds to the model's dead time (command_first: 1)
  PidStructure structure = PidStructure::automatic;
  S ti_over_td = S(4);         ///< α = Ti/Td of the PID form (Ziegler–Nichols' ratio)
  S filter_n = S(10);          ///< derivative filter Tf = Td/N (at least T/2)
  Limits<S> limits{};          ///< command range, copied into the parameters
};

/// A suggested PID and what it reaches on the model.
template <Scalar S>
struct PidSuggestion {
  /// For `Pid<S>` (clamping anti-windup, the default) or `Pid<S, AntiWindup::back_calculation>`
  /// (kt = 1/Tt, Tt = √(Ti Td) for PID, Ti for PI, 1/ωc for pure I, at most 1/T); trapezoidal
  /// integral, derivative filter Tf, b = c = 1, the spec's limits.
  PidParams<S> params{};
  S crossover_hz = S(0);          ///< ωc/2π reached
  S phase_margin_deg = S(0);      ///< 180° + arg L at the crossover
  S max_sensitivity = S(0);       ///< Ms on the grid
  S closed_loop_radius = S(0);    ///< largest |root| of the closed loop's characteristic polynomial
  int loop_delay = 0;             ///< d: dead time + loop delay, samples
};

/// What `suggest_sliding_mode` aims at.
template <Scalar S>
struct SlidingModeSpec {
  S error_bandwidth_hz = S(0);  ///< λ/2π [Hz]; 0: ωN/(10(1 + h))/2π
  S disturbance_bound = S(0);   ///< Δ > 0: bound on the input-referred model error [actuator units]; 0: 5 % of half the range
  Limits<S> limits{};           ///< command range (needed when Δ is not given)
  S reaching_margin = S(0.5);   ///< η > 0: K = (1 + η) Δ
  S layer_margin = S(2);        ///< m > 1: φ = m φ*
  S observer_speed = S(5);      ///< s_o > 0: observer poles from z0 = exp(−s_o λ T)
  bool integral = true;         ///< the surface's integral term (thesis eq. 4.9)
  S derivative_time_constant = S(0);
  Integration integration = Integration::trapezoid;
};

/// A suggested sliding-mode law, the boundary it keeps away from, and observer poles.
template <Scalar S, int N>
struct SlidingModeSuggestion {
  SlidingModeParams<S> params{};        ///< surface (λ, T, ...) and switching (K, φ)
  S critical_boundary_layer = S(0);     ///< φ* = |d| K/g*: below it the layer chatters
  S critical_slope = S(0);              ///< g*, 1/(units of S): the layer's largest stable |d| K/φ
  int horizon = 0;                      ///< h: reference preview the law needs (MaxHorizon ≥ h)
  S input_gain = S(0);                  ///< d
  /// z-plane observer poles, one per state: pass `poles()` to `place_observer_poles`. (For a
  /// run-time-order model `up_to<Max>` the array holds Max entries, the first n of them used.)
  std::array<std::complex<S>, static_cast<std::size_t>(capacity<N>)> observer_poles{};
  int observer_pole_count = capacity<N>;  ///< n, the model's order

  [[nodiscard]] std::span<const std::complex<S>> poles() const noexcept {
    return std::span<const std::complex<S>>(observer_poles.data(), static_cast<std::size_t>(observer_pole_count));
  }
};

namespace detail::design {

using W = double;
inline constexpr int cap = 64;  // coefficients of every polynomial below

/// p0 + p1 q⁻¹ + … with a fixed capacity.
struct Poly {
  std::array<W, cap> c{};
  int n = 1;  // number of coefficients
};

[[nodiscard]] inline Poly constant(W v) noexcept {
  Poly p;
  p.c[0] = v;
  return p;
}
[[nodiscard]] inline Poly first_order(W c0, W c1) noexcept {  // c0 + c1 q⁻¹
  Poly p;
  p.c[0] = c0;
  p.c[1] = c1;
  p.n = 2;
  return p;
}
/// false when the product would exceed the capacity.
[[nodiscard]] inline bool mul(const Poly& a, const Poly& b, Poly& out) noexcept {
  if (a.n + b.n - 1 > cap) return false;
  Poly r;
  r.n = a.n + b.n - 1;
  for (int i = 0; i < a.n; ++i)
    for (int j = 0; j < b.n; ++j) r.c[static_cast<std::size_t>(i + j)] += a.c[static_cast<std::size_t>(i)] * b.c[static_cast<std::size_t>(j)];
  out = r;
  return true;
}
/// a + s q^(−shift) b; false beyond the capacity.
[[nodiscard]] inline bool add_shifted(const Poly& a, W s, int shift, const Poly& b, Poly& out) noexcept {
  const int n = std::max(a.n, b.n + shift);
  if (n > cap) return false;
  Poly r = a;
  r.n = n;
  for (int j = 0; j < b.n; ++j) r.c[static_cast<std::size_t>(j + shift)] += s * b.c[static_cast<std::size_t>(j)];
  out = r;
  return true;
}
[[nodiscard]] inline std::complex<W> eval(const Poly& p, std::complex<W> w) noexcept {  // at q⁻¹ = w
  std::complex<W> acc(p.c[static_cast<std::size_t>(p.n - 1)], W(0));
  for (int i = p.n - 2; i >= 0; --i) acc = acc * w + p.c[static_cast<std::size_t>(i)];
  return acc;
}
[[nodiscard]] inline W sum(const Poly& p) noexcept {
  W s = 0;
  for (int i = 0; i < p.n; ++i) s += p.c[static_cast<std::size_t>(i)];
  return s;
}
/// Every root of zⁿ P(z⁻¹) inside |z| < radius (Schur–Cohn, core/spectral.hpp).
[[nodiscard]] inline bool stable(const Poly& p, W radius = W(1)) noexcept {
  int lead = 0;
  while (lead < p.n && p.c[static_cast<std::size_t>(lead)] == W(0)) ++lead;
  if (lead == p.n) return true;
  return schur_stable_upto<W, static_cast<std::size_t>(cap - 1)>(
      std::span<const W>(p.c.data() + lead, static_cast<std::size_t>(p.n - lead)), radius);
}
/// Largest root magnitude, by bisection on the Schur–Cohn radius (to 1e−9).
[[nodiscard]] inline W radius(const Poly& p) noexcept {
  W lo = 0, hi = 1;
  while (!stable(p, hi) && hi < W(1e6)) hi *= W(2);
  for (int i = 0; i < 60 && hi - lo > W(1e-9) * hi; ++i) {
    const W mid = (lo + hi) / 2;
    (stable(p, mid) ? hi : lo) = mid;
  }
  return hi;
}

/// A SISO plant as B(q⁻¹)/F(q⁻¹) q^(−delay), in double.
struct Plant {
  Poly b, f;
  int delay = 0;
  W sample_time = 0;
};

/// B/F of a state-space model: F = det(zI − A), B = det(zI − A + BC) − det(zI − A) + D det(zI − A)
/// (matrix determinant lemma), both as polynomials in q⁻¹.
/// det(zI − A) = zⁿ + c_{n−1} zⁿ⁻¹ + … + c₀ for a run-time order n (Faddeev–LeVerrier, as
/// core/spectral.hpp's fixed-size `characteristic_polynomial`): c[n] = 1.
template <int N>
[[nodiscard]] std::array<W, static_cast<std::size_t>(capacity<N>) + 1> characteristic_polynomial_n(
    const Mat<W, N, N>& a) noexcept {
  const Index n = a.rows();
  std::array<W, static_cast<std::size_t>(capacity<N>) + 1> c{};
  c[static_cast<std::size_t>(n)] = W(1);
  Mat<W, N, N> m = zero_matrix<W, N, N>(n, n);
  m.diagonal().setOnes();
  for (Index k = 1; k <= n; ++k) {
    const Mat<W, N, N> am = a * m;
    c[static_cast<std::size_t>(n - k)] = -am.trace() / W(k);
    m = am;
    m.diagonal().array() += c[static_cast<std::size_t>(n - k)];
  }
  return c;
}

template <Scalar S, int N>
[[nodiscard]] Plant plant_of(const DiscreteStateSpace<S, N, 1, 1>& m, int dead_time) noexcept {
  static_assert(capacity<N> + 1 <= cap, "suggest_pid: model order too large for the design's polynomials");
  const Mat<W, N, N> a = m.A().template cast<W>();
  const Mat<W, N, N> abc = a - m.B().template cast<W>() * m.C().template cast<W>();
  const auto fa = characteristic_polynomial_n<N>(a);    // z^n + ... : fa[n] = 1
  const auto fc = characteristic_polynomial_n<N>(abc);
  const W d = W(m.D()(0, 0));
  const int n = static_cast<int>(m.order());
  Plant p;
  p.b.n = p.f.n = n + 1;
  for (int i = 0; i <= n; ++i) {
    const auto k = static_cast<std::size_t>(n - i);
    p.f.c[static_cast<std::size_t>(i)] = fa[k];
    p.b.c[static_cast<std::size_t>(i)] = fc[k] - fa[k] + d * fa[k];
  }
  p.b.c[0] = d;  // exact: 1 − 1 + D
  p.delay = dead_time;
  p.sample_time = W(m.sample_time());
  return p;
}

template <Scalar S, int MC>
[[nodiscard]] Plant plant_of(const Polynomial<S, MC>& b, const Polynomial<S, MC>& f, int dead_time, W t) noexcept {
  static_assert(MC <= cap, "suggest_pid: polynomial capacity too large for the design");
  Plant p;
  p.b.n = static_cast<int>(b.size());
  p.f.n = static_cast<int>(f.size());
  for (int i = 0; i < p.b.n; ++i) p.b.c[static_cast<std::size_t>(i)] = W(b[i]);
  for (int i = 0; i < p.f.n; ++i) p.f.c[static_cast<std::size_t>(i)] = W(f[i]) / W(f[0]);
  for (int i = 0; i < p.b.n; ++i) p.b.c[static_cast<std::size_t>(i)] /= W(f[0]);
  p.delay = dead_time;
  p.sample_time = t;
  return p;
}

/// Gains of one candidate, in double.
struct PidGains {
  W kp = 0, ki = 0, kd = 0, tf = 0;
};

/// C = Nc/Dc of `Pid` (trapezoidal integral, Tustin derivative filter) in q⁻¹.
inline void controller_polys(const PidGains& g, W t, Poly& nc, Poly& dc) noexcept {
  const bool has_i = g.ki > W(0), has_d = g.kd > W(0);
  const Poly di = has_i ? first_order(1, -1) : constant(1);
  const W ad = has_d ? (2 * g.tf - t) / (2 * g.tf + t) : W(0);
  const W bd = has_d ? 2 * g.kd / (2 * g.tf + t) : W(0);
  const Poly dd = has_d ? first_order(1, -ad) : constant(1);
  (void)mul(di, dd, dc);
  Poly n = dc;
  for (int i = 0; i < n.n; ++i) n.c[static_cast<std::size_t>(i)] *= g.kp;
  if (has_i) {
    Poly ti;
    (void)mul(first_order(g.ki * t / 2, g.ki * t / 2), dd, ti);
    (void)add_shifted(n, 1, 0, ti, n);
  }
  if (has_d) {
    Poly td;
    (void)mul(first_order(bd, -bd), di, td);
    (void)add_shifted(n, 1, 0, td, n);
  }
  nc = n;
}

/// The PID's phase per unit kp at x = ΩTd: C/kp = 1 + 1/(jαx) + jx/(1 + jΩTf).
[[nodiscard]] inline std::complex<W> pid_shape(W x, W omega, W alpha, W n_filter, W t) noexcept {
  const W td = x / omega;
  const W tf = std::max(td / n_filter, t / 2);
  const std::complex<W> j(0, 1);
  return W(1) + W(1) / (j * alpha * x) + j * x / (W(1) + j * omega * tf);
}

struct Candidate {
  bool ok = false;
  PidGains g;
  W ms = 0, pm_deg = 0, radius = 0;
};

/// One candidate crossover `wc` [rad/s]: gains from the rule, then the checks.
template <Scalar S>
[[nodiscard]] Candidate pid_at(const Plant& p, int d, W wc, const PidSpec<S>& spec) noexcept {
  const W t = p.sample_time;
  Candidate out;
  const W theta = wc * t;
  const std::complex<W> w = std::polar(W(1), -theta);
  std::complex<W> gd = eval(p.b, w) / eval(p.f, w) * std::pow(w, d);
  const W pm = W(spec.phase_margin_deg) * std::numbers::pi_v<W> / 180;
  const std::complex<W> c = std::polar(W(1) / std::abs(gd), -std::numbers::pi_v<W> + pm - std::arg(gd));
  W phic = std::arg(c);  // (−π, π]
  const W omega = 2 / t * std::tan(theta / 2);
  PidGains g;
  const W half_pi = std::numbers::pi_v<W> / 2;
  if (phic <= -half_pi || phic > W(0.49) * std::numbers::pi_v<W>) {
    if (phic > W(0)) return out;  // needs more lead than any PID has
    g.ki = omega * std::abs(c);   // pure I
  } else if (phic <= W(0) && spec.structure != PidStructure::pid) {
    g.kp = c.real();
    g.ki = -omega * c.imag();
  } else {
    if (spec.structure == PidStructure::pi) return out;
    const W alpha = W(spec.ti_over_td), nf = W(spec.filter_n);
    // arg(C/kp) rises from −π/2 (x → 0) to a maximum: bracket the first crossing of φc.
    W xlo = W(1e-4), xhi = 0;
    W x = xlo;
    for (int i = 0; i < 320; ++i, x *= W(1.05)) {
      if (std::arg(pid_shape(x, omega, alpha, nf, t)) >= phic) {
        xhi = x;
        break;
      }
      xlo = x;
    }
    if (xhi == W(0)) return out;
    for (int i = 0; i < 60; ++i) {
      const W mid = std::sqrt(xlo * xhi);
      (std::arg(pid_shape(mid, omega, alpha, nf, t)) >= phic ? xhi : xlo) = mid;
    }
    const W xs = std::sqrt(xlo * xhi);
    const W td = xs / omega;
    g.kp = std::abs(c) / std::abs(pid_shape(xs, omega, alpha, nf, t));
    g.ki = g.kp / (alpha * td);
    g.kd = g.kp * td;
    g.tf = std::max(td / nf, t / 2);
  }
  if (!(g.kp >= W(0)) || !(g.ki >= W(0)) || !(g.kd >= W(0)) || !std::isfinite(g.kp + g.ki + g.kd)) return out;
  if (g.kp == W(0) && g.ki == W(0)) return out;
  // Closed loop: Dc F + q^(−d) Nc B.
  Poly nc, dc, cf, cb, ch;
  controller_polys(g, t, nc, dc);
  if (!mul(dc, p.f, cf) || !mul(nc, p.b, cb) || !add_shifted(cf, 1, d, cb, ch)) return out;
  if (!stable(ch)) return out;
  // Sensitivity peak on a log grid up to Nyquist (controller as Nc/Dc: exact at every θ).
  const W fs = 1 / t;
  const W f0 = fs * W(1e-5), ratio = std::pow(W(0.5) / W(1e-5), W(1) / W(1499));
  W ms = 0, f = f0;
  for (int i = 0; i < 1500; ++i, f *= ratio) {
    const std::complex<W> wi = std::polar(W(1), -2 * std::numbers::pi_v<W> * std::min(f, fs / 2) * t);
    const std::complex<W> l = eval(p.b, wi) / eval(p.f, wi) * std::pow(wi, d) * eval(nc, wi) / eval(dc, wi);
    ms = std::max(ms, W(1) / std::abs(W(1) + l));
  }
  if (!(ms <= W(spec.max_sensitivity))) return out;
  const std::complex<W> lc = gd * eval(nc, w) / eval(dc, w);
  out.ok = true;
  out.g = g;
  out.ms = ms;
  out.pm_deg = (std::numbers::pi_v<W> + std::arg(lc)) * 180 / std::numbers::pi_v<W>;
  out.radius = radius(ch);
  return out;
}

template <Scalar S>
[[nodiscard]] Status check_pid_spec(const PidSpec<S>& s) noexcept {
  constexpr const char* who = "suggest_pid";
  if (!is_finite(s.crossover_hz) || s.crossover_hz < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": crossover_hz = ", s.crossover_hz, " must be finite and >= 0 (0: default)");
  if (!(s.phase_margin_deg > S(0) && s.phase_margin_deg < S(90)))
    return make_error(ErrorCode::invalid_argument, who, ": phase_margin_deg = ", s.phase_margin_deg, " must be in (0, 90)");
  if (!(s.max_sensitivity > S(1)) || !is_finite(s.max_sensitivity))
    return make_error(ErrorCode::invalid_argument, who, ": max_sensitivity = ", s.max_sensitivity, " must be finite and > 1");
  if (s.loop_delay < 0) return make_error(ErrorCode::invalid_argument, who, ": loop_delay = ", s.loop_delay, " must be >= 0");
  if (!(s.ti_over_td > S(0)) || !is_finite(s.ti_over_td))
    return make_error(ErrorCode::invalid_argument, who, ": ti_over_td = ", s.ti_over_td, " must be finite and > 0");
  if (!(s.filter_n > S(0)) || !is_finite(s.filter_n))
    return make_error(ErrorCode::invalid_argument, who, ": filter_n = ", s.filter_n, " must be finite and > 0");
  if (!s.limits.valid())
    return make_error(ErrorCode::invalid_argument, who, ": limits [", s.limits.lo, ", ", s.limits.hi, "] are not a range");
  return {};
}

template <Scalar S>
[[nodiscard]] Result<PidSuggestion<S>> suggest_pid(const Plant& p, const PidSpec<S>& spec) noexcept {
  constexpr const char* who = "suggest_pid";
  MAGCTL_TRY(check_pid_spec(spec));
  const W t = p.sample_time;
  if (!(t > W(0)) || !std::isfinite(t))
    return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", t, " must be finite and > 0");
  if (p.delay < 0) return make_error(ErrorCode::invalid_argument, who, ": dead time = ", p.delay, " must be >= 0");
  for (int i = 0; i < p.b.n; ++i)
    if (!std::isfinite(p.b.c[static_cast<std::size_t>(i)]))
      return make_error(ErrorCode::non_finite, who, ": numerator coefficient ", i, " is not finite");
  for (int i = 0; i < p.f.n; ++i)
    if (!std::isfinite(p.f.c[static_cast<std::size_t>(i)]))
      return make_error(ErrorCode::non_finite, who, ": denominator coefficient ", i, " is not finite");
  if (!stable(p.f))
    return make_error(ErrorCode::unstable, who, ": the model has a pole with |z| = ", radius(p.f),
                      " >= 1; the loop-shaping rule needs a stable model (stabilise it first)");
  const W dc = sum(p.b) / sum(p.f);
  W scale = 0;
  for (int i = 0; i < p.b.n; ++i) scale += std::abs(p.b.c[static_cast<std::size_t>(i)]);
  if (!(std::abs(sum(p.b)) > W(1e-9) * scale))
    return make_error(ErrorCode::invalid_argument, who, ": the model's DC gain B(1)/F(1) = ", dc,
                      " is zero: no integral action can hold a set point");
  if (dc < W(0))
    return make_error(ErrorCode::invalid_argument, who, ": the model's DC gain = ", dc,
                      " is negative; the PID's gains are >= 0: negate the measurement or the command");
  const int d = p.delay + spec.loop_delay;
  if (d + p.b.n + 2 > cap) return make_error(ErrorCode::size_mismatch, who, ": dead time + loop delay = ", d, " too long");
  const W fs = 1 / t;
  const W f_top = spec.crossover_hz > S(0) ? W(spec.crossover_hz) : W(0.45) * fs;
  if (f_top >= fs / 2)
    return make_error(ErrorCode::invalid_argument, who, ": crossover_hz = ", f_top, " must be below the Nyquist frequency ",
                      fs / 2);
  // Every candidate crossover from f_top down to 10⁻⁴ fs (ratio 0.97); keep the largest ki.
  Candidate best;
  W f_best = 0;
  for (W fc = f_top; fc > W(1e-4) * fs; fc *= W(0.97)) {
    const Candidate cand = pid_at(p, d, 2 * std::numbers::pi_v<W> * fc, spec);
    if (cand.ok && (!best.ok || cand.g.ki > best.g.ki)) {
      best = cand;
      f_best = fc;
    }
  }
  if (best.ok) {
    const Candidate& cand = best;
    const W fc = f_best;
    PidSuggestion<S> s;
    s.params.kp = S(cand.g.kp);
    s.params.ki = S(cand.g.ki);
    s.params.kd = S(cand.g.kd);
    s.params.sample_time = S(t);
    s.params.filter_tf = S(cand.g.kd > W(0) ? cand.g.tf : W(0));
    s.params.integral_rule = IntegralRule::trapezoidal;
    W tt;  // back-calculation tracking time (Åström & Hägglund 2006, ch. 3)
    if (cand.g.kp == W(0)) {
      tt = 1 / (2 * std::numbers::pi_v<W> * fc);
    } else if (cand.g.kd > W(0)) {
      tt = std::sqrt((cand.g.kp / cand.g.ki) * (cand.g.kd / cand.g.kp));
    } else {
      tt = cand.g.ki > W(0) ? cand.g.kp / cand.g.ki : W(1) / (2 * std::numbers::pi_v<W> * fc);
    }
    s.params.kt = S(std::min(W(1) / tt, W(1) / t) * W(0.999999));
    s.params.limits = spec.limits;
    s.crossover_hz = S(fc);
    s.phase_margin_deg = S(cand.pm_deg);
    s.max_sensitivity = S(cand.ms);
    s.closed_loop_radius = S(cand.radius);
    s.loop_delay = d;
    return s;
  }
  return make_error(ErrorCode::not_converged, who, ": no crossover in [", W(1e-4) * fs, ", ", f_top,
                    "] Hz gives a stable loop with phase margin ", spec.phase_margin_deg, " deg and Ms <= ",
                    spec.max_sensitivity, " (resonances above the crossover? try PidStructure::pi or a lower crossover)");
}

/// S = Num/Den e for the surface of `p` (order `Order`), in q⁻¹.
template <int Order, Scalar S>
[[nodiscard]] Result<std::array<Poly, 2>> surface_polys(const SlidingSurfaceParams<S>& p) noexcept {
  auto surf = SlidingSurface<S, Order>::make(p);
  if (!surf) return surf.error();
  const auto wts = surf->weights();  // w_I, w_0, w_1, w_2
  const W t = W(p.sample_time), tau = W(p.derivative_time_constant);
  const W a = tau / (tau + t), b = 1 / (tau + t);
  const W wi = W(wts[0]), w0 = W(wts[1]), w1 = W(wts[2]), w2 = W(wts[3]);
  const Poly di = wi != W(0) ? first_order(1, -1) : constant(1);
  const int m = w2 != W(0) ? 2 : (w1 != W(0) ? 1 : 0);
  Poly dd = constant(1);
  for (int i = 0; i < m; ++i) (void)mul(dd, first_order(1, -a), dd);
  Poly den;
  (void)mul(di, dd, den);
  Poly num = den;
  for (int i = 0; i < num.n; ++i) num.c[static_cast<std::size_t>(i)] *= w0;
  if (wi != W(0)) {
    const Poly ni = p.integration == Integration::trapezoid ? first_order(wi * t / 2, wi * t / 2) : constant(wi * t);
    Poly x;
    (void)mul(ni, dd, x);
    (void)add_shifted(num, 1, 0, x, num);
  }
  const Poly diff = first_order(b, -b);  // b (1 − q⁻¹)
  if (m >= 1 && w1 != W(0)) {
    Poly x = diff;
    if (m == 2) (void)mul(x, first_order(1, -a), x);
    (void)mul(x, di, x);
    for (int i = 0; i < x.n; ++i) x.c[static_cast<std::size_t>(i)] *= w1;
    (void)add_shifted(num, 1, 0, x, num);
  }
  if (m == 2) {
    Poly x;
    (void)mul(diff, diff, x);
    (void)mul(x, di, x);
    for (int i = 0; i < x.n; ++i) x.c[static_cast<std::size_t>(i)] *= w2;
    (void)add_shifted(num, 1, 0, x, num);
  }
  return std::array<Poly, 2>{num, den};
}

/// g* of Den + g q^(−(1+h)) Num: the first slope above a stable one where a root leaves |z| < 1.
[[nodiscard]] inline W critical_slope(const Poly& num, const Poly& den, int h, W t) noexcept {
  const auto stable_at = [&](W g) {
    Poly c;
    return add_shifted(den, g, 1 + h, num, c) && stable(c);
  };
  W lo = t;
  int k = 0;
  while (!stable_at(lo) && k++ < 80) lo /= 2;
  if (k > 80) return W(0);
  W hi = lo * 2;
  k = 0;
  while (stable_at(hi) && k++ < 200) {
    lo = hi;
    hi *= 2;
  }
  if (k > 200) return std::numeric_limits<W>::infinity();
  for (int i = 0; i < 80; ++i) {
    const W mid = (lo + hi) / 2;
    (stable_at(mid) ? lo : hi) = mid;
  }
  return (lo + hi) / 2;
}

}  // namespace detail::design

/// PID starting values for `model` behind `dead_time` samples (see the file comment).
template <Scalar S, int N>
[[nodiscard]] Result<PidSuggestion<S>> suggest_pid(const DiscreteStateSpace<S, N, 1, 1>& model, int dead_time,
                                                   const PidSpec<S>& spec = {}) noexcept {
  return detail::design::suggest_pid(detail::design::plant_of(model, dead_time), spec);
}

/// PID starting values for a realisation (its system behind its dead time).
template <Scalar S, int N>
[[nodiscard]] Result<PidSuggestion<S>> suggest_pid(const Realisation<S, N>& model, const PidSpec<S>& spec = {}) noexcept {
  return suggest_pid(model.system, model.dead_time, spec);
}

/// PID starting values for y = B/F u(t − nk), sampled every `sample_time` seconds.
template <Scalar S, int MC, int MD>
[[nodiscard]] Result<PidSuggestion<S>> suggest_pid(const TransferFunction<S, MC, MD>& model, S sample_time,
                                                   const PidSpec<S>& spec = {}) noexcept {
  return detail::design::suggest_pid(
      detail::design::plant_of(model.numerator(), model.denominator(), model.delay(), detail::design::W(sample_time)),
      spec);
}

/// φ* = |d| K/g* for the surface `surface` (order `Order`), preview horizon h and input gain d
/// (see the file comment): the narrowest boundary layer whose linear loop is stable.
template <int Order = 2, Scalar S>
[[nodiscard]] Result<S> critical_boundary_layer(const SlidingSurfaceParams<S>& surface, int horizon, S input_gain,
                                                S gain) noexcept {
  constexpr const char* who = "critical_boundary_layer";
  if (horizon < 0) return make_error(ErrorCode::invalid_argument, who, ": horizon = ", horizon, " must be >= 0");
  if (!is_finite(input_gain) || input_gain == S(0))
    return make_error(ErrorCode::invalid_argument, who, ": input_gain d = ", input_gain, " must be finite and nonzero");
  if (!is_finite(gain) || gain < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": gain K = ", gain, " must be finite and >= 0");
  auto polys = detail::design::surface_polys<Order>(surface);
  if (!polys) return polys.error();
  if ((*polys)[1].n + horizon + (*polys)[0].n + 1 > detail::design::cap)
    return make_error(ErrorCode::size_mismatch, who, ": horizon = ", horizon, " too long");
  const detail::design::W g = detail::design::critical_slope((*polys)[0], (*polys)[1], horizon,
                                                             detail::design::W(surface.sample_time));
  if (!(g > 0) || !std::isfinite(g))
    return make_error(ErrorCode::unstable, who, ": no stable slope found for this surface (g* = ", g, ")");
  return S(std::abs(detail::design::W(input_gain)) * detail::design::W(gain) / g);
}

/// Sliding-mode starting values for `model` (with its dead time as delay states if it has
/// one, D = 0) and observer poles (see the file comment).
template <int Order = 2, Scalar S, int N>
[[nodiscard]] Result<SlidingModeSuggestion<S, N>> suggest_sliding_mode(const DiscreteStateSpace<S, N, 1, 1>& model,
                                                                       const SlidingModeSpec<S>& spec = {}) noexcept {
  using W = detail::design::W;
  constexpr const char* who = "suggest_sliding_mode";
  auto eq = EquivalentControl<S, N>::make(model);
  if (!eq) return eq.error();
  const int h = eq->horizon();
  const W t = W(model.sample_time());
  if (!is_finite(spec.error_bandwidth_hz) || spec.error_bandwidth_hz < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": error_bandwidth_hz = ", spec.error_bandwidth_hz,
                      " must be finite and >= 0 (0: default)");
  const W lambda = spec.error_bandwidth_hz > S(0) ? 2 * std::numbers::pi_v<W> * W(spec.error_bandwidth_hz)
                                                  : std::numbers::pi_v<W> / t / (10 * (1 + h));
  if (!(lambda * t <= W(1)))
    return make_error(ErrorCode::invalid_argument, who, ": error_bandwidth_hz = ", spec.error_bandwidth_hz,
                      " gives lambda T = ", lambda * t, " > 1: the discrete surface no longer approximates (d/dt + lambda)");
  if (!spec.limits.valid())
    return make_error(ErrorCode::invalid_argument, who, ": limits [", spec.limits.lo, ", ", spec.limits.hi, "] are not a range");
  if (!is_finite(spec.disturbance_bound) || spec.disturbance_bound < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": disturbance_bound = ", spec.disturbance_bound,
                      " must be finite and >= 0 (0: 5 % of half the command range)");
  W delta = W(spec.disturbance_bound);
  if (delta == W(0)) {
    if (!is_finite(spec.limits.lo) || !is_finite(spec.limits.hi) || !(spec.limits.hi > spec.limits.lo))
      return make_error(ErrorCode::invalid_argument, who,
                        ": disturbance_bound not given and the limits are not a finite range to take 5 % of");
    delta = W(0.05) * (W(spec.limits.hi) - W(spec.limits.lo)) / 2;
  }
  if (!(spec.reaching_margin > S(0)) || !is_finite(spec.reaching_margin))
    return make_error(ErrorCode::invalid_argument, who, ": reaching_margin = ", spec.reaching_margin, " must be finite and > 0");
  if (!(spec.layer_margin > S(1)) || !is_finite(spec.layer_margin))
    return make_error(ErrorCode::invalid_argument, who, ": layer_margin = ", spec.layer_margin,
                      " must be finite and > 1 (phi below phi* chatters)");
  if (!(spec.observer_speed > S(0)) || !is_finite(spec.observer_speed))
    return make_error(ErrorCode::invalid_argument, who, ": observer_speed = ", spec.observer_speed, " must be finite and > 0");
  SlidingModeSuggestion<S, N> s;
  s.params.surface.lambda = S(lambda);
  s.params.surface.integral = spec.integral;
  s.params.surface.derivative_time_constant = spec.derivative_time_constant;
  s.params.surface.integration = spec.integration;
  s.params.surface.sample_time = model.sample_time();
  const W k = (1 + W(spec.reaching_margin)) * delta;
  auto phi_star = critical_boundary_layer<Order>(s.params.surface, h, eq->input_gain(), S(k));
  if (!phi_star) return phi_star.error();
  s.critical_boundary_layer = *phi_star;
  s.critical_slope = S(std::abs(W(eq->input_gain())) * k / W(*phi_star));
  s.params.switching.gain = S(k);
  s.params.switching.boundary_layer = S(W(spec.layer_margin) * W(*phi_star));
  s.horizon = h;
  s.input_gain = eq->input_gain();
  const W z = std::clamp(std::exp(-W(spec.observer_speed) * lambda * t), W(0.05), W(0.95));  // z0
  s.observer_pole_count = static_cast<int>(model.order());
  for (int i = 0; i < s.observer_pole_count; ++i)
    s.observer_poles[static_cast<std::size_t>(i)] = std::complex<S>(S(std::pow(z, 1 + W(i) / 4)), S(0));
  return s;
}

}  // namespace magctl
