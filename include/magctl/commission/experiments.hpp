#pragma once
/// \file commission/experiments.hpp
/// Experiments over a rig, each returning its record and the rig time it cost: the noise floor,
/// the reachable stroke, an identification excitation, and closed-loop runs (verification and
/// tracking) with their metrics. Offline code (double, allocates, blocks on the rig).
///
/// Timing (docs/timing.md, "magctl-timing/1"): tick k of a record holds the command u(k) and the
/// measurement y(k) that was available when u(k) was computed — the rig's reply to u(k − 1).
/// A rig without internal delay therefore shows as a model with dead time nk = 1; d samples of
/// transport delay inside the rig give nk = 1 + d. `Session` keeps the last measurement between
/// experiments, so every record starts with a real y(0).
///
/// Errors: a rig failure ends the experiment with the rig's error (naming the sample); the
/// session has then commanded the rest value where it could.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "magctl/commission/rig.hpp"
#include "magctl/core/error.hpp"
#include "magctl/core/status.hpp"

namespace magctl::commission {

/// One experiment's record, rows per the timing rule; `r` is empty for open-loop experiments.
struct Record {
  std::string name;
  double sample_rate_hz = 0;
  std::vector<double> r, u, y;
  std::vector<std::uint8_t> faults;  ///< closed loop: the controller's `Fault` bits per tick
  double rig_seconds = 0;            ///< rig time this experiment used (samples / fs)

  [[nodiscard]] std::size_t size() const noexcept { return u.size(); }
};

/// The rig and the measurement it last returned.
class Session {
 public:
  explicit Session(Rig& rig) : rig_(rig) {}

  [[nodiscard]] Rig& rig() noexcept { return rig_; }
  [[nodiscard]] const RigInfo& info() const noexcept { return rig_.info(); }
  /// The last measurement (NaN before the first sample, or when the sensor failed).
  [[nodiscard]] double last() const noexcept { return y_; }

  /// Applies u for one period; the measurement at its end.
  [[nodiscard]] Result<double> apply(double u) {
    auto y = rig_.apply(u);
    if (!y) return y;
    y_ = *y;
    return y;
  }

  /// The command ramps linearly from `from` to `to` over `samples` ticks (a resonant actuator
  /// is not kicked), then holds.
  [[nodiscard]] Status ramp(double from, double to, std::int64_t samples) {
    for (std::int64_t k = 1; k <= samples; ++k) {
      auto y = apply(from + (to - from) * static_cast<double>(k) / static_cast<double>(samples));
      if (!y) return y.error();
    }
    return {};
  }

  /// Holds `u` for `samples` ticks.
  [[nodiscard]] Status hold(double u, std::int64_t samples) {
    for (std::int64_t k = 0; k < samples; ++k) {
      auto y = apply(u);
      if (!y) return y.error();
    }
    return {};
  }

 private:
  Rig& rig_;
  double y_ = std::numeric_limits<double>::quiet_NaN();
};

/// Runs the commands `u` open loop; row k holds u(k) and the measurement before it.
[[nodiscard]] inline Result<Record> run_open_loop(Session& s, std::string name, const std::vector<double>& u) {
  Record rec;
  rec.name = std::move(name);
  rec.sample_rate_hz = s.info().sample_rate_hz;
  rec.u.reserve(u.size());
  rec.y.reserve(u.size());
  const std::int64_t start = s.rig().samples();
  if (std::isnan(s.last())) {
    auto y0 = s.apply(s.info().rest_command());
    if (!y0) return y0.error();
  }
  for (const double uk : u) {
    const double c = s.info().clip(uk);
    rec.u.push_back(c);
    rec.y.push_back(s.last());
    auto y = s.apply(c);
    if (!y) return y.error();
  }
  rec.rig_seconds = static_cast<double>(s.rig().samples() - start) / rec.sample_rate_hz;
  return rec;
}

/// Mean, standard deviation and failed samples of a measurement series (NaN skipped).
struct SeriesStats {
  double mean = 0, std = 0, min = 0, max = 0;
  std::int64_t failed = 0, count = 0;
};

[[nodiscard]] inline SeriesStats series_stats(const std::vector<double>& y, std::size_t from = 0) {
  SeriesStats st;
  double sum = 0, sum2 = 0;
  st.min = std::numeric_limits<double>::infinity();
  st.max = -st.min;
  for (std::size_t i = from; i < y.size(); ++i) {
    if (!std::isfinite(y[i])) {
      ++st.failed;
      continue;
    }
    ++st.count;
    sum += y[i];
    st.min = std::min(st.min, y[i]);
    st.max = std::max(st.max, y[i]);
  }
  if (st.count == 0) return st;
  st.mean = sum / static_cast<double>(st.count);
  for (std::size_t i = from; i < y.size(); ++i)
    if (std::isfinite(y[i])) sum2 += (y[i] - st.mean) * (y[i] - st.mean);
  st.std = st.count > 1 ? std::sqrt(sum2 / static_cast<double>(st.count - 1)) : 0.0;
  return st;
}

/// The noise floor at rest: σ of the measurement with the rest command held (after a settling
/// part), its mean (the rest position) and the share of failed samples.
struct NoiseFloor {
  Record record;
  double rest_y = 0, sigma = 0;
  std::int64_t failed = 0;
};

[[nodiscard]] inline Result<NoiseFloor> measure_noise_floor(Session& s, double seconds = 0.25) {
  const auto n = static_cast<std::int64_t>(std::ceil(seconds * s.info().sample_rate_hz));
  std::vector<double> u(static_cast<std::size_t>(std::max<std::int64_t>(n, 16)), s.info().rest_command());
  auto rec = run_open_loop(s, "noise", u);
  if (!rec) return rec.error();
  NoiseFloor nf;
  const SeriesStats st = series_stats(rec->y, rec->y.size() / 4);
  if (st.count < 8)
    return make_error(ErrorCode::insufficient_data, "noise floor: ", st.failed, " of ", rec->y.size() - rec->y.size() / 4,
                      " measurements at rest failed (NaN): the sensor does not answer");
  nf.rest_y = st.mean;
  nf.sigma = st.std;
  nf.failed = st.failed;
  nf.record = std::move(*rec);
  return nf;
}

/// The quasi-static stroke: a slow triangle rest → u_max → u_min → rest. `span_min`/`span_max`
/// are the extreme measurements (the reachable stroke), `centre` their mean; `command_for(y)`
/// interpolates the mean of the two branches for the command that holds y.
struct Stroke {
  Record record;
  double span_min = 0, span_max = 0, centre = 0;
  double loop_width = 0;            ///< largest gap between the branches at one command
  double u_low = 0, u_high = 0;     ///< the usable command range (where the output did not fold back)
  std::vector<double> grid_u, grid_y;  ///< the branches' mean y over a command grid (ascending u)

  /// The command whose branch-mean output is y (clamped to the grid's ends).
  [[nodiscard]] double command_for(double y) const noexcept {
    if (grid_u.empty()) return 0;
    // grid_y is not monotone for every actuator: pick the nearest crossing from the middle.
    double best_u = grid_u.front(), best_d = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i + 1 < grid_u.size(); ++i) {
      const double a = grid_y[i], b = grid_y[i + 1];
      if ((a - y) * (b - y) <= 0 && a != b) {
        const double u = grid_u[i] + (grid_u[i + 1] - grid_u[i]) * (y - a) / (b - a);
        const double mid = 0.5 * (grid_u.front() + grid_u.back());
        if (std::abs(u - mid) < best_d) {
          best_d = std::abs(u - mid);
          best_u = u;
        }
      }
    }
    if (std::isfinite(best_d)) return best_u;
    double nearest = grid_u.front(), dist = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < grid_u.size(); ++i)
      if (std::abs(grid_y[i] - y) < dist) {
        dist = std::abs(grid_y[i] - y);
        nearest = grid_u[i];
      }
    return nearest;
  }
};

/// Sweeps rest → u_max → u_min → rest at the rate `seconds` allows, and stops a leg where the
/// output folds back (it retreats from the extreme it reached in the leg's direction by more
/// than max(6σ, 3 % of its travel): a magnetostrictive rod whose field crosses zero, a stop);
/// the usable command range is then [u_low, u_high], the commands at the extremes.
[[nodiscard]] inline Result<Stroke> measure_stroke(Session& s, double seconds = 2.0, double sigma = 0, int grid = 41) {
  const RigInfo& info = s.info();
  const double fs = info.sample_rate_hz, rest = info.rest_command();
  const double half = 0.5 * (info.u_max - info.u_min);
  const double rate = half / std::max(seconds * fs / 4, 8.0);  // command change per sample
  Record rec;
  rec.name = "stroke";
  rec.sample_rate_hz = fs;
  const std::int64_t start = s.rig().samples();
  if (std::isnan(s.last())) {
    auto y0 = s.apply(rest);
    if (!y0) return y0.error();
  }
  std::vector<double> yn;  // yn[i]: the measurement u[i] produced
  Stroke st;
  st.u_low = info.u_min;
  st.u_high = info.u_max;
  // One leg from `from` toward `to`; fold detection only beyond `check_from` (commands already
  // visited are re-traced, where the hysteresis may run either way). Returns where it ended.
  const auto leg = [&](double from, double to, double check_from, double& limit) -> Result<double> {
    const auto n = std::max<std::int64_t>(8, static_cast<std::int64_t>(std::ceil(std::abs(to - from) / rate)));
    double ext_hi = -std::numeric_limits<double>::infinity(), ext_lo = -ext_hi, u_at_hi = from, u_at_lo = from;
    double y_ref = std::numeric_limits<double>::quiet_NaN();
    // The fold is judged on a running mean of w samples (1 % of the leg): converter steps and
    // noise do not fold.
    const auto w = static_cast<std::size_t>(std::max<std::int64_t>(16, n / 100));
    std::vector<double> window;
    double sum = 0;
    for (std::int64_t k = 1; k <= n; ++k) {
      const double u = from + (to - from) * static_cast<double>(k) / static_cast<double>(n);
      rec.u.push_back(u);
      rec.y.push_back(s.last());
      auto y = s.apply(u);
      if (!y) return y.error();
      yn.push_back(*y);
      const bool beyond = to > from ? u > check_from : u < check_from;
      if (!beyond || !std::isfinite(*y)) continue;
      window.push_back(*y);
      sum += *y;
      if (window.size() > w) {
        sum -= window[window.size() - w - 1];
      }
      if (window.size() < w) continue;
      const double ym = sum / static_cast<double>(w);
      if (std::isnan(y_ref)) y_ref = ym;
      if (ym > ext_hi) { ext_hi = ym; u_at_hi = u; }
      if (ym < ext_lo) { ext_lo = ym; u_at_lo = u; }
      const double travel = std::max(ext_hi - y_ref, y_ref - ext_lo);
      const double tol = std::max(6 * sigma, 0.05 * travel);
      if (travel < 20 * std::max(sigma, 1e-12)) continue;
      const bool rising = ext_hi - y_ref >= y_ref - ext_lo;
      if (rising && ym < ext_hi - tol) { limit = u_at_hi; return u; }
      if (!rising && ym > ext_lo + tol) { limit = u_at_lo; return u; }
    }
    return to;
  };
  auto top = leg(rest, info.u_max, rest, st.u_high);
  if (!top) return top.error();
  const std::size_t down_from = rec.u.size();
  auto bottom = leg(*top, info.u_min, rest, st.u_low);
  if (!bottom) return bottom.error();
  const std::size_t up_from = rec.u.size();
  double unused = 0;
  auto back = leg(*bottom, rest, -std::numeric_limits<double>::infinity() * (rest > *bottom ? -1 : 1), unused);
  if (!back) return back.error();
  const std::vector<double>& u = rec.u;
  SeriesStats all;
  {
    std::vector<double> inside;
    for (std::size_t i = 0; i < u.size(); ++i)
      if (u[i] >= st.u_low && u[i] <= st.u_high) inside.push_back(yn[i]);
    all = series_stats(inside);
  }
  if (all.count < 16) return make_error(ErrorCode::insufficient_data, "stroke: the sensor failed on ", all.failed, " samples");
  st.span_min = all.min;
  st.span_max = all.max;
  st.centre = 0.5 * (all.min + all.max);
  // Branch means on a command grid over the usable range: descending leg and ascending legs.
  st.grid_u.resize(static_cast<std::size_t>(grid));
  st.grid_y.assign(static_cast<std::size_t>(grid), std::numeric_limits<double>::quiet_NaN());
  const double step = (st.u_high - st.u_low) / (grid - 1);
  const auto nearest_on = [&](std::size_t from, std::size_t to, double uq) {
    double best = std::numeric_limits<double>::quiet_NaN(), d = std::numeric_limits<double>::infinity();
    for (std::size_t i = from; i < to; ++i)
      if (std::isfinite(yn[i]) && std::abs(u[i] - uq) < d) {
        d = std::abs(u[i] - uq);
        best = yn[i];
      }
    return d <= step ? best : std::numeric_limits<double>::quiet_NaN();
  };
  for (int g = 0; g < grid; ++g) {
    const double uq = st.u_low + step * g;
    st.grid_u[static_cast<std::size_t>(g)] = uq;
    const double a = nearest_on(down_from, up_from, uq), b = nearest_on(up_from, u.size(), uq);
    const double c = nearest_on(0, down_from, uq);
    const double rise = std::isfinite(b) ? b : c;
    if (std::isfinite(a) && std::isfinite(rise)) {
      st.grid_y[static_cast<std::size_t>(g)] = 0.5 * (a + rise);
      st.loop_width = std::max(st.loop_width, std::abs(a - rise));
    } else {
      st.grid_y[static_cast<std::size_t>(g)] = std::isfinite(a) ? a : rise;
    }
  }
  for (std::size_t g = 0; g < st.grid_y.size(); ++g)
    if (!std::isfinite(st.grid_y[g])) {
      for (std::size_t d = 1; d < st.grid_y.size(); ++d) {
        if (g >= d && std::isfinite(st.grid_y[g - d])) { st.grid_y[g] = st.grid_y[g - d]; break; }
        if (g + d < st.grid_y.size() && std::isfinite(st.grid_y[g + d])) { st.grid_y[g] = st.grid_y[g + d]; break; }
      }
    }
  rec.rig_seconds = static_cast<double>(s.rig().samples() - start) / fs;
  st.record = std::move(rec);
  return st;
}

/// A reference signal r(k) for closed-loop runs: sequential samples from `next`, `reset` to start.
struct ReferenceSignal {
  std::function<double()> next;
  std::function<void()> reset;
  double fundamental_hz = 0;  ///< the common period's frequency (0: not periodic)
  std::string label;
};

/// Tracking metrics over a window, percent of the reference's amplitude (half its range).
struct WindowMetrics {
  double from_s = 0, to_s = 0;
  double rms = 0, max_abs = 0;          ///< output units
  double rms_percent = 0, max_percent = 0;
  std::int64_t samples = 0, invalid = 0;
};

[[nodiscard]] inline WindowMetrics window_metrics(const Record& rec, double from_s, double to_s) {
  WindowMetrics m;
  m.from_s = from_s;
  m.to_s = to_s;
  double rmin = std::numeric_limits<double>::infinity(), rmax = -rmin, sum2 = 0;
  for (double r : rec.r) {
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
  }
  const double amplitude = 0.5 * (rmax - rmin);
  const double fs = rec.sample_rate_hz;
  // The error of tick k is r(k) − y(k), y(k) the measurement the controller received then.
  for (std::size_t k = 0; k < rec.r.size(); ++k) {
    const double t = static_cast<double>(k) / fs;
    if (t < from_s || t >= to_s) continue;
    if (!std::isfinite(rec.y[k])) {
      ++m.invalid;
      continue;
    }
    const double e = rec.r[k] - rec.y[k];
    sum2 += e * e;
    m.max_abs = std::max(m.max_abs, std::abs(e));
    ++m.samples;
  }
  if (m.samples > 0) m.rms = std::sqrt(sum2 / static_cast<double>(m.samples));
  if (amplitude > 0) {
    m.rms_percent = 100 * m.rms / amplitude;
    m.max_percent = 100 * m.max_abs / amplitude;
  }
  return m;
}

/// The two windows every tool reports: from 0.1 s to the end, and the last second (the last
/// half of a run shorter than 2 s) — "steady".
struct RunMetrics {
  WindowMetrics from_start, steady;
  bool guard_tripped = false;
  std::int64_t saturated = 0, out_of_range = 0, non_finite = 0;
};

[[nodiscard]] inline RunMetrics run_metrics(const Record& rec) {
  const double duration = static_cast<double>(rec.size()) / rec.sample_rate_hz;
  RunMetrics m;
  m.from_start = window_metrics(rec, std::min(0.1, 0.5 * duration), duration + 1);
  m.steady = window_metrics(rec, duration >= 2 ? duration - 1 : 0.5 * duration, duration + 1);
  for (const auto f : rec.faults) {
    const auto fl = static_cast<Fault>(f);
    m.guard_tripped |= has(fl, Fault::guard_tripped);
    m.saturated += has(fl, Fault::saturated);
    m.out_of_range += has(fl, Fault::out_of_range);
    m.non_finite += has(fl, Fault::non_finite_input);
  }
  return m;
}

/// A closed-loop run: at tick k the controller gets r(k) and y(k) and returns u(k), which the
/// rig applies; then the command ramps back to rest (not part of the record, counted in its
/// rig time). `Controller` is anything with `step(r, y)`, `reset()`, `faults()`.
template <class Controller>
[[nodiscard]] Result<Record> run_closed_loop(Session& s, std::string name, Controller& c, ReferenceSignal& ref,
                                             std::int64_t samples) {
  Record rec;
  rec.name = std::move(name);
  rec.sample_rate_hz = s.info().sample_rate_hz;
  const auto n = static_cast<std::size_t>(samples);
  rec.r.reserve(n);
  rec.u.reserve(n);
  rec.y.reserve(n);
  rec.faults.reserve(n);
  const std::int64_t start = s.rig().samples();
  c.reset();
  ref.reset();
  if (std::isnan(s.last())) {
    auto y0 = s.apply(s.info().rest_command());
    if (!y0) return y0.error();
  }
  double u = s.info().rest_command();
  for (std::int64_t k = 0; k < samples; ++k) {
    const double r = ref.next();
    const double y = s.last();
    u = static_cast<double>(c.step(r, y));
    rec.r.push_back(r);
    rec.u.push_back(u);
    rec.y.push_back(y);
    rec.faults.push_back(static_cast<std::uint8_t>(c.faults()));
    auto next = s.apply(u);
    if (!next) return next.error();
  }
  const auto back = static_cast<std::int64_t>(std::ceil(0.02 * rec.sample_rate_hz));
  MAGCTL_TRY(s.ramp(s.info().clip(u), s.info().rest_command(), back));
  rec.rig_seconds = static_cast<double>(s.rig().samples() - start) / rec.sample_rate_hz;
  return rec;
}

}  // namespace magctl::commission
