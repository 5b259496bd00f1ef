// Compile-fail test: an observer must offer every expression the composed controller calls
// (the `Observer` concept of core/concepts.hpp). An observer type without `advance(u, y,
// y_valid)` — the fused sample the controller runs — is refused at the concept check on
// ObserverController's parameter, not deep inside its step(). Without MAGCTL_COMPILE_FAIL the
// observer below has every expression and the controller type is complete; with it, `advance`
// is missing.
// expect-error: satisfaction of [^ ]*Observer<Obs>.*advance
#include <cstddef>

#include "magctl/control/observer_controller.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/model/state_space.hpp"

namespace {
/// A hand-written observer: every expression of `Observer`, `advance` only without the macro.
struct HandWrittenObserver {
  using scalar_type = double;
  using Vector = magctl::Vec<double, 2>;
  using Model = magctl::DiscreteStateSpace<double, 2, 1, 1>;
  static constexpr int state_dim = 2;

  void step(double, double) noexcept {}
#ifndef MAGCTL_COMPILE_FAIL
  void advance(double, double, bool) noexcept {}
#endif
  void correct(double) noexcept {}
  void predict(double) noexcept {}
  [[nodiscard]] const Vector& estimate() const noexcept { return x_; }
  [[nodiscard]] const Vector& prediction() const noexcept { return x_; }
  [[nodiscard]] magctl::Fault faults() const noexcept { return magctl::Fault::none; }
  [[nodiscard]] bool estimate_uses_current_measurement() const noexcept { return false; }
  [[nodiscard]] const Model& model() const noexcept { return *model_; }
  void reset(const Vector& x0) noexcept { x_ = x0; }

  const Model* model_ = nullptr;
  Vector x_ = Vector::Zero();
};

[[maybe_unused]] constexpr std::size_t size =
    sizeof(magctl::ObserverController<HandWrittenObserver, magctl::SlidingModeLaw<double, 2>>);
}  // namespace
