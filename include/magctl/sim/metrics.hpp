#pragma once
/// \file sim/metrics.hpp
/// Tracking figures of merit over a time window: error RMS and maximum (absolute and in % of
/// the reference amplitude), control effort, time saturated, and the gain and phase from r to
/// y at the fundamental.
///
/// Over the samples i with t_i = iT in the window [from, to) (n of them; e = r − y):
///
///     rms_error            = √(Σ e² / n)            max_error = max |e|
///     A                    = options.amplitude, or (max r − min r)/2 over the window if 0
///     rms_percent          = 100 rms_error / A      max_percent = 100 max_error / A
///     control_rms          = √(Σ u² / n)
///     saturated_percent    = 100 · #{ |u| ≥ u_limit − saturation_tolerance } / n
///                            (the accumulator also counts samples flagged Fault::saturated)
///     control_total_variation = Σ |u_i − u_{i−1}| over consecutive samples of the window
///     gain, phase_rad      = |Y|/|R|, arg Y − arg R wrapped to (−π, π]
///
/// Gain and phase: x ∈ {r, y} is projected on span{sin ωt, cos ωt, 1}, ω = 2π·fundamental_hz,
/// by least squares over the window (the 3×3 normal equations, accumulated in O(1) per sample):
/// x ≈ a sin ωt + b cos ωt + d, X = a + j b, so x = |X| sin(ωt + arg X) + d. For a pure sinusoid
/// plus offset this is exact for any window; harmonics and noise are rejected exactly only
/// over a whole number of periods (then the projection equals the DFT bin, 2/n Σ x e^{−jωt}).
/// y = g r(t − τ) gives gain g and phase −2πfτ. The phase is the lag of y behind r: a
/// negative phase_rad means y lags.
///
/// Undefined figures are NaN, never a made-up number: percentages when A = 0; gain and phase
/// when fundamental_hz = 0 or the fit is singular (window shorter than a few samples per
/// period, f at the Nyquist frequency, |R| = 0); control figures when no u was given.
///
/// Window edges: a sample within T/4 of an edge counts as on it (so `from(0.1)` with T = 1/4000
/// includes sample 400 whatever the rounding of 400·T); `last(T_w, duration)` is
/// [duration − T_w, duration).
///
/// `tracking_metrics` validates its inputs (finite, equal lengths, a non-empty window) and runs
/// the same accumulator as `MetricAccumulator`, a sink for sim/closed_loop.hpp: `add` is
/// noexcept, O(1) (one sin and one cos in double), allocation-free; sums are kept in double
/// whatever S. The accumulator skips samples with a non-finite r, y or u (counted in `skipped()`).

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <string_view>

#include "magctl/core/error.hpp"
#include "magctl/core/math.hpp"
#include "magctl/core/status.hpp"
#include "magctl/core/types.hpp"
#include "magctl/sim/closed_loop.hpp"

namespace magctl::sim {

/// A time window [from_s, to_s).
template <Scalar S>
struct Window {
  S from_s = 0;
  S to_s = std::numeric_limits<S>::infinity();
};

/// [t0, ∞).
template <Scalar S>
[[nodiscard]] constexpr Window<S> from(S t0) noexcept {
  return {t0, std::numeric_limits<S>::infinity()};
}

/// The last `seconds` of a run lasting `duration`: [duration − seconds, duration).
template <Scalar S>
[[nodiscard]] constexpr Window<S> last(S seconds, S duration) noexcept {
  return {duration - seconds, duration};
}

template <Scalar S>
struct MetricOptions {
  Window<S> window{};
  S amplitude = 0;       ///< A for the percentages; 0: (max r − min r)/2 in the window
  S fundamental_hz = 0;  ///< f for gain and phase; 0: none (NaN)
  S u_limit = std::numeric_limits<S>::infinity();  ///< |u| at which a sample counts as saturated
  S saturation_tolerance = 0;  ///< |u| ≥ u_limit − tolerance counts (a D/A rounds a clamped u below the limit)
};

template <Scalar S>
struct TrackingMetrics {
  std::int64_t samples = 0;   ///< n, the samples in the window
  S rms_error = 0;
  S max_error = 0;
  S rms_percent = 0;
  S max_percent = 0;
  S control_rms = 0;
  S saturated_percent = 0;
  S control_total_variation = 0;
  S gain = 0;
  S phase_rad = 0;
};

/// The figures of the file comment, accumulated sample by sample.
template <Scalar S>
class MetricAccumulator {
 public:
  using scalar_type = S;

  [[nodiscard]] static Result<MetricAccumulator> make(const MetricOptions<S>& options, S sample_time) noexcept {
    constexpr std::string_view who = "MetricAccumulator";
    if (!is_finite(sample_time) || !(sample_time > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": sample_time = ", sample_time, " must be finite and > 0");
    const auto& w = options.window;
    if (!is_finite(w.from_s))
      return make_error(ErrorCode::non_finite, who, ": window.from_s = ", w.from_s, " must be finite");
    if (std::isnan(w.to_s) || !(w.to_s > w.from_s))
      return make_error(ErrorCode::invalid_argument, who, ": window.to_s = ", w.to_s, " must be > window.from_s = ",
                        w.from_s);
    if (!is_finite(options.amplitude) || options.amplitude < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": amplitude = ", options.amplitude,
                        " must be finite and >= 0 (0: from the reference)");
    if (!is_finite(options.fundamental_hz) || options.fundamental_hz < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": fundamental_hz = ", options.fundamental_hz,
                        " must be finite and >= 0 (0: no gain and phase)");
    if (options.fundamental_hz > S(1) / (S(2) * sample_time) * (S(1) + S(8) * std::numeric_limits<S>::epsilon()))
      return make_error(ErrorCode::invalid_argument, who, ": fundamental_hz = ", options.fundamental_hz,
                        " must be <= the Nyquist frequency ", S(1) / (S(2) * sample_time), " Hz");
    if (!(options.u_limit > S(0)))
      return make_error(ErrorCode::invalid_argument, who, ": u_limit = ", options.u_limit,
                        " must be > 0 (infinity: none)");
    if (!is_finite(options.saturation_tolerance) || options.saturation_tolerance < S(0))
      return make_error(ErrorCode::invalid_argument, who, ": saturation_tolerance = ", options.saturation_tolerance,
                        " must be finite and >= 0");
    return MetricAccumulator(options, sample_time);
  }

  /// A sink: adds one loop sample (its t is taken as k T, k counting the calls since reset).
  void operator()(const LoopSample<S>& s) noexcept { add(s); }
  void add(const LoopSample<S>& s) noexcept { add_values(s.r, s.y_true, s.u, has(s.faults, Fault::saturated)); }

  /// Adds r(k), y(k) and u(k); `flagged_saturated` counts the sample as saturated whatever |u|.
  void add_values(S r, S y, S u, bool flagged_saturated = false) noexcept {
    const double t = static_cast<double>(k_) * t_step_;
    ++k_;
    if (!(t >= from_ && t < to_)) return;
    if (!is_finite(r) || !is_finite(y) || (use_u_ && !is_finite(u))) {
      ++skipped_;
      return;
    }
    const double rd = r, yd = y, ud = u;
    const double e = rd - yd;
    ++n_;
    sum_e2_ += e * e;
    if (std::abs(e) > max_e_) max_e_ = std::abs(e);
    if (rd < r_min_) r_min_ = rd;
    if (rd > r_max_) r_max_ = rd;
    if (use_u_) {
      sum_u2_ += ud * ud;
      if (flagged_saturated || std::abs(ud) >= sat_level_) ++saturated_;
      if (has_prev_u_) tv_ += std::abs(ud - u_prev_);
      u_prev_ = ud;
      has_prev_u_ = true;
    }
    if (omega_ > 0.0) {
      const double sn = std::sin(omega_ * t), cs = std::cos(omega_ * t);
      ss_ += sn * sn;
      sc_ += sn * cs;
      cc_ += cs * cs;
      s1_ += sn;
      c1_ += cs;
      rs_ += rd * sn;
      rc_ += rd * cs;
      r1_ += rd;
      ys_ += yd * sn;
      yc_ += yd * cs;
      y1_ += yd;
    }
  }

  /// The figures so far (NaN where undefined; all NaN but `samples` = 0 before any sample).
  [[nodiscard]] TrackingMetrics<S> result() const noexcept {
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    TrackingMetrics<S> m;
    m.samples = n_;
    if (n_ == 0) {
      const S nan_s = std::numeric_limits<S>::quiet_NaN();
      m.rms_error = m.max_error = m.rms_percent = m.max_percent = nan_s;
      m.control_rms = m.saturated_percent = m.control_total_variation = m.gain = m.phase_rad = nan_s;
      return m;
    }
    const double n = static_cast<double>(n_);
    const double rms = std::sqrt(sum_e2_ / n);
    const double amplitude = amplitude_ > 0.0 ? amplitude_ : (r_max_ - r_min_) / 2.0;
    m.rms_error = static_cast<S>(rms);
    m.max_error = static_cast<S>(max_e_);
    m.rms_percent = static_cast<S>(amplitude > 0.0 ? 100.0 * rms / amplitude : nan);
    m.max_percent = static_cast<S>(amplitude > 0.0 ? 100.0 * max_e_ / amplitude : nan);
    m.control_rms = static_cast<S>(use_u_ ? std::sqrt(sum_u2_ / n) : nan);
    m.saturated_percent = static_cast<S>(use_u_ ? 100.0 * static_cast<double>(saturated_) / n : nan);
    m.control_total_variation = static_cast<S>(use_u_ ? tv_ : nan);
    m.gain = m.phase_rad = static_cast<S>(nan);
    if (omega_ > 0.0) {
      double ra, rb, ya, yb;
      if (fit(rs_, rc_, r1_, ra, rb) && fit(ys_, yc_, y1_, ya, yb)) {
        const double r_mag = std::hypot(ra, rb);
        if (r_mag > 0.0) {
          m.gain = static_cast<S>(std::hypot(ya, yb) / r_mag);
          double phase = std::atan2(yb, ya) - std::atan2(rb, ra);
          if (phase > std::numbers::pi) phase -= 2.0 * std::numbers::pi;
          if (phase <= -std::numbers::pi) phase += 2.0 * std::numbers::pi;
          m.phase_rad = static_cast<S>(phase);
        }
      }
    }
    return m;
  }

  /// Back to no samples (k = 0).
  void reset() noexcept {
    const MetricAccumulator fresh(options_, static_cast<S>(t_step_));
    *this = fresh;
  }

  /// Samples in the window left out for a non-finite value.
  [[nodiscard]] std::int64_t skipped() const noexcept { return skipped_; }
  [[nodiscard]] const MetricOptions<S>& options() const noexcept { return options_; }

  /// Without u: the control figures are NaN (used by `tracking_metrics` for an empty u).
  void ignore_control() noexcept { use_u_ = false; }

 private:
  MetricAccumulator(const MetricOptions<S>& o, S sample_time) noexcept
      : options_(o),
        t_step_(static_cast<double>(sample_time)),
        from_(static_cast<double>(o.window.from_s) - 0.25 * static_cast<double>(sample_time)),
        to_(static_cast<double>(o.window.to_s) - 0.25 * static_cast<double>(sample_time)),
        amplitude_(static_cast<double>(o.amplitude)),
        omega_(2.0 * std::numbers::pi * static_cast<double>(o.fundamental_hz)),
        sat_level_(static_cast<double>(o.u_limit) - static_cast<double>(o.saturation_tolerance)) {}

  /// Least squares x ≈ a sin + b cos + d from the accumulated sums (Cramer's rule); false if
  /// the normal matrix is numerically singular.
  [[nodiscard]] bool fit(double xs, double xc, double x1, double& a, double& b) const noexcept {
    const double n = static_cast<double>(n_);
    // G = [ss sc s1; sc cc c1; s1 c1 n]
    const double m00 = cc_ * n - c1_ * c1_, m01 = sc_ * n - c1_ * s1_, m02 = sc_ * c1_ - cc_ * s1_;
    const double det = ss_ * m00 - sc_ * m01 + s1_ * m02;
    if (!(std::abs(det) > 1e-9 * n * n * n)) return false;
    // Cramer: replace column 0, then column 1, by the right-hand side (xs, xc, x1).
    a = (xs * m00 - sc_ * (xc * n - c1_ * x1) + s1_ * (xc * c1_ - cc_ * x1)) / det;
    b = (ss_ * (xc * n - c1_ * x1) - xs * (sc_ * n - c1_ * s1_) + s1_ * (sc_ * x1 - xc * s1_)) / det;
    return true;
  }

  MetricOptions<S> options_;
  double t_step_ = 0, from_ = 0, to_ = 0, amplitude_ = 0, omega_ = 0, sat_level_ = 0;
  bool use_u_ = true;
  std::int64_t k_ = 0, n_ = 0, saturated_ = 0, skipped_ = 0;
  double sum_e2_ = 0, max_e_ = 0, sum_u2_ = 0, tv_ = 0, u_prev_ = 0;
  bool has_prev_u_ = false;
  double r_min_ = std::numeric_limits<double>::infinity(), r_max_ = -std::numeric_limits<double>::infinity();
  double ss_ = 0, sc_ = 0, cc_ = 0, s1_ = 0, c1_ = 0;
  double rs_ = 0, rc_ = 0, r1_ = 0, ys_ = 0, yc_ = 0, y1_ = 0;
};

/// The figures of the file comment over r(i), y(i), u(i) sampled at t = iT. `u` may be empty
/// (control figures NaN); otherwise r, y and u have one length. Every value must be finite, and
/// the window must hold at least one sample.
template <Scalar S>
[[nodiscard]] Result<TrackingMetrics<S>> tracking_metrics(std::span<const S> r, std::span<const S> y,
                                                          std::span<const S> u, S sample_time,
                                                          const MetricOptions<S>& options) noexcept {
  constexpr std::string_view who = "tracking_metrics";
  if (r.size() != y.size())
    return make_error(ErrorCode::size_mismatch, who, ": r has ", r.size(), " samples, y has ", y.size());
  if (!u.empty() && u.size() != r.size())
    return make_error(ErrorCode::size_mismatch, who, ": u has ", u.size(), " samples, r and y have ", r.size(),
                      " (u may be empty)");
  auto made = MetricAccumulator<S>::make(options, sample_time);
  if (!made.ok()) return made.error();
  MetricAccumulator<S> acc = made.value();
  if (u.empty()) acc.ignore_control();
  for (std::size_t i = 0; i < r.size(); ++i) {
    const S ui = u.empty() ? S(0) : u[i];
    if (!is_finite(r[i]) || !is_finite(y[i]) || !is_finite(ui))
      return make_error(ErrorCode::non_finite, who, ": sample ", i, " (r = ", r[i], ", y = ", y[i], ", u = ", ui,
                        ") is not finite");
    acc.add_values(r[i], y[i], ui);
  }
  const auto m = acc.result();
  if (m.samples == 0)
    return make_error(ErrorCode::insufficient_data, who, ": the window [", options.window.from_s, ", ",
                      options.window.to_s, ") s holds none of the ", r.size(), " samples");
  return m;
}

}  // namespace magctl::sim
