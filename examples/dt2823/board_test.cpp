// The DT2823 adapter on the simulated board: the thesis's register sequences (exact writes),
// detection, bounded waits, error bits, conversions at the range edges, the port-I/O backend's
// refusal without privilege, and no heap per sample.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdint>
#include <utility>
#include <vector>

#include <catch2/catch.hpp>

#include <magctl/model/presets/mou2002.hpp>
#include <magctl/model/state_space.hpp>

#include "dt2823/dt2823.hpp"
#include "dt2823/port_io.hpp"
#include "dt2823/recording_io.hpp"
#include "dt2823/simulated_board.hpp"
#include "support/check.hpp"
#include "support/ident_allocations.hpp"

using namespace dt2823;
using magctl::test::made;
using magctl::test::mentions;
namespace mou = magctl::presets::mou2002;

namespace {

using LinearPlant = magctl::DiscretePlant<double, 2>;
using Board = SimulatedBoard<LinearPlant>;
using Recorded = RecordingIo<Board>;

Board board(int latency = 2) {
  SimulatedBoardParams<double> p;
  p.latency_accesses = latency;
  return made(Board::make(made(LinearPlant::make(mou::delay_free_state_space<double>())), p));
}

Dt2823<Recorded> recorded_adapter(int latency = 2, Dt2823Params<double> p = {}) {
  return made(Dt2823<Recorded>::make(Recorded(board(latency)), p));
}

std::vector<Access> w(std::initializer_list<std::pair<std::uint16_t, std::uint16_t>> list) {
  std::vector<Access> v;
  for (auto [o, x] : list) v.push_back({o, x, true});
  return v;
}

}  // namespace

TEST_CASE("the thesis's A/D set-up, sample, D/A set-up, sample and shutdown, write by write", "[dt2823]") {
  auto adc = recorded_adapter(3);
  auto& rec = adc.io();
  REQUIRE(adc.detect().ok());
  rec.clear();

  SECTION("SetADC (msmc.c): pacer, A/D init, list load, clock + channel 1, one entry, preload mux; mux wait") {
    REQUIRE(adc.setup_ad(1).ok());
    CHECK(rec.writes() == w({{0xE, 0xF0D7}, {0xC, 0x2240}, {0x2, 0x8000}, {0x0, 0x0201}, {0x2, 0x0000}, {0xC, 0x0010}}));
    // The reads are ADCSR polls: busy (bit 8) until the 3-access latency has passed, then idle.
    std::vector<Access> reads;
    for (const auto& a : rec.log()) if (!a.write) reads.push_back(a);
    REQUIRE(reads.size() >= 2);
    for (const auto& a : reads) CHECK(a.offset == 0x0);
    for (std::size_t i = 0; i + 1 < reads.size(); ++i) CHECK((reads[i].value & 0x0100) != 0);
    CHECK((reads.back().value & 0x0100) == 0);
    CHECK((reads.back().value & 0x0201) == 0x0201);  // clock enable and channel 1 read back
  }
  SECTION("SetDAC: pacer, D/A init, single channel") {
    REQUIRE(adc.setup_da().ok());
    CHECK(rec.writes() == w({{0xE, 0xF0D7}, {0xC, 0x0020}, {0x6, 0x0100}}));
  }
  SECTION("one A/D sample: trigger, wait for done, read ADDAT") {
    REQUIRE(adc.setup_ad(1).ok());
    rec.clear();
    auto raw = adc.read_ad();
    REQUIRE(raw.ok());
    CHECK(rec.writes() == w({{0xC, 0x0008}}));
    const auto& log = rec.log();
    REQUIRE(log.size() >= 3);
    CHECK(log.back() == Access{0x4, *raw, false});   // ADDAT last
    CHECK((log[log.size() - 2].value & 0x0080) != 0);  // the ADCSR read before it showed done
    CHECK(*raw == 0x8000);                           // plant at rest: 0 µm → 0 V, offset binary
  }
  SECTION("one D/A sample: wait for ready, DADAT, convert; the thesis writes the signed count") {
    REQUIRE(adc.setup_da().ok());
    rec.clear();
    REQUIRE(adc.write_volts(-1.0).ok());
    // −1 V = −3276.8 counts → −3277 → two's complement 0xF333.
    CHECK(rec.writes() == w({{0x8, 0xF333}, {0xC, 0x0080}}));
    CHECK(rec.log().front().offset == 0x6);  // DACSR polled first
    CHECK(rec.inner().da_volts() == Approx(-3277.0 / 3276.8));
  }
  SECTION("ZeroOutput: DADAT ← 0 (two's complement 0 V), convert") {
    REQUIRE(adc.setup_da().ok());
    REQUIRE(adc.write_volts(2.5).ok());
    rec.clear();
    REQUIRE(adc.zero_output().ok());
    CHECK(rec.writes() == w({{0x8, 0x0000}, {0xC, 0x0080}}));
    CHECK(rec.inner().da_volts() == 0.0);
  }
  SECTION("detection: board init, one ADCSR read, the five signature reads") {
    REQUIRE(adc.detect().ok());
    CHECK(rec.writes() == w({{0xC, 0x0001}}));
    std::vector<std::uint16_t> read_offsets;
    for (const auto& a : rec.log()) if (!a.write) read_offsets.push_back(a.offset);
    CHECK(read_offsets == std::vector<std::uint16_t>{0x0, 0x0, 0x2, 0x6, 0xC, 0xE});
  }
}

TEST_CASE("detection fails naming the register whose signature is wrong", "[dt2823]") {
  struct Case { std::uint16_t offset; std::uint16_t bit; bool level; const char* name; };
  // One bit inside each mask flipped against its signature.
  const Case cases[] = {{0x0, 1u << 12, false, "ADCSR"}, {0x2, 1u << 4, false, "CHANCSR"}, {0x6, 1u << 7, false, "DACSR"},
                        {0xC, 1u << 0, true, "SUPCSR"}, {0xE, 1u << 15, false, "TMRCTR"}};
  for (const auto& c : cases) {
    auto adc = made(Dt2823<Board>::make(board()));
    REQUIRE(adc.detect().ok());
    adc.io().stick(c.offset, c.bit, c.level);
    const auto s = adc.detect();
    INFO(c.name);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == magctl::ErrorCode::io_error);
    CHECK(mentions(s.error(), std::string(c.name) + " = "));
    CHECK(mentions(s.error(), "expected"));
  }
  auto absent = made(Dt2823<Board>::make(board()));
  absent.io().set_present(false);
  const auto s = absent.detect();
  REQUIRE_FALSE(s.ok());
  CHECK(mentions(s.error(), "ADCSR = 0xFFFF"));
  CHECK(mentions(s.error(), "nothing at this base address"));
}

TEST_CASE("every wait is bounded: a stuck status bit is a timeout that names it", "[dt2823]") {
  Dt2823Params<double> p;
  p.wait_reads = 50;
  auto adc = made(Dt2823<Board>::make(board(), p));
  REQUIRE(adc.start().ok());

  SECTION("A/D done stuck low: bounded by reads") {
    adc.io().stick(0x0, 0x0080, false);
    auto r = adc.read_volts();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == magctl::ErrorCode::timeout);
    CHECK(mentions(r.error(), "ADCSR bit 7 (A/D done) set not reached after 50 reads"));
    CHECK(mentions(r.error(), "bound: reads"));
    CHECK(magctl::has(adc.faults(), magctl::Fault::sensor_timeout));
  }
  SECTION("mux busy stuck high: setup_ad times out") {
    adc.io().stick(0x0, 0x0100, true);
    const auto s = adc.setup_ad(1);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == magctl::ErrorCode::timeout);
    CHECK(mentions(s.error(), "mux"));
  }
  SECTION("D/A ready stuck low: write_da times out, zero_output still drives 0 V") {
    REQUIRE(adc.write_volts(3.0).ok());
    REQUIRE(adc.io().da_volts() == Approx(3.0).margin(1.0 / 3276.8));
    adc.io().stick(0x6, 0x0080, false);
    const auto s = adc.write_volts(-2.0);
    REQUIRE_FALSE(s.ok());
    CHECK(mentions(s.error(), "DACSR bit 7 (D/A ready) set not reached"));
    CHECK(adc.io().da_volts() == Approx(3.0).margin(1.0 / 3276.8));  // the command was not written
    const auto z = adc.zero_output();
    CHECK_FALSE(z.ok());  // reported ...
    CHECK(adc.io().da_volts() == 0.0);  // ... and done
  }
  SECTION("bounded by time when the read bound is far away") {
    Dt2823Params<double> q;
    q.wait_reads = 2'000'000'000;
    q.min_reads_before_timeout = 1;
    q.wait_timeout_s = 2e-3;
    auto slow = made(Dt2823<Board>::make(board(), q));
    REQUIRE(slow.start().ok());
    slow.io().stick(0x0, 0x0080, false);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = slow.read_ad();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "bound: time"));
    CHECK(s >= 2e-3);
    CHECK(s < 0.5);  // generous: a loaded 2-core machine, but nowhere near the read bound
  }
}

TEST_CASE("error bits are checked in the word that is polled", "[dt2823]") {
  auto adc = made(Dt2823<Board>::make(board(4)));
  REQUIRE(adc.start().ok());
  SECTION("A/D overrun: a second trigger while a conversion is pending") {
    adc.io().write16(0xC, 0x0008);
    auto r = adc.read_ad();
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == magctl::ErrorCode::io_error);
    CHECK(mentions(r.error(), "ADCSR = 0x"));
    CHECK(mentions(r.error(), "A/D overrun or mux error"));
    // A/D init clears it (the thesis's set-up does one).
    REQUIRE(adc.setup_ad(1).ok());
    CHECK(adc.read_ad().ok());
  }
  SECTION("mux error: a trigger while the mux settles") {
    adc.io().write16(0xC, 0x0010);
    auto r = adc.read_ad();
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), "error bit 15"));
  }
  SECTION("D/A error: data written while a conversion runs") {
    adc.io().write16(0xC, 0x0080);
    adc.io().write16(0x8, 0x1234);
    const auto s = adc.write_da(0);
    REQUIRE_FALSE(s.ok());
    CHECK(mentions(s.error(), "DACSR = 0x"));
    CHECK(mentions(s.error(), "D/A error"));
  }
}

TEMPLATE_TEST_CASE("conversions at the range edges, both codings", "[dt2823]", float, double) {
  using S = TestType;
  const ConverterScale<S> ob{S(10), Coding::offset_binary};
  const ConverterScale<S> tc{S(10), Coding::twos_complement};
  const S lsb = S(20.0 / 65536.0);
  // Straight binary: v = raw · 20/65536 − 10 (the thesis); two's complement: int16(raw) · LSB.
  CHECK(counts_to_volts<S>(0x0000, ob) == S(-10));
  CHECK(counts_to_volts<S>(0x8000, ob) == S(0));
  CHECK(counts_to_volts<S>(0xFFFF, ob) == Approx(S(10) - lsb).epsilon(1e-7));
  CHECK(counts_to_volts<S>(0x8000, tc) == S(-10));
  CHECK(counts_to_volts<S>(0x0000, tc) == S(0));
  CHECK(counts_to_volts<S>(0x7FFF, tc) == Approx(S(10) - lsb).epsilon(1e-7));
  bool clipped = true;
  CHECK(volts_to_raw(S(-10), ob, &clipped) == 0x0000);
  CHECK_FALSE(clipped);
  CHECK(volts_to_raw(S(-10), tc) == 0x8000);
  CHECK(volts_to_raw(S(0), ob) == 0x8000);
  CHECK(volts_to_raw(S(0), tc) == 0x0000);
  CHECK(volts_to_raw(S(10) - lsb, ob, &clipped) == 0xFFFF);
  CHECK_FALSE(clipped);
  CHECK(volts_to_raw(S(10) - lsb, tc) == 0x7FFF);
  CHECK(volts_to_raw(S(10), ob, &clipped) == 0xFFFF);  // +10 V is one LSB beyond the range
  CHECK(clipped);
  CHECK(volts_to_raw(S(-12), tc, &clipped) == 0x8000);
  CHECK(clipped);
  CHECK(volts_to_raw(std::numeric_limits<S>::quiet_NaN(), tc, &clipped) == 0x0000);
  CHECK(clipped);
  // Half an LSB rounds to the nearest count; the codings differ in bit 15 only.
  CHECK(volts_to_raw(S(0.49) * lsb, tc) == 0x0000);
  CHECK(volts_to_raw(S(0.51) * lsb, tc) == 0x0001);
  CHECK(volts_to_raw(S(-0.51) * lsb, tc) == 0xFFFF);
  if constexpr (std::is_same_v<S, double>) {
    for (std::uint32_t raw = 0; raw <= 0xFFFF; ++raw) {
      const auto r = std::uint16_t(raw);
      REQUIRE(volts_to_raw(counts_to_volts(r, ob), ob) == r);
      REQUIRE(volts_to_raw(counts_to_volts(r, tc), tc) == r);
      REQUIRE(std::uint16_t(r ^ 0x8000) == volts_to_raw(counts_to_volts(r, ob), tc));
    }
  }
  // The command clamp (±4 V by default) and the D/A range beyond it.
  const CommandClamp<S> c{};
  bool clamped = false;
  CHECK(c.apply(S(5), clamped) == S(4));
  CHECK(clamped);
  CHECK(c.apply(S(-4.5), clamped) == S(-4));
  CHECK(c.apply(S(3.9), clamped) == S(3.9));
  CHECK_FALSE(clamped);
  CHECK(c.apply(std::numeric_limits<S>::quiet_NaN(), clamped) == S(0));
  CHECK(clamped);
}

TEST_CASE("write_volts clamps to ±4 V, then to the D/A range; both report saturation", "[dt2823]") {
  auto adc = made(Dt2823<Board>::make(board()));
  REQUIRE(adc.start().ok());
  REQUIRE(adc.write_volts(7.0).ok());
  CHECK(adc.io().da_volts() == Approx(13107.0 / 3276.8));  // 4 V → round(13107.2) counts
  CHECK(magctl::has(adc.faults(), magctl::Fault::saturated));
  REQUIRE(adc.write_volts(-3.0).ok());
  CHECK_FALSE(magctl::has(adc.faults(), magctl::Fault::saturated));
  Dt2823Params<double> wide;
  wide.clamp = {-12.0, 12.0};
  auto w12 = made(Dt2823<Board>::make(board(), wide));
  REQUIRE(w12.start().ok());
  REQUIRE(w12.write_volts(11.0).ok());
  CHECK(w12.io().da_volts() == Approx(10.0 - 20.0 / 65536.0));
  CHECK(magctl::has(w12.faults(), magctl::Fault::saturated));
  REQUIRE(w12.write_volts(-11.0).ok());
  CHECK(w12.io().da_volts() == -10.0);
}

TEST_CASE("the A/D reads the plant through the sensor gain", "[dt2823]") {
  auto adc = made(Dt2823<Board>::make(board()));
  REQUIRE(adc.start().ok());
  // Hold 1 V for 4000 samples: the delay-free model settles to its DC gain B(1)/F(1).
  for (int k = 0; k < 4000; ++k) REQUIRE(adc.write_volts(1.0).ok());
  const double dc = (7.56088 - 7.5816 + 0.2708) / (1 - 1.2872 + 0.29768);
  const double u = 3277 / 3276.8;  // 1 V is 3276.8 counts: the D/A holds 3277
  auto v = adc.read_volts();
  REQUIRE(v.ok());
  CHECK(*v * 217.8 == Approx(dc * u).margin(217.8 / 3276.8));  // within one A/D LSB, in µm
}

TEST_CASE("make refuses bad parameters, naming them", "[dt2823]") {
  Dt2823Params<double> p;
  p.ad_channel = 4;
  auto r = Dt2823<Board>::make(board(), p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "ad_channel = 4"));
  p = {};
  p.wait_timeout_s = 0;
  r = Dt2823<Board>::make(board(), p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "wait_timeout_s"));
  p = {};
  p.clamp = {1.0, 4.0};
  r = Dt2823<Board>::make(board(), p);
  REQUIRE_FALSE(r.ok());
  CHECK(mentions(r.error(), "contain 0 V"));
  SimulatedBoardParams<double> bp;
  bp.latency_accesses = -1;
  auto b = Board::make(made(LinearPlant::make(mou::delay_free_state_space<double>())), bp);
  REQUIRE_FALSE(b.ok());
  CHECK(mentions(b.error(), "latency_accesses = -1"));
}

TEST_CASE("the recording backend keeps every access up to its capacity, then counts", "[dt2823]") {
  Recorded rec(board(), 4);
  (void)rec.read16(0x0);
  rec.write16(0xA, 0x5A5A);
  CHECK(rec.read16(0xA) == 0x5A5A);
  (void)rec.read16(0x0);
  (void)rec.read16(0x0);
  CHECK(rec.log().size() == 4);
  CHECK(rec.dropped() == 1);
  CHECK(rec.log()[1] == Access{0xA, 0x5A5A, true});
}

TEST_CASE("a sample (read, convert, write) does not allocate", "[dt2823]") {
  auto adc = made(Dt2823<Board>::make(board()));
  REQUIRE(adc.start().ok());
  magctl::test::start_counting_allocations();
  double acc = 0;
  for (int k = 0; k < 1000; ++k) {
    auto v = adc.read_volts();
    acc += v.ok() ? *v : 0;
    (void)adc.write_volts(0.001 * k);
  }
  adc.io().stick(0x0, 0x0080, false);  // the timeout path builds its Error without a heap too
  auto v = adc.read_volts();
  const long n = magctl::test::stop_counting_allocations();
  CHECK_FALSE(v.ok());
  CHECK(acc == acc);
#if MAGCTL_TEST_COUNT_MALLOC
  CHECK(n == 0);
#else
  (void)n;
#endif
}

TEST_CASE("a port base is refused unless it fits 16 bits, is aligned and lies where ISA boards live", "[dt2823]") {
  // What --hardware 0x1000000000 did before: truncated to port 0x0000, the first DMA controller.
  const struct {
    unsigned long long base;
    const char* says;
  } refused[] = {
      {0x1000000000ull, "0x1000000000 does not fit 16 bits"},
      {0x10000, "0x10000 does not fit 16 bits"},
      {0x241, "0x241 must be 16-byte aligned"},
      {0x248, "must be 16-byte aligned"},
      {0x000, "0x000 lies in 0x000 ... 0x0FF, the system board's"},
      {0x0F0, "DMA and interrupt controllers"},
      {0x400, "0x400 must be at most 0x3F0"},
      {0xFFF0, "at most 0x3F0"},
  };
  for (const auto& r : refused) {
    INFO(r.base);
    const auto s = check_port_base(r.base);
    REQUIRE_FALSE(s.ok());
    CHECK(s.error().code == magctl::ErrorCode::invalid_argument);
    CHECK(mentions(s.error(), r.says));
  }
  for (unsigned long long ok : {0x100ull, 0x200ull, 0x240ull, 0x3F0ull}) {
    INFO(ok);
    CHECK(check_port_base(ok).ok());
  }
  CHECK(hex_address(0x240).view() == "0x240");
  CHECK(hex_address(0).view() == "0x000");
  CHECK(hex_address(0x1000000000ull).view() == "0x1000000000");
#if DT2823_HAS_PORT_IO
  // LinuxPortIo applies the same rule before ioperm: no port is asked for.
  auto io = LinuxPortIo::open(0x1000000000ull);
  REQUIRE_FALSE(io.ok());
  CHECK(mentions(io.error(), "LinuxPortIo: port base 0x1000000000 does not fit 16 bits"));
  CHECK_FALSE(mentions(io.error(), "ioperm"));
#endif
}

#if DT2823_HAS_PORT_IO
TEST_CASE("port I/O without the privilege is a clear error, not a crash", "[dt2823]") {
  auto bad = LinuxPortIo::open(0x241);
  REQUIRE_FALSE(bad.ok());
  CHECK(mentions(bad.error(), "16-byte aligned"));
  // Drop to an unprivileged user in a child (this suite may run as root), then ask for 0x240.
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    if (geteuid() == 0 && (setgid(65534) != 0 || setuid(65534) != 0)) _exit(3);
    auto io = LinuxPortIo::open(0x240);
    if (io.ok()) _exit(4);
    std::fprintf(stderr, "unprivileged child: %s\n", io.error().message.c_str());
    // EPERM names the privilege; a kernel or sandbox without port I/O (ENOSYS, as on the
    // machine this was written on) says that instead.
    const bool named = mentions(io.error(), "ioperm(0x0240, 16) failed") &&
                       (mentions(io.error(), "CAP_SYS_RAWIO") || mentions(io.error(), "no port I/O"));
    _exit(named ? 0 : 5);
  }
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));  // no signal (SIGSEGV) in the child
  CHECK(WEXITSTATUS(status) == 0);
}
#endif

static_assert(PortIo<Board>);
static_assert(PortIo<Recorded>);
static_assert(AnalogIo<Dt2823<Board>>);
static_assert(AnalogIo<Dt2823<Recorded, float>>);
#if DT2823_HAS_PORT_IO
static_assert(PortIo<LinuxPortIo>);
#endif

TEST_CASE("float: the adapter and the board in single precision", "[dt2823]") {
  using FPlant = magctl::DiscretePlant<float, 2>;
  using FBoard = SimulatedBoard<FPlant>;
  auto b = made(FBoard::make(made(FPlant::make(mou::delay_free_state_space<float>()))));
  auto adc = made(Dt2823<FBoard, float>::make(std::move(b)));
  REQUIRE(adc.start().ok());
  REQUIRE(adc.write_volts(1.5f).ok());
  CHECK(adc.io().da_volts() == Approx(std::round(1.5 * 3276.8) / 3276.8).epsilon(1e-6));
  auto v = adc.read_volts();
  REQUIRE(v.ok());
  // One step of 1.5 V through D = 7.56088 µm/V: y = 11.34 µm → 0.05207 V at the A/D.
  CHECK(*v == Approx(7.56088 * (4915.0 / 3276.8) / 217.8).margin(1.0 / 3276.8));
  REQUIRE(adc.zero_output().ok());
  CHECK(adc.io().da_volts() == 0.0f);
}
