#pragma once
// The calibration measurements of magctl-calibrate, run on a JilesAthertonActuator<double>.
//
// Convention: the command u(k) is held over [kT, (k+1)T) and y(k) is the value step(u(k))
// returns (the displacement at (k+1)T) — the sample pair an identification record holds
// (y(n) against x(n) in the thesis's notation). Phase is that of y's fundamental relative to
// the command sine u(k) = A sin(2π f k T).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "magctl/sim/jiles_atherton.hpp"

namespace magctl::tools {

using Actuator = sim::JilesAthertonActuator<double>;

struct SineResponse {
  double gain = 0;       ///< |Y1| / A [µm/V]
  double phase_deg = 0;  ///< arg Y1 − arg U1 [deg]
  double amplitude = 0;  ///< (max y − min y)/2 over the measured periods [µm]
};

/// Sine of `amplitude` V at `frequency_hz`: `warm_periods` to reach the periodic steady state,
/// then the fundamental over `periods` whole periods (f must divide 1/T into whole samples).
inline SineResponse sine_response(Actuator plant, double amplitude, double frequency_hz, int warm_periods = 5,
                                  int periods = 5) {
  plant.reset();
  const double t = plant.params().sample_time;
  const int per = static_cast<int>(std::lround(1.0 / (frequency_hz * t)));
  const double w = 2.0 * std::numbers::pi / per;
  double s = 0, c = 0, lo = 1e300, hi = -1e300;
  for (int k = 0; k < (warm_periods + periods) * per; ++k) {
    const double y = plant.step(amplitude * std::sin(w * (k % per)));
    if (k >= warm_periods * per) {
      s += y * std::sin(w * (k % per));
      c += y * std::cos(w * (k % per));
      lo = std::min(lo, y);
      hi = std::max(hi, y);
    }
  }
  const double n = periods * per;
  const double a = 2 * s / n, b = 2 * c / n;  // y1 = a sin + b cos = |Y| sin(ωk + φ)
  return {std::hypot(a, b) / amplitude, std::atan2(b, a) * 180.0 / std::numbers::pi, (hi - lo) / 2};
}

struct Sweep {
  std::vector<double> u, down, up;  ///< the command and the settled y on the descending, ascending branch
};

/// Quasi-static sweep: 0 → +u_max, then +u_max → −u_max (descending) → +u_max (ascending) in
/// steps of `step_v`, each level held `hold_s` seconds; y recorded at the end of each hold.
inline Sweep dc_sweep(Actuator plant, double u_max, double step_v, double hold_s) {
  plant.reset();
  const int hold = std::max(1, static_cast<int>(std::lround(hold_s / plant.params().sample_time)));
  const int n = static_cast<int>(std::lround(u_max / step_v));
  const auto settle = [&](double u) {
    double y = 0;
    for (int i = 0; i < hold; ++i) y = plant.step(u);
    return y;
  };
  for (int i = 0; i <= n; ++i) settle(i * step_v);
  Sweep sw;
  sw.u.resize(2 * n + 1);
  sw.down.resize(2 * n + 1);
  sw.up.resize(2 * n + 1);
  for (int i = n; i >= -n; --i) {
    sw.u[i + n] = i * step_v;
    sw.down[i + n] = settle(i * step_v);
  }
  for (int i = -n; i <= n; ++i) sw.up[i + n] = settle(i * step_v);
  return sw;
}

/// The loop's largest vertical width max |down − up| [µm] over the levels with u ≥ u_from.
inline double loop_width(const Sweep& sw, double u_from = -1e300) {
  double w = 0;
  for (std::size_t i = 0; i < sw.u.size(); ++i)
    if (sw.u[i] >= u_from) w = std::max(w, std::abs(sw.down[i] - sw.up[i]));
  return w;
}

/// The loop's horizontal width at y = 0 (the rest displacement) in volts: the command where the
/// ascending branch last rises through 0 minus where the descending branch first falls through
/// it (linear interpolation between levels); NaN if a branch never crosses.
inline double rest_width_volts(const Sweep& sw) {
  const std::size_t n = sw.u.size();
  double u_down = std::nan(""), u_up = std::nan("");
  for (std::size_t i = n - 1; i > 0; --i) {  // descending: u from high to low
    if (sw.down[i] > 0 && sw.down[i - 1] <= 0) {
      u_down = sw.u[i] + (sw.u[i - 1] - sw.u[i]) * sw.down[i] / (sw.down[i] - sw.down[i - 1]);
      break;
    }
  }
  for (std::size_t i = 1; i < n; ++i)  // ascending: the last upward crossing
    if (sw.up[i - 1] < 0 && sw.up[i] >= 0)
      u_up = sw.u[i - 1] + (sw.u[i] - sw.u[i - 1]) * (-sw.up[i - 1]) / (sw.up[i] - sw.up[i - 1]);
  return u_up - u_down;
}

inline constexpr double ampere_per_metre_per_oersted = 1000.0 / (4.0 * std::numbers::pi);

}  // namespace magctl::tools
