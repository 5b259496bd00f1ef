// Compile-fail test: the order n of a sliding surface is a template parameter, so an order the
// surface cannot build (n outside 1..3) is refused when the type is instantiated, not by `make`
// at run time. Without MAGCTL_COMPILE_FAIL a third-order surface is made; with it, a fourth.
// expect-error: SlidingSurface: Order .the relative degree n. must be 1, 2 or 3
#include "magctl/control/sliding_surface.hpp"

namespace {
#ifdef MAGCTL_COMPILE_FAIL
constexpr int order = 4;
#else
constexpr int order = 3;
#endif

[[maybe_unused]] bool make_surface() { return magctl::SlidingSurface<double, order>::make({}).ok(); }
}  // namespace
