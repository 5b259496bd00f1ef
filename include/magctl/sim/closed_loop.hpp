#pragma once
/// \file sim/closed_loop.hpp
/// The closed-loop and open-loop runners: a plant, a controller and a reference stepped
/// together with sensor noise, A/D and D/A quantisation, command saturation and a
/// computation delay, each sample handed to a sink.
///
/// Tick k, t = kT, in this order (d = `delay`, p = `preview`):
///
/// | # | step                                                                              |
/// |---|-----------------------------------------------------------------------------------|
/// | 1 | y_true(k): `plant.output()` before the first step, then what the previous `plant.step` returned |
/// | 2 | m(k) = adc(y_true(k) + n(k)),  n(k) = `GaussianNoise{noise_std, seed, stream 0}.at(k)` |
/// | 3 | c(k) = controller.step(r(k + p), m(k))                                            |
/// | 4 | u(k) = dac(clamp(c(k − d), ±u_limit)), u(k) = 0 for k < d; `saturated` if clamped  |
/// | 5 | y_true(k + 1) = plant.step(u(k))                                                  |
/// | 6 | sink(LoopSample{kT, r(k), m(k), y_true(k), u(k), controller.faults() \| runner flags}) |
/// | 7 | stop with `diverged` if y_true(k + 1) is non-finite or \|y_true(k + 1)\| > divergence_bound |
///
/// The tracking error is e(k) = r(k) − y_true(k). Conventions this fixes:
/// - A plant's `step(u)` result is read as the output at the *next* tick (it holds u for one
///   period and returns y at its end, as sim/jiles_atherton.hpp does). A `DiscretePlant`
///   returns C x(k) + D u(k) instead: in this runner that value becomes y_true(k + 1), so a
///   D = 0 model sees one more sample of delay than its own difference equation, and a
///   feedthrough D is applied without an algebraic loop.
/// - With delay d the controller's command reaches the plant d ticks later (the thesis's
///   "computation delay inside the loop"; docs/thesis.md, correction 10: the loop's stability depends on it).
/// - The sample of the tick at which divergence is detected is recorded (its y_true(k) was
///   finite); y_true(k + 1) never is, so a record holds finite plant outputs only.
/// - A non-finite command c(k − d) is not applied: the previous u is held and the sample gets
///   `Fault::non_finite_input`.
/// - Each run starts from `plant.reset()`, `controller.reset()`, `reference.reset()`.
///
/// Capacity: `delay` and `preview` are at most the template parameter MaxDelay (default 16):
/// the delay line and the reference look-ahead are inline arrays of MaxDelay + 1 samples.
/// `run_closed_loop<64>(…)` raises it.
///
/// `run_open_loop(plant, input, options, sink)` drives the plant with u(k) = dac(clamp(input(k),
/// ±u_limit)) for identification records: the same noise and ADC on y; the sample's r is the
/// raw input value. `preview` and `delay` must be 0 there.
///
/// Summary: `samples_run` ticks executed; `saturated` ticks whose command was clamped;
/// `faulted` ticks whose controller raised a fault or whose command was non-finite;
/// `diverged` as in step 7. Options are validated once (the error names the option); the loop
/// itself is noexcept, O(1) per tick, allocation-free (the sink must be too).

#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string_view>
#include <type_traits>
#include <utility>

#include "magctl/core/concepts.hpp"
#include "magctl/core/delay_line.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/noise.hpp"
#include "magctl/sim/quantiser.hpp"
#include "magctl/sim/reference.hpp"

namespace magctl::sim {

template <Scalar S>
struct LoopOptions {
  S sample_time = 0;         ///< T > 0 [s]
  std::int64_t samples = 0;  ///< ticks to run, > 0
  int preview = 0;           ///< the controller sees r(k + preview); 0 … MaxDelay
  int delay = 0;             ///< c(k) reaches the plant at k + delay; 0 … MaxDelay
  S noise_std = 0;           ///< σ of the sensor noise added before the ADC, ≥ 0 [output unit]
  std::uint64_t seed = 1;    ///< noise seed
  std::optional<Quantiser<S>> adc, dac;  ///< none: no quantisation
  S u_limit = std::numeric_limits<S>::infinity();  ///< |u| ≤ u_limit at the plant input, > 0
  S divergence_bound = S(1e6);  ///< stop when |y_true| exceeds it (or is non-finite), > 0
};

template <Scalar S>
struct LoopSample {
  S t = 0;           ///< kT [s]
  S r = 0;           ///< r(k) (open loop: the input value)
  S y_measured = 0;  ///< m(k), what the controller saw
  S y_true = 0;      ///< y_true(k)
  S u = 0;           ///< u(k), applied to the plant
  Fault faults = Fault::none;
  /// c(k), the controller's command of this tick (open loop: the input value), before the loop's
  /// delay: with y_measured the row of docs/timing.md — a model identified from (command,
  /// y_measured) counts the whole loop (nk = 1 + delay for a plant whose step holds u one period).
  S command = 0;
};

template <Scalar S>
struct LoopSummary {
  std::int64_t samples_run = 0;
  std::int64_t saturated = 0;
  std::int64_t faulted = 0;
  bool diverged = false;
};

/// A sink that writes each sample into caller-owned spans (an empty span is skipped). The
/// runners refuse to start if a non-empty span is shorter than `samples`.
template <Scalar S>
struct Recorder {
  std::span<S> t{}, r{}, y_measured{}, y_true{}, u{};
  std::span<Fault> faults{};
  std::span<S> command{};  ///< c(k), before the loop's delay (LoopSample::command)
  std::int64_t written = 0;  ///< samples written so far

  void operator()(const LoopSample<S>& s) noexcept {
    const auto i = static_cast<std::size_t>(written);
    put(t, i, s.t);
    put(r, i, s.r);
    put(y_measured, i, s.y_measured);
    put(y_true, i, s.y_true);
    put(u, i, s.u);
    if (i < faults.size()) faults[i] = s.faults;
    put(command, i, s.command);
    ++written;
  }

  /// Every non-empty span holds at least `samples` values.
  [[nodiscard]] Status check_capacity(std::int64_t samples) const noexcept {
    const auto need = static_cast<std::size_t>(samples);
    const auto check = [need](std::string_view name, std::size_t size) -> Status {
      if (size != 0 && size < need)
        return make_error(ErrorCode::size_mismatch, "Recorder: span ", name, " holds ", size,
                          " samples, fewer than options.samples = ", need);
      return {};
    };
    MAGCTL_TRY(check("t", t.size()));
    MAGCTL_TRY(check("r", r.size()));
    MAGCTL_TRY(check("y_measured", y_measured.size()));
    MAGCTL_TRY(check("y_true", y_true.size()));
    MAGCTL_TRY(check("u", u.size()));
    MAGCTL_TRY(check("faults", faults.size()));
    MAGCTL_TRY(check("command", command.size()));
    return {};
  }

 private:
  static void put(std::span<S> dst, std::size_t i, S v) noexcept {
    if (i < dst.size()) dst[i] = v;
  }
};

namespace detail {

/// Validates the options shared by both runners.
template <Scalar S>
[[nodiscard]] Status check_loop_options(std::string_view who, const LoopOptions<S>& o, int max_delay) noexcept {
  if (!is_finite(o.sample_time))
    return make_error(ErrorCode::non_finite, who, ": options.sample_time = ", o.sample_time, " must be finite");
  if (!(o.sample_time > S(0)))
    return make_error(ErrorCode::invalid_argument, who, ": options.sample_time = ", o.sample_time, " must be > 0");
  if (o.samples <= 0)
    return make_error(ErrorCode::invalid_argument, who, ": options.samples = ", o.samples, " must be > 0");
  if (o.preview < 0 || o.preview > max_delay)
    return make_error(ErrorCode::invalid_argument, who, ": options.preview = ", o.preview, " must be in 0 ... ",
                      max_delay, " (the MaxDelay template parameter)");
  if (o.delay < 0 || o.delay > max_delay)
    return make_error(ErrorCode::invalid_argument, who, ": options.delay = ", o.delay, " must be in 0 ... ",
                      max_delay, " (the MaxDelay template parameter)");
  if (!is_finite(o.noise_std))
    return make_error(ErrorCode::non_finite, who, ": options.noise_std = ", o.noise_std, " must be finite");
  if (o.noise_std < S(0))
    return make_error(ErrorCode::invalid_argument, who, ": options.noise_std = ", o.noise_std, " must be >= 0");
  if (!(o.u_limit > S(0)))
    return make_error(ErrorCode::invalid_argument, who, ": options.u_limit = ", o.u_limit,
                      " must be > 0 (infinity: no limit)");
  if (!(o.divergence_bound > S(0)))
    return make_error(ErrorCode::invalid_argument, who, ": options.divergence_bound = ", o.divergence_bound,
                      " must be > 0 (infinity: only non-finite outputs stop the run)");
  return {};
}

template <class Sink>
concept CapacityChecked = requires(const std::remove_cvref_t<Sink>& s, std::int64_t n) {
  { s.check_capacity(n) } -> std::same_as<Status>;
};

template <Scalar S, class Sink>
[[nodiscard]] Status check_sink(const Sink& sink, std::int64_t samples) noexcept {
  static_assert(std::is_nothrow_invocable_v<Sink&, const LoopSample<S>&>,
                "run_closed_loop: the sink must be callable as sink(const LoopSample<S>&) noexcept");
  if constexpr (CapacityChecked<Sink>) {
    return sink.check_capacity(samples);
  } else {
    (void)sink;
    (void)samples;
    return {};
  }
}

/// The sensor path m = adc(y + n(k)).
template <Scalar S>
struct SensorPath {
  GaussianNoise<S> noise;
  std::optional<Quantiser<S>> adc;
  bool noisy = false;

  [[nodiscard]] S measure(S y, std::int64_t k) const noexcept {
    S m = y;
    if (noisy) m += noise.at(static_cast<std::uint64_t>(k));
    if (adc) m = (*adc)(m);
    return m;
  }
};

template <Scalar S>
[[nodiscard]] SensorPath<S> make_sensor_path(const LoopOptions<S>& o) noexcept {
  // noise_std was validated: make cannot fail.
  return {GaussianNoise<S>::make({o.noise_std, o.seed, 0}).value(), o.adc, o.noise_std > S(0)};
}

/// The command path u = dac(clamp(c, ±u_limit)); a non-finite command holds the last u.
template <Scalar S>
struct ActuatorPath {
  S u_limit;
  std::optional<Quantiser<S>> dac;
  S held = S(0);

  /// u for the command c; raises `non_finite_input` (the held u is returned) or `saturated` in
  /// `flags` and counts a saturation in `saturated`. True when c was not finite.
  [[nodiscard]] bool apply(S c, S& u, Fault& flags, std::int64_t& saturated) noexcept {
    bool held_back = false;
    if (!is_finite(c)) {
      u = held;
      flags |= Fault::non_finite_input;
      held_back = true;
    } else {
      u = c;
      if (std::abs(u) > u_limit) {
        u = clamp(u, -u_limit, u_limit);
        flags |= Fault::saturated;
        ++saturated;
      }
      if (dac) u = (*dac)(u);
    }
    held = u;
    return held_back;
  }
};

/// True if y must stop the run.
template <Scalar S>
[[nodiscard]] bool diverges(S y, S bound) noexcept {
  return !is_finite(y) || std::abs(y) > bound;
}

}  // namespace detail

/// Runs `options.samples` ticks of the loop in the file comment; see there for the order.
template <int MaxDelay = 16, Plant P, Controller C, Reference R, class Sink>
  requires(MaxDelay >= 0)
[[nodiscard]] Result<LoopSummary<typename P::scalar_type>> run_closed_loop(P& plant, C& controller, R& reference,
                                                  const LoopOptions<typename P::scalar_type>& options,
                                                  Sink&& sink) noexcept {
  using S = typename P::scalar_type;
  static_assert(std::same_as<S, typename C::scalar_type>,
                "run_closed_loop: the plant and the controller must have the same scalar type");
  static_assert(std::same_as<S, typename R::scalar_type>,
                "run_closed_loop: the plant and the reference must have the same scalar type");
  MAGCTL_TRY(detail::check_loop_options("run_closed_loop", options, MaxDelay));
  MAGCTL_TRY((detail::check_sink<S>(sink, options.samples)));

  plant.reset();
  controller.reset();
  reference.reset();
  const auto sensor = detail::make_sensor_path(options);
  auto delay_line = DelayLine<S, static_cast<std::size_t>(MaxDelay)>::make(static_cast<std::size_t>(options.delay)).value();

  // r(k) … r(k + preview) in a ring of MaxDelay + 1 slots.
  constexpr int ring_size = MaxDelay + 1;
  std::array<S, static_cast<std::size_t>(ring_size)> ring{};
  const int preview = options.preview;
  for (int i = 0; i <= preview; ++i) ring[static_cast<std::size_t>(i)] = static_cast<S>(reference.step());
  int now_slot = 0;

  LoopSummary<S> summary;
  S y = plant.output();
  if (detail::diverges(y, options.divergence_bound)) {
    summary.diverged = true;
    return summary;
  }
  detail::ActuatorPath<S> actuator{options.u_limit, options.dac};
  const S t_step = options.sample_time;
  for (std::int64_t k = 0; k < options.samples; ++k) {
    int ahead_slot = now_slot + preview;
    if (ahead_slot >= ring_size) ahead_slot -= ring_size;
    const S r_now = ring[static_cast<std::size_t>(now_slot)];
    const S m = sensor.measure(y, k);
    const S c = static_cast<S>(controller.step(ring[static_cast<std::size_t>(ahead_slot)], m));
    const S c_delayed = delay_line.step(c);

    Fault flags = controller.faults();
    const bool controller_fault = flags != Fault::none;
    S u;
    const bool command_fault = actuator.apply(c_delayed, u, flags, summary.saturated);
    if (controller_fault || command_fault) ++summary.faulted;

    const S y_next = static_cast<S>(plant.step(u));
    sink(LoopSample<S>{static_cast<S>(k) * t_step, r_now, m, y, u, flags, c});
    ++summary.samples_run;
    if (detail::diverges(y_next, options.divergence_bound)) {
      summary.diverged = true;
      break;
    }
    y = y_next;

    // r(k + preview + 1) into the slot r(k) leaves.
    int fill_slot = ahead_slot + 1;
    if (fill_slot >= ring_size) fill_slot -= ring_size;
    ring[static_cast<std::size_t>(fill_slot)] = static_cast<S>(reference.step());
    now_slot = now_slot + 1 == ring_size ? 0 : now_slot + 1;
  }
  return summary;
}

/// Drives the plant open loop with u(k) = dac(clamp(input(k), ±u_limit)); see the file comment.
template <Plant P, Reference R, class Sink>
[[nodiscard]] Result<LoopSummary<typename P::scalar_type>> run_open_loop(P& plant, R& input, const LoopOptions<typename P::scalar_type>& options,
                                                Sink&& sink) noexcept {
  using S = typename P::scalar_type;
  static_assert(std::same_as<S, typename R::scalar_type>,
                "run_open_loop: the plant and the input must have the same scalar type");
  if (options.preview != 0 || options.delay != 0)
    return make_error(ErrorCode::invalid_argument, "run_open_loop: options.preview = ", options.preview,
                      " and options.delay = ", options.delay, " must be 0 (no controller in an open loop)");
  MAGCTL_TRY(detail::check_loop_options("run_open_loop", options, 0));
  MAGCTL_TRY((detail::check_sink<S>(sink, options.samples)));

  plant.reset();
  input.reset();
  const auto sensor = detail::make_sensor_path(options);
  LoopSummary<S> summary;
  S y = plant.output();
  if (detail::diverges(y, options.divergence_bound)) {
    summary.diverged = true;
    return summary;
  }
  detail::ActuatorPath<S> actuator{options.u_limit, options.dac};
  for (std::int64_t k = 0; k < options.samples; ++k) {
    const S v = static_cast<S>(input.step());
    const S m = sensor.measure(y, k);
    Fault flags = Fault::none;
    S u;
    if (actuator.apply(v, u, flags, summary.saturated)) ++summary.faulted;
    const S y_next = static_cast<S>(plant.step(u));
    sink(LoopSample<S>{static_cast<S>(k) * options.sample_time, v, m, y, u, flags, v});
    ++summary.samples_run;
    if (detail::diverges(y_next, options.divergence_bound)) {
      summary.diverged = true;
      break;
    }
    y = y_next;
  }
  return summary;
}

}  // namespace magctl::sim
