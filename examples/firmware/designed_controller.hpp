#pragma once
// The thesis's controller as a set of numbers, and the one place that turns the numbers into a
// controller. The replay image and the host compute the numbers (thesis_controller.hpp); the
// production image gets them from the header magctl-firmware-host writes (`design` mode), so
// it carries no pole placement, no realisation and no expf/sinf. Either way the controller is
// built by the library's validating factories: a wrong constant is refused at boot with an
// Error, exactly as a wrong design would be on the host.
#include <magctl/control/observer_controller.hpp>
#include <magctl/control/sliding_mode.hpp>
#include <magctl/core/error.hpp>
#include <magctl/model/state_space.hpp>
#include <magctl/observe/luenberger.hpp>

namespace firmware {

/// Everything the composed controller is made from: the discrete model x(k+1) = A x + B u,
/// y = C x + D u (sample time T), the predictor observer gain L, the sliding-mode law
/// (surface λ with the library's defaults otherwise: n = 2, integral, τ = 0, trapezoid;
/// switching K ψ(S/φ)) and the ±limits. Plain values, so a generated `constexpr` instance sits
/// in flash (.rodata) and costs no start-up code.
template <magctl::Scalar S>
struct ControllerDesign {
  S a[2][2];
  S b[2];
  S c[2];
  S d;
  S sample_time;  ///< T, s
  S l[2];         ///< observer gain L (predictor form): eig(A − L C) inside the unit circle
  S lambda;       ///< surface bandwidth λ, 1/s
  S switching_gain;
  S boundary_layer;  ///< φ of the boundary layer ψ = sat(S/φ) (the switching function is a type)
  S u_min, u_max;    ///< command limits, V
};

/// The law's switching function is part of its type: the boundary layer sat(S/φ). Nothing of
/// sign or tanh is compiled in, and the reference needs no ring (D ≠ 0: no preview).
template <magctl::Scalar S>
using ThesisLaw = magctl::SlidingModeLaw<S, 2, magctl::Saturation>;
template <magctl::Scalar S>
using ThesisController = magctl::ObserverController<magctl::LuenbergerObserver<S, 2>, ThesisLaw<S>>;

/// Builds the controller of `k` through DiscreteStateSpace::make, LuenbergerObserver::make
/// (stable error dynamics), SlidingModeLaw::make (surface, switching, equivalent control with
/// its minimum-phase check) and make_observer_controller (limits); the first refusal is
/// returned.
template <magctl::Scalar S>
[[nodiscard]] magctl::Result<ThesisController<S>> make_designed_controller(const ControllerDesign<S>& k) noexcept {
  magctl::Mat<S, 2, 2> a;
  a << k.a[0][0], k.a[0][1], k.a[1][0], k.a[1][1];
  magctl::Vec<S, 2> b, l;
  b << k.b[0], k.b[1];
  l << k.l[0], k.l[1];
  magctl::RowVec<S, 2> c;
  c << k.c[0], k.c[1];
  magctl::Mat<S, 1, 1> d;
  d << k.d;
  auto model = magctl::DiscreteStateSpace<S, 2>::make(a, b, c, d, k.sample_time);
  if (!model) return model.error();
  auto observer = magctl::LuenbergerObserver<S, 2>::make(*model, l);
  if (!observer) return observer.error();
  typename ThesisLaw<S>::Params p;
  p.surface.lambda = k.lambda;
  p.surface.sample_time = k.sample_time;
  p.switching.gain = k.switching_gain;
  p.switching.boundary_layer = k.boundary_layer;
  auto law = ThesisLaw<S>::make(*model, p);
  if (!law) return law.error();
  return magctl::make_observer_controller(*observer, *law, magctl::Limits<S>{k.u_min, k.u_max});
}

}  // namespace firmware
