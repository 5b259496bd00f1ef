#pragma once
// The dt2823-track loop: a reference sine tracked through any `AnalogIo`, one tick per sample
// on rt::run_periodic (examples/rt/periodic_loop.hpp), with the output guarded (safe_output.hpp).
//
// Tick k (t = kT), as in the thesis's control ISR but with every wait bounded:
//   y(k) = sensor · read_volts()              (µm; a failed read: trip the guard, stop)
//   u(k) = controller.step(r(k + d + h), y(k)) (h = the controller's preview horizon, if any;
//                                              d = loop_delay, 1: see below)
//   write_volts(u(k))                         (clamped; a failed write: trip, stop)
//   record t, r(k), y(k), u(k), faults        (into buffers sized before the loop, when kept)
// with r(k) = A sin(2π f kT). The tracking error e(k) = r(k) − y(k) compares the measurement at
// t = kT with the reference at the same time; it includes the A/D's quantisation. A sampled
// loop has one sample of delay: the command written at tick k is first measured at tick k + 1
// (the models' `y = plant.step(u)` returns the output that responds to u, which the A/D sees at
// the next tick). The reference is periodic, so known ahead: the controller gets r one sample
// early (`loop_delay` = 1), and its command aims at the output the next A/D sample will see.
// Without it (loop_delay = 0) the error includes the one-sample lag, 2 A sin(πfT) in
// amplitude: 1.57 µm at 20 µm, 50 Hz, 4 kHz (1.11 µm RMS). The loop stops after `ticks`, on a fault, or when
// `*stop` is set (SIGINT/SIGTERM through install_stop_handlers); in every case the guard leaves
// the D/A at 0 V, and the record holds exactly the ticks that ran.
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <numbers>
#include <optional>
#include <vector>

#include <magctl/core/concepts.hpp>
#include <magctl/core/error.hpp>

#include "analog_io.hpp"
#include "conversions.hpp"
#include "rt/periodic_loop.hpp"
#include "safe_output.hpp"

namespace dt2823 {

struct TrackOptions {
  double amplitude_um = 20;
  double frequency_hz = 50;
  double duration_s = 1;
  double rate_hz = 4000;
  bool fast = false;          ///< back-to-back ticks (simulation and tests): no sleeping
  int fifo_priority = 0;      ///< SCHED_FIFO priority for the loop (0: none)
  bool lock_memory = false;
  double um_per_volt = magctl::presets::mou2002::sensor_gain_um_per_v<double>;
  int loop_delay = 1;         ///< reference preview for the loop's own sample of delay, ≥ 0
  long raise_sigint_at = -1;  ///< test hook: the tick with this index raises SIGINT
  double metric_from_s = -1;  ///< errors measured from this time; < 0: over the second half of the ticks run
};

/// The run's ticks: `planned` of them, `size` run. With `keep` (a run that writes --out) one
/// row per tick, sized before the loop (33 bytes a tick); without, no rows and no heap at all —
/// the error metrics are then streamed in the tick (see `track`).
struct TrackRecord {
  std::vector<double> t, r, y, u;
  std::vector<unsigned char> faults;
  long planned = 0;
  long size = 0;
  bool keep = true;
  explicit TrackRecord(long ticks, bool keep_rows = true)
      : t(keep_rows ? std::size_t(ticks) : 0), r(keep_rows ? std::size_t(ticks) : 0),
        y(keep_rows ? std::size_t(ticks) : 0), u(keep_rows ? std::size_t(ticks) : 0),
        faults(keep_rows ? std::size_t(ticks) : 0), planned(ticks), keep(keep_rows) {}
};

struct TrackSummary {
  long planned = 0, run = 0;
  bool stopped_by_signal = false;
  std::optional<magctl::Error> fault;     ///< the read/write that stopped the loop
  std::optional<magctl::Error> shutdown;  ///< zero_output's own error at the end, if any
  long saturated = 0;
  double rms_error_um = 0, max_error_um = 0, metric_from_s = 0;
  long metric_samples = 0;  ///< ticks in the error window (0: the run stopped before it)
  magctl::rt::LoopStats loop;
};

[[nodiscard]] inline magctl::Status check(const TrackOptions& o) noexcept {
  const auto bad = [](const char* name, double v, const char* rule) {
    return magctl::make_error(magctl::ErrorCode::invalid_argument, name, " = ", v, " ", rule);
  };
  if (!std::isfinite(o.amplitude_um) || o.amplitude_um < 0) return bad("amplitude", o.amplitude_um, "must be finite and >= 0 um");
  if (!std::isfinite(o.frequency_hz) || o.frequency_hz < 0 || o.frequency_hz >= o.rate_hz / 2)
    return bad("frequency", o.frequency_hz, "must be >= 0 and below the Nyquist frequency");
  if (!std::isfinite(o.rate_hz) || o.rate_hz <= 0 || o.rate_hz > 100e3) return bad("rate", o.rate_hz, "must be in (0, 100000] Hz");
  if (!std::isfinite(o.duration_s) || o.duration_s <= 0 || o.duration_s * o.rate_hz > 1e8)
    return bad("duration", o.duration_s, "must be > 0 s and at most 1e8 ticks");
  if (o.loop_delay < 0 || o.loop_delay > 1000) return bad("loop_delay", o.loop_delay, "must be 0 ... 1000 samples");
  if (!std::isfinite(o.um_per_volt) || o.um_per_volt == 0) return bad("sensor gain", o.um_per_volt, "must be finite and non-zero");
  return {};
}

[[nodiscard]] inline long planned_ticks(const TrackOptions& o) noexcept {
  return std::max(1L, std::lround(o.duration_s * o.rate_hz));
}

template <class C>
[[nodiscard]] int preview_of(const C& c) noexcept {
  if constexpr (requires { c.horizon(); }) return int(c.horizon());
  else return 0;
}

/// Runs the loop; `io` ends at 0 V whatever happens. `stop` is usually &stop_requested.
/// Errors are measured from `o.metric_from_s`, or else over the second half of the ticks run when
/// `rec` keeps rows, and over the second half of the planned ticks when it does not (the window
/// must be known before the run to be streamed; a complete run gives the same figures).
template <AnalogIo A, magctl::Controller C>
[[nodiscard]] TrackSummary track(A& io, C& controller, const TrackOptions& o, TrackRecord& rec,
                                 const volatile std::sig_atomic_t* stop) {
  using S = typename C::scalar_type;
  TrackSummary sum;
  sum.planned = rec.planned;
  const double T = 1.0 / o.rate_hz;
  const double streamed_from_s = o.metric_from_s >= 0 ? o.metric_from_s : double(sum.planned / 2) * T;
  double streamed_se = 0, streamed_max = 0;
  long streamed_n = 0;
  const double w = 2 * std::numbers::pi * o.frequency_hz;
  const int h = preview_of(controller) + o.loop_delay;
  std::optional<magctl::Error> fault;
  long saturated = 0;
  {
    SafeOutput<A> guard(io);
    auto tick = [&](long k) noexcept -> bool {
      if (k >= sum.planned) return false;
      auto v = io.read_volts();
      if (!v.ok()) {
        fault = v.error();
        (void)guard.trip();
        return false;
      }
      const double y = double(*v) * o.um_per_volt;
      const double r = o.amplitude_um * std::sin(w * double(k) * T);
      const double rp = o.amplitude_um * std::sin(w * double(k + h) * T);
      const double u = double(controller.step(S(rp), S(y)));
      if (auto s = io.write_volts(typename A::scalar_type(u)); !s.ok()) {
        fault = s.error();
        (void)guard.trip();
        return false;
      }
      const magctl::Fault f = io.faults() | controller.faults();
      if (magctl::has(f, magctl::Fault::saturated)) ++saturated;
      if (rec.keep) {
        const auto i = std::size_t(k);
        rec.t[i] = double(k) * T;
        rec.r[i] = r;
        rec.y[i] = y;
        rec.u[i] = u;
        rec.faults[i] = static_cast<unsigned char>(f);
      } else if (double(k) * T >= streamed_from_s - 0.5 * T) {
        const double e = r - y;
        streamed_se += e * e;
        streamed_max = std::max(streamed_max, std::abs(e));
        ++streamed_n;
      }
      rec.size = k + 1;
      if (k == o.raise_sigint_at) std::raise(SIGINT);
      return true;
    };
    magctl::rt::LoopConfig cfg;
    cfg.rate_hz = o.rate_hz;
    cfg.ticks = sum.planned;
    cfg.fifo_priority = o.fifo_priority;
    cfg.lock_memory = o.lock_memory;
    cfg.sleep = !o.fast;
    cfg.overrun = magctl::rt::OverrunPolicy::catch_up;  // every sample of the record is a tick
    sum.loop = magctl::rt::run_periodic(cfg, tick, stop);
    if (sum.loop.error) fault = *sum.loop.error;
    // The guard's destructor zeroes the output here; zero it explicitly too, to report.
    if (auto z = io.zero_output(); !z.ok()) sum.shutdown = z.error();
  }
  sum.run = rec.size;
  sum.fault = fault;
  sum.saturated = saturated;
  sum.stopped_by_signal = !fault && stop != nullptr && *stop != 0;
  if (!rec.keep) {
    sum.metric_from_s = streamed_from_s;
    sum.metric_samples = streamed_n;
    sum.max_error_um = streamed_max;
    sum.rms_error_um = streamed_n ? std::sqrt(streamed_se / double(streamed_n)) : 0;
    return sum;
  }
  sum.metric_from_s = o.metric_from_s >= 0 ? o.metric_from_s : double(rec.size / 2) * T;
  double se = 0;
  long n = 0;
  for (long k = 0; k < rec.size; ++k) {
    if (rec.t[std::size_t(k)] < sum.metric_from_s - 0.5 * T) continue;
    const double e = rec.r[std::size_t(k)] - rec.y[std::size_t(k)];
    se += e * e;
    sum.max_error_um = std::max(sum.max_error_um, std::abs(e));
    ++n;
  }
  sum.rms_error_um = n ? std::sqrt(se / double(n)) : 0;
  sum.metric_samples = n;
  return sum;
}

/// The record as CSV: header t_s,r_um,y_um,u_v,faults and one row per tick run (a record that
/// kept no rows is refused).
[[nodiscard]] inline magctl::Status write_csv(const char* path, const TrackRecord& rec) noexcept {
  if (!rec.keep) return magctl::make_error(magctl::ErrorCode::invalid_argument, "the record kept no rows for ", path);
  std::FILE* f = std::fopen(path, "w");
  if (!f) return magctl::make_error(magctl::ErrorCode::io_error, "cannot write ", path);
  std::fprintf(f, "t_s,r_um,y_um,u_v,faults\n");
  for (long k = 0; k < rec.size; ++k) {
    const auto i = std::size_t(k);
    std::fprintf(f, "%.6f,%.6f,%.6f,%.6f,%u\n", rec.t[i], rec.r[i], rec.y[i], rec.u[i], unsigned(rec.faults[i]));
  }
  const bool ok = std::fflush(f) == 0 && !std::ferror(f);
  if (std::fclose(f) != 0 || !ok) return magctl::make_error(magctl::ErrorCode::io_error, "error writing ", path);
  return {};
}

}  // namespace dt2823
