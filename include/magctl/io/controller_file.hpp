#pragma once
/// \file io/controller_file.hpp
/// Controller files, format "magctl-controller/1" (docs/controller-file.md): everything a
/// deployed `LearningController` needs — sample rate, timing rule, limits, measurement range,
/// working point, feedback, memory (lead, learning filter, Q, limit, guard), preview — and the
/// commissioning's provenance (a free JSON object the loader keeps but does not interpret).
///
/// `load_controller_file(text, source)` refuses a bad file naming the JSON pointer
/// ("controller.json: /memory/q/3: must be a finite number"); unknown keys are refused. The
/// memory's period is not in the file: it is the reference's (N = fs / f0), set by
/// `controller_params_for(file, f0)`, which also falls back to the feedback without memory for
/// a reference that is not periodic or whose period the memory cannot hold.
/// An optional `"adaptation"` object makes the controller adaptive
/// (control/adaptive_learning.hpp): the design model the actuator's gain is measured against
/// and the estimator's settings; `adaptation_params_for(file)` turns it into its parameters.
/// Offline code: allocates; throws nothing (nlohmann-json's non-throwing parse).

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/control/adaptive_learning.hpp"
#include "magctl/control/learning_controller.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/timing.hpp"

namespace magctl::io {

inline constexpr std::string_view controller_format = "magctl-controller/1";
inline constexpr std::string_view timing_rule = timing_rule_name;  // core/timing.hpp

/// The controller the host tools (magctl-track, magctl-sim, the verification runs) load a file
/// into: double, periods up to 16384 samples, 32 learning taps, Q of 33 taps.
using HostController = LearningController<double, 16384, 32, 16>;
/// The same with the gain adaptation (models up to order 8, loop delays up to 16 samples).
using HostAdaptiveController = AdaptiveLearningController<double, 16384, 32, 16, 8, 16>;

/// The `"adaptation"` section: y = z^−nk B/A u, the design model (A monic), and the estimator.
struct AdaptationFile {
  std::vector<double> a{1.0}, b;
  int nk = 1;
  double forgetting = 0.9995;
  int update_every = 200, warmup = 4000;
  double max_step = 0.05, min_ratio = 0.5, max_ratio = 2, min_power = 0;
  double reference_gain = 0;  ///< 0: measured in the loop; 1: the design model's
};

/// A controller file's content (double; the firmware header converts to float).
struct ControllerFile {
  double sample_rate_hz = 0;
  std::string u_unit = "V", y_unit = "um";
  double u_min = 0, u_max = 0, u_bias = 0;
  double y_min = -std::numeric_limits<double>::infinity(), y_max = std::numeric_limits<double>::infinity();
  double kp = 0, ki = 0;                ///< with the memory
  double kp_alone = 0, ki_alone = 0;    ///< without it
  bool memory = false;
  int lead = 0;
  std::vector<double> filter, q;
  double memory_limit = std::numeric_limits<double>::infinity();
  double guard_ratio = 4, guard_floor = 0, guard_decay = 0.5;
  int guard_periods = 4;
  bool guard = true;
  int preview = 0;
  std::optional<AdaptationFile> adaptation;  ///< absent: a fixed controller
  nlohmann::json provenance = nlohmann::json::object();
};

[[nodiscard]] inline nlohmann::json to_json(const ControllerFile& f) {
  nlohmann::json j;
  j["format"] = controller_format;
  j["timing"] = timing_rule;
  j["sample_rate_hz"] = f.sample_rate_hz;
  j["units"] = {{"u", f.u_unit}, {"y", f.y_unit}};
  j["limits"] = {{"u_min", f.u_min}, {"u_max", f.u_max}};
  const auto num_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["measurement_range"] = {{"y_min", num_or_null(f.y_min)}, {"y_max", num_or_null(f.y_max)}};
  j["working_point"] = {{"u", f.u_bias}};
  j["feedback"] = {{"kp", f.kp}, {"ki", f.ki}};
  j["feedback_without_memory"] = {{"kp", f.kp_alone}, {"ki", f.ki_alone}};
  if (f.memory) {
    j["memory"] = {{"period", "reference"},
                   {"lead", f.lead},
                   {"filter", f.filter},
                   {"q", f.q},
                   {"limit", num_or_null(f.memory_limit)},
                   {"guard",
                    {{"enabled", f.guard}, {"ratio", f.guard_ratio}, {"periods", f.guard_periods}, {"floor", f.guard_floor},
                     {"decay", f.guard_decay}}}};
  } else {
    j["memory"] = nullptr;
  }
  j["preview"] = f.preview;
  if (f.adaptation) {
    const auto& a = *f.adaptation;
    j["adaptation"] = {{"model", {{"a", a.a}, {"b", a.b}, {"nk", a.nk}}},
                       {"forgetting", a.forgetting},
                       {"update_every", a.update_every},
                       {"warmup", a.warmup},
                       {"max_step", a.max_step},
                       {"min_ratio", a.min_ratio},
                       {"max_ratio", a.max_ratio},
                       {"min_power", a.min_power},
                       {"reference_gain", a.reference_gain}};
  }
  j["provenance"] = f.provenance;
  return j;
}

namespace detail {

/// A reader of one JSON object that records the first error with its pointer.
class FileReader {
 public:
  explicit FileReader(std::string source) : source_(std::move(source)) {}

  [[nodiscard]] bool failed() const noexcept { return !error_.empty(); }
  [[nodiscard]] const std::string& error() const noexcept { return error_; }

  void fail(const std::string& ptr, const std::string& what) {
    if (error_.empty()) error_ = source_ + ": " + (ptr.empty() ? "/" : ptr) + ": " + what;
  }

  /// The object at `ptr` with exactly the `allowed` keys (`required` among them).
  bool object(const nlohmann::json& j, const std::string& ptr, std::initializer_list<std::string_view> allowed,
              std::initializer_list<std::string_view> required) {
    if (!j.is_object()) {
      fail(ptr, "must be an object");
      return false;
    }
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool known = false;
      for (auto a : allowed) known |= it.key() == a;
      if (!known) {
        std::string list;
        for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(ptr + "/" + it.key(), "unknown key; expected one of " + list);
        return false;
      }
    }
    for (auto r : required)
      if (!j.contains(std::string(r))) {
        fail(ptr, "missing required key \"" + std::string(r) + "\"");
        return false;
      }
    return true;
  }

  double number(const nlohmann::json& j, const std::string& ptr, bool null_is_inf = false, double inf_sign = 1) {
    if (null_is_inf && j.is_null()) return inf_sign * std::numeric_limits<double>::infinity();
    if (!j.is_number()) {
      fail(ptr, "must be a number");
      return 0;
    }
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(ptr, "must be a finite number");
    return v;
  }

  int integer(const nlohmann::json& j, const std::string& ptr, int lo, int hi) {
    if (!j.is_number_integer()) {
      fail(ptr, "must be an integer");
      return lo;
    }
    if (j.is_number_unsigned() && j.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)) {
      fail(ptr, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], not " +
                    std::to_string(j.get<std::uint64_t>()));
      return lo;
    }
    const auto v = j.get<std::int64_t>();
    if (v < lo || v > hi) {
      fail(ptr, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], not " + std::to_string(v));
      return lo;
    }
    return static_cast<int>(v);
  }

  std::vector<double> numbers(const nlohmann::json& j, const std::string& ptr, std::size_t lo, std::size_t hi) {
    std::vector<double> out;
    if (!j.is_array()) {
      fail(ptr, "must be an array of numbers");
      return out;
    }
    if (j.size() < lo || j.size() > hi) {
      fail(ptr, "must hold " + std::to_string(lo) + " to " + std::to_string(hi) + " numbers, not " + std::to_string(j.size()));
      return out;
    }
    for (std::size_t i = 0; i < j.size(); ++i) out.push_back(number(j[i], ptr + "/" + std::to_string(i)));
    return out;
  }

  std::string text(const nlohmann::json& j, const std::string& ptr) {
    if (!j.is_string()) {
      fail(ptr, "must be a string");
      return {};
    }
    return j.get<std::string>();
  }

 private:
  std::string source_;
  std::string error_;
};

}  // namespace detail

/// The controller's parameters for a reference of fundamental f0 (0: not periodic). Memory
/// capacity and rules are those of `LearningController<double, MaxPeriod, MaxFilter, QHalf>`.
template <std::size_t MaxPeriod, std::size_t MaxFilter, std::size_t QHalf>
[[nodiscard]] Result<LearningControllerParams<double, MaxFilter, QHalf>> controller_params_for(const ControllerFile& f,
                                                                                               double f0) {
  LearningControllerParams<double, MaxFilter, QHalf> p;
  p.sample_time = 1 / f.sample_rate_hz;
  p.u_min = f.u_min;
  p.u_max = f.u_max;
  p.u_bias = f.u_bias;
  p.y_min = f.y_min;
  p.y_max = f.y_max;
  const double n = f0 > 0 ? learning_period(f.sample_rate_hz / f0, f.lead, static_cast<int>(QHalf), static_cast<double>(MaxPeriod))
                           : 0;
  const bool fits = f.memory && n > 0 && f.filter.size() <= MaxFilter && f.q.size() == QHalf + 1;
  p.memory = fits;
  p.kp = fits ? f.kp : f.kp_alone;
  p.ki = fits ? f.ki : f.ki_alone;
  if (fits) {
    p.period = n;
    p.lead = f.lead;
    p.filter_taps = static_cast<int>(f.filter.size());
    for (std::size_t i = 0; i < f.filter.size(); ++i) p.filter[i] = f.filter[i];
    for (std::size_t i = 0; i < f.q.size(); ++i) p.q[i] = f.q[i];
    p.memory_limit = f.memory_limit;
    p.guard = f.guard;
    p.guard_ratio = f.guard_ratio;
    p.guard_periods = f.guard_periods;
    p.guard_floor = f.guard_floor;
    p.guard_decay = f.guard_decay;
  }
  auto ok = LearningController<double, MaxPeriod, MaxFilter, QHalf>::check(p);
  if (!ok) return ok.error();
  return p;
}

/// The adaptation's parameters (orders up to MaxOrder); the rules of `AdaptiveLearningController`.
template <std::size_t MaxOrder, std::size_t MaxDelay>
[[nodiscard]] Result<GainAdaptationParams<double, MaxOrder>> adaptation_params_for(const AdaptationFile& f) {
  GainAdaptationParams<double, MaxOrder> p;
  if (f.a.empty() || f.a.size() > MaxOrder + 1 || f.b.empty() || f.b.size() > MaxOrder)
    return make_error(ErrorCode::invalid_argument, "adaptation: the model's orders (", static_cast<int>(f.a.size()) - 1, ", ",
                      static_cast<int>(f.b.size()), ") exceed ", static_cast<int>(MaxOrder));
  p.na = static_cast<int>(f.a.size()) - 1;
  p.nb = static_cast<int>(f.b.size());
  for (std::size_t i = 0; i < f.a.size(); ++i) p.a[i] = f.a[i];
  for (std::size_t i = 0; i < f.b.size(); ++i) p.b[i] = f.b[i];
  p.nk = f.nk;
  p.forgetting = f.forgetting;
  p.update_every = f.update_every;
  p.warmup = f.warmup;
  p.max_step = f.max_step;
  p.min_ratio = f.min_ratio;
  p.max_ratio = f.max_ratio;
  p.min_power = f.min_power;
  p.reference_gain = f.reference_gain;
  auto ok = AdaptiveLearningController<double, 2 * 16 + 2, 1, 0, MaxOrder, MaxDelay>::check(p);
  if (!ok) return ok.error();
  return p;
}

/// Parses and validates a controller file; the error names `source` and the JSON pointer.
[[nodiscard]] inline Result<ControllerFile> load_controller_file(std::string_view text, std::string_view source = "controller") {
  const auto doc = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  const std::string src(source);
  if (doc.is_discarded()) return make_error(ErrorCode::parse_error, src.c_str(), ": not valid JSON");
  detail::FileReader rd(src);
  ControllerFile f;
  const auto fail = [&]() -> Result<ControllerFile> { return make_error(ErrorCode::parse_error, rd.error().c_str()); };
  if (!rd.object(doc, "",
                 {"format", "timing", "sample_rate_hz", "units", "limits", "measurement_range", "working_point", "feedback",
                  "feedback_without_memory", "memory", "preview", "adaptation", "provenance"},
                 {"format", "timing", "sample_rate_hz", "limits", "feedback"}))
    return fail();
  if (rd.text(doc["format"], "/format") != controller_format && !rd.failed())
    rd.fail("/format", "must be \"" + std::string(controller_format) + "\"");
  if (rd.text(doc["timing"], "/timing") != timing_rule && !rd.failed())
    rd.fail("/timing", "must be \"" + std::string(timing_rule) + "\" (docs/timing.md)");
  f.sample_rate_hz = rd.number(doc["sample_rate_hz"], "/sample_rate_hz");
  if (!rd.failed() && !(f.sample_rate_hz > 0)) rd.fail("/sample_rate_hz", "must be > 0");
  if (rd.failed()) return fail();
  if (doc.contains("units") && rd.object(doc["units"], "/units", {"u", "y"}, {})) {
    if (doc["units"].contains("u")) f.u_unit = rd.text(doc["units"]["u"], "/units/u");
    if (doc["units"].contains("y")) f.y_unit = rd.text(doc["units"]["y"], "/units/y");
  }
  if (rd.object(doc["limits"], "/limits", {"u_min", "u_max"}, {"u_min", "u_max"})) {
    f.u_min = rd.number(doc["limits"]["u_min"], "/limits/u_min");
    f.u_max = rd.number(doc["limits"]["u_max"], "/limits/u_max");
    if (!rd.failed() && !(f.u_min < f.u_max)) rd.fail("/limits", "u_min must be < u_max");
  }
  f.u_bias = 0.5 * (f.u_min + f.u_max);
  if (doc.contains("working_point") && rd.object(doc["working_point"], "/working_point", {"u"}, {"u"})) {
    f.u_bias = rd.number(doc["working_point"]["u"], "/working_point/u");
    if (!rd.failed() && (f.u_bias < f.u_min || f.u_bias > f.u_max)) rd.fail("/working_point/u", "must lie within /limits");
  }
  if (doc.contains("measurement_range") &&
      rd.object(doc["measurement_range"], "/measurement_range", {"y_min", "y_max"}, {"y_min", "y_max"})) {
    f.y_min = rd.number(doc["measurement_range"]["y_min"], "/measurement_range/y_min", true, -1);
    f.y_max = rd.number(doc["measurement_range"]["y_max"], "/measurement_range/y_max", true, 1);
    if (!rd.failed() && !(f.y_min < f.y_max)) rd.fail("/measurement_range", "y_min must be < y_max");
  }
  const auto gains = [&](const char* key, double& kp, double& ki) {
    const std::string ptr = std::string("/") + key;
    if (!rd.object(doc[key], ptr, {"kp", "ki"}, {"kp", "ki"})) return;
    kp = rd.number(doc[key]["kp"], ptr + "/kp");
    ki = rd.number(doc[key]["ki"], ptr + "/ki");
    if (!rd.failed() && kp * ki < 0) rd.fail(ptr, "kp and ki must have one sign (the actuator's)");
  };
  gains("feedback", f.kp, f.ki);
  f.kp_alone = f.kp;
  f.ki_alone = f.ki;
  if (doc.contains("feedback_without_memory")) gains("feedback_without_memory", f.kp_alone, f.ki_alone);
  if (doc.contains("preview")) f.preview = rd.integer(doc["preview"], "/preview", 0, 0);
  if (doc.contains("provenance")) {
    if (!doc["provenance"].is_object()) rd.fail("/provenance", "must be an object");
    else f.provenance = doc["provenance"];
  }
  if (rd.failed()) return fail();
  if (doc.contains("memory") && !doc["memory"].is_null()) {
    const auto& m = doc["memory"];
    if (rd.object(m, "/memory", {"period", "lead", "filter", "q", "limit", "guard"}, {"period", "lead", "filter", "q"})) {
      f.memory = true;
      if (!m["period"].is_string() || m["period"].get<std::string>() != "reference")
        rd.fail("/memory/period", "must be \"reference\" (the period is the reference's: fs / f0)");
      f.lead = rd.integer(m["lead"], "/memory/lead", 0, 1 << 20);
      f.filter = rd.numbers(m["filter"], "/memory/filter", 1, 1024);
      f.q = rd.numbers(m["q"], "/memory/q", 1, 1024);
      if (m.contains("limit")) {
        f.memory_limit = rd.number(m["limit"], "/memory/limit", true, 1);
        if (!rd.failed() && !(f.memory_limit > 0)) rd.fail("/memory/limit", "must be > 0");
      }
      if (m.contains("guard") &&
          rd.object(m["guard"], "/memory/guard", {"enabled", "ratio", "periods", "floor", "decay"}, {})) {
        const auto& g = m["guard"];
        if (g.contains("enabled")) {
          if (!g["enabled"].is_boolean()) rd.fail("/memory/guard/enabled", "must be true or false");
          else f.guard = g["enabled"].get<bool>();
        }
        if (g.contains("ratio")) f.guard_ratio = rd.number(g["ratio"], "/memory/guard/ratio");
        if (g.contains("periods")) f.guard_periods = rd.integer(g["periods"], "/memory/guard/periods", 1, 1000);
        if (g.contains("floor")) f.guard_floor = rd.number(g["floor"], "/memory/guard/floor");
        if (g.contains("decay")) f.guard_decay = rd.number(g["decay"], "/memory/guard/decay");
      }
    }
  }
  if (rd.failed()) return fail();
  if (doc.contains("adaptation") && !doc["adaptation"].is_null()) {
    const auto& m = doc["adaptation"];
    AdaptationFile a;
    if (rd.object(m, "/adaptation",
                  {"model", "forgetting", "update_every", "warmup", "max_step", "min_ratio", "max_ratio", "min_power",
                   "reference_gain"},
                  {"model", "min_power"}) &&
        rd.object(m["model"], "/adaptation/model", {"a", "b", "nk"}, {"a", "b", "nk"})) {
      a.a = rd.numbers(m["model"]["a"], "/adaptation/model/a", 1, 9);
      a.b = rd.numbers(m["model"]["b"], "/adaptation/model/b", 1, 8);
      a.nk = rd.integer(m["model"]["nk"], "/adaptation/model/nk", 1, 16);
      if (!rd.failed() && a.a[0] != 1) rd.fail("/adaptation/model/a/0", "must be 1 (A is monic)");
      if (m.contains("forgetting")) a.forgetting = rd.number(m["forgetting"], "/adaptation/forgetting");
      if (m.contains("update_every")) a.update_every = rd.integer(m["update_every"], "/adaptation/update_every", 1, 1 << 24);
      if (m.contains("warmup")) a.warmup = rd.integer(m["warmup"], "/adaptation/warmup", 1, 1 << 30);
      if (m.contains("max_step")) a.max_step = rd.number(m["max_step"], "/adaptation/max_step");
      if (m.contains("min_ratio")) a.min_ratio = rd.number(m["min_ratio"], "/adaptation/min_ratio");
      if (m.contains("max_ratio")) a.max_ratio = rd.number(m["max_ratio"], "/adaptation/max_ratio");
      a.min_power = rd.number(m["min_power"], "/adaptation/min_power");
      if (m.contains("reference_gain")) a.reference_gain = rd.number(m["reference_gain"], "/adaptation/reference_gain");
      if (!rd.failed()) {
        auto ok = adaptation_params_for<8, 16>(a);
        if (!ok) rd.fail("/adaptation", std::string(ok.error().what()));
      }
      f.adaptation = a;
    }
  }
  if (rd.failed()) return fail();
  return f;
}

}  // namespace magctl::io
