// libFuzzer target: a controller file (magctl/io/controller_file.hpp) and a run of the
// controller it makes. The input is the file's text up to the first NUL byte; the bytes after it
// drive the run (none: a fixed drive). load_controller_file accepts the text or refuses it naming
// the source; an accepted file gives controller_params_for(file, f0) for a reference of period
// fs / f0 chosen by the first drive byte, LearningController::make on those parameters (it must
// accept what controller_params_for checked), and `steps` samples of a sine reference tracked on
// a stable first-order plant whose measurement the drive bytes perturb — noise, NaN, inf, values
// beyond the measurement range, a non-finite reference. Every command must be finite and within
// [u_min, u_max], the memory's output within its limit; anything else aborts.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>
#include <optional>
#include <string_view>

#include "magctl/commission/procedure.hpp"
#include "magctl/io/controller_file.hpp"

namespace {
using Controller = magctl::commission::DeployedController;  // what magctl-track runs
constexpr int steps = 400;
// Reference periods in samples (fs / f0); 0: not periodic (the feedback without memory).
constexpr double periods[] = {0, 7.5, 20, 33.3, 64, 100, 250.5, 1000, 20000};
constexpr std::uint8_t fixed_drive[] = {3, 100, 101, 99, 100, 100};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto* nul = static_cast<const std::uint8_t*>(std::memchr(data, 0, size));
  const std::size_t text_size = nul != nullptr ? std::size_t(nul - data) : size;
  const std::string_view text(reinterpret_cast<const char*>(data), text_size);
  const std::uint8_t* drive = fixed_drive;
  std::size_t drive_size = sizeof fixed_drive;
  if (nul != nullptr && size > text_size + 1) {
    drive = nul + 1;
    drive_size = size - text_size - 1;
  }

  auto file = magctl::io::load_controller_file(text, "fuzz.json");
  if (!file.ok()) {
    if (file.error().code != magctl::ErrorCode::parse_error) std::abort();
    if (file.error().what().substr(0, 10) != "fuzz.json:") std::abort();
    return 0;
  }
  const double n = periods[drive[0] % std::size(periods)];
  const double f0 = n > 0 ? file->sample_rate_hz / n : 0;
  auto params = magctl::io::controller_params_for<Controller::max_period, Controller::max_filter, Controller::q_half>(*file, f0);
  if (!params.ok()) return 0;
  auto made = Controller::make(*params);
  if (!made.ok()) std::abort();  // controller_params_for ran the same check
  // One static controller (its period ring is 512 KiB): a heap copy per input would fill ASan's
  // quarantine of freed blocks, and the RSS with it, to the 256 MB limit.
  static std::optional<Controller> c;
  c.emplace(std::move(*made));
  const auto& p = c->params();

  // y(k+1) = a y(k) + g (u(k) − u0): stable, so a bounded command keeps y bounded.
  const double span = p.u_max - p.u_min;
  const double g = std::isfinite(span) && span > 0 ? 1 / span : 0;
  const double amplitude = std::isfinite(p.y_max - p.y_min) ? 0.4 * (p.y_max - p.y_min) : 1;
  const double centre = std::isfinite(p.y_max - p.y_min) ? 0.5 * (p.y_min + p.y_max) : 0;
  double y = centre;
  for (int k = 0; k < steps; ++k) {
    const std::uint8_t b = drive[(std::size_t(k) + 1) % drive_size];
    double r = centre + amplitude * std::sin(2 * std::numbers::pi * k / (n > 0 ? n : 50));
    double measured = y + 1e-3 * amplitude * (double(b) - 100);
    if (b >= 200 && b < 210) measured = std::numeric_limits<double>::quiet_NaN();
    else if (b >= 210 && b < 220) measured = (b & 1 ? -1 : 1) * std::numeric_limits<double>::infinity();
    else if (b >= 220 && b < 230) measured = (b & 1 ? -1 : 1) * std::numeric_limits<double>::max();
    else if (b >= 230 && b < 240) measured = b & 1 ? p.y_min - 1 : p.y_max + 1;
    else if (b >= 240 && b < 245) r = std::numeric_limits<double>::quiet_NaN();
    const double u = c->step(r, measured);
    if (!std::isfinite(u) || u < p.u_min || u > p.u_max) std::abort();
    const double u_rc = c->state().memory_output;
    if (!std::isfinite(u_rc) || std::abs(u_rc) > p.memory_limit) std::abort();
    y = 0.9 * y + g * (u - p.u_bias) * (std::isfinite(amplitude) ? amplitude : 1);
  }
  return 0;
}
