#pragma once
/// \file ident.hpp  Umbrella header of the identification layer (without the NLopt-based
/// prediction-error estimator ident/pem.hpp, which is opt-in; its types, ident/pem_types.hpp,
/// are included).
#include "magctl/ident/arx.hpp"
#include "magctl/ident/data.hpp"
#include "magctl/ident/difference.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/online_arx.hpp"
#include "magctl/ident/online_pi.hpp"
#include "magctl/ident/rls.hpp"
#include "magctl/ident/streaming_arx.hpp"
#include "magctl/ident/pem_types.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/ident/quality.hpp"
