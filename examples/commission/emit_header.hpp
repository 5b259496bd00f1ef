#pragma once
/// \file examples/commission/emit_header.hpp
/// `magctl-commission --emit-header FILE.hpp CONTROLLER.json [--period-hz F0]`: a controller
/// file (docs/controller-file.md) as a freestanding C++ header for a firmware image
/// (docs/firmware.md, "A commissioned controller").
///
/// The header holds the deployed `LearningController<float, MaxPeriod, MaxFilter, QHalf>` as
/// compile-time sizes, one aggregate of float constants (`commissioned::params`) and
/// `commissioned::make()`, which builds the controller through `LearningController::make` (all
/// the rules of its table, checked again on the target). Its only include is
/// <magctl/control/learning_controller.hpp>.
///
/// | size      | value                                                                            |
/// |-----------|----------------------------------------------------------------------------------|
/// | QHalf     | the file's H (`/memory/q` holds H + 1 = 17 taps, the host tools' H = 16)           |
/// | MaxFilter | the file's nl (`/memory/filter`, ≤ 32)                                           |
/// | MaxPeriod | ⌈N⌉, N = learning_period(fs / f0, lead, H, 16384): just the memory's period      |
/// | RAM       | the period ring 2 bit_ceil(MaxPeriod + H + 2) floats, the error ring 2 bit_ceil(nl) |
///
/// f0 is `--period-hz`, else the fundamental of the first verification reference in the
/// provenance (`/provenance/verification/0/reference`, a single-tone label "sine 20 um at 50
/// Hz"); a file without memory needs none. Every constant is the double of the file rounded to
/// float and printed with %.9g; each literal is read back and must give the same float bits.
/// Before the header is written the float parameters pass `LearningController<float>::check`.
///
/// Exit: 0 written; 2 usage or a file that cannot be deployed (the error names the JSON pointer,
/// as io::load_controller_file does); 1 the header could not be written.
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "magctl/control/learning_controller.hpp"
#include "magctl/io/controller_file.hpp"

#include "../common/output_file.hpp"
#include "tool.hpp"

namespace magctl::commission::emit {

inline constexpr std::string_view usage_line =
    "       magctl-commission --emit-header FILE.hpp CONTROLLER.json [--period-hz F0]   (docs/firmware.md)\n";

/// The fundamental of a single-tone reference label as magctl-commission writes it ("sine 20 um
/// at 50 Hz", also square and triangle, "… about X um"), or 0 for any other label.
[[nodiscard]] inline double label_fundamental_hz(std::string_view label) {
  bool single = false;
  for (std::string_view kind : {"sine ", "square ", "triangle "}) single |= label.starts_with(kind);
  const auto at = label.find(" at ");
  if (!single || at == std::string_view::npos) return 0;
  const std::string rest(label.substr(at + 4));
  char* end = nullptr;
  const double f = std::strtod(rest.c_str(), &end);
  if (end == rest.c_str() || std::string_view(end).substr(0, 3) != " Hz" || !std::isfinite(f) || !(f > 0)) return 0;
  return f;
}

/// The sizes and float parameters of the deployed controller.
struct Deployment {
  using Check = LearningController<float, DeployedController::max_period, DeployedController::max_filter,
                                   DeployedController::q_half>;
  Check::Params params{};
  std::size_t max_period = 0, max_filter = 0, q_half = 0;
  double n = 0;   ///< the memory's period (double, as the host computes it)
  double f0 = 0;  ///< the reference's fundamental
  std::string f0_from;
};

namespace detail {

/// %.9g of a double, for messages and comments.
[[nodiscard]] inline std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

/// `v` as a float literal whose %.9g text reads back to float(v)'s bits; ±inf spelled through
/// numeric_limits. Fails (naming `ptr`) for a finite double beyond float's range.
[[nodiscard]] inline std::optional<std::string> float_literal(double v, const std::string& ptr, std::string& fail) {
  if (std::isinf(v)) return std::string(v < 0 ? "-" : "") + "std::numeric_limits<float>::infinity()";
  const auto x = static_cast<float>(v);
  if (!std::isfinite(x)) {
    fail = ptr + ": " + num(v) + " does not fit in a float";
    return std::nullopt;
  }
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(x));
  if (std::bit_cast<std::uint32_t>(std::strtof(buf, nullptr)) != std::bit_cast<std::uint32_t>(x)) {
    fail = ptr + ": " + buf + " does not read back to the same float";
    return std::nullopt;
  }
  std::string t = buf;
  if (t.find_first_of(".e") == std::string::npos && t.find("inf") == std::string::npos) t += ".0";
  return t + "f";
}

}  // namespace detail

/// Sizes and float parameters for `f` at fundamental `f0` (0: from the provenance). Errors
/// (status 2) name `source` and the JSON pointer of what cannot be deployed.
[[nodiscard]] inline std::optional<Deployment> deployment(const io::ControllerFile& f, double f0, const std::string& source,
                                                          tool::Failure& fail) {
  const auto refuse = [&](const std::string& what) {
    fail = {tool::exit_usage, source + ": " + what};
    return std::nullopt;
  };
  Deployment d;
  auto& p = d.params;
  std::string range;  // the first number beyond float's range, by its pointer
  const auto narrow = [&](double v, const std::string& ptr) {
    const auto x = static_cast<float>(v);
    if (std::isfinite(v) && !std::isfinite(x) && range.empty()) range = ptr + ": " + detail::num(v) + " does not fit in a float";
    return x;
  };
  p.sample_time = narrow(1 / f.sample_rate_hz, "/sample_rate_hz");
  p.u_min = narrow(f.u_min, "/limits/u_min");
  p.u_max = narrow(f.u_max, "/limits/u_max");
  p.u_bias = narrow(f.u_bias, "/working_point/u");
  p.y_min = narrow(f.y_min, "/measurement_range/y_min");
  p.y_max = narrow(f.y_max, "/measurement_range/y_max");
  p.memory = f.memory;
  const std::string fb = f.memory ? "/feedback" : "/feedback_without_memory";
  p.kp = narrow(f.memory ? f.kp : f.kp_alone, fb + "/kp");
  p.ki = narrow(f.memory ? f.ki : f.ki_alone, fb + "/ki");
  if (!f.memory) {
    d.max_period = 2;  // the smallest ring LearningController allows with H = 0: unused
    d.max_filter = 1;
    d.q_half = 0;
  } else {
    constexpr std::size_t h = DeployedController::q_half;
    if (f.q.size() != h + 1)
      return refuse("/memory/q: holds " + std::to_string(f.q.size()) + " taps; the deployed controller's Q has " +
                    std::to_string(h + 1) + " (H = " + std::to_string(h) + ")");
    if (f.filter.size() > DeployedController::max_filter)
      return refuse("/memory/filter: holds " + std::to_string(f.filter.size()) + " taps; the deployed controller holds at most " +
                    std::to_string(DeployedController::max_filter));
    if (f0 > 0) {
      d.f0_from = "--period-hz";
    } else {
      const std::string ptr = "/provenance/verification/0/reference";
      const auto& v = f.provenance.value("verification", nlohmann::json());
      const bool has = v.is_array() && !v.empty() && v[0].is_object() && v[0].contains("reference") &&
                       v[0]["reference"].is_string();
      if (!has) return refuse(ptr + ": absent, so the reference's fundamental is unknown: give --period-hz F0");
      const auto label = v[0]["reference"].get<std::string>();
      f0 = label_fundamental_hz(label);
      if (!(f0 > 0))
        return refuse(ptr + ": \"" + label + "\" is not a single-tone reference (sine, square, triangle): give --period-hz F0");
      d.f0_from = ptr + " \"" + label + "\"";
    }
    d.f0 = f0;
    d.n = learning_period(f.sample_rate_hz / f0, f.lead, static_cast<int>(h), static_cast<double>(DeployedController::max_period));
    if (!(d.n > 0))
      return refuse("/memory/lead: no whole multiple of fs / f0 = " + detail::num(f.sample_rate_hz / f0) + " samples up to " +
                    std::to_string(DeployedController::max_period) + " holds lead " + std::to_string(f.lead) + " and Q's " +
                    std::to_string(2 * h + 2) + " taps (f0 = " + detail::num(f0) + " Hz from " + d.f0_from + ")");
    d.max_period = static_cast<std::size_t>(std::ceil(d.n));
    d.max_filter = f.filter.size();
    d.q_half = h;
    p.period = static_cast<float>(d.n);
    p.lead = f.lead;
    p.filter_taps = static_cast<int>(f.filter.size());
    for (std::size_t i = 0; i < f.filter.size(); ++i) p.filter[i] = narrow(f.filter[i], "/memory/filter/" + std::to_string(i));
    for (std::size_t i = 0; i < f.q.size(); ++i) p.q[i] = narrow(f.q[i], "/memory/q/" + std::to_string(i));
    p.memory_limit = narrow(f.memory_limit, "/memory/limit");
    p.guard = f.guard;
    p.guard_ratio = narrow(f.guard_ratio, "/memory/guard/ratio");
    p.guard_periods = f.guard_periods;
    p.guard_floor = narrow(f.guard_floor, "/memory/guard/floor");
    p.guard_decay = narrow(f.guard_decay, "/memory/guard/decay");
  }
  if (!range.empty()) return refuse(range);
  if (auto ok = Deployment::Check::check(p); !ok)
    return refuse(std::string("rounded to float: ") + std::string(ok.error().what()));
  return d;
}

/// The header text for `d` (the controller file `f`, read from a file named `name`).
[[nodiscard]] inline std::optional<std::string> header_text(const io::ControllerFile& f, const Deployment& d,
                                                            const std::string& name, const std::string& source,
                                                            tool::Failure& fail) {
  std::string error;
  bool ok = true;
  const auto lit = [&](double v, const std::string& ptr) {
    auto t = detail::float_literal(v, ptr, error);
    ok = ok && t.has_value();
    return t.value_or("0");
  };
  const auto& p = d.params;
  const std::size_t capacity = std::bit_ceil(d.max_period + d.q_half + 2);
  const std::size_t error_capacity = std::bit_ceil(d.max_filter);
  const std::size_t ring_bytes = 2 * capacity * sizeof(float), error_bytes = 2 * error_capacity * sizeof(float);
  // Everything else the object holds: the parameters, the state, Q's taps, the reversed filter.
  // Parameters (filter, Q, gains), the state, the guard's history of 2 · guard_window energies.
  const std::size_t rest_bound =
      sizeof(float) * (32 + 3 * d.max_filter + 3 * d.q_half + 2 * LearningController<float, 2, 1, 0>::guard_window) + 160;
  using detail::num;
  const auto dump = [](const nlohmann::json& j) { return j.dump(-1, ' ', true, nlohmann::json::error_handler_t::replace); };

  std::string t = "#pragma once\n// Generated by magctl-commission --emit-header from " + name + ": do not edit.\n";
  t += "// " + std::string(io::controller_format) + ", timing " + std::string(io::timing_rule) + " (docs/timing.md); " +
       num(f.sample_rate_hz) + " Hz, u in " + f.u_unit + ", y in " + f.y_unit + ".\n";
  if (p.memory) {
    t += "// Memory period N = learning_period(fs / f0 = " + num(f.sample_rate_hz / d.f0) + ", lead " + std::to_string(f.lead) +
         ", H " + std::to_string(d.q_half) + ") = " + num(d.n) + " samples,\n// f0 = " + num(d.f0) + " Hz from " + d.f0_from + ".\n";
  } else {
    t += "// No memory in the file: the feedback without memory (kp, ki of /feedback_without_memory).\n";
  }
  t += "// Float constants: the file's doubles rounded to float, printed with %.9g, each checked to read back\n"
       "// to the same bits; they pass LearningController<float>::check (make() checks them again).\n";
  t += "// RAM: period ring 2 bit_ceil(" + std::to_string(d.max_period) + " + " + std::to_string(d.q_half) + " + 2) = " +
       std::to_string(2 * capacity) + " floats (" + std::to_string(ring_bytes) + " B), error ring " +
       std::to_string(2 * error_capacity) + " floats (" + std::to_string(error_bytes) + " B).\n";
  t += "//\n// Provenance (the controller file's /provenance, not interpreted):\n";
  for (auto it = f.provenance.begin(); it != f.provenance.end(); ++it) {
    std::string line = "//   " + dump(nlohmann::json(it.key())) + ": " + dump(it.value());
    if (line.size() > 400) line = line.substr(0, 396) + " ...";
    t += line + "\n";
  }
  t += "\n#include <magctl/control/learning_controller.hpp>\n\nnamespace commissioned {\n\n";
  t += "inline constexpr float sample_rate_hz = " + lit(f.sample_rate_hz, "/sample_rate_hz") + ";\n";
  t += "/// The reference's fundamental the memory's period is made for (0: no memory).\n";
  t += "inline constexpr float reference_hz = " + (p.memory ? lit(d.f0, "--period-hz") : std::string("0.0f")) + ";\n";
  t += "inline constexpr std::size_t max_period = " + std::to_string(d.max_period) + ";\n";
  t += "inline constexpr std::size_t max_filter = " + std::to_string(d.max_filter) + ";\n";
  t += "inline constexpr std::size_t q_half = " + std::to_string(d.q_half) + ";\n";
  t += "using Controller = magctl::LearningController<float, max_period, max_filter, q_half>;\n\n";
  t += "inline constexpr Controller::Params params = {\n";
  t += "    .sample_time = " + lit(1 / f.sample_rate_hz, "/sample_rate_hz") + ",\n";
  t += "    .u_min = " + lit(f.u_min, "/limits/u_min") + ",\n";
  t += "    .u_max = " + lit(f.u_max, "/limits/u_max") + ",\n";
  t += "    .u_bias = " + lit(f.u_bias, "/working_point/u") + ",\n";
  t += "    .y_min = " + lit(f.y_min, "/measurement_range/y_min") + ",\n";
  t += "    .y_max = " + lit(f.y_max, "/measurement_range/y_max") + ",\n";
  const std::string fb = p.memory ? "/feedback" : "/feedback_without_memory";
  t += "    .kp = " + lit(p.memory ? f.kp : f.kp_alone, fb + "/kp") + ",\n";
  t += "    .ki = " + lit(p.memory ? f.ki : f.ki_alone, fb + "/ki") + ",\n";
  t += std::string("    .memory = ") + (p.memory ? "true" : "false") + ",\n";
  if (p.memory) {
    t += "    .period = " + lit(d.n, "/memory/period") + ",\n";
    t += "    .lead = " + std::to_string(p.lead) + ",\n";
    t += "    .filter_taps = " + std::to_string(p.filter_taps) + ",\n";
    t += "    .filter = {";
    for (std::size_t i = 0; i < f.filter.size(); ++i)
      t += std::string(i % 4 == 0 ? "\n        " : " ") + lit(f.filter[i], "/memory/filter/" + std::to_string(i)) + ",";
    t += "\n    },\n    .q = {";
    for (std::size_t i = 0; i < f.q.size(); ++i)
      t += std::string(i % 4 == 0 ? "\n        " : " ") + lit(f.q[i], "/memory/q/" + std::to_string(i)) + ",";
    t += "\n    },\n";
    t += "    .memory_limit = " + lit(f.memory_limit, "/memory/limit") + ",\n";
    t += std::string("    .guard = ") + (p.guard ? "true" : "false") + ",\n";
    t += "    .guard_ratio = " + lit(f.guard_ratio, "/memory/guard/ratio") + ",\n";
    t += "    .guard_periods = " + std::to_string(p.guard_periods) + ",\n";
    t += "    .guard_floor = " + lit(f.guard_floor, "/memory/guard/floor") + ",\n";
    t += "    .guard_decay = " + lit(f.guard_decay, "/memory/guard/decay") + ",\n";
  }
  t += "};\n\n";
  if (p.memory) {
    t += "static_assert(params.period <= static_cast<float>(max_period), \"the memory's period must fit MaxPeriod\");\n";
    t += "static_assert(params.filter_taps >= 1 && params.filter_taps <= static_cast<int>(max_filter), \"nl <= MaxFilter\");\n";
  }
  t += "static_assert(Controller::capacity == " + std::to_string(capacity) + ", \"the period ring: bit_ceil(MaxPeriod + QHalf + 2)\");\n";
  t += "static_assert(sizeof(Controller) >= " + std::to_string(ring_bytes + error_bytes) + " && sizeof(Controller) <= " +
       std::to_string(ring_bytes + error_bytes + rest_bound) + ", \"the controller's RAM: both rings and a few hundred bytes\");\n\n";
  t += "/// The controller, built by LearningController::make (every rule of its table).\n";
  t += "[[nodiscard]] inline magctl::Result<Controller> make() noexcept { return Controller::make(params); }\n\n";
  t += "}  // namespace commissioned\n";
  if (!ok) {
    fail = {tool::exit_usage, source + ": " + error};
    return std::nullopt;
  }
  return t;
}

/// The `--emit-header` mode: argv[1] is "--emit-header". Returns the exit status.
[[nodiscard]] inline int run_emit_header(int argc, char** argv) {
  const auto usage_error = [](const std::string& what) {
    std::cerr << "magctl-commission --emit-header: " << what << "\nusage:\n" << usage_line;
    return static_cast<int>(tool::exit_usage);
  };
  std::string positional[2];
  int count = 0;
  double f0 = 0;
  for (int i = 2; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a == "--period-hz") {
      if (i + 1 >= argc) return usage_error("--period-hz needs a value");
      const std::string v = argv[++i];
      char* end = nullptr;
      f0 = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !std::isfinite(f0) || !(f0 > 0))
        return usage_error("--period-hz " + v + ": must be a frequency > 0 in Hz");
    } else if (a.starts_with("--") || count == 2) {
      return usage_error("unexpected argument " + std::string(a));
    } else {
      positional[count++] = std::string(a);
    }
  }
  if (count != 2) return usage_error("needs FILE.hpp and CONTROLLER.json");
  const std::string& out = positional[0];
  const std::string& in = positional[1];
  const tools::NamedPath ins[] = {{"CONTROLLER.json", in}};
  const tools::NamedPath outs[] = {{"FILE.hpp", out}};
  if (auto e = tools::check_distinct_paths(ins, outs)) return usage_error(*e);
  std::string text;
  if (auto e = tool::read_file(in, text)) return usage_error(*e);
  auto file = io::load_controller_file(text, in);
  if (!file) {
    std::cerr << "magctl-commission --emit-header: " << file.error().what() << "\n";
    return tool::exit_usage;
  }
  if (file->adaptation)
    return usage_error(in + ": /adaptation: the firmware header carries the fixed controller; the gain adaptation runs on "
                       "the host tools only (commission without --adaptive, or remove the section)");
  if (f0 > 0 && !(file->sample_rate_hz / f0 >= 2))
    return usage_error("--period-hz " + detail::num(f0) + ": above half the sample rate (" +
                       detail::num(file->sample_rate_hz) + " Hz)");
  tool::Failure fail;
  auto d = deployment(*file, f0, in, fail);
  const auto header = d ? header_text(*file, *d, std::filesystem::path(in).filename().string(), in, fail) : std::nullopt;
  if (!header) {
    std::cerr << "magctl-commission --emit-header: " << fail.message << "\n";
    return fail.status;
  }
  if (auto e = tools::write_output_file(out, *header)) {
    std::cerr << "magctl-commission --emit-header: " << *e << "\n";
    return 1;
  }
  std::cout << "magctl-commission: wrote " << out << " (LearningController<float, " << d->max_period << ", " << d->max_filter
            << ", " << d->q_half << ">";
  if (d->params.memory) std::cout << ", period " << d->n << " samples for " << d->f0 << " Hz";
  std::cout << ")\n";
  return tools::flush_ok(std::cout) ? 0 : 1;
}

}  // namespace magctl::commission::emit
