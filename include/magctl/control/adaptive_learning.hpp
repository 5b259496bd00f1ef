#pragma once
/// \file control/adaptive_learning.hpp
/// The deployed learning controller with its gains kept matched to a drifting actuator: the
/// actuator's gain relative to the design model is estimated in the loop, and the loop's gains
/// (kp, ki and the learning filter L) are re-scaled by its inverse, so that the learning path's
/// gain kr L P — what the memory's small-gain check was passed with — stays where it was designed.
///
/// Per sample k (the timing rule of docs/timing.md: y(k) is the measurement received before u(k)):
///
///     ŷ(k)    = −Σ_{i=1..na} a_i ŷ(k − i) + Σ_{i=0..nb−1} b_i u(k − nk − i)   (the design model, driven by the applied u)
///     Δy(k)   ≈ ρ Δŷ(k),   Δx(k) = x(k) − x(k − 1)                   (gain ρ, RLS with forgetting λ)
///     u(k)    = LearningController(r(k), y(k))  with kp, ki, L scaled by s
///
/// The differences remove what the model does not explain slowly — the rest point moving with
/// the rod's expansion, the working point moving with the memory — so that ρ measures the gain of
/// the motion. RLS (Åström & Wittenmark, Adaptive Control, 2nd ed. 1995, §2.2, with forgetting)
/// on the scalar regressor φ = Δŷ(k): K = P φ / (λ + φ² P), ρ += K (Δy − φ ρ), P = (1 − K φ) P / λ
/// — updated only when (a) y(k) and y(k − 1) are valid measurements (finite, in the controller's
/// measurement range), (b) the regressor is rich enough: its exponentially weighted power
/// (weight λ) is at least `min_power` ("conditional updating", the same reference §11.2: without
/// excitation P would grow as λ^−k — covariance wind-up), and (c) P stays below `p_max`.
///
/// Every `update_every` samples: after `warmup` accepted updates ρ₀ is fixed — `reference_gain`
/// when given (1: the design model is the actuator as commissioned, so a gain already off at the
/// start is corrected too), else the first estimate (the gain at this working point and
/// amplitude, hysteresis included: only later changes are corrected); then the target scale is
/// s* = ρ₀ / ρ̂ and the scale moves towards it by at most `max_step` (relative) per update, within
/// [1/16, 16]. **Fallback:** an estimate that is not finite, of the other sign, or whose ratio
/// ρ̂ / ρ₀ lies outside [`min_ratio`, `max_ratio`] is implausible: the scale stays at its last
/// value (the last good design) and `Fault::ill_conditioned` is raised while it lasts.
///
/// | symbol      | meaning                                   | rule                         |
/// |-------------|-------------------------------------------|------------------------------|
/// | a, b, nk    | the design model, y = z^−nk B/A u         | na ≤ MaxOrder, 1 ≤ nb ≤ MaxOrder, 1 ≤ nk ≤ MaxDelay; A stable is the caller's (the commissioning's) |
/// | λ           | forgetting factor                         | (0.9, 1]                     |
/// | update_every| samples between re-scalings              | ≥ 1                          |
/// | warmup      | accepted updates before ρ₀ is taken       | ≥ 1                          |
/// | max_step    | largest relative change of s per update   | (0, 1]                       |
/// | min/max_ratio | plausible ρ̂ / ρ₀                         | 0 < min_ratio < 1 < max_ratio ≤ 16 |
/// | min_power   | excitation floor (power of Δŷ)            | > 0, finite                  |
/// | p_max       | bound on P                                | > 2 p_initial                |
///
/// Cost per sample: the inner controller's step, O(na + nb) for the model, a scalar RLS; a
/// re-scaling adds O(MaxFilter) once per `update_every` samples (its worst case: 2 MaxFilter + 4
/// multiplies). noexcept, heap-free. Models `Controller`.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "magctl/control/learning_controller.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/status.hpp"

namespace magctl {

template <Scalar S, std::size_t MaxOrder = 8>
struct GainAdaptationParams {
  std::array<S, MaxOrder + 1> a{S(1)};  ///< a_0 = 1, a_1 … a_na
  std::array<S, MaxOrder> b{};          ///< b_0 … b_{nb−1}
  int na = 0, nb = 1, nk = 1;
  S forgetting = S(0.9995);
  int update_every = 400;
  int warmup = 4000;
  S max_step = S(0.1);
  S min_ratio = S(0.5), max_ratio = S(2);
  S min_power = S(0);  ///< required: > 0
  S reference_gain = S(0);  ///< ρ₀: 0 — measured over the warm-up; else fixed (1: the design model as identified)
  S p_max = S(1e6);
  S p_initial = S(100);  ///< P(0)
};

template <Scalar S>
struct GainAdaptationState {
  S rho = 0;                     ///< the estimate ρ̂
  S rho0 = 0;                    ///< the reference gain (0 until taken)
  S scale = 1;                   ///< the scale in use
  std::int64_t accepted = 0;     ///< RLS updates made
  std::int64_t rescalings = 0;   ///< scale changes applied
  bool implausible = false;      ///< the last check found the estimate implausible
};

template <Scalar S, std::size_t MaxPeriod = 8192, std::size_t MaxFilter = 32, std::size_t QHalf = 8,
          std::size_t MaxOrder = 8, std::size_t MaxDelay = 16>
class AdaptiveLearningController {
 public:
  using scalar_type = S;
  using Inner = LearningController<S, MaxPeriod, MaxFilter, QHalf>;
  using InnerParams = typename Inner::Params;
  using Adaptation = GainAdaptationParams<S, MaxOrder>;
  using State = GainAdaptationState<S>;

  [[nodiscard]] static Status check(const Adaptation& a) noexcept {
    const auto fin = [](S v) { return std::isfinite(v); };
    if (a.na < 0 || a.na > static_cast<int>(MaxOrder) || a.nb < 1 || a.nb > static_cast<int>(MaxOrder) || a.nk < 1 ||
        a.nk > static_cast<int>(MaxDelay))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: na = ", a.na, ", nb = ", a.nb, ", nk = ", a.nk,
                        " must satisfy 0 <= na <= ", static_cast<int>(MaxOrder), ", 1 <= nb <= ", static_cast<int>(MaxOrder),
                        ", 1 <= nk <= ", static_cast<int>(MaxDelay));
    if (a.a[0] != S(1)) return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: a[0] = ", a.a[0], " must be 1");
    S bsum = 0;
    for (int i = 0; i <= a.na; ++i)
      if (!fin(a.a[static_cast<std::size_t>(i)]))
        return make_error(ErrorCode::non_finite, "AdaptiveLearningController: a[", i, "] is not finite");
    for (int i = 0; i < a.nb; ++i) {
      if (!fin(a.b[static_cast<std::size_t>(i)]))
        return make_error(ErrorCode::non_finite, "AdaptiveLearningController: b[", i, "] is not finite");
      bsum += std::abs(a.b[static_cast<std::size_t>(i)]);
    }
    if (!(bsum > S(0))) return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: b is all zero");
    if (!fin(a.forgetting) || !(a.forgetting > S(0.9)) || a.forgetting > S(1))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: forgetting = ", a.forgetting, " must be in (0.9, 1]");
    if (a.update_every < 1 || a.warmup < 1)
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: update_every = ", a.update_every,
                        ", warmup = ", a.warmup, " must be >= 1");
    if (!fin(a.max_step) || !(a.max_step > S(0)) || a.max_step > S(1))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: max_step = ", a.max_step, " must be in (0, 1]");
    if (!fin(a.min_ratio) || !fin(a.max_ratio) || !(a.min_ratio > S(0)) || !(a.min_ratio < S(1)) || !(a.max_ratio > S(1)) ||
        a.max_ratio > S(16))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: min_ratio = ", a.min_ratio, ", max_ratio = ",
                        a.max_ratio, " must satisfy 0 < min_ratio < 1 < max_ratio <= 16");
    if (!fin(a.min_power) || !(a.min_power > S(0)))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: min_power = ", a.min_power,
                        " must be > 0 (the excitation floor: without it the estimate winds up on a quiet loop)");
    if (!fin(a.reference_gain) || a.reference_gain < S(0))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: reference_gain = ", a.reference_gain,
                        " must be 0 (measured) or > 0");
    if (!fin(a.p_initial) || !(a.p_initial > S(0)) || !fin(a.p_max) || !(a.p_max > S(2) * a.p_initial))
      return make_error(ErrorCode::invalid_argument, "AdaptiveLearningController: p_initial = ", a.p_initial, ", p_max = ",
                        a.p_max, " must be finite with 0 < 2 p_initial < p_max");
    return {};
  }

  /// Validates both parameter sets; the learning controller on the heap (its period ring).
  [[nodiscard]] static Result<std::unique_ptr<AdaptiveLearningController>> make_unique(const InnerParams& p,
                                                                                         const Adaptation& a) {
    MAGCTL_TRY(check(a));
    auto inner = Inner::make_unique(p);
    if (!inner) return inner.error();
    std::unique_ptr<AdaptiveLearningController> c(new AdaptiveLearningController());
    c->inner_ = std::move(*inner);
    c->a_ = a;
    c->reset();
    return c;
  }

  [[nodiscard]] S step(S r, S y) noexcept {
    const Adaptation& a = a_;
    // The model's output for this sample, from the commands already applied.
    S yh = S(0);
    for (int i = 0; i < a.nb; ++i) yh += a.b[static_cast<std::size_t>(i)] * u_at(a.nk + i);
    for (int i = 1; i <= a.na; ++i) yh -= a.a[static_cast<std::size_t>(i)] * yh_at(i);
    if (!std::isfinite(yh)) yh = S(0);  // unreachable for finite commands and a stable A; kept safe
    push_yh(yh);
    const S dyh = yh - yh_at(1);
    // Excitation: the regressor's weighted power.
    const S lam = a.forgetting;
    power_ = lam * power_ + (S(1) - lam) * dyh * dyh;
    const auto& ip = inner_->params();
    const bool valid = std::isfinite(y) && y >= ip.y_min && y <= ip.y_max;
    if (valid && last_valid_ && power_ >= a.min_power && p_ < a.p_max) rls(dyh, y - last_y_);
    last_valid_ = valid;
    if (valid) last_y_ = y;

    if (++since_ >= a.update_every) {
      since_ = 0;
      rescale();
    }
    const S u = inner_->step(r, y);
    push_u(u);
    return u;
  }

  void reset() noexcept {
    inner_->reset();
    (void)inner_->set_gain_scale(S(1));
    st_ = State{};
    u_.fill(S(0));
    yh_.fill(S(0));
    at_ = 0;
    power_ = S(0);
    p_ = a_.p_initial;
    last_y_ = S(0);
    last_valid_ = false;
    since_ = 0;
  }

  [[nodiscard]] Fault faults() const noexcept {
    return inner_->faults() | (st_.implausible ? Fault::ill_conditioned : Fault::none);
  }
  [[nodiscard]] const State& state() const noexcept { return st_; }
  [[nodiscard]] const Inner& inner() const noexcept { return *inner_; }
  [[nodiscard]] const Adaptation& adaptation() const noexcept { return a_; }
  [[nodiscard]] Status set_period(S period) noexcept { return inner_->set_period(period); }

 private:
  static constexpr std::size_t history = std::bit_ceil(MaxOrder + MaxDelay + 1);

  AdaptiveLearningController() = default;

  [[nodiscard]] S u_at(int back) const noexcept { return u_[(at_ - static_cast<std::size_t>(back)) & (history - 1)]; }
  [[nodiscard]] S yh_at(int back) const noexcept { return yh_[(at_ - static_cast<std::size_t>(back)) & (history - 1)]; }
  // yh_ holds ŷ(k) at index at_ during step k; u_ gets u(k) at the end of it, then at_ advances.
  void push_yh(S v) noexcept { yh_[at_ & (history - 1)] = v; }
  void push_u(S v) noexcept {
    u_[at_ & (history - 1)] = v;
    ++at_;
  }

  void rls(S x, S dy) noexcept {
    const S lam = a_.forgetting;
    const S den = lam + x * x * p_;
    if (!(den > S(0)) || !std::isfinite(den)) return;
    const S k = p_ * x / den;
    const S rho = st_.rho + k * (dy - x * st_.rho);
    const S p = (S(1) - k * x) * p_ / lam;
    if (!std::isfinite(rho) || !std::isfinite(p)) return;
    st_.rho = rho;
    p_ = p;
    ++st_.accepted;
  }

  void rescale() noexcept {
    const Adaptation& a = a_;
    if (st_.accepted < a.warmup) return;
    if (st_.rho0 == S(0)) {
      if (a.reference_gain != S(0)) st_.rho0 = a.reference_gain;
      else if (std::isfinite(st_.rho) && st_.rho != S(0)) st_.rho0 = st_.rho;
      return;
    }
    const S ratio = st_.rho / st_.rho0;
    if (!std::isfinite(ratio) || !(ratio >= a.min_ratio) || !(ratio <= a.max_ratio)) {
      st_.implausible = true;  // keep the last good scale
      return;
    }
    st_.implausible = false;
    const S target = S(1) / ratio;
    const S lo = st_.scale * (S(1) - a.max_step), hi = st_.scale * (S(1) + a.max_step);
    const S next = std::clamp(std::clamp(target, lo, hi), S(1) / S(16), S(16));
    if (next != st_.scale && inner_->set_gain_scale(next)) {
      st_.scale = next;
      ++st_.rescalings;
    }
  }

  std::unique_ptr<Inner> inner_;
  Adaptation a_{};
  State st_{};
  std::array<S, history> u_{}, yh_{};
  std::size_t at_ = 0;
  S power_ = 0, p_ = 0, last_y_ = 0;
  bool last_valid_ = false;
  int since_ = 0;
};

}  // namespace magctl
