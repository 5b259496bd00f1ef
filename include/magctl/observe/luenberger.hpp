#pragma once
/// \file observe/luenberger.hpp
/// Full-order Luenberger observer of a discrete SISO plant, in predictor and current-estimate
/// form, with the correct innovation (the plant's feedthrough D u included).
///
/// Plant (the model the observer is made from):
///
///     x(k+1) = A x(k) + B u(k),   y(k) = C x(k) + D u(k)
///
/// Predictor form (gain L; the estimate of x(k) uses measurements up to y(k−1)):
///
///     x̂(k+1|k) = A x̂(k|k−1) + B u(k) + L ( y(k) − C x̂(k|k−1) − D u(k) )
///     error  e(k) = x(k) − x̂(k|k−1):      e(k+1) = (A − L C) e(k)
///
/// Current-estimate form (gain M; the estimate of x(k) also uses y(k)):
///
///     x̄(k)   = A x̂(k−1|k−1) + B u(k−1)                      (time update, the prior)
///     x̂(k|k) = x̄(k) + M ( y(k) − C x̄(k) − D u(k) )           (measurement update)
///     error  ẽ(k) = x(k) − x̂(k|k):        ẽ(k) = (A − M C A) ẽ(k−1)
///     (the prior's error obeys A − A M C, which has the same eigenvalues)
///
/// The thesis's observer (eq. 4.3) writes the innovation as y − C x̂, dropping D u; with the
/// thesis's model (D = 7.56) that makes the estimate follow the input instead of the state
/// (docs/thesis.md, correction 5). Here the innovation is always y − C x̂ − D u.
///
/// Sources: Franklin, Powell & Workman, *Digital Control of Dynamic Systems* (3rd ed.), §8.2
/// (prediction and current estimators); Ogata, *Discrete-Time Control Systems* (2nd ed.),
/// ch. 6 (state observers); thesis §4.3, eq. 4.3–4.4 (continuous-time, D u omitted).
///
/// | symbol | size | meaning                                           |
/// |--------|------|---------------------------------------------------|
/// | A      | N×N  | plant state matrix (from `model()`)               |
/// | B, C   | N×1, 1×N | plant input and output matrices               |
/// | D      | 1×1  | plant feedthrough                                 |
/// | L or M | N    | `gain()`: L (predictor) or M (current)            |
/// | x̂      | N    | `estimate()`; `prediction()` is x̂(k+1|k)          |
/// | u, y   | 1, 1 | plant input u(k) and measurement y(k), same k     |
///
/// ## The per-sample protocol (how a controller uses it — no algebraic loop is possible)
///
/// Sample k is two calls. A controller that computes u(k) from the state estimate does:
///
///     obs.correct(y);                      // 1. measurement y(k) arrives
///     const auto& xh = obs.estimate();     // 2. x̂ to compute u(k) with — never depends on u(k)
///     S u = limits.apply(law(r, xh));      // 3. the controller's own work
///     obs.predict(u);                      // 4. advance with the u(k) actually applied
///
/// `step(u, y)` is `correct(y); predict(u);` for callers that know u(k) and y(k) together
/// (estimation from a record, open-loop simulation). Always advance with the *applied* u
/// (after limits): the observer must see what the plant saw.
///
/// What `estimate()` holds at each point:
///
/// | form      | after `correct(y(k))`                 | after `predict(u(k))` / `step` |
/// |-----------|---------------------------------------|--------------------------------|
/// | predictor | x̂(k|k−1)                              | x̂(k+1|k)                       |
/// | current, D = 0 | x̂(k|k)                           | x̂(k|k)                         |
/// | current, D ≠ 0 | x̄(k) = x̂(k|k−1) (see below)      | x̂(k|k)                         |
///
/// `prediction()` is x̂(k+1|k) after `predict` in both forms (x̂(k|k−1) between the calls), so
/// code that compares against the plant state after the plant has stepped can use it for
/// either form.
///
/// With D ≠ 0 the current estimate x̂(k|k) = x̄(k) + M(y(k) − C x̄(k)) − M D u(k) depends on u(k):
/// a control law computing u(k) from it would be an algebraic loop. So the current form with
/// D ≠ 0 does its measurement update inside `predict(u)`, once u(k) is known, and until then
/// `estimate()` is the prior x̄(k) — loop-free by construction (the same information as a
/// predictor with gain A M). `estimate_uses_current_measurement()` says which case applies.
///
/// ## Form and fused step
/// The form is a design-time choice, a template parameter: `LuenbergerObserver<S, N>` is the
/// predictor, `LuenbergerObserver<S, N, ObserverForm::current>` the current estimator. The
/// predictor's time update folds the feedthrough into a coefficient derived once,
///
///     x̂(k+1|k) = A x̂(k|k−1) + G u(k) + L (y(k) − C x̂(k|k−1)),   G = B − L D
///
/// (algebraically the innovation form above; u(k) reaches the next estimate through one
/// multiply-add), in `predict`, in `step` and in `advance`, so that `step(u, y)` and
/// `correct(y); predict(u)` give the same bits. The residual y − C x̂ is formed first, not
/// (A − L C) x̂ + L y: that form rounds two large terms and biases a slow observer. `advance(u, y, y_valid)`
/// is the composed controllers' entry: one whole sample whose u the caller guarantees finite
/// and whose y it has already tested (`y_valid`), with no test and no fault flag of its own.
/// `innovation()` is that of the last `correct`/`predict` pair (`step` and `advance` do not
/// compute it).
///
/// ## Faults
/// A non-finite y(k) is dropped (the sample is a pure model prediction, as when no measurement
/// arrives); a non-finite u(k) skips the time update (the estimate is held for that sample).
/// Either raises `Fault::non_finite_input` in `faults()` for that sample; the state is never
/// poisoned, and the next finite sample clears the flag. A y outside `set_measurement_range`
/// is dropped the same way (`Fault::out_of_range`); so is a finite y whose innovation exceeds
/// √max of the scalar (1e154 in double, 1.8e19 in float: no sensor's reading, and the update
/// would overflow — `non_finite_input`); an update that still overflows is not taken. `predict(u)` without a preceding
/// `correct(y)` is a model-only prediction; calling `correct` twice keeps the last y.
///
/// ## Guarantees
/// `make` validates once: finite gain, and stable error dynamics — spectral radius of A − L C
/// (predictor) or A − M C A (current) < 1 — else an `Error` naming the spectral radius.
/// `correct`, `predict` and `step` are `noexcept`, O(N²), allocation-free, branch-light.
/// N may be a capacity `up_to<Max>` (core/types.hpp): the order is then the model's run-time
/// order, every vector is inline storage of Max entries, and the same guarantees hold.
/// Feedthrough: `estimate()` after `correct(y(k))` depends on y(k) (current form, D = 0) or on
/// nothing of sample k; it never depends on u(k).

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <string_view>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace magctl {

/// Which estimate an observer keeps: x̂(k+1|k) from data up to k (predictor) or x̂(k|k) using
/// y(k) as well (current estimate).
enum class ObserverForm { predictor, current };

[[nodiscard]] constexpr std::string_view to_string(ObserverForm form) noexcept {
  return form == ObserverForm::predictor ? "predictor" : "current";
}

namespace detail::obs {

/// Largest eigenvalue magnitude of a square matrix (NaN if it has non-finite entries).
template <Scalar S, int N>
[[nodiscard]] S spectral_radius(const Mat<S, N, N>& m) noexcept {
  // Heap-free (core/spectral.hpp): Eigen's EigenSolver would pull malloc into firmware.
  if constexpr (is_capacity<N>) {
    // n×n inside a Max×Max block diagonal [m 0; 0 0]: the same spectral radius (the padding
    // adds eigenvalues 0), one instantiation per capacity.
    Mat<S, capacity<N>, capacity<N>> padded = Mat<S, capacity<N>, capacity<N>>::Zero();
    padded.topLeftCorner(m.rows(), m.cols()) = m;
    return spectral_radius_of<S, capacity<N>>(padded);
  } else {
    return spectral_radius_of<S, N>(m);
  }
}

/// The matrix whose eigenvalues govern the estimation error of `form` with `gain`.
template <Scalar S, int N>
[[nodiscard]] Mat<S, N, N> error_dynamics(const DiscreteStateSpace<S, N, 1, 1>& m, const Vec<S, N>& gain,
                                          ObserverForm form) noexcept {
  Mat<S, N, N> f = m.A();
  if (form == ObserverForm::predictor) {
    f.noalias() -= gain * m.C();
  } else {
    const Mat<S, 1, N> ca = m.C() * m.A();
    f.noalias() -= gain * ca;
  }
  return f;
}

}  // namespace detail::obs

/// The observer's state, visible for logging; `reset` restores it.
template <Scalar S, int N>
struct LuenbergerState {
  Vec<S, N> prior = zero_vector<S, N>(0);      ///< x̂(k|k−1): the predictor's state, the current form's x̄(k)
  Vec<S, N> posterior = zero_vector<S, N>(0);  ///< x̂(k|k): current form only (equals prior in the predictor)
  S innovation = S(0);  ///< of the last correct/predict pair
  S y = S(0);           ///< y(k) of a pending correct()
  bool measured = false;   ///< a finite y(k) was folded in this sample
  bool in_sample = false;  ///< correct() called, predict() pending
};

/// Luenberger observer of a SISO discrete plant; models the `Observer` concept.
template <Scalar S, int N, ObserverForm Form = ObserverForm::predictor>
class LuenbergerObserver {
  static_assert(N >= 1 || is_capacity<N>, "an observer needs at least one state");
  static constexpr bool predictor = Form == ObserverForm::predictor;

 public:
  using scalar_type = S;
  static constexpr int state_dim = N;
  static constexpr ObserverForm form_type = Form;
  using Model = DiscreteStateSpace<S, N, 1, 1>;
  using Vector = Vec<S, N>;
  using State = LuenbergerState<S, N>;

  /// An observer of `plant` with gain L (predictor) or M (current), starting from x̂ = 0.
  /// Refuses a non-finite gain (`non_finite`) and error dynamics that do not converge
  /// (`unstable`, naming the spectral radius).
  [[nodiscard]] static Result<LuenbergerObserver> make(const Model& plant, const Vector& gain) noexcept {
    auto rho = validate_gain(plant, gain);
    if (!rho.ok()) return rho.error();
    return LuenbergerObserver(plant, gain, *rho);
  }

  /// Measurement update with y(k). See the protocol in the file comment.
  [[gnu::always_inline]] void correct(S y) noexcept {
    faults_ = Fault::none;
    st_.in_sample = true;
    if (!is_finite(y) || y < y_lo_ || y > y_hi_) {
      faults_ |= is_finite(y) ? Fault::out_of_range : Fault::non_finite_input;
      st_.measured = false;
      if constexpr (!predictor) st_.posterior = st_.prior;
      return;
    }
    const S innovation = y - model_.C().row(0).dot(st_.prior);  // D u(k) is subtracted in predict()
    if (!(std::abs(innovation) <= absurd_)) {  // beyond √max: an update would overflow, no sensor reads it
      faults_ |= Fault::non_finite_input;
      st_.measured = false;
      if constexpr (!predictor) st_.posterior = st_.prior;
      return;
    }
    st_.measured = true;
    st_.y = y;
    st_.innovation = innovation;
    if constexpr (!predictor) {
      if (feedthrough_) {
        st_.posterior = st_.prior;  // x̂(k|k) needs u(k): completed in predict()
      } else {
        st_.posterior.noalias() = st_.prior + gain_ * st_.innovation;
      }
    }
  }

  /// Time update with the applied input u(k); completes sample k.
  [[gnu::always_inline]] void predict(S u) noexcept {
    if (!st_.in_sample) {  // no correct() this sample: a model-only prediction
      faults_ = Fault::none;
      st_.measured = false;
      if constexpr (!predictor) st_.posterior = st_.prior;
    }
    st_.in_sample = false;
    if (!is_finite(u)) {
      faults_ |= Fault::non_finite_input;
      st_.measured = false;
      st_.innovation = S(0);
      return;  // hold: prior (and posterior) keep their values
    }
    const bool measured = st_.measured;
    st_.measured = false;
    if (measured) {
      st_.innovation -= model_.D()(0, 0) * u;
    } else {
      st_.innovation = S(0);
    }
    const Vector before = st_.prior;
    if constexpr (predictor) {
      time_update(u, st_.y, measured);
    } else {
      if (feedthrough_ && measured) st_.posterior.noalias() = st_.prior + gain_ * st_.innovation;
      time_update(u, st_.y, measured);
    }
    hold_if_overflowed(before);
  }

  /// One whole sample with u(k) and y(k) of the same k: `correct(y); predict(u);` (the same
  /// state, bit for bit; `innovation()` is not computed).
  [[gnu::always_inline]] void step(S u, S y) noexcept {
    if constexpr (predictor) {
      faults_ = Fault::none;
      st_.in_sample = false;
      st_.measured = false;
      if (!is_finite(u)) {
        faults_ = Fault::non_finite_input;
        st_.innovation = S(0);
        return;
      }
      const bool in_range = is_finite(y) && y >= y_lo_ && y <= y_hi_;
      const bool y_ok = in_range && std::abs(y - model_.C().row(0).dot(st_.prior)) <= absurd_;
      if (!y_ok) faults_ = is_finite(y) && !in_range ? Fault::out_of_range : Fault::non_finite_input;
      const Vector before = st_.prior;
      time_update(u, y, y_ok);
      hold_if_overflowed(before);
    } else {
      correct(y);
      predict(u);
    }
  }

  /// One whole sample for a composed controller: u(k) must be finite, y(k) is used only if
  /// `y_valid`. No test, no fault flag (the caller gathers them).
  [[gnu::always_inline]] void advance(S u, S y, bool y_valid) noexcept {
    if constexpr (!predictor) {
      if (y_valid) {
        const S innovation = y - model_.C().row(0).dot(st_.prior) - model_.D()(0, 0) * u;
        st_.posterior.noalias() = st_.prior + gain_ * innovation;
      } else {
        st_.posterior = st_.prior;
      }
    }
    time_update(u, y, y_valid);
  }

  /// The state estimate (see the table in the file comment).
  [[nodiscard]] const Vector& estimate() const noexcept {
    if constexpr (predictor) {
      return st_.prior;
    } else {
      return st_.posterior;
    }
  }
  /// x̂(k+1|k) after `predict`; x̂(k|k−1) between `correct` and `predict`.
  [[nodiscard]] const Vector& prediction() const noexcept { return st_.prior; }
  /// y(k) − C x̂(k|k−1) − D u(k) of the last correct/predict pair (0 if it had no usable measurement).
  [[nodiscard]] S innovation() const noexcept { return st_.innovation; }
  /// True if `estimate()` after `correct(y(k))` already uses y(k) (current form with D = 0).
  [[nodiscard]] bool estimate_uses_current_measurement() const noexcept { return !predictor && !feedthrough_; }
  /// Faults raised during the current (or last) sample.
  [[nodiscard]] Fault faults() const noexcept { return faults_; }

  [[nodiscard]] const Model& model() const noexcept { return model_; }
  [[nodiscard]] const Vector& gain() const noexcept { return gain_; }
  [[nodiscard]] static constexpr ObserverForm form() noexcept { return Form; }
  /// Spectral radius of the error dynamics (A − L C or A − M C A), < 1.
  [[nodiscard]] S error_spectral_radius() const noexcept { return rho_; }
  [[nodiscard]] const State& state() const noexcept { return st_; }

  /// Back to x̂ = 0 with no sample pending.
  void reset() noexcept { reset(zero_vector<S, N>(model_.order())); }
  /// Back to the estimate `x0` (x̂(0|−1) = x̄(0) = x0) with no sample pending. A non-finite
  /// `x0` (or, for a capacity N, one whose size is not the model's order) resets to zero and
  /// raises `Fault::non_finite_input`.
  void reset(const Vector& x0) noexcept {
    faults_ = Fault::none;
    st_ = State{};
    bool size_ok = true;
    if constexpr (is_capacity<N>) size_ok = x0.size() == model_.order();
    if (size_ok && is_finite(x0)) {
      st_.prior = x0;
    } else {
      st_.prior = zero_vector<S, N>(model_.order());
      faults_ = Fault::non_finite_input;
    }
    st_.posterior = st_.prior;
  }

  /// The measurement's valid range (the sensor's full scale): a y outside is dropped as a
  /// non-finite one is, with `Fault::out_of_range`. Default: none (±∞). lo < hi, not NaN.
  [[nodiscard]] Status set_measurement_range(S lo, S hi) noexcept {
    if (lo != lo || hi != hi || !(lo < hi))
      return make_error(ErrorCode::invalid_argument, "LuenbergerObserver: measurement range [", lo, ", ", hi,
                        "] must satisfy lo < hi");
    y_lo_ = lo;
    y_hi_ = hi;
    return {};
  }

  /// Replaces the gain (state kept: bumpless), validated as in `make`; on error nothing changes.
  [[nodiscard]] Status set_gain(const Vector& gain) noexcept {
    auto rho = validate_gain(model_, gain);
    if (!rho.ok()) return rho.error();
    gain_ = gain;
    rho_ = *rho;
    derive();
    return {};
  }

 private:
  LuenbergerObserver(const Model& plant, const Vector& gain, S rho) noexcept
      : model_(plant), gain_(gain), feedthrough_(plant.D()(0, 0) != S(0)), rho_(rho) {
    derive();
    reset();
  }

  void derive() noexcept {
    if constexpr (predictor) g_ = model_.B().col(0) - gain_ * model_.D()(0, 0);
  }

  /// A finite but absurd y (1e308) can overflow the update: the sample is then not taken — the
  /// estimate stays where it was, flagged `non_finite_input` — so the state is never poisoned.
  void hold_if_overflowed(const Vector& before) noexcept {
    if (is_finite(st_.prior)) return;
    st_.prior = before;
    if constexpr (!predictor) st_.posterior = before;
    faults_ |= Fault::non_finite_input;
  }

  /// prior ← F prior + G u + L y (predictor, measured), A prior + B u (predictor, no
  /// measurement), A posterior + B u (current).
  [[gnu::always_inline]] void time_update(S u, S y, bool measured) noexcept {
    if constexpr (predictor) {
      if (measured) {
        // y − C x̂ first: it is small where x̂ is good, so its rounding is; (A − L C) x̂ + L y
        // would round two large terms, and its rounded A − L C biases a slow observer
        // coherently (measured: twice the error bound of the dead-time tests).
        const S residual = detail::scaled_minus_dot(S(1), y, model_.C().row(0), st_.prior);
        st_.prior = detail::affine(model_.A(), st_.prior, g_, u, gain_, residual);
      } else {
        st_.prior = detail::affine(model_.A(), st_.prior, model_.B().col(0), u);
      }
    } else {
      st_.prior = detail::affine(model_.A(), st_.posterior, model_.B().col(0), u);
    }
  }

  [[nodiscard]] static Result<S> validate_gain(const Model& plant, const Vector& gain) noexcept {
    if (gain.size() != plant.order())
      return make_error(ErrorCode::size_mismatch, "LuenbergerObserver: gain has ", gain.size(),
                        " entries, the model has ", plant.order(), " states");
    if (!is_finite(gain))
      return make_error(ErrorCode::non_finite, "LuenbergerObserver: gain has a non-finite entry");
    const S rho = detail::obs::spectral_radius<S, N>(detail::obs::error_dynamics(plant, gain, Form));
    if (!(rho < S(1)))
      return make_error(ErrorCode::unstable, "LuenbergerObserver: error dynamics ",
                        predictor ? "A - L C" : "A - M C A", " have spectral radius ", rho,
                        " >= 1: the estimate would not converge (", to_string(Form), " form)");
    return rho;
  }

  // parameters
  Model model_;
  Vector gain_;
  bool feedthrough_;
  S rho_;
  S y_lo_ = -std::numeric_limits<S>::infinity(), y_hi_ = std::numeric_limits<S>::infinity();
  S absurd_ = std::sqrt(std::numeric_limits<S>::max());  // an innovation beyond it is no measurement
  // derived coefficient (predictor): G = B − L D
  Vector g_ = zero_vector<S, N>(0);
  // state
  State st_{};
  Fault faults_ = Fault::none;
};

}  // namespace magctl
