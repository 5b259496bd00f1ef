#pragma once
/// \file control/repetitive.hpp
/// Plug-in repetitive control: a period memory added to the output of any feedback controller,
/// which learns a periodic command that cancels a periodic reference's (or disturbance's)
/// tracking error.
///
///     u(k)    = u_fb(k) + u_rc(k),         u_fb(k) = C.step(r(k), y(k)),   e = r − y
///     u_rc(k) = Q(q) · [ u_rc(k − N) + kr · e(k − N + m) ]
///     Q(q)    = q0 + Σ_{i=1..H} q_i (q^i + q^−i)          (zero phase, symmetric, Q(1) = 1)
///
/// The internal model 1/(1 − z^−N) is Inoue et al. 1981 (Proc. 8th IFAC World Congress) and Hara,
/// Yamamoto, Omata & Nakano 1988 (IEEE TAC 33(7), eq. 1–3: repetitive control with a low-pass
/// "modified" memory); the plug-in form on an existing loop, the zero-phase Q whose non-causal
/// taps reach into the stored period, and the phase lead z^m are Tomizuka, Tsao & Chew 1989
/// (ASME JDSMC 111, eq. 7–10). The error used is the one from one period ago advanced by m
/// samples: it exists, because it is in the buffer.
///
/// Stability (Tomizuka et al. 1989, the small-gain condition; with the memory at the control
/// output the learning path is the process sensitivity P = G/(1 + G C), not T = G C/(1 + G C)):
///
///     | Q(e^{jω}) · (1 − kr e^{jωm} P(e^{jω})) | < 1   for ω in (0, π]
///
/// control/repetitive_design.hpp evaluates it (`check_repetitive`) and proposes m and kr
/// (`suggest_repetitive`).
///
/// ## Implementation
/// The memory holds s(t) = u_rc(t) + kr e(t + m): at tick k the new error completes
/// s(k − m) = u_rc(k − m) + kr e(k), and
///
///     u_rc(k) = Σ_j h_j s(k − D0 − j),   D0 = ⌊N⌋ − H,  j = 0 … 2H + 1,
///
/// where h = Q's taps convolved with the linear-interpolation pair [1 − f, f], f = N − ⌊N⌋: a
/// non-integer period N = fs/f_ref (4000/47 = 85.1…) is a fractional delay by linear
/// interpolation (not Thiran: its all-pass is recursive and does not commute with the zero-
/// phase Q over a stored period). The taps read the last period around delay N, so the
/// "non-causal" taps of Q are samples already stored. Two ring buffers (s and u_rc) of a power-
/// of-two capacity ≥ MaxPeriod + H + 2 are indexed by the tick counter masked with capacity − 1:
/// one AND per tap, no modulo and no branch for the wrap.
///
/// | symbol | meaning                                     | rule                          |
/// |--------|---------------------------------------------|-------------------------------|
/// | N      | period in samples, fs/f (80 at 4 kHz, 50 Hz) | 2H + 2 ≤ N ≤ MaxPeriod, real |
/// | kr     | learning gain, actuator per output unit (V/µm) | 0 ≤ kr, finite             |
/// | m      | phase lead, samples                          | 0 ≤ m ≤ ⌊N⌋ − H − 1         |
/// | q_i    | Q's taps q0 … qH                              | finite, Q(1) = 1, max|Q| ≤ 1 |
/// | limit  | bound on |u_rc|, actuator units              | > 0 (inf: none)               |
///
/// ## Safety
/// - |u_rc| ≤ limit; anti-windup: when u_rc(k − m) sits at the limit, an error that pushes
///   further into it is not learned (`Fault::saturated` is raised while u_rc is limited).
/// - A non-finite r or y: the wrapped controller holds (its own rule), nothing is learned and the
///   stored period keeps playing (no step in the command); `Fault::non_finite_input`.
/// - The wrapped controller saturated for more than one period in a row: learning freezes
///   (the memory cannot fix what the actuator cannot deliver) until a sample is not saturated.
///   `set_learning(false)` freezes by hand. While frozen the period is replayed through Q.
/// - `set_period(N)` (a new reference frequency) time-scales the stored period onto the new
///   length, so the next u_rc continues the old pattern: no jump in the command.
/// - A reference phase jump is announced by the caller: `rephase(k_shift)` when r(k) becomes
///   what was r(k + k_shift); the stored period is shifted (modulo N) so the learned command
///   follows the reference without a spike. There is no automatic detection: a phase step of a
///   periodic reference cannot be told from a disturbance within one sample.
/// - `reset()` clears the memory and resets the wrapped controller.
///
/// Inputs r(k), y(k); output u(k); feedthrough as the wrapped controller's (u_rc(k) depends on
/// e(k) only through the memory, one period later). `step` is O(H) on top of the wrapped
/// controller (2H + 2 multiply-adds), noexcept, heap-free; `set_period`, `rephase` are O(N)
/// (a stack array of the buffer's capacity). Models `Controller`.

#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <utility>

#include "magctl/core/concepts.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

namespace detail {
/// Q = [0.25, 0.5, 0.25] (H ≥ 1), embedded in H + 1 half-taps; Q = 1 for H = 0.
template <Scalar S, std::size_t H>
[[nodiscard]] constexpr std::array<S, H + 1> default_repetitive_q() noexcept {
  std::array<S, H + 1> q{};
  if constexpr (H == 0) {
    q[0] = S(1);
  } else {
    q[0] = S(0.5);
    q[1] = S(0.25);
  }
  return q;
}

/// Q(e^{jθ}) = q0 + 2 Σ q_i cos(iθ) (real: Q is zero phase).
template <Scalar S, std::size_t H>
[[nodiscard]] S repetitive_q_response(const std::array<S, H + 1>& q, S theta) noexcept {
  S v = q[0];
  for (std::size_t i = 1; i <= H; ++i) v += S(2) * q[i] * std::cos(static_cast<S>(i) * theta);
  return v;
}
}  // namespace detail

/// Parameters of `Repetitive` (QHalf = H: Q has 2H + 1 taps); validated by `make`, `set_params`.
template <Scalar S, std::size_t QHalf = 1>
struct RepetitiveParams {
  S period = 0;   ///< N = fs/f in samples (may be fractional), 2H + 2 ≤ N ≤ MaxPeriod
  S gain = 0;     ///< kr ≥ 0 (0: the memory only replays)
  int lead = 0;   ///< m, 0 ≤ m ≤ ⌊N⌋ − H − 1
  std::array<S, QHalf + 1> q = detail::default_repetitive_q<S, QHalf>();  ///< q0, q1 … qH
  S limit = std::numeric_limits<S>::infinity();  ///< |u_rc| ≤ limit, > 0
};

/// The memory's flags and counters, visible for logging.
template <Scalar S>
struct RepetitiveState {
  std::uint64_t tick = 0;        ///< k: samples since reset
  std::int64_t saturated_run = 0;  ///< consecutive samples the wrapped controller was saturated
  bool frozen = false;           ///< learning frozen by a long saturation
  S output = 0;                  ///< u_rc of the last step
};

template <Controller C, Scalar S = typename C::scalar_type, std::size_t MaxPeriod = 256, std::size_t QHalf = 1>
class Repetitive {
  static_assert(std::is_same_v<S, typename C::scalar_type>, "Repetitive: S must be the wrapped controller's scalar");
  static_assert(MaxPeriod >= 2 * QHalf + 2, "Repetitive: MaxPeriod must hold 2 QHalf + 2 samples");

 public:
  using scalar_type = S;
  using Params = RepetitiveParams<S, QHalf>;
  using State = RepetitiveState<S>;
  static constexpr std::size_t max_period = MaxPeriod;
  static constexpr std::size_t q_half = QHalf;
  static constexpr std::size_t taps = 2 * QHalf + 2;  ///< Q's taps with the interpolation
  static constexpr std::size_t capacity = std::bit_ceil(MaxPeriod + QHalf + 2);

  /// Validates `params` (every rule of the table above) and wraps `controller` (by value).
  [[nodiscard]] static Result<Repetitive> make(C controller, const Params& params) noexcept {
    auto k = design(params);
    if (!k.ok()) return k.error();
    return Repetitive(std::move(controller), params, k.value());
  }

  /// u(k) = u_fb(k) + u_rc(k).
  [[nodiscard]] S step(S r, S y) noexcept {
    const S u_fb = inner_.step(r, y);
    const Fault fb = inner_.faults();
    const std::uint64_t k = st_.tick;
    // u_rc(k) from the stored period around delay N.
    const std::uint64_t base = k - k_.first_delay;
    S acc = S(0);
    for (std::size_t j = 0; j < taps; ++j) acc += k_.h[j] * s_[(base - j) & mask];
    const S u_rc = clamp(acc, -params_.limit, params_.limit);
    urc_[k & mask] = u_rc;

    const S learn = k_.gain * (r - y);  // non-finite for a non-finite r or y (also with kr = 0)
    const bool valid = is_finite(learn);
    st_.saturated_run = has(fb, Fault::saturated) ? st_.saturated_run + 1 : 0;
    st_.frozen = st_.saturated_run > k_.whole_period;
    // s(k − m) = u_rc(k − m) + kr e(k), unless learning is off or would wind further into the limit.
    const std::size_t slot = (k - k_.lead) & mask;
    const S past = urc_[slot];
    S inc = valid && learning_ && !st_.frozen ? learn : S(0);
    if (inc * past > S(0) && !(std::abs(past) < params_.limit)) inc = S(0);
    s_[slot] = past + inc;

    st_.tick = k + 1;
    st_.output = u_rc;
    faults_ = fb | (valid ? Fault::none : Fault::non_finite_input) |
              (acc != u_rc ? Fault::saturated : Fault::none);
    return u_fb + u_rc;
  }

  /// New parameters, validated as in `make`; on error nothing changes. A new period
  /// time-scales the stored period (see `set_period`).
  [[nodiscard]] Status set_params(const Params& params) noexcept {
    auto k = design(params);
    if (!k.ok()) return k.error();
    const S old_period = params_.period;
    const detail_coeffs old = k_;
    params_ = params;
    k_ = k.value();
    // A new lead leaves delays lead' + 1 … lead uncompleted (or completes them twice): refill
    // them from one period earlier, as a new period does.
    if (params.period != old_period || k_.lead != old.lead) remap(old, old_period, params.period / old_period, S(0));
    return {};
  }

  /// A new period N (samples), the other parameters kept: the stored period is resampled onto
  /// the new length (delay d becomes d·N_old/N), so u_rc continues without a jump.
  [[nodiscard]] Status set_period(S period) noexcept {
    Params p = params_;
    p.period = period;
    return set_params(p);
  }

  /// The reference jumped in phase: r(k) is now what r(k + k_shift) would have been. The stored
  /// period is shifted by k_shift samples (modulo N), so the learned command follows.
  void rephase(std::int64_t k_shift) noexcept {
    const S n = params_.period;
    S shift = std::fmod(static_cast<S>(k_shift), n);
    if (shift < S(0)) shift += n;
    remap(k_, n, S(1), -shift);
  }

  /// Freezes (false) or resumes (true) learning by hand; the stored period keeps playing.
  void set_learning(bool on) noexcept { learning_ = on; }
  [[nodiscard]] bool learning() const noexcept { return learning_ && !st_.frozen; }

  /// Clears the memory and resets the wrapped controller.
  void reset() noexcept {
    inner_.reset();
    s_.fill(S(0));
    urc_.fill(S(0));
    st_ = State{};
    faults_ = Fault::none;
  }

  /// The wrapped controller's flags of the last step OR-ed with the memory's
  /// (non_finite_input, saturated when |u_rc| was limited).
  [[nodiscard]] Fault faults() const noexcept { return faults_; }
  /// u_rc of the last step.
  [[nodiscard]] S learned_output() const noexcept { return st_.output; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  [[nodiscard]] const C& controller() const noexcept { return inner_; }
  [[nodiscard]] C& controller() noexcept { return inner_; }

 private:
  static constexpr std::uint64_t mask = capacity - 1;

  struct detail_coeffs {
    std::array<S, taps> h{};
    std::uint64_t first_delay = 0;   // D0 = ⌊N⌋ − H
    std::uint64_t lead = 0;
    std::int64_t whole_period = 0;   // ⌈N⌉
    S gain = 0;
  };

  [[nodiscard]] static Result<detail_coeffs> design(const Params& p) noexcept {
    constexpr S lo = S(2 * QHalf + 2);
    if (!is_finite(p.period))
      return make_error(ErrorCode::non_finite, "Repetitive: period = ", p.period, " must be finite");
    if (!(p.period >= lo) || p.period > S(MaxPeriod))
      return make_error(ErrorCode::invalid_argument, "Repetitive: period = ", p.period, " samples must lie in [", lo,
                        ", MaxPeriod = ", MaxPeriod, "]");
    if (!is_finite(p.gain))
      return make_error(ErrorCode::non_finite, "Repetitive: gain = ", p.gain, " must be finite");
    if (p.gain < S(0)) return make_error(ErrorCode::invalid_argument, "Repetitive: gain = ", p.gain, " must be >= 0");
    const auto whole = static_cast<std::int64_t>(std::floor(p.period));
    const std::int64_t max_lead = whole - static_cast<std::int64_t>(QHalf) - 1;
    if (p.lead < 0 || p.lead > max_lead)
      return make_error(ErrorCode::invalid_argument, "Repetitive: lead = ", p.lead, " must lie in [0, floor(period) - ",
                        QHalf, " - 1 = ", max_lead, "]");
    if (std::isnan(p.limit) || !(p.limit > S(0)))
      return make_error(ErrorCode::invalid_argument, "Repetitive: limit = ", p.limit, " must be > 0");
    S sum = p.q[0];
    S scale = std::abs(p.q[0]);
    for (std::size_t i = 0; i <= QHalf; ++i)
      if (!is_finite(p.q[i])) return make_error(ErrorCode::non_finite, "Repetitive: q[", i, "] = ", p.q[i], " must be finite");
    for (std::size_t i = 1; i <= QHalf; ++i) {
      sum += S(2) * p.q[i];
      scale += S(2) * std::abs(p.q[i]);
    }
    const S tol = S(64) * std::numeric_limits<S>::epsilon() * scale;
    if (!(std::abs(sum - S(1)) <= tol))
      return make_error(ErrorCode::invalid_argument, "Repetitive: q0 + 2 (q1 + ... + qH) = ", sum,
                        " must be 1 (Q(1) = 1: the memory must hold a constant)");
    constexpr int grid = 64 * (static_cast<int>(QHalf) + 1);
    for (int i = 0; i <= grid; ++i) {
      const S theta = std::numbers::pi_v<S> * static_cast<S>(i) / static_cast<S>(grid);
      const S qv = detail::repetitive_q_response<S, QHalf>(p.q, theta);
      if (std::abs(qv) > S(1) + tol)
        return make_error(ErrorCode::invalid_argument, "Repetitive: |Q| = ", std::abs(qv), " > 1 at omega = ", theta,
                          " rad/sample; Q must not amplify any frequency");
    }
    detail_coeffs k{};
    const S f = p.period - static_cast<S>(whole);
    // Delay D0 + j: the (1 − f) part of tap i = H − j, the f part of tap i = H + 1 − j.
    for (std::size_t j = 0; j < taps; ++j) {
      S v = S(0);
      if (j <= 2 * QHalf) v += (S(1) - f) * p.q[j >= QHalf ? j - QHalf : QHalf - j];
      if (j >= 1) v += f * p.q[j - 1 >= QHalf ? j - 1 - QHalf : QHalf - (j - 1)];
      k.h[j] = v;
    }
    k.first_delay = static_cast<std::uint64_t>(whole) - QHalf;
    k.lead = static_cast<std::uint64_t>(p.lead);
    k.whole_period = static_cast<std::int64_t>(std::ceil(p.period));
    k.gain = p.gain;
    return k;
  }

  /// Rewrites both buffers so that the new value at delay d is the old one at delay a·d + b
  /// (linear interpolation; wrapped by the old period into the stored range).
  void remap(const detail_coeffs& old, S old_period, S a, S b) noexcept {
    std::array<S, capacity> tmp{};
    const std::uint64_t k = st_.tick;  // the next tick: s is stored for delays ≥ lead + 1, u_rc for ≥ 1
    const auto pull = [&](const std::array<S, capacity>& buf, S d, S newest) noexcept {
      S src = a * d + b;
      const S oldest = static_cast<S>(capacity) - S(2) + newest - S(1);
      while (src < newest) src += old_period;
      while (src > oldest) src -= old_period;
      if (src < newest) src = newest;
      const S fl = std::floor(src);
      const S fr = src - fl;
      const auto di = static_cast<std::uint64_t>(fl);
      return (S(1) - fr) * buf[(k - di) & mask] + fr * buf[(k - di - 1) & mask];
    };
    // s: the new memory is read at delays lead' + 1 … first_delay' + taps (+ growth); fill the
    // whole ring from delay lead' + 1 on.
    const S s_newest = static_cast<S>(old.lead + 1);
    for (std::uint64_t d = k_.lead + 1; d < capacity + k_.lead; ++d)
      tmp[(k - d) & mask] = pull(s_, static_cast<S>(d), s_newest);
    s_ = tmp;
    for (std::uint64_t d = 1; d < capacity; ++d) tmp[(k - d) & mask] = pull(urc_, static_cast<S>(d), S(1));
    urc_ = tmp;
  }

  Repetitive(C controller, const Params& params, const detail_coeffs& k) noexcept
      : inner_(std::move(controller)), params_(params), k_(k) {
    reset();
  }

  C inner_;
  Params params_;
  detail_coeffs k_;
  std::array<S, capacity> s_{};
  std::array<S, capacity> urc_{};
  State st_{};
  bool learning_ = true;
  Fault faults_ = Fault::none;
};

/// `Repetitive<C>::make` with the template arguments deduced from the controller.
template <std::size_t MaxPeriod = 256, std::size_t QHalf = 1, Controller C>
[[nodiscard]] Result<Repetitive<C, typename C::scalar_type, MaxPeriod, QHalf>> make_repetitive(
    C controller, const RepetitiveParams<typename C::scalar_type, QHalf>& params) noexcept {
  return Repetitive<C, typename C::scalar_type, MaxPeriod, QHalf>::make(std::move(controller), params);
}

}  // namespace magctl
