// Compile-fail test: how the variable-gain law computes the nominal control Um is a type,
// NominalModel or NominalObserver; any other type is refused when the law is instantiated (it
// used to be an enum that `make` checked at run time). Without MAGCTL_COMPILE_FAIL the law is
// made with NominalObserver; with it, with an unrelated type.
// expect-error: Nominal must be NominalModel or NominalObserver
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/model/presets/mou2002.hpp"

namespace {
#ifdef MAGCTL_COMPILE_FAIL
struct NominalFromSomewhereElse {};
using Nominal = NominalFromSomewhereElse;
#else
using Nominal = magctl::NominalObserver;
#endif

[[maybe_unused]] bool make_law() {
  using namespace magctl;
  using Law = VariableGainSlidingModeLaw<double, 2, Sign, Nominal>;
  return Law::make(presets::mou2002::delay_free_state_space<double>(), {}).ok();
}
}  // namespace
