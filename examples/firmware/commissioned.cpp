// The commissioned image (magctl-firmware-commissioned.elf): the controller that magctl-commission
// wrote for the simulated Terfenol-D rig (commissioned/controller.json), turned into
// commissioned_controller.hpp by `magctl-commission --emit-header` — a LearningController<float,
// MaxPeriod, MaxFilter, QHalf> with MaxPeriod the memory's period — built at boot through
// LearningController::make and run in the SysTick handler at the file's sample rate: the A/D
// register gives the measurement, one period of the 20 µm sine the controller was verified on
// gives the reference (tabulated at boot), the command goes to the D/A register (board.hpp).
// No heap (no_heap.cpp), no exceptions; libc's abort is replaced by startup.cpp's.
//
// With FIRMWARE_COMMISSIONED_REPLAY (magctl-firmware-commissioned-replay.elf) the same step runs
// on a recorded (r, y) sequence instead (commissioned_replay.hpp, made by
// magctl-firmware-commissioned-host data from a magctl-track trace) and main prints every command
// as float bits, then the guard's period count and last energy, for ctest
// firmware_commissioned_qemu_matches_host.
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>

#include "board.hpp"
#include "commissioned_controller.hpp"
#if defined(FIRMWARE_COMMISSIONED_REPLAY)
#include "commissioned_replay.hpp"
#endif

namespace {

// The period ring lives here, in .bss: 2 bit_ceil(MaxPeriod + QHalf + 2) floats.
std::optional<commissioned::Controller> controller;

/// SysTick reload for the file's sample rate; the counter is 24 bits wide.
constexpr std::uint32_t ticks_per_sample =
    static_cast<std::uint32_t>(float(board::core_clock_hz) / commissioned::sample_rate_hz + 0.5f);
static_assert(ticks_per_sample >= 1 && ticks_per_sample <= (1u << 24), "sample rate out of SysTick's range");

#if !defined(FIRMWARE_COMMISSIONED_REPLAY)
// The converters of the simulated rig (examples/commission/rigs/terfenol.json, "quantisation"):
// 16-bit offset binary over ±10 V, 217.8 µm/V — the DT2823-like pair of board.hpp.
constexpr float counts_per_volt = 3276.8f;
constexpr float adc_um_per_count = 217.8f / counts_per_volt;
constexpr float adc_um_offset = -217.8f * 10.0f;
constexpr float dac_zero_counts = 32768.0f;

// The reference the controller was commissioned and verified on: 20 µm about 0 at the memory's
// fundamental; one period, whole samples (as the memory's period is for this file).
constexpr float amplitude_um = 20.0f;
constexpr float samples_per_period = commissioned::sample_rate_hz / commissioned::reference_hz;
constexpr int reference_period = static_cast<int>(samples_per_period + 0.5f);
static_assert(reference_period >= 2 && reference_period <= 4096, "one reference period must be tabulable");
static_assert(samples_per_period - static_cast<float>(reference_period) < 1e-3f &&
                  static_cast<float>(reference_period) - samples_per_period < 1e-3f,
              "the reference's period must be whole samples for the table");
float reference[reference_period];
int phase = 0;

void write_command(float volts) {
  const float c = volts * counts_per_volt + dac_zero_counts;
  std::uint32_t counts = 0;  // also for NaN, which the controller never returns
  if (c >= 65535.0f) {
    counts = 65535;
  } else if (c > 0.0f) {
    counts = static_cast<std::uint32_t>(c + 0.5f);
  }
  board::converter::reg(board::converter::dac_data) = counts;
}
#else
float commands[commissioned_replay::length];
volatile int next_sample = 0;
#endif

}  // namespace

/// The controller step the size report measures: everything one sample costs.
extern "C" [[gnu::noinline, gnu::flatten]] float magctl_control_step(float r, float y) { return controller->step(r, y); }

#if !defined(FIRMWARE_COMMISSIONED_REPLAY)
extern "C" void systick_handler() {
  const auto counts = board::converter::reg(board::converter::adc_data) & 0xFFFFu;
  const float y = static_cast<float>(counts) * adc_um_per_count + adc_um_offset;
  const float r = reference[phase];
  phase = phase + 1 == reference_period ? 0 : phase + 1;
  write_command(magctl_control_step(r, y));
}
#else
extern "C" void systick_handler() {
  const int k = next_sample;
  if (k >= commissioned_replay::length) return;
  commands[k] = magctl_control_step(commissioned_replay::reference[k], commissioned_replay::measurement[k]);
  next_sample = k + 1;
}
#endif

extern "C" [[gnu::flatten]] int firmware_main() {
#if !defined(FIRMWARE_COMMISSIONED_REPLAY)
  write_command(0.0f);  // 0 V until the loop runs
  for (int i = 0; i < reference_period; ++i)
    reference[i] = amplitude_um * std::sin(2.0f * std::numbers::pi_v<float> * static_cast<float>(i) / samples_per_period);
#endif
  auto made = commissioned::make();
  if (!made.ok()) {  // a constant LearningController's rules refuse: stay at 0 V and report
    board::write(made.error().message.c_str());
    board::write("\n");
    return 2;
  }
  controller.emplace(*made);
  board::start_systick(ticks_per_sample);
#if !defined(FIRMWARE_COMMISSIONED_REPLAY)
  for (;;) asm volatile("wfi");
#else
  while (next_sample < commissioned_replay::length) asm volatile("wfi");
  board::stop_systick();
  for (float u : commands) board::write_hex(__builtin_bit_cast(std::uint32_t, u));
  // The guard's bookkeeping, which the commands do not show while it stays quiet: the periods it
  // has counted (the period's length rounded up to an int64) and the last period's error energy
  // (a sum divided by that length as a float).
  board::write("guard periods ");
  board::write_hex(static_cast<std::uint32_t>(controller->state().periods));
  board::write("guard energy ");
  board::write_hex(__builtin_bit_cast(std::uint32_t, controller->state().period_energy));
  return 0;
#endif
}
