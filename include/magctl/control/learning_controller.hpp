#pragma once
/// \file control/learning_controller.hpp
/// The controller that commissioning deploys: integral feedback about a working-point command,
/// a period memory that learns through a model-inverse FIR filter, a measurement range, command
/// limits, and a run-time guard that freezes and decays the memory when the loop's error grows.
///
///     e(k)    = r(k) − y(k)                               (y(k): the measurement of docs/timing.md)
///     x(k+1)  = x(k) + ki e(k)                            (integral, conditional anti-windup)
///     u_fb(k) = kp e(k) + x(k)
///     u_rc(k) = Q(z) · s(k − N),   s(t) = u_rc(t) + (L e)(t + m)
///     (L e)(k) = Σ_{i<nl} l_i e(k − i)                     (causal FIR; with the lead z^m: non-causal)
///     u(k)    = clamp(u0 + u_fb(k) + u_rc(k), u_min, u_max)
///
/// The memory is the plug-in repetitive controller of Tomizuka, Tsao & Chew 1989 (ASME JDSMC
/// 111, eq. 7–10: zero-phase Q, the learning filter acting on the error of one period ago
/// advanced by m samples) with the scalar kr generalised to an FIR L fitted to the inverse of
/// the learning path P = G/(1 + G C) (Tomizuka's zero-phase-error inverse, in the least-squares
/// form of frequency-domain learning filters: Longman 2000, Int. J. Control 73(10), §6). The
/// small-gain condition is
///
///     | Q(e^{jω}) · (1 − e^{jωm} L(e^{jω}) P(e^{jω})) | < 1     for ω in (0, π],
///
/// and it does not depend on N: the same memory serves every period (`set_period`).
/// commission/design.hpp designs ki, L, m and Q on identified models and checks the condition at
/// the measured delay and one sample more and at gain ±20 %.
///
/// ## Guard
/// The error energy E_p = mean e² over each period p (⌈N⌉ samples) is compared with the lowest
/// seen since the memory started, E_min (not below `guard_floor`, the noise floor's energy, nor
/// 10⁻¹² of the reference's mean square: numerical dust of an exact fit does not count). When
/// E_p has grown for `guard_periods` periods in a row and exceeds `guard_ratio` · E_min — or the
/// memory's output energy has grown for 2 `guard_periods` periods while E_p did not fall — and
/// the growing energy at least doubled within the last 32 periods (a divergence grows
/// geometrically; a drift — the actuator warming, its gain and rest point moving — slowly), the
/// guard trips: learning stops for good (until `reset`), the stored period decays by
/// `guard_decay` per period (to the feedback alone), `Fault::guard_tripped` stays set.
///
/// ## Samples that are not measurements
/// A non-finite r or y, or an r or y outside [y_min, y_max] (the sensor's range), is held out: the
/// integral and the memory do not learn from it (nor from the nl − 1 samples after it, whose
/// filtered error it would enter), the previous command's feedback part is kept, the memory keeps
/// playing; `Fault::non_finite_input` or `Fault::out_of_range` for that sample.
///
/// | symbol     | meaning                                     | rule                              |
/// |------------|---------------------------------------------|-----------------------------------|
/// | T          | sample time [s]                             | > 0, finite                       |
/// | u_min/max  | command limits                              | finite, u_min < u_max             |
/// | u0         | working-point command                       | in [u_min, u_max]                 |
/// | y_min/max  | valid measurement range                     | y_min < y_max (±inf: none)        |
/// | kp, ki     | proportional gain, integral gain per sample | finite, one sign (the actuator's) |
/// | N          | period, samples (real)                      | 2H + 2 ≤ N ≤ MaxPeriod            |
/// | l_i, nl    | learning filter taps                        | finite, 1 ≤ nl ≤ MaxFilter        |
/// | m          | lead, samples                               | 0 ≤ m ≤ ⌊N⌋ − H − 1               |
/// | q_0..q_H   | zero-phase Q half taps                      | finite, 0 < Q(1) ≤ 1, max|Q| ≤ 1  |
///
/// Inputs r(k), y(k); output u(k); feedthrough kp (u depends on y(k) through kp only). `step` is
/// O(H + nl) (≤ 2 MaxFilter + 2 QHalf + 2 multiply-adds), noexcept, heap-free; the object holds
/// the period ring inline (2 · bit_ceil(MaxPeriod + QHalf + 2) values: keep it static or on the
/// heap for a large MaxPeriod). Models `Controller`.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/status.hpp"

namespace magctl {

/// The memory's period for a reference of period `n` samples (fs / f0): the smallest whole
/// multiple k n with ⌊k n⌋ − H − 1 ≥ `lead` and k n ≥ 2H + 2 (a memory of k periods learns a
/// signal of one period as well, k times slower); 0 if none fits in `max_period`.
[[nodiscard]] inline double learning_period(double n, int lead, int q_half, double max_period) noexcept {
  if (!std::isfinite(n) || !(n > 0)) return 0;
  for (int k = 1; k * n <= max_period; ++k) {
    const double p = k * n;
    if (p >= 2.0 * q_half + 2 && std::floor(p) - q_half - 1 >= lead) return p;
  }
  return 0;
}

template <Scalar S, std::size_t MaxFilter = 32, std::size_t QHalf = 8>
struct LearningControllerParams {
  S sample_time = 0;
  S u_min = 0, u_max = 0;
  S u_bias = 0;  ///< u0
  S y_min = -std::numeric_limits<S>::infinity(), y_max = std::numeric_limits<S>::infinity();
  S kp = 0, ki = 0;
  bool memory = false;  ///< false: feedback only (the fields below are not used)
  S period = 0;         ///< N
  int lead = 0;         ///< m
  int filter_taps = 0;  ///< nl
  std::array<S, MaxFilter> filter{};  ///< l_0 … l_{nl−1}
  std::array<S, QHalf + 1> q{};       ///< q_0 … q_H (Q = q0 + Σ q_i (z^i + z^−i))
  S memory_limit = std::numeric_limits<S>::infinity();  ///< |u_rc| ≤, > 0
  bool guard = true;
  S guard_ratio = 4;      ///< > 1
  int guard_periods = 4;  ///< ≥ 1
  S guard_floor = 0;      ///< ≥ 0, mean e² below which the error counts as the floor
  S guard_decay = S(0.5); ///< factor per period on the stored memory after a trip, in [0, 1)
};

template <Scalar S>
struct LearningControllerState {
  std::uint64_t tick = 0;
  S integral = 0;
  S memory_output = 0;
  S last_fb = 0;
  bool tripped = false;
  std::int64_t periods = 0;      ///< completed guard periods
  S period_energy = 0;           ///< E of the last completed period
  S min_energy = 0;              ///< E_min
};

template <Scalar S, std::size_t MaxPeriod = 8192, std::size_t MaxFilter = 32, std::size_t QHalf = 8>
class LearningController {
  static_assert(MaxPeriod >= 2 * QHalf + 2, "LearningController: MaxPeriod must hold 2 QHalf + 2 samples");

 public:
  using scalar_type = S;
  using Params = LearningControllerParams<S, MaxFilter, QHalf>;
  using State = LearningControllerState<S>;
  static constexpr std::size_t max_period = MaxPeriod;
  static constexpr std::size_t max_filter = MaxFilter;
  static constexpr std::size_t q_half = QHalf;
  static constexpr std::size_t taps = 2 * QHalf + 2;
  static constexpr std::size_t capacity = std::bit_ceil(MaxPeriod + QHalf + 2);
  static constexpr std::size_t error_capacity = std::bit_ceil(MaxFilter);
  /// Periods of error and memory energy the guard remembers (a divergence doubles within them).
  static constexpr std::size_t guard_window = 32;

  /// Checks every rule of the table; the error names the parameter.
  [[nodiscard]] static Status check(const Params& p) noexcept {
    const auto fin = [](S v) { return std::isfinite(v); };
    if (!fin(p.sample_time) || !(p.sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, "LearningController: sample_time = ", p.sample_time, " must be > 0");
    if (!fin(p.u_min) || !fin(p.u_max) || !(p.u_min < p.u_max))
      return make_error(ErrorCode::invalid_argument, "LearningController: u_min = ", p.u_min, ", u_max = ", p.u_max,
                        " must be finite with u_min < u_max");
    if (!fin(p.u_bias) || p.u_bias < p.u_min || p.u_bias > p.u_max)
      return make_error(ErrorCode::invalid_argument, "LearningController: u_bias = ", p.u_bias, " must lie in [u_min, u_max]");
    if (std::isnan(p.y_min) || std::isnan(p.y_max) || !(p.y_min < p.y_max))
      return make_error(ErrorCode::invalid_argument, "LearningController: y_min = ", p.y_min, ", y_max = ", p.y_max,
                        " must satisfy y_min < y_max");
    // One sign for both (the actuator's: a plant whose output falls with the command takes
    // negative gains).
    if (!fin(p.kp) || !fin(p.ki) || p.kp * p.ki < S(0))
      return make_error(ErrorCode::invalid_argument, "LearningController: kp = ", p.kp, ", ki = ", p.ki,
                        " must be finite and of one sign");
    // The largest command change one sample's error can cause must stay finite: |kp e| with e
    // bounded by the measurement range (or a huge one) — refuse gains that overflow with it.
    const S span = std::isfinite(p.y_max - p.y_min) ? p.y_max - p.y_min : S(1e6);
    if (!fin((std::abs(p.kp) + std::abs(p.ki)) * span))
      return make_error(ErrorCode::invalid_argument, "LearningController: |kp| + |ki| = ", std::abs(p.kp) + std::abs(p.ki),
                        " overflows over the measurement range");
    if (!p.memory) return {};
    const int h = static_cast<int>(QHalf);
    if (!fin(p.period) || p.period < S(2 * h + 2) || p.period > S(MaxPeriod))
      return make_error(ErrorCode::invalid_argument, "LearningController: period = ", p.period, " must be in [",
                        2 * h + 2, ", ", static_cast<long long>(MaxPeriod), "] samples");
    const int n0 = static_cast<int>(std::floor(p.period));
    if (p.lead < 0 || p.lead > n0 - h - 1)
      return make_error(ErrorCode::invalid_argument, "LearningController: lead = ", p.lead, " must be in [0, ", n0 - h - 1,
                        "] for period ", p.period);
    if (p.filter_taps < 1 || p.filter_taps > static_cast<int>(MaxFilter))
      return make_error(ErrorCode::invalid_argument, "LearningController: filter_taps = ", p.filter_taps, " must be in [1, ",
                        static_cast<int>(MaxFilter), "]");
    for (int i = 0; i < p.filter_taps; ++i)
      if (!fin(p.filter[static_cast<std::size_t>(i)]))
        return make_error(ErrorCode::non_finite, "LearningController: filter[", i, "] is not finite");
    S q1 = p.q[0];
    for (std::size_t i = 0; i <= QHalf; ++i) {
      if (!fin(p.q[i])) return make_error(ErrorCode::non_finite, "LearningController: q[", static_cast<int>(i), "] is not finite");
      if (i > 0) q1 += S(2) * p.q[i];
    }
    if (!(q1 > S(0)) || q1 > S(1) + S(1e-6))
      return make_error(ErrorCode::invalid_argument, "LearningController: Q(1) = ", q1, " must be in (0, 1]");
    for (int g = 0; g <= 256; ++g) {
      const S th = S(3.14159265358979323846) * static_cast<S>(g) / S(256);
      S v = p.q[0];
      for (std::size_t i = 1; i <= QHalf; ++i) v += S(2) * p.q[i] * std::cos(static_cast<S>(i) * th);
      if (std::abs(v) > S(1) + S(1e-6))
        return make_error(ErrorCode::invalid_argument, "LearningController: |Q| = ", std::abs(v), " > 1 at omega = ", th);
    }
    if (std::isnan(p.memory_limit) || !(p.memory_limit > S(0)))
      return make_error(ErrorCode::invalid_argument, "LearningController: memory_limit = ", p.memory_limit, " must be > 0");
    if (!fin(p.guard_ratio) || !(p.guard_ratio > S(1)) || p.guard_periods < 1 || !fin(p.guard_floor) ||
        p.guard_floor < S(0) || !fin(p.guard_decay) || p.guard_decay < S(0) || !(p.guard_decay < S(1)))
      return make_error(ErrorCode::invalid_argument, "LearningController: guard_ratio = ", p.guard_ratio,
                        " (> 1), guard_periods = ", p.guard_periods, " (>= 1), guard_floor = ", p.guard_floor,
                        " (>= 0), guard_decay = ", p.guard_decay, " (in [0, 1)) break their rules");
    return {};
  }

  [[nodiscard]] static Result<LearningController> make(const Params& p) noexcept {
    MAGCTL_TRY(check(p));
    LearningController c;
    c.init(p);
    return c;
  }

  /// The same, on the heap: the period ring of a large MaxPeriod (16384 samples: 512 KiB in
  /// double) does not belong on a stack. Offline; the object's `step` stays heap-free.
  [[nodiscard]] static Result<std::unique_ptr<LearningController>> make_unique(const Params& p) {
    MAGCTL_TRY(check(p));
    std::unique_ptr<LearningController> c(new LearningController());
    c->init(p);
    return c;
  }

  /// A new period N for the next run (the stored period is cleared: call between runs).
  [[nodiscard]] Status set_period(S period) noexcept {
    Params p = params_;
    p.period = period;
    MAGCTL_TRY(check(p));
    init(p);
    return {};
  }

  [[nodiscard]] S step(S r, S y) noexcept {
    const Params& p = params_;
    const std::uint64_t k = st_.tick;
    Fault f = Fault::none;
    const bool finite = std::isfinite(r) && std::isfinite(y);
    // A reference outside the sensor's range cannot be tracked either: both are held out.
    const bool in_range = y >= p.y_min && y <= p.y_max && r >= p.y_min && r <= p.y_max;
    const bool valid = finite && in_range;
    if (!finite) f |= Fault::non_finite_input;
    else if (!in_range) f |= Fault::out_of_range;
    const S e = valid ? r - y : S(0);
    hold_ = valid ? (hold_ > 0 ? hold_ - 1 : 0) : filter_taps_;

    // Memory output first: it needs nothing of this sample.
    S u_rc = S(0);
    if (p.memory) {
      const S* base = ring_.data() + ((k - read_offset_) & mask);
      S acc = S(0);
      for (std::size_t j = 0; j < taps; ++j) acc += h_[j] * base[j];
      u_rc = std::clamp(acc, -p.memory_limit, p.memory_limit);
      put(k & mask, u_rc);  // provisional s(k), completed at tick k + m
    }

    const S u_fb = valid ? kp_ * e + st_.integral : st_.last_fb;
    const S raw = p.u_bias + u_fb + u_rc;
    const S u = std::clamp(raw, p.u_min, p.u_max);
    const bool sat_hi = raw >= p.u_max, sat_lo = raw <= p.u_min;
    if (sat_hi || sat_lo) f |= Fault::saturated;
    // Conditional integration: not further into a limit.
    const S di = ki_ * e;
    if (valid && !((sat_hi && di > S(0)) || (sat_lo && di < S(0)))) st_.integral += di;
    st_.last_fb = u_fb;

    if (p.memory) {
      errors_[k & emask] = e;
      errors_[(k & emask) + error_capacity] = e;
      const std::size_t slot = (k - static_cast<std::uint64_t>(p.lead)) & mask;
      S next = ring_[slot];
      if (st_.tripped) {
        next *= p.guard_decay;  // once per pass: the stored period decays by guard_decay per period
      } else if (hold_ == 0) {
        const S* eb = errors_.data() + ((k - static_cast<std::uint64_t>(filter_taps_ - 1)) & emask);
        S le = S(0);  // Σ l_i e(k − i): eb[nl − 1 − i] = e(k − i)
        for (int i = 0; i < filter_taps_; ++i) le += lrev_[static_cast<std::size_t>(i)] * eb[i];
        // Anti-windup: nothing learned further into a command limit the loop sits at.
        if (!((sat_hi && le > S(0)) || (sat_lo && le < S(0)))) next += le;
      }
      if (k >= static_cast<std::uint64_t>(p.lead)) put(slot, std::clamp(next, -p.memory_limit, p.memory_limit));
      guard(e, u_rc, valid ? r : S(0), valid);
    }
    st_.tick = k + 1;
    st_.memory_output = u_rc;
    faults_ = f | (st_.tripped ? Fault::guard_tripped : Fault::none);
    return u;
  }

  void reset() noexcept {
    ring_.fill(S(0));
    errors_.fill(S(0));
    st_ = State{};
    st_.integral = S(0);
    hold_ = 0;
    faults_ = Fault::none;
    acc_e_ = acc_u_ = acc_r_ = S(0);
    in_period_ = 0;
    prev_e_ = prev_u_ = S(0);
    grow_e_ = grow_u_ = 0;
    e_at_u_grow_ = S(0);
    hist_e_.fill(S(0));
    hist_u_.fill(S(0));
    hist_at_ = 0;
  }

  /// Scales the loop's gains — kp, ki and the learning filter L — by `s`, for an actuator whose
  /// gain has moved by 1/s (control/adaptive_learning.hpp does this); the stored memory and the
  /// integral are kept, so the command does not jump. Between samples; O(MaxFilter), noexcept,
  /// heap-free. Refused (false, nothing changed) unless s is finite in [1/16, 16] and the scaled
  /// gains stay finite over the measurement range.
  [[nodiscard]] bool set_gain_scale(S s) noexcept {
    if (!std::isfinite(s) || !(s >= S(1) / S(16)) || !(s <= S(16))) return false;
    const Params& p = params_;
    const S span = std::isfinite(p.y_max - p.y_min) ? p.y_max - p.y_min : S(1e6);
    if (!std::isfinite(s * (std::abs(p.kp) + std::abs(p.ki)) * span)) return false;
    scale_ = s;
    derive_gains();
    return true;
  }
  [[nodiscard]] S gain_scale() const noexcept { return scale_; }

  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  [[nodiscard]] bool guard_tripped() const noexcept { return st_.tripped; }

 private:
  static constexpr std::uint64_t mask = capacity - 1;
  static constexpr std::uint64_t emask = error_capacity - 1;

  LearningController() = default;

  void init(const Params& p) noexcept {
    params_ = p;
    derive();
    reset();
  }

  void put(std::uint64_t slot, S v) noexcept {
    ring_[slot] = v;
    ring_[slot + capacity] = v;
  }

  void derive_gains() noexcept {
    const Params& p = params_;
    filter_taps_ = p.memory ? p.filter_taps : 1;
    for (int i = 0; i < filter_taps_; ++i)
      lrev_[static_cast<std::size_t>(i)] = p.memory ? scale_ * p.filter[static_cast<std::size_t>(filter_taps_ - 1 - i)] : S(0);
    kp_ = scale_ * p.kp;
    ki_ = scale_ * p.ki;
  }

  void derive() noexcept {
    const Params& p = params_;
    derive_gains();
    if (!p.memory) return;
    const int h = static_cast<int>(QHalf);
    const int n0 = static_cast<int>(std::floor(p.period));
    const S fr = p.period - static_cast<S>(n0);
    // Taps over s(k − n0 + i), i = −H − 1 … H (ascending time): (1 − f) q_|i| + f q_|i+1|.
    const auto qa = [&](int i) { return std::abs(i) <= h ? p.q[static_cast<std::size_t>(std::abs(i))] : S(0); };
    for (int i = -h - 1; i <= h; ++i) h_[static_cast<std::size_t>(i + h + 1)] = (S(1) - fr) * qa(i) + fr * qa(i + 1);
    read_offset_ = static_cast<std::uint64_t>(n0 + h + 1);
    whole_period_ = static_cast<int>(std::ceil(p.period));
    inv_whole_period_ = S(1) / static_cast<S>(whole_period_);
  }

  void guard(S e, S u_rc, S r, bool valid) noexcept {
    const Params& p = params_;
    if (valid) acc_e_ += e * e;
    acc_u_ += u_rc * u_rc;
    acc_r_ += r * r;
    if (++in_period_ < whole_period_) return;
    const S en = acc_e_ * inv_whole_period_;
    const S un = acc_u_ * inv_whole_period_;
    const S rn = acc_r_ * inv_whole_period_;
    acc_e_ = acc_u_ = acc_r_ = S(0);
    in_period_ = 0;
    ++st_.periods;
    st_.period_energy = en;
    if (!p.guard || st_.tripped) return;
    if (st_.periods == 1) {
      st_.min_energy = en;
    } else {
      grow_e_ = en > prev_e_ ? grow_e_ + 1 : 0;
      if (un > prev_u_) {
        if (grow_u_ == 0) e_at_u_grow_ = prev_e_;
        ++grow_u_;
      } else {
        grow_u_ = 0;
      }
      st_.min_energy = std::min(st_.min_energy, en);
      // An error below 10⁻⁶ of the reference's RMS is numerical dust, never a divergence.
      const S floor = std::max({st_.min_energy, p.guard_floor, S(1e-12) * rn});
      // A divergence grows geometrically; a drift (the actuator warming, its gain and rest point
      // moving) raises the error slowly. Only growth that at least doubles the energy within
      // the last `guard_window` periods counts.
      const std::size_t back = std::min<std::size_t>(static_cast<std::size_t>(st_.periods - 1), guard_window);
      const std::size_t old = (hist_at_ + guard_window - back) % guard_window;
      const bool fast_e = en > S(2) * hist_e_[old], fast_u = un > S(2) * hist_u_[old];
      const bool error_grows = grow_e_ >= p.guard_periods && en > p.guard_ratio * floor && fast_e;
      const bool memory_grows = grow_u_ >= 2 * p.guard_periods && en >= e_at_u_grow_ && en > S(2) * floor && fast_u;
      if (error_grows || memory_grows) st_.tripped = true;
    }
    hist_e_[hist_at_] = en;
    hist_u_[hist_at_] = un;
    hist_at_ = (hist_at_ + 1) % guard_window;
    prev_e_ = en;
    prev_u_ = un;
  }

  std::array<S, guard_window> hist_e_{}, hist_u_{};  // E_p and the memory's energy, the last periods
  std::size_t hist_at_ = 0;

  Params params_{};
  State st_{};
  S scale_ = S(1), kp_ = S(0), ki_ = S(0);  // the gains in use: the params' times scale_
  std::array<S, taps> h_{};
  std::array<S, MaxFilter> lrev_{};
  int filter_taps_ = 1;
  std::uint64_t read_offset_ = 0;
  int whole_period_ = 1;  // int: no 64-bit integer arithmetic on a 32-bit target
  S inv_whole_period_ = S(1);
  int hold_ = 0;
  Fault faults_ = Fault::none;
  S acc_e_ = 0, acc_u_ = 0, acc_r_ = 0, prev_e_ = 0, prev_u_ = 0, e_at_u_grow_ = 0;
  int in_period_ = 0;
  int grow_e_ = 0, grow_u_ = 0;
  std::array<S, 2 * error_capacity> errors_{};
  std::array<S, 2 * capacity> ring_{};
};

}  // namespace magctl
