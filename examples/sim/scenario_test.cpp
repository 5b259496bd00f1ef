// The scenario parser: every malformed file is refused with the JSON pointer of the key and
// the rule (table-driven), and a minimal file gets the documented defaults — also for the
// reference's amplitude_steps and the sliding_sector and mrac controllers.
#include <catch2/catch.hpp>

#include <array>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "scenario.hpp"

using namespace magctl::sim_tool;

namespace {

// A valid scenario with one spot to break: "@PLANT@", "@REF@", "@REST@" are replaced.
std::string scenario_text(const std::string& plant, const std::string& reference, const std::string& rest) {
  return R"({"duration_s": 0.5, "plant": )" + plant + R"(, "reference": )" + reference + rest + "}";
}
const std::string ok_plant = R"({"type": "preset"})";
const std::string ok_ref = R"({"type": "sine", "amplitude_um": 20, "frequency_hz": 50})";
const std::string pi_plant = R"({"type": "prandtl_ishlinskii", "thresholds": [0, 1], "weights": [1, 0.5]})";

struct Malformed {
  std::string what;
  std::string text;
  std::string fragment;  // expected in the message
};

}  // namespace

TEST_CASE("scenario: malformed files are refused with the key named") {
  const std::vector<Malformed> cases{
      {"not JSON", "{\"duration_s\": 1,", "not valid JSON"},
      {"top level not an object", "[1, 2]", "/: must be an object"},
      {"missing duration", R"({"plant": {"type": "preset"}, "reference": {"type": "sine", "amplitude_um": 1, "frequency_hz": 5}})",
       "/: missing required key \"duration_s\""},
      {"missing plant", R"({"duration_s": 1, "reference": {"type": "sine", "amplitude_um": 1, "frequency_hz": 5}})",
       "missing required key \"plant\""},
      {"unknown top-level key", scenario_text(ok_plant, ok_ref, R"(, "duraton_s": 2)"),
       "/duraton_s: unknown key; expected one of name, sample_rate_hz, duration_s"},
      {"misspelt plant key", scenario_text(R"({"type": "preset", "gian": 1})", ok_ref, ""),
       "/plant/gian: unknown key; expected one of type, realisation, perturb"},
      {"unknown plant type", scenario_text(R"({"type": "magic"})", ok_ref, ""),
       "/plant/type: \"magic\" is not one of preset, transfer_function"},
      {"plant type not a string", scenario_text(R"({"type": 3})", ok_ref, ""), "/plant/type: must be a string"},
      {"negative kp", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "pid", "kp": -1})"),
       "/controller/kp: must be a finite number ≥ 0"},
      {"kp as a string", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "pid", "kp": "0.1"})"),
       "/controller/kp: must be a finite number ≥ 0, not a string"},
      {"overflowing number", scenario_text(ok_plant, ok_ref, R"(, "saturation_v": 1e999)"),
       "not valid JSON ([json.exception.out_of_range.406] number overflow parsing '1e999')"},
      {"zero duration", R"({"duration_s": 0, "plant": {"type": "preset"}, "reference": {"type": "sine", "amplitude_um": 1, "frequency_hz": 5}})",
       "/duration_s: must be a finite number > 0"},
      {"reference above Nyquist", scenario_text(ok_plant, R"({"type": "sine", "amplitude_um": 20, "frequency_hz": 3000})", ""),
       "/reference/frequency_hz: 3000 Hz is not below the Nyquist frequency 2000 Hz"},
      {"multisine tone above Nyquist",
       scenario_text(ok_plant, R"({"type": "multisine", "frequencies_hz": [50, 2500], "amplitudes_um": [1, 1]})", ""),
       "/reference/frequencies_hz/1: 2500 Hz is not below the Nyquist frequency"},
      {"multisine length mismatch",
       scenario_text(ok_plant, R"({"type": "multisine", "frequencies_hz": [50, 60], "amplitudes_um": [1]})", ""),
       "/reference/amplitudes_um: must hold as many numbers as /reference/frequencies_hz (2)"},
      {"missing amplitude", scenario_text(ok_plant, R"({"type": "sine", "frequency_hz": 50})", ""),
       "/reference: missing required key \"amplitude_um\""},
      {"prbs order out of range", scenario_text(ok_plant, R"({"type": "prbs", "amplitude_um": 1, "order": 40})", ""),
       "/reference/order: must be an integer in [2, 31] (got 40)"},
      {"fractional delay", scenario_text(ok_plant, ok_ref, R"(, "delay_samples": 1.5)"),
       "/delay_samples: must be an integer in [0, 16] (got 1.5)"},
      {"preview not auto", scenario_text(ok_plant, ok_ref, R"(, "preview_samples": "some")"),
       "/preview_samples: must be \"auto\" or an integer"},
      {"noise negative", scenario_text(ok_plant, ok_ref, R"(, "noise": {"std_um": -0.1})"),
       "/noise/std_um: must be a finite number ≥ 0"},
      {"noise unknown key", scenario_text(ok_plant, ok_ref, R"(, "noise": {"std": 0.1})"),
       "/noise/std: unknown key; expected one of std_um, seed"},
      {"quantisation bits", scenario_text(ok_plant, ok_ref, R"(, "quantisation": {"adc_bits": 40})"),
       "/quantisation/adc_bits: must be an integer in [2, 24]"},
      {"quantisation wrong type", scenario_text(ok_plant, ok_ref, R"(, "quantisation": 16)"),
       "/quantisation: must be an object, not a number"},
      {"transfer function den[0] = 0", scenario_text(R"({"type": "transfer_function", "num": [1], "den": [0, 1]})", ok_ref, ""),
       "/plant/den/0: the leading coefficient must not be 0"},
      {"transfer function num missing", scenario_text(R"({"type": "transfer_function", "den": [1, -0.5]})", ok_ref, ""),
       "/plant: missing required key \"num\""},
      {"state space not square", scenario_text(R"({"type": "state_space", "A": [[0.5, 0], [0]], "B": [1, 0], "C": [1, 0]})", ok_ref, ""),
       "/plant/A/1: must hold 2 numbers (A is square)"},
      {"state space B size", scenario_text(R"({"type": "state_space", "A": [[0.5]], "B": [1, 0], "C": [1]})", ok_ref, ""),
       "/plant/B: must hold 1 to 1 numbers (got 2)"},
      {"perturb unknown parameter", scenario_text(R"({"type": "preset", "perturb": {"k": 0.2}})", ok_ref, ""),
       "/plant/perturb/k: unknown key; expected one of gain"},
      {"perturb below -1", scenario_text(R"({"type": "preset", "perturb": {"gain": -1.5}})", ok_ref, ""),
       "/plant/perturb/gain: a relative change must be > −1"},
      {"jiles-atherton unknown parameter", scenario_text(R"({"type": "jiles_atherton", "parameters": {"pining": 1}})", ok_ref, ""),
       "/plant/parameters/pining: unknown key; expected one of saturation_magnetisation"},
      {"PI thresholds not ascending",
       scenario_text(R"({"type": "prandtl_ishlinskii", "thresholds": [0, 2, 1], "weights": [1, 1, 1]})", ok_ref, ""),
       "/plant/thresholds/2: thresholds must be strictly ascending"},
      {"controller type", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "lqr"})"),
       "/controller/type: \"lqr\" is not one of none, pid, smc"},
      {"smc key on a pid", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "pid", "lambda": 10})"),
       "/controller/lambda: unknown key; expected one of type, kp, ki, kd"},
      {"unstable observer pole", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "smc", "observer_poles_s": [-5, 3]})"),
       "/controller/observer_poles_s/1: an observer pole must be < 0"},
      {"super-twisting without k1", scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "super_twisting", "k2": 1})"),
       "/controller: missing required key \"k1\""},
      {"variable gain max < min",
       scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "variable_gain_smc", "gain_min": 5, "gain_max": 1})"),
       "/controller/gain_max: must be ≥ gain_min"},
      {"compensation fit on a linear plant", scenario_text(ok_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true})"),
       "/compensation/fit: a quasi-static fit needs a hysteretic plant"},
      {"fit: thresholds beside fit", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "thresholds": [0]})"),
       "/compensation/thresholds: unknown key; expected one of type, fit, fit_amplitude_v, operators, degree"},
      {"fit: a fit key without fit", scenario_text(pi_plant, ok_ref,
                                                   R"(, "compensation": {"type": "inverse_pi", "thresholds": [0], "weights": [1], "operators": 4})"),
       "/compensation/operators: unknown key"},
      {"fit: not a boolean", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": "yes"})"),
       "/compensation/fit: must be true or false, not a string"},
      {"fit: amplitude not positive", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_amplitude_v": -1})"),
       "/compensation/fit_amplitude_v: must be a finite number > 0 (got -1)"},
      {"fit: amplitude beyond the limit",
       scenario_text(pi_plant, ok_ref, R"(, "saturation_v": 4, "compensation": {"type": "inverse_pi", "fit": true, "fit_amplitude_v": 5})"),
       "/compensation/fit_amplitude_v: 5 V exceeds saturation_v (4 V)"},
      {"fit: too many operators", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "operators": 33})"),
       "/compensation/operators: must be an integer in [1, 32] (got 33)"},
      {"fit: fractional operators", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "operators": 2.5})"),
       "/compensation/operators: must be an integer in [1, 32] (got 2.5)"},
      {"fit: degree 6", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "degree": 6})"),
       "/compensation/degree: must be an integer in [1, 5] (got 6)"},
      {"fit: degree 0", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "degree": 0})"),
       "/compensation/degree: must be an integer in [1, 5] (got 0)"},
      {"fit: frequency above Nyquist",
       scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_frequency_hz": 2000})"),
       "/compensation/fit_frequency_hz: 2000 Hz is not below the Nyquist frequency 2000 Hz"},
      {"fit: frequency a string", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_frequency_hz": "5"})"),
       "/compensation/fit_frequency_hz: must be a finite number > 0, not a string"},
      {"fit: duration zero", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_duration_s": 0})"),
       "/compensation/fit_duration_s: must be a finite number > 0 (got 0)"},
      {"fit: record too long", scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_duration_s": 30})"),
       "/compensation/fit_duration_s: fit_duration_s · sample_rate_hz must be 21 to 100000 samples (got 120000)"},
      {"fit: record too short for the unknowns",
       scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true, "fit_duration_s": 0.001})"),
       "/compensation/fit_duration_s: fit_duration_s · sample_rate_hz must be 21 to 100000 samples (got 4)"},
      {"metrics window too long", scenario_text(ok_plant, ok_ref, R"(, "metrics": [{"last_s": 2}])"),
       "/metrics/0/last_s: 2 s is longer than duration_s (0.5 s)"},
      {"metrics window both forms", scenario_text(ok_plant, ok_ref, R"(, "metrics": [{"last_s": 0.1, "from_s": 0}])"),
       "/metrics/0: give last_s alone"},
      {"metrics window unknown key", scenario_text(ok_plant, ok_ref, R"(, "metrics": [{"from": 0.1}])"),
       "/metrics/0: missing required key \"from_s\""},
      {"metrics empty", scenario_text(ok_plant, ok_ref, R"(, "metrics": [])"), "/metrics: must be a non-empty array"},
      {"key with a slash is escaped", scenario_text(R"({"type": "preset", "a/b": 1})", ok_ref, ""), "/plant/a~1b: unknown key"},
  };
  REQUIRE(cases.size() >= 20);
  for (const auto& c : cases) {
    INFO(c.what << "\n" << c.text);
    const auto s = parse_scenario(c.text, "case.json");
    REQUIRE_FALSE(s.ok());
    INFO("message: " << s.error().message);
    CHECK(s.error().message.find(c.fragment) != std::string::npos);
    CHECK(s.error().message.rfind("case.json: ", 0) == 0);
  }
}

TEST_CASE("scenario: a minimal file gets the documented defaults") {
  const auto s = parse_scenario(scenario_text(ok_plant, ok_ref, ""));
  REQUIRE(s.ok());
  CHECK(s->sample_rate_hz == 4000);
  CHECK(s->samples == 2000);  // 0.5 s at 4 kHz
  CHECK(s->plant.type == PlantType::preset);
  CHECK(s->plant.realisation == PresetRealisation::faithful);
  CHECK(s->controller.type == ControllerType::none);
  CHECK(s->controller.feedforward_gain == 1);
  CHECK(s->noise_std_um == 0);
  CHECK_FALSE(s->quantisation.has_value());
  CHECK(s->delay_samples == 0);
  CHECK(std::isinf(s->saturation_v));
  CHECK_FALSE(s->preview_samples.has_value());
  CHECK(s->reference.fundamental_hz == 50);
  REQUIRE(s->windows.size() == 1);
  CHECK(s->windows[0].from_s == 0);
}

TEST_CASE("scenario: every documented key is read") {
  const auto s = parse_scenario(R"({
    "name": "all", "sample_rate_hz": 2000, "duration_s": 1,
    "plant": {"type": "transfer_function", "num": [0.5], "den": [1, -0.5], "dead_time": 2, "perturb": {"gain": 0.2}},
    "reference": {"type": "two_sine", "a1_um": 2, "f1_hz": 40, "a2_um": 1, "f2_hz": 60, "phase2_rad": 1.0},
    "noise": {"std_um": 0.02, "seed": 7},
    "quantisation": {"adc_bits": 12, "dac_bits": 14, "full_scale_v": 5, "sensor_um_per_v": 100},
    "delay_samples": 1, "saturation_v": 4, "preview_samples": 2,
    "controller": {"type": "boundary_layer_smc", "lambda": 8, "gain": 9.5, "boundary_layer": 3,
                   "observer_poles_s": [-5], "model": {"num": [0.5], "den": [1, -0.5]}},
    "metrics": [{"from_s": 0.1, "to_s": 0.5}, {"last_s": 0.25}]
  })");
  REQUIRE(s.ok());
  CHECK(s->samples == 2000);
  CHECK(s->plant.tf.dead_time == 2);
  CHECK(s->plant.perturb.at("gain") == 0.2);
  CHECK(s->reference.type == ReferenceType::two_sine);
  CHECK(s->reference.f2_hz == 60);
  CHECK(s->noise_seed == 7);
  REQUIRE(s->quantisation.has_value());
  CHECK(s->quantisation->dac_bits == 14);
  CHECK(s->quantisation->sensor_um_per_v == 100);
  CHECK(s->saturation_v == 4);
  CHECK(s->preview_samples == 2);
  CHECK(s->controller.gain == 9.5);
  CHECK(s->controller.boundary_layer == 3.0);
  CHECK_FALSE(s->controller.model.from_plant);
  REQUIRE(s->windows.size() == 2);
  CHECK(s->windows[0].to_s == 0.5);
  CHECK(s->windows[1].from_s == 0.75);
}

TEST_CASE("scenario: a fitted compensation gets the documented defaults and reads its keys") {
  const auto d = parse_scenario(scenario_text(pi_plant, ok_ref, R"(, "compensation": {"type": "inverse_pi", "fit": true})"));
  REQUIRE(d.ok());
  CHECK(d->compensation.fit);
  CHECK_FALSE(d->compensation.fitting.amplitude_v.has_value());  // saturation_v, else 4 V, at run time
  CHECK(d->compensation.fitting.operators == 16);
  CHECK(d->compensation.fitting.degree == 3);
  CHECK(d->compensation.fitting.frequency_hz == 5);
  CHECK(d->compensation.fitting.duration_s == 3);
  CHECK(d->compensation.gain == 1);
  const auto s = parse_scenario(scenario_text(R"({"type": "jiles_atherton"})", ok_ref, R"(, "saturation_v": 4,
    "compensation": {"type": "inverse_pi", "fit": true, "fit_amplitude_v": 3.5, "operators": 32, "degree": 1,
                     "fit_frequency_hz": 2, "fit_duration_s": 5, "gain": 10})"));
  REQUIRE(s.ok());
  CHECK(s->compensation.fitting.amplitude_v == 3.5);
  CHECK(s->compensation.fitting.operators == 32);
  CHECK(s->compensation.fitting.degree == 1);
  CHECK(s->compensation.fitting.frequency_hz == 2);
  CHECK(s->compensation.fitting.duration_s == 5);
  CHECK(s->compensation.gain == 10);
}

TEST_CASE("scenario: amplitude_steps, sliding_sector and mrac refuse bad values naming the key") {
  const std::string sine = R"({"type": "sine", "amplitude_um": 20, "frequency_hz": 50, "amplitude_steps": )";
  const std::string two = R"({"type": "two_sine", "a1_um": 2, "f1_hz": 40, "a2_um": 1, "f2_hz": 60, "amplitude_steps": )";
  const auto ctl = [](const std::string& c) { return R"(, "saturation_v": 4, "controller": )" + c; };
  const std::vector<Malformed> cases{
      {"steps not an array", scenario_text(ok_plant, sine + "3}", ""),
       "/reference/amplitude_steps: must be an array of at most 8 steps {\"time_s\", \"amplitude_um\"}"},
      {"nine steps",
       scenario_text(ok_plant,
                     sine + R"([{"time_s": 0, "amplitude_um": 1}, {"time_s": 0.01, "amplitude_um": 1},
                     {"time_s": 0.02, "amplitude_um": 1}, {"time_s": 0.03, "amplitude_um": 1}, {"time_s": 0.04, "amplitude_um": 1},
                     {"time_s": 0.05, "amplitude_um": 1}, {"time_s": 0.06, "amplitude_um": 1}, {"time_s": 0.07, "amplitude_um": 1},
                     {"time_s": 0.08, "amplitude_um": 1}]})",
                     ""),
       "/reference/amplitude_steps: must be an array of at most 8 steps {\"time_s\", \"amplitude_um\"} (got 9)"},
      {"unsorted times",
       scenario_text(ok_plant, sine + R"([{"time_s": 0.2, "amplitude_um": 1}, {"time_s": 0.1, "amplitude_um": 2}]})", ""),
       "/reference/amplitude_steps/1/time_s: must be later than the step before it (0.2 s)"},
      {"equal times",
       scenario_text(ok_plant, sine + R"([{"time_s": 0.2, "amplitude_um": 1}, {"time_s": 0.2, "amplitude_um": 2}]})", ""),
       "/reference/amplitude_steps/1/time_s: must be later than the step before it"},
      {"negative time", scenario_text(ok_plant, sine + R"([{"time_s": -1, "amplitude_um": 1}]})", ""),
       "/reference/amplitude_steps/0/time_s: must be a finite number ≥ 0 (got -1)"},
      {"negative amplitude", scenario_text(ok_plant, sine + R"([{"time_s": 0.1, "amplitude_um": -1}]})", ""),
       "/reference/amplitude_steps/0/amplitude_um: must be a finite number ≥ 0 (got -1)"},
      {"a step after the run", scenario_text(ok_plant, sine + R"([{"time_s": 0.5, "amplitude_um": 1}]})", ""),
       "/reference/amplitude_steps/0/time_s: 0.5 s is not before the end of the run (duration_s = 0.5 s)"},
      {"a sine step with a scale", scenario_text(ok_plant, sine + R"([{"time_s": 0.1, "scale": 2}]})", ""),
       "/reference/amplitude_steps/0: missing required key \"amplitude_um\""},
      {"a two_sine step with an amplitude", scenario_text(ok_plant, two + R"([{"time_s": 0.1, "amplitude_um": 2}]})", ""),
       "/reference/amplitude_steps/0: missing required key \"scale\""},
      {"a step with an unknown key", scenario_text(ok_plant, two + R"([{"time_s": 0.1, "scale": 2, "phase": 1}]})", ""),
       "/reference/amplitude_steps/0/phase: unknown key; expected one of time_s, scale"},
      {"steps on a chirp",
       scenario_text(ok_plant, R"({"type": "chirp", "amplitude_um": 1, "f0_hz": 1, "f1_hz": 10, "amplitude_steps": []})", ""),
       "/reference/amplitude_steps: unknown key"},
      {"sliding_sector decrease > 1", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "decrease": 1.5})")),
       "/controller/decrease: must be in (0, 1] (got 1.5)"},
      {"sliding_sector decrease 0", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "decrease": 0})")),
       "/controller/decrease: must be a finite number > 0 (got 0)"},
      {"sliding_sector error_weight", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "error_weight": -1})")),
       "/controller/error_weight: must be a finite number > 0"},
      {"sliding_sector lambda", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "lambda": 0})")),
       "/controller/lambda: must be a finite number > 0"},
      {"sliding_sector integration", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "integration": "euler"})")),
       "/controller/integration: \"euler\" is not one of trapezoid, rectangle"},
      {"sliding_sector pole", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "observer_poles_s": [1]})")),
       "/controller/observer_poles_s/0: an observer pole must be < 0"},
      {"sliding_sector unknown key", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "sliding_sector", "gain": 1})")),
       "/controller/gain: unknown key; expected one of type, lambda, observer_poles_s, model, error_weight, decrease, integration"},
      {"mrac gain 2", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "gain": 2})")),
       "/controller/gain: must be in [0, 2) (got 2)"},
      {"mrac unstable model", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "model_a": [-1.5, 0.4]})")),
       "/controller/model_a: Am = 1 + a1 q^-1 + a2 q^-2 must be stable"},
      {"mrac model of 3", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "model_a": [0, 0, 0]})")),
       "/controller/model_a: must hold 2 to 2 numbers (got 3)"},
      {"mrac delay 0", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "delay": 0})")),
       "/controller/delay: must be an integer in [1, 8] (got 0)"},
      {"mrac delay word", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "delay": "loop"})")),
       "/controller/delay: must be \"auto\" or an integer in [1, 8]"},
      {"mrac theta0 short", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "theta0": [5, 0, 0, 0, 1]})")),
       "/controller/theta0: must hold 6 to 6 numbers (got 5)"},
      {"mrac theta0 outside the box", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "theta0": [5, 0, 0, 0, 4, 0]})")),
       "/controller/theta0/4: must lie in [theta_min, theta_max] = [-3, 3] (got 4)"},
      {"mrac box upside down",
       scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "theta_max": [20, 20, 20, 20, -4, 3]})")),
       "/controller/theta_max/4: must be ≥ theta_min[4] (-3)"},
      {"mrac r0 box holds 0",
       scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "theta_min": [-1, -20, -20, -20, -3, -3]})")),
       "/controller/theta_min/0: [theta_min[0], theta_max[0]] = [-1, 20] must exclude 0"},
      {"mrac weight 0", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "weights": [1, 1, 1, 0, 1, 1]})")),
       "/controller/weights/3: must be a finite number > 0 (got 0)"},
      {"mrac normalisation", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "normalisation": 0})")),
       "/controller/normalisation: must be a finite number > 0"},
      {"mrac dead zone", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "dead_zone_um": -0.1})")),
       "/controller/dead_zone_um: must be a finite number ≥ 0"},
      {"mrac leakage 1", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "leakage": 1})")),
       "/controller/leakage: must be in [0, 1) (got 1)"},
      {"mrac observer key", scenario_text(ok_plant, ok_ref, ctl(R"({"type": "mrac", "observer_poles_s": [-5]})")),
       "/controller/observer_poles_s: unknown key; expected one of type, delay, model_a, theta0"},
  };
  for (const auto& c : cases) {
    INFO(c.what << "\n" << c.text);
    const auto s = parse_scenario(c.text, "case.json");
    REQUIRE_FALSE(s.ok());
    INFO("message: " << s.error().message);
    CHECK(s.error().message.find(c.fragment) != std::string::npos);
  }
  // A value JSON text cannot hold (the commissioning tools hand the parser objects built in
  // code): a non-finite step is refused with its pointer too.
  nlohmann::json ref = {{"type", "sine"}, {"amplitude_um", 1}, {"frequency_hz", 5}};
  for (const double bad : {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    ref["amplitude_steps"] = {{{"time_s", 0.1}, {"amplitude_um", bad}}};
    try {
      (void)detail::parse_reference(ref, 4000);
      FAIL("a non-finite amplitude was accepted");
    } catch (const detail::SpecError& e) {
      CHECK(e.message.find("/reference/amplitude_steps/0/amplitude_um: must be a finite number ≥ 0") != std::string::npos);
    }
    ref["amplitude_steps"] = {{{"time_s", bad}, {"amplitude_um", 1}}};
    try {
      (void)detail::parse_reference(ref, 4000);
      FAIL("a non-finite time was accepted");
    } catch (const detail::SpecError& e) {
      CHECK(e.message.find("/reference/amplitude_steps/0/time_s: must be a finite number ≥ 0") != std::string::npos);
    }
  }
}

TEST_CASE("scenario: amplitude_steps, sliding_sector and mrac read their keys; absent keys get the documented defaults") {
  const auto d = parse_scenario(scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "sliding_sector"})"));
  REQUIRE(d.ok());
  CHECK(d->reference.amplitude_steps.empty());
  CHECK(d->controller.lambda == 10000);  // SlidingSectorParams' default
  CHECK(d->controller.error_weight == 1);
  CHECK(d->controller.decrease == 0.5);
  CHECK_FALSE(d->controller.rectangle);
  CHECK(d->controller.observer_poles_s == std::vector<double>{-5, -5});
  CHECK(d->controller.model.from_plant);
  const auto m = parse_scenario(scenario_text(ok_plant, ok_ref, R"(, "controller": {"type": "mrac"})"));
  REQUIRE(m.ok());
  CHECK_FALSE(m->controller.mrac_delay.has_value());
  CHECK(m->controller.model_a == std::array<double, 2>{0, 0});
  CHECK(m->controller.theta0 == std::vector<double>{5, 0, 0, 0, 1, 0});
  CHECK(m->controller.theta_min == std::vector<double>{2, -20, -20, -20, -3, -3});
  CHECK(m->controller.theta_max == std::vector<double>{20, 20, 20, 20, 3, 3});
  CHECK(m->controller.weights == std::vector<double>{0.25, 0.25, 0.25, 0.25, 0.0025, 0.0025});
  CHECK(m->controller.adaptation_gain == 1);
  CHECK(m->controller.normalisation == 1);
  CHECK(m->controller.dead_zone_um == 0.05);
  CHECK(m->controller.leakage == 0);

  const auto s = parse_scenario(scenario_text(
      ok_plant,
      R"({"type": "triangle", "amplitude_um": 20, "frequency_hz": 50,
          "amplitude_steps": [{"time_s": 0, "amplitude_um": 5}, {"time_s": 0.25, "amplitude_um": 0}]})",
      R"(, "controller": {"type": "sliding_sector", "lambda": 300, "error_weight": 2, "decrease": 1,
                          "integration": "rectangle", "observer_poles_s": [-50]})"));
  REQUIRE(s.ok());
  CHECK(s->reference.amplitude_steps == std::vector<std::pair<double, double>>{{0, 5}, {0.25, 0}});
  CHECK(s->controller.lambda == 300);
  CHECK(s->controller.error_weight == 2);
  CHECK(s->controller.decrease == 1);
  CHECK(s->controller.rectangle);
  const auto a = parse_scenario(scenario_text(
      ok_plant,
      R"({"type": "multisine", "frequencies_hz": [50, 150], "amplitudes_um": [2, 1], "amplitude_steps": [{"time_s": 0.1, "scale": 0.5}]})",
      R"(, "controller": {"type": "mrac", "delay": 3, "model_a": [-0.5, 0.06], "theta0": [1, 0, 0, 0, 0, 0],
          "theta_min": [0.5, -1, -1, -1, -1, -1], "theta_max": [2, 1, 1, 1, 1, 1], "weights": [1, 2, 3, 4, 5, 6],
          "gain": 0.5, "normalisation": 2, "dead_zone_um": 0, "leakage": 0.01})"));
  REQUIRE(a.ok());
  CHECK(a->reference.amplitude_steps == std::vector<std::pair<double, double>>{{0.1, 0.5}});
  CHECK(a->controller.mrac_delay == 3);
  CHECK(a->controller.model_a == std::array<double, 2>{-0.5, 0.06});
  CHECK(a->controller.theta0 == std::vector<double>{1, 0, 0, 0, 0, 0});
  CHECK(a->controller.theta_min[0] == 0.5);
  CHECK(a->controller.theta_max[5] == 1);
  CHECK(a->controller.weights[5] == 6);
  CHECK(a->controller.adaptation_gain == 0.5);
  CHECK(a->controller.normalisation == 2);
  CHECK(a->controller.dead_zone_um == 0);
  CHECK(a->controller.leakage == 0.01);
}
