// The demo's commissioning section (commissioned.hpp).
#include "commissioned.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "magctl/commission/procedure.hpp"
#include "magctl/io/controller_file.hpp"
#include "magctl/sim/thermal_actuator.hpp"

#include "../commission/sim_rig.hpp"
#include "../commission/tool.hpp"

namespace demo {

namespace {

// The demo's actuator as a rig: the Jiles-Atherton preset at 4 kHz, 0.02 um sensor noise, 16-bit
// converters, one sample of computation delay, +-4 V (examples/commission/rigs/terfenol.json).
constexpr const char* rig_text = R"({
  "name": "terfenol-ja-4k",
  "sample_rate_hz": 4000,
  "plant": {"type": "jiles_atherton"},
  "noise": {"std_um": 0.02, "seed": 1},
  "quantisation": {"adc_bits": 16, "dac_bits": 16, "full_scale_v": 10, "sensor_um_per_v": 217.8},
  "delay_samples": 1,
  "saturation_v": 4
})";

/// The demo's rig and a spec of `refs` (magctl-sim reference objects); the reason on failure.
magctl::Result<std::unique_ptr<magctl::commission::SimRig>> rig_and_spec(magctl::commission::Spec& spec,
                                                                         const std::vector<nlohmann::json>& refs) {
  namespace t = magctl::commission::tool;
  auto rig = magctl::commission::SimRig::from_text(rig_text, "terfenol rig");
  if (!rig) return rig.error();
  t::Failure f;
  for (const auto& j : refs) {
    auto r = t::make_reference(j, (*rig)->info().sample_rate_hz, "", "demo", f);
    if (!r) return magctl::make_error(magctl::ErrorCode::invalid_argument, f.message.c_str());
    spec.references.push_back(std::move(*r));
  }
  return rig;
}

}  // namespace

int run_commissioning(const std::string& out_dir) {
  using namespace magctl::commission;
  namespace t = magctl::commission::tool;
  const auto fail = [](const std::string& what) {
    std::fprintf(stderr, "magctl-demo: commissioning: %s\n", what.c_str());
    return 1;
  };
  Spec spec;
  std::vector<nlohmann::json> refs;
  for (double a : {15.0, 20.0, 30.0}) refs.push_back({{"type", "sine"}, {"amplitude_um", a}, {"frequency_hz", 50}});
  auto rig = rig_and_spec(spec, refs);
  if (!rig) return fail(std::string(rig.error().what()));
  const double fs = (*rig)->info().sample_rate_hz;
  std::fflush(stdout);
  std::fprintf(stderr, "0. commissioning the simulated Terfenol-D actuator (magctl-commission's procedure)\n");
  auto c = commission(**rig, spec);
  if (!c) return fail(std::string(c.error().what()));
  if (c->outcome == Commissioning::Outcome::infeasible) {
    std::printf("== 0. Commissioning: infeasible: %s\n\n", c->infeasible.c_str());
    return 0;
  }
  const auto& m = c->identifications[c->chosen_level].model;
  std::printf("== 0. Commissioned as any actuator would be (docs/commissioning.md): %.1f s of rig time\n", c->rig_seconds);
  std::printf("  stroke %.1f ... %.1f um over +-4 V, noise %.3f um; model ARX na %zu nb %zu nk %d (fit %.1f %%)\n",
              c->stroke.span_min, c->stroke.span_max, c->noise.sigma, m.a.size() - 1, m.b.size(), m.nk, m.fit_percent);
  std::printf("  %s\n  %s\n", c->feedback.note.c_str(), c->memory.note.c_str());
  // The written controller, on a fresh rig, 3 s per amplitude.
  const magctl::io::ControllerFile file = controller_file_of(*c);
  std::filesystem::create_directories(std::filesystem::path(out_dir) / "commissioning");
  if (auto e = magctl::tools::write_output_file(out_dir + "/commissioning/controller.json",
                                                magctl::io::to_json(file).dump(2) + "\n"))
    return fail(*e);
  std::printf("  %-34s %10s %10s %10s %10s\n", "tracking 50 Hz, 3 s (written file)", "RMS0.1[%]", "max0.1[%]", "RMS1s[%]", "max1s[%]");
  for (auto& ref : spec.references) {
    auto fresh = SimRig::from_text(rig_text, "terfenol rig");
    if (!fresh) return fail(std::string(fresh.error().what()));
    auto params = magctl::io::controller_params_for<DeployedController::max_period, DeployedController::max_filter,
                                                    DeployedController::q_half>(file, ref.signal.fundamental_hz);
    if (!params) return fail(std::string(params.error().what()));
    auto made = DeployedController::make_unique(*params);
    if (!made) return fail(std::string(made.error().what()));
    auto& ctl = *made;
    Session s(**fresh);
    auto rec = run_closed_loop(s, "track", *ctl, ref.signal, static_cast<std::int64_t>(3 * fs));
    if (!rec) return fail(std::string(rec.error().what()));
    const auto mt = run_metrics(*rec);
    std::printf("  %-34s %10.3f %10.3f %10.3f %10.3f\n", ref.signal.label.c_str(), mt.from_start.rms_percent,
                mt.from_start.max_percent, mt.steady.rms_percent, mt.steady.max_percent);
    if (auto e = magctl::tools::write_output_file(
            out_dir + "/commissioning/track_" + std::to_string(static_cast<int>(ref.max)) + "um.csv", t::record_csv(*rec)))
      return fail(*e);
  }
  std::printf("\n");
  return 0;
}

int run_warming(const std::string& out_dir) {
  using namespace magctl::commission;
  namespace t = magctl::commission::tool;
  const auto fail = [](const std::string& what) {
    std::fprintf(stderr, "magctl-demo: warming: %s\n", what.c_str());
    return 1;
  };
  // Commissioned cold for 20 um at 50 Hz about 10 um (room for the rod's expansion), then run
  // for 60 s on the same actuator with its thermal state (heat capacity 20 J/K: docs/adaptive.md).
  Spec spec;
  auto rig = rig_and_spec(spec, {{{"type", "sine"}, {"amplitude_um", 20}, {"frequency_hz", 50}, {"offset_um", 10}}});
  if (!rig) return fail(std::string(rig.error().what()));
  const double fs = (*rig)->info().sample_rate_hz;
  std::fflush(stdout);
  std::fprintf(stderr, "0b. commissioning for 20 um about 10 um, then 60 s on the actuator warming up\n");
  auto c = commission(**rig, spec);
  if (!c) return fail(std::string(c.error().what()));
  if (c->outcome == Commissioning::Outcome::infeasible || !c->params.memory) return fail("no memory was designed");
  magctl::io::ControllerFile fixed = controller_file_of(*c), adaptive = fixed;
  adaptive.adaptation = default_adaptation(*c, spec);
  auto doc = nlohmann::json::parse(rig_text);
  doc["plant"] = {{"type", "jiles_atherton"}, {"thermal", {{"heat_capacity", 20}}}};
  const std::string warm_text = doc.dump();
  std::printf("== 0b. The actuator warming up (docs/adaptive.md): 60 s, 20 um at 50 Hz about 10 um\n");
  std::printf("  %-28s %14s %12s %14s %12s\n", "controller file", "worst 1 s [%]", "last 1 s [%]", "rod warmed [K]",
              "gain scale");
  std::filesystem::create_directories(std::filesystem::path(out_dir) / "warming");
  for (const auto* file : {&fixed, &adaptive}) {
    auto warm = SimRig::from_text(warm_text, "warming rig");
    if (!warm) return fail(std::string(warm.error().what()));
    auto params = magctl::io::controller_params_for<DeployedController::max_period, DeployedController::max_filter,
                                                    DeployedController::q_half>(*file, spec.references[0].signal.fundamental_hz);
    if (!params) return fail(std::string(params.error().what()));
    Session s(**warm);
    const auto samples = static_cast<std::int64_t>(60 * fs);
    magctl::Result<Record> rec = magctl::make_error(magctl::ErrorCode::invalid_argument, "not run");
    double scale = 1;
    if (file->adaptation) {
      auto ap = magctl::io::adaptation_params_for<8, 16>(*file->adaptation);
      if (!ap) return fail(std::string(ap.error().what()));
      auto made = magctl::io::HostAdaptiveController::make_unique(*params, *ap);
      if (!made) return fail(std::string(made.error().what()));
      rec = run_closed_loop(s, "warming", **made, spec.references[0].signal, samples);
      scale = (*made)->state().scale;
    } else {
      auto made = DeployedController::make_unique(*params);
      if (!made) return fail(std::string(made.error().what()));
      rec = run_closed_loop(s, "warming", **made, spec.references[0].signal, samples);
    }
    if (!rec) return fail(std::string(rec.error().what()));
    double worst = 0;
    for (double t0 = 3; t0 + 1 <= 60 + 1e-9; t0 += 1) worst = std::max(worst, window_metrics(*rec, t0, t0 + 1).rms_percent);
    // The rod's temperature from the commands applied, by the plant's own heat equation
    // (sim/thermal_actuator.hpp's defaults, C_th = 20 J/K): θ' = (P R_th − (θ − T_a)) / τ.
    const magctl::sim::ThermalParams<double> th{};
    const double tau = th.thermal_resistance * 20, decay = std::exp(-1 / (fs * tau));
    double rise = 0;
    for (double u : rec->u) {
      const double power = th.coil_resistance * (th.current_per_volt * u) * (th.current_per_volt * u);
      rise = rise * decay + power * th.thermal_resistance * (1 - decay);
    }
    const char* name = file->adaptation ? "commissioned, --adaptive" : "commissioned (fixed)";
    std::printf("  %-28s %14.3f %12.3f %14.1f %12.3f\n", name, worst, window_metrics(*rec, 59, 60).rms_percent, rise, scale);
    if (auto e = magctl::tools::write_output_file(out_dir + "/warming/" + (file->adaptation ? "adaptive" : "fixed") + ".csv",
                                                  t::record_csv(*rec)))
      return fail(*e);
  }
  std::printf("  (the memory follows the drift; adaptation matters when the gain leaves the checked range)\n\n");
  return 0;
}

}  // namespace demo
