#pragma once
/// \file examples/commission/hardware_rigs.hpp
/// `dt2823:BASE` and `comedi:DEVICE`: a data-acquisition board behind the `Rig` interface
/// (commission/rig.hpp), so magctl-commission and magctl-track run on the thesis's DT2823 —
/// through the register adapter of examples/dt2823 on Linux port I/O — or on any board a Comedi
/// driver supports, paced in real time.
///
/// Spelling (the text after `dt2823:` or `comedi:`):
///
///     TARGET[@RATE][,um_per_v=G][,limit_v=L][,timeouts=N]
///
/// | part         | meaning                                                   | default |
/// |--------------|-----------------------------------------------------------|---------|
/// | TARGET       | dt2823: the port base (0x240, or decimal; the rule of dt2823::check_port_base); comedi: the device (/dev/comedi0) | — |
/// | @RATE        | the sample rate fs [Hz], 1 … 100000                       | 4000 (the thesis's) |
/// | um_per_v=G   | the sensor scale: y [µm] = G · A/D volts, G finite ≠ 0    | 217.8 (dt2823-track's, presets/mou2002.hpp) |
/// | limit_v=L    | the command range ±L V, 0 < L ≤ 4 (the adapter's clamp)   | 4 |
/// | timeouts=N   | this many A/D timeouts in a row fault the rig, 1 … 1000   | 3 |
///
/// e.g. `dt2823:0x240@4000`, `dt2823:0x300@10000,um_per_v=100,limit_v=2`, `comedi:/dev/comedi0@4000`.
///
/// Sample k (docs/timing.md): `apply(u(k))` writes u(k) [V] to the D/A, sleeps until the next
/// boundary of an absolute-time grid (clock_nanosleep, CLOCK_MONOTONIC, TIMER_ABSTIME; the
/// first boundary one period after the first write, then every T = 1/fs) and reads the A/D: the
/// measurement at the end of the period u(k) was held, y(k + 1) = G · volts [µm]. The time between
/// two `apply` calls is the caller's and lies inside the period.
///
/// | what happens                                  | what `apply` returns                          |
/// |-----------------------------------------------|-----------------------------------------------|
/// | the A/D times out (the sensor does not answer)| NaN for that sample (a fault flag, not an error); the count in `sensor_timeouts()`; the DT2823's A/D set up again, so the late conversion does not overrun the next |
/// | `timeouts` timeouts in a row                  | Error naming the sample; 0 V commanded         |
/// | the board vanishes (reads 0xFFFF), an error bit, stuck A/D bits, a D/A that is not ready | Error naming the sample and the register; 0 V commanded |
/// | the period already over when the D/A is written (an overrun) | the sample as usual, not sleeping; counted in `overruns()`, reported on destruction; the grid restarts at that instant so no later period is shortened to catch up |
///
/// 0 V is commanded on a fault, on destruction, and is the state the adapter starts in.
/// Comedi's read errors are errors (its driver does not tell a timeout from a failure).
///
/// `make_paced_rig` builds the rig on any `dt2823::AnalogIo` — the tests use the DT2823 adapter
/// on the simulated board (examples/dt2823/simulated_board.hpp), with pacing on or off.
/// Without port I/O (no ioperm: not root, a container, not x86 Linux) `dt2823:` refuses with
/// the reason; without comedilib, `comedi:` says it was not built in.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "magctl/commission/rig.hpp"
#include "magctl/core/error.hpp"

#if defined(__linux__)
#include "../dt2823/analog_io.hpp"
#include "../dt2823/dt2823.hpp"
#include "../dt2823/port_io.hpp"
#include "../rt/periodic_loop.hpp"
#if defined(DT2823_HAS_COMEDI) && DT2823_HAS_COMEDI
#include "../dt2823/comedi_io.hpp"
#define MAGCTL_HARDWARE_RIG_COMEDI 1
#endif
#define MAGCTL_HARDWARE_RIGS 1
#endif
#ifndef MAGCTL_HARDWARE_RIG_COMEDI
#define MAGCTL_HARDWARE_RIG_COMEDI 0
#endif
#ifndef MAGCTL_HARDWARE_RIGS
#define MAGCTL_HARDWARE_RIGS 0
#endif

namespace magctl::commission {

struct HardwareRigOptions {
  double rate_hz = 4000;
  double um_per_volt = 217.8;  ///< dt2823::SensorScale's default (presets/mou2002.hpp)
  double limit_v = 4;
  int timeouts_in_a_row = 3;
  bool pace = true;            ///< false: no sleeping (simulation tests)
  std::FILE* report = stderr;  ///< the summary line on destruction (overruns, timeouts); nullptr: none
};

[[nodiscard]] inline Status check(const HardwareRigOptions& o) {
  if (!std::isfinite(o.rate_hz) || o.rate_hz < 1 || o.rate_hz > 100e3)
    return make_error(ErrorCode::invalid_argument, "rate ", o.rate_hz, " Hz must be 1 ... 100000");
  if (!std::isfinite(o.um_per_volt) || o.um_per_volt == 0)
    return make_error(ErrorCode::invalid_argument, "um_per_v = ", o.um_per_volt, " must be finite and non-zero");
  if (!(o.limit_v > 0) || !(o.limit_v <= 4))
    return make_error(ErrorCode::invalid_argument, "limit_v = ", o.limit_v, " must be > 0 and <= 4 V (the adapter's clamp)");
  if (o.timeouts_in_a_row < 1 || o.timeouts_in_a_row > 1000)
    return make_error(ErrorCode::invalid_argument, "timeouts = ", o.timeouts_in_a_row, " must be 1 ... 1000");
  return {};
}

/// A spelling's parts: the target (port base or device) and the options.
struct HardwareRigSpelling {
  std::string target;
  HardwareRigOptions options;
};

/// Parses `TARGET[@RATE][,key=value]...` (the header's table). Errors name the part.
[[nodiscard]] inline Result<HardwareRigSpelling> parse_hardware_spelling(const std::string& arg) {
  HardwareRigSpelling out;
  const auto number = [](const std::string& text, double& v) {
    char* end = nullptr;
    errno = 0;
    v = std::strtod(text.c_str(), &end);
    return !text.empty() && end == text.c_str() + text.size() && errno == 0 && std::isfinite(v);
  };
  std::size_t comma = arg.find(',');
  std::string head = arg.substr(0, comma);
  if (const auto at = head.rfind('@'); at != std::string::npos) {
    const std::string rate = head.substr(at + 1);
    if (!number(rate, out.options.rate_hz))
      return make_error(ErrorCode::parse_error, "@", rate.c_str(), ": the rate must be a number of Hz (e.g. @4000)");
    head.resize(at);
  }
  if (head.empty()) return make_error(ErrorCode::parse_error, "the port base or device is missing before '@' or ','");
  out.target = head;
  while (comma != std::string::npos) {
    const std::size_t next = arg.find(',', comma + 1);
    const std::string item = arg.substr(comma + 1, next == std::string::npos ? std::string::npos : next - comma - 1);
    comma = next;
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq), value = eq == std::string::npos ? "" : item.substr(eq + 1);
    double v = 0;
    if (eq == std::string::npos || !number(value, v))
      return make_error(ErrorCode::parse_error, "'", item.c_str(), "': expected um_per_v=G, limit_v=L or timeouts=N");
    if (key == "um_per_v") out.options.um_per_volt = v;
    else if (key == "limit_v") out.options.limit_v = v;
    else if (key == "timeouts") {
      if (v != std::floor(v) || std::abs(v) > 1e6)
        return make_error(ErrorCode::parse_error, "timeouts=", value.c_str(), ": must be a whole number");
      out.options.timeouts_in_a_row = static_cast<int>(v);
    } else {
      return make_error(ErrorCode::parse_error, "unknown option '", key.c_str(), "' (um_per_v, limit_v, timeouts)");
    }
  }
  MAGCTL_TRY(check(out.options));
  return out;
}

#if MAGCTL_HARDWARE_RIGS

/// The rig on any `dt2823::AnalogIo` (the header comment). `io` is started (0 V) by the factory.
template <dt2823::AnalogIo A>
class PacedAnalogRig final : public Rig {
 public:
  PacedAnalogRig(A&& io, const HardwareRigOptions& o, std::string name)
      : io_(static_cast<A&&>(io)), o_(o), period_ns_(std::llround(1e9 / o.rate_hz)) {
    info_.sample_rate_hz = o.rate_hz;
    info_.u_min = -o.limit_v;
    info_.u_max = o.limit_v;
    info_.name = std::move(name);
  }
  ~PacedAnalogRig() override {
    (void)io_.zero_output();
    if (o_.report != nullptr && samples() > 0)
      std::fprintf(o_.report, "%s: %lld samples at %g Hz, %ld overruns (periods missed, the longest %.1f us late), "
                   "%ld A/D timeouts (NaN)%s\n",
                   info_.name.c_str(), static_cast<long long>(samples()), o_.rate_hz, overruns_,
                   double(max_late_ns_) / 1e3, sensor_timeouts_, faulted() ? "; faulted, 0 V commanded" : "");
  }

  [[nodiscard]] const RigInfo& info() const noexcept override { return info_; }
  /// Samples whose D/A write came after the period's end (the grid restarted there).
  [[nodiscard]] long overruns() const noexcept { return overruns_; }
  [[nodiscard]] std::int64_t max_late_ns() const noexcept { return max_late_ns_; }
  [[nodiscard]] long sensor_timeouts() const noexcept { return sensor_timeouts_; }
  [[nodiscard]] A& io() noexcept { return io_; }

 protected:
  [[nodiscard]] Result<double> do_apply(double u, std::int64_t k) override {
    using S = typename A::scalar_type;
    if (auto w = io_.write_volts(S(u)); !w.ok()) return fail(k, "D/A write", w.error());
    pace();
    auto v = io_.read_volts();
    if (!v.ok()) {
      if (v.error().code == ErrorCode::timeout && ++timeouts_in_a_row_ < o_.timeouts_in_a_row) {
        ++sensor_timeouts_;
        // The conversion that did not finish must not overrun the next one (the DT2823 sets
        // its error bit on a trigger with a conversion pending): set the A/D up again.
        if constexpr (requires { io_.setup_ad(); })
          if (auto s = io_.setup_ad(); !s.ok()) return fail(k, "A/D set-up after a timeout", s.error());
        return std::numeric_limits<double>::quiet_NaN();
      }
      return fail(k, v.error().code == ErrorCode::timeout ? "A/D read, the last timeout in a row allowed" : "A/D read",
                  v.error());
    }
    timeouts_in_a_row_ = 0;
    return double(*v) * o_.um_per_volt;
  }

 private:
  /// Sleeps to the next grid boundary; a write already past it is an overrun (no sleep, and
  /// the grid restarts now, so the next command is held a whole period).
  void pace() noexcept {
    if (!o_.pace) return;
    const std::int64_t now = rt::detail::monotonic_ns();
    deadline_ns_ = deadline_ns_ == 0 ? now + period_ns_ : deadline_ns_ + period_ns_;
    if (now >= deadline_ns_) {
      ++overruns_;
      max_late_ns_ = std::max(max_late_ns_, now - deadline_ns_);
      deadline_ns_ = now;
      return;
    }
    (void)rt::detail::sleep_until(deadline_ns_, nullptr);
  }

  [[nodiscard]] Error fail(std::int64_t k, const char* what, const Error& e) noexcept {
    // The rig's part first: the board's message is long and the Error's text is bounded.
    const Status z = io_.zero_output();
    return make_error(e.code, info_.name.c_str(), ": sample ", static_cast<long long>(k), ": ", what,
                      z.ok() ? " (0 V commanded): " : " (0 V written, unconfirmed): ", e.what());
  }

  A io_;
  HardwareRigOptions o_;
  RigInfo info_;
  std::int64_t period_ns_ = 0, deadline_ns_ = 0, max_late_ns_ = 0;
  long overruns_ = 0, sensor_timeouts_ = 0;
  int timeouts_in_a_row_ = 0;
};

/// The rig on `io`, started: 0 V written (the adapter's `start()` — detection and set-up — is
/// the caller's, see `make_dt2823_rig`).
template <dt2823::AnalogIo A>
[[nodiscard]] Result<std::unique_ptr<PacedAnalogRig<A>>> make_paced_rig(A io, const HardwareRigOptions& o,
                                                                         std::string name) {
  MAGCTL_TRY(check(o));
  if (auto z = io.zero_output(); !z.ok()) return make_error(z.error().code, name.c_str(), ": ", z.error().what());
  auto rig = std::make_unique<PacedAnalogRig<A>>(static_cast<A&&>(io), o, std::move(name));
  MAGCTL_TRY(check_rig_info(rig->info()));
  return rig;
}

/// The DT2823 adapter on `ports` (any `dt2823::PortIo`: the Linux ports or the simulated
/// board): detected, set up (docs/dt2823.md) and at 0 V, behind the rig.
template <dt2823::PortIo Io>
[[nodiscard]] Result<std::unique_ptr<PacedAnalogRig<dt2823::Dt2823<Io>>>> make_dt2823_rig(
    Io ports, const HardwareRigOptions& o, std::string name, const dt2823::Dt2823Params<double>& p = {}) {
  auto adc = dt2823::Dt2823<Io>::make(static_cast<Io&&>(ports), p);
  if (!adc) return make_error(adc.error().code, name.c_str(), ": ", adc.error().what());
  if (auto s = adc->start(); !s.ok()) return make_error(s.error().code, name.c_str(), ": ", s.error().what());
  return make_paced_rig(std::move(*adc), o, std::move(name));
}

#endif  // MAGCTL_HARDWARE_RIGS

/// `dt2823:` + `arg` on the real board (Linux port I/O).
[[nodiscard]] inline Result<std::unique_ptr<Rig>> open_dt2823_rig(const std::string& arg) {
  auto spelling = parse_hardware_spelling(arg);
  if (!spelling) return spelling.error();
  const std::string& t = spelling->target;
  char* end = nullptr;
  errno = 0;
  const unsigned long long base = std::strtoull(t.c_str(), &end, 0);
  if (t.empty() || t[0] == '-' || t[0] == '+' || end != t.c_str() + t.size())
    return make_error(ErrorCode::parse_error, "'", t.c_str(), "': the port base must be a number such as 0x240");
  if (errno == ERANGE) return make_error(ErrorCode::invalid_argument, "port base ", t.c_str(), " does not fit 16 bits");
#if MAGCTL_HARDWARE_RIGS
  MAGCTL_TRY(dt2823::check_port_base(base));
#if DT2823_HAS_PORT_IO
  auto ports = dt2823::LinuxPortIo::open(base);
  if (!ports) return ports.error();
  dt2823::Dt2823Params<double> p;
  p.clamp.lo = -spelling->options.limit_v;
  p.clamp.hi = spelling->options.limit_v;
  auto rig = make_dt2823_rig(std::move(*ports), spelling->options, "dt2823:" + arg, p);
  if (!rig) return rig.error();
  return std::unique_ptr<Rig>(std::move(*rig));
#else
  return make_error(ErrorCode::io_error, "port I/O (<sys/io.h>, Linux on x86) is not available on this platform");
#endif
#else
  (void)base;
  return make_error(ErrorCode::io_error, "the dt2823: rig needs Linux (port I/O and the real-time clock)");
#endif
}

/// `comedi:` + `arg` through comedilib.
[[nodiscard]] inline Result<std::unique_ptr<Rig>> open_comedi_rig(const std::string& arg) {
  auto spelling = parse_hardware_spelling(arg);
  if (!spelling) return spelling.error();
#if MAGCTL_HARDWARE_RIG_COMEDI
  dt2823::ComediParams<double> p;
  p.device = spelling->target.c_str();  // used by open() only
  p.clamp.lo = -spelling->options.limit_v;
  p.clamp.hi = spelling->options.limit_v;
  auto io = dt2823::ComediIo<double>::open(p);
  if (!io) return io.error();
  auto rig = make_paced_rig(std::move(*io), spelling->options, "comedi:" + arg);
  if (!rig) return rig.error();
  return std::unique_ptr<Rig>(std::move(*rig));
#else
  return make_error(ErrorCode::io_error, "built without comedilib (install libcomedi-dev and re-configure)");
#endif
}

}  // namespace magctl::commission
