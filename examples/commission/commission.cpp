// magctl-commission: from a rig to a deployed, verified controller file (docs/commissioning.md).
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "magctl/io/controller_file.hpp"

#include "emit_header.hpp"
#include "spec.hpp"
#include "tool.hpp"

namespace {

using namespace magctl::commission;
using magctl::commission::tool::Failure;
namespace t = magctl::commission::tool;

constexpr std::string_view usage =
    "usage: magctl-commission --rig RIG --spec SPEC.json --out DIR [--progress] [--timeout S] [--adaptive]\n"
    "       magctl-commission --emit-header FILE.hpp CONTROLLER.json [--period-hz F0]   (firmware header, docs/firmware.md)\n"
    "  RIG: sim:FILE.json | exec:COMMAND (magctl-rig/1, docs/rig-protocol.md) | dt2823:BASE | comedi:/dev/comediN\n"
    "  SPEC.json: {\"references\": [reference objects as in magctl-sim], \"experiment_budget_s\": 120,\n"
    "              \"u_limit_v\": optional, \"goal_rms_percent\": 1}\n"
    "  writes DIR/controller.json, DIR/report.md, DIR/report.json and every experiment's record (CSV)\n"
    "  --timeout S: the per-reply timeout of an exec: rig (default 10)\n"
    "  --adaptive: the controller re-scales its gains as the actuator's gain drifts (docs/adaptive.md)\n"
    "exit: 0 controller written, 3 the spec is infeasible (the report says what is reachable), 1 rig fault, 2 usage\n";

nlohmann::json model_json(const LinearModel& m) {
  return {{"structure", "arx"}, {"a", m.a}, {"b", m.b}, {"nk", m.nk}, {"intercept", m.intercept},
          {"validation_fit_percent", m.fit_percent}, {"dc_gain", m.dc_gain()}};
}

nlohmann::json report_json(const Commissioning& c, const Spec& spec, double cpu_s) {
  nlohmann::json j;
  j["rig"] = {{"name", c.rig.name}, {"sample_rate_hz", c.rig.sample_rate_hz}, {"u_min", c.rig.u_min},
              {"u_max", c.rig.u_max}, {"u_unit", c.rig.u_unit}, {"y_unit", c.rig.y_unit}};
  j["timing"] = magctl::io::timing_rule;
  j["outcome"] = c.outcome == Commissioning::Outcome::written ? "written" : "infeasible";
  if (!c.infeasible.empty()) j["infeasible"] = c.infeasible;
  j["steps"] = c.log;
  j["rig_time_s"] = c.rig_seconds;
  j["experiment_budget_s"] = spec.experiment_budget_s;
  j["cpu_time_s"] = cpu_s;
  j["noise_floor"] = {{"rest_y", c.noise.rest_y}, {"sigma", c.noise.sigma}, {"failed_samples", c.noise.failed}};
  j["stroke"] = {{"min", c.stroke.span_min}, {"max", c.stroke.span_max}, {"centre", c.stroke.centre},
                 {"loop_width", c.stroke.loop_width}};
  nlohmann::json ids = nlohmann::json::array();
  for (std::size_t i = 0; i < c.identifications.size(); ++i) {
    const auto& id = c.identifications[i];
    nlohmann::json cands = nlohmann::json::array();
    for (const auto& k : id.candidates)
      cands.push_back({{"na", k.na}, {"nb", k.nb}, {"nk", k.nk},
                       {"fit_percent", std::isfinite(k.fit_percent) ? nlohmann::json(k.fit_percent) : nlohmann::json(nullptr)},
                       {"verdict", k.verdict}});
    ids.push_back({{"record", c.excitation[i].name}, {"fir_delay", id.fir_delay}, {"model", model_json(id.model)},
                   {"choice", id.choice}, {"candidates", cands}});
  }
  j["identification"] = ids;
  if (!c.identifications.empty()) j["design_model"] = c.excitation[c.chosen_level].name;
  j["feedback"] = {{"kp", c.feedback.kp}, {"ki", c.feedback.ki}, {"kp_without_memory", c.feedback.kp_alone},
                   {"ki_without_memory", c.feedback.ki_alone}, {"note", c.feedback.note}};
  j["memory"] = {{"designed", c.memory.ok}, {"cutoff_rad", c.memory.cutoff}, {"cutoff_hz", c.memory.cutoff_hz},
                 {"kr", c.memory.gain}, {"lead", c.memory.lead}, {"small_gain_worst", c.memory.worst},
                 {"small_gain_nominal", c.memory.nominal}, {"note", c.memory.note}};
  nlohmann::json ver = nlohmann::json::array();
  for (const auto& v : c.verification)
    ver.push_back({{"record", v.record.name}, {"reference", v.label}, {"kr", v.kr}, {"rig_time_s", v.record.rig_seconds},
                   {"deployed", v.deployed}, {"metrics", t::metrics_json(v.metrics)}});
  j["verification"] = ver;
  return j;
}

std::string report_md(const Commissioning& c, const Spec& spec, double cpu_s) {
  std::string md = "# Commissioning report: " + (c.rig.name.empty() ? std::string("rig") : c.rig.name) + "\n\n";
  const auto f = [](double v) { return magctl::commission::detail::fmt(v); };
  md += "Rig: " + f(c.rig.sample_rate_hz) + " Hz, commands " + f(c.rig.u_min) + " … " + f(c.rig.u_max) + " " + c.rig.u_unit +
        ", measurements in " + c.rig.y_unit + ". Timing rule magctl-timing/1 (docs/timing.md).\n\n";
  md += "Rig time used: **" + f(c.rig_seconds) + " s** of a budget of " + f(spec.experiment_budget_s) + " s; design CPU time " +
        f(cpu_s) + " s.\n\n";
  if (c.outcome == Commissioning::Outcome::infeasible) md += "**Infeasible:** " + c.infeasible + "\n\n";
  md += "## Steps\n\n";
  for (std::size_t i = 0; i < c.log.size(); ++i) md += std::to_string(i + 1) + ". " + c.log[i] + "\n";
  if (!c.identifications.empty()) {
    md += "\n## Identification\n\n| record | na | nb | nk | validation fit % | verdict |\n|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < c.identifications.size(); ++i)
      for (const auto& k : c.identifications[i].candidates)
        md += "| " + c.excitation[i].name + " | " + std::to_string(k.na) + " | " + std::to_string(k.nb) + " | " +
              std::to_string(k.nk) + " | " + (std::isfinite(k.fit_percent) ? f(k.fit_percent) : std::string("–")) + " | " +
              k.verdict + " |\n";
  }
  if (!c.verification.empty()) {
    md += "\n## Verification on the rig\n\n| record | reference | kr | from 0.1 s RMS % | steady RMS % | steady max % | guard | "
          "the written design |\n|---|---|---|---|---|---|---|---|\n";
    for (const auto& v : c.verification)
      md += "| " + v.record.name + " | " + v.label + " | " + f(v.kr) + " | " + f(v.metrics.from_start.rms_percent) + " | " +
            f(v.metrics.steady.rms_percent) + " | " + f(v.metrics.steady.max_percent) + " | " +
            (v.metrics.guard_tripped ? "tripped" : "quiet") + " | " + (v.deployed ? "yes" : "no (tried)") + " |\n";
  }
  md += "\nRecords: the CSV files beside this report, rows as docs/timing.md states them.\n";
  return md;
}

magctl::io::ControllerFile controller_file(const Commissioning& c, const Spec& spec, bool adaptive) {
  magctl::io::ControllerFile f = controller_file_of(c);
  if (adaptive && c.params.memory) f.adaptation = default_adaptation(c, spec);
  nlohmann::json prov;
  prov["tool"] = "magctl-commission";
  prov["rig"] = c.rig.name;
  prov["rig_time_s"] = c.rig_seconds;
  prov["budget_s"] = spec.experiment_budget_s;
  prov["model"] = model_json(c.identifications[c.chosen_level].model);
  prov["noise_sigma"] = c.noise.sigma;
  prov["stroke"] = {c.stroke.span_min, c.stroke.span_max};
  prov["margins"] = {{"memory_small_gain_worst", c.memory.worst}, {"memory_small_gain_nominal", c.memory.nominal},
                     {"feedback_modulus_margin_min", 0.5}, {"checked_at", c.memory.note}};
  nlohmann::json ver = nlohmann::json::array();
  for (const auto& v : c.verification)
    if (v.deployed)
      ver.push_back({{"reference", v.label}, {"steady_rms_percent", v.metrics.steady.rms_percent},
                   {"guard_tripped", v.metrics.guard_tripped}});
  prov["verification"] = ver;
  f.provenance = prov;
  return f;
}

int run(int argc, char** argv) {
  if (argc >= 2 && std::string_view(argv[1]) == "--emit-header") return magctl::commission::emit::run_emit_header(argc, argv);
  std::string rig_spec, spec_path, out_dir;
  bool progress = false, adaptive = false;
  double timeout = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    const auto value = [&](std::string& v) {
      if (i + 1 >= argc) return false;
      v = argv[++i];
      return true;
    };
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      return std::cout.flush() ? 0 : 1;
    }
    if (a == "--progress") {
      progress = true;
    } else if (a == "--adaptive") {
      adaptive = true;
    } else if (a == "--rig" || a == "--spec" || a == "--out" || a == "--timeout") {
      std::string v;
      if (!value(v)) {
        std::cerr << "magctl-commission: " << a << " needs a value\n" << usage;
        return t::exit_usage;
      }
      if (a == "--rig") rig_spec = v;
      else if (a == "--spec") spec_path = v;
      else if (a == "--out") out_dir = v;
      else {
        char* end = nullptr;
        timeout = std::strtod(v.c_str(), &end);
        if (end == v.c_str() || *end != '\0' || !std::isfinite(timeout) || !(timeout > 0) || timeout > 3600) {
          std::cerr << "magctl-commission: --timeout " << v << ": must be a number of seconds in (0, 3600]\n";
          return t::exit_usage;
        }
      }
    } else {
      std::cerr << "magctl-commission: unknown argument " << a << "\n" << usage;
      return t::exit_usage;
    }
  }
  if (rig_spec.empty() || spec_path.empty() || out_dir.empty()) {
    std::cerr << "magctl-commission: --rig, --spec and --out are required\n" << usage;
    return t::exit_usage;
  }
  std::string text;
  if (auto e = t::read_file(spec_path, text)) {
    std::cerr << "magctl-commission: --spec: " << *e << "\n";
    return t::exit_usage;
  }
  Failure fail;
  auto shape = t::parse_spec_file(text, spec_path, fail);
  if (!shape) {
    std::cerr << "magctl-commission: " << fail.message << "\n";
    return fail.status;
  }
  struct stat st {};
  if (::stat(out_dir.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode)) {
      std::cerr << "magctl-commission: --out " << out_dir << ": exists and is not a directory\n";
      return t::exit_usage;
    }
  } else if (::mkdir(out_dir.c_str(), 0777) != 0) {
    std::cerr << "magctl-commission: --out " << out_dir << ": cannot create the directory: " << std::strerror(errno) << "\n";
    return t::exit_usage;
  }
  auto rig = t::open_rig(rig_spec, timeout, fail);
  if (!rig) {
    std::cerr << "magctl-commission: " << fail.message << "\n";
    return fail.status;
  }
  Spec spec;
  spec.experiment_budget_s = shape->budget;
  spec.u_limit = shape->u_limit;
  spec.goal_rms_percent = shape->goal;
  for (std::size_t i = 0; i < shape->references.size(); ++i) {
    auto r = t::make_reference(shape->references[i], rig->info().sample_rate_hz, "/references/" + std::to_string(i), spec_path, fail);
    if (!r) {
      std::cerr << "magctl-commission: " << fail.message << "\n";
      return fail.status;
    }
    spec.references.push_back(std::move(*r));
  }
  const std::clock_t cpu0 = std::clock();
  auto result = commission(*rig, spec, [&](const std::string& s) {
    if (progress) std::cerr << "magctl-commission: " << s << "\n";
  });
  const double cpu_s = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
  if (!result) {
    std::cerr << "magctl-commission: " << result.error().what() << "\n";
    return rig->faulted() ? t::exit_rig_fault : t::exit_rig_fault;
  }
  const Commissioning& c = *result;
  const auto write = [&](const std::string& name, const std::string& content) {
    if (auto e = magctl::tools::write_output_file(out_dir + "/" + name, content)) {
      std::cerr << "magctl-commission: " << *e << "\n";
      return false;
    }
    return true;
  };
  bool ok = true;
  std::vector<const Record*> records = {&c.noise.record, &c.stroke.record};
  for (const auto& r : c.excitation) records.push_back(&r);
  for (const auto& v : c.verification) records.push_back(&v.record);
  for (const Record* r : records)
    if (r->size() > 0) ok &= write(r->name + ".csv", t::record_csv(*r));
  ok &= write("report.json", report_json(c, spec, cpu_s).dump(2) + "\n");
  ok &= write("report.md", report_md(c, spec, cpu_s));
  if (c.outcome == Commissioning::Outcome::infeasible) {
    std::cerr << "magctl-commission: infeasible: " << c.infeasible << "\n";
    return ok ? t::exit_infeasible : 1;
  }
  ok &= write("controller.json", magctl::io::to_json(controller_file(c, spec, adaptive)).dump(2) + "\n");
  if (!ok) return 1;
  std::cout << "magctl-commission: wrote " << out_dir << "/controller.json (rig time " << magctl::commission::detail::fmt(c.rig_seconds)
            << " s)\n";
  for (const auto& v : c.verification)
    if (v.deployed)
      std::cout << "  " << v.label << ": steady RMS " << magctl::commission::detail::fmt(v.metrics.steady.rms_percent) << " %\n";
  return magctl::tools::flush_ok(std::cout) ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) { return run(argc, argv); }
