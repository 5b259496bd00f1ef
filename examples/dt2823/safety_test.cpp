// Faults the adapter must catch on the simulated board: stuck A/D data bits and a pinned reading
// (stuck_bits.hpp), and a board that vanishes in the middle of a run — each ends the loop with
// 0 V as the last command written.
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include <magctl/model/presets/mou2002.hpp>
#include <magctl/model/state_space.hpp>

#include "dt2823/dt2823.hpp"
#include "dt2823/recording_io.hpp"
#include "dt2823/simulated_board.hpp"
#include "dt2823/stuck_bits.hpp"
#include "dt2823/track.hpp"
#include "firmware/thesis_controller.hpp"
#include "support/check.hpp"

using namespace dt2823;
using magctl::test::made;
using magctl::test::mentions;
namespace mou = magctl::presets::mou2002;

namespace {

using LinearPlant = magctl::DiscretePlant<double, 2>;
using Board = SimulatedBoard<LinearPlant>;
using Recorded = RecordingIo<Board>;

Board board() { return made(Board::make(made(LinearPlant::make(mou::delay_free_state_space<double>())))); }

TrackOptions fast(double duration_s) {
  TrackOptions o;
  o.fast = true;
  o.duration_s = duration_s;
  return o;
}

/// Forwards to an adapter and, before read `at`, does `breaker` to its board.
template <class Adapter, class Breaker>
struct BreakAt {
  using scalar_type = double;
  Adapter& a;
  long at;
  Breaker breaker;
  long reads = 0;
  magctl::Result<double> read_volts() noexcept {
    if (reads++ == at) breaker(a);
    return a.read_volts();
  }
  magctl::Status write_volts(double v) noexcept { return a.write_volts(v); }
  magctl::Status zero_output() noexcept { return a.zero_output(); }
  magctl::Fault faults() const noexcept { return a.faults(); }
};
template <class A, class B>
BreakAt(A&, long, B) -> BreakAt<A, B>;

}  // namespace

TEST_CASE("stuck A/D data bits and a pinned reading stop the loop with 0 V", "[dt2823][safety]") {
  const struct {
    const char* name;
    std::uint16_t mask;
    bool level;
    const char* says;
  } cases[] = {
      {"bit 4 stuck at 0", 0x0010, false, "A/D data bit 4 stuck at 0"},
      {"bit 2 stuck at 1", 0x0004, true, "A/D data bit 2 stuck at 1"},
      {"bit 6 stuck at 1", 0x0040, true, "A/D data bit 6 stuck at 1"},
      // 0xFFFF: +10 V - 1 LSB, 2178 um: the controller saw the actuator far beyond the stroke.
      {"every bit at 1 (pinned at 0xFFFF)", 0xFFFF, true, "A/D reading pinned at 0xFFFF"},
      {"every bit at 0 (pinned at 0x0000)", 0xFFFF, false, "A/D reading pinned at 0x0000"},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    for (bool monitor : {false, true}) {
      INFO("monitor " << monitor);
      Dt2823Params<double> p;
      if (!monitor) p.stuck.window = 0;  // what the adapter did before it watched the codes
      auto adc = made(Dt2823<Board>::make(board(), p));
      REQUIRE(adc.start().ok());
      BreakAt io{adc, 100, [&](auto& a) { a.io().stick(reg::addat, c.mask, c.level); }};
      auto ctl = made(firmware::make_thesis_controller<double>());
      const TrackOptions o = fast(0.5);
      TrackRecord rec(planned_ticks(o));
      const auto s = track(io, ctl, o, rec, nullptr);
      if (!monitor) {
        // Undetected: every tick runs on the wrong readings.
        CHECK_FALSE(s.fault);
        CHECK(s.run == 2000);
        continue;
      }
      REQUIRE(s.fault);
      CHECK(s.fault->code == magctl::ErrorCode::io_error);
      CHECK(mentions(*s.fault, c.says));
      CHECK(s.run < 100 + 2 * 400);  // within two windows of the fault
      CHECK(adc.io().da_volts() == 0.0);
    }
  }
}

TEST_CASE("the pinned reading drove -4 V for the rest of the run before; now it stops within a window", "[dt2823][safety]") {
  for (long window : {0L, 400L}) {
    Dt2823Params<double> p;
    p.stuck.window = window;
    auto adc = made(Dt2823<Board>::make(board(), p));
    REQUIRE(adc.start().ok());
    BreakAt io{adc, 100, [](auto& a) { a.io().stick(reg::addat, 0xFFFF, true); }};
    auto ctl = made(firmware::make_thesis_controller<double>());
    const TrackOptions o = fast(0.5);
    TrackRecord rec(planned_ticks(o));
    const auto s = track(io, ctl, o, rec, nullptr);
    long at_limit = 0;
    for (long k = 100; k < s.run; ++k) at_limit += std::abs(rec.u[std::size_t(k)]) >= 4.0 - 1e-9;
    INFO("window " << window << ": " << at_limit << " of " << s.run - 100 << " ticks at the 4 V limit");
    if (window == 0) CHECK(at_limit > 1800);
    else CHECK(s.run <= 500);
    CHECK(adc.io().da_volts() == 0.0);
  }
}

TEST_CASE("the monitor: the rules at their edges", "[dt2823][safety]") {
  StuckBitParams p{.window = 100, .min_command_span_v = 0.1, .min_changes = 10};
  REQUIRE(check(p, "t").ok());
  const auto run = [&](auto word_of, double cmd_span) {
    StuckBitMonitor m(p);
    magctl::Status last;
    for (int k = 0; k < 100; ++k) {
      m.command(cmd_span * (k % 2));
      const std::uint16_t w = word_of(k);
      last = m.reading(w, signed_count(w, Coding::offset_binary));
      if (k < 99) REQUIRE(last.ok());
    }
    return last;
  };
  const auto ramp = [](int k) { return std::uint16_t(0x8000 + 3 * k); };  // 0 … 297 counts
  CHECK(run(ramp, 1.0).ok());
  CHECK(run([](int) { return std::uint16_t(0x8123); }, 0.05).ok());  // still command: no verdict
  CHECK_FALSE(run([](int) { return std::uint16_t(0x8123); }, 0.1).ok());
  // Bit 5 (32 counts) forced to 0 across a 297-count ramp: 297 >= 4 * 32.
  const auto s5 = run([&](int k) { return std::uint16_t(ramp(k) & ~0x0020); }, 1.0);
  REQUIRE_FALSE(s5.ok());
  CHECK(mentions(s5.error(), "A/D data bit 5 stuck at 0"));
  // Bit 7 (128 counts) forced: 297 < 4 * 128, the span cannot tell.
  CHECK(run([&](int k) { return std::uint16_t(ramp(k) | 0x0080); }, 1.0).ok());
  // A step (few changes) with constant low bits is not a verdict.
  CHECK(run([](int k) { return std::uint16_t(k < 50 ? 0x8000 : 0x8400); }, 1.0).ok());
  CHECK_FALSE(check(StuckBitParams{.window = 10, .min_command_span_v = 0.1, .min_changes = 10}, "t").ok());
  CHECK_FALSE(check(StuckBitParams{.window = 10, .min_command_span_v = 0, .min_changes = 1}, "t").ok());
}

TEST_CASE("a board that vanishes mid-run: named, and 0 V is the last command written", "[dt2823][safety]") {
  auto adc = made(Dt2823<Recorded>::make(Recorded(board(), 1u << 20)));
  REQUIRE(adc.start().ok());
  BreakAt io{adc, 300, [](auto& a) { a.io().inner().set_present(false); }};
  auto ctl = made(firmware::make_thesis_controller<double>());
  const TrackOptions o = fast(0.25);
  TrackRecord rec(planned_ticks(o));
  const auto s = track(io, ctl, o, rec, nullptr);
  REQUIRE(s.fault);
  CHECK(s.run == 300);
  CHECK(mentions(*s.fault, "ADCSR = 0xFFFF while waiting for A/D done: the board does not answer"));
  REQUIRE(s.shutdown);
  CHECK(mentions(*s.shutdown, "DACSR = 0xFFFF"));
  // What the program wrote: the last D/A data word is 0 V, converted; nothing else after the fault.
  const auto writes = adc.io().writes();
  REQUIRE(writes.size() >= 2);
  CHECK(writes.back() == Access{reg::supcsr, bit::da_convert, true});
  long last_data = -1;
  for (std::size_t i = 0; i < writes.size(); ++i)
    if (writes[i].offset == reg::dadat) last_data = long(i);
  REQUIRE(last_data >= 0);
  CHECK(writes[std::size_t(last_data)].value == 0x0000);
  // What the hardware does: the writes went nowhere, the D/A holds the last command it converted.
  const double held = adc.io().inner().da_volts();
  CHECK(held == Approx(rec.u[299]).margin(1e-3));
  CHECK(std::abs(held) > 0.01);
  // Should it answer again, the program's next zero_output reaches it.
  adc.io().inner().set_present(true);
  CHECK(adc.zero_output().ok());
  CHECK(adc.io().inner().da_volts() == 0.0);
}
