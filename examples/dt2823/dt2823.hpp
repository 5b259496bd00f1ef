#pragma once
// The DT2823 register adapter: detection, the thesis's A/D and D/A set-up, one A/D sample, one
// D/A sample, on any `PortIo` (real ports, the simulated board, a recording wrapper). It models
// `AnalogIo` (analog_io.hpp) through read_volts / write_volts / zero_output.
//
// Sequences (offset: value; docs/dt2823.md has them as tables, with their sources — the thesis
// appendix sine.c / msmc.c and Comedi's dt282x driver):
//   detect()       SUPCSR ← 0x0001 (board init); read ADCSR; then each of ADCSR, CHANCSR, DACSR,
//                  SUPCSR, TMRCTR read once and compared masked with its signature
//   setup_ad(ch)   TMRCTR ← 0xF0D7; SUPCSR ← 0x2240; CHANCSR ← 0x8000; ADCSR ← 0x0200 | ch;
//                  CHANCSR ← 0x0000; SUPCSR ← 0x0010; wait while ADCSR bit 8 (mux busy)
//   setup_da()     TMRCTR ← 0xF0D7; SUPCSR ← 0x0020; DACSR ← 0x0100 | (da_channel << 9)
//   read_ad()      SUPCSR ← 0x0008; wait for ADCSR bit 7 (done); read ADDAT
//   write_da(w)    wait for DACSR bit 7 (ready); DADAT ← w; SUPCSR ← 0x0080
//   zero_output()  as write_da(word of 0 V), but the word and the convert are written even when
//                  the ready wait times out (the thesis's ZeroOutput writes DADAT ← 0 and converts)
//
// What the thesis's programs lacked and this adds: every wait is bounded by `wait_reads` status
// reads AND `wait_timeout_s` seconds (steady clock; counted once `min_reads_before_timeout`
// reads were made, so preemption alone cannot fail a wait), whichever comes first; a miss is an
// Error with code `timeout` naming the register, the bit, the reads made and the time spent;
// every status word is read once per poll and its error bit (ADCSR 15, DACSR 15) checked in the
// same word; a status word of 0xFFFF is a board gone from the bus, said so; commands are clamped
// (±4 V by default) before the converter's own range; read_volts watches the A/D words for
// stuck data bits while the command moves (stuck_bits.hpp).
//
// Per sample (read_ad, write_da, read_volts, write_volts): noexcept, no heap, O(wait) accesses.
#include <chrono>
#include <cstdint>

#include <magctl/core/error.hpp>
#include <magctl/core/status.hpp>

#include "analog_io.hpp"
#include "conversions.hpp"
#include "port_io.hpp"
#include "registers.hpp"
#include "stuck_bits.hpp"

namespace dt2823 {

template <magctl::Scalar S>
struct Dt2823Params {
  int ad_channel = 1;       ///< A/D channel, 0 … 3 (the thesis's sensor is on channel 1)
  int da_channel = 0;       ///< D/A channel, 0 or 1
  ConverterScale<S> ad{};   ///< A/D range and coding: ±10 V, offset binary (the thesis's jumpers)
  ConverterScale<S> da{.coding = Coding::twos_complement};  ///< D/A: ±10 V, two's complement
  CommandClamp<S> clamp{};  ///< command limit before the D/A, ±4 V
  long wait_reads = 100000;     ///< most status reads per wait, ≥ 1
  double wait_timeout_s = 2e-3; ///< most time per wait [s], > 0 (8 sample periods at 4 kHz)
  /// The time bound ends a wait only after this many reads (≥ 1), so a thread descheduled in
  /// the middle of a wait is not mistaken for a hung board: the board gets its reads after
  /// the thread is back.
  long min_reads_before_timeout = 16;
  /// Stuck A/D data bits and a pinned reading while the command moves (stuck_bits.hpp):
  /// read_volts then fails with an io_error naming the bit. `window = 0` turns it off.
  StuckBitParams stuck{};
};

template <PortIo Io, magctl::Scalar S = double>
class Dt2823 {
 public:
  using scalar_type = S;
  using Params = Dt2823Params<S>;

  [[nodiscard]] static magctl::Result<Dt2823> make(Io io, const Params& p = {}) noexcept {
    constexpr const char* who = "Dt2823";
    if (p.ad_channel < 0 || p.ad_channel > 3)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": ad_channel = ", p.ad_channel,
                                " must be 0 ... 3");
    if (p.da_channel < 0 || p.da_channel > 1)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": da_channel = ", p.da_channel,
                                " must be 0 or 1");
    if (p.wait_reads < 1)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": wait_reads = ", p.wait_reads, " must be >= 1");
    if (p.min_reads_before_timeout < 1 || p.min_reads_before_timeout > p.wait_reads)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": min_reads_before_timeout = ",
                                p.min_reads_before_timeout, " must be >= 1 and <= wait_reads = ", p.wait_reads);
    if (!(p.wait_timeout_s > 0) || !(p.wait_timeout_s < 10))
      return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": wait_timeout_s = ", p.wait_timeout_s,
                                " must be > 0 and < 10 s");
    MAGCTL_TRY(check(p.ad, "Dt2823: ad"));
    MAGCTL_TRY(check(p.da, "Dt2823: da"));
    MAGCTL_TRY(check(p.clamp, "Dt2823: clamp"));
    MAGCTL_TRY(check(p.stuck, "Dt2823: stuck"));
    return Dt2823(static_cast<Io&&>(io), p);
  }

  /// Board init, then Comedi's signature test. Error (io_error) names the first register whose
  /// masked value differs, with what it read and what was expected.
  [[nodiscard]] magctl::Status detect() noexcept {
    io_.write16(reg::supcsr, bit::board_init);
    (void)io_.read16(reg::adcsr);
    bool all_ones = true;
    const sequence::Signature* bad = nullptr;
    std::uint16_t bad_value = 0;
    for (const auto& s : sequence::signatures) {
      const std::uint16_t v = io_.read16(s.offset);
      all_ones = all_ones && v == 0xFFFF;
      if (!bad && (v & s.mask) != s.expected) {
        bad = &s;
        bad_value = v;
      }
    }
    if (!bad) return {};
    return magctl::make_error(magctl::ErrorCode::io_error, "Dt2823: no DT2823 detected: ", reg::name(bad->offset), " = ",
                              hex16(bad_value).view(), ", & ", hex16(bad->mask).view(), " = ",
                              hex16(std::uint16_t(bad_value & bad->mask)).view(), ", expected ",
                              hex16(bad->expected).view(),
                              all_ones ? " (every register reads 0xFFFF: nothing at this base address?)" : "");
  }

  /// The thesis's SetADC on `channel` (0 … 3), ending with a bounded wait for the mux.
  [[nodiscard]] magctl::Status setup_ad(int channel) noexcept {
    if (channel < 0 || channel > 3)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "Dt2823::setup_ad: channel = ", channel,
                                " must be 0 ... 3");
    p_.ad_channel = channel;
    io_.write16(reg::tmrctr, sequence::pacer_10us);
    io_.write16(reg::supcsr, sequence::supcsr_ad_setup);
    io_.write16(reg::chancsr, bit::load_list);
    io_.write16(reg::adcsr, std::uint16_t(bit::ad_clock_enable | unsigned(channel)));
    io_.write16(reg::chancsr, 0x0000);
    io_.write16(reg::supcsr, bit::preload_mux);
    return wait(reg::adcsr, bit::mux_busy, false, bit::ad_error, "mux settled", "bit 8 (mux busy) clear");
  }
  [[nodiscard]] magctl::Status setup_ad() noexcept { return setup_ad(p_.ad_channel); }

  /// The thesis's SetDAC: single-channel D/A on `da_channel`.
  [[nodiscard]] magctl::Status setup_da() noexcept {
    io_.write16(reg::tmrctr, sequence::pacer_10us);
    io_.write16(reg::supcsr, bit::da_init);
    io_.write16(reg::dacsr, std::uint16_t(bit::da_single_channel | (unsigned(p_.da_channel) << 9)));
    return {};
  }

  /// detect, setup_ad, setup_da, zero_output: the program's start, the first refusal returned.
  [[nodiscard]] magctl::Status start() noexcept {
    MAGCTL_TRY(detect());
    MAGCTL_TRY(setup_ad());
    MAGCTL_TRY(setup_da());
    return zero_output();
  }

  /// One A/D conversion, software triggered: the raw ADDAT word.
  [[nodiscard]] magctl::Result<std::uint16_t> read_ad() noexcept {
    io_.write16(reg::supcsr, bit::software_trigger);
    if (auto s = wait(reg::adcsr, bit::ad_done, true, bit::ad_error, "A/D done", "bit 7 (A/D done) set"); !s.ok()) {
      faults_ = magctl::Fault::sensor_timeout;
      return s.error();
    }
    faults_ = magctl::Fault::none;
    return io_.read16(reg::addat);
  }

  /// One D/A conversion of the raw word `w`.
  [[nodiscard]] magctl::Status write_da(std::uint16_t w) noexcept {
    MAGCTL_TRY(wait(reg::dacsr, bit::da_ready, true, bit::da_error, "D/A ready", "bit 7 (D/A ready) set"));
    io_.write16(reg::dadat, w);
    io_.write16(reg::supcsr, bit::da_convert);
    return {};
  }

  // ---- AnalogIo ----
  [[nodiscard]] magctl::Result<S> read_volts() noexcept {
    auto raw = read_ad();
    if (!raw.ok()) return raw.error();
    if (auto s = stuck_.reading(*raw, signed_count(*raw, p_.ad.coding)); !s.ok()) return s.error();
    return counts_to_volts(*raw, p_.ad);
  }

  [[nodiscard]] magctl::Status write_volts(S v) noexcept {
    bool clamped = false, clipped = false;
    const S c = p_.clamp.apply(v, clamped);
    const std::uint16_t w = volts_to_raw(c, p_.da, &clipped);
    command_faults_ = clamped || clipped ? magctl::Fault::saturated : magctl::Fault::none;
    stuck_.command(double(c));
    return write_da(w);
  }

  /// The D/A to 0 V. The ready wait is bounded; whether or not it succeeds, DADAT ← 0 V and
  /// SUPCSR ← convert are written, so a board whose ready bit hangs still gets the command.
  [[nodiscard]] magctl::Status zero_output() noexcept {
    const magctl::Status ready = wait(reg::dacsr, bit::da_ready, true, bit::da_error, "D/A ready", "bit 7 (D/A ready) set");
    io_.write16(reg::dadat, raw_word(0, p_.da.coding));
    io_.write16(reg::supcsr, bit::da_convert);
    return ready;
  }

  [[nodiscard]] magctl::Fault faults() const noexcept { return faults_ | command_faults_; }
  [[nodiscard]] const Params& params() const noexcept { return p_; }
  [[nodiscard]] Io& io() noexcept { return io_; }
  [[nodiscard]] const Io& io() const noexcept { return io_; }

 private:
  Dt2823(Io&& io, const Params& p) noexcept : io_(static_cast<Io&&>(io)), p_(p), stuck_(p.stuck) {}

  /// Polls `offset` until (word & want) is set (`level` true) or clear (false); each word read
  /// once, its `error_bit` checked first. Bounded by p_.wait_reads reads and p_.wait_timeout_s.
  [[nodiscard]] magctl::Status wait(std::uint16_t offset, std::uint16_t want, bool level, std::uint16_t error_bit,
                                    const char* what, const char* condition) noexcept {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const auto limit = std::chrono::duration<double>(p_.wait_timeout_s);
    std::uint16_t v = 0;
    long reads = 0;
    bool out_of_time = false;
    while (reads < p_.wait_reads) {
      v = io_.read16(offset);
      ++reads;
      // No status word of the configured board reads all ones (ADCSR: gain 0, channel <= 3;
      // DACSR: channel <= 1): it is the floating bus of a board that is not there.
      if (v == 0xFFFF)
        return magctl::make_error(magctl::ErrorCode::io_error, "Dt2823: ", reg::name(offset),
                                  " = 0xFFFF while waiting for ", what,
                                  ": the board does not answer (every bit reads 1: gone from the bus?)");
      if (v & error_bit)
        return magctl::make_error(magctl::ErrorCode::io_error, "Dt2823: ", reg::name(offset), " = ", hex16(v).view(),
                                  ": error bit 15 set (", offset == reg::adcsr ? "A/D overrun or mux error" : "D/A error",
                                  ") while waiting for ", what);
      if (((v & want) != 0) == level) return {};
      if (reads >= p_.min_reads_before_timeout && clock::now() - t0 > limit) {
        out_of_time = true;
        break;
      }
    }
    const double us = std::chrono::duration<double, std::micro>(clock::now() - t0).count();
    return magctl::make_error(magctl::ErrorCode::timeout, "Dt2823: timeout waiting for ", what, ": ", reg::name(offset),
                              " ", condition, " not reached after ", reads, " reads in ", us, " us (bound: ",
                              out_of_time ? "time, " : "reads, ", p_.wait_reads, " reads / ", p_.wait_timeout_s * 1e6,
                              " us); last ", reg::name(offset), " = ", hex16(v).view());
  }

  Io io_;
  Params p_;
  magctl::Fault faults_ = magctl::Fault::none;
  magctl::Fault command_faults_ = magctl::Fault::none;
  StuckBitMonitor stuck_;
};

}  // namespace dt2823
