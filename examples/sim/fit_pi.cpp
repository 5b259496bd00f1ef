// The one translation unit of magctl-sim that instantiates the PI fit (fit_pi.hpp).
#include "fit_pi.hpp"

#include "magctl/sim/pi_fit.hpp"

namespace magctl::sim_tool {

template <int MaxOperators>
Result<PiModelFit<MaxOperators>> fit_pi_model(std::span<const double> u, std::span<const double> y,
                                              std::span<const double> thresholds, int degree) {
  auto fit = sim::fit_prandtl_ishlinskii<double, MaxOperators>(u, y, thresholds, {.polynomial_degree = degree});
  if (!fit) return fit.error();
  return PiModelFit<MaxOperators>{fit->params, fit->rms_error, fit->rms_percent, fit->iterations};
}

// scenario.hpp's max_pi_operators (not included here: it brings the JSON parser); a mismatch
// is an undefined reference at link time.
template Result<PiModelFit<32>> fit_pi_model<32>(std::span<const double>, std::span<const double>,
                                                 std::span<const double>, int);

}  // namespace magctl::sim_tool
