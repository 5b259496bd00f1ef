#pragma once
// The few board services the firmware example needs (startup.cpp implements them).
#include <cstdint>

namespace board {
inline constexpr std::uint32_t core_clock_hz = 25'000'000;  // MPS2-AN386 FPGA clock
void write(const char* text);                           // semihosting console
void write_hex(std::uint32_t bits);                     // eight hex digits and a newline
[[noreturn]] void exit(int status);                     // semihosting exit with status
void start_systick(std::uint32_t ticks_per_interrupt);
void stop_systick();
}  // namespace board

/// The program, called by the reset handler after start-up; its value is the exit status.
extern "C" int firmware_main();

/// The production image's converters (production.cpp): a DT2823-like 16-bit A/D and D/A,
/// offset binary over ±10 V (presets/mou2002.hpp: 3276.8 counts/V, volts = counts/3276.8 − 10),
/// as two 32-bit memory-mapped registers. The MPS2-AN386 FPGA image leaves 0x4003'0000 –
/// 0x401F'FFFF reserved (between the "extra peripheral" block at 0x4002'0000 and the
/// Ethernet controller at 0x4020'0000; QEMU maps it as an unimplemented device), so the block
/// sits at its start. The image using them is linked and sized, not run.
namespace board::converter {
inline constexpr std::uintptr_t base = 0x4003'0000;
/// Read: bits 15:0 hold the latest conversion of the sensor voltage, offset binary.
inline constexpr std::uintptr_t adc_data = base + 0x0;
/// Write: bits 15:0 set the amplifier command, offset binary (32768 = 0 V).
inline constexpr std::uintptr_t dac_data = base + 0x4;
inline volatile std::uint32_t& reg(std::uintptr_t address) {
  return *reinterpret_cast<volatile std::uint32_t*>(address);
}
}  // namespace board::converter
