#pragma once
/// \file control/repetitive_design.hpp
/// Offline design help for control/repetitive.hpp: the stability check of a plug-in repetitive
/// memory on a given feedback loop, and a suggestion of the phase lead m and the gain kr.
///
/// The memory sits at the controller's output (u = u_fb + u_rc), so what it learns through is
/// the process sensitivity, the map from u_rc to y:
///
///     P(e^{jω}) = G / (1 + G C)            G: plant, C: feedback controller (u_fb = C (r − y))
///
/// and, with u_rc(k) = Q [u_rc(k − N) + kr e(k − N + m)], the period-to-period error map is
///
///     R(ω) = Q(e^{jω}) · (1 − kr e^{jωm} P(e^{jω})),   stable if |R(ω)| < 1 for all ω
///
/// (Tomizuka, Tsao & Chew, ASME JDSMC 111, 1989, eq. 10, the small-gain condition of the
/// memory loop 1 − Q z^−N (1 − kr z^m P); Hara et al., IEEE TAC 33(7), 1988, Thm. 3 for the
/// modified memory). With the memory at the reference instead (Tomizuka's plug-in), T = GC/(1+GC)
/// takes P's place; `analyse_repetitive` accepts any path, so either form can be checked.
///
/// **The DC point.** With an integrating C, P(1) = 0 and R(0) = Q(1) = 1: the memory's mean and
/// the integrator can trade a constant between them, a mode at z = 1 that neither grows nor
/// shows in e. Near DC such a C makes P ≈ jω/ki, |1 − kr e^{jωm} P| > 1, and no design with
/// Q(1) = 1 passes; a leaky Q, Q(1) = ρ < 1 (control/repetitive.hpp), bounds |R| by ρ there. The memory's poles lie near the harmonics e^{j2πk/N}, so the check evaluates
/// ω from half the fundamental, π/N, to π (a uniform grid plus every harmonic exactly); R at
/// ω = 0 is reported apart (`dc_value`).
///
///     margin = 1 − max |R(ω)|  over ω ∈ [π/N, π];   check: margin > 0 (else ErrorCode::unstable)
///
/// Suggestion: m minimises the phase of e^{jωm} P(e^{jω}) over Q's passband (|Q| ≥ 1/2),
/// weighted by |P|, so that the learning step points along −e; then kr is the largest gain
/// whose margin is at least `min_margin` (a scan of 200 gains up to 2/max|P|, refined by
/// bisection).
///
/// The plant is a `DiscreteStateSpace<S, N, 1, 1>` of fixed order N or of run-time order
/// (N = `up_to<Max>`, as `realise_minimal<Max>` returns for an identified model), a
/// `TransferFunction`, or any callable θ → std::complex<S> (θ = ωT in rad/sample); the
/// controller any callable θ → C(e^{jθ})
/// (`pid_response(params)` for `Pid`). Offline: O(grid · leads), may allocate nothing but is
/// not meant for the sample loop.

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <type_traits>

#include "magctl/control/pid.hpp"
#include "magctl/control/repetitive.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/analysis.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"

namespace magctl {

/// The outcome of a stability check.
template <Scalar S>
struct RepetitiveReport {
  S margin = 0;              ///< 1 − max |R(ω)| over [π/N, π]
  S worst_value = 0;         ///< max |R(ω)|
  S worst_omega = 0;         ///< where, rad/sample
  S worst_frequency_hz = 0;  ///< where, Hz (ω fs / 2π)
  S dc_value = 0;            ///< |R(0)| (1 with an integrating controller)
  int points = 0;            ///< frequencies evaluated
};

/// A proposed (m, kr) with its report.
template <Scalar S>
struct RepetitiveSuggestion {
  int lead = 0;
  S gain = 0;
  RepetitiveReport<S> report{};
};

/// Options of the check and the suggestion.
template <Scalar S>
struct RepetitiveDesignOptions {
  S sample_rate_hz = 0;  ///< fs for the Hz in reports; 0: the state-space model's (required for others)
  int grid = 4096;       ///< uniform points over [π/N, π], ≥ 16
  S min_margin = S(0.1); ///< suggestion: the margin kr must keep, in (0, 1)
  int max_lead = -1;     ///< suggestion: largest m tried (−1: ⌊N⌋ − H − 1)
};

/// The feedback part of a `Pid` (b and c do not enter it), C(e^{jθ}) = kp + I(z) + D(z):
/// I = ki T (ci0 + ci1 z^−1)/(1 − z^−1) per the integral rule, D = bd (1 − z^−1)/(1 − ad z^−1)
/// with pid.hpp's Tustin filter. Infinite at θ = 0 when ki > 0.
template <Scalar S>
[[nodiscard]] auto pid_response(const PidParams<S>& p) noexcept {
  const S t = p.sample_time;
  S tf = p.filter_tf;
  if (p.filter_n > S(0) && p.kd > S(0) && p.kp > S(0)) tf = p.kd / (p.kp * p.filter_n);
  const S tf_eff = tf > S(0) ? tf : t / S(2);
  const S ad = (S(2) * tf_eff - t) / (S(2) * tf_eff + t);
  const S bd = S(2) * p.kd / (S(2) * tf_eff + t);
  S ci0 = 0, ci1 = 0;
  switch (p.integral_rule) {
    case IntegralRule::forward_euler: ci1 = p.ki * t; break;
    case IntegralRule::backward_euler: ci0 = p.ki * t; break;
    case IntegralRule::trapezoidal: ci0 = ci1 = p.ki * t / S(2); break;
  }
  const S kp = p.kp;
  return [=](S theta) noexcept -> std::complex<S> {
    const std::complex<S> zi = std::polar(S(1), -theta);  // z^−1
    const std::complex<S> one(S(1), S(0));
    std::complex<S> c(kp, S(0));
    if (ci0 != S(0) || ci1 != S(0)) {
      if (theta == S(0)) return {std::numeric_limits<S>::infinity(), S(0)};
      c += (ci0 + ci1 * zi) / (one - zi);
    }
    c += bd * (one - zi) / (one - ad * zi);
    return c;
  };
}

namespace detail {
/// G(e^{jθ}) of a state-space plant; N is a fixed order or a capacity `up_to<Max>` (negative).
template <Scalar S, int N>
[[nodiscard]] std::complex<S> repetitive_plant_at(const DiscreteStateSpace<S, N, 1, 1>& g, S theta) noexcept {
  const S nyquist = S(1) / (S(2) * g.sample_time());
  const S f = std::min(theta / (S(2) * std::numbers::pi_v<S> * g.sample_time()), nyquist);
  auto r = frequency_response(g, f);
  return r.ok() ? r.value() : std::complex<S>(std::numeric_limits<S>::quiet_NaN(), S(0));
}
template <Scalar S, class TF>
  requires requires(const TF& tf, S th) { tf.response_at_angle(th); }
[[nodiscard]] std::complex<S> repetitive_plant_at(const TF& g, S theta) noexcept {
  return g.response_at_angle(theta);
}
template <Scalar S, class F>
  requires std::is_invocable_r_v<std::complex<S>, const F&, S>
[[nodiscard]] std::complex<S> repetitive_plant_at(const F& g, S theta) noexcept {
  return g(theta);
}
/// True for a SISO `DiscreteStateSpace` of any order, fixed or `up_to<Max>` (its sample time names Hz).
template <class G>
struct is_state_space : std::false_type {};
template <Scalar S, int N>
struct is_state_space<DiscreteStateSpace<S, N, 1, 1>> : std::true_type {};

template <Scalar S>
[[nodiscard]] bool finite_complex(std::complex<S> v) noexcept {
  return std::isfinite(v.real()) && std::isfinite(v.imag());
}
}  // namespace detail

/// P(θ) = G/(1 + G C): a callable θ → std::complex<S>; P = 0 where C is infinite (an integrator
/// at θ = 0). Holds copies of both.
template <Scalar S, class Plant, class Ctrl>
[[nodiscard]] auto learning_path(const Plant& plant, Ctrl controller) {
  return [plant, controller](S theta) noexcept -> std::complex<S> {
    const std::complex<S> g = detail::repetitive_plant_at<S>(plant, theta);
    const std::complex<S> c = controller(theta);
    if (!detail::finite_complex(c)) return {S(0), S(0)};
    return g / (S(1) + g * c);
  };
}

/// |R(ω)| = |Q (1 − kr e^{jωm} path(ω))| over [π/N, π] for any path (P or T). Errors: bad
/// period, grid, rate, a non-finite gain, or a non-finite path value (names ω).
template <Scalar S, std::size_t H, class Path>
[[nodiscard]] Result<RepetitiveReport<S>> analyse_repetitive(const Path& path, S period, S gain, int lead,
                                                             const std::array<S, H + 1>& q, S sample_rate_hz,
                                                             int grid = 4096) noexcept {
  if (!std::isfinite(period) || !(period >= S(2)))
    return make_error(ErrorCode::invalid_argument, "analyse_repetitive: period = ", period, " must be >= 2 samples");
  if (!std::isfinite(gain)) return make_error(ErrorCode::non_finite, "analyse_repetitive: gain = ", gain, " must be finite");
  if (grid < 16) return make_error(ErrorCode::invalid_argument, "analyse_repetitive: grid = ", grid, " must be >= 16");
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > S(0)))
    return make_error(ErrorCode::invalid_argument, "analyse_repetitive: sample_rate_hz = ", sample_rate_hz, " must be > 0");
  const S pi = std::numbers::pi_v<S>;
  const S lo = pi / period;
  RepetitiveReport<S> rep{};
  rep.worst_value = -S(1);
  const auto value = [&](S theta) noexcept {
    const std::complex<S> p = path(theta);
    const std::complex<S> lead_p = std::polar(S(1), theta * static_cast<S>(lead)) * p;
    return std::abs(detail::repetitive_q_response<S, H>(q, theta) * (S(1) - gain * lead_p));
  };
  const auto visit = [&](S theta) noexcept -> bool {
    const S v = value(theta);
    if (!std::isfinite(v)) return false;
    ++rep.points;
    if (v > rep.worst_value) {
      rep.worst_value = v;
      rep.worst_omega = theta;
    }
    return true;
  };
  for (int i = 0; i <= grid; ++i) {
    const S theta = lo + (pi - lo) * static_cast<S>(i) / static_cast<S>(grid);
    if (!visit(theta))
      return make_error(ErrorCode::non_finite, "analyse_repetitive: the loop's response at omega = ", theta,
                        " rad/sample (", theta * sample_rate_hz / (S(2) * pi), " Hz) is not finite");
  }
  for (int k = 1; S(2) * pi * static_cast<S>(k) / period <= pi; ++k) {
    const S theta = S(2) * pi * static_cast<S>(k) / period;
    if (!visit(theta))
      return make_error(ErrorCode::non_finite, "analyse_repetitive: the loop's response at harmonic ", k, " is not finite");
  }
  rep.dc_value = std::abs(detail::repetitive_q_response<S, H>(q, S(0)) * (S(1) - gain * path(S(0))));
  rep.margin = S(1) - rep.worst_value;
  rep.worst_frequency_hz = rep.worst_omega * sample_rate_hz / (S(2) * pi);
  return rep;
}

namespace detail {
template <Scalar S, class Plant>
[[nodiscard]] Result<S> repetitive_rate(const Plant& plant, S given) noexcept {
  if (given > S(0)) return given;
  if constexpr (is_state_space<Plant>::value) {
    return S(1) / plant.sample_time();
  } else {
    return make_error(ErrorCode::invalid_argument,
                      "repetitive design: sample_rate_hz = 0 needs a state-space plant (give options.sample_rate_hz)");
  }
}
}  // namespace detail

/// The check of a design: its report, or ErrorCode::unstable naming the frequency and |R| there
/// when margin ≤ 0.
template <Scalar S, std::size_t H, class Plant, class Ctrl>
[[nodiscard]] Result<RepetitiveReport<S>> check_repetitive(const Plant& plant, const Ctrl& controller,
                                                           const RepetitiveParams<S, H>& rc,
                                                           const RepetitiveDesignOptions<S>& options = {}) {
  auto fs = detail::repetitive_rate<S>(plant, options.sample_rate_hz);
  if (!fs.ok()) return fs.error();
  auto rep = analyse_repetitive<S, H>(learning_path<S>(plant, controller), rc.period, rc.gain, rc.lead, rc.q,
                                      fs.value(), options.grid);
  if (!rep.ok()) return rep.error();
  const RepetitiveReport<S>& r = rep.value();
  if (!(r.margin > S(0)))
    return make_error(ErrorCode::unstable, "check_repetitive: |Q (1 - kr z^m P)| = ", r.worst_value, " >= 1 at ",
                      r.worst_frequency_hz, " Hz (", r.worst_omega, " rad/sample) with kr = ", rc.gain,
                      ", m = ", rc.lead, ": the memory grows period over period");
  return rep;
}

/// Proposes m (phase match over Q's passband) and the largest kr with margin ≥ min_margin.
/// Error unstable if no gain keeps that margin (the best margin found is named).
template <Scalar S, std::size_t H, class Plant, class Ctrl>
[[nodiscard]] Result<RepetitiveSuggestion<S>> suggest_repetitive(const Plant& plant, const Ctrl& controller, S period,
                                                                 const std::array<S, H + 1>& q,
                                                                 const RepetitiveDesignOptions<S>& options = {}) {
  auto fs = detail::repetitive_rate<S>(plant, options.sample_rate_hz);
  if (!fs.ok()) return fs.error();
  if (!(options.min_margin > S(0)) || !(options.min_margin < S(1)))
    return make_error(ErrorCode::invalid_argument, "suggest_repetitive: min_margin = ", options.min_margin,
                      " must lie in (0, 1)");
  if (!std::isfinite(period) || !(period >= S(2 * H + 2)))
    return make_error(ErrorCode::invalid_argument, "suggest_repetitive: period = ", period, " must be >= ", 2 * H + 2);
  const int top = static_cast<int>(std::floor(period)) - static_cast<int>(H) - 1;
  const int max_lead = options.max_lead < 0 ? top : std::min(options.max_lead, top);
  const auto path = learning_path<S>(plant, controller);
  const S pi = std::numbers::pi_v<S>;
  const S lo = pi / period;
  const int grid = std::max(options.grid, 16);

  // m: the |P|-weighted mean |arg(e^{jθm} P)| over the passband, smallest.
  int best_lead = 0;
  S best_cost = std::numeric_limits<S>::infinity();
  S p_max = S(0);
  for (int m = 0; m <= max_lead; ++m) {
    S cost = S(0);
    for (int i = 0; i <= grid; ++i) {
      const S theta = lo + (pi - lo) * static_cast<S>(i) / static_cast<S>(grid);
      if (std::abs(detail::repetitive_q_response<S, H>(q, theta)) < S(0.5)) continue;
      const std::complex<S> p = path(theta);
      if (!detail::finite_complex(p))
        return make_error(ErrorCode::non_finite, "suggest_repetitive: the loop's response at omega = ", theta,
                          " rad/sample is not finite");
      p_max = std::max(p_max, std::abs(p));
      cost += std::abs(p) * std::abs(std::arg(std::polar(S(1), theta * static_cast<S>(m)) * p));
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_lead = m;
    }
  }
  if (!(p_max > S(0)))
    return make_error(ErrorCode::invalid_argument, "suggest_repetitive: the learning path is zero over Q's passband");

  const auto margin_at = [&](S kr) {
    auto r = analyse_repetitive<S, H>(path, period, kr, best_lead, q, fs.value(), grid);
    return r.ok() ? r.value().margin : -std::numeric_limits<S>::infinity();
  };
  constexpr int scan = 200;
  const S kr_top = S(2) / p_max;
  S feasible = S(0), best_margin = -std::numeric_limits<S>::infinity(), best_kr = S(0);
  int last = -1;
  for (int j = 1; j <= scan; ++j) {
    const S kr = kr_top * static_cast<S>(j) / static_cast<S>(scan);
    const S mg = margin_at(kr);
    if (mg > best_margin) {
      best_margin = mg;
      best_kr = kr;
    }
    if (mg >= options.min_margin) {
      feasible = kr;
      last = j;
    }
  }
  if (last < 0)
    return make_error(ErrorCode::unstable, "suggest_repetitive: no kr keeps margin >= ", options.min_margin,
                      " with lead m = ", best_lead, "; the best margin is ", best_margin, " at kr = ", best_kr);
  if (last < scan) {  // the boundary lies between `feasible` and the next gain scanned
    S a = feasible, b = kr_top * static_cast<S>(last + 1) / static_cast<S>(scan);
    for (int it = 0; it < 30; ++it) {
      const S mid = (a + b) / S(2);
      (margin_at(mid) >= options.min_margin ? a : b) = mid;
    }
    feasible = a;
  }
  RepetitiveSuggestion<S> out{};
  out.lead = best_lead;
  out.gain = feasible;
  auto rep = analyse_repetitive<S, H>(path, period, feasible, best_lead, q, fs.value(), grid);
  if (!rep.ok()) return rep.error();
  out.report = rep.value();
  return out;
}

}  // namespace magctl
