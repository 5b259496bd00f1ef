// magctl-track: runs a controller file on any rig and prints the tracking metrics.
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <string>
#include <string_view>

#include "magctl/io/controller_file.hpp"

#include "tool.hpp"

namespace {

using namespace magctl::commission;
using magctl::commission::tool::Failure;
namespace t = magctl::commission::tool;

constexpr std::string_view usage =
    "usage: magctl-track --rig RIG --controller FILE --reference REF.json --duration S [--trace T.csv] [--json] [--timeout S]\n"
    "  RIG: sim:FILE.json | exec:COMMAND (magctl-rig/1) | dt2823:BASE | comedi:/dev/comediN\n"
    "  FILE: a controller file (docs/controller-file.md); REF.json: one magctl-sim reference object\n"
    "  prints RMS and max error (from 0.1 s, and the last 1 s) in percent of the reference's amplitude;\n"
    "  --trace: the run as CSV (k,t,r,u,y,faults; rows as docs/timing.md states them)\n"
    "exit: 0 ran, 1 rig fault (0 commanded, the error names the sample), 2 usage\n";

int run(int argc, char** argv) {
  std::string rig_spec, controller_path, reference_path, trace_path, duration_text;
  bool json = false;
  double timeout = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      return std::cout.flush() ? 0 : 1;
    }
    if (a == "--json") {
      json = true;
      continue;
    }
    std::string* target = a == "--rig" ? &rig_spec
                          : a == "--controller" ? &controller_path
                          : a == "--reference" ? &reference_path
                          : a == "--trace" ? &trace_path
                          : a == "--duration" ? &duration_text
                          : nullptr;
    std::string timeout_text;
    if (a == "--timeout") target = &timeout_text;
    if (target == nullptr) {
      std::cerr << "magctl-track: unknown argument " << a << "\n" << usage;
      return t::exit_usage;
    }
    if (i + 1 >= argc) {
      std::cerr << "magctl-track: " << a << " needs a value\n" << usage;
      return t::exit_usage;
    }
    *target = argv[++i];
    if (a == "--timeout") {
      char* end = nullptr;
      timeout = std::strtod(timeout_text.c_str(), &end);
      if (end == timeout_text.c_str() || *end != '\0' || !std::isfinite(timeout) || !(timeout > 0) || timeout > 3600) {
        std::cerr << "magctl-track: --timeout " << timeout_text << ": must be a number of seconds in (0, 3600]\n";
        return t::exit_usage;
      }
    }
  }
  if (rig_spec.empty() || controller_path.empty() || reference_path.empty() || duration_text.empty()) {
    std::cerr << "magctl-track: --rig, --controller, --reference and --duration are required\n" << usage;
    return t::exit_usage;
  }
  char* end = nullptr;
  const double duration = std::strtod(duration_text.c_str(), &end);
  if (end == duration_text.c_str() || *end != '\0' || !std::isfinite(duration) || !(duration > 0) || duration > 1e6) {
    std::cerr << "magctl-track: --duration " << duration_text << ": must be a number of seconds in (0, 1e6]\n";
    return t::exit_usage;
  }
  if (!trace_path.empty()) {
    const magctl::tools::NamedPath ins[] = {{"--controller", controller_path}, {"--reference", reference_path}};
    const magctl::tools::NamedPath outs[] = {{"--trace", trace_path}};
    if (auto e = magctl::tools::check_distinct_paths(ins, outs)) {
      std::cerr << "magctl-track: " << *e << "\n";
      return t::exit_usage;
    }
  }
  std::string ctext, rtext;
  if (auto e = t::read_file(controller_path, ctext)) {
    std::cerr << "magctl-track: --controller: " << *e << "\n";
    return t::exit_usage;
  }
  if (auto e = t::read_file(reference_path, rtext)) {
    std::cerr << "magctl-track: --reference: " << *e << "\n";
    return t::exit_usage;
  }
  auto file = magctl::io::load_controller_file(ctext, controller_path);
  if (!file) {
    std::cerr << "magctl-track: " << file.error().what() << "\n";
    return t::exit_usage;
  }
  const auto rdoc = nlohmann::json::parse(rtext, nullptr, false);
  if (rdoc.is_discarded()) {
    std::cerr << "magctl-track: " << reference_path << ": not valid JSON\n";
    return t::exit_usage;
  }
  Failure fail;
  auto rig = t::open_rig(rig_spec, timeout, fail);
  if (!rig) {
    std::cerr << "magctl-track: " << fail.message << "\n";
    return fail.status;
  }
  const double fs = rig->info().sample_rate_hz;
  if (std::abs(fs - file->sample_rate_hz) > 1e-9 * fs) {
    std::cerr << "magctl-track: the controller was made for " << file->sample_rate_hz << " Hz, the rig runs at " << fs
              << " Hz\n";
    return t::exit_usage;
  }
  auto ref = t::make_reference(rdoc, fs, "", reference_path, fail);
  if (!ref) {
    std::cerr << "magctl-track: " << fail.message << "\n";
    return fail.status;
  }
  auto params = magctl::io::controller_params_for<DeployedController::max_period, DeployedController::max_filter,
                                                  DeployedController::q_half>(*file, ref->signal.fundamental_hz);
  if (!params) {
    std::cerr << "magctl-track: " << controller_path << ": " << params.error().what() << "\n";
    return t::exit_usage;
  }
  Session session(*rig);
  const auto samples = static_cast<std::int64_t>(std::llround(duration * fs));
  magctl::Result<Record> rec = magctl::make_error(magctl::ErrorCode::invalid_argument, "no run");
  nlohmann::json adaptive_json = nullptr;
  if (file->adaptation) {
    auto ap = magctl::io::adaptation_params_for<8, 16>(*file->adaptation);
    auto made = ap ? magctl::io::HostAdaptiveController::make_unique(*params, *ap)
                   : magctl::Result<std::unique_ptr<magctl::io::HostAdaptiveController>>(ap.error());
    if (!made) {
      std::cerr << "magctl-track: " << controller_path << ": " << made.error().what() << "\n";
      return t::exit_usage;
    }
    rec = run_closed_loop(session, "track", **made, ref->signal, std::max<std::int64_t>(samples, 1));
    const auto& st = (*made)->state();
    adaptive_json = {{"gain_scale", st.scale}, {"gain_ratio", st.rho0 != 0 ? nlohmann::json(st.rho / st.rho0) : nlohmann::json(nullptr)},
                     {"rescalings", st.rescalings}, {"implausible", st.implausible}};
  } else {
    auto made = DeployedController::make_unique(*params);
    if (!made) {
      std::cerr << "magctl-track: " << controller_path << ": " << made.error().what() << "\n";
      return t::exit_usage;
    }
    rec = run_closed_loop(session, "track", **made, ref->signal, std::max<std::int64_t>(samples, 1));
  }
  if (!rec) {
    std::cerr << "magctl-track: " << rec.error().what() << "\n";
    return t::exit_rig_fault;
  }
  const RunMetrics m = run_metrics(*rec);
  if (!trace_path.empty())
    if (auto e = magctl::tools::write_output_file(trace_path, t::record_csv(*rec))) {
      std::cerr << "magctl-track: " << *e << "\n";
      return 1;
    }
  if (json) {
    nlohmann::json j = t::metrics_json(m);
    j["reference"] = ref->signal.label;
    j["memory"] = params->memory;
    j["period_samples"] = params->memory ? nlohmann::json(params->period) : nlohmann::json(nullptr);
    j["duration_s"] = static_cast<double>(rec->size()) / fs;
    j["rig"] = rig->info().name;
    j["adaptation"] = adaptive_json;
    // Every whole second's RMS, % of the amplitude (a drifting actuator's figure is per window).
    nlohmann::json per = nlohmann::json::array();
    const double total = static_cast<double>(rec->size()) / fs;
    for (double t0 = 0; t0 + 1 <= total + 1e-9; t0 += 1) per.push_back(window_metrics(*rec, t0, t0 + 1).rms_percent);
    j["per_second_rms_percent"] = per;
    std::cout << j.dump(2) << "\n";
  } else {
    const auto f = [](double v) { return magctl::commission::detail::fmt(v); };
    std::cout << "magctl-track: " << ref->signal.label << " on " << rig->info().name << ", " << f(duration) << " s at " << f(fs)
              << " Hz, memory " << (params->memory ? "on (period " + f(params->period) + " samples)" : std::string("off"))
              << "\n";
    std::cout << "window        RMS[" << rig->info().y_unit << "]   RMS[%]   max[%]\n";
    std::cout << "from 0.1 s    " << f(m.from_start.rms) << "   " << f(m.from_start.rms_percent) << "   "
              << f(m.from_start.max_percent) << "\n";
    std::cout << "last 1 s      " << f(m.steady.rms) << "   " << f(m.steady.rms_percent) << "   " << f(m.steady.max_percent)
              << "\n";
    if (m.guard_tripped) std::cout << "the memory's guard tripped: the memory was frozen and decayed\n";
    if (!adaptive_json.is_null())
      std::cout << "adaptation: gain scale " << f(adaptive_json["gain_scale"].get<double>()) << " after "
                << adaptive_json["rescalings"].get<std::int64_t>() << " re-scalings"
                << (adaptive_json["implausible"].get<bool>() ? "; the estimate is implausible: the last good scale is kept" : "")
                << "\n";
    if (m.saturated > 0) std::cout << m.saturated << " samples at the command limits\n";
  }
  return magctl::tools::flush_ok(std::cout) ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) { return run(argc, argv); }
