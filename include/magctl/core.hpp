#pragma once
/// \file core.hpp  Umbrella header of the core layer.
#include "magctl/core/concepts.hpp"
#include "magctl/core/delay_line.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/spectral.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/timing.hpp"
#include "magctl/core/types.hpp"
