// The dt2823: and comedi: rigs (hardware_rigs.hpp) on the simulated DT2823: the spelling, the
// timing rule of docs/timing.md with the board's latency, pacing and overruns, NaN on an A/D
// timeout, the error and 0 V on repeated timeouts, a vanished board and stuck A/D bits, and the
// real paths' refusals on a machine without port I/O or a Comedi device.
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>

#include <catch2/catch.hpp>

#include "dt2823/recording_io.hpp"
#include "dt2823/simulated_board.hpp"
#include "hardware_rigs.hpp"
#include "support/check.hpp"

using namespace magctl::commission;
using magctl::test::made;
using magctl::test::mentions;

namespace {

/// y(k + 1) = gain · u(k − delay) [µm]: a plant whose reply to a command is known exactly.
struct DelayPlant {
  using scalar_type = double;
  double gain = 50;
  int delay = 0;
  std::array<double, 16> line{};
  double y = 0;
  double step(double u) noexcept {
    for (std::size_t i = line.size() - 1; i > 0; --i) line[i] = line[i - 1];
    line[0] = u;
    y = gain * line[std::size_t(delay)];
    return y;
  }
  [[nodiscard]] double output() const noexcept { return y; }
  void reset() noexcept {
    line = {};
    y = 0;
  }
};
static_assert(magctl::Plant<DelayPlant>);

using Board = dt2823::SimulatedBoard<DelayPlant>;
using Recorded = dt2823::RecordingIo<Board>;

HardwareRigOptions quiet(bool pace = false) {
  HardwareRigOptions o;
  o.pace = pace;
  o.report = nullptr;
  return o;
}

dt2823::Dt2823Params<double> short_waits() {
  dt2823::Dt2823Params<double> p;
  p.wait_reads = 200;  // a stuck bit times out after 200 reads, not 2 ms
  return p;
}

auto sim_rig(int delay, const HardwareRigOptions& o = quiet(), int latency = 2) {
  dt2823::SimulatedBoardParams<double> bp;
  bp.latency_accesses = latency;
  auto board = made(Board::make(DelayPlant{.delay = delay}, bp));
  return made(make_dt2823_rig(std::move(board), o, "dt2823:sim", short_waits()));
}

Board& board_of(PacedAnalogRig<dt2823::Dt2823<Board>>& rig) { return rig.io().io(); }

}  // namespace

TEST_CASE("the spelling: TARGET[@RATE][,um_per_v=G][,limit_v=L][,timeouts=N]", "[commission][hardware]") {
  const auto d = made(parse_hardware_spelling("0x240"));
  CHECK(d.target == "0x240");
  CHECK(d.options.rate_hz == 4000);
  CHECK(d.options.um_per_volt == 217.8);
  CHECK(d.options.limit_v == 4);
  CHECK(d.options.timeouts_in_a_row == 3);
  const auto s = made(parse_hardware_spelling("0x300@10000,um_per_v=100,limit_v=2,timeouts=5"));
  CHECK(s.target == "0x300");
  CHECK(s.options.rate_hz == 10000);
  CHECK(s.options.um_per_volt == 100);
  CHECK(s.options.limit_v == 2);
  CHECK(s.options.timeouts_in_a_row == 5);
  CHECK(made(parse_hardware_spelling("/dev/comedi0@2000")).target == "/dev/comedi0");
  const struct {
    const char* arg;
    const char* says;
  } bad[] = {
      {"0x240@fast", "@fast: the rate must be a number"},
      {"0x240@0", "rate 0 Hz must be 1 ... 100000"},
      {"0x240@1e6", "must be 1 ... 100000"},
      {"@4000", "the port base or device is missing"},
      {"0x240,gain=3", "unknown option 'gain'"},
      {"0x240,um_per_v", "expected um_per_v=G"},
      {"0x240,um_per_v=0", "um_per_v = 0 must be finite and non-zero"},
      {"0x240,limit_v=5", "limit_v = 5 must be > 0 and <= 4"},
      {"0x240,timeouts=0", "timeouts = 0 must be 1 ... 1000"},
      {"0x240,timeouts=2.5", "must be a whole number"},
  };
  for (const auto& b : bad) {
    INFO(b.arg);
    auto r = parse_hardware_spelling(b.arg);
    REQUIRE_FALSE(r);
    CHECK(mentions(r.error(), b.says));
  }
}

TEST_CASE("timing rule: a step in u(k) is in the reply of apply(u(k)), y(k + 1), plus the board's delay", "[commission][hardware]") {
  for (int delay : {0, 1, 3}) {
    INFO("plant delay " << delay);
    auto rig = sim_rig(delay);
    CHECK(rig->info().sample_rate_hz == 4000);
    CHECK(rig->info().u_min == -4);
    CHECK(rig->info().u_max == 4);
    CHECK(rig->info().u_unit == "V");
    CHECK(rig->info().y_unit == "um");
    // Row j of a record holds u(j) and y(j), y(j) the reply of apply(u(j − 1)) (docs/timing.md).
    constexpr int k0 = 10, n = 30;
    double y[n + 1] = {};
    double u[n + 1] = {};
    y[0] = *rig->apply(0.0);  // the session's first reply, to the rest command
    for (int j = 0; j < n; ++j) {
      u[j] = j >= k0 ? 1.0 : 0.0;
      auto r = rig->apply(u[j]);
      REQUIRE(r);
      y[j + 1] = *r;
    }
    // 1 V through the 16-bit D/A, 50 um/V, 217.8 um/V to the 16-bit A/D and back: 50 um within 1 LSB.
    const double lsb_um = 217.8 * 20.0 / 65536;
    for (int j = 0; j <= n; ++j) {
      INFO("row " << j);
      if (j < k0 + 1 + delay) CHECK(std::abs(y[j]) <= lsb_um);
      else CHECK(y[j] == Approx(50).margin(lsb_um));
    }
    CHECK(board_of(*rig).da_volts() == Approx(1.0).margin(1e-3));
  }
}

TEST_CASE("commands beyond the range are clipped; a rig at rest reads rest; destruction leaves 0 V", "[commission][hardware]") {
  auto o = quiet();
  o.limit_v = 2;
  auto rig = sim_rig(0, o);
  CHECK(*rig->apply(3.0) == Approx(100).margin(0.07));  // clipped to 2 V: 100 um
  CHECK(board_of(*rig).da_volts() == Approx(2.0).margin(1e-3));
  CHECK(*rig->apply(std::nan("")) == Approx(0).margin(0.07));  // a non-finite command: rest
  CHECK(rig->samples() == 2);
}

TEST_CASE("paced: one apply per period on an absolute grid; a missed period is counted, not fatal", "[commission][hardware]") {
  SECTION("400 samples at 4 kHz take 0.1 s") {
    auto rig = sim_rig(0, quiet(true));
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < 400; ++k) REQUIRE(rig->apply(0.5 * std::sin(0.05 * k)));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    CHECK(s >= 0.0999);
    CHECK(s < 0.1 + 0.05 + 0.0025 * double(rig->overruns()));  // a loaded machine overruns, it does not drift
  }
  SECTION("the caller takes 3 ms between samples at 1 kHz: every sample overruns, every sample is answered") {
    auto o = quiet(true);
    o.rate_hz = 1000;
    std::FILE* report = std::tmpfile();
    REQUIRE(report != nullptr);
    o.report = report;
    {
      auto rig = sim_rig(0, o);
      REQUIRE(rig->apply(1.0));
      for (int k = 1; k < 6; ++k) {
        std::this_thread::sleep_for(std::chrono::milliseconds(3));
        auto y = rig->apply(1.0);
        REQUIRE(y);
        CHECK(*y == Approx(50).margin(0.07));
      }
      CHECK(rig->overruns() == 5);
      CHECK(rig->max_late_ns() >= 1'900'000);  // 3 ms between writes, a 1 ms period: ≥ 2 ms late
      CHECK_FALSE(rig->faulted());
    }
    std::rewind(report);
    char line[256] = {};
    REQUIRE(std::fgets(line, sizeof line, report) != nullptr);
    std::fclose(report);
    CHECK(std::string(line).find("dt2823:sim: 6 samples at 1000 Hz, 5 overruns") == 0);
  }
}

TEST_CASE("an A/D timeout is NaN for that sample; the next sample reads again", "[commission][hardware]") {
  auto rig = sim_rig(0);
  REQUIRE(*rig->apply(1.0) == Approx(50).margin(0.07));
  board_of(*rig).stick(dt2823::reg::adcsr, dt2823::bit::ad_done, false);  // the sensor does not answer
  auto y = rig->apply(1.0);
  REQUIRE(y);
  CHECK(std::isnan(*y));
  CHECK(rig->sensor_timeouts() == 1);
  board_of(*rig).unstick();
  y = rig->apply(0.5);
  REQUIRE(y);  // no A/D overrun from the conversion that timed out: the A/D was set up again
  CHECK(*y == Approx(25).margin(0.07));
  // Timeouts that are not in a row never fault the rig.
  for (int i = 0; i < 5; ++i) {
    board_of(*rig).stick(dt2823::reg::adcsr, dt2823::bit::ad_done, false);
    REQUIRE(rig->apply(0.5));
    board_of(*rig).unstick();
    REQUIRE(std::isfinite(*rig->apply(0.5)));
  }
  CHECK(rig->sensor_timeouts() == 6);
  CHECK_FALSE(rig->faulted());
}

TEST_CASE("repeated A/D timeouts: an Error naming the sample, 0 V commanded, the rig faulted for good", "[commission][hardware]") {
  auto rig = sim_rig(0);
  for (int k = 0; k < 5; ++k) REQUIRE(rig->apply(1.5));
  board_of(*rig).stick(dt2823::reg::adcsr, dt2823::bit::ad_done, false);
  CHECK(std::isnan(*rig->apply(1.5)));  // sample 5
  CHECK(std::isnan(*rig->apply(1.5)));  // sample 6
  auto e = rig->apply(1.5);             // sample 7: the third in a row
  REQUIRE_FALSE(e);
  CHECK(e.error().code == magctl::ErrorCode::timeout);
  CHECK(mentions(e.error(), "dt2823:sim: sample 7: A/D read, the last timeout in a row allowed (0 V commanded): "
                            "Dt2823: timeout waiting for A/D done"));
  CHECK(board_of(*rig).da_volts() == 0.0);
  CHECK(rig->faulted());
  auto again = rig->apply(1.0);
  REQUIRE_FALSE(again);
  CHECK(mentions(again.error(), "sample 7"));
  CHECK(board_of(*rig).da_volts() == 0.0);
}

TEST_CASE("the board vanishes: an Error naming the sample and the board, 0 V the last command written", "[commission][hardware]") {
  auto board = made(Board::make(DelayPlant{}));
  auto rig = made(make_dt2823_rig(Recorded(std::move(board), 1u << 16), quiet(), "dt2823:sim", short_waits()));
  for (int k = 0; k < 20; ++k) REQUIRE(rig->apply(-0.456));
  rig->io().io().inner().set_present(false);
  auto e = rig->apply(-0.456);
  REQUIRE_FALSE(e);
  CHECK(mentions(e.error(), "dt2823:sim: sample 20: D/A write (0 V written, unconfirmed): "
                            "Dt2823: DACSR = 0xFFFF while waiting for D/A ready: the board does not answer"));
  const auto writes = rig->io().io().writes();
  REQUIRE(writes.size() >= 2);
  CHECK(writes[writes.size() - 2] == dt2823::Access{dt2823::reg::dadat, 0x0000, true});
  CHECK(writes.back() == dt2823::Access{dt2823::reg::supcsr, dt2823::bit::da_convert, true});
  // The hardware keeps what it last converted: no software reaches a board that is not there.
  CHECK(rig->io().io().inner().da_volts() == Approx(-0.456).margin(1e-3));
  rig->io().io().inner().set_present(true);
  CHECK_FALSE(rig->apply(0.0));  // faulted for good
  rig.reset();                   // the destructor zeroes again, and now reaches it
}

TEST_CASE("stuck A/D data bits through the rig: an Error and 0 V", "[commission][hardware]") {
  auto rig = sim_rig(0);
  board_of(*rig).stick(dt2823::reg::addat, 0x0008, true);  // bit 3 stuck at 1
  std::int64_t k = 0;
  magctl::Result<double> y = 0.0;
  for (; k < 2000 && y; ++k) y = rig->apply(0.5 * std::sin(2 * 3.14159265358979 * 50 * double(k) / 4000));
  REQUIRE_FALSE(y);
  CHECK(mentions(y.error(), "A/D data bit 3 stuck at 1"));
  CHECK(k < 1000);
  CHECK(board_of(*rig).da_volts() == 0.0);
}

TEST_CASE("the real paths refuse clearly where there is no board", "[commission][hardware]") {
  const struct {
    const char* arg;
    const char* says;
  } bad[] = {
      {"0x1000000000@4000", "port base 0x1000000000 does not fit 16 bits"},
      {"0x20", "system board's ports"},
      {"0x241", "must be 16-byte aligned"},
      {"base", "'base': the port base must be a number such as 0x240"},
      {"-0x240", "must be a number"},
      {"0x240@-5", "must be 1 ... 100000"},
  };
  for (const auto& b : bad) {
    INFO(b.arg);
    auto r = open_dt2823_rig(b.arg);
    REQUIRE_FALSE(r);
    CHECK(mentions(r.error(), b.says));
  }
#if DT2823_HAS_PORT_IO
  // This machine, like CI, grants no port I/O (ENOSYS in a sandbox, EPERM without root): refused
  // at ioperm, before any port is touched.
  auto r = open_dt2823_rig("0x240@4000");
  if (r) {
    WARN("this machine grants port I/O and a DT2823 answered at 0x240: its refusal is not tested");
    return;
  }
  CHECK(mentions(r.error(), "LinuxPortIo: ioperm(0x0240, 16) failed"));
  CHECK((mentions(r.error(), "no port I/O") || mentions(r.error(), "CAP_SYS_RAWIO") || mentions(r.error(), "no DT2823 detected")));
#endif
  auto c = open_comedi_rig("/dev/comedi-missing@4000");
  REQUIRE_FALSE(c);
#if MAGCTL_HARDWARE_RIG_COMEDI
  CHECK(mentions(c.error(), "comedi_open(/dev/comedi-missing) failed"));
#else
  CHECK(mentions(c.error(), "built without comedilib"));
#endif
}
