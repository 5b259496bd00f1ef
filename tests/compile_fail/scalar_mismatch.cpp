// Compile-fail test: an observer-based controller must compute in one scalar type. Without
// MAGCTL_COMPILE_FAIL a float observer meets a float law; with it, a float observer is
// composed with a double sliding-mode law and the controller's static_assert rejects it.
// expect-error: observer and law must use the same scalar type
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/observe/luenberger.hpp"

namespace {
#ifdef MAGCTL_COMPILE_FAIL
using LawScalar = double;
#else
using LawScalar = float;
#endif

[[maybe_unused]] bool make_controller() {
  using namespace magctl;
  namespace mou = presets::mou2002;
  auto obs = LuenbergerObserver<float, 2>::make(mou::delay_free_state_space<float>(), Vec<float, 2>(0.16f, 0.54f));
  auto law = SlidingModeLaw<LawScalar, 2>::make(mou::delay_free_state_space<LawScalar>(), {});
  if (!obs || !law) return false;
  using C = ObserverController<LuenbergerObserver<float, 2>, SlidingModeLaw<LawScalar, 2>>;
  return C::make(*obs, *law, AmplitudeLimiter<float>{}).ok();
}
}  // namespace
