#pragma once
/// \file commission/rig.hpp
/// A rig: anything that takes a command and returns a measurement once per sample — a simulated
/// actuator, an external process speaking magctl-rig/1 (docs/rig-protocol.md), a DAQ board.
/// Experiments, closed-loop runs and verification all drive the same object.
///
/// Timing (docs/timing.md): `apply(u)` holds u(k) on the actuator for one period and returns the
/// measurement at the end of that period, which is the measurement y(k + 1) the controller
/// receives at the next tick. Any transport or computation delay is the rig's own (it shows as
/// dead time in the records). The rig starts at rest.
///
/// | member            | meaning                                                        |
/// |-------------------|----------------------------------------------------------------|
/// | `sample_rate_hz`  | fs > 0; one `apply` is one period 1/fs of rig time             |
/// | `u_min`, `u_max`  | the command range; the rig clips to it; u_min < u_max          |
/// | `u_unit`, `y_unit`| units of the command and the measurement ("V", "um")           |
/// | `name`            | what the rig calls itself                                      |
///
/// `apply` returns the measurement (NaN when the rig's sensor failed for that sample: a fault
/// flag for the sample, not an error) or an `Error` when the rig itself failed (it did not answer
/// in time, answered something that is not a number, closed its pipe, exited, the board vanished):
/// the rig is then faulted for good, every later `apply` returns the same error, and the backend
/// has commanded its rest value (0, clipped to the range) where it still could.
///
/// Offline, opt-in code: a backend may allocate, block and perform I/O. A `Rig` is not a
/// per-sample component of a controller (those are in control/); it is the boundary the
/// commissioning and tracking tools talk through, hence the virtual interface.

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "magctl/core/error.hpp"

namespace magctl::commission {

/// What a rig says of itself (the first line of magctl-rig/1, or a backend's settings).
struct RigInfo {
  double sample_rate_hz = 0;
  double u_min = 0, u_max = 0;
  std::string u_unit = "V", y_unit = "um", name;

  [[nodiscard]] double sample_time() const noexcept { return 1.0 / sample_rate_hz; }
  /// The rest command: 0 clipped to [u_min, u_max].
  [[nodiscard]] double rest_command() const noexcept { return std::fmin(std::fmax(0.0, u_min), u_max); }
  [[nodiscard]] double clip(double u) const noexcept { return std::fmin(std::fmax(u, u_min), u_max); }
};

/// Checks what every rig must state: fs finite and > 0, u_min < u_max, both finite.
[[nodiscard]] inline Status check_rig_info(const RigInfo& info) noexcept {
  if (!std::isfinite(info.sample_rate_hz) || !(info.sample_rate_hz > 0))
    return make_error(ErrorCode::invalid_argument, "rig: sample_rate_hz = ", info.sample_rate_hz, " must be finite and > 0");
  if (!std::isfinite(info.u_min) || !std::isfinite(info.u_max))
    return make_error(ErrorCode::non_finite, "rig: u_min = ", info.u_min, ", u_max = ", info.u_max, " must be finite");
  if (!(info.u_min < info.u_max))
    return make_error(ErrorCode::invalid_argument, "rig: u_min = ", info.u_min, " must be < u_max = ", info.u_max);
  return {};
}

/// The interface every backend implements (`do_apply`); callers use `apply`, which counts the
/// samples and latches the first failure.
class Rig {
 public:
  virtual ~Rig() = default;
  Rig() = default;
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  [[nodiscard]] virtual const RigInfo& info() const noexcept = 0;

  /// Applies u(k) for one period; the measurement at its end (NaN: the sensor failed), or the
  /// rig's failure naming the sample. A non-finite u is not sent: the rest command is applied.
  [[nodiscard]] Result<double> apply(double u) {
    if (failure_) return *failure_;
    if (!std::isfinite(u)) u = info().rest_command();
    auto y = do_apply(info().clip(u), samples_);
    if (!y) {
      failure_ = y.error();
      return y;
    }
    ++samples_;
    return y;
  }

  /// Samples applied so far; rig time used = samples() / sample_rate_hz.
  [[nodiscard]] std::int64_t samples() const noexcept { return samples_; }
  [[nodiscard]] double seconds() const noexcept { return static_cast<double>(samples_) / info().sample_rate_hz; }
  [[nodiscard]] bool faulted() const noexcept { return failure_.has_value(); }

 protected:
  /// One period with the command u (already finite and clipped); `k` is the sample's index.
  /// An error must name the sample and what went wrong; the backend commands rest if it can.
  [[nodiscard]] virtual Result<double> do_apply(double u, std::int64_t k) = 0;

 private:
  std::int64_t samples_ = 0;
  std::optional<Error> failure_;
};

}  // namespace magctl::commission
