// dt2823-track: the thesis's tracking experiment on the DT2823 — a 50 Hz sine tracked by the
// thesis's sliding-mode controller (or a PID) at 4 kHz, the D/A at 0 V whenever it stops.
//
//   dt2823-track [--sim | --hardware BASE | --comedi /dev/comediN]
//                [--controller smc|pid] [--amplitude UM] [--frequency HZ] [--duration S]
//                [--out run.csv] [--fast] [--fifo PRIO] [--lock-memory]
//                [--plant ja|linear] [--latency N] [--raise-sigint-at K]
//
//   --sim          (default) the simulated board (simulated_board.hpp) wired to a simulated
//                  actuator: the Jiles–Atherton Terfenol-D plant (magctl/sim/jiles_atherton.hpp)
//                  or, with --plant linear, the thesis's corrected linear model
//   --hardware B   the DT2823 at port base B (e.g. 0x240) through ioperm/inw/outw: needs root
//   --comedi DEV   any board through comedilib (the DT2823 via Comedi's dt282x driver)
//   --fast         (--sim only) ticks back to back, no sleeping
//   --latency N    (--sim only) status bits take N register accesses (default 2)
//
// Prints one summary; exit status 0 after a complete run, 1 on bad arguments or set-up
// errors, 2 when a fault stopped the loop, 130 when SIGINT/SIGTERM did.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>
#include <utility>

#include <magctl/control/design.hpp>
#include <magctl/control/pid.hpp>
#include <magctl/model/presets/mou2002.hpp>
#include <magctl/model/state_space.hpp>

#include "dt2823/dt2823.hpp"
#include "dt2823/simulated_board.hpp"
#include "dt2823/track.hpp"
#include "firmware/thesis_controller.hpp"
#if __has_include(<magctl/sim/jiles_atherton.hpp>) && __has_include(<magctl/sim/presets/terfenol.hpp>)
#include <magctl/sim/jiles_atherton.hpp>
#include <magctl/sim/presets/terfenol.hpp>
#define DT2823_HAS_JA 1
#else
#define DT2823_HAS_JA 0
#endif
#if DT2823_HAS_COMEDI
#include "dt2823/comedi_io.hpp"
#endif

namespace {

namespace mou = magctl::presets::mou2002;

struct Args {
  enum class Mode { sim, hardware, comedi } mode = Mode::sim;
  std::string controller = "smc";
  std::string plant = DT2823_HAS_JA ? "ja" : "linear";
  std::string out;
  std::string comedi_device;
  unsigned long long base = 0x240;
  int latency = 2;
  dt2823::TrackOptions track;
};

int usage(const char* why) {
  std::fprintf(stderr, "dt2823-track: %s\n", why);
  std::fprintf(stderr,
               "usage: dt2823-track [--sim | --hardware BASE | --comedi /dev/comediN] [--controller smc|pid]\n"
               "       [--amplitude UM] [--frequency HZ] [--duration S] [--out run.csv] [--fast] [--fifo PRIO]\n"
               "       [--lock-memory] [--plant ja|linear] [--latency N] [--raise-sigint-at K]\n");
  return 1;
}

bool number(const char* text, double& v) {
  char* end = nullptr;
  v = std::strtod(text, &end);
  return end != text && *end == '\0' && std::isfinite(v);
}
bool integer(const char* text, long& v) {
  char* end = nullptr;
  v = std::strtol(text, &end, 0);  // base 0: 0x240 or 576
  return end != text && *end == '\0';
}

void print_summary(const char* what, const Args& a, const dt2823::TrackSummary& s, double final_volts) {
  std::printf("dt2823-track: %s, controller %s, %.3g um at %.3g Hz, %ld of %ld ticks at %.0f Hz\n", what,
              a.controller.c_str(), a.track.amplitude_um, a.track.frequency_hz, s.run, s.planned, a.track.rate_hz);
  if (s.metric_samples > 0)
    std::printf("  RMS error %.4f um, max error %.4f um (from t = %.3f s); saturated %ld ticks\n", s.rms_error_um,
                s.max_error_um, s.metric_from_s, s.saturated);
  else
    std::printf("  no error metric: the run stopped before t = %.3f s; saturated %ld ticks\n", s.metric_from_s,
                s.saturated);
  const auto& L = s.loop;
  if (!a.track.fast)
    std::printf("  loop: wake-up latency p50 %.1f us, p99 %.1f us, max %.1f us; compute p50 %.1f us, p99 %.1f us, "
                "max %.1f us; overruns %ld\n",
                L.wakeup_ns.percentile(50) / 1e3, L.wakeup_ns.percentile(99) / 1e3, double(L.wakeup_ns.max()) / 1e3,
                L.compute_ns.percentile(50) / 1e3, L.compute_ns.percentile(99) / 1e3,
                double(L.compute_ns.max()) / 1e3, L.overruns);
  else
    std::printf("  loop: back to back (--fast); compute p50 %.2f us, max %.1f us\n", L.compute_ns.percentile(50) / 1e3,
                double(L.compute_ns.max()) / 1e3);
  for (const auto& w : L.warnings) std::printf("  warning: %s\n", w.c_str());
  if (s.fault) std::printf("  stopped by a fault: %s\n", std::string(s.fault->what()).c_str());
  if (s.stopped_by_signal) std::printf("  stopped by signal after %ld ticks\n", s.run);
  if (s.shutdown) std::printf("  shutdown: %s\n", std::string(s.shutdown->what()).c_str());
  if (final_volts == final_volts) std::printf("  D/A on exit: %.6f V\n", final_volts);
  else std::printf("  D/A on exit: zero_output %s\n", s.shutdown ? "reported an error (above)" : "written (0 V)");
}

int finish(const char* what, const Args& a, const dt2823::TrackSummary& s, const dt2823::TrackRecord& rec,
           double final_volts) {
  print_summary(what, a, s, final_volts);
  if (!a.out.empty()) {
    if (auto w = dt2823::write_csv(a.out.c_str(), rec); !w.ok()) {
      std::fprintf(stderr, "dt2823-track: %s\n", std::string(w.error().what()).c_str());
      return 1;
    }
    std::printf("  wrote %s (%ld rows)\n", a.out.c_str(), rec.size);
  }
  if (s.fault) return 2;
  if (s.stopped_by_signal) return 130;
  return 0;
}

/// Runs the loop with the chosen controller on `io`; `final_volts` reads the D/A after it.
template <class Io, class FinalVolts>
int run_on(Io& io, const Args& a, const char* what, FinalVolts final_volts) {
  dt2823::TrackRecord rec(dt2823::planned_ticks(a.track), /*keep_rows=*/!a.out.empty());  // rows only for --out
  dt2823::stop_requested = 0;
  if (auto s = dt2823::install_stop_handlers(); !s.ok()) {
    std::fprintf(stderr, "dt2823-track: %s\n", std::string(s.error().what()).c_str());
    return 1;
  }
  if (a.controller == "smc") {
    auto c = firmware::make_thesis_controller<double>();
    if (!c.ok()) return usage(std::string(c.error().what()).c_str());
    const auto s = dt2823::track(io, *c, a.track, rec, &dt2823::stop_requested);
    return finish(what, a, s, rec, final_volts());
  }
  auto design = magctl::suggest_pid(mou::delay_free_state_space<double>(), 0,
                                    magctl::PidSpec<double>{.limits = mou::command_limits<double>()});
  if (!design.ok()) return usage(std::string(design.error().what()).c_str());
  auto c = magctl::Pid<double>::make(design->params);
  if (!c.ok()) return usage(std::string(c.error().what()).c_str());
  const auto s = dt2823::track(io, *c, a.track, rec, &dt2823::stop_requested);
  return finish(what, a, s, rec, final_volts());
}

template <class Plant>
int run_sim(Plant plant, const Args& a, const char* what) {
  dt2823::SimulatedBoardParams<double> bp;
  bp.latency_accesses = a.latency;
  bp.sensor.um_per_volt = a.track.um_per_volt;
  auto board = dt2823::SimulatedBoard<Plant>::make(std::move(plant), bp);
  if (!board.ok()) return usage(std::string(board.error().what()).c_str());
  auto adc = dt2823::Dt2823<dt2823::SimulatedBoard<Plant>>::make(std::move(*board));
  if (!adc.ok()) return usage(std::string(adc.error().what()).c_str());
  if (auto s = adc->start(); !s.ok()) {
    std::fprintf(stderr, "dt2823-track: %s\n", std::string(s.error().what()).c_str());
    return 1;
  }
  return run_on(*adc, a, what, [&] { return adc->io().da_volts(); });
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    const auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    double d = 0;
    long n = 0;
    if (arg == "--sim") a.mode = Args::Mode::sim;
    else if (arg == "--hardware") {
      const char* v = value();
      if (!v || !integer(v, n) || n < 0) return usage("--hardware needs a port base address such as 0x240");
      // Checked here, before any narrowing: 0x1000000000 must not become port 0x0000.
      if (auto s = dt2823::check_port_base(static_cast<unsigned long long>(n)); !s.ok())
        return usage(("--hardware " + std::string(v) + ": " + std::string(s.error().what())).c_str());
      a.mode = Args::Mode::hardware;
      a.base = static_cast<unsigned long long>(n);
    } else if (arg == "--comedi") {
      const char* v = value();
      if (!v) return usage("--comedi needs a device such as /dev/comedi0");
      a.mode = Args::Mode::comedi;
      a.comedi_device = v;
    } else if (arg == "--controller") {
      const char* v = value();
      if (!v || (std::strcmp(v, "smc") != 0 && std::strcmp(v, "pid") != 0)) return usage("--controller is smc or pid");
      a.controller = v;
    } else if (arg == "--plant") {
      const char* v = value();
      if (!v || (std::strcmp(v, "ja") != 0 && std::strcmp(v, "linear") != 0)) return usage("--plant is ja or linear");
      if (!DT2823_HAS_JA && std::strcmp(v, "ja") == 0) return usage("--plant ja: magctl/sim/jiles_atherton.hpp is not available");
      a.plant = v;
    } else if (arg == "--amplitude") {
      const char* v = value();
      if (!v || !number(v, d)) return usage("--amplitude needs a number (um)");
      a.track.amplitude_um = d;
    } else if (arg == "--frequency") {
      const char* v = value();
      if (!v || !number(v, d)) return usage("--frequency needs a number (Hz)");
      a.track.frequency_hz = d;
    } else if (arg == "--duration") {
      const char* v = value();
      if (!v || !number(v, d)) return usage("--duration needs a number (s)");
      a.track.duration_s = d;
    } else if (arg == "--out") {
      const char* v = value();
      if (!v) return usage("--out needs a file name");
      a.out = v;
    } else if (arg == "--fast") a.track.fast = true;
    else if (arg == "--lock-memory") a.track.lock_memory = true;
    else if (arg == "--fifo") {
      const char* v = value();
      if (!v || !integer(v, n) || n < 0 || n > 99) return usage("--fifo needs a priority 0 ... 99");
      a.track.fifo_priority = int(n);
    } else if (arg == "--latency") {
      const char* v = value();
      if (!v || !integer(v, n) || n < 0 || n > 1000000) return usage("--latency needs a count of accesses >= 0");
      a.latency = int(n);
    } else if (arg == "--raise-sigint-at") {
      const char* v = value();
      if (!v || !integer(v, n) || n < 0) return usage("--raise-sigint-at needs a tick index >= 0");
      a.track.raise_sigint_at = n;
    } else {
      return usage(("unknown argument " + std::string(arg)).c_str());
    }
  }
  a.track.rate_hz = mou::sample_rate_hz<double>;  // the controllers are designed at 4 kHz
  if (auto s = dt2823::check(a.track); !s.ok()) return usage(std::string(s.error().what()).c_str());
  if (a.track.fast && a.mode != Args::Mode::sim) return usage("--fast is for --sim only: hardware runs in real time");

  try {
    switch (a.mode) {
      case Args::Mode::sim: {
        if (a.plant == "linear")
          return run_sim(magctl::DiscretePlant<double, 2>::make(mou::delay_free_state_space<double>()).value(), a,
                         "simulated DT2823, linear thesis plant");
#if DT2823_HAS_JA
        auto ja = magctl::sim::JilesAthertonActuator<double>::make(
            magctl::sim::terfenol_actuator<double>(mou::sample_time_s<double>));
        if (!ja.ok()) return usage(std::string(ja.error().what()).c_str());
        return run_sim(std::move(*ja), a, "simulated DT2823, Jiles-Atherton Terfenol-D plant");
#else
        return usage("--plant ja is not available");
#endif
      }
      case Args::Mode::hardware: {
#if DT2823_HAS_PORT_IO
        auto ports = dt2823::LinuxPortIo::open(a.base);
        if (!ports.ok()) {
          std::fprintf(stderr, "dt2823-track: %s\n", std::string(ports.error().what()).c_str());
          return 1;
        }
        auto adc = dt2823::Dt2823<dt2823::LinuxPortIo>::make(std::move(*ports));
        if (!adc.ok()) return usage(std::string(adc.error().what()).c_str());
        if (auto s = adc->start(); !s.ok()) {
          std::fprintf(stderr, "dt2823-track: %s\n", std::string(s.error().what()).c_str());
          return 1;
        }
        char what[48];
        std::snprintf(what, sizeof what, "DT2823 at port base 0x%03llX", a.base);
        return run_on(*adc, a, what, [] { return std::nan(""); });
#else
        return usage("--hardware: port I/O (<sys/io.h>, Linux x86) is not available on this platform");
#endif
      }
      case Args::Mode::comedi: {
#if DT2823_HAS_COMEDI
        dt2823::ComediParams<double> p;
        p.device = a.comedi_device.c_str();
        auto io = dt2823::ComediIo<double>::open(p);
        if (!io.ok()) {
          std::fprintf(stderr, "dt2823-track: %s\n", std::string(io.error().what()).c_str());
          return 1;
        }
        if (auto z = io->zero_output(); !z.ok()) {
          std::fprintf(stderr, "dt2823-track: %s\n", std::string(z.error().what()).c_str());
          return 1;
        }
        const std::string what = "Comedi device " + a.comedi_device;
        return run_on(*io, a, what.c_str(), [] { return std::nan(""); });
#else
        return usage("--comedi: built without comedilib (install libcomedi-dev and re-configure)");
#endif
      }
    }
  } catch (const std::exception& e) {  // the guards have zeroed the output while unwinding
    std::fprintf(stderr, "dt2823-track: %s\n", e.what());
    return 1;
  }
  return 1;
}
