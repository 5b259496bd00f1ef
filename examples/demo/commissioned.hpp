#pragma once
// The demo's first section: the actuator commissioned the way a user with any actuator does it
// (docs/commissioning.md): magctl-commission's procedure on the simulated Terfenol-D rig, then
// the written controller tracking 15, 20 and 30 um at 50 Hz. Compiled in its own translation
// unit (commissioned.cpp) beside the thesis's experiment.
#include <string>

namespace demo {

/// Prints the section on stdout (progress on stderr) and writes DIR/commissioning/…; returns 0,
/// or 1 with the reason on stderr.
int run_commissioning(const std::string& out_dir);

/// The actuator warming up: commissioned cold for 20 um about 10 um, the fixed and the adaptive
/// controller files run 60 s on the thermal actuator (docs/adaptive.md); writes DIR/warming/….
int run_warming(const std::string& out_dir);

}  // namespace demo
