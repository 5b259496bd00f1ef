// The production-shaped firmware image (magctl-firmware.elf, the one whose size is checked),
// control loop: the SysTick interrupt, at the design's sample rate, reads the measurement from
// the A/D register, computes the command with the thesis's composed controller (observer +
// sliding mode + ±4 V, float) and writes it to the D/A register (board.hpp,
// board::converter). The reference is the thesis's 50 Hz, 20 µm sine, one period tabulated
// offline (thesis_design.hpp, written by `magctl-firmware-host design`). The controller is
// built at boot by production_boot.cpp.
#include <cstdint>

#include "board.hpp"
#include "production.hpp"
#include "thesis_design.hpp"
#if defined(FIRMWARE_PRODUCTION_REPLAY)
#include "replay_data.hpp"
#endif

namespace production {

std::optional<firmware::ThesisController<float>> controller;

void write_command(float volts) {
  const float c = volts * design::dac_counts_per_volt + design::dac_zero_counts;
  std::uint32_t counts = 0;  // also for NaN, which the controller never returns
  if (c >= 65535.0f) {
    counts = 65535;
  } else if (c > 0.0f) {
    counts = static_cast<std::uint32_t>(c + 0.5f);
  }
  board::converter::reg(board::converter::dac_data) = counts;
}

}  // namespace production

namespace {

int phase = 0;  // index into the reference period

/// A/D counts → measured displacement, µm.
float measurement_um(std::uint32_t counts) {
  return static_cast<float>(counts & 0xFFFFu) * design::adc_um_per_count + design::adc_um_offset;
}

}  // namespace

/// The controller step the size report measures: everything one sample costs.
extern "C" [[gnu::noinline, gnu::flatten]] float magctl_control_step(float r, float y) {
  return production::controller->step(r, y);
}

#if !defined(FIRMWARE_PRODUCTION_REPLAY)
extern "C" void systick_handler() {
  const float y = measurement_um(board::converter::reg(board::converter::adc_data));
  const float r = design::reference[phase];
  phase = phase + 1 == design::reference_period ? 0 : phase + 1;
  production::write_command(magctl_control_step(r, y));
}
#else
// magctl-firmware-production-replay.elf: the same image and step, but the reference and the
// measurement come from the recorded sequence (replay_data.hpp) instead of the table and the
// A/D, so that QEMU can run it and the host compare its commands (ctest
// firmware_production_qemu_matches_host).
namespace production {
float commands[replay::length];
volatile int next_sample = 0;
bool replay_done() { return next_sample >= replay::length; }
}  // namespace production

extern "C" void systick_handler() {
  const int k = production::next_sample;
  if (k >= replay::length) return;
  (void)measurement_um;
  (void)phase;
  const float u = magctl_control_step(replay::reference[k], replay::measurement[k]);
  production::write_command(u);
  production::commands[k] = u;
  production::next_sample = k + 1;
}
#endif
