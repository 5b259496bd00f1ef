#pragma once
/// \file examples/sim/fit_pi.hpp
/// The quasi-static Prandtl–Ishlinskii fit of magctl-sim's `"fit": true`, compiled once
/// (fit_pi.cpp, for MaxOperators = max_pi_operators) and linked into the program and its tests:
/// `sim::fit_prandtl_ishlinskii` brings Eigen's dynamic QR and SVD, whose instantiation would add
/// 23 CPU-seconds to every translation unit that includes sim_app.hpp. This header holds only
/// the declaration.
#include <span>

#include "magctl/core/error.hpp"
#include "magctl/sim/prandtl_ishlinskii.hpp"

namespace magctl::sim_tool {

/// A PI model fitted to a record and how well it reproduces it (sim/pi_fit.hpp `PiFit`).
template <int MaxOperators>
struct PiModelFit {
  sim::PrandtlIshlinskiiParams<double, MaxOperators> params{};
  double rms_error = 0;    ///< RMS of y − model(u), units of y
  double rms_percent = 0;  ///< 100 · rms_error / half the range of y
  int iterations = 0;      ///< alternations of the modified fit
};

/// `sim::fit_prandtl_ishlinskii<double, MaxOperators>(u, y, thresholds, {.polynomial_degree =
/// degree})`: NNLS weights, the output polynomial by alternation; its errors unchanged.
template <int MaxOperators>
[[nodiscard]] Result<PiModelFit<MaxOperators>> fit_pi_model(std::span<const double> u, std::span<const double> y,
                                                            std::span<const double> thresholds, int degree);

}  // namespace magctl::sim_tool
