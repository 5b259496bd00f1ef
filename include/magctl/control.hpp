#pragma once
/// \file control.hpp  Umbrella header of the control layer.
#include "magctl/control/error_feedback.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/control/variable_gain_smc.hpp"
