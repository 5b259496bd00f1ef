#pragma once
// What the production image's two translation units share: production.cpp (the control loop:
// SysTick handler, converters, the step) and production_boot.cpp (building the controller).
#include <optional>

#include "designed_controller.hpp"

namespace production {

/// The controller the SysTick handler runs; empty until firmware_main has built it.
extern std::optional<firmware::ThesisController<float>> controller;

/// Writes `volts` to the D/A (rounded, clamped to its 16 bits).
void write_command(float volts);

#if defined(FIRMWARE_PRODUCTION_REPLAY)
/// The replay variant's commands, and whether the whole recording has been stepped.
extern float commands[];
bool replay_done();
#endif

}  // namespace production
