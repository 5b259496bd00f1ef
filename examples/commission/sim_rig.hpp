#pragma once
/// \file examples/commission/sim_rig.hpp
/// `sim:FILE.json`: a simulated actuator behind the `Rig` interface, built from magctl-sim's
/// plant, noise, converter, delay and limit keys (docs/scenarios.md) — a scenario file works as
/// it is (its reference, controller, duration and metrics are not used) — plus two keys of its
/// own: "u_min", "u_max" (the command range; default ±saturation_v).
///
/// Tick k (docs/timing.md): the command u(k) (clipped, then the D/A) enters a line of
/// `delay_samples` samples, the plant holds what leaves it for one period, and the reply is the
/// A/D of its output at the end of the period plus the sensor noise n(k + 1). Not paced.
#include <cmath>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "magctl/commission/rig.hpp"
#include "magctl/sim/noise.hpp"
#include "magctl/sim/quantiser.hpp"

#include "../sim/sim_app.hpp"

namespace magctl::commission {

class SimRig final : public Rig {
 public:
  /// Parses the file's text (`source` names it in errors).
  [[nodiscard]] static Result<std::unique_ptr<SimRig>> from_text(const std::string& text, const std::string& source) {
    auto doc = nlohmann::json::parse(text, nullptr, false);
    if (doc.is_discarded() || !doc.is_object())
      return make_error(ErrorCode::parse_error, source.c_str(), ": not a JSON object");
    std::optional<double> u_min, u_max;
    for (const char* key : {"u_min", "u_max"})
      if (doc.contains(key)) {
        if (!doc[key].is_number() || !std::isfinite(doc[key].get<double>()))
          return make_error(ErrorCode::parse_error, source.c_str(), ": /", key, ": must be a finite number");
        (std::string(key) == "u_min" ? u_min : u_max) = doc[key].get<double>();
        doc.erase(key);
      }
    // The rig does not run a scenario: give the parser a reference and duration if absent.
    if (!doc.contains("duration_s")) doc["duration_s"] = 1;
    if (!doc.contains("reference")) doc["reference"] = {{"type", "sine"}, {"amplitude_um", 0}, {"frequency_hz", 1}};
    auto sc = sim_tool::parse_scenario(doc.dump(), source);
    if (!sc) return make_error(ErrorCode::parse_error, sc.error().message.c_str());
    auto built = sim_tool::build_plant(*sc);
    if (!built) return make_error(built.error().code, source.c_str(), ": ", built.error().what());
    auto rig = std::unique_ptr<SimRig>(new SimRig());
    rig->scenario_ = *sc;
    rig->plant_ = std::move(built->plant);
    RigInfo& info = rig->info_;
    info.sample_rate_hz = sc->sample_rate_hz;
    info.name = sc->name.empty() ? "sim:" + source : sc->name;
    const double sat = sc->saturation_v;
    info.u_min = u_min.value_or(-sat);
    info.u_max = u_max.value_or(sat);
    if (!std::isfinite(info.u_min) || !std::isfinite(info.u_max))
      return make_error(ErrorCode::invalid_argument, source.c_str(),
                        ": a rig needs a finite command range: give saturation_v or u_min and u_max");
    MAGCTL_TRY(check_rig_info(info));
    auto noise = sim::GaussianNoise<double>::make({.std_dev = sc->noise_std_um, .seed = sc->noise_seed, .stream = 0});
    if (!noise) return make_error(noise.error().code, source.c_str(), ": /noise: ", noise.error().what());
    rig->noise_ = *noise;
    if (sc->quantisation) {
      const auto& q = *sc->quantisation;
      auto adc = sim::Quantiser<double>::make({.bits = q.adc_bits, .full_scale_v = q.full_scale_v, .units_per_volt = q.sensor_um_per_v});
      auto dac = sim::Quantiser<double>::make({.bits = q.dac_bits, .full_scale_v = q.full_scale_v, .units_per_volt = 1});
      if (!adc) return make_error(adc.error().code, source.c_str(), ": /quantisation: ", adc.error().what());
      if (!dac) return make_error(dac.error().code, source.c_str(), ": /quantisation: ", dac.error().what());
      rig->adc_ = *adc;
      rig->dac_ = *dac;
    }
    rig->line_.assign(static_cast<std::size_t>(sc->delay_samples), 0.0);
    rig->plant_.reset();
    return rig;
  }

  [[nodiscard]] const RigInfo& info() const noexcept override { return info_; }

 protected:
  [[nodiscard]] Result<double> do_apply(double u, std::int64_t k) override {
    double v = dac_ ? (*dac_)(u) : u;
    if (!line_.empty()) {
      line_.push_back(v);
      v = line_.front();
      line_.pop_front();
    }
    const double y = plant_.step(v);
    if (!std::isfinite(y))
      return make_error(ErrorCode::non_finite, "sim rig: sample ", k, ": the plant's output is not finite (diverged)");
    const double m = y + noise_.at(static_cast<std::uint64_t>(k + 1));
    return adc_ ? (*adc_)(m) : m;
  }

 private:
  SimRig() = default;
  RigInfo info_;
  sim_tool::Scenario scenario_;
  sim_tool::AnyPlant plant_;
  sim::GaussianNoise<double> noise_ = sim::GaussianNoise<double>::make({}).value();
  std::optional<sim::Quantiser<double>> adc_, dac_;
  std::deque<double> line_;
};

}  // namespace magctl::commission
