// dt2823-track's loop on the simulated board: it tracks the thesis's 20 µm 50 Hz sine as well as
// a direct simulation of the same plant and controller, and leaves the D/A at 0 V on every way
// out — normal end, a fault in the tick, an exception, SIGINT.
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <stdexcept>
#include <string>

#include <catch2/catch.hpp>

#include <magctl/control/design.hpp>
#include <magctl/control/pid.hpp>
#include <magctl/model/presets/mou2002.hpp>
#include <magctl/model/state_space.hpp>

#include "dt2823/dt2823.hpp"
#include "dt2823/recording_io.hpp"
#include "dt2823/safe_output.hpp"
#include "dt2823/simulated_board.hpp"
#include "dt2823/track.hpp"
#include "firmware/thesis_controller.hpp"
#include "support/check.hpp"
#if __has_include(<magctl/sim/jiles_atherton.hpp>) && __has_include(<magctl/sim/presets/terfenol.hpp>)
#include <magctl/sim/jiles_atherton.hpp>
#include <magctl/sim/presets/terfenol.hpp>
#define DT2823_TEST_JA 1
#endif

using namespace dt2823;
using magctl::test::made;
using magctl::test::mentions;
namespace mou = magctl::presets::mou2002;

namespace {

using LinearPlant = magctl::DiscretePlant<double, 2>;
using Board = SimulatedBoard<LinearPlant>;
using Adapter = Dt2823<Board>;

LinearPlant linear_plant() { return made(LinearPlant::make(mou::delay_free_state_space<double>())); }

Adapter started_adapter(int latency = 2) {
  SimulatedBoardParams<double> p;
  p.latency_accesses = latency;
  auto a = made(Adapter::make(made(Board::make(linear_plant(), p))));
  REQUIRE(a.start().ok());
  return a;
}

TrackOptions fast(double duration_s) {
  TrackOptions o;
  o.fast = true;
  o.duration_s = duration_s;
  return o;
}

/// The same experiment without the board: y = plant.step(c.step(r(k + 1 + h), m(k))), errors
/// r(k) − m(k) from t0 on (one sample of preview for the loop's delay, as track.hpp states). `quantise` applies a 16-bit ±10 V converter written out here
/// (A/D: 217.8 µm/V, nearest count; D/A: ±4 V clamp, nearest count) — an independent
/// statement of what the board does, not the conversions header.
template <class C>
double direct_rms(C c, double amplitude, double f, long ticks, double t0, bool quantise) {
  auto plant = linear_plant();
  const double T = 1.0 / 4000, w = 2 * std::numbers::pi * f;
  const auto q = [](double volts) { return std::clamp(std::round(volts * 3276.8), -32768.0, 32767.0) / 3276.8; };
  const int h = preview_of(c) + 1;
  double y = plant.output(), se = 0;
  long n = 0;
  for (long k = 0; k < ticks; ++k) {
    const double m = quantise ? q(y / 217.8) * 217.8 : y;
    double u = c.step(amplitude * std::sin(w * double(k + h) * T), m);
    if (quantise) u = q(std::clamp(u, -4.0, 4.0));
    if (double(k) * T >= t0 - 0.5 * T) {
      const double e = amplitude * std::sin(w * double(k) * T) - m;
      se += e * e;
      ++n;
    }
    y = plant.step(u);
  }
  return std::sqrt(se / double(n));
}

magctl::Pid<double> thesis_pid() {
  auto d = made(magctl::suggest_pid(mou::delay_free_state_space<double>(), 0,
                                    magctl::PidSpec<double>{.limits = mou::command_limits<double>()}));
  return made(magctl::Pid<double>::make(d.params));
}

/// An AnalogIo that forwards to the adapter and, at read `at`, breaks the board with `breaker`.
template <class Breaker>
struct BreakAt {
  using scalar_type = double;
  Adapter& a;
  long at;
  Breaker breaker;
  long reads = 0;
  magctl::Result<double> read_volts() noexcept {
    if (reads++ == at) breaker(a.io());
    return a.read_volts();
  }
  magctl::Status write_volts(double v) noexcept { return a.write_volts(v); }
  magctl::Status zero_output() noexcept { return a.zero_output(); }
  magctl::Fault faults() const noexcept { return a.faults(); }
};
template <class B>
BreakAt(Adapter&, long, B) -> BreakAt<B>;

}  // namespace

TEST_CASE("the loop on the simulated board tracks 20 µm at 50 Hz like a direct simulation", "[dt2823][track]") {
  const TrackOptions o = fast(1.0);
  const long ticks = planned_ticks(o);
  REQUIRE(ticks == 4000);

  SECTION("thesis sliding-mode controller") {
    auto adc = started_adapter();
    auto c = made(firmware::make_thesis_controller<double>());
    TrackRecord rec(ticks);
    const auto s = track(adc, c, o, rec, nullptr);
    REQUIRE_FALSE(s.fault);
    CHECK(s.run == ticks);
    CHECK(adc.io().da_volts() == 0.0);
    const double quantised = direct_rms(made(firmware::make_thesis_controller<double>()), 20, 50, ticks, 0.5, true);
    const double ideal = direct_rms(made(firmware::make_thesis_controller<double>()), 20, 50, ticks, 0.5, false);
    INFO("board " << s.rms_error_um << " um, direct quantised " << quantised << " um, direct ideal " << ideal << " um");
    // Same plant, controller and converter model: only rounding order differs → within 2 %.
    CHECK(s.rms_error_um == Approx(quantised).epsilon(0.02));
    // Without converters the controller inverts the model it was designed on exactly (the
    // plant is that model): the error is rounding, ~1e-12 µm. So what the board loop shows is
    // the converters': the A/D's LSB is 20/65536 V · 217.8 µm/V = 0.0665 µm, whose uniform
    // rounding error alone has RMS 0.0665/√12 = 0.0192 µm; the loop feeds it back, so the
    // error is larger than that but must stay within a few LSB.
    CHECK(ideal < 1e-6);
    CHECK(s.rms_error_um >= 0.0192 * 0.9);
    CHECK(s.rms_error_um < 3 * 0.0665);
  }
  SECTION("PID from suggest_pid") {
    auto adc = started_adapter();
    auto c = thesis_pid();
    TrackRecord rec(ticks);
    const auto s = track(adc, c, o, rec, nullptr);
    REQUIRE_FALSE(s.fault);
    const double quantised = direct_rms(thesis_pid(), 20, 50, ticks, 0.5, true);
    INFO("board " << s.rms_error_um << " um, direct " << quantised << " um");
    CHECK(s.rms_error_um == Approx(quantised).epsilon(0.02));
    CHECK(adc.io().da_volts() == 0.0);
  }
}

TEST_CASE("every fault in the tick stops the loop with the D/A at 0 V", "[dt2823][track]") {
  const TrackOptions o = fast(0.25);
  struct Case {
    const char* name;
    void (*breaker)(Board&);
    magctl::ErrorCode code;
    const char* says;
  };
  const Case cases[] = {
      {"A/D done stuck low", [](Board& b) { b.stick(0x0, 0x0080, false); }, magctl::ErrorCode::timeout, "A/D done"},
      {"D/A ready stuck low", [](Board& b) { b.stick(0x6, 0x0080, false); }, magctl::ErrorCode::timeout, "D/A ready"},
      {"A/D error bit", [](Board& b) { b.stick(0x0, 0x8000, true); }, magctl::ErrorCode::io_error, "A/D overrun"},
      {"D/A error bit", [](Board& b) { b.stick(0x6, 0x8000, true); }, magctl::ErrorCode::io_error, "D/A error"},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    Dt2823Params<double> p;
    p.wait_reads = 200;
    auto adc = made(Adapter::make(made(Board::make(linear_plant())), p));
    REQUIRE(adc.start().ok());
    BreakAt io{adc, 300, c.breaker};
    auto ctl = made(firmware::make_thesis_controller<double>());
    TrackRecord rec(planned_ticks(o));
    const auto s = track(io, ctl, o, rec, nullptr);
    REQUIRE(s.fault);
    CHECK(s.fault->code == c.code);
    CHECK(mentions(*s.fault, c.says));
    CHECK(s.run <= 301);
    CHECK(s.run >= 300);
    adc.io().unstick();
    CHECK(adc.io().da_volts() == 0.0);
    CHECK(std::abs(rec.u[299]) > 0.0);  // it was driving the actuator before
  }
}

TEST_CASE("an exception unwinding past the guard leaves 0 V", "[dt2823][track]") {
  auto adc = started_adapter();
  try {
    SafeOutput guard(adc);
    REQUIRE(adc.write_volts(3.0).ok());
    REQUIRE(adc.io().da_volts() > 2.9);
    throw std::runtime_error("controller design failed");
  } catch (const std::runtime_error&) {
  }
  CHECK(adc.io().da_volts() == 0.0);
  {
    SafeOutput guard(adc);
    REQUIRE(adc.write_volts(-2.0).ok());
    REQUIRE(guard.trip().ok());
    CHECK(guard.tripped());
    CHECK(adc.io().da_volts() == 0.0);
  }
}

TEST_CASE("SIGINT raised from a tick: the loop stops, D/A at 0 V, the CSV holds every tick run", "[dt2823][track]") {
  REQUIRE(install_stop_handlers().ok());
  stop_requested = 0;
  auto adc = started_adapter();
  auto c = made(firmware::make_thesis_controller<double>());
  TrackOptions o = fast(1.0);
  o.raise_sigint_at = 1234;
  TrackRecord rec(planned_ticks(o));
  const auto s = track(adc, c, o, rec, &stop_requested);
  CHECK(stop_requested == 1);
  stop_requested = 0;
  CHECK(s.stopped_by_signal);
  CHECK_FALSE(s.fault);
  CHECK(s.run == 1235);  // ticks 0 … 1234; the loop reads the flag before tick 1235
  CHECK(adc.io().da_volts() == 0.0);
  CHECK(std::abs(rec.u[1234]) > 0.0);
  const std::string path = "dt2823_sigint_test.csv";
  REQUIRE(write_csv(path.c_str(), rec).ok());
  std::ifstream in(path);
  std::string line, last;
  REQUIRE(std::getline(in, line));
  CHECK(line == "t_s,r_um,y_um,u_v,faults");
  long rows = 0;
  while (std::getline(in, line)) {
    ++rows;
    last = line;
  }
  CHECK(rows == 1235);
  CHECK(last.rfind("0.308500,", 0) == 0);  // t = 1234 / 4000 s
  std::remove(path.c_str());
}

TEST_CASE("without --out the record keeps no rows: no heap per tick, the same metrics streamed", "[dt2823][track]") {
  const TrackOptions o = fast(0.5);
  TrackRecord none(100'000'000, /*keep_rows=*/false);  // 10^8 ticks: 3.3 GB if it kept rows
  CHECK(none.t.capacity() + none.r.capacity() + none.y.capacity() + none.u.capacity() + none.faults.capacity() == 0);
  CHECK_FALSE(write_csv("dt2823_none.csv", none).ok());

  auto a1 = started_adapter();
  auto a2 = started_adapter();
  auto c1 = made(firmware::make_thesis_controller<double>());
  auto c2 = made(firmware::make_thesis_controller<double>());
  TrackRecord kept(planned_ticks(o)), streamed(planned_ticks(o), false);
  const auto s1 = track(a1, c1, o, kept, nullptr);
  const auto s2 = track(a2, c2, o, streamed, nullptr);
  CHECK(s2.run == 2000);
  CHECK(streamed.size == 2000);
  CHECK(s2.metric_from_s == s1.metric_from_s);
  CHECK(s2.metric_samples == s1.metric_samples);
  CHECK(s2.metric_samples == 1000);
  CHECK(s2.rms_error_um == s1.rms_error_um);  // same values, same order of summation
  CHECK(s2.max_error_um == s1.max_error_um);
  CHECK(a2.io().da_volts() == 0.0);
}

TEST_CASE("the loop runs in real time on rt::run_periodic", "[dt2823][track]") {
  auto adc = started_adapter();
  auto c = made(firmware::make_thesis_controller<double>());
  TrackOptions o;
  o.duration_s = 0.05;  // 200 ticks at 4 kHz
  TrackRecord rec(planned_ticks(o));
  const auto s = track(adc, c, o, rec, nullptr);
  REQUIRE_FALSE(s.fault);
  CHECK(s.run == 200);
  CHECK(s.loop.wakeup_ns.count() == 200);
  CHECK(adc.io().da_volts() == 0.0);
}

TEST_CASE("bad track options are refused, naming them", "[dt2823][track]") {
  TrackOptions o;
  o.frequency_hz = 2500;
  auto s = check(o);
  REQUIRE_FALSE(s.ok());
  CHECK(mentions(s.error(), "frequency = 2500"));
  o = {};
  o.duration_s = -1;
  CHECK_FALSE(check(o).ok());
}

#ifdef DT2823_TEST_JA
TEST_CASE("the thesis controller on the simulated board wired to the Jiles-Atherton plant", "[dt2823][track]") {
  using Ja = magctl::sim::JilesAthertonActuator<double>;
  auto board = made(SimulatedBoard<Ja>::make(made(Ja::make(magctl::sim::terfenol_actuator<double>(0.00025)))));
  auto adc = made(Dt2823<SimulatedBoard<Ja>>::make(std::move(board)));
  REQUIRE(adc.start().ok());
  auto c = made(firmware::make_thesis_controller<double>());
  const TrackOptions o = fast(0.5);
  TrackRecord rec(planned_ticks(o));
  const auto s = track(adc, c, o, rec, nullptr);
  REQUIRE_FALSE(s.fault);
  // The controller is designed on the linear model; on the hysteretic plant it does not track
  // (docs/dt2823.md gives the figure). What must hold is the board side: every tick ran, the
  // command stayed finite and inside ±4 V, the D/A ends at 0 V.
  WARN("JA plant: RMS error " << s.rms_error_um << " um, max " << s.max_error_um << " um");
  CHECK(s.run == planned_ticks(o));
  for (long k = 0; k < s.run; ++k) REQUIRE(std::abs(rec.u[std::size_t(k)]) <= 4.0);
  CHECK(std::isfinite(s.rms_error_um));
  CHECK(adc.io().da_volts() == 0.0);
}
#endif

TEST_CASE("each tick is the thesis's sample sequence: trigger, DADAT, convert", "[dt2823][track]") {
  using Rec = RecordingIo<Board>;
  auto adc = made(Dt2823<Rec>::make(Rec(made(Board::make(linear_plant())))));
  REQUIRE(adc.start().ok());
  adc.io().clear();
  auto c = made(firmware::make_thesis_controller<double>());
  TrackOptions o = fast(0.0025);  // 10 ticks
  TrackRecord rec(planned_ticks(o));
  const auto s = track(adc, c, o, rec, nullptr);
  REQUIRE(s.run == 10);
  const auto writes = adc.io().writes();
  // 10 × (SUPCSR ← trigger, DADAT ← u, SUPCSR ← convert), then the zeroing twice (the explicit
  // zero_output and the guard's): DADAT ← 0, SUPCSR ← convert.
  REQUIRE(writes.size() == 10 * 3 + 2 * 2);
  for (long k = 0; k < 10; ++k) {
    const auto i = std::size_t(3 * k);
    CHECK(writes[i] == Access{0xC, 0x0008, true});
    CHECK(writes[i + 1].offset == 0x8);
    CHECK(writes[i + 2] == Access{0xC, 0x0080, true});
    // The word written is the tick's command in two's complement, nearest count.
    const double n = std::round(std::clamp(rec.u[std::size_t(k)], -4.0, 4.0) * 3276.8);
    CHECK(writes[i + 1].value == std::uint16_t(std::int32_t(n) & 0xFFFF));
  }
  for (std::size_t i = 30; i < writes.size(); i += 2) {
    CHECK(writes[i] == Access{0x8, 0x0000, true});
    CHECK(writes[i + 1] == Access{0xC, 0x0080, true});
  }
}
