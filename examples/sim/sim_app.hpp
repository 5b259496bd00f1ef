#pragma once
/// \file examples/sim/sim_app.hpp
/// magctl-sim as functions, so the program (main.cpp) and its tests run the same code:
///
///     int run_sim(args, out, err)                       // the command line
///     Result<SimResult> simulate(const Scenario&, SimRecording)  // one closed-loop run, in memory
///
/// A `Scenario` (scenario.hpp, docs/scenarios.md) is turned into a plant, a reference and a
/// controller, run by `sim::run_closed_loop`, and measured while it runs by one
/// `sim::MetricAccumulator` per metric window (`tracking_metrics`' figures, in O(1) memory;
/// every sample is kept only for --trace, `SimRecording`). Exit statuses: 0 success, 1 the loop
/// diverged (the metrics up to there are printed), 2 usage error, a scenario that is refused
/// (the message names the JSON pointer) or an output (a file, stdout) that could not be
/// written. Outputs follow examples/common/output_file.hpp (docs/tools.md, "Output files").
///
/// Compile time: the plant and the reference are type-erased here (one small virtual `step`
/// each — fine in a tool, never in include/), so `run_closed_loop` is instantiated once per
/// controller type, not once per plant × controller pair; the controllers are a `std::variant`
/// visited once per run, and the hysteresis compensation wraps the chosen one behind one more
/// virtual call (`ErasedController`), adding one type rather than one per law. The PI fit of
/// `"fit": true` is compiled in a translation unit of its own (fit_pi.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <ostream>
#include <sstream>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/control/compensated.hpp"
#include "magctl/control/design.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/mrac.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_sector.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/error.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"
#include "magctl/core/timing.hpp"
#include "magctl/io/controller_file.hpp"
#include "magctl/sim/closed_loop.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/metrics.hpp"
#include "magctl/sim/noise.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "magctl/sim/quantiser.hpp"
#include "magctl/sim/reference.hpp"
#include "magctl/sim/thermal_actuator.hpp"
#if __has_include("magctl/sim/presets/terfenol.hpp")
#include "magctl/sim/presets/terfenol.hpp"
#define MAGCTL_SIM_HAS_TERFENOL 1
#endif

#include "../common/output_file.hpp"
#include "../firmware/thesis_controller.hpp"
#include "fit_pi.hpp"
#include "scenario.hpp"

namespace magctl::sim_tool {

using S = double;

enum ExitStatus : int { exit_ok = 0, exit_diverged = 1, exit_usage = 2 };

// ---------------------------------------------------------------------------------------------
// Type-erased plant and reference (tool-side only)

/// A plant behind one virtual call; `gain` scales its output (the "gain" perturbation).
class AnyPlant {
 public:
  using scalar_type = S;

  template <class P>
  static AnyPlant of(P plant, S gain = 1) {
    AnyPlant a;
    a.impl_ = std::make_unique<Model<P>>(std::move(plant));
    a.gain_ = gain;
    return a;
  }

  S step(S u) noexcept { return gain_ * impl_->step(u); }
  [[nodiscard]] S output() const noexcept { return gain_ * impl_->output(); }
  void reset() noexcept { impl_->reset(); }
  [[nodiscard]] bool valid() const noexcept { return impl_ != nullptr; }

 private:
  struct Base {
    virtual ~Base() = default;
    virtual S step(S u) noexcept = 0;
    [[nodiscard]] virtual S output() const noexcept = 0;
    virtual void reset() noexcept = 0;
  };
  template <class P>
  struct Model final : Base {
    explicit Model(P p) : plant(std::move(p)) {}
    S step(S u) noexcept override { return plant.step(u); }
    [[nodiscard]] S output() const noexcept override { return plant.output(); }
    void reset() noexcept override { plant.reset(); }
    P plant;
  };
  std::unique_ptr<Base> impl_;
  S gain_ = 1;
};

/// A reference behind one virtual call.
class AnyReference {
 public:
  using scalar_type = S;

  template <class R>
  static AnyReference of(R ref, S offset = 0) {
    AnyReference a;
    a.impl_ = std::make_unique<Model<R>>(std::move(ref));
    a.offset_ = offset;
    return a;
  }

  S step() noexcept { return offset_ + impl_->step(); }
  void reset() noexcept { impl_->reset(); }

 private:
  struct Base {
    virtual ~Base() = default;
    virtual S step() noexcept = 0;
    virtual void reset() noexcept = 0;
  };
  template <class R>
  struct Model final : Base {
    explicit Model(R r) : ref(std::move(r)) {}
    S step() noexcept override { return static_cast<S>(ref.step()); }
    void reset() noexcept override { ref.reset(); }
    R ref;
  };
  std::unique_ptr<Base> impl_;
  S offset_ = 0;
};

/// "amplitude_steps": r(k) = c + a(k) w(k), w the waveform built with unit amplitude (or with
/// the file's amplitudes, for a sum of tones, and a(k) a scale) and offset 0, a(k) the value of
/// the last step whose sample k_j = ⌈time_j · fs − 1/4⌉ (the metrics windows' edge rule) is ≤ k.
/// The waveform runs on across a step: its phase is continuous, only the amplitude jumps. The
/// runner reads r(k + p) by stepping the reference ahead, so the preview meets a step p samples
/// before r(k) does.
struct AmplitudeStep {
  std::int64_t sample = 0;  ///< k_j
  S value = 0;              ///< a(k) from k_j on
};

template <class R>
class AmplitudeStepped {
 public:
  using scalar_type = S;
  using Step = AmplitudeStep;
  AmplitudeStepped(R waveform, S initial, std::span<const Step> steps) noexcept
      : waveform_(std::move(waveform)), initial_(initial), value_(initial) {
    count_ = std::min(steps.size(), steps_.size());
    std::copy_n(steps.begin(), count_, steps_.begin());
  }
  S step() noexcept {
    while (next_ < count_ && k_ >= steps_[next_].sample) value_ = steps_[next_++].value;
    ++k_;
    return value_ * static_cast<S>(waveform_.step());
  }
  void reset() noexcept {
    waveform_.reset();
    value_ = initial_;
    k_ = 0;
    next_ = 0;
  }

 private:
  R waveform_;
  S initial_, value_;
  std::array<Step, max_amplitude_steps> steps_{};
  std::size_t count_ = 0, next_ = 0;
  std::int64_t k_ = 0;
};

/// k_j of a step at time_s: the first sample the metrics windows count from time_s on.
[[nodiscard]] inline std::int64_t step_sample(double time_s, double fs) noexcept {
  return std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil(time_s * fs - 0.25)));
}

/// "controller": {"type": "none"}: u = g r(k + preview), no feedback.
class OpenLoop {
 public:
  using scalar_type = S;
  explicit OpenLoop(S gain) noexcept : gain_(gain) {}
  S step(S r, S /*y*/) noexcept { return gain_ * r; }
  void reset() noexcept {}
  [[nodiscard]] Fault faults() const noexcept { return Fault::none; }

 private:
  S gain_;
};

/// A controller behind one virtual call: what the hysteresis compensation wraps, so that
/// compensating adds one controller type, not one per law.
class ErasedController {
 public:
  using scalar_type = S;

  template <class C>
  static ErasedController of(C c) {
    ErasedController e;
    e.impl_ = std::make_unique<Model<C>>(std::move(c));
    return e;
  }

  S step(S r, S y) noexcept { return impl_->step(r, y); }
  void reset() noexcept { impl_->reset(); }
  [[nodiscard]] Fault faults() const noexcept { return impl_->faults(); }

 private:
  struct Base {
    virtual ~Base() = default;
    virtual S step(S r, S y) noexcept = 0;
    virtual void reset() noexcept = 0;
    [[nodiscard]] virtual Fault faults() const noexcept = 0;
  };
  template <class C>
  struct Model final : Base {
    explicit Model(C c) : ctl(std::move(c)) {}
    S step(S r, S y) noexcept override { return static_cast<S>(ctl.step(r, y)); }
    void reset() noexcept override { ctl.reset(); }
    [[nodiscard]] Fault faults() const noexcept override { return ctl.faults(); }
    C ctl;
  };
  std::unique_ptr<Base> impl_;
};

using PiInverse = sim::PrandtlIshlinskiiInverse<S, max_pi_operators>;
using CompensatedController = InverseCompensated<ErasedController, PiInverse>;

// ---------------------------------------------------------------------------------------------
// The controllers the tool can build (one run_closed_loop instantiation each)

inline constexpr int model_capacity = max_model_order;
using DesignModel = DiscreteStateSpace<S, up_to<model_capacity>>;
using DesignObserver = LuenbergerObserver<S, up_to<model_capacity>>;
template <class Law>
using ObserverSmc = ObserverController<DesignObserver, Law, Sampling::command_first, max_preview_samples>;
using RelaySmc = ObserverSmc<SlidingModeLaw<S, up_to<model_capacity>, Sign>>;
using LayerSmc = ObserverSmc<SlidingModeLaw<S, up_to<model_capacity>, Saturation>>;
using VariableGainSmc = ObserverSmc<VariableGainSlidingModeLaw<S, up_to<model_capacity>, Saturation>>;
using SuperTwistingSmc = ObserverSmc<SuperTwistingLaw<S, up_to<model_capacity>>>;
using SlidingSectorSmc = ObserverSmc<SlidingSectorLaw<S, up_to<model_capacity>>>;
using Mrac = ModelReferenceAdaptiveController<S, mrac_nr, mrac_ns, mrac_max_delay>;
/// {"file": PATH}: a controller file loaded into `io::HostController`, held by pointer (its
/// period ring is 512 KiB: not a variant alternative by value).
class FileController {
 public:
  using scalar_type = S;
  explicit FileController(std::unique_ptr<io::HostController> c) noexcept : c_(std::move(c)) {}
  S step(S r, S y) noexcept { return c_->step(r, y); }
  void reset() noexcept { c_->reset(); }
  [[nodiscard]] Fault faults() const noexcept { return c_->faults(); }

 private:
  std::unique_ptr<io::HostController> c_;
};

/// The same for a file with an `"adaptation"` section (control/adaptive_learning.hpp).
class AdaptiveFileController {
 public:
  using scalar_type = S;
  explicit AdaptiveFileController(std::unique_ptr<io::HostAdaptiveController> c) noexcept : c_(std::move(c)) {}
  S step(S r, S y) noexcept { return c_->step(r, y); }
  void reset() noexcept { c_->reset(); }
  [[nodiscard]] Fault faults() const noexcept { return c_->faults(); }

 private:
  std::unique_ptr<io::HostAdaptiveController> c_;
};

using AnyController = std::variant<OpenLoop, Pid<S>, RelaySmc, LayerSmc, VariableGainSmc, SuperTwistingSmc,
                                   SlidingSectorSmc, Mrac, firmware::ThesisController<S>, CompensatedController,
                                   FileController, AdaptiveFileController>;

// ---------------------------------------------------------------------------------------------
// Building the parts from the scenario

namespace detail {

/// `where: message` for a failure of a component's make().
inline Error at(std::string_view where, const Error& e) {
  return make_error(e.code, where, ": ", e.message.view());
}

inline Result<Polynomial<S>> polynomial(std::string_view where, const std::vector<double>& c) {
  auto p = Polynomial<S>::make(std::span<const S>(c.data(), c.size()));
  if (!p) return at(where, p.error());
  return p;
}

/// The minimal realisation of B/F with its dead time (F normalised to monic).
inline Result<DesignModel> realise_tf(std::string_view where, const TransferFunctionSpec& tf, S t) {
  auto b = polynomial(where, tf.num);
  if (!b) return b.error();
  auto f = polynomial(where, tf.den);
  if (!f) return f.error();
  auto sys = realise_minimal<model_capacity>(*b, *f, tf.dead_time, t);
  if (!sys) return at(where, sys.error());
  return sys;
}

/// The thesis's model as identified: B/F with its 3-sample dead time (minimal: 5 states, D = 0).
inline DesignModel preset_model(PresetRealisation r) {
  namespace mou = presets::mou2002;
  const int nk = r == PresetRealisation::faithful ? mou::transfer_dead_time : 0;
  return realise_minimal<model_capacity>(mou::transfer_numerator<S>(), mou::transfer_denominator<S>(), nk,
                                         mou::sample_time_s<S>)
      .value();
}

inline Result<DesignModel> state_space_model(const StateSpaceSpec& ss, S t) {
  const Index n = static_cast<Index>(ss.a.size());
  Mat<S, up_to<model_capacity>, up_to<model_capacity>> a(n, n);
  Mat<S, up_to<model_capacity>, 1> b(n, 1);
  Mat<S, 1, up_to<model_capacity>> c(1, n);
  Mat<S, 1, 1> d;
  for (Index i = 0; i < n; ++i) {
    for (Index j = 0; j < n; ++j) a(i, j) = ss.a[std::size_t(i)][std::size_t(j)];
    b(i, 0) = ss.b[std::size_t(i)];
    c(0, i) = ss.c[std::size_t(i)];
  }
  d(0, 0) = ss.d;
  auto sys = DesignModel::make(a, b, c, d, t);
  if (!sys) return at("/plant", sys.error());
  return sys;
}

inline Status require_preset_rate(const Scenario& s, std::string_view what) {
  namespace mou = presets::mou2002;
  if (s.sample_rate_hz != mou::sample_rate_hz<S>)
    return make_error(ErrorCode::invalid_argument, "/sample_rate_hz: ", what, " is identified at ",
                      mou::sample_rate_hz<S>, " Hz; the scenario runs at ", s.sample_rate_hz, " Hz");
  return {};
}

inline S perturb_gain(const PlantSpec& p) {
  const auto it = p.perturb.find("gain");
  return it == p.perturb.end() ? S(1) : S(1) + it->second;
}

#if defined(MAGCTL_SIM_HAS_TERFENOL)
inline sim::JilesAthertonParams<S> jiles_atherton_params(const PlantSpec& spec, S t) {
  auto p = sim::terfenol_actuator<S>(t);
  struct Field {
    std::string_view name;
    S sim::JilesAthertonActuator<S>::Params::*member;
  };
  using P = typename sim::JilesAthertonActuator<S>::Params;
  const Field fields[] = {{"saturation_magnetisation", &P::saturation_magnetisation},
                          {"anhysteretic_shape", &P::anhysteretic_shape},
                          {"pinning", &P::pinning},
                          {"reversibility", &P::reversibility},
                          {"coupling", &P::coupling},
                          {"saturation_magnetostriction", &P::saturation_magnetostriction},
                          {"bias_field", &P::bias_field},
                          {"field_per_volt", &P::field_per_volt},
                          {"coil_time_constant", &P::coil_time_constant},
                          {"rod_length", &P::rod_length},
                          {"natural_frequency_hz", &P::natural_frequency_hz},
                          {"damping_ratio", &P::damping_ratio}};
  for (const auto& f : fields) {
    const std::string name(f.name);
    if (const auto it = spec.overrides.find(name); it != spec.overrides.end()) p.*f.member = it->second;
    if (const auto it = spec.perturb.find(name); it != spec.perturb.end()) p.*f.member *= S(1) + it->second;
  }
  if (spec.substeps > 0) p.substeps = spec.substeps;
  return p;
}

inline Result<sim::JilesAthertonActuator<S>> jiles_atherton(const PlantSpec& spec, S t) {
  auto plant = sim::JilesAthertonActuator<S>::make(jiles_atherton_params(spec, t));
  if (!plant) return at("/plant", plant.error());
  return plant;
}

/// "thermal": the same actuator inside `sim::ThermalActuator`, the keys over `ThermalParams`.
inline Result<sim::ThermalActuator<S>> thermal_actuator(const PlantSpec& spec, S t) {
  sim::ThermalActuatorParams<S> p;
  p.actuator = jiles_atherton_params(spec, t);
  auto& th = p.thermal;
  struct Field {
    std::string_view name;
    S sim::ThermalParams<S>::*member;
  };
  using P = sim::ThermalParams<S>;
  const Field fields[] = {{"reference_temperature", &P::reference_temperature},
                          {"curie_temperature", &P::curie_temperature},
                          {"magnetisation_exponent", &P::magnetisation_exponent},
                          {"magnetostriction_exponent", &P::magnetostriction_exponent},
                          {"thermal_expansion", &P::thermal_expansion},
                          {"current_per_volt", &P::current_per_volt},
                          {"coil_resistance", &P::coil_resistance},
                          {"thermal_resistance", &P::thermal_resistance},
                          {"heat_capacity", &P::heat_capacity},
                          {"ambient_temperature", &P::ambient_temperature},
                          {"initial_temperature", &P::initial_temperature}};
  for (const auto& f : fields)
    if (const auto it = spec.thermal.values.find(std::string(f.name)); it != spec.thermal.values.end())
      th.*f.member = it->second;
  if (!spec.thermal.values.contains("initial_temperature")) th.initial_temperature = th.ambient_temperature;
  th.ambient_step_count = static_cast<int>(spec.thermal.ambient_steps.size());
  for (std::size_t j = 0; j < spec.thermal.ambient_steps.size(); ++j)
    th.ambient_steps[j] = {spec.thermal.ambient_steps[j].first, spec.thermal.ambient_steps[j].second};
  auto plant = sim::ThermalActuator<S>::make(p);
  if (!plant) return at("/plant/thermal", plant.error());
  return plant;
}
#endif

}  // namespace detail

/// The plant of the scenario, and the linear model an observer-based controller is designed on
/// when the scenario gives none ("model": "plant" or absent).
struct BuiltPlant {
  AnyPlant plant;
  std::optional<DesignModel> model;
};

[[nodiscard]] inline Result<BuiltPlant> build_plant(const Scenario& s) {
  const S t = S(1) / s.sample_rate_hz;
  const PlantSpec& spec = s.plant;
  const S gain = detail::perturb_gain(spec);
  BuiltPlant out;
  switch (spec.type) {
    case PlantType::preset: {
      MAGCTL_TRY(detail::require_preset_rate(s, "the preset plant"));
      out.model = detail::preset_model(spec.realisation);
      out.plant = AnyPlant::of(DiscretePlant<S, up_to<model_capacity>>::make(*out.model).value(), gain);
      return out;
    }
    case PlantType::transfer_function: {
      auto sys = detail::realise_tf("/plant", spec.tf, t);
      if (!sys) return sys.error();
      auto plant = DiscretePlant<S, up_to<model_capacity>>::make(*sys);
      if (!plant) return detail::at("/plant", plant.error());
      out.model = *sys;
      out.plant = AnyPlant::of(std::move(*plant), gain);
      return out;
    }
    case PlantType::state_space: {
      auto sys = detail::state_space_model(spec.ss, t);
      if (!sys) return sys.error();
      auto plant = DiscretePlant<S, up_to<model_capacity>>::make(*sys);
      if (!plant) return detail::at("/plant", plant.error());
      out.model = *sys;
      out.plant = AnyPlant::of(std::move(*plant), gain);
      return out;
    }
    case PlantType::jiles_atherton: {
#if defined(MAGCTL_SIM_HAS_TERFENOL)
      if (spec.thermal.enabled) {
        auto plant = detail::thermal_actuator(spec, t);
        if (!plant) return plant.error();
        out.plant = AnyPlant::of(std::move(*plant), gain);
      } else {
        auto plant = detail::jiles_atherton(spec, t);
        if (!plant) return plant.error();
        out.plant = AnyPlant::of(std::move(*plant), gain);
      }
      if (s.sample_rate_hz == presets::mou2002::sample_rate_hz<S>) out.model = detail::preset_model(PresetRealisation::faithful);
      return out;
#else
      return make_error(ErrorCode::invalid_argument, "/plant/type: jiles_atherton is not built into this magctl-sim");
#endif
    }
    case PlantType::prandtl_ishlinskii: {
      sim::PiActuatorParams<S, max_pi_operators> p;
      p.hysteresis.operators = static_cast<int>(spec.thresholds.size());
      for (std::size_t j = 0; j < spec.thresholds.size(); ++j) {
        p.hysteresis.thresholds[j] = spec.thresholds[j];
        p.hysteresis.weights[j] = spec.weights[j];
      }
      p.hysteresis.linear_weight = spec.linear_weight;
      if (!spec.polynomial.empty()) {
        p.hysteresis.output_polynomial = {};
        for (std::size_t i = 0; i < spec.polynomial.size(); ++i) p.hysteresis.output_polynomial[i] = spec.polynomial[i];
      }
      p.hysteresis.input_offset = spec.input_offset;
      p.sample_time = t;
      p.natural_frequency_hz = spec.natural_frequency_hz;
      p.damping = spec.damping;
      p.time_constant = spec.time_constant_s;
      auto plant = sim::PiActuator<S, max_pi_operators>::make(p);
      if (!plant) return detail::at("/plant", plant.error());
      out.plant = AnyPlant::of(std::move(*plant), gain);
      return out;
    }
  }
  return make_error(ErrorCode::invalid_argument, "/plant/type: unknown");
}

[[nodiscard]] inline Result<AnyReference> build_reference(const Scenario& s);

namespace detail {

/// "amplitude_steps": every step's amplitude must make a valid reference itself; then the
/// waveform with unit amplitude (sine, square, triangle) or the file's amplitudes (the sums of
/// tones, scaled), offset 0, behind `AmplitudeStepped`.
inline Result<AnyReference> stepped_reference(const Scenario& s) {
  const ReferenceSpec& r = s.reference;
  const bool single = r.type == ReferenceType::sine || r.type == ReferenceType::square || r.type == ReferenceType::triangle;
  Scenario probe = s;
  probe.reference.amplitude_steps.clear();
  std::array<AmplitudeStep, max_amplitude_steps> steps{};
  for (std::size_t j = 0; j < r.amplitude_steps.size(); ++j) {
    const double v = r.amplitude_steps[j].second;
    probe.reference = r;
    probe.reference.amplitude_steps.clear();
    if (single) {
      probe.reference.amplitude_um = v;
    } else {
      probe.reference.amplitude_um = r.amplitude_um * v;
      probe.reference.a2_um = r.a2_um * v;
      for (auto& a : probe.reference.amplitudes_um) a *= v;
    }
    if (auto made = build_reference(probe); !made)
      return make_error(made.error().code, "/reference/amplitude_steps/", j, ": ", made.error().message.view());
    steps[j] = {step_sample(r.amplitude_steps[j].first, s.sample_rate_hz), v};
  }
  probe.reference = r;
  probe.reference.amplitude_steps.clear();
  probe.reference.offset_um = 0;
  if (single) probe.reference.amplitude_um = 1;
  const S initial = single ? S(r.amplitude_um) : S(1);
  const auto wrap = [&](auto made) -> Result<AnyReference> {
    if (!made) return at("/reference", made.error());
    using R = std::decay_t<decltype(*made)>;
    return AnyReference::of(AmplitudeStepped<R>(std::move(*made), initial,
                                                std::span<const AmplitudeStep>(steps.data(), r.amplitude_steps.size())),
                            r.offset_um);
  };
  const S t = S(1) / s.sample_rate_hz;
  const ReferenceSpec& u = probe.reference;
  switch (r.type) {
    case ReferenceType::sine:
      return wrap(sim::Sine<S>::make({.amplitude = 1, .frequency_hz = u.frequency_hz, .sample_time = t, .phase_rad = u.phase_rad}));
    case ReferenceType::square:
      return wrap(sim::Square<S>::make({.amplitude = 1, .frequency_hz = u.frequency_hz, .sample_time = t, .phase_rad = u.phase_rad}));
    case ReferenceType::triangle:
      return wrap(sim::Triangle<S>::make({.amplitude = 1, .frequency_hz = u.frequency_hz, .sample_time = t, .phase_rad = u.phase_rad}));
    case ReferenceType::two_sine:
      return wrap(sim::TwoSine<S>::make({.a1 = u.amplitude_um, .f1 = u.frequency_hz, .a2 = u.a2_um, .f2 = u.f2_hz,
                                         .phase2_rad = u.phase2_rad, .sample_time = t}));
    case ReferenceType::multisine:
      return wrap(sim::Multisine<S, 16>::make({.amplitudes = std::span<const S>(u.amplitudes_um),
                                               .frequencies_hz = std::span<const S>(u.frequencies_hz),
                                               .phases_rad = std::span<const S>(u.phases_rad),
                                               .sample_time = t}));
    default: break;
  }
  return make_error(ErrorCode::invalid_argument, "/reference/amplitude_steps: not for this reference type");
}

}  // namespace detail

[[nodiscard]] inline Result<AnyReference> build_reference(const Scenario& s) {
  const S t = S(1) / s.sample_rate_hz;
  const ReferenceSpec& r = s.reference;
  if (!r.amplitude_steps.empty()) return detail::stepped_reference(s);
  const auto wrap = [](auto made, S offset) -> Result<AnyReference> {
    if (!made) return detail::at("/reference", made.error());
    return AnyReference::of(std::move(*made), offset);
  };
  switch (r.type) {
    case ReferenceType::sine:
      return wrap(sim::Sine<S>::make({.amplitude = r.amplitude_um, .frequency_hz = r.frequency_hz, .sample_time = t,
                                      .phase_rad = r.phase_rad, .offset = r.offset_um}),
                  0);
    case ReferenceType::two_sine:
      return wrap(sim::TwoSine<S>::make({.a1 = r.amplitude_um, .f1 = r.frequency_hz, .a2 = r.a2_um, .f2 = r.f2_hz,
                                         .phase2_rad = r.phase2_rad, .sample_time = t, .offset = r.offset_um}),
                  0);
    case ReferenceType::square:
      return wrap(sim::Square<S>::make({.amplitude = r.amplitude_um, .frequency_hz = r.frequency_hz, .sample_time = t,
                                        .phase_rad = r.phase_rad, .offset = r.offset_um}),
                  0);
    case ReferenceType::triangle:
      return wrap(sim::Triangle<S>::make({.amplitude = r.amplitude_um, .frequency_hz = r.frequency_hz,
                                          .sample_time = t, .phase_rad = r.phase_rad, .offset = r.offset_um}),
                  0);
    case ReferenceType::chirp:
      return wrap(sim::Chirp<S>::make({.amplitude = r.amplitude_um, .f0_hz = r.f0_hz, .f1_hz = r.f1_hz,
                                       .duration_s = r.sweep_s > 0 ? r.sweep_s : s.duration_s, .sample_time = t,
                                       .offset = r.offset_um}),
                  0);
    case ReferenceType::prbs:
      return wrap(sim::Prbs<S>::make({.amplitude = r.amplitude_um, .order = r.order, .hold_samples = r.hold_samples,
                                      .seed = r.seed, .sample_time = t, .offset = r.offset_um}),
                  0);
    case ReferenceType::multisine:
      return wrap(sim::Multisine<S, 16>::make({.amplitudes = std::span<const S>(r.amplitudes_um),
                                               .frequencies_hz = std::span<const S>(r.frequencies_hz),
                                               .phases_rad = std::span<const S>(r.phases_rad),
                                               .sample_time = t,
                                               .offset = r.offset_um}),
                  0);
  }
  return make_error(ErrorCode::invalid_argument, "/reference/type: unknown");
}

namespace detail {

/// The observer of an observer-based controller: predictor form, the given s-plane poles mapped
/// by z = e^{sT}; states beyond the list get z = 0 (deadbeat: the dead-time states of a model
/// with nk > 0 are known exactly after nk samples).
inline Result<DesignObserver> build_observer(const DesignModel& model, const ControllerSpec& c) {
  const Index n = model.order();
  const S t = model.sample_time();
  std::vector<std::complex<S>> poles;
  for (Index i = 0; i < n; ++i) {
    const auto j = std::size_t(i);
    poles.emplace_back(j < c.observer_poles_s.size() ? std::exp(c.observer_poles_s[j] * t) : 0.0, 0.0);
  }
  auto gain = place_observer_poles<S, up_to<model_capacity>>(model, std::span<const std::complex<S>>(poles));
  if (!gain) return at("/controller/observer_poles_s", gain.error());
  auto obs = DesignObserver::make(model, *gain);
  if (!obs) return at("/controller", obs.error());
  return obs;
}

inline SlidingSurfaceParams<S> surface(const ControllerSpec& c, S t) {
  SlidingSurfaceParams<S> p;
  p.lambda = c.lambda;
  p.sample_time = t;
  return p;
}

/// φ: as given, or twice the critical layer φ* of the model (docs/control.md).
inline Result<S> layer_width(const DesignModel& model, const ControllerSpec& c, S t, S gain) {
  if (c.boundary_layer) return *c.boundary_layer;
  auto eq = EquivalentControl<S, up_to<model_capacity>>::make(model);
  if (!eq) return at("/controller/model", eq.error());
  auto phi = critical_boundary_layer<2>(surface(c, t), eq->horizon(), eq->input_gain(), gain);
  if (!phi) return at("/controller/boundary_layer", phi.error());
  return S(2) * *phi;
}

template <class Law, class P>
Result<AnyController> observer_smc(const DesignModel& model, const ControllerSpec& c, const P& params, Limits<S> limits) {
  auto obs = build_observer(model, c);
  if (!obs) return obs.error();
  auto law = Law::make(model, params);
  if (!law) return at("/controller", law.error());
  auto ctl = make_observer_controller<Sampling::command_first, max_preview_samples>(*obs, *law, limits);
  if (!ctl) return at("/controller", ctl.error());
  return AnyController(std::in_place_type<typename std::decay_t<decltype(*ctl)>>, std::move(*ctl));
}

}  // namespace detail

/// The controller and the preview it needs: h, the design model's relative degree (0 for the
/// controllers without a model), and whether it was designed on a model at all.
struct BuiltController {
  AnyController controller{OpenLoop(1)};
  int horizon = 0;
  bool model_based = false;
  /// The horizon counts the whole loop (the MRAC's d): the preview is the horizon itself.
  bool counts_loop = false;
};

namespace detail {

/// "type": "mrac": the loop's dead time d from a command to the first measurement it moves —
/// delay_samples + 1 for the hysteretic plants (their step holds u for one period), plus the
/// plant's relative degree h for a linear one (its C x(k) + D u(k) is read as y(k + 1)).
inline Result<int> mrac_delay(const Scenario& s, const std::optional<DesignModel>& plant_model) {
  if (s.controller.mrac_delay) return *s.controller.mrac_delay;
  int d = s.delay_samples + 1;
  const bool linear = s.plant.type == PlantType::preset || s.plant.type == PlantType::transfer_function ||
                      s.plant.type == PlantType::state_space;
  if (linear && plant_model) {
    auto eq = EquivalentControl<S, up_to<model_capacity>>::make(*plant_model);
    if (!eq) return at("/plant", eq.error());
    d += eq->horizon();
  }
  if (d > mrac_max_delay)
    return make_error(ErrorCode::invalid_argument, "/controller/delay: the loop's dead time is ", d,
                      " samples, more than the MRAC's ", mrac_max_delay, "; lower delay_samples");
  return d;
}

inline Result<AnyController> mrac(const Scenario& s, int delay, S output_limit) {
  const ControllerSpec& c = s.controller;
  if (!std::isfinite(output_limit))
    return make_error(ErrorCode::invalid_argument, "/saturation_v: the mrac controller needs a finite command limit");
  typename Mrac::Params p;
  p.delay = delay;
  p.model_a = {c.model_a[0], c.model_a[1]};
  for (std::size_t i = 0; i < Mrac::size; ++i) {
    p.theta0[i] = c.theta0[i];
    p.theta_min[i] = c.theta_min[i];
    p.theta_max[i] = c.theta_max[i];
    p.weights[i] = c.weights[i];
  }
  p.gain = c.adaptation_gain;
  p.normalisation = c.normalisation;
  p.dead_zone = c.dead_zone_um;
  p.leakage = c.leakage;
  p.limits = {-output_limit, output_limit};
  if (s.quantisation) {
    const S range = s.quantisation->full_scale_v * s.quantisation->sensor_um_per_v;
    p.measurement_range = {-range, range};
  }
  auto made = Mrac::make(p);
  if (!made) return at("/controller", made.error());
  return AnyController(std::in_place_type<Mrac>, std::move(*made));
}

}  // namespace detail

/// `output_limit`: the PID's and the observer-based controllers' |output| bound — saturation_v,
/// or behind a compensation the bound of v that keeps g·v within the actuator's reach.
[[nodiscard]] inline Result<BuiltController> build_controller(const Scenario& s, const std::optional<DesignModel>& plant_model,
                                                              S output_limit) {
  const S t = S(1) / s.sample_rate_hz;
  const ControllerSpec& c = s.controller;
  const Limits<S> limits{-output_limit, output_limit};
  BuiltController out;
  const auto design_model = [&]() -> Result<DesignModel> {
    if (!c.model.from_plant) return detail::realise_tf("/controller/model", c.model.tf, t);
    if (!plant_model)
      return make_error(ErrorCode::invalid_argument,
                        "/controller/model: the plant has no linear model at this sample rate; give one {num, den, dead_time}");
    return *plant_model;
  };
  switch (c.type) {
    case ControllerType::none:
      out.controller = OpenLoop(c.feedforward_gain);
      return out;
    case ControllerType::pid: {
      PidParams<S> p;
      p.kp = c.kp;
      p.ki = c.ki;
      p.kd = c.kd;
      p.sample_time = t;
      p.filter_tf = c.filter_tf;
      p.b = c.setpoint_weight_b;
      p.c = c.setpoint_weight_c;
      p.limits = limits;
      auto pid = Pid<S>::make(p);
      if (!pid) return detail::at("/controller", pid.error());
      out.controller = std::move(*pid);
      return out;
    }
    case ControllerType::file: {
      std::ifstream in(c.file, std::ios::binary);
      if (!in) return make_error(ErrorCode::io_error, "/controller/file: cannot open ", c.file.c_str());
      std::ostringstream text;
      text << in.rdbuf();
      auto file = io::load_controller_file(text.str(), c.file);
      if (!file) return make_error(file.error().code, "/controller/file: ", file.error().what());
      if (std::abs(file->sample_rate_hz - s.sample_rate_hz) > 1e-9 * s.sample_rate_hz)
        return make_error(ErrorCode::invalid_argument, "/controller/file: ", c.file.c_str(), " was made for ",
                          file->sample_rate_hz, " Hz; the scenario runs at ", s.sample_rate_hz, " Hz");
      auto params = io::controller_params_for<io::HostController::max_period, io::HostController::max_filter,
                                              io::HostController::q_half>(*file, s.reference.fundamental_hz);
      if (!params) return make_error(params.error().code, "/controller/file: ", params.error().what());
      if (file->adaptation) {
        auto ap = io::adaptation_params_for<8, 16>(*file->adaptation);
        if (!ap) return make_error(ap.error().code, "/controller/file: ", c.file.c_str(), ": /adaptation: ", ap.error().what());
        auto made = io::HostAdaptiveController::make_unique(*params, *ap);
        if (!made) return make_error(made.error().code, "/controller/file: ", made.error().what());
        out.controller = AdaptiveFileController(std::move(*made));
        return out;
      }
      auto made = io::HostController::make_unique(*params);
      if (!made) return make_error(made.error().code, "/controller/file: ", made.error().what());
      out.controller = FileController(std::move(*made));
      return out;
    }
    case ControllerType::mrac: {
      auto d = detail::mrac_delay(s, plant_model);
      if (!d) return d.error();
      auto made = detail::mrac(s, *d, output_limit);
      if (!made) return made.error();
      out.controller = std::move(*made);
      out.horizon = *d;
      out.model_based = true;
      out.counts_loop = true;
      return out;
    }
    case ControllerType::thesis: {
      MAGCTL_TRY(detail::require_preset_rate(s, "the thesis controller"));
      auto ctl = firmware::make_thesis_controller<S>();
      if (!ctl) return detail::at("/controller", ctl.error());
      out.controller = std::move(*ctl);
      out.horizon = 0;
      out.model_based = true;
      return out;
    }
    default: break;
  }
  auto model = design_model();
  if (!model) return model.error();
  auto eq = EquivalentControl<S, up_to<model_capacity>>::make(*model);
  if (!eq) return detail::at("/controller/model", eq.error());
  out.horizon = eq->horizon();
  out.model_based = true;
  Result<AnyController> made = make_error(ErrorCode::invalid_argument, "/controller/type: unknown");
  switch (c.type) {
    case ControllerType::smc: {
      SlidingModeParams<S> p{.surface = detail::surface(c, t), .switching = {.gain = c.gain, .boundary_layer = 1}};
      made = detail::observer_smc<SlidingModeLaw<S, up_to<model_capacity>, Sign>>(*model, c, p, limits);
      break;
    }
    case ControllerType::boundary_layer_smc: {
      auto phi = detail::layer_width(*model, c, t, c.gain);
      if (!phi) return phi.error();
      SlidingModeParams<S> p{.surface = detail::surface(c, t), .switching = {.gain = c.gain, .boundary_layer = *phi}};
      made = detail::observer_smc<SlidingModeLaw<S, up_to<model_capacity>, Saturation>>(*model, c, p, limits);
      break;
    }
    case ControllerType::variable_gain_smc: {
      auto phi = detail::layer_width(*model, c, t, c.gain_max);
      if (!phi) return phi.error();
      VariableGainSmcParams<S> p;
      p.surface = detail::surface(c, t);
      p.switching.a = c.a;
      p.switching.gain_min = c.gain_min;
      p.switching.gain_max = c.gain_max;
      p.switching.boundary_layer = *phi;
      p.switching.sample_time = t;
      made = detail::observer_smc<VariableGainSlidingModeLaw<S, up_to<model_capacity>, Saturation>>(*model, c, p, limits);
      break;
    }
    case ControllerType::super_twisting: {
      SuperTwistingLawParams<S> p;
      p.surface = detail::surface(c, t);
      p.switching.k1 = c.k1;
      p.switching.k2 = c.k2;
      p.switching.integrator_limit = c.integrator_limit;
      p.switching.sample_time = t;
      made = detail::observer_smc<SuperTwistingLaw<S, up_to<model_capacity>>>(*model, c, p, limits);
      break;
    }
    case ControllerType::sliding_sector: {
      SlidingSectorParams<S> p;
      p.lambda = c.lambda;
      p.error_weight = c.error_weight;
      p.decrease = c.decrease;
      p.integration = c.rectangle ? Integration::rectangle : Integration::trapezoid;
      p.sample_time = t;
      made = detail::observer_smc<SlidingSectorLaw<S, up_to<model_capacity>>>(*model, c, p, limits);
      break;
    }
    default: break;
  }
  if (!made) return made.error();
  out.controller = std::move(*made);
  return out;
}

// ---------------------------------------------------------------------------------------------
// One run

/// "fit": true — the sweep the inverse was fitted to and how well the model reproduces it.
struct PiFitReport {
  double amplitude_v = 0, frequency_hz = 0, duration_s = 0;
  int operators = 0, degree = 0, iterations = 0;
  double rms_error = 0;    ///< RMS of y − PI(u) over the sweep, µm
  double rms_percent = 0;  ///< 100 · rms_error / half the sweep's output range
};

struct WindowMetrics {
  WindowSpec window;
  sim::TrackingMetrics<S> metrics;
};

/// The curves of --plot, decimated while the loop runs: per pixel column of `per_column`
/// samples, the smallest and the largest value of each curve (in time order), so a peak of one
/// sample still shows and a curve has at most 2 · max_columns points whatever the run's length.
/// The error axis is scaled on the last metric window (the steady state), not the start-up.
class PlotDecimator {
 public:
  static constexpr std::int64_t max_columns = 2000;
  enum Curve : std::size_t { reference = 0, output = 1, error = 2, curves = 3 };

  /// Allocates its columns once, here; `add` never allocates.
  PlotDecimator(std::int64_t samples, S sample_time, const WindowSpec& steady)
      : per_column_(std::max<std::int64_t>(1, (samples + max_columns - 1) / max_columns)),
        sample_time_(sample_time),
        from_(steady.from_s - 0.25 * sample_time),  // the metric accumulator's edge rule
        to_(steady.to_s - 0.25 * sample_time),
        steady_label_(steady.label),
        columns_(static_cast<std::size_t>((samples + per_column_ - 1) / per_column_)) {}

  void operator()(const sim::LoopSample<S>& x) noexcept {
    const auto c = static_cast<std::size_t>(k_ / per_column_);
    if (c < columns_.size()) {
      Column& col = columns_[c];
      const std::array<S, curves> v{x.r, x.y_true, x.r - x.y_true};
      for (std::size_t i = 0; i < curves; ++i) {
        if (!col.used || v[i] < col.lo[i]) col.lo[i] = v[i], col.k_lo[i] = k_;
        if (!col.used || v[i] > col.hi[i]) col.hi[i] = v[i], col.k_hi[i] = k_;
      }
      col.used = true;
    }
    const double t = double(k_) * sample_time_;
    if (t >= from_ && t < to_) {
      const S e = x.r - x.y_true;
      error_lo_ = std::min(error_lo_, e);
      error_hi_ = std::max(error_hi_, e);
      ++steady_samples_;
    }
    ++k_;
  }

  /// Points of one curve, "t,value" lines in time order.
  [[nodiscard]] std::string points(Curve i) const {
    std::string out;
    char line[64];
    const auto put = [&](std::int64_t k, S v) {
      const int n = std::snprintf(line, sizeof line, "%.9g,%.9g\n", double(k) * sample_time_, v);
      out.append(line, std::size_t(n));
    };
    for (const Column& col : columns_) {
      if (!col.used) continue;
      if (col.k_lo[i] == col.k_hi[i]) {
        put(col.k_lo[i], col.lo[i]);
      } else if (col.k_lo[i] < col.k_hi[i]) {
        put(col.k_lo[i], col.lo[i]);
        put(col.k_hi[i], col.hi[i]);
      } else {
        put(col.k_hi[i], col.hi[i]);
        put(col.k_lo[i], col.lo[i]);
      }
    }
    return out;
  }

  /// The error axis: the steady window's range with 5 % room, none if the run never reached it.
  [[nodiscard]] std::optional<std::pair<S, S>> error_range() const noexcept {
    if (steady_samples_ == 0 || !std::isfinite(error_lo_) || !std::isfinite(error_hi_)) return std::nullopt;
    const S span = error_hi_ - error_lo_;
    const S pad = span > 0 ? S(0.05) * span : std::max<S>(S(1e-6), S(0.05) * std::abs(error_hi_));
    return std::pair<S, S>{error_lo_ - pad, error_hi_ + pad};
  }
  [[nodiscard]] const std::string& steady_label() const noexcept { return steady_label_; }
  [[nodiscard]] std::int64_t per_column() const noexcept { return per_column_; }

 private:
  struct Column {
    std::array<S, curves> lo{}, hi{};
    std::array<std::int64_t, curves> k_lo{}, k_hi{};
    bool used = false;
  };
  std::int64_t per_column_;
  double sample_time_, from_, to_;
  std::string steady_label_;
  std::vector<Column> columns_;
  std::int64_t k_ = 0, steady_samples_ = 0;
  S error_lo_ = std::numeric_limits<S>::infinity(), error_hi_ = -std::numeric_limits<S>::infinity();
};

struct SimResult {
  /// Every sample, when asked for (`SimRecording::samples`: what --trace writes); else empty.
  std::vector<S> t, r, y_measured, y_true, u;
  std::vector<Fault> faults;
  std::vector<S> u_command;  ///< c(k) before the loop's delay (docs/timing.md's row: with y_measured)
  sim::LoopSummary<S> summary;
  int preview = 0;
  S amplitude = 0;  ///< the reference's amplitude the percentages are of
  std::vector<WindowMetrics> windows;
  std::optional<PiFitReport> fit;  ///< "fit": true: the fitted compensation's figures
  std::optional<PlotDecimator> plot;  ///< `SimRecording::plot`: the curves of --plot
};

/// What a run keeps besides its metrics, which stream (one accumulator per window, O(1)
/// memory whatever the run's length).
struct SimRecording {
  bool samples = true;  ///< every sample in SimResult's vectors (52 bytes per sample)
  bool plot = false;    ///< the decimated curves of --plot (bounded: PlotDecimator::max_columns)
};

/// The amplitude the percentages are of: A of a sine, square, triangle, chirp or PRBS, a1 + a2
/// of the two sines, Σ aᵢ of a multisine (the largest |r − offset| each can reach).
[[nodiscard]] inline S reference_amplitude(const ReferenceSpec& r) {
  switch (r.type) {
    case ReferenceType::two_sine: return r.amplitude_um + r.a2_um;
    case ReferenceType::multisine: {
      S sum = 0;
      for (double a : r.amplitudes_um) sum += a;
      return sum;
    }
    default: return r.amplitude_um;
  }
}

/// The amplitude a window's percentages are of: `reference_amplitude` with the amplitude steps in
/// force — the largest in effect over the window's samples (the step's own amplitude for a
/// window that lies between two steps).
[[nodiscard]] inline S window_amplitude(const Scenario& s, const WindowSpec& w) {
  const ReferenceSpec& r = s.reference;
  const S base = reference_amplitude(r);
  if (r.amplitude_steps.empty()) return base;
  const bool single = r.type == ReferenceType::sine || r.type == ReferenceType::square || r.type == ReferenceType::triangle;
  const std::int64_t k0 = step_sample(w.from_s, s.sample_rate_hz);
  const std::int64_t k1 = std::isfinite(w.to_s) ? step_sample(w.to_s, s.sample_rate_hz) : s.samples;
  S at_start = single ? base : S(1);
  S largest = 0;
  for (const auto& [time, value] : r.amplitude_steps) {
    const std::int64_t k = step_sample(time, s.sample_rate_hz);
    if (k <= k0) at_start = value;
    else if (k < k1) largest = std::max<S>(largest, value);
  }
  largest = std::max(largest, at_start);
  return single ? largest : base * largest;
}

/// "preview_samples": "auto" — the lag from a command to the true output that the design model
/// does not hold: h + delay_samples, plus one tick for a linear plant (the runner reads its
/// C x(k) + D u(k) as y_true(k + 1), sim/closed_loop.hpp). 0 for a controller without a model.
[[nodiscard]] inline int auto_preview(const Scenario& s, const BuiltController& c) {
  if (!c.model_based) return 0;
  if (c.counts_loop) return std::min(max_preview_samples, required_preview(c.horizon, 0));
  const bool linear = s.plant.type == PlantType::preset || s.plant.type == PlantType::transfer_function ||
                      s.plant.type == PlantType::state_space;
  return std::min(max_preview_samples, required_preview(c.horizon, s.delay_samples + (linear ? 1 : 0)));
}

[[nodiscard]] inline Result<sim::LoopOptions<S>> loop_options(const Scenario& s, int preview) {
  sim::LoopOptions<S> o;
  o.sample_time = S(1) / s.sample_rate_hz;
  o.samples = s.samples;
  o.preview = preview;
  o.delay = s.delay_samples;
  o.noise_std = s.noise_std_um;
  o.seed = s.noise_seed;
  o.u_limit = s.saturation_v;
  if (s.quantisation) {
    const QuantisationSpec& q = *s.quantisation;
    auto adc = sim::Quantiser<S>::make({.bits = q.adc_bits, .full_scale_v = q.full_scale_v, .units_per_volt = q.sensor_um_per_v});
    if (!adc) return detail::at("/quantisation", adc.error());
    auto dac = sim::Quantiser<S>::make({.bits = q.dac_bits, .full_scale_v = q.full_scale_v, .units_per_volt = 1});
    if (!dac) return detail::at("/quantisation", dac.error());
    o.adc = *adc;
    o.dac = *dac;
  }
  return o;
}

/// The PI model written in the file ("fit" absent or false).
[[nodiscard]] inline typename PiInverse::Params file_inverse(const CompensationSpec& c) {
  typename PiInverse::Params p;
  p.operators = static_cast<int>(c.thresholds.size());
  for (std::size_t j = 0; j < c.thresholds.size(); ++j) {
    p.thresholds[j] = c.thresholds[j];
    p.weights[j] = c.weights[j];
  }
  p.linear_weight = c.linear_weight;
  if (!c.polynomial.empty()) {
    p.output_polynomial = {};
    for (std::size_t i = 0; i < c.polynomial.size(); ++i) p.output_polynomial[i] = c.polynomial[i];
  }
  return p;
}

/// The fit's excitation: u(k) = A (1 − 0.9 t/D) sin(2π f t), t = kT — a sine whose amplitude
/// falls linearly from A to A/10 over D, so each half period turns inside the last one (the
/// nested minor loops the plays' weights are read from).
class FitSweep {
 public:
  using scalar_type = S;
  FitSweep(const PiFitSpec& f, S amplitude, S sample_time) noexcept
      : amplitude_(amplitude), omega_t_(2 * std::numbers::pi * f.frequency_hz * sample_time),
        decay_per_sample_(S(0.9) * sample_time / f.duration_s) {}
  S step() noexcept {
    const S k = static_cast<S>(k_++);
    return amplitude_ * (1 - decay_per_sample_ * k) * std::sin(omega_t_ * k);
  }
  void reset() noexcept { k_ = 0; }

 private:
  S amplitude_, omega_t_, decay_per_sample_;
  std::int64_t k_ = 0;
};

/// The fitted PI model and its report.
struct FittedInverse {
  typename PiInverse::Params params;
  PiFitReport report;
};

/// "fit": true (docs/scenarios.md): records the plant at rest under the sweep through the
/// scenario's noise and A/D (no D/A, delay or limit: the sweep is the amplifier's voltage),
/// pairs u(k) with the measurement y(k + 1) it first moves, and fits a modified PI model with
/// thresholds r_j = j·A/n, j = 0 … n − 1, by sim/pi_fit.hpp (NNLS weights, the output polynomial
/// by alternation; compiled once, in fit_pi.cpp) — the demo's procedure (examples/demo/experiment.hpp). Offline: allocates the
/// record and the fit's matrices; the plant is left reset.
[[nodiscard]] inline Result<FittedInverse> fit_inverse(const Scenario& s, AnyPlant& plant) {
  const PiFitSpec& f = s.compensation.fitting;
  const S t = S(1) / s.sample_rate_hz;
  const S amplitude = f.amplitude_v.value_or(std::isfinite(s.saturation_v) ? s.saturation_v : default_fit_amplitude_v);
  const auto n = static_cast<std::int64_t>(std::round(f.duration_s * s.sample_rate_hz));
  auto options = loop_options(s, 0);
  if (!options) return options.error();
  options->samples = n + 1;
  options->delay = 0;
  options->dac.reset();
  options->u_limit = std::numeric_limits<S>::infinity();
  std::vector<S> u(static_cast<std::size_t>(n + 1)), y(static_cast<std::size_t>(n + 1));
  sim::Recorder<S> rec;
  rec.r = u;
  rec.y_measured = y;
  FitSweep sweep(f, amplitude, t);
  auto run = sim::run_open_loop(plant, sweep, *options, rec);
  if (!run) return detail::at("/compensation/fit", run.error());
  if (run->diverged) return make_error(ErrorCode::invalid_argument, "/compensation/fit: the plant diverged under the sweep");
  plant.reset();

  std::array<S, max_pi_operators> thresholds{};
  for (int j = 0; j < f.operators; ++j) thresholds[std::size_t(j)] = amplitude * S(j) / S(f.operators);
  const std::span<const S> us(u.data(), std::size_t(n)), ys(y.data() + 1, std::size_t(n));
  auto fit = fit_pi_model<max_pi_operators>(us, ys, std::span<const S>(thresholds.data(), std::size_t(f.operators)), f.degree);
  if (!fit) return detail::at("/compensation/fit", fit.error());
  FittedInverse out;
  out.params = fit->params;
  out.report = {.amplitude_v = amplitude,
                .frequency_hz = f.frequency_hz,
                .duration_s = f.duration_s,
                .operators = f.operators,
                .degree = f.degree,
                .iterations = fit->iterations,
                .rms_error = fit->rms_error,
                .rms_percent = fit->rms_percent};
  return out;
}

/// How far the compensated actuator reaches within ±saturation_v, by the PI model of `p`: the
/// largest |PI(u)| over u = 0 → +U → −U → +U from rest (the initial loading curve's ends and the
/// major loop's tips). Behind the inverse the controller's output v is a displacement over g, not
/// volts, so its limit is this over g (infinite without saturation_v); the command itself is
/// still clamped to ±saturation_v after the inverse.
[[nodiscard]] inline Result<S> compensated_reach(const Scenario& s, const typename PiInverse::Params& p) {
  if (!std::isfinite(s.saturation_v)) return std::numeric_limits<S>::infinity();
  auto model = sim::PrandtlIshlinskii<S, max_pi_operators>::make(p);
  if (!model) return detail::at(s.compensation.fit ? "/compensation/fit" : "/compensation", model.error());
  S reach = 0;
  for (const S u : {s.saturation_v, -s.saturation_v, s.saturation_v}) reach = std::max(reach, std::abs(model->step(u)));
  if (!(reach > 0) || !std::isfinite(reach))
    return make_error(ErrorCode::invalid_argument, s.compensation.fit ? "/compensation/fit" : "/compensation",
                      ": the PI model reaches ", reach, " within ±saturation_v: no displacement to command");
  return reach;
}

/// u = limit(inverse(g · c(r, y))) with the PI inverse of `p` (control/compensated.hpp),
/// limited to ±saturation_v.
[[nodiscard]] inline Result<AnyController> compensate(const Scenario& s, AnyController controller,
                                                      const typename PiInverse::Params& p) {
  const CompensationSpec& c = s.compensation;
  auto inverse = PiInverse::make(p);
  if (!inverse) return detail::at(c.fit ? "/compensation/fit" : "/compensation", inverse.error());
  ErasedController inner = std::visit([](auto& k) { return ErasedController::of(std::move(k)); }, controller);
  auto made = CompensatedController::make(std::move(inner), std::move(*inverse), c.gain,
                                          Limits<S>{-s.saturation_v, s.saturation_v});
  if (!made) return detail::at("/compensation", made.error());
  return AnyController(std::in_place_type<CompensatedController>, std::move(*made));
}

/// The run's sink: the per-window accumulators, and the recorder and the plot's decimator when
/// asked for. Allocation-free; per sample O(windows).
struct RunSink {
  sim::Recorder<S>* recorder = nullptr;
  std::span<sim::MetricAccumulator<S>> windows;
  PlotDecimator* plot = nullptr;

  void operator()(const sim::LoopSample<S>& x) noexcept {
    if (recorder) (*recorder)(x);
    for (auto& w : windows) w.add_values(x.r, x.y_true, x.u);
    if (plot) (*plot)(x);
  }
  [[nodiscard]] Status check_capacity(std::int64_t samples) const noexcept {
    return recorder ? recorder->check_capacity(samples) : Status{};
  }
};

/// Builds and runs the scenario and measures every window (errors name the JSON pointer).
/// The metrics stream; per-sample storage only as `keep` asks.
[[nodiscard]] inline Result<SimResult> simulate(const Scenario& s, const SimRecording& keep = {}) {
  auto plant = build_plant(s);
  if (!plant) return plant.error();
  auto ref = build_reference(s);
  if (!ref) return ref.error();
  std::optional<PiFitReport> fit_report;
  typename PiInverse::Params params;
  S output_limit = s.saturation_v;
  const bool is_compensated = s.compensation.type == CompensationType::inverse_pi;
  if (is_compensated) {
    if (s.compensation.fit) {
      auto fitted = fit_inverse(s, plant->plant);
      if (!fitted) return fitted.error();
      params = fitted->params;
      fit_report = fitted->report;
    } else {
      params = file_inverse(s.compensation);
    }
    auto reach = compensated_reach(s, params);
    if (!reach) return reach.error();
    output_limit = *reach / s.compensation.gain;
  }
  auto ctl = build_controller(s, plant->model, output_limit);
  if (!ctl) return ctl.error();
  if (is_compensated) {
    auto compensated = compensate(s, std::move(ctl->controller), params);
    if (!compensated) return compensated.error();
    ctl->controller = std::move(*compensated);
  }
  auto options = loop_options(s, s.preview_samples.value_or(auto_preview(s, *ctl)));
  if (!options) return options.error();

  SimResult res;
  res.fit = fit_report;
  res.preview = options->preview;
  const std::size_t n = static_cast<std::size_t>(s.samples);
  if (keep.samples) {
    res.t.resize(n);
    res.r.resize(n);
    res.y_measured.resize(n);
    res.y_true.resize(n);
    res.u.resize(n);
    res.faults.resize(n);
    res.u_command.resize(n);
  }
  sim::Recorder<S> rec{res.t, res.r, res.y_measured, res.y_true, res.u, res.faults, res.u_command};

  std::vector<sim::MetricAccumulator<S>> accumulators;
  accumulators.reserve(s.windows.size());
  for (const WindowSpec& w : s.windows) {
    sim::MetricOptions<S> mo;
    mo.amplitude = window_amplitude(s, w);
    mo.window = sim::Window<S>{w.from_s, w.to_s};
    mo.fundamental_hz = s.reference.fundamental_hz;
    mo.u_limit = s.saturation_v;
    // A clamped command rounds to the D/A code below the limit: within one LSB counts.
    if (options->dac) mo.saturation_tolerance = options->dac->lsb();
    auto acc = sim::MetricAccumulator<S>::make(mo, options->sample_time);
    if (!acc) return detail::at("/metrics", acc.error());
    accumulators.push_back(*acc);
  }
  if (keep.plot) res.plot.emplace(s.samples, options->sample_time, s.windows.back());

  RunSink sink{keep.samples ? &rec : nullptr, accumulators, res.plot ? &*res.plot : nullptr};
  auto summary = std::visit(
      [&](auto& c) { return sim::run_closed_loop(plant->plant, c, *ref, *options, sink); }, ctl->controller);
  if (!summary) return summary.error();
  res.summary = *summary;
  const std::size_t ran = static_cast<std::size_t>(summary->samples_run);
  if (keep.samples) {
    for (auto* v : {&res.t, &res.r, &res.y_measured, &res.y_true, &res.u, &res.u_command}) v->resize(ran);
    res.faults.resize(ran);
  }

  const S nan = std::numeric_limits<S>::quiet_NaN();
  for (std::size_t i = 0; i < s.windows.size(); ++i) {
    const WindowSpec& w = s.windows[i];
    // A run that diverged before a window opened has nothing to measure there: NaN, not an error.
    if (double(ran) <= w.from_s * s.sample_rate_hz) {
      res.windows.push_back({w, sim::TrackingMetrics<S>{0, nan, nan, nan, nan, nan, nan, nan, nan, nan}});
      continue;
    }
    const auto m = accumulators[i].result();
    if (m.samples == 0)
      return make_error(ErrorCode::insufficient_data, "/metrics: the window [", w.from_s, ", ", w.to_s,
                        ") s holds none of the ", ran, " samples");
    res.windows.push_back({w, m});
  }
  return res;
}

// ---------------------------------------------------------------------------------------------
// Output

namespace detail {

inline std::string fmt(double v, int prec = 4) {
  if (!std::isfinite(v)) return v != v ? "nan" : (v > 0 ? "inf" : "-inf");
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

}  // namespace detail

/// The metrics table: one row per window.
inline void print_table(const Scenario& s, const SimResult& r, std::ostream& out) {
  out << "scenario " << (s.name.empty() ? "(unnamed)" : s.name) << ": plant " << to_string(s.plant.type)
      << ", controller " << to_string(s.controller.type) << ", " << r.summary.samples_run << " samples at "
      << detail::fmt(s.sample_rate_hz) << " Hz, preview " << r.preview << ", delay " << s.delay_samples << "\n";
  if (r.summary.diverged)
    out << "DIVERGED after " << r.summary.samples_run << " samples (t = "
        << detail::fmt(double(r.summary.samples_run) / s.sample_rate_hz) << " s)\n";
  if (r.fit) {
    const PiFitReport& f = *r.fit;
    out << "compensation: inverse of a PI model (" << f.operators << " plays, output polynomial degree " << f.degree
        << ") fitted to a " << detail::fmt(f.frequency_hz) << " Hz sweep from " << detail::fmt(f.amplitude_v) << " V to "
        << detail::fmt(0.1 * f.amplitude_v) << " V over " << detail::fmt(f.duration_s) << " s: fit RMS "
        << detail::fmt(f.rms_error) << " um (" << detail::fmt(f.rms_percent) << " % of half the range)\n";
  }
  char line[512];
  std::snprintf(line, sizeof line, "%-22s %9s %9s %8s %8s %9s %8s %10s %8s %9s\n", "window", "RMS[um]", "max[um]",
                "RMS[%]", "max[%]", "u_RMS[V]", "sat[%]", "TV(u)[V]", "gain", "phase[deg]");
  out << line;
  for (const auto& w : r.windows) {
    const auto& m = w.metrics;
    std::snprintf(line, sizeof line, "%-22s %9s %9s %8s %8s %9s %8s %10s %8s %9s\n", w.window.label.c_str(),
                  detail::fmt(m.rms_error).c_str(), detail::fmt(m.max_error).c_str(), detail::fmt(m.rms_percent).c_str(),
                  detail::fmt(m.max_percent).c_str(), detail::fmt(m.control_rms).c_str(),
                  detail::fmt(m.saturated_percent).c_str(), detail::fmt(m.control_total_variation).c_str(),
                  detail::fmt(m.gain).c_str(), detail::fmt(m.phase_rad * 180 / std::numbers::pi).c_str());
    out << line;
  }
}

/// The same numbers as one JSON object (full precision).
inline nlohmann::json to_json(const Scenario& s, const SimResult& r) {
  nlohmann::json j;
  j["scenario"] = s.name;
  j["plant"] = std::string(to_string(s.plant.type));
  j["controller"] = std::string(to_string(s.controller.type));
  j["samples"] = r.summary.samples_run;
  j["sample_rate_hz"] = s.sample_rate_hz;
  j["preview_samples"] = r.preview;
  j["delay_samples"] = s.delay_samples;
  j["diverged"] = r.summary.diverged;
  j["saturated_samples"] = r.summary.saturated;
  j["faulted_samples"] = r.summary.faulted;
  const auto num = [](double v) -> nlohmann::json { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  if (r.fit) {
    const PiFitReport& f = *r.fit;
    j["fit"] = {{"amplitude_v", f.amplitude_v}, {"frequency_hz", f.frequency_hz},  {"duration_s", f.duration_s},
                {"operators", f.operators},     {"degree", f.degree},              {"iterations", f.iterations},
                {"rms_error_um", num(f.rms_error)}, {"rms_percent", num(f.rms_percent)}};
  }
  nlohmann::json ws = nlohmann::json::array();
  for (const auto& w : r.windows) {
    const auto& m = w.metrics;
    nlohmann::json o;
    o["window"] = w.window.label;
    o["from_s"] = w.window.from_s;
    o["to_s"] = num(std::min(w.window.to_s, s.duration_s));
    o["samples"] = m.samples;
    o["rms_error_um"] = num(m.rms_error);
    o["max_error_um"] = num(m.max_error);
    o["rms_percent"] = num(m.rms_percent);
    o["max_percent"] = num(m.max_percent);
    o["control_rms_v"] = num(m.control_rms);
    o["saturated_percent"] = num(m.saturated_percent);
    o["control_total_variation_v"] = num(m.control_total_variation);
    o["gain"] = num(m.gain);
    o["phase_deg"] = num(m.phase_rad * 180 / std::numbers::pi);
    ws.push_back(std::move(o));
  }
  j["windows"] = std::move(ws);
  return j;
}

/// The trace: header t,r,y_measured,y_true,u,faults and one row per sample, written to `out`
/// (docs/tools.md, "Output files") in pieces of about 64 KiB.
[[nodiscard]] inline std::optional<std::string> write_trace(const SimResult& r, tools::OutputFile& out) {
  std::string chunk = "t,r,y_measured,y_true,u,faults,u_command\n";
  constexpr std::size_t piece = std::size_t(1) << 16;
  chunk.reserve(piece + 256);
  char line[256];
  for (std::size_t k = 0; k < r.t.size(); ++k) {
    const int n = std::snprintf(line, sizeof line, "%.9g,%.9g,%.9g,%.9g,%.9g,%u,%.9g\n", r.t[k], r.r[k], r.y_measured[k],
                                r.y_true[k], r.u[k], unsigned(r.faults[k]), r.u_command[k]);
    chunk.append(line, std::size_t(n));
    if (chunk.size() >= piece) {
      if (auto e = out.write(chunk)) return e;
      chunk.clear();
    }
  }
  return out.write(chunk);
}

/// `text` as a gnuplot single-quoted string ('' stands for a quote inside one).
inline std::string gnuplot_quoted(std::string_view text) {
  std::string q = "'";
  for (char c : text) {
    if (c == '\'') q += '\'';
    if (c != '\n' && c != '\r') q += c;
  }
  q += '\'';
  return q;
}

/// The data file of --plot: the decimated reference, output and error, gnuplot's three
/// `index` blocks (separated by two blank lines).
inline std::string plot_data(const PlotDecimator& d) {
  return d.points(PlotDecimator::reference) + "\n\n" + d.points(PlotDecimator::output) + "\n\n" +
         d.points(PlotDecimator::error);
}

/// The gnuplot script of --plot: reference and true displacement above, the error below on the
/// scale of the last metric window.
inline std::string plot_script(const std::string& data, const std::string& png, const std::string& title,
                               const PlotDecimator& d) {
  const std::string q = gnuplot_quoted(data);
  std::ostringstream g;
  g << "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) { set terminal pngcairo size 1000,700 } "
       "else { set terminal png size 1000,700 }\n"
    << "set termoption noenhanced\n"
    << "set output " << gnuplot_quoted(png) << "\n"
    << "set datafile separator ','\n"
    << "set multiplot layout 2,1 title " << gnuplot_quoted(title) << "\n"
    << "set ylabel 'displacement [um]'\nset grid\n"
    << "plot " << q << " index 0 using 1:2 with lines title 'reference r', " << q
    << " index 1 using 1:2 with lines title 'true displacement y'\n"
    << "set xlabel 't [s]'\nset ylabel 'error r - y [um]'\n";
  std::string error_title = "tracking error";
  if (const auto range = d.error_range()) {
    char yr[96];
    std::snprintf(yr, sizeof yr, "set yrange [%.9g:%.9g]\n", double(range->first), double(range->second));
    g << yr;
    error_title += " (axis scaled on window " + d.steady_label() + ")";
  }
  g << "plot " << q << " index 2 using 1:2 with lines title " << gnuplot_quoted(error_title) << "\n"
    << "unset multiplot\n";
  return g.str();
}

inline bool has_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

// ---------------------------------------------------------------------------------------------
// Command line

struct SimOptions {
  std::string scenario, trace, plot;
  bool json = false, progress = false, help = false;
};

inline constexpr std::string_view sim_usage =
    "usage: magctl-sim --scenario FILE.json [--trace out.csv] [--plot out.png] [--json] [--progress]\n"
    "  --scenario FILE  the scenario (docs/scenarios.md is the schema)\n"
    "  --trace FILE     write t, r, y_measured, y_true, u, faults per sample as CSV\n"
    "  --plot FILE      draw reference vs true displacement and the error (PNG, needs gnuplot)\n"
    "  --json           print the metrics as one JSON object instead of the table\n"
    "  --progress       report the steps on stderr\n"
    "exit status: 0 success, 1 the loop diverged, 2 usage error, refused scenario or an output not written\n";

[[nodiscard]] inline Result<SimOptions> parse_sim_args(std::span<const std::string_view> args) {
  SimOptions o;
  std::vector<std::string_view> seen;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string_view flag = args[i];
    if (flag == "-h" || flag == "--help") {
      o.help = true;
      return o;
    }
    std::optional<std::string_view> inline_value;
    if (const auto eq = flag.find('='); flag.substr(0, 2) == "--" && eq != std::string_view::npos) {
      inline_value = flag.substr(eq + 1);
      flag = flag.substr(0, eq);
    }
    const bool is_switch = flag == "--json" || flag == "--progress";
    const bool takes_value = flag == "--scenario" || flag == "--trace" || flag == "--plot";
    if (!is_switch && !takes_value) {
      // Bounded (the error message has a fixed capacity), marked when cut; a scenario file
      // given without its flag is named for what it likely is.
      const std::string shown = flag.size() > 40 ? std::string(flag.substr(0, 37)) + "..." : std::string(flag);
      const bool json_file = flag.size() > 5 && flag.substr(flag.size() - 5) == ".json" && flag.front() != '-';
      return make_error(ErrorCode::invalid_argument, "unknown argument '", shown, "'",
                        json_file ? " (a scenario is given as --scenario FILE.json)" : "");
    }
    if (std::find(seen.begin(), seen.end(), flag) != seen.end())
      return make_error(ErrorCode::invalid_argument, flag, " given twice");
    seen.push_back(flag);
    if (is_switch) {
      if (inline_value) return make_error(ErrorCode::invalid_argument, flag, " takes no value");
      (flag == "--json" ? o.json : o.progress) = true;
      continue;
    }
    std::string_view value;
    if (inline_value) {
      value = *inline_value;
    } else {
      if (i + 1 >= args.size()) return make_error(ErrorCode::invalid_argument, flag, " needs a file name");
      value = args[++i];
    }
    if (value.empty()) return make_error(ErrorCode::invalid_argument, flag, " needs a file name");
    (flag == "--scenario" ? o.scenario : flag == "--trace" ? o.trace : o.plot) = std::string(value);
  }
  if (o.scenario.empty()) return make_error(ErrorCode::invalid_argument, "--scenario FILE.json is required");
  return o;
}

inline Result<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(ErrorCode::io_error, path, ": cannot be read");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return make_error(ErrorCode::io_error, path, ": read failed");
  return ss.str();
}

/// magctl-sim: `args` without the program name; returns the exit status.
inline int run_sim(std::span<const std::string_view> args, std::ostream& out, std::ostream& err) {
  auto opts = parse_sim_args(args);
  if (!opts) {
    err << "magctl-sim: " << opts.error().message.view() << "\n" << sim_usage;
    return exit_usage;
  }
  if (opts->help) {
    out << sim_usage;
    return exit_ok;
  }
  const auto fail = [&](const auto& e) {
    if constexpr (std::is_same_v<std::decay_t<decltype(e.message)>, std::string>) {
      err << "magctl-sim: " << e.message << "\n";
    } else {
      err << "magctl-sim: " << e.message.view() << "\n";
    }
    return exit_usage;
  };
  // Usage checks before anything is read or written: an output must not be the scenario or
  // the other output (docs/tools.md, "Output files").
  const std::array<tools::NamedPath, 1> inputs{{{"--scenario", opts->scenario}}};
  const std::array<tools::NamedPath, 2> outputs{{{"--trace", opts->trace}, {"--plot", opts->plot}}};
  if (auto e = tools::check_distinct_paths(inputs, outputs)) return fail(ToolError{*e});
  auto text = read_text(opts->scenario);
  if (!text) return fail(text.error());
  auto scenario = parse_scenario(*text, opts->scenario);
  if (!scenario) return fail(scenario.error());
  // A controller file's relative path is read from the scenario's directory.
  if (scenario->controller.type == ControllerType::file && std::filesystem::path(scenario->controller.file).is_relative())
    scenario->controller.file =
        (std::filesystem::path(opts->scenario).parent_path() / scenario->controller.file).lexically_normal().string();
  if (!opts->plot.empty() && !has_gnuplot())
    return fail(make_error(ErrorCode::invalid_argument, "--plot ", opts->plot,
                           ": gnuplot is not installed (apt-get install gnuplot-nox); run without --plot"));
  // An output that cannot be written is refused at once, before the run.
  if (!opts->trace.empty())
    if (auto e = tools::check_output_path(opts->trace)) return fail(ToolError{"--trace " + *e});
  if (!opts->plot.empty())
    if (auto e = tools::check_output_path(opts->plot)) return fail(ToolError{"--plot " + *e});
  if (opts->progress) err << "magctl-sim: running " << scenario->samples << " samples\n";
  auto result = simulate(*scenario, {.samples = !opts->trace.empty(), .plot = !opts->plot.empty()});
  if (!result) return fail(ToolError{opts->scenario + ": " + std::string(result.error().message.view())});
  if (opts->progress) err << "magctl-sim: " << result->summary.samples_run << " samples run\n";

  if (!opts->trace.empty()) {
    tools::OutputFile trace;
    if (auto e = trace.open(opts->trace)) return fail(ToolError{"--trace " + *e});
    if (auto e = write_trace(*result, trace)) return fail(ToolError{"--trace " + *e});
    if (auto e = trace.commit()) return fail(ToolError{"--trace " + *e});
  }
  if (result->plot) {
    // gnuplot reads the decimated curves and its script from scratch files and writes the PNG
    // to a temporary beside the target, which then replaces it by the output rule.
    tools::OutputFile png;
    if (auto e = png.stage(opts->plot)) return fail(ToolError{"--plot " + *e});
    tools::ScratchFile data, script;
    if (auto e = data.create(plot_data(*result->plot))) return fail(ToolError{"--plot " + *e});
    const std::string title = (scenario->name.empty() ? std::string("magctl-sim") : scenario->name) + ": " +
                              std::string(to_string(scenario->controller.type));
    if (auto e = script.create(plot_script(data.path(), png.temp_path(), title, *result->plot)))
      return fail(ToolError{"--plot " + *e});
    std::string command = "gnuplot '";
    for (char c : script.path()) command += c == '\'' ? std::string("'\\''") : std::string(1, c);
    command += "' 2>/dev/null";
    const int rc = std::system(command.c_str());
    if (rc != 0) return fail(make_error(ErrorCode::io_error, "--plot ", opts->plot, ": gnuplot failed"));
    if (auto e = png.commit()) return fail(ToolError{"--plot " + *e});
  }
  if (opts->json) {
    out << to_json(*scenario, *result).dump(2) << "\n";
  } else {
    print_table(*scenario, *result, out);
  }
  if (!tools::flush_ok(out)) {
    err << "magctl-sim: the results could not be written to stdout\n";
    return exit_usage;
  }
  return result->summary.diverged ? exit_diverged : exit_ok;
}

}  // namespace magctl::sim_tool
