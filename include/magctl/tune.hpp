#pragma once
/// \file tune.hpp
/// The tune/ layer: controller tuning by NLopt over simulated scenarios (opt-in: link
/// magctl::nlopt). tune/tune.hpp is the generic search, tune/controllers.hpp the PID and
/// sliding-mode front ends.
#include "magctl/tune/controllers.hpp"
#include "magctl/tune/tune.hpp"
