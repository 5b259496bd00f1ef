#pragma once
/// \file examples/sim/scenario.hpp
/// The scenario file of magctl-sim: its parsed form (`Scenario`) and the parser
/// (`parse_scenario`). docs/scenarios.md is the schema — every key, type, unit, default and rule
/// listed there is checked here, and nothing else is accepted.
///
/// Errors name the JSON pointer (RFC 6901) of the offending key and the rule it breaks:
///
///     /controller/kp: must be a finite number ≥ 0
///     /plant/gian: unknown key; expected one of type, realisation, perturb
///     /reference/frequency_hz: 3000 Hz is not below the Nyquist frequency 2000 Hz (sample_rate_hz / 2)
///
/// The parser does not build anything: sim_app.hpp turns a `Scenario` into a plant, a reference
/// and a controller. The first error found is reported; a file either parses completely or not
/// at all.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/core/error.hpp"

namespace magctl::sim_tool {

// ---------------------------------------------------------------------------------------------
// The parsed scenario

enum class PlantType { preset, transfer_function, state_space, jiles_atherton, prandtl_ishlinskii };
enum class PresetRealisation { faithful, delay_free };
enum class ReferenceType { sine, two_sine, square, triangle, chirp, prbs, multisine };
enum class ControllerType {
  none, pid, smc, boundary_layer_smc, variable_gain_smc, super_twisting, sliding_sector, mrac, thesis, file
};
enum class CompensationType { none, inverse_pi };

/// A linear SISO model y = B/F u(t − nk) (coefficients in q⁻¹, F monic after normalisation).
struct TransferFunctionSpec {
  std::vector<double> num, den;
  int dead_time = 0;
};

/// x(k+1) = A x + B u, y = C x + D u (SISO; n ≤ 8).
struct StateSpaceSpec {
  std::vector<std::vector<double>> a;
  std::vector<double> b, c;
  double d = 0;
};

/// jiles_atherton "thermal": the actuator that warms up (sim/thermal_actuator.hpp). Absent
/// keys keep `ThermalParams`' defaults; initial_temperature defaults to ambient_temperature.
struct ThermalSpec {
  bool enabled = false;
  std::map<std::string, double> values;                   ///< ThermalParams members by name
  std::vector<std::pair<double, double>> ambient_steps;   ///< (time_s, temperature)
};

struct PlantSpec {
  PlantType type = PlantType::preset;
  PresetRealisation realisation = PresetRealisation::faithful;
  TransferFunctionSpec tf;
  StateSpaceSpec ss;
  std::string material = "terfenol";              ///< jiles_atherton preset
  std::map<std::string, double> overrides;        ///< jiles_atherton parameter overrides (absolute)
  int substeps = 0;                               ///< jiles_atherton: 0 = the preset's
  std::vector<double> thresholds, weights;        ///< prandtl_ishlinskii operators
  double linear_weight = 0;                       ///< p0
  std::vector<double> polynomial;                 ///< output polynomial c0 + c1 x + … (empty: identity)
  double input_offset = 0;                        ///< PI input offset b [V]
  double natural_frequency_hz = 0, damping = 1;   ///< second-order stage after the PI (0: none)
  double time_constant_s = 0;                     ///< or a first-order stage (0: none)
  std::map<std::string, double> perturb;          ///< relative changes: p ← p (1 + δ)
  ThermalSpec thermal;                            ///< jiles_atherton: the thermal state (off)
};

struct ReferenceSpec {
  ReferenceType type = ReferenceType::sine;
  double amplitude_um = 20, frequency_hz = 50, phase_rad = 0, offset_um = 0;
  double a2_um = 0, f2_hz = 0, phase2_rad = 0;       ///< two_sine (a1, f1 = amplitude, frequency)
  double f0_hz = 0, f1_hz = 0, sweep_s = 0;          ///< chirp (sweep_s 0: the run's duration)
  int order = 10, hold_samples = 1;                  ///< prbs
  std::uint64_t seed = 1;                            ///< prbs
  std::vector<double> amplitudes_um, frequencies_hz, phases_rad;  ///< multisine
  /// "amplitude_steps": (time_s, value), times strictly ascending, at most
  /// `max_amplitude_steps`. The value is the new amplitude_um (sine, square, triangle) or the new
  /// scale of every amplitude (two_sine, multisine; 1 before the first step).
  std::vector<std::pair<double, double>> amplitude_steps;
  /// The frequency gain and phase are reported at (0: none).
  double fundamental_hz = 0;
};

struct QuantisationSpec {
  int adc_bits = 16, dac_bits = 16;
  double full_scale_v = 10;
  double sensor_um_per_v = 217.8;
};

struct ModelSpec {  ///< the model an observer-based controller is designed on
  bool from_plant = true;
  TransferFunctionSpec tf;
};

struct ControllerSpec {
  ControllerType type = ControllerType::none;
  double feedforward_gain = 1;                        ///< none: u = g r(k + preview), V/µm
  double kp = 0, ki = 0, kd = 0, filter_tf = 0, setpoint_weight_b = 1, setpoint_weight_c = 1;  ///< pid
  double lambda = 10;                                 ///< sliding surface, 1/s
  double gain = 2;                                    ///< K (smc, boundary_layer_smc)
  std::optional<double> boundary_layer;               ///< φ; none: 2 φ* (boundary_layer_smc, variable_gain_smc)
  double a = 1, gain_min = 0, gain_max = 10;          ///< variable_gain_smc
  double k1 = 0, k2 = 0, integrator_limit = std::numeric_limits<double>::infinity();  ///< super_twisting
  std::vector<double> observer_poles_s{-5, -5};       ///< s-plane, 1/s (one per model state; the last repeats)
  ModelSpec model;
  // sliding_sector (control/sliding_sector.hpp; its lambda is `lambda` above, default 10⁴ there)
  double error_weight = 1, decrease = 0.5;
  bool rectangle = false;  ///< "integration": "rectangle" (default "trapezoid")
  // mrac (control/mrac.hpp; sizes mrac_nr, mrac_ns below)
  std::optional<int> mrac_delay;                       ///< d; none: the loop's dead time ("auto")
  std::array<double, 2> model_a{0, 0};
  std::vector<double> theta0, theta_min, theta_max, weights;  ///< mrac_nr + mrac_ns each
  double adaptation_gain = 1, normalisation = 1, dead_zone_um = 0.05, leakage = 0;
  std::string file;  ///< {"file": PATH}: a controller file (docs/controller-file.md); magctl-sim reads a relative PATH from the scenario's directory
};

/// "fit": true — the sweep the PI model is fitted to, and the model's structure.
struct PiFitSpec {
  std::optional<double> amplitude_v;                  ///< the sweep's first amplitude; none: saturation_v, else 4 V
  int operators = 16;                                 ///< plays, thresholds j · amplitude / operators
  int degree = 3;                                     ///< the output polynomial's degree (1: classical PI)
  double frequency_hz = 5;                            ///< the sweep's frequency
  double duration_s = 3;                              ///< the sweep's length (amplitude down to 10 %)
};

struct CompensationSpec {
  CompensationType type = CompensationType::none;
  bool fit = false;                                   ///< quasi-static fit from the plant
  PiFitSpec fitting;                                  ///< used when fit
  std::vector<double> thresholds, weights;
  double linear_weight = 0;
  std::vector<double> polynomial;
  double gain = 1;                                    ///< u = inverse(gain · c)
};

struct WindowSpec {
  double from_s = 0;
  double to_s = std::numeric_limits<double>::infinity();
  std::string label;  ///< as written: "from 0.1 s", "last 1 s"
};

struct Scenario {
  std::string name;
  double sample_rate_hz = 4000;
  double duration_s = 0;
  std::int64_t samples = 0;  ///< round(duration_s · sample_rate_hz)
  PlantSpec plant;
  ReferenceSpec reference;
  double noise_std_um = 0;
  std::uint64_t noise_seed = 1;
  std::optional<QuantisationSpec> quantisation;
  int delay_samples = 0;
  double saturation_v = std::numeric_limits<double>::infinity();
  std::optional<int> preview_samples;  ///< none: the controller's horizon
  ControllerSpec controller;
  CompensationSpec compensation;
  std::vector<WindowSpec> windows;
};

inline constexpr int max_model_order = 8;
inline constexpr int max_delay_samples = 16;
inline constexpr int max_preview_samples = 8;
inline constexpr int max_pi_operators = 32;
inline constexpr std::int64_t max_samples = 100'000'000;
/// The fit's record: Φ holds (operators + 1) doubles per sample (26 MB at 32 plays).
inline constexpr std::int64_t max_fit_samples = 100'000;
inline constexpr double default_fit_amplitude_v = 4;
inline constexpr std::size_t max_amplitude_steps = 8;
/// The MRAC's sizes: NR command and NS measurement coefficients, enough for the matching of the
/// thesis's second-order model up to a loop delay of NR − 2 = 2 samples (NR ≥ deg B + d).
inline constexpr int mrac_nr = 4, mrac_ns = 2;
inline constexpr int mrac_max_delay = max_preview_samples;
/// The MRAC's defaults (docs/scenarios.md): r0 starts near the thesis model's b0 and the
/// rest at 0 but s0 = 1 (the output's own term), inside a box wide enough for the matching gains
/// of the thesis's model at d = 1 and d = 2 (θ* = [7.56, −7.58, 0.27, 0, 1.29, −0.30] and
/// [7.56, 2.15, −9.49, 0.35, 1.36, −0.38]); Γ ≈ 1/(typical size)²: u ≈ 2 V, y ≈ 20 µm.
inline constexpr std::array<double, mrac_nr + mrac_ns> mrac_default_theta0{5, 0, 0, 0, 1, 0};
inline constexpr std::array<double, mrac_nr + mrac_ns> mrac_default_theta_min{2, -20, -20, -20, -3, -3};
inline constexpr std::array<double, mrac_nr + mrac_ns> mrac_default_theta_max{20, 20, 20, 20, 3, 3};
inline constexpr std::array<double, mrac_nr + mrac_ns> mrac_default_weights{0.25, 0.25, 0.25, 0.25, 0.0025, 0.0025};

// ---------------------------------------------------------------------------------------------
// The parser

/// The parser's failure: a message of any length (a list of expected keys can be long; the
/// library's `Error` keeps 240 characters).
struct ToolError {
  std::string message;
};

/// A parsed value or a `ToolError`, read like `Result`.
template <class T>
class ToolResult {
 public:
  ToolResult(T value) : value_(std::move(value)) {}            // NOLINT: implicit like Result
  ToolResult(ToolError error) : error_(std::move(error)) {}     // NOLINT
  [[nodiscard]] bool ok() const noexcept { return value_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }
  [[nodiscard]] const ToolError& error() const noexcept { return error_; }
  T& operator*() { return *value_; }
  const T& operator*() const { return *value_; }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }

 private:
  std::optional<T> value_;
  ToolError error_;
};

namespace detail {

/// The one failure the parser raises: a message that already names the pointer.
struct SpecError {
  std::string message;
};

inline std::string pointer_token(std::string_view key) {
  std::string out;
  for (char ch : key) {
    if (ch == '~') out += "~0";
    else if (ch == '/') out += "~1";
    else out += ch;
  }
  return out;
}

[[noreturn]] inline void fail(const std::string& ptr, const std::string& what) {
  throw SpecError{(ptr.empty() ? std::string("/") : ptr) + ": " + what};
}

inline std::string type_name(const nlohmann::json& j) {
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  if (j.is_null()) return "null";
  if (j.is_array()) return "an array";
  return "an object";
}

inline std::string show(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

/// A JSON object being read: remembers the keys taken, so that `finish` can name the others.
class Obj {
 public:
  Obj(const nlohmann::json& j, std::string ptr) : j_(j), ptr_(std::move(ptr)) {
    if (!j_.is_object()) fail(ptr_, "must be an object, not " + type_name(j_));
  }

  [[nodiscard]] const std::string& ptr() const noexcept { return ptr_; }
  [[nodiscard]] std::string at(std::string_view key) const { return ptr_ + "/" + pointer_token(key); }

  /// The value of `key`, or nullptr when absent. Every key asked for counts as known.
  const nlohmann::json* get(std::string_view key) {
    known_.emplace_back(key);
    const auto it = j_.find(std::string(key));
    return it == j_.end() ? nullptr : &*it;
  }
  const nlohmann::json& need(std::string_view key) {
    const nlohmann::json* v = get(key);
    if (!v) fail(ptr_, "missing required key \"" + std::string(key) + "\"");
    return *v;
  }
  [[nodiscard]] bool has(std::string_view key) const { return j_.contains(std::string(key)); }

  /// Keys not asked for are errors.
  void finish() const {
    for (const auto& [key, value] : j_.items()) {
      if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
      std::vector<std::string> unique;
      std::string list;
      for (const auto& k : known_) {
        if (std::find(unique.begin(), unique.end(), k) != unique.end()) continue;
        unique.push_back(k);
        list += (list.empty() ? "" : ", ") + k;
      }
      fail(at(key), "unknown key; expected one of " + list);
    }
  }

 private:
  const nlohmann::json& j_;
  std::string ptr_;
  std::vector<std::string> known_;
};

enum class Rule { any, positive, nonnegative, at_least_one };

inline std::string rule_text(Rule r) {
  switch (r) {
    case Rule::any: return "must be a finite number";
    case Rule::positive: return "must be a finite number > 0";
    case Rule::nonnegative: return "must be a finite number ≥ 0";
    case Rule::at_least_one: return "must be a finite number ≥ 1";
  }
  return "must be a finite number";
}

inline double as_number(const nlohmann::json& j, const std::string& ptr, Rule rule) {
  if (!j.is_number()) fail(ptr, rule_text(rule) + ", not " + type_name(j));
  const double v = j.get<double>();
  const bool ok = std::isfinite(v) && (rule != Rule::positive || v > 0) && (rule != Rule::nonnegative || v >= 0) &&
                  (rule != Rule::at_least_one || v >= 1);
  if (!ok) fail(ptr, rule_text(rule) + " (got " + show(v) + ")");
  return v;
}

inline void number(Obj& o, std::string_view key, double& out, Rule rule) {
  if (const auto* v = o.get(key)) out = as_number(*v, o.at(key), rule);
}
inline double required_number(Obj& o, std::string_view key, Rule rule) {
  return as_number(o.need(key), o.at(key), rule);
}

inline long long as_integer(const nlohmann::json& j, const std::string& ptr, long long lo, long long hi) {
  const std::string rule = "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!j.is_number()) fail(ptr, rule + ", not " + type_name(j));
  if (j.is_number_float()) {
    const double v = j.get<double>();
    if (!std::isfinite(v) || v != std::floor(v) || v < double(lo) || v > double(hi))
      fail(ptr, rule + " (got " + show(v) + ")");
    return static_cast<long long>(v);
  }
  if (j.is_number_unsigned() && j.get<std::uint64_t>() > std::uint64_t(hi))
    fail(ptr, rule + " (got " + std::to_string(j.get<std::uint64_t>()) + ")");
  const long long v = j.get<long long>();
  if (v < lo || v > hi) fail(ptr, rule + " (got " + std::to_string(v) + ")");
  return v;
}

template <class Int>
void integer(Obj& o, std::string_view key, Int& out, long long lo, long long hi) {
  if (const auto* v = o.get(key)) out = static_cast<Int>(as_integer(*v, o.at(key), lo, hi));
}

inline std::vector<double> as_numbers(const nlohmann::json& j, const std::string& ptr, Rule rule, std::size_t min_size,
                                      std::size_t max_size) {
  if (!j.is_array()) fail(ptr, "must be an array of numbers, not " + type_name(j));
  if (j.size() < min_size || j.size() > max_size)
    fail(ptr, "must hold " + std::to_string(min_size) + " to " + std::to_string(max_size) + " numbers (got " +
                  std::to_string(j.size()) + ")");
  std::vector<double> out;
  for (std::size_t i = 0; i < j.size(); ++i) out.push_back(as_number(j[i], ptr + "/" + std::to_string(i), rule));
  return out;
}

template <class Enum, std::size_t N>
Enum as_choice(const nlohmann::json& j, const std::string& ptr, const std::pair<std::string_view, Enum> (&choices)[N]) {
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + std::string(c.first);
  if (!j.is_string()) fail(ptr, "must be a string, one of " + list + ", not " + type_name(j));
  const auto s = j.get<std::string>();
  for (const auto& c : choices)
    if (c.first == s) return c.second;
  fail(ptr, "\"" + s + "\" is not one of " + list);
}

inline bool as_bool(const nlohmann::json& j, const std::string& ptr) {
  if (!j.is_boolean()) fail(ptr, "must be true or false, not " + type_name(j));
  return j.get<bool>();
}

inline TransferFunctionSpec parse_tf(Obj& o) {
  TransferFunctionSpec tf;
  tf.num = as_numbers(o.need("num"), o.at("num"), Rule::any, 1, max_model_order + 1);
  tf.den = as_numbers(o.need("den"), o.at("den"), Rule::any, 1, max_model_order + 1);
  if (tf.den[0] == 0) fail(o.at("den") + "/0", "the leading coefficient must not be 0");
  if (std::all_of(tf.num.begin(), tf.num.end(), [](double v) { return v == 0; }))
    fail(o.at("num"), "must not be all zero");
  integer(o, "dead_time", tf.dead_time, 0, max_delay_samples);
  return tf;
}

inline StateSpaceSpec parse_ss(Obj& o) {
  StateSpaceSpec ss;
  const auto& a = o.need("A");
  if (!a.is_array() || a.empty() || a.size() > std::size_t(max_model_order))
    fail(o.at("A"), "must be an array of 1 to " + std::to_string(max_model_order) + " rows");
  const std::size_t n = a.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::string ptr = o.at("A") + "/" + std::to_string(i);
    auto row = as_numbers(a[i], ptr, Rule::any, 1, max_model_order);
    if (row.size() != n) fail(ptr, "must hold " + std::to_string(n) + " numbers (A is square)");
    ss.a.push_back(std::move(row));
  }
  ss.b = as_numbers(o.need("B"), o.at("B"), Rule::any, n, n);
  ss.c = as_numbers(o.need("C"), o.at("C"), Rule::any, n, n);
  number(o, "D", ss.d, Rule::any);
  return ss;
}

inline void parse_perturb(Obj& plant, PlantSpec& p, const std::vector<std::string>& allowed) {
  const auto* v = plant.get("perturb");
  if (!v) return;
  Obj o(*v, plant.at("perturb"));
  for (const auto& name : allowed) {
    if (const auto* d = o.get(name)) {
      const double delta = as_number(*d, o.at(name), Rule::any);
      if (!(delta > -1)) fail(o.at(name), "a relative change must be > −1 (got " + show(delta) + ")");
      p.perturb[name] = delta;
    }
  }
  o.finish();
}

/// The parameters of the Jiles–Atherton preset that may be overridden or perturbed. The names
/// are the members of `JilesAthertonActuator<S>::Params` (sim/jiles_atherton.hpp).
inline const std::vector<std::string>& ja_parameter_names() {
  static const std::vector<std::string> names{
      "saturation_magnetisation", "anhysteretic_shape", "pinning",    "reversibility",
      "coupling",                 "saturation_magnetostriction",      "bias_field",
      "field_per_volt",           "coil_time_constant", "rod_length", "natural_frequency_hz",
      "damping_ratio"};
  return names;
}

/// The keys of a jiles_atherton plant's "thermal" object: `ThermalParams` members
/// (sim/thermal_actuator.hpp) with the rule each must meet, then "ambient_steps".
inline const std::vector<std::pair<std::string, Rule>>& thermal_parameter_rules() {
  static const std::vector<std::pair<std::string, Rule>> rules{
      {"reference_temperature", Rule::any},     {"curie_temperature", Rule::any},
      {"magnetisation_exponent", Rule::nonnegative}, {"magnetostriction_exponent", Rule::nonnegative},
      {"thermal_expansion", Rule::any},         {"current_per_volt", Rule::any},
      {"coil_resistance", Rule::nonnegative},   {"thermal_resistance", Rule::positive},
      {"heat_capacity", Rule::positive},        {"ambient_temperature", Rule::any},
      {"initial_temperature", Rule::any}};
  return rules;
}

inline ThermalSpec parse_thermal(const nlohmann::json& j, const std::string& ptr) {
  Obj o(j, ptr);
  ThermalSpec t;
  t.enabled = true;
  for (const auto& [name, rule] : thermal_parameter_rules())
    if (const auto* v = o.get(name)) t.values[name] = as_number(*v, o.at(name), rule);
  if (const auto* steps = o.get("ambient_steps")) {
    const std::string sp = o.at("ambient_steps");
    if (!steps->is_array() || steps->size() > 8)
      fail(sp, "must be an array of at most 8 steps {\"time_s\", \"temperature\"}");
    for (std::size_t i = 0; i < steps->size(); ++i) {
      Obj so((*steps)[i], sp + "/" + std::to_string(i));
      const double time = required_number(so, "time_s", Rule::nonnegative);
      const double temperature = required_number(so, "temperature", Rule::any);
      so.finish();
      if (i > 0 && !(time > t.ambient_steps.back().first))
        fail(sp + "/" + std::to_string(i) + "/time_s", "must be later than the step before it (" +
                                                            show(t.ambient_steps.back().first) + " s)");
      t.ambient_steps.emplace_back(time, temperature);
    }
  }
  o.finish();
  return t;
}

inline PlantSpec parse_plant(const nlohmann::json& j) {
  Obj o(j, "/plant");
  PlantSpec p;
  p.type = as_choice<PlantType>(o.need("type"), o.at("type"),
                                {{"preset", PlantType::preset},
                                 {"transfer_function", PlantType::transfer_function},
                                 {"state_space", PlantType::state_space},
                                 {"jiles_atherton", PlantType::jiles_atherton},
                                 {"prandtl_ishlinskii", PlantType::prandtl_ishlinskii}});
  switch (p.type) {
    case PlantType::preset:
      if (const auto* r = o.get("realisation"))
        p.realisation = as_choice<PresetRealisation>(
            *r, o.at("realisation"), {{"faithful", PresetRealisation::faithful}, {"delay_free", PresetRealisation::delay_free}});
      parse_perturb(o, p, {"gain"});
      break;
    case PlantType::transfer_function:
      p.tf = parse_tf(o);
      parse_perturb(o, p, {"gain"});
      break;
    case PlantType::state_space:
      p.ss = parse_ss(o);
      parse_perturb(o, p, {"gain"});
      break;
    case PlantType::jiles_atherton: {
      if (const auto* m = o.get("preset")) {
        if (!m->is_string() || m->get<std::string>() != "terfenol") fail(o.at("preset"), "must be \"terfenol\"");
      }
      integer(o, "substeps", p.substeps, 1, 1000);
      if (const auto* ov = o.get("parameters")) {
        Obj po(*ov, o.at("parameters"));
        for (const auto& name : ja_parameter_names())
          if (const auto* v = po.get(name)) p.overrides[name] = as_number(*v, po.at(name), Rule::any);
        po.finish();
      }
      if (const auto* th = o.get("thermal")) p.thermal = parse_thermal(*th, o.at("thermal"));
      std::vector<std::string> perturbable = ja_parameter_names();
      perturbable.insert(perturbable.begin(), "gain");
      parse_perturb(o, p, perturbable);
      break;
    }
    case PlantType::prandtl_ishlinskii: {
      p.thresholds = as_numbers(o.need("thresholds"), o.at("thresholds"), Rule::nonnegative, 1, max_pi_operators);
      for (std::size_t i = 1; i < p.thresholds.size(); ++i)
        if (!(p.thresholds[i] > p.thresholds[i - 1]))
          fail(o.at("thresholds") + "/" + std::to_string(i), "thresholds must be strictly ascending");
      p.weights = as_numbers(o.need("weights"), o.at("weights"), Rule::any, 1, max_pi_operators);
      if (p.weights.size() != p.thresholds.size())
        fail(o.at("weights"), "must hold as many numbers as /plant/thresholds (" + std::to_string(p.thresholds.size()) + ")");
      number(o, "linear_weight", p.linear_weight, Rule::any);
      if (const auto* poly = o.get("polynomial")) p.polynomial = as_numbers(*poly, o.at("polynomial"), Rule::any, 1, 6);
      number(o, "input_offset", p.input_offset, Rule::any);
      number(o, "natural_frequency_hz", p.natural_frequency_hz, Rule::nonnegative);
      number(o, "damping", p.damping, Rule::positive);
      number(o, "time_constant_s", p.time_constant_s, Rule::nonnegative);
      if (p.natural_frequency_hz > 0 && p.time_constant_s > 0)
        fail(o.at("time_constant_s"), "give natural_frequency_hz (second order) or time_constant_s (first order), not both");
      parse_perturb(o, p, {"gain"});
      break;
    }
  }
  o.finish();
  return p;
}

/// `ptr`: the object's JSON pointer in its document ("/reference" in a scenario, "" in a file
/// that is one reference object, "/references/2" in a commissioning spec).
inline ReferenceSpec parse_reference(const nlohmann::json& j, double fs, const std::string& ptr = "/reference") {
  Obj o(j, ptr);
  ReferenceSpec r;
  r.type = as_choice<ReferenceType>(o.need("type"), o.at("type"),
                                    {{"sine", ReferenceType::sine},
                                     {"two_sine", ReferenceType::two_sine},
                                     {"square", ReferenceType::square},
                                     {"triangle", ReferenceType::triangle},
                                     {"chirp", ReferenceType::chirp},
                                     {"prbs", ReferenceType::prbs},
                                     {"multisine", ReferenceType::multisine}});
  const double nyquist = fs / 2;
  const auto below_nyquist = [&](const std::string& ptr, double f) {
    if (!(f < nyquist))
      fail(ptr, show(f) + " Hz is not below the Nyquist frequency " + show(nyquist) + " Hz (sample_rate_hz / 2)");
  };
  const auto tone = [&](std::string_view key, double& out) {
    out = required_number(o, key, Rule::positive);
    below_nyquist(o.at(key), out);
  };
  number(o, "offset_um", r.offset_um, Rule::any);
  switch (r.type) {
    case ReferenceType::sine:
    case ReferenceType::square:
    case ReferenceType::triangle:
      r.amplitude_um = required_number(o, "amplitude_um", Rule::nonnegative);
      tone("frequency_hz", r.frequency_hz);
      number(o, "phase_rad", r.phase_rad, Rule::any);
      r.fundamental_hz = r.frequency_hz;
      break;
    case ReferenceType::two_sine:
      r.amplitude_um = required_number(o, "a1_um", Rule::nonnegative);
      tone("f1_hz", r.frequency_hz);
      r.a2_um = required_number(o, "a2_um", Rule::nonnegative);
      tone("f2_hz", r.f2_hz);
      number(o, "phase2_rad", r.phase2_rad, Rule::any);
      r.fundamental_hz = r.frequency_hz;
      break;
    case ReferenceType::chirp:
      r.amplitude_um = required_number(o, "amplitude_um", Rule::nonnegative);
      tone("f0_hz", r.f0_hz);
      tone("f1_hz", r.f1_hz);
      number(o, "sweep_s", r.sweep_s, Rule::positive);
      break;
    case ReferenceType::prbs:
      r.amplitude_um = required_number(o, "amplitude_um", Rule::nonnegative);
      integer(o, "order", r.order, 2, 31);
      integer(o, "hold_samples", r.hold_samples, 1, 1'000'000);
      integer(o, "seed", r.seed, 1, std::numeric_limits<std::int32_t>::max());
      break;
    case ReferenceType::multisine: {
      r.frequencies_hz = as_numbers(o.need("frequencies_hz"), o.at("frequencies_hz"), Rule::positive, 1, 16);
      for (std::size_t i = 0; i < r.frequencies_hz.size(); ++i)
        below_nyquist(o.at("frequencies_hz") + "/" + std::to_string(i), r.frequencies_hz[i]);
      r.amplitudes_um = as_numbers(o.need("amplitudes_um"), o.at("amplitudes_um"), Rule::nonnegative, 1, 16);
      if (r.amplitudes_um.size() != r.frequencies_hz.size())
        fail(o.at("amplitudes_um"), "must hold as many numbers as /reference/frequencies_hz (" +
                                        std::to_string(r.frequencies_hz.size()) + ")");
      r.phases_rad.assign(r.frequencies_hz.size(), 0.0);
      if (const auto* ph = o.get("phases_rad")) {
        r.phases_rad = as_numbers(*ph, o.at("phases_rad"), Rule::any, r.frequencies_hz.size(), r.frequencies_hz.size());
      }
      r.fundamental_hz = r.frequencies_hz[0];
      break;
    }
  }
  if (r.type != ReferenceType::chirp && r.type != ReferenceType::prbs) {
    // From time_s on the amplitude is the step's (a scale of every amplitude for the sums of
    // tones); the waveform's phase runs on (sim_app.hpp `AmplitudeStepped`).
    const bool single = r.type == ReferenceType::sine || r.type == ReferenceType::square || r.type == ReferenceType::triangle;
    const std::string_view value_key = single ? "amplitude_um" : "scale";
    if (const auto* steps = o.get("amplitude_steps")) {
      const std::string sp = o.at("amplitude_steps");
      if (!steps->is_array() || steps->size() > max_amplitude_steps)
        fail(sp, "must be an array of at most " + std::to_string(max_amplitude_steps) + " steps {\"time_s\", \"" +
                     std::string(value_key) + "\"}" + (steps->is_array() ? " (got " + std::to_string(steps->size()) + ")" : ""));
      for (std::size_t i = 0; i < steps->size(); ++i) {
        Obj so((*steps)[i], sp + "/" + std::to_string(i));
        const double time = required_number(so, "time_s", Rule::nonnegative);
        const double value = required_number(so, value_key, Rule::nonnegative);
        so.finish();
        if (i > 0 && !(time > r.amplitude_steps.back().first))
          fail(sp + "/" + std::to_string(i) + "/time_s",
               "must be later than the step before it (" + show(r.amplitude_steps.back().first) + " s)");
        r.amplitude_steps.emplace_back(time, value);
      }
    }
  }
  if (const auto* f = o.get("fundamental_hz")) {
    r.fundamental_hz = as_number(*f, o.at("fundamental_hz"), Rule::nonnegative);
    if (r.fundamental_hz > 0) below_nyquist(o.at("fundamental_hz"), r.fundamental_hz);
  }
  o.finish();
  return r;
}

/// "type": "mrac": the keys of `ModelReferenceAdaptiveParams` (control/mrac.hpp), each rule
/// checked here so that the refusal names the key.
inline void parse_mrac(Obj& o, ControllerSpec& c) {
  constexpr std::size_t n = mrac_nr + mrac_ns;
  if (const auto* d = o.get("delay")) {
    if (d->is_string()) {
      if (d->get<std::string>() != "auto")
        fail(o.at("delay"), "must be \"auto\" or an integer in [1, " + std::to_string(mrac_max_delay) + "]");
    } else {
      c.mrac_delay = static_cast<int>(as_integer(*d, o.at("delay"), 1, mrac_max_delay));
    }
  }
  if (const auto* a = o.get("model_a")) {
    const auto v = as_numbers(*a, o.at("model_a"), Rule::any, 2, 2);
    if (!(std::abs(v[1]) < 1) || !(std::abs(v[0]) < 1 + v[1]))
      fail(o.at("model_a"), "Am = 1 + a1 q^-1 + a2 q^-2 must be stable: |a2| < 1 and |a1| < 1 + a2 (got [" + show(v[0]) +
                                ", " + show(v[1]) + "])");
    c.model_a = {v[0], v[1]};
  }
  const auto vector = [&](std::string_view key, std::vector<double>& out, const std::array<double, n>& fallback, Rule rule) {
    out.assign(fallback.begin(), fallback.end());
    if (const auto* v = o.get(key)) out = as_numbers(*v, o.at(key), rule, n, n);
  };
  vector("theta0", c.theta0, mrac_default_theta0, Rule::any);
  vector("theta_min", c.theta_min, mrac_default_theta_min, Rule::any);
  vector("theta_max", c.theta_max, mrac_default_theta_max, Rule::any);
  vector("weights", c.weights, mrac_default_weights, Rule::positive);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string at = "/" + std::to_string(i);
    if (c.theta_max[i] < c.theta_min[i])
      fail(o.at("theta_max") + at, "must be ≥ theta_min[" + std::to_string(i) + "] (" + show(c.theta_min[i]) + ")");
    if (!(c.theta0[i] >= c.theta_min[i] && c.theta0[i] <= c.theta_max[i]))
      fail(o.at("theta0") + at, "must lie in [theta_min, theta_max] = [" + show(c.theta_min[i]) + ", " +
                                    show(c.theta_max[i]) + "] (got " + show(c.theta0[i]) + ")");
  }
  if (!(c.theta_min[0] > 0) && !(c.theta_max[0] < 0))
    fail(o.at("theta_min") + "/0", "[theta_min[0], theta_max[0]] = [" + show(c.theta_min[0]) + ", " + show(c.theta_max[0]) +
                                       "] must exclude 0 (r0 divides the command; its sign is the actuator's)");
  number(o, "gain", c.adaptation_gain, Rule::nonnegative);
  if (!(c.adaptation_gain < 2)) fail(o.at("gain"), "must be in [0, 2) (got " + show(c.adaptation_gain) + ")");
  number(o, "normalisation", c.normalisation, Rule::positive);
  number(o, "dead_zone_um", c.dead_zone_um, Rule::nonnegative);
  number(o, "leakage", c.leakage, Rule::nonnegative);
  if (!(c.leakage < 1)) fail(o.at("leakage"), "must be in [0, 1) (got " + show(c.leakage) + ")");
}

inline ControllerSpec parse_controller(const nlohmann::json& j) {
  Obj o(j, "/controller");
  ControllerSpec c;
  if (j.is_object() && j.contains("file") && !j.contains("type")) {
    const auto* f = o.get("file");
    if (!f->is_string() || f->get<std::string>().empty())
      fail(o.at("file"), "must be the path of a controller file (docs/controller-file.md)");
    c.type = ControllerType::file;
    c.file = f->get<std::string>();
    o.finish();
    return c;
  }
  c.type = as_choice<ControllerType>(o.need("type"), o.at("type"),
                                     {{"none", ControllerType::none},
                                      {"pid", ControllerType::pid},
                                      {"smc", ControllerType::smc},
                                      {"boundary_layer_smc", ControllerType::boundary_layer_smc},
                                      {"variable_gain_smc", ControllerType::variable_gain_smc},
                                      {"super_twisting", ControllerType::super_twisting},
                                      {"sliding_sector", ControllerType::sliding_sector},
                                      {"mrac", ControllerType::mrac},
                                      {"thesis", ControllerType::thesis}});
  const auto observer_part = [&] {
    number(o, "lambda", c.lambda, Rule::positive);
    if (const auto* p = o.get("observer_poles_s")) {
      c.observer_poles_s = as_numbers(*p, o.at("observer_poles_s"), Rule::any, 1, max_model_order);
      for (std::size_t i = 0; i < c.observer_poles_s.size(); ++i)
        if (!(c.observer_poles_s[i] < 0))
          fail(o.at("observer_poles_s") + "/" + std::to_string(i), "an observer pole must be < 0 (stable, s-plane)");
    }
    if (const auto* m = o.get("model")) {
      if (m->is_string()) {
        if (m->get<std::string>() != "plant") fail(o.at("model"), "must be \"plant\" or an object {num, den, dead_time}");
      } else {
        Obj mo(*m, o.at("model"));
        c.model.tf = parse_tf(mo);
        c.model.from_plant = false;
        mo.finish();
      }
    }
  };
  const auto layer = [&] {
    if (const auto* b = o.get("boundary_layer")) c.boundary_layer = as_number(*b, o.at("boundary_layer"), Rule::positive);
  };
  switch (c.type) {
    case ControllerType::none:
      number(o, "gain", c.feedforward_gain, Rule::any);
      break;
    case ControllerType::pid:
      number(o, "kp", c.kp, Rule::nonnegative);
      number(o, "ki", c.ki, Rule::nonnegative);
      number(o, "kd", c.kd, Rule::nonnegative);
      number(o, "filter_tf", c.filter_tf, Rule::nonnegative);
      number(o, "b", c.setpoint_weight_b, Rule::nonnegative);
      number(o, "c", c.setpoint_weight_c, Rule::nonnegative);
      if (c.setpoint_weight_b > 1) fail(o.at("b"), "must be in [0, 1]");
      if (c.setpoint_weight_c > 1) fail(o.at("c"), "must be in [0, 1]");
      break;
    case ControllerType::smc:
      observer_part();
      number(o, "gain", c.gain, Rule::nonnegative);
      break;
    case ControllerType::boundary_layer_smc:
      observer_part();
      number(o, "gain", c.gain, Rule::nonnegative);
      layer();
      break;
    case ControllerType::variable_gain_smc:
      observer_part();
      number(o, "a", c.a, Rule::at_least_one);
      number(o, "gain_min", c.gain_min, Rule::nonnegative);
      number(o, "gain_max", c.gain_max, Rule::nonnegative);
      if (c.gain_max < c.gain_min) fail(o.at("gain_max"), "must be ≥ gain_min (" + show(c.gain_min) + ")");
      layer();
      break;
    case ControllerType::super_twisting:
      observer_part();
      c.k1 = required_number(o, "k1", Rule::positive);
      c.k2 = required_number(o, "k2", Rule::positive);
      if (const auto* v = o.get("integrator_limit")) c.integrator_limit = as_number(*v, o.at("integrator_limit"), Rule::positive);
      break;
    case ControllerType::sliding_sector:
      c.lambda = 10000;  // the law's default (SlidingSectorParams), not the surfaces' 10
      observer_part();
      number(o, "error_weight", c.error_weight, Rule::positive);
      number(o, "decrease", c.decrease, Rule::positive);
      if (c.decrease > 1) fail(o.at("decrease"), "must be in (0, 1] (got " + show(c.decrease) + ")");
      if (const auto* i = o.get("integration"))
        c.rectangle = as_choice<bool>(*i, o.at("integration"), {{"trapezoid", false}, {"rectangle", true}});
      break;
    case ControllerType::mrac:
      parse_mrac(o, c);
      break;
    case ControllerType::thesis:
    case ControllerType::file: break;
  }
  o.finish();
  return c;
}

inline CompensationSpec parse_compensation(const nlohmann::json& j) {
  Obj o(j, "/compensation");
  CompensationSpec c;
  c.type = as_choice<CompensationType>(o.need("type"), o.at("type"),
                                       {{"none", CompensationType::none}, {"inverse_pi", CompensationType::inverse_pi}});
  if (c.type == CompensationType::inverse_pi) {
    if (const auto* f = o.get("fit")) c.fit = as_bool(*f, o.at("fit"));
    if (!c.fit) {
      c.thresholds = as_numbers(o.need("thresholds"), o.at("thresholds"), Rule::nonnegative, 1, max_pi_operators);
      for (std::size_t i = 1; i < c.thresholds.size(); ++i)
        if (!(c.thresholds[i] > c.thresholds[i - 1]))
          fail(o.at("thresholds") + "/" + std::to_string(i), "thresholds must be strictly ascending");
      c.weights = as_numbers(o.need("weights"), o.at("weights"), Rule::any, 1, max_pi_operators);
      if (c.weights.size() != c.thresholds.size())
        fail(o.at("weights"), "must hold as many numbers as /compensation/thresholds (" + std::to_string(c.thresholds.size()) + ")");
      number(o, "linear_weight", c.linear_weight, Rule::any);
      if (const auto* poly = o.get("polynomial")) c.polynomial = as_numbers(*poly, o.at("polynomial"), Rule::any, 1, 6);
    } else {
      PiFitSpec& f = c.fitting;
      if (const auto* a = o.get("fit_amplitude_v")) f.amplitude_v = as_number(*a, o.at("fit_amplitude_v"), Rule::positive);
      integer(o, "operators", f.operators, 1, max_pi_operators);
      integer(o, "degree", f.degree, 1, 5);
      number(o, "fit_frequency_hz", f.frequency_hz, Rule::positive);
      number(o, "fit_duration_s", f.duration_s, Rule::positive);
    }
    number(o, "gain", c.gain, Rule::positive);
  }
  o.finish();
  return c;
}

/// The sweep against the scenario: below Nyquist, within the command limit, long enough for the
/// unknowns and short enough for the fit's memory.
inline void check_fit(const Scenario& s) {
  const PiFitSpec& f = s.compensation.fitting;
  const double nyquist = s.sample_rate_hz / 2;
  if (!(f.frequency_hz < nyquist))
    fail("/compensation/fit_frequency_hz", show(f.frequency_hz) + " Hz is not below the Nyquist frequency " +
                                               show(nyquist) + " Hz (sample_rate_hz / 2)");
  if (f.amplitude_v && *f.amplitude_v > s.saturation_v)
    fail("/compensation/fit_amplitude_v", show(*f.amplitude_v) + " V exceeds saturation_v (" + show(s.saturation_v) + " V)");
  const double n = std::round(f.duration_s * s.sample_rate_hz);
  const double unknowns = f.operators + f.degree + 1;
  if (!(n > unknowns) || n > double(max_fit_samples))
    fail("/compensation/fit_duration_s", "fit_duration_s · sample_rate_hz must be " + show(unknowns + 1) + " to " +
                                             std::to_string(max_fit_samples) + " samples (got " + show(n) + ")");
}

inline std::vector<WindowSpec> parse_windows(const nlohmann::json& j, double duration) {
  const std::string ptr = "/metrics";
  if (!j.is_array() || j.empty()) fail(ptr, "must be a non-empty array of windows, e.g. [{\"from_s\": 0.1}, {\"last_s\": 1}]");
  std::vector<WindowSpec> out;
  for (std::size_t i = 0; i < j.size(); ++i) {
    Obj o(j[i], ptr + "/" + std::to_string(i));
    WindowSpec w;
    const bool has_last = o.has("last_s");
    if (has_last && (o.has("from_s") || o.has("to_s")))
      fail(o.ptr(), "give last_s alone, or from_s with an optional to_s");
    if (has_last) {
      const double last = required_number(o, "last_s", Rule::positive);
      if (last > duration) fail(o.at("last_s"), show(last) + " s is longer than duration_s (" + show(duration) + " s)");
      w.from_s = duration - last;
      w.label = "last " + show(last) + " s";
    } else {
      if (!o.has("from_s")) fail(o.ptr(), "missing required key \"from_s\" (or \"last_s\")");
      w.from_s = required_number(o, "from_s", Rule::nonnegative);
      if (!(w.from_s < duration)) fail(o.at("from_s"), "must be before the end of the run (duration_s = " + show(duration) + " s)");
      w.label = "from " + show(w.from_s) + " s";
      if (const auto* t = o.get("to_s")) {
        w.to_s = as_number(*t, o.at("to_s"), Rule::positive);
        if (!(w.to_s > w.from_s)) fail(o.at("to_s"), "must be after from_s (" + show(w.from_s) + " s)");
        w.label += " to " + show(w.to_s) + " s";
      }
    }
    (void)o.get("from_s");
    (void)o.get("to_s");
    (void)o.get("last_s");
    o.finish();
    out.push_back(std::move(w));
  }
  return out;
}

inline Scenario parse_document(const nlohmann::json& doc) {
  Obj o(doc, "");
  Scenario s;
  if (const auto* n = o.get("name")) {
    if (!n->is_string()) fail(o.at("name"), "must be a string, not " + type_name(*n));
    s.name = n->get<std::string>();
  }
  number(o, "sample_rate_hz", s.sample_rate_hz, Rule::positive);
  s.duration_s = required_number(o, "duration_s", Rule::positive);
  const double n = std::round(s.duration_s * s.sample_rate_hz);
  if (n < 1 || n > double(max_samples))
    fail(o.at("duration_s"), "duration_s · sample_rate_hz must be 1 to " + std::to_string(max_samples) + " samples (got " +
                                 show(n) + ")");
  s.samples = static_cast<std::int64_t>(n);
  s.plant = parse_plant(o.need("plant"));
  s.reference = parse_reference(o.need("reference"), s.sample_rate_hz);
  for (std::size_t i = 0; i < s.reference.amplitude_steps.size(); ++i)
    if (!(s.reference.amplitude_steps[i].first < s.duration_s))
      fail("/reference/amplitude_steps/" + std::to_string(i) + "/time_s",
           show(s.reference.amplitude_steps[i].first) + " s is not before the end of the run (duration_s = " +
               show(s.duration_s) + " s)");
  if (const auto* nz = o.get("noise")) {
    Obj no(*nz, o.at("noise"));
    number(no, "std_um", s.noise_std_um, Rule::nonnegative);
    integer(no, "seed", s.noise_seed, 0, std::numeric_limits<std::int64_t>::max());
    no.finish();
  }
  if (const auto* q = o.get("quantisation")) {
    if (q->is_boolean()) {
      if (q->get<bool>()) s.quantisation = QuantisationSpec{};
    } else {
      Obj qo(*q, o.at("quantisation"));
      QuantisationSpec qs;
      integer(qo, "adc_bits", qs.adc_bits, 2, 24);
      integer(qo, "dac_bits", qs.dac_bits, 2, 24);
      number(qo, "full_scale_v", qs.full_scale_v, Rule::positive);
      number(qo, "sensor_um_per_v", qs.sensor_um_per_v, Rule::positive);
      qo.finish();
      s.quantisation = qs;
    }
  }
  integer(o, "delay_samples", s.delay_samples, 0, max_delay_samples);
  if (const auto* sat = o.get("saturation_v")) {
    if (!sat->is_null()) s.saturation_v = as_number(*sat, o.at("saturation_v"), Rule::positive);
  }
  if (const auto* pv = o.get("preview_samples")) {
    if (pv->is_string()) {
      if (pv->get<std::string>() != "auto") fail(o.at("preview_samples"), "must be \"auto\" or an integer in [0, 8]");
    } else {
      s.preview_samples = static_cast<int>(as_integer(*pv, o.at("preview_samples"), 0, max_preview_samples));
    }
  }
  if (const auto* c = o.get("controller")) s.controller = parse_controller(*c);
  if (const auto* c = o.get("compensation")) s.compensation = parse_compensation(*c);
  if (s.compensation.type == CompensationType::inverse_pi && s.compensation.fit &&
      s.plant.type != PlantType::prandtl_ishlinskii && s.plant.type != PlantType::jiles_atherton)
    fail("/compensation/fit", "a quasi-static fit needs a hysteretic plant (jiles_atherton or prandtl_ishlinskii)");
  if (s.compensation.fit) check_fit(s);
  if (const auto* m = o.get("metrics")) {
    s.windows = parse_windows(*m, s.duration_s);
  } else {
    s.windows = {WindowSpec{0, std::numeric_limits<double>::infinity(), "whole run"}};
  }
  o.finish();
  return s;
}

}  // namespace detail

/// Parses a scenario file's text; `source` names it in the messages ("thesis.json: /plant/type: ...").
[[nodiscard]] inline ToolResult<Scenario> parse_scenario(std::string_view text, std::string_view source = "scenario") {
  const std::string where(source);
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {
    return ToolError{where + ": not valid JSON (" + e.what() + ")"};
  }
  try {
    return detail::parse_document(doc);
  } catch (const detail::SpecError& e) {
    return ToolError{where + ": " + e.message};
  } catch (const nlohmann::json::exception& e) {
    return ToolError{where + ": " + e.what()};
  }
}

/// The names the tool prints.
[[nodiscard]] constexpr std::string_view to_string(ControllerType t) noexcept {
  switch (t) {
    case ControllerType::none: return "none";
    case ControllerType::pid: return "pid";
    case ControllerType::smc: return "smc";
    case ControllerType::boundary_layer_smc: return "boundary_layer_smc";
    case ControllerType::variable_gain_smc: return "variable_gain_smc";
    case ControllerType::super_twisting: return "super_twisting";
    case ControllerType::sliding_sector: return "sliding_sector";
    case ControllerType::mrac: return "mrac";
    case ControllerType::thesis: return "thesis";
    case ControllerType::file: return "file";
  }
  return "?";
}
[[nodiscard]] constexpr std::string_view to_string(PlantType t) noexcept {
  switch (t) {
    case PlantType::preset: return "preset";
    case PlantType::transfer_function: return "transfer_function";
    case PlantType::state_space: return "state_space";
    case PlantType::jiles_atherton: return "jiles_atherton";
    case PlantType::prandtl_ishlinskii: return "prandtl_ishlinskii";
  }
  return "?";
}

}  // namespace magctl::sim_tool
