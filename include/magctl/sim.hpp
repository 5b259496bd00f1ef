#pragma once
/// \file sim.hpp
/// The simulation layer's per-sample parts: references, sensor noise, converters, the
/// closed-loop and open-loop runners, tracking metrics, and the hysteretic actuators (Jiles–
/// Atherton, Prandtl–Ishlinskii) with the calibrated Terfenol-D preset. Offline fitting
/// (sim/pi_fit.hpp) is included on its own. docs/simulation.md, docs/plants.md,
/// docs/hysteresis.md.

#include "magctl/sim/closed_loop.hpp"
#include "magctl/sim/dead_zone_pi.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/metrics.hpp"
#include "magctl/sim/noise.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "magctl/sim/presets/terfenol.hpp"
#include "magctl/sim/quantiser.hpp"
#include "magctl/sim/reference.hpp"
#include "magctl/sim/thermal_actuator.hpp"
