// Every component models its role (core/concepts.hpp), in float and in double.
//
// The checks are static_asserts: this file failing to compile is the test failing. The
// negative checks make sure the concepts discriminate (a concept every type satisfies would
// prove nothing). The one TEST_CASE exists so the file builds and runs as test_static_concepts.

#include <catch2/catch.hpp>

#include <cstdint>
#include <type_traits>

#include "magctl/control/adaptive_learning.hpp"
#include "magctl/control/compensated.hpp"
#include "magctl/control/control_law.hpp"
#include "magctl/control/equivalent_control.hpp"
#include "magctl/control/error_feedback.hpp"
#include "magctl/control/limiter.hpp"
#include "magctl/control/mrac.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/pid_incremental.hpp"
#include "magctl/control/repetitive.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/control/sliding_sector.hpp"
#include "magctl/control/sliding_surface.hpp"
#include "magctl/control/super_twisting.hpp"
#include "magctl/control/switching.hpp"
#include "magctl/control/variable_gain_smc.hpp"
#include "magctl/core/concepts.hpp"
#include "magctl/ident/online_arx.hpp"
#include "magctl/ident/online_pi.hpp"
#include "magctl/ident/rls.hpp"
#include "magctl/ident/streaming_arx.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/control/learning_controller.hpp"
#include "magctl/model/transfer_function.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/sim/jiles_atherton.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"
#include "magctl/sim/reference.hpp"

using namespace magctl;

namespace {

/// Every expression of `Observer` but `advance`: the concept must refuse it.
template <Scalar S>
struct ObserverWithoutAdvance {
  using scalar_type = S;
  using Vector = Vec<S, 2>;
  static constexpr int state_dim = 2;
  void step(S, S) noexcept;
  void correct(S) noexcept;
  void predict(S) noexcept;
  const Vector& estimate() const noexcept;
  const Vector& prediction() const noexcept;
  Fault faults() const noexcept;
  bool estimate_uses_current_measurement() const noexcept;
  const DiscreteStateSpace<S, 2, 1, 1>& model() const noexcept;
  void reset(const Vector&) noexcept;
};

/// The same with `advance`: it models the concept (so the refusal above is advance's doing).
template <Scalar S>
struct ObserverWithAdvance : ObserverWithoutAdvance<S> {
  void advance(S, S, bool) noexcept;
};

/// Every role check for one scalar type; instantiated below for float and double.
template <Scalar S>
constexpr bool all_components_model_their_concepts() {
  // ---- Plant: y = p.step(u) noexcept, p.output(), p.reset()
  static_assert(Plant<DiscretePlant<S, 1>>);
  static_assert(Plant<DiscretePlant<S, 2>>);
  static_assert(Plant<DiscretePlant<S, 5>>);
  static_assert(Plant<DelayedPlant<S, 2>>);
  static_assert(Plant<DelayedPlant<S, 2, 0>>);
  static_assert(Plant<TransferFunction<S>>);
  static_assert(Plant<TransferFunction<S, 4, 3>>);

  // ---- Observer: o.step(u, y) noexcept, o.estimate(), o.reset(), O::state_dim
  static_assert(Observer<LuenbergerObserver<S, 1>>);
  static_assert(Observer<LuenbergerObserver<S, 2>>);
  static_assert(Observer<LuenbergerObserver<S, 5>>);
  static_assert(LuenbergerObserver<S, 5>::state_dim == 5);
  static_assert(Observer<LuenbergerObserver<S, 2, ObserverForm::current>>);
  static_assert(Observer<ObserverWithAdvance<S>>);
  static_assert(!Observer<ObserverWithoutAdvance<S>>);

  // ---- Controller: u = c.step(r, y) noexcept, c.faults() noexcept, c.reset()
  static_assert(Controller<Pid<S>>);
  static_assert(Controller<IncrementalPid<S>>);
  static_assert(Controller<LearningController<S, 256, 16, 4>>);
  static_assert(Controller<AdaptiveLearningController<S, 256, 16, 4>>);
  static_assert(Controller<ModelReferenceAdaptiveController<S, 3, 2>>);
  static_assert(Controller<ModelReferenceAdaptiveController<S, 1, 1, 8>>);
  static_assert(Controller<ErrorFeedbackController<Pid<S>>>);
  static_assert(Controller<ErrorFeedbackController<IncrementalPid<S>>>);
  static_assert(Controller<PidController<S>>);
  static_assert(Controller<PidController<S, AntiWindup::none>>);
  static_assert(Controller<PidController<S, AntiWindup::back_calculation>>);
  static_assert(Controller<Pid<S, AntiWindup::back_calculation>>);
  static_assert(Controller<IncrementalPidController<S>>);
  using Obs2 = LuenbergerObserver<S, 2>;
  using Obs5 = LuenbergerObserver<S, 5>;
  static_assert(Controller<ObserverController<Obs2, SlidingModeLaw<S, 2>>>);
  static_assert(Controller<ObserverController<Obs2, VariableGainSlidingModeLaw<S, 2>>>);
  static_assert(Controller<ObserverController<Obs2, SuperTwistingLaw<S, 2>>>);
  static_assert(Controller<ObserverController<Obs2, SlidingSectorLaw<S, 2>>>);
  static_assert(Controller<ObserverController<Obs5, SlidingModeLaw<S, 5>>>);
  static_assert(Controller<ObserverController<Obs2, SlidingModeLaw<S, 2>, Sampling::measure_first>>);
  static_assert(Controller<ObserverController<Obs5, SuperTwistingLaw<S, 5>, Sampling::measure_first, 4>>);
  using Cur2 = LuenbergerObserver<S, 2, ObserverForm::current>;
  static_assert(Controller<ObserverController<Cur2, SlidingModeLaw<S, 2, Saturation>, Sampling::measure_first, 1>>);
  static_assert(Controller<ObserverController<Obs2, SlidingModeLaw<S, 2, Tanh, 3>, Sampling::command_first, 0,
                                              OutputLimiter<S>>>);
  static_assert(Controller<ObserverController<Obs2, VariableGainSlidingModeLaw<S, 2, TimeVaryingLayer, NominalObserver>>>);
  static_assert(Controller<ObserverController<ObserverWithAdvance<S>, SlidingModeLaw<S, 2>>>);

  // ---- The composition concepts the controllers are built from
  static_assert(ErrorFeedbackLaw<Pid<S>>);
  static_assert(ErrorFeedbackLaw<IncrementalPid<S>>);
  static_assert(ControlLaw<SlidingModeLaw<S, 2>>);
  static_assert(ControlLaw<VariableGainSlidingModeLaw<S, 2>>);
  static_assert(ControlLaw<SlidingSectorLaw<S, 2>>);
  static_assert(ControlLaw<SlidingSectorLaw<S, 5>>);
  static_assert(ControlLaw<SuperTwistingLaw<S, 2>>);
  static_assert(ControlLaw<SlidingModeLaw<S, 5>>);
  static_assert(ControlLaw<SlidingModeLaw<S, 2, Saturation, 1>>);
  static_assert(ControlLaw<SlidingModeLaw<S, 2, Tanh, 3>>);
  static_assert(ControlLaw<VariableGainSlidingModeLaw<S, 2, Saturation, NominalObserver>>);
  static_assert(ControlLaw<VariableGainSlidingModeLaw<S, 2, Tanh, NominalModel, 1>>);
  static_assert(ControlLaw<SuperTwistingLaw<S, 2, 3>>);
  static_assert(SlidingModeLaw<S, 2, Sign, 3>::Surface::order == 3);
  static_assert(!SlidingModeLaw<S, 2>::needs_current_estimate);
  static_assert(!VariableGainSlidingModeLaw<S, 2>::needs_current_estimate);
  static_assert(!SlidingSectorLaw<S, 2>::needs_current_estimate);
  static_assert(!SuperTwistingLaw<S, 2>::needs_current_estimate);

  // ---- Estimator: e.samples() noexcept -> int64, e.reset()
  static_assert(Estimator<ident::RecursiveLeastSquares<S, 1>>);
  static_assert(Estimator<ident::RecursiveLeastSquares<S, 5>>);
  static_assert(Estimator<ident::StreamingArx<S, 0, 1>>);
  static_assert(Estimator<ident::StreamingArx<S, 2, 3>>);
  static_assert(Estimator<ident::StreamingArx<S, 2, 3, true, 4, 8>>);
  static_assert(Estimator<ident::OnlineArx<S, 2, 2>>);
  static_assert(Estimator<ident::OnlineArx<S, 3, 1, 4, ident::AnyZeros>>);
  static_assert(Estimator<ident::OnlinePi<S, 4>>);
  static_assert(Estimator<ident::OnlinePi<S, 2, false>>);

  // ---- Scalar types carried through
  static_assert(std::is_same_v<typename ObserverController<Obs2, SlidingModeLaw<S, 2>>::scalar_type, S>);
  static_assert(std::is_same_v<typename ErrorFeedbackController<Pid<S>>::scalar_type, S>);

  // ---- The concepts discriminate: wrong roles are rejected
  static_assert(!Controller<OutputLimiter<S>>);      // apply(v), not step(r, y)
  static_assert(!Controller<SlidingSurface<S>>);     // update(e)
  static_assert(!Controller<LuenbergerObserver<S, 2>>);  // step(u, y) returns void
  static_assert(!Controller<SlidingModeLaw<S, 2>>);  // step(ctx), no faults()
  static_assert(!Plant<Pid<S>>);                     // no step(u), no output() of that shape
  static_assert(!Plant<LuenbergerObserver<S, 2>>);
  static_assert(!Observer<DiscretePlant<S, 2>>);     // no state_dim, no step(u, y)
  static_assert(!Observer<Pid<S>>);
  static_assert(!Estimator<Pid<S>>);                 // no samples()
  static_assert(!Estimator<DiscretePlant<S, 2>>);
  static_assert(!ControlLaw<Pid<S>>);
  static_assert(!ErrorFeedbackLaw<SlidingModeLaw<S, 2>>);

  // ---- Policies: switching functions and reaching terms
  static_assert(SwitchingFunction<Sign> && SwitchingFunction<Saturation> && SwitchingFunction<Tanh>);
  static_assert(!SwitchingFunction<TimeVaryingLayer>);  // a variable-gain layer, not a function of S alone
  static_assert(!SwitchingFunction<S>);
  static_assert(ReachingTerm<FixedGainReaching<Tanh>, S, 2>);
  static_assert(ReachingTerm<VariableGainReaching<TimeVaryingLayer, NominalObserver>, S, 2>);
  static_assert(ReachingTerm<SuperTwistingReaching, S, 5>);
  static_assert(!ReachingTerm<Sign, S, 2>);

  // ---- Limiters: whether there is a rate clamp is the type's
  static_assert(OutputLimiter<S>::rate_limited && !AmplitudeLimiter<S>::rate_limited);
  static_assert(std::is_same_v<typename ObserverController<Obs2, SlidingModeLaw<S, 2>>::limiter_type, AmplitudeLimiter<S>>);
  static_assert(!Controller<AmplitudeLimiter<S>>);
  return true;
}

static_assert(all_components_model_their_concepts<float>());
static_assert(all_components_model_their_concepts<double>());

// Non-scalar types are refused by the Scalar concept that every component is templated on.
static_assert(Scalar<float> && Scalar<double> && Scalar<long double>);
static_assert(!Scalar<int> && !Scalar<std::int64_t> && !Scalar<bool>);

}  // namespace

TEST_CASE("Every component models its concept in float and double (checked at compile time)", "[static][concepts]") {
  // The proof is the static_asserts above; reaching run time means they held.
  CHECK(all_components_model_their_concepts<float>());
  CHECK(all_components_model_their_concepts<double>());
}

// The simulation layer's plants and references, the compensated and learning controllers.
namespace {
template <Scalar S>
constexpr bool sim_models_roles() {
  static_assert(Plant<sim::JilesAthertonActuator<S>>);
  static_assert(Plant<sim::PiActuator<S, 8>>);
  static_assert(sim::Reference<sim::Sine<S>> && sim::Reference<sim::TwoSine<S>> && sim::Reference<sim::Square<S>> &&
                sim::Reference<sim::Triangle<S>> && sim::Reference<sim::Chirp<S>> && sim::Reference<sim::Prbs<S>> &&
                sim::Reference<sim::Multisine<S, 4>>);
  static_assert(Controller<InverseCompensated<Pid<S>, sim::PrandtlIshlinskiiInverse<S, 8>>>);
  static_assert(Controller<HysteresisFeedforward<Pid<S>, sim::PrandtlIshlinskiiInverse<S, 8>>>);
  static_assert(Controller<Repetitive<Pid<S>>>);
  static_assert(Controller<InverseCompensated<Repetitive<Pid<S>>, sim::PrandtlIshlinskiiInverse<S, 8>>>);
  static_assert(!Plant<sim::Sine<S>> && !sim::Reference<sim::JilesAthertonActuator<S>>);
  return true;
}
static_assert(sim_models_roles<float>() && sim_models_roles<double>());
}  // namespace
