#pragma once
/// \file core/concepts.hpp
/// The roles components play, as concepts. Every component states which one it models in a
/// `static_assert` in tests/static/.
///
/// | concept      | valid expressions (s: scalar_type)                         |
/// |--------------|------------------------------------------------------------|
/// | `Plant`      | `s y = p.step(s u)` noexcept; `p.reset()`; `p.output()`    |
/// | `Observer`   | `O::state_dim`; `O::Vector` (N-vector); `o.step(s u, s y)`, |
/// |              | `o.advance(s u, s y, bool y_valid)`, `o.correct(s y)`,       |
/// |              | `o.predict(s u)` noexcept; `co.estimate()`,                 |
/// |              | `co.prediction()` noexcept → const Vector&; `co.faults()`,  |
/// |              | `co.estimate_uses_current_measurement()` noexcept;          |
/// |              | `co.model().D()(0, 0)` → s; `o.reset(x0)`                   |
/// | `Controller` | `s u = c.step(s r, s y)` noexcept; `c.reset()`; `c.faults()` |
/// | `Estimator`  | `e.update(...)` noexcept; `e.reset()`; `e.samples()`       |

#include <concepts>
#include <cstdint>

#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"

namespace magctl {

template <class P>
concept Plant = requires(P p, const P cp, typename P::scalar_type u) {
  requires Scalar<typename P::scalar_type>;
  { p.step(u) } noexcept -> std::convertible_to<typename P::scalar_type>;
  { cp.output() } noexcept -> std::convertible_to<typename P::scalar_type>;
  p.reset();
};

/// Every expression a composed controller (control/observer_controller.hpp) calls, so that an
/// observer lacking one fails here and not deep inside the controller's template.
template <class O>
concept Observer = requires(O o, const O co, typename O::scalar_type u, typename O::scalar_type y, bool y_valid,
                            const typename O::Vector& x0) {
  requires Scalar<typename O::scalar_type>;
  { O::state_dim } -> std::convertible_to<int>;
  { o.step(u, y) } noexcept;
  { o.advance(u, y, y_valid) } noexcept;
  { o.correct(y) } noexcept;
  { o.predict(u) } noexcept;
  { co.estimate() } noexcept -> std::same_as<const typename O::Vector&>;
  { co.prediction() } noexcept -> std::same_as<const typename O::Vector&>;
  { co.faults() } noexcept -> std::convertible_to<Fault>;
  { co.estimate_uses_current_measurement() } noexcept -> std::convertible_to<bool>;
  { co.model().D()(0, 0) } -> std::convertible_to<typename O::scalar_type>;
  o.reset(x0);
};

template <class C>
concept Controller = requires(C c, const C cc, typename C::scalar_type r, typename C::scalar_type y) {
  requires Scalar<typename C::scalar_type>;
  { c.step(r, y) } noexcept -> std::convertible_to<typename C::scalar_type>;
  { cc.faults() } noexcept -> std::convertible_to<Fault>;
  c.reset();
};

template <class E>
concept Estimator = requires(E e, const E ce) {
  requires Scalar<typename E::scalar_type>;
  { ce.samples() } noexcept -> std::convertible_to<std::int64_t>;
  e.reset();
};

}  // namespace magctl
