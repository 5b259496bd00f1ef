#pragma once
// A register model of the DT2823, so the adapter and the program run on a host: the same
// adapter code drives it and the real board (a `PortIo`, port_io.hpp).
//
// What it models (docs/dt2823.md, "The simulated board"):
// - power-up / board-init contents that pass Comedi's detection (ADCSR & 0xFFF0 = 0x7C00,
//   CHANCSR & 0xF0F0 = 0x70F0, DACSR & 0x7C93 = 0x7C90, SUPCSR & 0xF8FF = 0,
//   TMRCTR & 0xFF00 = 0xF000): the unused bits read as ones, control bits as written;
// - status bits that take time, counted in register accesses (`latency_accesses`): mux busy
//   (ADCSR 8) after SUPCSR ← preload mux; A/D done (ADCSR 7) after a software trigger; D/A
//   ready (DACSR 7) after SUPCSR ← D/A convert;
// - error bits: ADCSR 15 on an overrun (a trigger while a conversion is pending or its result
//   unread) or a mux error (a trigger while the mux is busy); DACSR 15 on a D/A write or convert
//   while not ready. A/D init, D/A init and board init clear them;
// - faults for tests: bits of any register stuck at 0 or 1 (`stick`), an absent board (every
//   read 0xFFFF, the floating ISA bus);
// - the analog side: the D/A's converted word (in its coding) is the plant's input in volts,
//   one `plant.step` per conversion (the command is held for a sample period); an A/D
//   conversion on the wired channel reads plant.output() / sensor gain (µm → V) in the A/D's
//   coding, rounded and clamped like the real converter; other channels read 0 V.
//
// Per access: O(1), noexcept, no heap (a plant step on a D/A convert).
#include <array>
#include <cstdint>

#include <magctl/core/concepts.hpp>
#include <magctl/core/error.hpp>

#include "conversions.hpp"
#include "registers.hpp"

namespace dt2823 {

template <magctl::Scalar S>
struct SimulatedBoardParams {
  int latency_accesses = 2;          ///< accesses until done / ready / mux idle, ≥ 0
  ConverterScale<S> ad{};            ///< the A/D's range and coding (offset binary by default)
  ConverterScale<S> da{.coding = Coding::twos_complement};  ///< the D/A's (two's complement)
  SensorScale<S> sensor{};           ///< µm per volt between the plant's output and the A/D
  int sensor_channel = 1;            ///< the A/D channel the sensor is wired to, 0 … 3
};

template <magctl::Plant P>
class SimulatedBoard {
 public:
  using scalar_type = typename P::scalar_type;
  using S = scalar_type;
  using Params = SimulatedBoardParams<S>;

  [[nodiscard]] static magctl::Result<SimulatedBoard> make(P plant, const Params& p = {}) noexcept {
    if (p.latency_accesses < 0)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "SimulatedBoard: latency_accesses = ",
                                p.latency_accesses, " must be >= 0");
    if (p.sensor_channel < 0 || p.sensor_channel > 3)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "SimulatedBoard: sensor_channel = ",
                                p.sensor_channel, " must be 0 ... 3 (4 differential channels)");
    MAGCTL_TRY(check(p.ad, "SimulatedBoard: ad"));
    MAGCTL_TRY(check(p.da, "SimulatedBoard: da"));
    MAGCTL_TRY(check(p.sensor, "SimulatedBoard: sensor"));
    return SimulatedBoard(static_cast<P&&>(plant), p);
  }

  // ---- PortIo ----
  [[nodiscard]] std::uint16_t read16(std::uint16_t offset) noexcept {
    ++accesses_;
    if (!present_) return 0xFFFF;
    update();
    std::uint16_t v = 0;
    switch (offset) {
      case reg::adcsr:
        v = std::uint16_t(0x7C00 | (adcsr_ & writable_adcsr) | (mux_busy_ ? bit::mux_busy : 0) |
                          (ad_done_ ? bit::ad_done : 0) | (ad_error_ ? bit::ad_error : 0));
        break;
      case reg::chancsr: v = std::uint16_t(0x70F0 | (chancsr_ & 0x800F)); break;
      case reg::addat:
        v = addat_;
        ad_done_ = false;
        ad_unread_ = false;
        break;
      case reg::dacsr:
        v = std::uint16_t(0x7C10 | (dacsr_ & writable_dacsr) | (da_ready_ ? bit::da_ready : 0) |
                          (da_error_ ? bit::da_error : 0));
        break;
      case reg::dadat: v = dadat_; break;
      case reg::diodat: v = diodat_; break;
      case reg::supcsr: v = 0; break;
      case reg::tmrctr: v = std::uint16_t(0xF000 | (tmrctr_ & 0x0FFF)); break;
      default: v = 0xFFFF; break;
    }
    const std::size_t i = slot(offset);
    if (i < stuck_mask_.size()) v = std::uint16_t((v & ~stuck_mask_[i]) | stuck_value_[i]);
    return v;
  }

  void write16(std::uint16_t offset, std::uint16_t value) noexcept {
    ++accesses_;
    if (!present_) return;
    update();
    switch (offset) {
      case reg::adcsr: adcsr_ = value; break;
      case reg::chancsr: chancsr_ = value; break;
      case reg::dacsr: dacsr_ = value; break;
      case reg::dadat:
        if (!da_ready_) da_error_ = true;
        dadat_ = value;
        break;
      case reg::diodat: diodat_ = value; break;
      case reg::tmrctr: tmrctr_ = value; break;
      case reg::supcsr: supervise(value); break;
      default: break;
    }
  }

  // ---- faults for tests ----
  /// Bits `mask` of register `offset` read as `level` from now on (until `unstick`).
  void stick(std::uint16_t offset, std::uint16_t mask, bool level) noexcept {
    const std::size_t i = slot(offset);
    if (i >= stuck_mask_.size()) return;
    stuck_mask_[i] = std::uint16_t(stuck_mask_[i] | mask);
    stuck_value_[i] = level ? std::uint16_t(stuck_value_[i] | mask) : std::uint16_t(stuck_value_[i] & ~mask);
  }
  void unstick() noexcept {
    stuck_mask_ = {};
    stuck_value_ = {};
  }
  /// An absent board: reads 0xFFFF, ignores writes.
  void set_present(bool present) noexcept { present_ = present; }

  // ---- what the analog side sees (read-only) ----
  /// The D/A's output in volts: the last converted word.
  [[nodiscard]] S da_volts() const noexcept { return counts_to_volts(da_out_, params_.da); }
  [[nodiscard]] std::uint16_t da_word() const noexcept { return da_out_; }
  [[nodiscard]] std::int64_t da_conversions() const noexcept { return da_conversions_; }
  [[nodiscard]] std::int64_t ad_conversions() const noexcept { return ad_conversions_; }
  [[nodiscard]] std::int64_t accesses() const noexcept { return accesses_; }
  [[nodiscard]] const P& plant() const noexcept { return plant_; }
  [[nodiscard]] const Params& params() const noexcept { return params_; }

 private:
  static constexpr std::uint16_t writable_adcsr = 0x027F;  // clock enable, irq enable, gain, channel
  static constexpr std::uint16_t writable_dacsr = 0x0763;  // channel, single, irq, clock, DIO enables

  SimulatedBoard(P&& plant, const Params& p) noexcept : plant_(static_cast<P&&>(plant)), params_(p) {
    board_init();
    da_out_ = raw_word(0, params_.da.coding);
  }

  [[nodiscard]] static constexpr std::size_t slot(std::uint16_t offset) noexcept {
    return (offset & 1u) || offset > reg::tmrctr ? 8 : offset / 2u;
  }

  /// Status bits that have waited long enough become true.
  void update() noexcept {
    if (mux_busy_ && accesses_ >= mux_free_at_) mux_busy_ = false;
    if (ad_pending_ && accesses_ >= ad_done_at_) {
      ad_pending_ = false;
      ad_done_ = true;
      ad_unread_ = true;
    }
    if (!da_ready_ && accesses_ >= da_ready_at_) da_ready_ = true;
  }

  void board_init() noexcept {
    adcsr_ = chancsr_ = dacsr_ = dadat_ = diodat_ = tmrctr_ = 0;
    addat_ = raw_word(0, params_.ad.coding);
    mux_busy_ = ad_pending_ = ad_done_ = ad_unread_ = ad_error_ = da_error_ = false;
    da_ready_ = true;
  }

  void supervise(std::uint16_t v) noexcept {
    if (v & bit::board_init) {
      board_init();
      return;
    }
    const std::int64_t later = accesses_ + params_.latency_accesses;
    if (v & bit::ad_init) {
      ad_pending_ = ad_done_ = ad_unread_ = ad_error_ = false;
    }
    if (v & bit::da_init) {
      da_error_ = false;
      da_ready_ = true;
    }
    if (v & bit::preload_mux) {
      mux_busy_ = params_.latency_accesses > 0;
      mux_free_at_ = later;
    }
    if (v & bit::software_trigger) {
      if (mux_busy_ || ad_pending_ || ad_unread_) ad_error_ = true;
      addat_ = sample(adcsr_ & bit::ad_channel_mask);
      ++ad_conversions_;
      ad_done_ = ad_unread_ = false;
      ad_pending_ = true;
      ad_done_at_ = later;
      update();
    }
    if (v & bit::da_convert) {
      if (!da_ready_) da_error_ = true;
      da_out_ = dadat_;
      ++da_conversions_;
      (void)plant_.step(counts_to_volts(da_out_, params_.da));
      da_ready_ = params_.latency_accesses == 0;
      da_ready_at_ = later;
    }
  }

  [[nodiscard]] std::uint16_t sample(unsigned channel) const noexcept {
    const S volts = int(channel) == params_.sensor_channel ? params_.sensor.to_volts(S(plant_.output())) : S(0);
    return volts_to_raw(volts, params_.ad);
  }

  P plant_;
  Params params_;
  std::uint16_t adcsr_ = 0, chancsr_ = 0, addat_ = 0, dacsr_ = 0, dadat_ = 0, diodat_ = 0, tmrctr_ = 0;
  std::uint16_t da_out_ = 0;
  std::array<std::uint16_t, 8> stuck_mask_{}, stuck_value_{};
  bool present_ = true;
  bool mux_busy_ = false, ad_pending_ = false, ad_done_ = false, ad_unread_ = false, ad_error_ = false;
  bool da_ready_ = true, da_error_ = false;
  std::int64_t accesses_ = 0, mux_free_at_ = 0, ad_done_at_ = 0, da_ready_at_ = 0;
  std::int64_t ad_conversions_ = 0, da_conversions_ = 0;
};

}  // namespace dt2823
