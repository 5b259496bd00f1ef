#pragma once
/// \file model.hpp  Umbrella header of the model layer: the per-sample headers (polynomial,
/// state_space, filter, transfer_function) and the offline ones (realisation, discretise,
/// analysis, presets/mou2002), which instantiate eigenvalue solvers and matrix functions when
/// their functions are used. magctl/magctl.hpp includes only the per-sample ones.
#include "magctl/model/polynomial.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/discretise.hpp"
#include "magctl/model/analysis.hpp"
#include "magctl/model/presets/mou2002.hpp"
