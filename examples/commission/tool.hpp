#pragma once
/// \file examples/commission/tool.hpp
/// What magctl-commission and magctl-track share: opening a rig from its spelling (`sim:FILE`,
/// `exec:COMMAND`, `dt2823:BASE`, `comedi:DEV`), reading references (one magctl-sim reference
/// object, docs/scenarios.md) and the commissioning spec, records as CSV in the columns of
/// docs/timing.md, and the metrics as text and JSON.
#include <cmath>
#include <cstdint>
#include <fstream>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/commission/experiments.hpp"
#include "magctl/commission/procedure.hpp"
#include "magctl/commission/rig.hpp"

#include "../common/output_file.hpp"
#include "../rig/exec_rig.hpp"
#include "hardware_rigs.hpp"
#include "sim_rig.hpp"

namespace magctl::commission::tool {

enum Exit : int { exit_ok = 0, exit_rig_fault = 1, exit_usage = 2, exit_infeasible = 3 };

/// A failure the tool reports and exits with.
struct Failure {
  int status = exit_usage;
  std::string message;
};

[[nodiscard]] inline std::optional<std::string> read_file(const std::string& path, std::string& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "cannot open " + path;
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return "cannot read " + path;
  out = ss.str();
  if (out.size() > (64u << 20)) return path + ": larger than 64 MiB";
  return std::nullopt;
}

/// Opens the rig `spec` names. Errors: usage (exit 2) for a malformed spelling or file; rig
/// fault (exit 1) when the rig does not start or answer.
[[nodiscard]] inline std::unique_ptr<Rig> open_rig(const std::string& spec, double timeout_s, Failure& fail) {
  const auto colon = spec.find(':');
  const std::string kind = colon == std::string::npos ? spec : spec.substr(0, colon);
  const std::string arg = colon == std::string::npos ? "" : spec.substr(colon + 1);
  if (kind == "sim") {
    std::string text;
    if (auto e = read_file(arg, text)) {
      fail = {exit_usage, "--rig " + spec + ": " + *e};
      return nullptr;
    }
    auto rig = SimRig::from_text(text, arg);
    if (!rig) {
      fail = {exit_usage, "--rig " + spec + ": " + std::string(rig.error().what())};
      return nullptr;
    }
    return std::move(*rig);
  }
  if (kind == "exec") {
    if (arg.empty()) {
      fail = {exit_usage, "--rig exec:COMMAND: the command is empty"};
      return nullptr;
    }
    auto rig = ExecRig::start(arg, ExecRigOptions{timeout_s});
    if (!rig) {
      fail = {exit_rig_fault, "--rig " + spec + ": " + std::string(rig.error().what())};
      return nullptr;
    }
    return std::move(*rig);
  }
  if (kind == "dt2823" || kind == "comedi") {  // hardware_rigs.hpp: TARGET[@RATE][,um_per_v=G][,limit_v=L][,timeouts=N]
    auto rig = kind == "dt2823" ? open_dt2823_rig(arg) : open_comedi_rig(arg);
    if (!rig) {
      const auto code = rig.error().code;
      const bool usage = code == ErrorCode::parse_error || code == ErrorCode::invalid_argument;
      fail = {usage ? exit_usage : exit_rig_fault, "--rig " + spec + ": " + std::string(rig.error().what())};
      return nullptr;
    }
    return std::move(*rig);
  }
  fail = {exit_usage, "--rig " + spec + ": expected sim:FILE.json, exec:COMMAND, dt2823:BASE or comedi:/dev/comediN"};
  return nullptr;
}

/// f0 such that every frequency is an integer multiple of it (0: none with fs/f0 ≤ 2^24).
[[nodiscard]] inline double common_fundamental(const std::vector<double>& f, double fs) {
  if (f.empty()) return 0;
  for (int q = 1; q <= 1 << 16; ++q) {
    const double f0 = f[0] / q;
    if (fs / f0 > double(1 << 24)) return 0;
    bool all = true;
    for (double fi : f) {
      const double x = fi / f0;
      all &= std::abs(x - std::round(x)) <= 1e-6 * x;
    }
    if (all) return f0;
  }
  return 0;
}

/// A reference object (parsed as magctl-sim parses "/reference", errors at `ptr` in `source`).
[[nodiscard]] inline std::optional<SpecReference> make_reference(const nlohmann::json& j, double fs, const std::string& ptr,
                                                                 const std::string& source, Failure& fail) {
  sim_tool::Scenario sc;
  sc.sample_rate_hz = fs;
  try {
    sc.reference = sim_tool::detail::parse_reference(j, fs, ptr);
  } catch (const sim_tool::detail::SpecError& e) {
    fail = {exit_usage, source + ": " + e.message};
    return std::nullopt;
  } catch (const nlohmann::json::exception& e) {
    fail = {exit_usage, source + ": " + ptr + ": " + e.what()};
    return std::nullopt;
  }
  const auto& r = sc.reference;
  sc.duration_s = r.sweep_s > 0 ? r.sweep_s : 10;
  auto built = sim_tool::build_reference(sc);
  if (!built) {
    fail = {exit_usage, source + ": " + std::string(built.error().what())};
    return std::nullopt;
  }
  auto shared = std::make_shared<sim_tool::AnyReference>(std::move(*built));
  SpecReference out;
  out.signal.next = [shared] { return shared->step(); };
  out.signal.reset = [shared] { shared->reset(); };
  using T = sim_tool::ReferenceType;
  std::string what;
  switch (r.type) {
    case T::sine:
    case T::square:
    case T::triangle:
      out.signal.fundamental_hz = r.frequency_hz;
      what = sim_tool::detail::show(r.amplitude_um) + " um at " + sim_tool::detail::show(r.frequency_hz) + " Hz";
      break;
    case T::two_sine:
      out.signal.fundamental_hz = common_fundamental({r.frequency_hz, r.f2_hz}, fs);
      what = sim_tool::detail::show(r.amplitude_um) + " um at " + sim_tool::detail::show(r.frequency_hz) + " Hz + " +
             sim_tool::detail::show(r.a2_um) + " um at " + sim_tool::detail::show(r.f2_hz) + " Hz";
      break;
    case T::multisine:
      out.signal.fundamental_hz = common_fundamental(r.frequencies_hz, fs);
      what = std::to_string(r.frequencies_hz.size()) + " tones";
      break;
    case T::prbs:
      out.signal.fundamental_hz = fs / (double(r.hold_samples) * double((std::int64_t(1) << r.order) - 1));
      what = "PRBS order " + std::to_string(r.order);
      break;
    case T::chirp:
      out.signal.fundamental_hz = 0;
      what = "chirp";
      break;
  }
  static constexpr const char* names[] = {"sine", "two_sine", "square", "triangle", "chirp", "prbs", "multisine"};
  out.signal.label = std::string(names[static_cast<int>(r.type)]) + " " + what +
                     (r.offset_um != 0 ? " about " + sim_tool::detail::show(r.offset_um) + " um" : "");
  // Its range: two fundamental periods, or 4 s, at most 2·10^5 samples (a multisine of very
  // low tones is bounded by the sum of its amplitudes, which the sampled range never exceeds).
  const double span_s = out.signal.fundamental_hz > 0 ? 2 / out.signal.fundamental_hz : 4;
  const auto n = static_cast<std::int64_t>(std::min(2e5, std::ceil(span_s * fs)));
  out.signal.reset();
  out.min = std::numeric_limits<double>::infinity();
  out.max = -out.min;
  for (std::int64_t k = 0; k < n; ++k) {
    const double v = out.signal.next();
    out.min = std::min(out.min, v);
    out.max = std::max(out.max, v);
  }
  out.signal.reset();
  if (span_s * fs > 2e5) {
    // Not sampled over two periods: the bound of the waveform instead (what feasibility needs).
    double peak = r.amplitude_um;
    if (r.type == T::two_sine) peak = std::abs(r.amplitude_um) + std::abs(r.a2_um);
    if (r.type == T::multisine) {
      peak = 0;
      for (double a : r.amplitudes_um) peak += std::abs(a);
    }
    out.min = std::min(out.min, r.offset_um - peak);
    out.max = std::max(out.max, r.offset_um + peak);
  }
  return out;
}

/// A record's CSV: the columns of docs/timing.md (row k: r(k), u(k), and y(k), the measurement
/// step k received — the reply to u(k − 1)).
[[nodiscard]] inline std::string record_csv(const Record& rec) {
  std::string out = "# magctl-timing/1: row k holds u(k) and y(k), the measurement received before u(k) was computed\n";
  out += rec.r.empty() ? "k,t,u,y\n" : "k,t,r,u,y,faults\n";
  char buf[160];
  for (std::size_t k = 0; k < rec.size(); ++k) {
    const double t = static_cast<double>(k) / rec.sample_rate_hz;
    if (rec.r.empty())
      std::snprintf(buf, sizeof buf, "%zu,%.9g,%.9g,%.9g\n", k, t, rec.u[k], rec.y[k]);
    else
      std::snprintf(buf, sizeof buf, "%zu,%.9g,%.9g,%.9g,%.9g,%u\n", k, t, rec.r[k], rec.u[k], rec.y[k],
                    unsigned(k < rec.faults.size() ? rec.faults[k] : 0));
    out += buf;
  }
  return out;
}

[[nodiscard]] inline nlohmann::json window_json(const WindowMetrics& w) {
  return {{"from_s", w.from_s},
          {"rms", w.rms},
          {"max_abs", w.max_abs},
          {"rms_percent", w.rms_percent},
          {"max_percent", w.max_percent},
          {"samples", w.samples},
          {"invalid_samples", w.invalid}};
}

[[nodiscard]] inline nlohmann::json metrics_json(const RunMetrics& m) {
  return {{"from_0.1s", window_json(m.from_start)},
          {"steady", window_json(m.steady)},
          {"guard_tripped", m.guard_tripped},
          {"saturated_samples", m.saturated},
          {"out_of_range_samples", m.out_of_range},
          {"non_finite_samples", m.non_finite}};
}

}  // namespace magctl::commission::tool
