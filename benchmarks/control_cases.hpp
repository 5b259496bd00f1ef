#pragma once
// The per-sample control steps that bench_control (Google Benchmark) and
// bench_callgrind_steps (instruction counts) measure, each in four variants:
//
//   lib     — the magctl component, as a user composes it
//   dynamic — the same algorithm written with dynamic-size Eigen matrices
//             (Eigen::Matrix<S, Dynamic, Dynamic>, preallocated, .noalias(): no heap per step)
//   scalar  — the same equations hand-written as plain scalar code
//   minimal — (thesis controller only) the bare equations: no non-finite guards, no fault
//             flags, no rate limit
//   dynamic_naive — (observer, thesis controller) dynamic Eigen as first written,
//             x = A x + B u + L e, which allocates a temporary every sample
//   floor   — a chain of dependent fused multiply-adds as long as the step's loop-carried
//             critical path: `floor_fmas` of each case counts the dependent arithmetic
//             operations on the longest path from the state (and u(k−1)) back to itself in the
//             hand-written version, each counted as one FMA latency (so min/max and adds make
//             the floor a slight overestimate); the floor also pays one store and reload of its
//             state per step, as every variant does
//
// Rules for the hand-written versions, so that the ratios measure what the library costs and
// not what a feature costs: every *parameter* stays a run-time value (gains, A, B, C, D, L,
// limits — including an infinite rate limit, which is still a value that is clamped against),
// every *option that selects a code path* (observer form, switching function, integral rule,
// anti-windup kind, surface order, manual mode) is hard-coded to the one in use, as firmware
// written for one controller would do. The semantics are kept: non-finite input guards, hold
// on faults, the first-sample rule of the surface, anti-windup. `verify_case` checks that the
// three variants compute the same outputs before anything is timed.
//
// Inputs: a closed-loop record of the thesis's plant under the thesis's controller
// (observer + boundary-layer SMC + ±4 V), 4 kHz, 30 µm 50 Hz reference, with ±0.05 µm
// deterministic sensor noise: 960 samples = 12 periods of the reference, cycled.

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <numbers>
#include <type_traits>

#include <Eigen/Core>

#include "magctl/control/error_feedback.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"

namespace bench {

using namespace magctl;
namespace mou = magctl::presets::mou2002;

template <class S>
using DynMat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S>
using DynVec = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using DynRow = Eigen::Matrix<S, 1, Eigen::Dynamic>;

// ---- Parameters shared by every variant --------------------------------------------------------

template <class S>
constexpr S sample_time = S(1) / S(4000);
inline constexpr double smc_lambda = 10;   // thesis λ
inline constexpr double smc_gain = 1;      // K of the boundary-layer law (V)
inline constexpr double smc_phi = 1.2e5;   // φ = 2 φ*, φ* = D K (2 f_s + 2λ): inside the layer (cf. observer_controller_test)
inline constexpr double thesis_gain = 9.5; // the thesis's experimental K with sgn

/// The thesis's model (corrected, delay-free reading, D ≠ 0).
template <class S>
DiscreteStateSpace<S, 2> model() {
  return mou::delay_free_state_space<S>();
}
/// The thesis's observer design: s = −5, −5 mapped to z = e^{sT} at 4 kHz.
template <class S>
Vec<S, 2> observer_gain() {
  const std::array<std::complex<S>, 2> s{std::complex<S>(S(-5), S(0)), std::complex<S>(S(-5), S(0))};
  return place_observer_poles_from_s<S, 2>(model<S>(), s).value();
}

template <class S>
PidParams<S> pid_params() {
  return {.kp = S(0.45),
          .ki = S(200),
          .kd = S(1e-5),
          .sample_time = sample_time<S>,
          .filter_tf = sample_time<S>,  // Tustin pole 1/3
          .limits = mou::command_limits<S>()};
}
template <class S>
IncrementalPidParams<S> incremental_params() {  // the thesis's §4.2 gains
  return {.kp = S(0.45), .ki = S(0), .kd = S(1e-5), .sample_time = sample_time<S>, .limits = mou::command_limits<S>()};
}
template <class S>
SlidingModeParams<S> smc_params(bool thesis_sign = false) {
  SlidingModeParams<S> p;
  p.surface.lambda = S(smc_lambda);
  p.surface.sample_time = sample_time<S>;
  p.switching = thesis_sign ? SwitchingParams<S>{S(thesis_gain), S(1)} : SwitchingParams<S>{S(smc_gain), S(smc_phi)};
  return p;
}
template <class S>
VariableGainSmcParams<S> vg_params() {
  VariableGainSmcParams<S> p;
  p.surface.lambda = S(smc_lambda);
  p.switching.a = S(1.2);
  p.switching.gain_min = S(0.05);
  p.switching.gain_max = S(2);
  p.switching.boundary_layer = S(smc_phi);
  return p;
}
template <class S>
SuperTwistingLawParams<S> st_params() {
  SuperTwistingLawParams<S> p;
  p.surface.lambda = S(smc_lambda);
  p.switching.k1 = S(1e-3);
  p.switching.k2 = S(100);
  p.switching.integrator_limit = S(1);
  return p;
}

// ---- Inputs ------------------------------------------------------------------------------------

template <class S>
struct Sample {
  S r, y, u;   // reference (µm), measurement (µm), applied command (V)
  S x1, x2;    // the observer's estimate in that loop (what a law sees)
};

inline constexpr std::size_t table_size = 960;  // 12 periods of 50 Hz at 4 kHz

template <class S>
struct Inputs {
  std::array<Sample<S>, table_size> s{};
};

/// Records the closed loop (double precision), then rounds to S.
template <class S>
const Inputs<S>& inputs() {
  static const Inputs<S> in = [] {
    Inputs<S> out;
    const auto m = model<double>();
    auto obs = LuenbergerObserver<double, 2>::make(m, observer_gain<double>()).value();
    auto c = make_observer_controller(obs, SlidingModeLaw<double, 2, Saturation>::make(m, smc_params<double>()).value(),
                                      mou::command_limits<double>())
                 .value();
    auto plant = DiscretePlant<double, 2>::make(m).value();
    double y = plant.output();
    unsigned lcg = 12345;
    const std::size_t warm = 2000;
    for (std::size_t k = 0; k < warm + table_size; ++k) {
      const double r = 30 * std::sin(2 * std::numbers::pi * 50 * double(k) / 4000);
      lcg = lcg * 1664525u + 1013904223u;
      const double noise = 0.05 * (double(lcg >> 8) / double(1u << 24) * 2 - 1);
      const double y_meas = y + noise;
      const double u = c.step(r, y_meas);
      if (k >= warm) {
        const auto& xh = c.observer().prediction();
        out.s[k - warm] = Sample<S>{S(r), S(y_meas), S(u), S(xh[0]), S(xh[1])};
      }
      y = plant.step(u);
    }
    return out;
  }();
  return in;
}

// ---- Shared scalar kernels of the hand-written versions ----------------------------------------

template <class S>
inline S clamp_to(S x, S lo, S hi) {
  return x < lo ? lo : (hi < x ? hi : x);
}

/// Hand-written amplitude (+ rate) limiter (the equations of control/limiter.hpp).
template <class S, bool RateLimited = true>
struct ScalarLimiter {
  S lo, hi, rate, u = 0;
  bool saturated = false, fault = false;
  [[gnu::always_inline]] S apply(S v) {
    if (!std::isfinite(v)) {
      fault = true;
      saturated = false;
      return u;
    }
    fault = false;
    S out = v;
    saturated = false;
    if (out < lo) {
      out = lo;
      saturated = true;
    } else if (hi < out) {
      out = hi;
      saturated = true;
    }
    if constexpr (RateLimited) {
      const S up = u + rate, down = u - rate;
      out = out > up ? up : (out < down ? down : out);
    }
    u = out;
    return out;
  }
};

/// Hand-written surface S = ė + 2λe + λ²∫e (order 2, integral, trapezoid; τ a value).
template <class S>
struct ScalarSurface {
  S pole, gain, half_t, c_int, c_e, c_d1;
  S e_prev = 0, d1 = 0, integral = 0, s = 0;
  bool started = false;
  static ScalarSurface make(S lambda, S tau, S t) {
    return {tau / (tau + t), S(1) / (tau + t), t / S(2), lambda * lambda, S(2) * lambda, S(1)};
  }
  [[gnu::always_inline]] S update(S e, bool integrate) {
    if (!std::isfinite(e)) return s;
    if (!started) {
      started = true;
      d1 = S(0);
      integral = S(0);
    } else {
      d1 = pole * d1 + gain * (e - e_prev);
      if (integrate) integral += half_t * e + half_t * e_prev;
    }
    e_prev = e;
    s = c_int * integral + c_e * e + c_d1 * d1;
    return s;
  }
};

/// Hand-written Ueq = r/d − (g/d)·x̂ for a 2-state model with D ≠ 0.
template <class S>
struct ScalarUeq {
  S inv_d, g1, g2;
  static ScalarUeq make(const DiscreteStateSpace<S, 2>& m) {
    const S d = m.D()(0, 0);
    return {S(1) / d, m.C()(0, 0) / d, m.C()(0, 1) / d};
  }
  [[gnu::always_inline]] S compute(S r, S x1, S x2) const { return inv_d * r - (g1 * x1 + g2 * x2); }
};

/// Dynamic-size Eigen versions of the same two pieces.
template <class S>
struct DynSurface {
  DynVec<S> w, z;  // S = w · [∫e, e, ė]
  S pole, gain, half_t, e_prev = 0;
  bool started = false;
  static DynSurface make(S lambda, S tau, S t) {
    DynSurface d;
    d.w.resize(3);
    d.w << lambda * lambda, S(2) * lambda, S(1);
    d.z = DynVec<S>::Zero(3);
    d.pole = tau / (tau + t);
    d.gain = S(1) / (tau + t);
    d.half_t = t / S(2);
    return d;
  }
  S s = 0;
  S update(S e, bool integrate) {
    if (!std::isfinite(e)) return s;
    if (!started) {
      started = true;
      z(0) = S(0);
      z(2) = S(0);
    } else {
      z(2) = pole * z(2) + gain * (e - e_prev);
      if (integrate) z(0) += half_t * e + half_t * e_prev;
    }
    z(1) = e;
    e_prev = e;
    s = w.dot(z);
    return s;
  }
};
template <class S>
struct DynUeq {
  DynRow<S> g;
  S inv_d;
  static DynUeq make(const DiscreteStateSpace<S, 2>& m) {
    DynUeq q;
    const S d = m.D()(0, 0);
    q.g = m.C().row(0) / d;
    q.inv_d = S(1) / d;
    return q;
  }
  S compute(S r, const DynVec<S>& x) const { return inv_d * r - g.dot(x); }
};

// ---- Case: positional PID --------------------------------------------------------------------

/// Critical path (loop-carried, counted in dependent arithmetic operations of the
/// hand-written version; the saturation and anti-windup tests are predicted branches, not
/// data dependences): u(k−1) → u(k−1) ± Δmax (1) → min, max against v (2) → u(k): 3. The
/// integrator's own loop I → I + ΔI is 1, the derivative filter's D → ad D + … is 1.
template <class S>
struct PidCase {
  static constexpr const char* name = "Pid";
  static constexpr int floor_fmas = 3;

  struct Lib {
    Pid<S> pid = Pid<S>::make(pid_params<S>()).value();
    S step(const Sample<S>& s) noexcept { return pid.step(s.r, s.y); }
  };

  /// The library's semantics: feed-forward input (0 here, still a value), manual mode (a
  /// run-time mode, off), the last inputs kept for bumpless gain changes, fault flags.
  struct Scalar {
    S kp, b, c, ci0, ci1, ad, bd;
    ScalarLimiter<S> lim;
    S integral = 0, deriv = 0, e_prev = 0, ed_prev = 0, r_prev = 0, y_prev = 0;
    S feedforward = 0, manual_u = 0;
    bool manual = false, fault = false;
    Scalar() {
      const auto p = pid_params<S>();
      const S t = p.sample_time, tf = p.filter_tf;
      kp = p.kp;
      b = p.b;
      c = p.c;
      ci0 = ci1 = p.ki * t / S(2);  // trapezoid
      ad = (S(2) * tf - t) / (S(2) * tf + t);
      bd = S(2) * p.kd / (S(2) * tf + t);
      lim = {p.limits.lo, p.limits.hi, p.max_rate};
    }
    S step(const Sample<S>& s) {
      const S e = s.r - s.y, ed = c * s.r - s.y;
      const S p = kp * (b * s.r - s.y);
      const S d = ad * deriv + bd * (ed - ed_prev);
      const S di = ci0 * e + ci1 * e_prev;
      const S v = (p + di + d + feedforward) + integral;
      fault = !std::isfinite(v);
      if (manual) {
        const S u = lim.apply(manual_u);
        if (!fault) integral = u - p - d - feedforward;
        return u;
      }
      if (fault) return lim.u;
      const S u = lim.apply(v);
      if (!(di * (v - u) > S(0))) integral += di;  // clamping anti-windup
      deriv = d;
      e_prev = e;
      ed_prev = ed;
      r_prev = s.r;
      y_prev = s.y;
      return u;
    }
  };

  /// The PID as a linear system z' = M φ, v = cᵀφ over φ = [r, y, I, D, e(k−1), e_d(k−1)],
  /// with the anti-windup and the limiter as scalar code.
  struct Dynamic {
    DynMat<S> m;
    DynVec<S> phi, cv, next;
    ScalarLimiter<S> lim;
    Dynamic() {
      const auto p = pid_params<S>();
      const S t = p.sample_time, tf = p.filter_tf;
      const S ci0 = p.ki * t / S(2), ci1 = ci0;
      const S ad = (S(2) * tf - t) / (S(2) * tf + t), bd = S(2) * p.kd / (S(2) * tf + t);
      cv.resize(6);
      cv << p.kp * p.b + ci0 + bd * p.c, -(p.kp + ci0 + bd), S(1), ad, ci1, -bd;
      m = DynMat<S>::Zero(4, 6);
      m.row(0) << ci0, -ci0, S(1), S(0), ci1, S(0);        // I + Δi
      m.row(1) << bd * p.c, -bd, S(0), ad, S(0), -bd;      // D
      m.row(2) << S(1), S(-1), S(0), S(0), S(0), S(0);     // e
      m.row(3) << p.c, S(-1), S(0), S(0), S(0), S(0);      // e_d
      phi = DynVec<S>::Zero(6);
      next = DynVec<S>::Zero(4);
      lim = {p.limits.lo, p.limits.hi, p.max_rate};
    }
    S step(const Sample<S>& s) {
      phi(0) = s.r;
      phi(1) = s.y;
      const S v = cv.dot(phi);
      if (!std::isfinite(v)) return lim.u;
      const S u = lim.apply(v);
      next.noalias() = m * phi;
      const S di = next(0) - phi(2);
      if (u != v && di * (v - u) > S(0)) next(0) = phi(2);
      phi.tail(4) = next;
      return u;
    }
  };
};

// ---- Case: incremental PID (the thesis's §4.2 form) ------------------------------------------

/// Critical path: u(k−1) → u(k−1) + K0 e + K1 e1 + K2 e2 (3 FMAs, u(k−1) enters first) →
/// rate clamp min, max (2) → u(k): 5.
template <class S>
struct IncrementalPidCase {
  static constexpr const char* name = "IncrementalPid";
  static constexpr int floor_fmas = 5;

  struct Lib {
    IncrementalPid<S> pid = IncrementalPid<S>::make(incremental_params<S>()).value();
    S step(const Sample<S>& s) noexcept { return pid.step(s.r, s.y); }
  };

  /// The library's semantics: feed-forward input (0 here, still a value) with its increment,
  /// manual mode (off), fault flags.
  struct Scalar {
    S k0, k1, k2;
    ScalarLimiter<S> lim;
    S e1 = 0, e2 = 0, feedforward = 0, ff_prev = 0, manual_u = 0;
    bool manual = false, fault = false;
    Scalar() {
      const auto p = incremental_params<S>();
      const S t = p.sample_time;
      k0 = p.kp + p.ki * t / S(2) + p.kd / t;
      k1 = -p.kp + p.ki * t / S(2) - S(2) * p.kd / t;
      k2 = p.kd / t;
      lim = {p.limits.lo, p.limits.hi, p.max_rate};
    }
    S step(const Sample<S>& s) {
      const S e = s.r - s.y;
      const S v = lim.u + k0 * e + k1 * e1 + k2 * e2 + (feedforward - ff_prev);
      fault = !std::isfinite(v);
      const S u = lim.apply(manual ? manual_u : v);
      if (!fault) {
        e2 = e1;
        e1 = e;
        ff_prev = feedforward;
      }
      return u;
    }
  };

  struct Dynamic {
    DynVec<S> k, e;  // Δu = k · [e(k), e(k−1), e(k−2)]
    ScalarLimiter<S> lim;
    Dynamic() {
      const auto p = incremental_params<S>();
      const S t = p.sample_time;
      k.resize(3);
      k << p.kp + p.ki * t / S(2) + p.kd / t, -p.kp + p.ki * t / S(2) - S(2) * p.kd / t, p.kd / t;
      e = DynVec<S>::Zero(3);
      lim = {p.limits.lo, p.limits.hi, p.max_rate};
    }
    S step(const Sample<S>& s) {
      const S oldest = e(2);
      e(2) = e(1);
      e(1) = e(0);
      e(0) = s.r - s.y;
      const S v = lim.u + k.dot(e);
      if (!std::isfinite(v)) {  // hold: undo the shift
        e(0) = e(1);
        e(1) = e(2);
        e(2) = oldest;
        return lim.u;
      }
      return lim.apply(v);
    }
  };
};

// ---- Case: Luenberger observer (predictor form) ----------------------------------------------

/// Critical path (the library's form x̂' = A x̂ + G u + L (y − C x̂)): x̂ → y − C x̂ (2 FMAs)
/// → G u + L·residual (1) → + A x̂ (2 FMAs) → x̂': 5.
template <class S>
struct ObserverCase {
  static constexpr const char* name = "LuenbergerObserver";
  static constexpr int floor_fmas = 5;

  struct Lib {
    LuenbergerObserver<S, 2> obs = LuenbergerObserver<S, 2>::make(model<S>(), observer_gain<S>()).value();
    S step(const Sample<S>& s) noexcept {
      obs.step(s.u, s.y);
      return obs.estimate()[0];
    }
  };

  /// x' = A x + G u + L (y − C x) (G = B − L D: the library's form), A x + B u without y.
  struct Scalar {
    S a11, a12, a21, a22, b1, b2, c1, c2, g1, g2, l1, l2;
    S x1 = 0, x2 = 0;
    bool fault = false;
    Scalar() {
      const auto m = model<S>();
      const auto l = observer_gain<S>();
      a11 = m.A()(0, 0), a12 = m.A()(0, 1), a21 = m.A()(1, 0), a22 = m.A()(1, 1);
      b1 = m.B()(0, 0), b2 = m.B()(1, 0);
      c1 = m.C()(0, 0), c2 = m.C()(0, 1);
      const S d = m.D()(0, 0);
      l1 = l[0], l2 = l[1];
      g1 = b1 - l1 * d, g2 = b2 - l2 * d;
    }
    S step(const Sample<S>& s) {
      fault = !std::isfinite(s.y);
      if (!std::isfinite(s.u)) {
        fault = true;
        return x1;
      }
      S n1, n2;
      if (!fault) {
        const S res = s.y - (c1 * x1 + c2 * x2);
        n1 = a11 * x1 + a12 * x2 + (g1 * s.u + l1 * res);
        n2 = a21 * x1 + a22 * x2 + (g2 * s.u + l2 * res);
      } else {
        n1 = a11 * x1 + a12 * x2 + b1 * s.u;
        n2 = a21 * x1 + a22 * x2 + b2 * s.u;
      }
      x1 = n1;
      x2 = n2;
      return x1;
    }
  };

  struct Dynamic {
    DynMat<S> a;
    DynVec<S> b, g, l, x, next;
    DynRow<S> c;
    S d;
    Dynamic() {
      const auto m = model<S>();
      a = m.A();
      b = m.B();
      c = m.C();
      d = m.D()(0, 0);
      l = observer_gain<S>();
      g = b - l * d;
      x = DynVec<S>::Zero(2);
      next = DynVec<S>::Zero(2);
    }
    S step(const Sample<S>& s) {
      if (!std::isfinite(s.u)) return x(0);
      if (std::isfinite(s.y)) {
        next.noalias() = a * x;
        next += g * s.u + l * (s.y - c.dot(x));
      } else {
        next.noalias() = a * x;
        next += b * s.u;
      }
      x.swap(next);
      return x(0);
    }
  };

  /// The same with the expressions a user writes first: `x = A x + B u + L e` evaluates the
  /// product into a heap temporary (Eigen assumes aliasing), every sample.
  struct DynamicNaive : Dynamic {
    S step(const Sample<S>& s) {
      if (!std::isfinite(s.u)) return this->x(0);
      if (std::isfinite(s.y)) {
        this->x = this->a * this->x + this->g * s.u + this->l * (s.y - (this->c * this->x).value());
      } else {
        this->x = this->a * this->x + this->b * s.u;
      }
      return this->x(0);
    }
  };
};

// ---- Laws alone: the context a controller would hand them -----------------------------------

/// Steps a law with the recorded estimate; u(k−1) is the law's previous output, limited.
template <class S, class L>
struct LawHarness {
  L law;
  Vec<S, 2> xh = Vec<S, 2>::Zero();
  S u_prev = 0;
  S step(const Sample<S>& s) noexcept {
    xh[0] = s.x1;
    xh[1] = s.x2;
    const S e = s.r - s.y;
    const bool valid = std::isfinite(e);
    const LawContext<S, 2> ctx{s.r, valid ? e : S(0), s.y, xh, u_prev, valid, true};
    const S u = law.step(ctx);
    u_prev = clamp_to(u, S(-4), S(4));
    return u;
  }
};

/// Fixed-gain SMC with a boundary layer, U = Ueq + K sat(S/φ).
/// Critical path: the surface's ∫e (I + T/2 (e + e1): 1) and ė filter (1); Ueq and the
/// switching term depend only on this sample's inputs (the law alone has no feedback): 1.
template <class S>
struct SmcCase {
  static constexpr const char* name = "SlidingModeLaw";
  static constexpr int floor_fmas = 1;

  using Law = SlidingModeLaw<S, 2, Saturation>;
  struct Lib : LawHarness<S, Law> {
    Lib() : LawHarness<S, Law>{Law::make(model<S>(), smc_params<S>()).value()} {}
  };

  struct Scalar {
    ScalarSurface<S> surface = ScalarSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    ScalarUeq<S> ueq = ScalarUeq<S>::make(model<S>());
    S gain = S(smc_gain), inv_phi = S(1) / S(smc_phi), u_prev = 0;
    S step(const Sample<S>& s) {
      const S sv = surface.update(s.r - s.y, true);
      const S u = ueq.compute(s.r, s.x1, s.x2) + gain * clamp_to(sv * inv_phi, S(-1), S(1));
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };

  struct Dynamic {
    DynSurface<S> surface = DynSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    DynUeq<S> ueq = DynUeq<S>::make(model<S>());
    DynVec<S> xh = DynVec<S>::Zero(2);
    S gain = S(smc_gain), inv_phi = S(1) / S(smc_phi), u_prev = 0;
    S step(const Sample<S>& s) {
      xh(0) = s.x1;
      xh(1) = s.x2;
      const S sv = surface.update(s.r - s.y, true);
      const S u = ueq.compute(s.r, xh) + gain * clamp_to(sv * inv_phi, S(-1), S(1));
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };
};

/// Variable-gain SMC (eq. 4.27) with the nominal-model Um and a fixed boundary layer.
/// Critical paths: x_m → Um (mul, FMA, sub: 3) → A x_m + B Um (1) → x_m': 4; u(k−1) →
/// u(k−1) − Um (1) → |·| (1) → ·a (1) → clamp to [K_min, K_max] (2) → Ueq + K sat (1) →
/// limit (2) → u(k): 8.
template <class S>
struct VariableGainCase {
  static constexpr const char* name = "VariableGainSlidingModeLaw";
  static constexpr int floor_fmas = 8;

  using Law = VariableGainSlidingModeLaw<S, 2, Saturation>;
  struct Lib : LawHarness<S, Law> {
    Lib() : LawHarness<S, Law>{Law::make(model<S>(), vg_params<S>()).value()} {}
  };

  struct Scalar {
    ScalarSurface<S> surface = ScalarSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    ScalarUeq<S> ueq = ScalarUeq<S>::make(model<S>());
    S a11, a12, a21, a22, b1, b2;
    S a, kmin, kmax, inv_phi;
    S xm1 = 0, xm2 = 0, u_prev = 0;
    Scalar() {
      const auto m = model<S>();
      a11 = m.A()(0, 0), a12 = m.A()(0, 1), a21 = m.A()(1, 0), a22 = m.A()(1, 1);
      b1 = m.B()(0, 0), b2 = m.B()(1, 0);
      const auto p = vg_params<S>().switching;
      a = p.a, kmin = p.gain_min, kmax = p.gain_max, inv_phi = S(1) / p.boundary_layer;
    }
    S step(const Sample<S>& s) {
      const S sv = surface.update(s.r - s.y, true);
      const S ue = ueq.compute(s.r, s.x1, s.x2);
      const S um = ueq.compute(s.r, xm1, xm2);
      const S n1 = a11 * xm1 + a12 * xm2 + b1 * um;
      const S n2 = a21 * xm1 + a22 * xm2 + b2 * um;
      xm1 = n1;
      xm2 = n2;
      const S k = clamp_to(a * std::abs(u_prev - um), kmin, kmax);
      const S u = ue + k * clamp_to(sv * inv_phi, S(-1), S(1));
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };

  struct Dynamic {
    DynSurface<S> surface = DynSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    DynUeq<S> ueq = DynUeq<S>::make(model<S>());
    DynMat<S> am;
    DynVec<S> bm, xm, next, xh;
    S a, kmin, kmax, inv_phi, u_prev = 0;
    Dynamic() {
      const auto m = model<S>();
      am = m.A();
      bm = m.B();
      xm = DynVec<S>::Zero(2);
      next = DynVec<S>::Zero(2);
      xh = DynVec<S>::Zero(2);
      const auto p = vg_params<S>().switching;
      a = p.a, kmin = p.gain_min, kmax = p.gain_max, inv_phi = S(1) / p.boundary_layer;
    }
    S step(const Sample<S>& s) {
      xh(0) = s.x1;
      xh(1) = s.x2;
      const S sv = surface.update(s.r - s.y, true);
      const S ue = ueq.compute(s.r, xh);
      const S um = ueq.compute(s.r, xm);
      next.noalias() = am * xm;
      next += bm * um;
      xm.swap(next);
      const S k = clamp_to(a * std::abs(u_prev - um), kmin, kmax);
      const S u = ue + k * clamp_to(sv * inv_phi, S(-1), S(1));
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };
};

/// Super-twisting, U = Ueq + k1 √|S| sgn S + v, v' = clamp(v + T k2 sgn S, ±v_max).
/// Critical path: v → v + T k2 sgn S (1) → clamp (2) → v': 3; √|S| is off the chain.
template <class S>
struct SuperTwistingCase {
  static constexpr const char* name = "SuperTwistingLaw";
  static constexpr int floor_fmas = 3;

  struct Lib : LawHarness<S, SuperTwistingLaw<S, 2>> {
    Lib() : LawHarness<S, SuperTwistingLaw<S, 2>>{SuperTwistingLaw<S, 2>::make(model<S>(), st_params<S>()).value()} {}
  };

  struct Scalar {
    ScalarSurface<S> surface = ScalarSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    ScalarUeq<S> ueq = ScalarUeq<S>::make(model<S>());
    S k1 = st_params<S>().switching.k1, tk2 = sample_time<S> * st_params<S>().switching.k2,
      vmax = st_params<S>().switching.integrator_limit;
    S v = 0, u_prev = 0;
    S step(const Sample<S>& s) {
      const S e = s.r - s.y;
      const bool valid = std::isfinite(e);
      const S sv = surface.update(e, true);
      const S sg = S((S(0) < sv) - (sv < S(0)));
      const S w = k1 * std::sqrt(std::abs(sv)) * sg + v;
      if (valid) v = clamp_to(v + tk2 * sg, -vmax, vmax);
      const S u = ueq.compute(s.r, s.x1, s.x2) + w;
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };

  struct Dynamic {
    DynSurface<S> surface = DynSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    DynUeq<S> ueq = DynUeq<S>::make(model<S>());
    DynVec<S> xh = DynVec<S>::Zero(2);
    S k1 = st_params<S>().switching.k1, tk2 = sample_time<S> * st_params<S>().switching.k2,
      vmax = st_params<S>().switching.integrator_limit;
    S v = 0, u_prev = 0;
    S step(const Sample<S>& s) {
      xh(0) = s.x1;
      xh(1) = s.x2;
      const S e = s.r - s.y;
      const bool valid = std::isfinite(e);
      const S sv = surface.update(e, true);
      const S sg = S((S(0) < sv) - (sv < S(0)));
      const S w = k1 * std::sqrt(std::abs(sv)) * sg + v;
      if (valid) v = clamp_to(v + tk2 * sg, -vmax, vmax);
      const S u = ueq.compute(s.r, xh) + w;
      u_prev = clamp_to(u, S(-4), S(4));
      return u;
    }
  };
};

// ---- Case: the thesis's controller, composed -------------------------------------------------

/// Observer + SMC + ±4 V limits, `Sampling::command_first` (control/observer_controller.hpp).
/// Critical path (G = B − L D derived once): u(k−1) → G u + L·residual (1) → + A x̂ (2 FMAs)
/// → x̂' → r/d − (g/d)·x̂' (2 FMAs) → + K ψ (1) → limits (predicted branches) → u(k): 6.
template <class S, bool ThesisSign>
struct ControllerCase {
  static constexpr const char* name = ThesisSign ? "ThesisController(sgn,K=9.5)" : "ThesisController(sat)";
  static constexpr int floor_fmas = 6;

  using Law = std::conditional_t<ThesisSign, SlidingModeLaw<S, 2, Sign>, SlidingModeLaw<S, 2, Saturation>>;
  using Composed = ObserverController<LuenbergerObserver<S, 2>, Law>;
  struct Lib {
    Composed c = make_observer_controller(LuenbergerObserver<S, 2>::make(model<S>(), observer_gain<S>()).value(),
                                          Law::make(model<S>(), smc_params<S>(ThesisSign)).value(),
                                          mou::command_limits<S>())
                     .value();
    S step(const Sample<S>& s) noexcept { return c.step(s.r, s.y); }
  };

  struct Scalar {
    // observer, in the library's form x' = A x + G u + L (y − C x)
    S a11, a12, a21, a22, b1, b2, c1, c2, g1, g2, l1, l2, x1 = 0, x2 = 0;
    // law
    ScalarSurface<S> surface = ScalarSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    ScalarUeq<S> ueq = ScalarUeq<S>::make(model<S>());
    S gain, inv_phi;
    // limits and the controller's own state
    ScalarLimiter<S, false> lim{-mou::command_limit_v<S>, mou::command_limit_v<S>, std::numeric_limits<S>::infinity()};
    S r_last = 0, r_prev = 0;
    bool started = false, fault = false;
    Scalar() {
      const auto m = model<S>();
      const auto l = observer_gain<S>();
      a11 = m.A()(0, 0), a12 = m.A()(0, 1), a21 = m.A()(1, 0), a22 = m.A()(1, 1);
      b1 = m.B()(0, 0), b2 = m.B()(1, 0);
      c1 = m.C()(0, 0), c2 = m.C()(0, 1);
      const S d = m.D()(0, 0);
      l1 = l[0], l2 = l[1];
      g1 = b1 - l1 * d, g2 = b2 - l2 * d;
      const auto p = smc_params<S>(ThesisSign).switching;
      gain = p.gain;
      inv_phi = S(1) / p.boundary_layer;
    }
    S step(const Sample<S>& s) {
      S r = s.r;
      fault = false;
      if (std::isfinite(r)) {
        r_last = r;
      } else {
        r = r_last;
        fault = true;
      }
      const bool y_ok = std::isfinite(s.y);
      fault |= !y_ok;
      if (!started) r_prev = r;
      const S r_aligned = r_prev;  // r of the sample y belongs to
      r_prev = r;
      bool error_valid = false;
      if (started) {
        const S u = lim.u;
        S n1, n2;
        if (y_ok) {
          const S res = s.y - (c1 * x1 + c2 * x2);
          n1 = a11 * x1 + a12 * x2 + (g1 * u + l1 * res);
          n2 = a21 * x1 + a22 * x2 + (g2 * u + l2 * res);
        } else {
          n1 = a11 * x1 + a12 * x2 + b1 * u;
          n2 = a21 * x1 + a22 * x2 + b2 * u;
        }
        x1 = n1;
        x2 = n2;
        error_valid = y_ok;
      }
      started = true;
      if (error_valid) surface.update(r_aligned - s.y, !lim.saturated);
      const S sv = surface.s;
      const S psi = ThesisSign ? S((S(0) < sv) - (sv < S(0))) : clamp_to(sv * inv_phi, S(-1), S(1));
      const S v = ueq.compute(r, x1, x2) + gain * psi;
      return lim.apply(v);
    }
  };

  struct Dynamic {
    DynMat<S> a;
    DynVec<S> b, g, l, x, next;
    DynRow<S> c;
    S d;
    DynSurface<S> surface = DynSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
    DynUeq<S> ueq = DynUeq<S>::make(model<S>());
    S gain, inv_phi;
    ScalarLimiter<S, false> lim{-mou::command_limit_v<S>, mou::command_limit_v<S>, std::numeric_limits<S>::infinity()};
    S r_last = 0, r_prev = 0;
    bool started = false;
    Dynamic() {
      const auto m = model<S>();
      a = m.A();
      b = m.B();
      c = m.C();
      d = m.D()(0, 0);
      l = observer_gain<S>();
      g = b - l * d;
      x = DynVec<S>::Zero(2);
      next = DynVec<S>::Zero(2);
      const auto p = smc_params<S>(ThesisSign).switching;
      gain = p.gain;
      inv_phi = S(1) / p.boundary_layer;
    }
    S step(const Sample<S>& s) {
      S r = s.r;
      if (std::isfinite(r)) r_last = r;
      else r = r_last;
      const bool y_ok = std::isfinite(s.y);
      if (!started) r_prev = r;
      const S r_aligned = r_prev;
      r_prev = r;
      bool error_valid = false;
      if (started) {
        const S u = lim.u;
        if (y_ok) {
          next.noalias() = a * x;
          next += g * u + l * (s.y - c.dot(x));
        } else {
          next.noalias() = a * x;
          next += b * u;
        }
        x.swap(next);
        error_valid = y_ok;
      }
      started = true;
      if (error_valid) surface.update(r_aligned - s.y, !lim.saturated);
      const S sv = surface.s;
      const S psi = ThesisSign ? S((S(0) < sv) - (sv < S(0))) : clamp_to(sv * inv_phi, S(-1), S(1));
      const S v = ueq.compute(r, x) + gain * psi;
      return lim.apply(v);
    }
  };

  /// Dynamic with the naive `x = A x + B u + L e` (a heap temporary per sample).
  struct DynamicNaive : Dynamic {
    S step(const Sample<S>& s) {
      S r = s.r;
      if (std::isfinite(r)) this->r_last = r;
      else r = this->r_last;
      const bool y_ok = std::isfinite(s.y);
      if (!this->started) this->r_prev = r;
      const S r_aligned = this->r_prev;
      this->r_prev = r;
      bool error_valid = false;
      if (this->started) {
        const S u = this->lim.u;
        if (y_ok) {
          this->x = this->a * this->x + this->g * u + this->l * (s.y - (this->c * this->x).value());
        } else {
          this->x = this->a * this->x + this->b * u;
        }
        error_valid = y_ok;
      }
      this->started = true;
      if (error_valid) this->surface.update(r_aligned - s.y, !this->lim.saturated);
      const S sv = this->surface.s;
      const S psi = ThesisSign ? S((S(0) < sv) - (sv < S(0))) : clamp_to(sv * this->inv_phi, S(-1), S(1));
      return this->lim.apply(this->ueq.compute(r, this->x) + this->gain * psi);
    }
  };

  /// The bare equations: Scalar without the non-finite guards, the fault flags and the
  /// (infinite) rate limit — the minimum any implementation of this controller executes.
  struct Minimal {
    S a11, a12, a21, a22, c1, c2, gb1, gb2, l1, l2, x1 = 0, x2 = 0;
    S pole, gain_d, half_t, c_int, c_e, c_d1, inv_d, g1, g2, gain, inv_phi, lo, hi;
    S u = 0, r_prev = 0, e_prev = 0, integral = 0, d1 = 0, s = 0;
    int started = 0;  // samples seen, up to 2
    bool saturated = false;
    Minimal() {
      const auto m = model<S>();
      const auto l = observer_gain<S>();
      l1 = l[0], l2 = l[1];
      a11 = m.A()(0, 0), a12 = m.A()(0, 1), a21 = m.A()(1, 0), a22 = m.A()(1, 1);
      c1 = m.C()(0, 0), c2 = m.C()(0, 1);
      gb1 = m.B()(0, 0) - l1 * m.D()(0, 0), gb2 = m.B()(1, 0) - l2 * m.D()(0, 0);
      const auto sf = ScalarSurface<S>::make(S(smc_lambda), S(0), sample_time<S>);
      pole = sf.pole, gain_d = sf.gain, half_t = sf.half_t, c_int = sf.c_int, c_e = sf.c_e, c_d1 = sf.c_d1;
      const auto q = ScalarUeq<S>::make(m);
      inv_d = q.inv_d, g1 = q.g1, g2 = q.g2;
      const auto p = smc_params<S>(ThesisSign).switching;
      gain = p.gain;
      inv_phi = S(1) / p.boundary_layer;
      lo = -mou::command_limit_v<S>;
      hi = mou::command_limit_v<S>;
    }
    S step(const Sample<S>& smp) {
      const S r = smp.r, y = smp.y;
      if (started == 0) r_prev = r;
      const S r_aligned = r_prev;
      r_prev = r;
      if (started > 0) {
        const S res = y - (c1 * x1 + c2 * x2);
        const S n1 = a11 * x1 + a12 * x2 + (gb1 * u + l1 * res);
        const S n2 = a21 * x1 + a22 * x2 + (gb2 * u + l2 * res);
        x1 = n1;
        x2 = n2;
        const S e = r_aligned - y;
        if (started == 1) {
          d1 = S(0);
          integral = S(0);
        } else {
          d1 = pole * d1 + gain_d * (e - e_prev);
          if (!saturated) integral += half_t * e + half_t * e_prev;
        }
        e_prev = e;
        s = c_int * integral + c_e * e + c_d1 * d1;
      }
      started += started < 2;
      const S psi = ThesisSign ? S((S(0) < s) - (s < S(0))) : clamp_to(s * inv_phi, S(-1), S(1));
      const S v = inv_d * r - (g1 * x1 + g2 * x2) + gain * psi;
      saturated = v < lo || hi < v;
      u = clamp_to(v, lo, hi);
      return u;
    }
  };
};

// ---- The floor ----------------------------------------------------------------------------------

/// `N` dependent FMAs per step, carried from step to step (as the state of a controller is).
template <class S, int N>
struct Floor {
  S acc = S(1);
  S step(const Sample<S>& s) {
    const S a = S(0.5), b = s.r * S(1e-3);
    S x = acc;  // one load and one store per step, as the variants' state
#pragma GCC unroll 16
    for (int j = 0; j < N; ++j) x = std::fma(x, a, b);
    acc = x;
    return x;
  }
};

// ---- Verification: the variants compute the same thing ------------------------------------------

/// Runs lib, scalar and dynamic side by side over three passes of the inputs; returns the
/// largest difference from lib relative to the largest |lib output|.
/// The largest |variant − lib| over three passes of the inputs, relative to max |lib|.
template <class Case, class V, class S>
double relative_difference() {
  typename Case::Lib lib;
  V other;
  const auto& in = inputs<S>();
  double scale = 0, diff = 0;
  for (std::size_t k = 0; k < 3 * table_size; ++k) {
    const auto& smp = in.s[k % table_size];
    const double a = double(lib.step(smp)), b = double(other.step(smp));
    scale = std::max(scale, std::abs(a));
    diff = std::max(diff, std::abs(a - b));
  }
  return diff / (scale == 0 ? 1 : scale);
}

template <class Case>
concept HasMinimal = requires { typename Case::Minimal; };
template <class Case>
concept HasDynamicNaive = requires { typename Case::DynamicNaive; };

/// Every variant against lib; the worst relative difference.
template <class Case, class S>
double verify_case() {
  double worst = std::max(relative_difference<Case, typename Case::Scalar, S>(),
                          relative_difference<Case, typename Case::Dynamic, S>());
  if constexpr (HasMinimal<Case>) worst = std::max(worst, relative_difference<Case, typename Case::Minimal, S>());
  if constexpr (HasDynamicNaive<Case>)
    worst = std::max(worst, relative_difference<Case, typename Case::DynamicNaive, S>());
  return worst;
}

}  // namespace bench
