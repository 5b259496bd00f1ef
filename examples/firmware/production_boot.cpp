// The production image's start: builds the controller from the constants designed offline
// (thesis_design.hpp) through the library's validating factories (designed_controller.hpp),
// then starts the control loop (production.cpp).
//
// firmware_main is flattened: every call in it is inlined, so the compiler sees the factories'
// checks applied to the constexpr constants and evaluates them; a check that cannot fail is
// dropped with its error path (message text, number formatting, the Error copies), which is
// most of the factories' code. A constant that breaks a rule keeps its error path: the image
// then writes the factory's message and stops with status 2 at boot, with the D/A at 0 V
// (ctest firmware_refuses_bad_design builds and runs such an image). This lives in its own
// translation unit so that the flattening does not change how the step is compiled.
#include <cstdint>

#include "board.hpp"
#include "production.hpp"
#include "thesis_design.hpp"
#if defined(FIRMWARE_PRODUCTION_REPLAY)
#include "replay_data.hpp"
#endif

namespace {

/// SysTick reload for the design's sample time; the counter is 24 bits wide.
constexpr std::uint32_t ticks_per_sample =
    static_cast<std::uint32_t>(float(board::core_clock_hz) * design::controller.sample_time + 0.5f);
static_assert(ticks_per_sample >= 1 && ticks_per_sample <= (1u << 24), "sample time out of SysTick's range");

}  // namespace

extern "C" [[gnu::flatten]] int firmware_main() {
  production::write_command(0.0f);  // 0 V until the loop runs
  auto made = firmware::make_designed_controller(design::controller);
  if (!made.ok()) {  // a constant the factories refuse: stay at 0 V and report
    board::write(made.error().message.c_str());
    board::write("\n");
    return 2;
  }
  production::controller.emplace(*made);
  board::start_systick(ticks_per_sample);
#if !defined(FIRMWARE_PRODUCTION_REPLAY)
  for (;;) asm volatile("wfi");
#else
  while (!production::replay_done()) asm volatile("wfi");
  board::stop_systick();
  production::write_command(0.0f);
  for (int k = 0; k < replay::length; ++k)
    board::write_hex(__builtin_bit_cast(std::uint32_t, production::commands[k]));
  return 0;
#endif
}
