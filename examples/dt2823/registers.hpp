#pragma once
// The DT2823's register map (16-bit registers at offsets from the base address) and the bits
// the adapter and the simulated board use. Sources: the thesis appendix (sine.c, msmc.c) and
// Comedi's dt282x driver, read as documentation. docs/dt2823.md has the table.
#include <cstdint>

namespace dt2823::reg {

inline constexpr std::uint16_t adcsr = 0x0;    ///< A/D control/status
inline constexpr std::uint16_t chancsr = 0x2;  ///< channel-gain list control/status
inline constexpr std::uint16_t addat = 0x4;    ///< A/D data
inline constexpr std::uint16_t dacsr = 0x6;    ///< D/A control/status
inline constexpr std::uint16_t dadat = 0x8;    ///< D/A data
inline constexpr std::uint16_t diodat = 0xA;   ///< digital I/O data
inline constexpr std::uint16_t supcsr = 0xC;   ///< supervisory control/status
inline constexpr std::uint16_t tmrctr = 0xE;   ///< pacer timer/counter

/// The register's name, for messages ("ADCSR"); "?" for an offset that is not a register.
[[nodiscard]] constexpr const char* name(std::uint16_t offset) noexcept {
  switch (offset) {
    case adcsr: return "ADCSR";
    case chancsr: return "CHANCSR";
    case addat: return "ADDAT";
    case dacsr: return "DACSR";
    case dadat: return "DADAT";
    case diodat: return "DIODAT";
    case supcsr: return "SUPCSR";
    case tmrctr: return "TMRCTR";
    default: return "?";
  }
}

}  // namespace dt2823::reg

namespace dt2823::bit {

// ADCSR
inline constexpr std::uint16_t ad_error = 1u << 15;        ///< A/D error (overrun, mux)
inline constexpr std::uint16_t ad_clock_enable = 1u << 9;
inline constexpr std::uint16_t mux_busy = 1u << 8;
inline constexpr std::uint16_t ad_done = 1u << 7;
inline constexpr std::uint16_t ad_done_irq = 1u << 6;
inline constexpr std::uint16_t ad_gain_mask = 0x0030;
inline constexpr std::uint16_t ad_channel_mask = 0x000F;
// CHANCSR
inline constexpr std::uint16_t load_list = 1u << 15;
inline constexpr std::uint16_t list_count_mask = 0x000F;
// DACSR
inline constexpr std::uint16_t da_error = 1u << 15;
inline constexpr std::uint16_t da_channel_mask = 0x0600;
inline constexpr std::uint16_t da_single_channel = 1u << 8;
inline constexpr std::uint16_t da_ready = 1u << 7;
inline constexpr std::uint16_t da_ready_irq = 1u << 6;
inline constexpr std::uint16_t da_clock = 1u << 5;
// SUPCSR (write: command strobes)
inline constexpr std::uint16_t clear_dma_done = 1u << 13;
inline constexpr std::uint16_t buffer_b = 1u << 9;
inline constexpr std::uint16_t da_convert = 1u << 7;
inline constexpr std::uint16_t ad_init = 1u << 6;
inline constexpr std::uint16_t da_init = 1u << 5;
inline constexpr std::uint16_t preload_mux = 1u << 4;
inline constexpr std::uint16_t software_trigger = 1u << 3;
inline constexpr std::uint16_t board_init = 1u << 0;

}  // namespace dt2823::bit

namespace dt2823::sequence {

/// TMRCTR ← 0xF0D7: prescale 0, 255 − 40 → a 40 × 250 ns = 10 µs pacer ("100 kHz").
inline constexpr std::uint16_t pacer_10us = 0xF0D7;
/// SUPCSR ← 0x2240: clear DMA done, buffer B, A/D init.
inline constexpr std::uint16_t supcsr_ad_setup = bit::clear_dma_done | bit::buffer_b | bit::ad_init;

/// Detection (Comedi's dt282x probe): after SUPCSR ← board init and one ADCSR read, each
/// register read masked must equal its signature.
struct Signature {
  std::uint16_t offset, mask, expected;
};
inline constexpr Signature signatures[] = {
    {reg::adcsr, 0xFFF0, 0x7C00}, {reg::chancsr, 0xF0F0, 0x70F0}, {reg::dacsr, 0x7C93, 0x7C90},
    {reg::supcsr, 0xF8FF, 0x0000}, {reg::tmrctr, 0xFF00, 0xF000},
};

}  // namespace dt2823::sequence
