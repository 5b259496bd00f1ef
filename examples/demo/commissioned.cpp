// The demo's commissioning section (commissioned.hpp).
#include "commissioned.hpp"

#include <cstdio>
#include <filesystem>
#include <memory>

#include "magctl/commission/procedure.hpp"
#include "magctl/io/controller_file.hpp"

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

}  // namespace

int run_commissioning(const std::string& out_dir) {
  using namespace magctl::commission;
  namespace t = magctl::commission::tool;
  const auto fail = [](const std::string& what) {
    std::fprintf(stderr, "magctl-demo: commissioning: %s\n", what.c_str());
    return 1;
  };
  auto rig = SimRig::from_text(rig_text, "terfenol rig");
  if (!rig) return fail(std::string(rig.error().what()));
  const double fs = (*rig)->info().sample_rate_hz;
  Spec spec;
  t::Failure f;
  for (double a : {15.0, 20.0, 30.0}) {
    auto r = t::make_reference({{"type", "sine"}, {"amplitude_um", a}, {"frequency_hz", 50}}, fs, "", "demo", f);
    if (!r) return fail(f.message);
    spec.references.push_back(std::move(*r));
  }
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
  magctl::io::ControllerFile file;
  const auto& p = c->params;
  file.sample_rate_hz = fs;
  file.u_min = p.u_min;
  file.u_max = p.u_max;
  file.u_bias = p.u_bias;
  file.y_min = p.y_min;
  file.y_max = p.y_max;
  file.kp = p.kp;
  file.ki = p.ki;
  file.kp_alone = c->feedback.kp_alone;
  file.ki_alone = c->feedback.ki_alone;
  file.memory = p.memory;
  file.lead = p.lead;
  file.filter.assign(p.filter.begin(), p.filter.begin() + p.filter_taps);
  file.q.assign(p.q.begin(), p.q.end());
  file.memory_limit = p.memory_limit;
  file.guard_floor = p.guard_floor;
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

}  // namespace demo
