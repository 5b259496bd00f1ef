#pragma once
/// \file control/repetitive.hpp
/// Plug-in repetitive control: a period memory added to the output of any feedback controller,
/// which learns a periodic command that cancels a periodic reference's (or disturbance's)
/// tracking error.
///
///     u(k)    = u_fb(k) + u_rc(k),         u_fb(k) = C.step(r(k), y(k)),   e = r − y
///     u_rc(k) = Q(z) · [ u_rc(k − N) + kr · e(k − N + m) ]
///     Q(z)    = q0 + Σ_{i=1..H} q_i (z^i + z^−i)          (zero phase, symmetric, 0 < Q(1) ≤ 1)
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
/// Q(1) = 1 holds a constant, and at the harmonics Q(e^{jω_k}) ≈ 1 the error tends to 0. A
/// scaled Q, Q(1) = ρ < 1 (Hara et al.'s "modified" memory with a leak), trades that for
/// robustness: |R| ≤ ρ |1 − kr e^{jωm} P| can stay below 1 where P's phase leaves ±90° (an
/// integrating C makes P ≈ jω/ki near DC, where no ρ = 1 design passes), and the steady error
/// at a harmonic is the feedback loop's times
///
///     (1 − Q) / (1 − Q (1 − kr e^{jωm} P))          (from u_rc = Q (u_rc + kr e^{jωm} e) there)
///
/// ## Implementation
/// The memory holds s(t) = u_rc(t) + kr e(t + m): at tick k the new error completes
/// s(k − m) = clamp(u_rc(k − m) + kr e(k), ±limit), and
///
///     u_rc(k) = clamp(Σ_j h_j s(k − D0 − j), ±limit),   D0 = ⌊N⌋ − H,  j = 0 … 2H + 1,
///
/// where h = Q's taps convolved with the linear-interpolation pair [1 − f, f], f = N − ⌊N⌋: a
/// non-integer period N = fs/f_ref (4000/47 = 85.1…) is a fractional delay by linear
/// interpolation, |1 − f + f e^{−jω}| ≤ 1: a mild low-pass that only adds to Q's (Thiran's
/// all-pass is not implemented: it is recursive, so each read would carry its own state).
/// The taps read the last period around delay N, so the
/// "non-causal" taps of Q are samples already stored. One ring of a power-of-two capacity
/// ≥ MaxPeriod + H + 2 holds s(t) at slot t mod capacity (u_rc(t) provisionally, until e(t + m)
/// completes it), mirrored one capacity on, so the 2H + 2 taps read contiguous memory from one
/// masked index: no modulo, no branch for the wrap, and one SIMD dot product (Eigen) for them.
/// With a preview p > 0 a ring of the last 16 references gives r(k); without, it is not kept.
///
/// | symbol | meaning                                     | rule                          |
/// |--------|---------------------------------------------|-------------------------------|
/// | N      | period in samples, fs/f (80 at 4 kHz, 50 Hz) | 2H + 2 ≤ N ≤ MaxPeriod, real |
/// | kr     | learning gain, actuator per output unit (V/µm) | 0 ≤ kr, finite             |
/// | m      | phase lead, samples                          | 0 ≤ m ≤ ⌊N⌋ − H − 1         |
/// | q_i    | Q's taps q0 … qH                              | finite, 0 < Q(1) ≤ 1, max|Q| ≤ 1 |
/// | limit  | bound on |u_rc|, actuator units              | > 0 (inf: none)               |
/// | p      | reference preview the caller applies, samples | 0 ≤ p ≤ 15: e(k) = r(k) − y(k) |
///
/// ## Safety
/// - |u_rc| ≤ limit, and every stored s within ±limit: an error that pushes a sample further
///   into the limit is not learned (anti-windup); `Fault::saturated` while |u_rc| is at the limit.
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
/// - `reset()` clears the memory and resets the wrapped controller. From rest u_rc(t < 0) = 0,
///   so the first m errors are stored as s(−m … −1) = kr e(0 … m−1) and learned like the rest.
///
/// Inputs r(k), y(k); output u(k); feedthrough as the wrapped controller's (u_rc(k) depends on
/// e(k) only through the memory, one period later). `step` is O(H) on top of the wrapped
/// controller (2H + 2 multiply-adds, two clamps, a few loads and stores), noexcept, heap-free;
/// `set_period`, `rephase` are O(capacity) with a stack array of the capacity. Models
/// `Controller`.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <type_traits>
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

/// Largest reference preview `Repetitive` can undo (its reference ring holds this many + 1).
inline constexpr int max_repetitive_preview = 15;

/// Parameters of `Repetitive` (QHalf = H: Q has 2H + 1 taps); validated by `make`, `set_params`.
template <Scalar S, std::size_t QHalf = 1>
struct RepetitiveParams {
  S period = 0;   ///< N = fs/f in samples (may be fractional), 2H + 2 ≤ N ≤ MaxPeriod
  S gain = 0;     ///< kr ≥ 0 (0: the memory only replays)
  int lead = 0;   ///< m, 0 ≤ m ≤ ⌊N⌋ − H − 1
  std::array<S, QHalf + 1> q = detail::default_repetitive_q<S, QHalf>();  ///< q0, q1 … qH
  S limit = std::numeric_limits<S>::infinity();  ///< |u_rc| ≤ limit, > 0
  /// p: the caller passes r(k + p), previewed for a wrapped controller that needs it (an
  /// observer-based law's horizon plus the loop's delay); the memory learns e(k) = r(k) − y(k)
  /// from the reference received p ticks earlier. 0 ≤ p ≤ max_repetitive_preview.
  int preview = 0;
};

/// The memory's flags and counters, visible for logging.
template <Scalar S>
struct RepetitiveState {
  std::uint64_t tick = 0;          ///< k: samples since reset
  std::int64_t saturated_run = 0;  ///< consecutive samples the wrapped controller was saturated
  S output = 0;                    ///< u_rc of the last step
};

/// Controller `C` plus a period memory of capacity MaxPeriod samples and a (2 QHalf + 1)-tap Q.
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
    const std::uint64_t k = st_.tick;
    // u_rc(k) from the stored period around delay N: taps contiguous thanks to the mirror, one
    // dot product (none of it waits for this sample's inputs).
    const S* p = ring_.data() + ((k - k_.read_offset) & mask);
    const S acc = k_.h.dot(Eigen::Map<const Taps>(p));
    const S u_rc = std::min(std::max(acc, k_.low), k_.high);
    // Provisional s(k) = u_rc(k), completed (with its mirror) at tick k + m before any tap reads it.
    ring_[k & mask] = u_rc;

    // s(k − m) = u_rc(k − m) + kr e(k), kept within ±limit: nothing is learned further into the
    // limit (anti-windup), nothing while frozen, nothing from a non-finite sample.
    // r(k): r itself, or with a preview the reference received `preview` ticks ago (the ring is
    // kept only then: one predicted branch when there is none).
    // Before the ring holds r(k), e = y − y: nothing learned (and a non-finite y still flagged).
    S r_now = r;
    if (k_.preview != 0) [[unlikely]] {
      refs_[k & ref_mask] = r;
      r_now = k >= learn_from_ ? refs_[(k - k_.preview) & ref_mask] : y;
    }
    const S learn = k_.gain * (r_now - y);  // non-finite for a non-finite r or y (also with kr = 0)
    const std::int64_t run = has(inner_.faults(), Fault::saturated) ? st_.saturated_run + 1 : 0;
    st_.saturated_run = run;
    const bool learn_now = (std::abs(learn) <= std::numeric_limits<S>::max()) & (run <= freeze_after_);
    const std::size_t slot = (k - k_.lead) & mask;
    const S next = ring_[slot] + (learn_now ? learn : S(0));
    put(slot, std::min(std::max(next, k_.low), k_.high));

    st_.tick = k + 1;
    st_.output = u_rc;
    last_learn_ = learn;  // the flags are derived in faults(), off the sample path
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
    set_learning(learning_);
    // A new preview: the reference ring holds no r(k) for the next p ticks (it was not kept, or
    // held references of another lag): nothing is learned until it does.
    if (k_.preview != old.preview) learn_from_ = st_.tick + k_.preview;
    // A new lead leaves delays lead' + 1 … lead uncompleted (or completes them twice): refill
    // them from one period earlier, as a new period does.
    if (params.period != old_period || k_.lead != old.lead) remap(old, old_period, old_period / params.period, S(0));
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
  void set_learning(bool on) noexcept {
    learning_ = on;
    freeze_after_ = on ? k_.whole_period : -1;
  }
  [[nodiscard]] bool learning() const noexcept { return learning_ && !frozen(); }
  /// Learning frozen by a saturation of the wrapped controller longer than one period (⌈N⌉).
  [[nodiscard]] bool frozen() const noexcept { return st_.saturated_run > k_.whole_period; }

  /// Clears the memory and resets the wrapped controller.
  void reset() noexcept {
    inner_.reset();
    ring_.fill(S(0));
    refs_.fill(S(0));
    st_ = State{};
    last_learn_ = S(0);
    learn_from_ = k_.preview;
  }

  /// The wrapped controller's flags of the last step OR-ed with the memory's
  /// (non_finite_input: nothing learned; saturated: |u_rc| at the limit).
  [[nodiscard]] Fault faults() const noexcept {
    return inner_.faults() | (is_finite(last_learn_) ? Fault::none : Fault::non_finite_input) |
           (std::abs(st_.output) < params_.limit ? Fault::none : Fault::saturated);
  }
  /// u_rc of the last step.
  [[nodiscard]] S learned_output() const noexcept { return st_.output; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  [[nodiscard]] const C& controller() const noexcept { return inner_; }
  [[nodiscard]] C& controller() noexcept { return inner_; }

 private:
  static constexpr std::uint64_t mask = capacity - 1;
  static constexpr std::uint64_t ref_mask = max_repetitive_preview;  // ring of 16 references
  using Taps = Eigen::Matrix<S, static_cast<int>(taps), 1>;  // one SIMD dot product for the taps

  struct detail_coeffs {
    Taps h = Taps::Zero();           // h[j] multiplies s(k − D0 − taps + 1 + j): oldest first
    std::uint64_t read_offset = 0;   // D0 + taps − 1, D0 = ⌊N⌋ − H
    std::uint64_t lead = 0;
    std::uint64_t preview = 0;
    std::int64_t whole_period = 0;   // ⌈N⌉
    S gain = 0;
    S low = 0, high = 0;             // ∓limit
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
    if (p.preview < 0 || p.preview > max_repetitive_preview)
      return make_error(ErrorCode::invalid_argument, "Repetitive: preview = ", p.preview, " must lie in [0, ",
                        max_repetitive_preview, "]");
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
    if (!(sum > tol) || !(sum <= S(1) + tol))
      return make_error(ErrorCode::invalid_argument, "Repetitive: Q(1) = q0 + 2 (q1 + ... + qH) = ", sum,
                        " must lie in (0, 1] (1: the memory holds a constant; below 1 it leaks)");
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
      k.h[static_cast<Index>(taps - 1 - j)] = v;
    }
    k.read_offset = static_cast<std::uint64_t>(whole) - QHalf + taps - 1;
    k.lead = static_cast<std::uint64_t>(p.lead);
    k.preview = static_cast<std::uint64_t>(p.preview);
    k.whole_period = static_cast<std::int64_t>(std::ceil(p.period));
    k.gain = p.gain;
    k.low = -p.limit;
    k.high = p.limit;
    return k;
  }

  /// Writes slot i and its mirror one capacity on, so that the taps always read contiguous
  /// memory (two stores, no compare: cheaper than mirroring only the slots the taps wrap into).
  void put(std::size_t i, S v) noexcept {
    ring_[i] = v;
    ring_[i + capacity] = v;
  }

  /// Rewrites the ring so that the new value at delay d is the old one at delay a·d + b (linear
  /// interpolation between the completed samples, delays ≥ old lead + 1, wrapped by the old
  /// period into the stored range). The provisional slots (delays 1 … lead') take the value
  /// one period earlier, where u_rc ≈ s.
  void remap(const detail_coeffs& old, S old_period, S a, S b) noexcept {
    std::array<S, capacity> tmp{};
    const std::uint64_t k = st_.tick;  // the next tick
    const S newest = static_cast<S>(old.lead + 1);
    const S oldest = static_cast<S>(capacity) - S(2);
    for (std::uint64_t d = 1; d <= capacity; ++d) {
      S src = a * static_cast<S>(d) + b;
      while (src < newest) src += old_period;
      while (src > oldest) src -= old_period;
      src = clamp(src, newest, oldest);
      const S fl = std::floor(src);
      const S fr = src - fl;
      const auto di = static_cast<std::uint64_t>(fl);
      tmp[(k - d) & mask] = (S(1) - fr) * ring_[(k - di) & mask] + fr * ring_[(k - di - 1) & mask];
    }
    for (std::size_t i = 0; i < capacity; ++i) put(i, tmp[i]);
  }

  Repetitive(C controller, const Params& params, const detail_coeffs& k) noexcept
      : inner_(std::move(controller)), params_(params), k_(k) {
    set_learning(true);
    reset();
  }

  C inner_;
  Params params_;
  detail_coeffs k_;
  std::array<S, max_repetitive_preview + 1> refs_{};  // the last references received
  std::array<S, 2 * capacity> ring_{};  // s(t) at slot t mod capacity, mirrored one capacity on
  State st_{};
  bool learning_ = true;
  std::int64_t freeze_after_ = 0;  // learn while saturated_run ≤ this: ⌈N⌉, or −1 when learning is off
  S last_learn_ = 0;
  std::uint64_t learn_from_ = 0;  // with a preview p: the first tick whose r(k) the ring holds
};

/// `Repetitive<C>::make` with the template arguments deduced from the controller.
template <std::size_t MaxPeriod = 256, std::size_t QHalf = 1, Controller C>
[[nodiscard]] Result<Repetitive<C, typename C::scalar_type, MaxPeriod, QHalf>> make_repetitive(
    C controller, const RepetitiveParams<typename C::scalar_type, QHalf>& params) noexcept {
  return Repetitive<C, typename C::scalar_type, MaxPeriod, QHalf>::make(std::move(controller), params);
}

}  // namespace magctl
