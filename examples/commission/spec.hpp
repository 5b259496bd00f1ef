#pragma once
/// \file examples/commission/spec.hpp
/// The commissioning spec, SPEC.json: `{"references": [1 to 32 magctl-sim reference objects],
/// "experiment_budget_s": 120, "u_limit_v": optional, "goal_rms_percent": 1}`. This reads its
/// shape (keys, types, ranges; errors name the JSON pointer); the references themselves are read
/// once the rig's sample rate is known (`tool::make_reference`).
#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "magctl/commission/procedure.hpp"

#include "tool.hpp"

namespace magctl::commission::tool {

struct SpecFile {
  nlohmann::json references;
  double budget = 120, u_limit = std::numeric_limits<double>::infinity(), goal = 1;
};

[[nodiscard]] inline std::optional<SpecFile> parse_spec_file(const std::string& text, const std::string& src, Failure& fail) {
  auto doc = nlohmann::json::parse(text, nullptr, false);
  if (doc.is_discarded()) {
    fail = {exit_usage, src + ": not valid JSON"};
    return std::nullopt;
  }
  if (!doc.is_object()) {
    fail = {exit_usage, src + ": /: must be an object"};
    return std::nullopt;
  }
  SpecFile s;
  for (auto it = doc.begin(); it != doc.end(); ++it) {
    const std::string& k = it.key();
    if (k != "references" && k != "experiment_budget_s" && k != "u_limit_v" && k != "goal_rms_percent") {
      fail = {exit_usage, src + ": /" + k + ": unknown key; expected one of references, experiment_budget_s, u_limit_v, goal_rms_percent"};
      return std::nullopt;
    }
  }
  if (!doc.contains("references")) {
    fail = {exit_usage, src + ": /: missing required key \"references\""};
    return std::nullopt;
  }
  if (!doc["references"].is_array() || doc["references"].empty() || doc["references"].size() > 32) {
    fail = {exit_usage, src + ": /references: must be an array of 1 to 32 reference objects"};
    return std::nullopt;
  }
  s.references = doc["references"];
  const auto positive = [&](const char* key, double& v, double hi) {
    if (!doc.contains(key)) return true;
    const auto& j = doc[key];
    if (!j.is_number() || !std::isfinite(j.get<double>()) || !(j.get<double>() > 0) || j.get<double>() > hi) {
      fail = {exit_usage, src + ": /" + key + ": must be a finite number > 0 and <= " + magctl::commission::detail::fmt(hi)};
      return false;
    }
    v = j.get<double>();
    return true;
  };
  if (!positive("experiment_budget_s", s.budget, 86400) || !positive("u_limit_v", s.u_limit, 1e6) ||
      !positive("goal_rms_percent", s.goal, 100))
    return std::nullopt;
  return s;
}

}  // namespace magctl::commission::tool
