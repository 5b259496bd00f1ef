#pragma once
/// \file magctl.hpp
/// Everything whose per-sample path is allocation-free, and cheap to include: core, the
/// per-sample model headers (polynomials, state space, transfer functions, filters), observe
/// and control. Nothing costly is instantiated by including it; a polynomial's `is_stable()`
/// is the O(n²) Schur–Cohn test, and `roots()` compiles an eigenvalue solver only when called.
///
/// Offline headers are not included here; include them where they are used:
/// | header                        | what                                                    |
/// |-------------------------------|---------------------------------------------------------|
/// | magctl/model/analysis.hpp     | poles, state-space stability, controllability, gains    |
/// | magctl/model/discretise.hpp   | ZOH and Tustin discretisation and their inverses        |
/// | magctl/model/realisation.hpp  | transfer function → state space (dead time as states)   |
/// | magctl/model/presets/mou2002.hpp | the thesis's models and numbers                      |
/// | magctl/model.hpp              | the whole model layer (all of the above)                |
/// | magctl/ident.hpp, ident/…     | least squares, RLS, prediction, model quality           |
/// | magctl/ident/pem.hpp          | prediction-error models (needs NLopt: magctl::nlopt)    |
#include "magctl/core.hpp"
#include "magctl/model/filter.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/observe.hpp"
#include "magctl/control.hpp"
