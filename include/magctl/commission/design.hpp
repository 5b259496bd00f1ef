#pragma once
/// \file commission/design.hpp
/// Automatic design on identified models: the loop delay from an FIR fit, ARX structure and order
/// selection that keeps the winner physical, the feedback gain from robust margins, and the
/// learning memory (Q, the model-inverse FIR L and the lead m) from the small-gain condition
/// checked at gain ±20 % and at the identified delay and one sample more. Offline, double.
///
/// Models follow the timing rule (docs/timing.md): y(k) + a1 y(k−1) + … = b0 u(k − nk) + … with
/// the rows of a commissioning record, so nk counts the whole loop delay (nk = 1: none).
///
/// ## Feedback (Åström & Murray, Feedback Systems 2008, §12.5: the modulus margin)
/// C(z) = kp + ki z⁻¹/(1 − z⁻¹). The largest gain on a logarithmic grid for which every perturbed
/// model g z^{−δ} G (g ∈ {0.8, 1, 1.2}, δ ∈ {0, 1}) gives a stable closed loop (the roots of
/// A (1 − z⁻¹) + g z^{−nk−δ} B (kp (1 − z⁻¹) + ki z⁻¹), Schur–Cohn) with min_ω |1 + L| ≥ 0.5, is
/// halved. With a memory the loop uses kp alone (an integrator makes P = G/(1 + GC) vanish at
/// DC, where no FIR inverse can follow it, and the memory holds DC itself with Q(1) = 1).
///
/// ## Memory (Tomizuka, Tsao & Chew 1989; Longman 2000)
/// P = G/(1 + G C). L = Σ l_i z^{−i} minimises Σ_ω |e^{jωm} L P − 1|² + μ‖l‖² over ω ≤ 1.5 ω_c,
/// for each lead m; Q is a Blackman-windowed sinc with cutoff ω_c (Q(1) = 1, max |Q| ≤ 1). Of the
/// pairs (ω_c of a ladder, gain kr: L ← kr L) for which max_{ω, g, δ} |Q (1 − e^{jωm} kr L P_{g,δ})|
/// ≤ 1 − margin, the design takes the one whose predicted steady error on the references'
/// harmonics is smallest (per harmonic |1 − Q| / |1 − Q (1 − e^{jωm} kr L P)| of the error the
/// feedback leaves there; `predicted_residual`).

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include "magctl/core/error.hpp"
#include "magctl/ident/arx.hpp"
#include "magctl/model/polynomial.hpp"

namespace magctl::commission {

using cplx = std::complex<double>;

/// y = z^{−nk} B/A u (+ intercept), coefficients in z⁻¹, A monic.
struct LinearModel {
  std::vector<double> a{1.0}, b;
  int nk = 1;
  double intercept = 0;
  double fit_percent = 0;  ///< validation simulation fit

  [[nodiscard]] cplx response(double omega) const noexcept {
    const cplx z1 = std::polar(1.0, -omega);
    cplx num = 0, den = 0, p = 1;
    for (double c : b) {
      num += c * p;
      p *= z1;
    }
    p = 1;
    for (double c : a) {
      den += c * p;
      p *= z1;
    }
    return num / den * std::pow(z1, nk);
  }
  [[nodiscard]] double dc_gain() const noexcept {
    double n = 0, d = 0;
    for (double c : b) n += c;
    for (double c : a) d += c;
    return n / d;
  }
};

/// One candidate of the order search and what happened to it.
struct Candidate {
  int na = 0, nb = 0, nk = 0;
  double fit_percent = std::numeric_limits<double>::quiet_NaN();
  std::string verdict;  ///< "kept", or why it was skipped
};

struct Identification {
  LinearModel model;
  int fir_delay = 0;  ///< nk read off the FIR fit
  std::vector<Candidate> candidates;
  std::string choice;  ///< a sentence: why this model
};

namespace detail {

/// Simulates the model over (u, y) rows from the measured start; NaN-free inputs.
inline std::vector<double> simulate(const LinearModel& m, std::span<const double> u, std::span<const double> y) {
  std::vector<double> ys(u.size());
  const int na = static_cast<int>(m.a.size()) - 1, nb = static_cast<int>(m.b.size());
  const int start = std::max(na, m.nk + nb - 1);
  for (std::size_t k = 0; k < u.size(); ++k) {
    const int kk = static_cast<int>(k);
    if (kk < start) {
      ys[k] = y[k];
      continue;
    }
    double v = m.intercept;
    for (int i = 1; i <= na; ++i) v -= m.a[static_cast<std::size_t>(i)] * ys[static_cast<std::size_t>(kk - i)];
    for (int j = 0; j < nb; ++j) v += m.b[static_cast<std::size_t>(j)] * u[static_cast<std::size_t>(kk - m.nk - j)];
    ys[k] = v;
  }
  return ys;
}

inline double fit_percent(std::span<const double> y, std::span<const double> ys, std::size_t from) {
  double mean = 0;
  std::size_t n = 0;
  for (std::size_t k = from; k < y.size(); ++k, ++n) mean += y[k];
  if (n == 0) return -std::numeric_limits<double>::infinity();
  mean /= static_cast<double>(n);
  double e2 = 0, v2 = 0;
  for (std::size_t k = from; k < y.size(); ++k) {
    e2 += (y[k] - ys[k]) * (y[k] - ys[k]);
    v2 += (y[k] - mean) * (y[k] - mean);
  }
  if (!std::isfinite(e2)) return -std::numeric_limits<double>::infinity();
  return 100 * (1 - std::sqrt(e2 / v2));
}

/// Polynomial in z⁻¹ stable (roots inside the unit circle), any length.
inline bool poly_stable(const std::vector<double>& c) {
  if (c.size() > 96) return false;
  auto p = Polynomial<double, 96>::make(std::span<const double>(c));
  return p && p->is_stable();
}

inline std::vector<double> poly_mul(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> r(x.size() + y.size() - 1, 0.0);
  for (std::size_t i = 0; i < x.size(); ++i)
    for (std::size_t j = 0; j < y.size(); ++j) r[i + j] += x[i] * y[j];
  return r;
}

inline std::vector<double> poly_add(std::vector<double> x, const std::vector<double>& y) {
  if (y.size() > x.size()) x.resize(y.size(), 0.0);
  for (std::size_t i = 0; i < y.size(); ++i) x[i] += y[i];
  return x;
}

/// Solves (M + μ I) x = v for a symmetric positive definite M (Cholesky; n small).
inline std::vector<double> spd_solve(std::vector<double> m, std::vector<double> v, std::size_t n) {
  for (std::size_t j = 0; j < n; ++j) {
    double d = m[j * n + j];
    for (std::size_t k = 0; k < j; ++k) d -= m[j * n + k] * m[j * n + k];
    d = std::sqrt(std::max(d, 1e-300));
    m[j * n + j] = d;
    for (std::size_t i = j + 1; i < n; ++i) {
      double s = m[i * n + j];
      for (std::size_t k = 0; k < j; ++k) s -= m[i * n + k] * m[j * n + k];
      m[i * n + j] = s / d;
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    double s = v[i];
    for (std::size_t k = 0; k < i; ++k) s -= m[i * n + k] * v[k];
    v[i] = s / m[i * n + i];
  }
  for (std::size_t ii = n; ii-- > 0;) {
    double s = v[ii];
    for (std::size_t k = ii + 1; k < n; ++k) s -= m[k * n + ii] * v[k];
    v[ii] = s / m[ii * n + ii];
  }
  return v;
}

/// Linear interpolation over failed (NaN) samples; the count replaced.
inline std::int64_t fill_gaps(std::vector<double>& y) {
  std::int64_t filled = 0;
  std::size_t last = y.size();
  for (std::size_t k = 0; k < y.size(); ++k) {
    if (std::isfinite(y[k])) {
      if (last == y.size() && k > 0)
        for (std::size_t j = 0; j < k; ++j) y[j] = y[k];
      else if (last + 1 < k)
        for (std::size_t j = last + 1; j < k; ++j)
          y[j] = y[last] + (y[k] - y[last]) * static_cast<double>(j - last) / static_cast<double>(k - last);
      filled += static_cast<std::int64_t>(k - (last == y.size() ? 0 : last + 1));
      last = k;
    }
  }
  if (last != y.size())
    for (std::size_t j = last + 1; j < y.size(); ++j) {
      y[j] = y[last];
      ++filled;
    }
  return filled;
}

}  // namespace detail

/// The loop delay: the first FIR tap (nk = 0, 24 taps, intercept) larger than a quarter of the
/// largest and 3 standard errors.
[[nodiscard]] inline Result<int> estimate_delay(std::span<const double> u, std::span<const double> y, int taps = 24) {
  auto fir = ident::fit_fir<double>(u, y, taps, 0, true);
  if (!fir) return fir.error();
  const auto& th = fir->theta;
  double big = 0;
  for (int i = 0; i < taps; ++i) big = std::max(big, std::abs(th(i)));
  for (int i = 0; i < taps; ++i)
    if (std::abs(th(i)) > 0.25 * big && std::abs(th(i)) > 3 * fir->std_errors(i)) return i;
  return make_error(ErrorCode::rank_deficient, "estimate_delay: no FIR tap stands out of the noise: the input does not move the output");
}

/// ARX structure and orders by a holdout: estimate on the first 70 %, simulate the whole record
/// and score the last 30 %. Skipped: fits whose A is unstable (the stroke showed a stable
/// actuator), non-minimum-phase fits whose b0 lies within 3 standard errors of zero (the zero
/// outside the unit circle is the dead time's rounding, not physics: nk + 1 fits it), fits the
/// least squares refuses. The simplest candidate within 1 % of the best fit wins.
[[nodiscard]] inline Result<Identification> identify(std::span<const double> u_in, std::span<const double> y_in,
                                                     int max_na = 6, int max_nb = 4) {
  std::vector<double> u(u_in.begin(), u_in.end()), y(y_in.begin(), y_in.end());
  detail::fill_gaps(y);
  Identification id;
  auto d = estimate_delay(u, y);
  if (!d) return d.error();
  id.fir_delay = *d;
  const std::size_t n = u.size(), split = n * 7 / 10;
  std::span<const double> ue(u.data(), split), ye(y.data(), split);
  double best = -std::numeric_limits<double>::infinity();
  std::vector<std::pair<LinearModel, int>> kept;
  for (int nk = std::max(1, id.fir_delay); nk <= id.fir_delay + 1; ++nk)
    for (int na = 1; na <= max_na; ++na)
      for (int nb = 1; nb <= max_nb; ++nb) {
        Candidate c{na, nb, nk, std::numeric_limits<double>::quiet_NaN(), ""};
        auto f = ident::fit_arx<double>(ue, ye, ident::ArxOrders{na, nb, nk, true});
        if (!f) {
          c.verdict = std::string("refused: ") + std::string(f.error().what());
          id.candidates.push_back(c);
          continue;
        }
        LinearModel m;
        m.a.assign(static_cast<std::size_t>(na + 1), 0.0);
        m.a[0] = 1;
        for (int i = 0; i < na; ++i) m.a[static_cast<std::size_t>(i + 1)] = f->theta(i);
        m.b.resize(static_cast<std::size_t>(nb));
        for (int j = 0; j < nb; ++j) m.b[static_cast<std::size_t>(j)] = f->theta(na + j);
        m.nk = nk;
        m.intercept = f->theta(na + nb);
        if (!detail::poly_stable(m.a)) {
          c.verdict = "skipped: unstable A (the actuator settles at rest)";
          id.candidates.push_back(c);
          continue;
        }
        if (nb > 1 && !detail::poly_stable(m.b)) {
          const double b0 = m.b[0], se = f->std_errors(na);
          if (std::abs(b0) < 3 * se) {
            c.verdict = "skipped: non-minimum-phase with b0 = " + std::to_string(b0) + " within 3 standard errors (" +
                        std::to_string(se) + ") of zero: the dead time is nk + 1";
            id.candidates.push_back(c);
            continue;
          }
        }
        const auto ys = detail::simulate(m, u, y);
        c.fit_percent = detail::fit_percent(y, ys, split);
        m.fit_percent = c.fit_percent;
        c.verdict = "kept";
        best = std::max(best, c.fit_percent);
        kept.emplace_back(m, na + nb);
        id.candidates.push_back(c);
      }
  if (kept.empty()) return make_error(ErrorCode::rank_deficient, "identify: no ARX candidate is physical (see the candidates)");
  const std::pair<LinearModel, int>* pick = nullptr;
  for (const auto& k : kept)
    if (k.first.fit_percent >= best - 1.0 && (pick == nullptr || k.second < pick->second)) pick = &k;
  id.model = pick->first;
  id.choice = "ARX na = " + std::to_string(id.model.a.size() - 1) + ", nb = " + std::to_string(id.model.b.size()) +
              ", nk = " + std::to_string(id.model.nk) + ": the fewest parameters within 1 % of the best validation fit (" +
              std::to_string(best) + " %)";
  return id;
}

/// A model response with the loop's perturbation: gain g, δ more samples of delay.
struct Perturbation {
  double gain = 1;
  double extra_delay = 0;  ///< samples; a fraction is a pure phase lag e^{−jωδ} (frequency checks only)
};

[[nodiscard]] inline std::vector<Perturbation> robust_set() {
  return {{1, 0}, {0.8, 0}, {1.2, 0}, {1, 1}, {0.8, 1}, {1.2, 1}};
}

/// C(e^{jω}) of kp + ki z⁻¹/(1 − z⁻¹).
[[nodiscard]] inline cplx feedback_response(double kp, double ki, double omega) noexcept {
  if (ki == 0) return kp;  // (0 · z⁻¹/(1 − z⁻¹) would be NaN at ω = 0)
  const cplx z1 = std::polar(1.0, -omega);
  return kp + ki * z1 / (1.0 - z1);
}

/// Stable closed loop and modulus margin ≥ `modulus` for every perturbation.
[[nodiscard]] inline bool feedback_robust(const LinearModel& m, double kp, double ki, double modulus = 0.5) {
  for (const auto& p : robust_set()) {
    // A (1 − z⁻¹) + g z^{−nk−δ} B (kp (1 − z⁻¹) + ki z⁻¹)   (ki = 0: A + g z^{−nk−δ} B kp)
    std::vector<double> ctrl = ki != 0 ? std::vector<double>{kp, ki - kp} : std::vector<double>{kp};
    std::vector<double> left = ki != 0 ? detail::poly_mul(m.a, {1.0, -1.0}) : m.a;
    std::vector<double> delayed(static_cast<std::size_t>(m.nk + static_cast<int>(p.extra_delay)), 0.0);
    for (double c : m.b) delayed.push_back(p.gain * c);
    const auto ch = detail::poly_add(left, detail::poly_mul(delayed, ctrl));
    if (!detail::poly_stable(ch)) return false;
    for (int i = 1; i <= 1024; ++i) {
      const double w = std::numbers::pi * i / 1024;
      const cplx l = p.gain * m.response(w) * std::polar(1.0, -w * p.extra_delay) * feedback_response(kp, ki, w);
      if (std::abs(1.0 + l) < modulus) return false;
    }
  }
  return true;
}

struct FeedbackDesign {
  double kp = 0, ki = 0;          ///< deployed with the memory: kp only (ki = 0)
  double kp_alone = 0, ki_alone = 0;  ///< without a memory (aperiodic references)
  std::string note;
};

/// The largest robust gain on a grid, halved: kp alone (with the memory) and ki (+ kp/4) alone.
[[nodiscard]] inline FeedbackDesign design_feedback(const LinearModel& m) {
  FeedbackDesign d;
  const double g0 = std::max(std::abs(m.dc_gain()), 1e-12);
  const double sign = m.dc_gain() < 0 ? -1.0 : 1.0;  // an actuator whose output falls with the command
  const auto largest = [&](auto passes) {
    double last = 0;
    for (int i = 0; i <= 60; ++i) {
      const double k = sign * std::pow(10.0, -5.0 + 6.0 * i / 60.0) / g0;  // 1e-5 … 10 over the DC gain
      if (!passes(k)) break;
      last = k;
    }
    return last;
  };
  d.kp = 0.5 * largest([&](double k) { return feedback_robust(m, k, 0); });
  d.ki_alone = 0.5 * largest([&](double k) { return feedback_robust(m, 0.25 * d.kp, k); });
  d.kp_alone = d.ki_alone != 0 ? 0.25 * d.kp : d.kp;
  if (d.ki_alone != 0 && !feedback_robust(m, d.kp_alone, d.ki_alone)) d.kp_alone = 0;
  d.note = "kp = " + std::to_string(d.kp) + " (half the largest with modulus margin >= 0.5 at gain 0.8/1/1.2 and delay +0/+1)";
  return d;
}

/// Zero-phase Q: Blackman-windowed sinc of cutoff ω_c (rad/sample), half taps q0 … qH, scaled so
/// that max |Q| = 1 (Q(1) = 1 up to the window's ripple).
[[nodiscard]] inline std::vector<double> design_q(double wc, int h) {
  std::vector<double> q(static_cast<std::size_t>(h + 1));
  const double m = 2.0 * h;
  for (int i = 0; i <= h; ++i) {
    const double n = i + h;  // window index of tap i in 0 … 2H
    const double w = 0.42 - 0.5 * std::cos(2 * std::numbers::pi * n / m) + 0.08 * std::cos(4 * std::numbers::pi * n / m);
    const double s = i == 0 ? wc / std::numbers::pi : std::sin(wc * i) / (std::numbers::pi * i);
    q[static_cast<std::size_t>(i)] = w * s;
  }
  const auto resp = [&](double th) {
    double v = q[0];
    for (int i = 1; i <= h; ++i) v += 2 * q[static_cast<std::size_t>(i)] * std::cos(i * th);
    return v;
  };
  double peak = 0;
  for (int g = 0; g <= 1024; ++g) peak = std::max(peak, std::abs(resp(std::numbers::pi * g / 1024)));
  const double dc = resp(0);
  const double scale = 1.0 / std::max(peak, dc);
  for (auto& v : q) v *= scale;
  return q;
}

[[nodiscard]] inline double q_response(const std::vector<double>& q, double th) noexcept {
  double v = q[0];
  for (std::size_t i = 1; i < q.size(); ++i) v += 2 * q[i] * std::cos(static_cast<double>(i) * th);
  return v;
}

/// P = G/(1 + G C) with the perturbation.
[[nodiscard]] inline cplx learning_path(const LinearModel& m, double kp, double ki, const Perturbation& p, double w) {
  const cplx g = p.gain * m.response(w) * std::polar(1.0, -w * p.extra_delay);
  return g / (1.0 + g * feedback_response(kp, ki, w));
}

/// The model's measured relative error δ(ω) = |Ĝ(ω)/G(ω) − 1| + 2 σ_Ĝ/|Ĝ|, Ĝ the empirical
/// response of a record (Welch: Hann segments of 512 samples, half overlap; Bendat & Piersol,
/// Random Data, 4th ed. 2010, §9.2: the estimate's relative standard error
/// √((1 − γ²)/(2 n γ²)), γ² the coherence, n the segments), on `bins` + 1 angles in [0, π].
/// The memory's check treats it as multiplicative uncertainty: G (1 + Δ), |Δ| ≤ δ(ω).
struct Uncertainty {
  std::vector<double> delta;  ///< at ω_i = π i / bins

  [[nodiscard]] double at(double w) const noexcept {
    if (delta.empty()) return 0;
    const double x = w / std::numbers::pi * static_cast<double>(delta.size() - 1);
    const auto i = static_cast<std::size_t>(std::clamp(x, 0.0, static_cast<double>(delta.size() - 1)));
    const std::size_t j = std::min(i + 1, delta.size() - 1);
    const double f = std::clamp(x - static_cast<double>(i), 0.0, 1.0);
    return (1 - f) * delta[i] + f * delta[j];
  }
};

[[nodiscard]] inline Uncertainty model_uncertainty(const LinearModel& m, std::span<const double> u_in,
                                                   std::span<const double> y_in, int bins = 128) {
  Uncertainty out;
  std::vector<double> y(y_in.begin(), y_in.end());
  detail::fill_gaps(y);
  const std::size_t len = 512, hop = 256;
  if (u_in.size() < 2 * len) return out;
  double um = 0, ym = 0;
  for (std::size_t k = 0; k < u_in.size(); ++k) {
    um += u_in[k];
    ym += y[k];
  }
  um /= static_cast<double>(u_in.size());
  ym /= static_cast<double>(u_in.size());
  std::vector<double> win(len);
  for (std::size_t i = 0; i < len; ++i) win[i] = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * static_cast<double>(i) / len);
  std::vector<double> suu(static_cast<std::size_t>(bins + 1), 0.0), syy = suu;
  std::vector<cplx> syu(static_cast<std::size_t>(bins + 1), 0.0);
  int segments = 0;
  std::vector<cplx> rot(len);
  for (std::size_t start = 0; start + len <= u_in.size(); start += hop, ++segments)
    for (int b = 0; b <= bins; ++b) {
      const double w = std::numbers::pi * b / bins;
      cplx fu = 0, fy = 0, z = 1;
      const cplx step = std::polar(1.0, -w);
      for (std::size_t i = 0; i < len; ++i, z *= step) {
        fu += win[i] * (u_in[start + i] - um) * z;
        fy += win[i] * (y[start + i] - ym) * z;
      }
      const auto bi = static_cast<std::size_t>(b);
      suu[bi] += std::norm(fu);
      syy[bi] += std::norm(fy);
      syu[bi] += fy * std::conj(fu);
    }
  out.delta.resize(static_cast<std::size_t>(bins + 1));
  for (int b = 0; b <= bins; ++b) {
    const auto bi = static_cast<std::size_t>(b);
    const double w = std::numbers::pi * b / bins;
    const cplx gm = m.response(std::max(w, 1e-6));
    if (!(suu[bi] > 0) || !(syy[bi] > 0) || std::abs(gm) == 0) {
      out.delta[bi] = 1e9;
      continue;
    }
    const cplx ge = syu[bi] / suu[bi];
    const double coh = std::min(1.0, std::norm(syu[bi]) / (suu[bi] * syy[bi]));
    const double rel_se = coh > 0 ? std::sqrt((1 - coh) / (2.0 * segments * coh)) : 1e9;
    out.delta[bi] = std::abs(ge / gm - 1.0) + 2 * rel_se;
  }
  // DC: the window's leakage makes bin 0 unreliable; take bin 1's.
  if (out.delta.size() > 1) out.delta[0] = out.delta[1];
  return out;
}

struct MemoryDesign {
  bool ok = false;
  double cutoff = 0;        ///< ω_c, rad/sample
  double cutoff_hz = 0;
  double gain = 0;          ///< kr
  double gain_low = 0;      ///< kr in the low band (ω ≤ 0.1 ω_c, tapering to kr at 0.3 ω_c)
  int lead = 0;
  std::vector<double> filter, q;
  double worst = 0;         ///< max |Q (1 − e^{jωm} L P)| over the robust set
  double nominal = 0;       ///< the same at the nominal model
  double predicted = 0;     ///< `predicted_residual` of the targets (0: designed without targets)
  std::string note;
};

/// max_ω |Q (1 − e^{jωm} L P)| for one perturbation.
/// With `unc`: |Q| (|1 − z^m L P| + |z^m L P| δ(ω)), the bound over every G (1 + Δ), |Δ| ≤ δ.
[[nodiscard]] inline double small_gain(const LinearModel& m, double kp, double ki, const Perturbation& p,
                                       const std::vector<double>& filter, int lead, const std::vector<double>& q,
                                       const Uncertainty* unc = nullptr, int grid = 1024) {
  double worst = 0;
  for (int i = 0; i <= grid; ++i) {
    const double w = std::numbers::pi * i / grid;
    cplx l = 0;
    for (std::size_t t = 0; t < filter.size(); ++t) l += filter[t] * std::polar(1.0, -w * static_cast<double>(t));
    const cplx lp = std::polar(1.0, w * lead) * l * learning_path(m, kp, ki, p, w);
    const double a = std::abs(q_response(q, w)) * (std::abs(1.0 - lp) + (unc ? std::abs(lp) * unc->at(w) : 0.0));
    if (!std::isfinite(a)) return std::numeric_limits<double>::infinity();
    worst = std::max(worst, a);
  }
  return worst;
}

/// What a memory must remove for one reference: the harmonics n ω₀ (rad/sample) of its
/// fundamental below π, each with the error it is expected to carry without the memory, relative
/// to the reference's amplitude A (half its range). The reference's own tones R_n, and the
/// distortion a hysteresis loop adds to each tone R_j at its harmonics: taken as 10 % of the
/// tone falling as 1/k² (a triangle-like branch shape), so c_n = (R_n + 0.1 Σ_{j | n, j < n}
/// R_j (j/n)²) / A. The design multiplies c_n by the feedback's sensitivity |1/(1 + G C)|.
/// `periods`: how many periods a run is judged after (the transient's share of the figure).
struct MemoryTarget {
  double omega0 = 0;
  std::vector<double> weight;  ///< c_1, c_2, … (harmonic n = index + 1)
  double periods = 0;
};

/// The target of a reference of fundamental ω₀ (rad/sample) from its samples over a whole
/// number of periods (R_j by correlation with e^{−j j ω₀ k}).
[[nodiscard]] inline MemoryTarget memory_target(std::span<const double> samples, double omega0, double periods) {
  MemoryTarget t;
  if (!(omega0 > 0 && omega0 < std::numbers::pi / 2) || samples.size() < 4) return t;
  t.omega0 = omega0;
  t.periods = periods;
  const auto harmonics = static_cast<std::size_t>(std::ceil(std::numbers::pi / omega0)) - 1;  // n ω₀ < π
  std::vector<double> r(harmonics + 1, 0.0);
  double mean = 0, lo = samples[0], hi = samples[0];
  for (double v : samples) {
    mean += v / static_cast<double>(samples.size());
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  const double amplitude = 0.5 * (hi - lo);
  if (!(amplitude > 0)) return t;
  for (std::size_t j = 1; j <= harmonics; ++j) {
    cplx acc = 0;
    const cplx step = std::polar(1.0, -omega0 * static_cast<double>(j));
    cplx z = 1;
    for (std::size_t k = 0; k < samples.size(); ++k, z *= step) acc += (samples[k] - mean) * z;
    r[j] = std::abs(acc) * 2 / static_cast<double>(samples.size());
  }
  double peak = 0;
  for (double v : r) peak = std::max(peak, v);
  t.weight.assign(harmonics, 0.0);
  for (std::size_t j = 1; j <= harmonics; ++j) {
    if (!(r[j] > 1e-3 * peak)) continue;  // leakage of the window, not a tone
    t.weight[j - 1] += r[j] / amplitude;
    for (std::size_t k = 2; j * k <= harmonics; ++k) t.weight[j * k - 1] += 0.1 * r[j] / amplitude / static_cast<double>(k * k);
  }
  return t;
}

/// S(ω) = max over the robust set of |1 − e^{jωm} L P| (+ |e^{jωm} L P| δ(ω) with the measured
/// uncertainty), on ω_i = π i / grid: the memory is stable over the set when |Q(ω)| S(ω) < 1.
[[nodiscard]] inline std::vector<double> learning_sensitivity(const LinearModel& m, double kp, double ki,
                                                              const std::vector<Perturbation>& set,
                                                              const std::vector<LinearModel>& others,
                                                              const std::vector<double>& filter, int lead,
                                                              const Uncertainty* unc, int grid = 1024) {
  std::vector<double> s(static_cast<std::size_t>(grid + 1), 0.0);
  for (int i = 0; i <= grid; ++i) {
    const double w = std::numbers::pi * i / grid;
    cplx l = 0;
    for (std::size_t t = 0; t < filter.size(); ++t) l += filter[t] * std::polar(1.0, -w * static_cast<double>(t));
    l *= std::polar(1.0, w * lead);
    double worst = 0;
    for (const auto& p : set) {
      const cplx lp = l * learning_path(m, kp, ki, p, w);
      worst = std::max(worst, std::abs(1.0 - lp) + (unc ? std::abs(lp) * unc->at(w) : 0.0));
    }
    for (const auto& o : others)
      for (double d : {0.0, 1.0}) worst = std::max(worst, std::abs(1.0 - l * learning_path(o, kp, ki, Perturbation{1, d}, w)));
    s[static_cast<std::size_t>(i)] = std::isfinite(worst) ? worst : std::numeric_limits<double>::infinity();
  }
  return s;
}

/// The predicted steady RMS error, relative to the amplitude, of the worst target with a memory
/// (Q, kr L, m) on the nominal model: harmonic n's error without the memory (the target's
/// weights, already times the feedback's sensitivity) times |1 − Q| / |1 − Q (1 − e^{jωm} L P)|
/// plus the transient left after the target's periods at `transient_rate` times that learning
/// rate, |Q (1 − ρ e^{jωm} L P)|^periods (a hysteretic actuator may learn slower than its model).
[[nodiscard]] inline double predicted_residual(const LinearModel& m, double kp, double ki, const std::vector<double>& filter,
                                               int lead, const std::vector<double>& q,
                                               const std::vector<MemoryTarget>& targets, double transient_rate = 1) {
  double worst = 0;
  for (const auto& t : targets) {
    double sum = 0;
    for (std::size_t k = 0; k < t.weight.size(); ++k) {
      const double w2 = t.weight[k] * t.weight[k];
      if (w2 < 1e-12) continue;
      const double w = t.omega0 * static_cast<double>(k + 1);
      cplx l = 0;
      for (std::size_t i = 0; i < filter.size(); ++i) l += filter[i] * std::polar(1.0, -w * static_cast<double>(i));
      const cplx lp = std::polar(1.0, w * lead) * l * learning_path(m, kp, ki, Perturbation{}, w);
      const double qv = q_response(q, w);
      const double loop = std::abs(qv * (1.0 - lp));
      const double steady = std::abs(1.0 - qv) / std::max(1e-12, std::abs(1.0 - qv * (1.0 - lp)));
      // The transient at `transient_rate` times the model's learning rate: a hysteretic actuator
      // may learn slower than its linear model says (a Bouc–Wen rig: 0.85 per period where the
      // model gave 0.67, about half the rate).
      const double slow = std::abs(qv * (1.0 - transient_rate * lp));
      const double e = loop < 1 ? steady + std::pow(std::min(slow, 1.0), t.periods) : 1e3;
      sum += w2 * e * e;
    }
    worst = std::max(worst, std::sqrt(0.5 * sum));
  }
  return worst;
}

/// The memory. For each cutoff ω_c of the ladder: L, the model inverse fitted up to 1.5 ω_c with
/// the lead of the smallest residual, and the Blackman Q of that cutoff; for each gain kr the
/// robust small-gain check with `margin`. Without `targets`: the widest cutoff, then the largest
/// kr, that passes (kr ≥ 0.45 first). With targets (the references' harmonics): of all that
/// pass, the smallest `predicted_residual` — a reference's high harmonics may favour a wider Q
/// at a smaller kr, a slow one the larger kr.
/// `max_lead` from the shortest period it must serve (⌊N⌋ − H − 1). `others`: models identified
/// from other records of the same rig (another excitation level): the check holds for each of
/// them too, at delay +0 and +1 — the measured model uncertainty.
[[nodiscard]] inline MemoryDesign design_memory(const LinearModel& m, double kp, double ki, int max_lead,
                                                const std::vector<LinearModel>& others = {},
                                                const Uncertainty* unc = nullptr, int taps = 32, int q_half = 16,
                                                double margin = 0.03, const std::vector<MemoryTarget>& targets = {},
                                                double transient_rate = 1) {
  MemoryDesign best;
  double best_score = std::numeric_limits<double>::infinity();
  const double ladder[] = {0.5, 0.45, 0.4, 0.36, 0.32, 0.28, 0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.063, 0.05};
  const double gains[] = {0.8, 0.6, 0.45, 0.33, 0.25};
  // The set adds 1.5 samples of delay at nominal gain: one for the loop's, half a sample for the
  // phase a model misses near the cutoff (a resonance the ARX fit flattens; the hysteresis's
  // amplitude-dependent phase); every member carries the measured uncertainty as well.
  // The gain range widens to what the other records measured: a hysteretic actuator's gain
  // depends on the amplitude (the levels' models differ by it), and the memory must hold over it.
  double g_lo = 0.8, g_hi = 1.2;
  const double g0 = m.dc_gain();
  for (const auto& o : others) {
    const double r = o.dc_gain() / g0;
    if (!(std::isfinite(r) && r > 0)) continue;
    g_lo = std::min(g_lo, 0.8 * r);
    g_hi = std::max(g_hi, 1.2 * r);
  }
  std::vector<Perturbation> set;
  for (double d : {0.0, 1.0})
    for (double g : {1.0, g_lo, g_hi}) set.push_back({g, d});
  set.push_back({1, 1.5});
  max_lead = std::clamp(max_lead, 0, 64);
  const bool targeted = !targets.empty();
  // The error each harmonic carries without the memory: the target's share times the feedback's
  // sensitivity there.
  std::vector<MemoryTarget> felt = targets;
  for (auto& t : felt)
    for (std::size_t k = 0; k < t.weight.size(); ++k) {
      const double w = t.omega0 * static_cast<double>(k + 1);
      const cplx g = m.response(w);
      t.weight[k] *= std::abs(1.0 / (1.0 + g * feedback_response(kp, ki, w)));
    }
  std::vector<std::vector<double>> fits;  // L per ladder step (unit gain)
  std::vector<std::vector<double>> lows;  // L_W per ladder step (the low band's target)
  std::vector<int> leads;
  // L by least squares for a lead: e^{jωm} L P ≈ target(ω) over ω ≤ 1.5 ω_c.
  const auto solve_l = [&](double wc, int lead, const auto& target, double* residual) {
    const int grid = 256;
    const double band = std::min(std::numbers::pi, 1.5 * wc);
    const auto n = static_cast<std::size_t>(taps);
    std::vector<double> mm(n * n, 0.0), v(n, 0.0);
    std::vector<cplx> row(n);
    for (int g = 0; g <= grid; ++g) {
      const double w = band * g / grid;
      const cplx pw = learning_path(m, kp, ki, Perturbation{}, w);
      const double t = target(w);
      for (std::size_t i = 0; i < n; ++i) row[i] = std::polar(1.0, w * (lead - static_cast<double>(i))) * pw;
      for (std::size_t i = 0; i < n; ++i) {
        v[i] += t * row[i].real();  // a real target t + 0j
        for (std::size_t j = 0; j < n; ++j) mm[i * n + j] += (std::conj(row[i]) * row[j]).real();
      }
    }
    double tr = 0;
    for (std::size_t i = 0; i < n; ++i) tr += mm[i * n + i];
    for (std::size_t i = 0; i < n; ++i) mm[i * n + i] += 1e-6 * tr / static_cast<double>(n);
    auto l = detail::spd_solve(mm, v, n);
    if (residual) {
      double res = 0;
      for (int g = 0; g <= grid; ++g) {
        const double w = band * g / grid;
        cplx lw = 0;
        for (std::size_t i = 0; i < n; ++i) lw += l[i] * std::polar(1.0, -w * static_cast<double>(i));
        res += std::norm(std::polar(1.0, w * lead) * lw * learning_path(m, kp, ki, Perturbation{}, w) - target(w));
      }
      *residual = res;
    }
    return l;
  };
  const auto fit_l = [&](double wc, int& best_m) {
    double best_res = std::numeric_limits<double>::infinity();
    std::vector<double> best_l;
    const auto one = [](double) { return 1.0; };
    for (int lead = 0; lead <= max_lead; ++lead) {
      double res = 0;
      auto l = solve_l(wc, lead, one, &res);
      if (res < best_res) {
        best_res = res;
        best_l = std::move(l);
        best_m = lead;
      }
    }
    return best_l;
  };
  // The low band, where a delay or a phase the model misses costs little: W = 1 up to 0.1 ω_c,
  // a raised cosine to 0 at 0.3 ω_c. L = kr L₁ + (kr_low − kr) L_W learns faster there.
  const auto low_band = [](double wc) {
    return [wc](double w) {
      const double a = 0.1 * wc, b = 0.3 * wc;
      if (w <= a) return 1.0;
      if (w >= b) return 0.0;
      return 0.5 * (1 + std::cos(std::numbers::pi * (w - a) / (b - a)));
    };
  };
  const auto accept = [&](double frac, double kr, int lead, std::vector<double> l, std::vector<double> q, double worst) {
    best.ok = true;
    best.cutoff = frac * std::numbers::pi;
    best.gain = kr;
    best.lead = lead;
    best.filter = std::move(l);
    best.q = std::move(q);
    best.worst = worst;
    best.nominal = small_gain(m, kp, ki, Perturbation{}, best.filter, lead, best.q);
    best.note = "cutoff " + std::to_string(frac) + " pi, kr = " +
                std::to_string(kr) + ", lead " + std::to_string(lead) + ": max |Q(1 - z^m L P)| = " + std::to_string(worst) +
                " over gain " + std::to_string(g_lo) + "/1/" + std::to_string(g_hi) + " and delay +0/+1/+1.5" +
                (others.empty() ? std::string() : " and the other level's model");
  };
  for (int pass = 0; pass < (targeted ? 1 : 2); ++pass)
    for (std::size_t f = 0; f < std::size(ladder); ++f) {
      const double frac = ladder[f];
      const double wc = frac * std::numbers::pi;
      if (fits.size() <= f) {
        int lead = 0;
        fits.push_back(fit_l(wc, lead));
        leads.push_back(lead);
        lows.push_back(solve_l(wc, lead, low_band(wc), nullptr));
      }
      const auto q_sinc = design_q(wc, q_half);
      for (const double kr : gains) {
        if (!targeted && pass == 0 && kr < 0.45) break;
        std::vector<double> l = fits[f];
        for (auto& v : l) v *= kr;
        const auto sens = learning_sensitivity(m, kp, ki, set, others, l, leads[f], unc);
        double worst = 0;
        for (std::size_t i = 0; i < sens.size(); ++i)
          worst = std::max(worst, std::abs(q_response(q_sinc, std::numbers::pi * static_cast<double>(i) /
                                                                  static_cast<double>(sens.size() - 1))) * sens[i]);
        if (!(worst <= 1 - margin)) continue;
        // The low band learns as fast as the check allows: a slow reference's transient is what
        // a short run sees of it.
        double kr_low = kr;
        if (targeted)
          for (const double lo : gains) {
            if (!(lo > kr)) break;
            std::vector<double> l2 = l;
            for (std::size_t i = 0; i < l2.size(); ++i) l2[i] += (lo - kr) * lows[f][i];
            const auto s2 = learning_sensitivity(m, kp, ki, set, others, l2, leads[f], unc);
            double w2 = 0;
            for (std::size_t i = 0; i < s2.size(); ++i)
              w2 = std::max(w2, std::abs(q_response(q_sinc, std::numbers::pi * static_cast<double>(i) /
                                                            static_cast<double>(s2.size() - 1))) * s2[i]);
            if (w2 <= 1 - margin) {
              l = std::move(l2);
              worst = w2;
              kr_low = lo;
              break;
            }
          }
        const double score = targeted ? predicted_residual(m, kp, ki, l, leads[f], q_sinc, felt, transient_rate) : 0;
        if (score < best_score) {
          best_score = score;
          accept(frac, kr, leads[f], l, q_sinc, worst);
          best.gain_low = kr_low;
          if (kr_low != kr) best.note += "; below " + std::to_string(0.1 * frac) + " pi kr = " + std::to_string(kr_low);
        }
        if (!targeted) return best;
      }
    }
  if (best.ok) {
    best.predicted = best_score;
    best.note += "; predicted steady RMS " + std::to_string(100 * best_score) +
                 " % of the amplitude (worst reference, on the model, 10 % hysteresis distortion assumed)";
    return best;
  }
  best.note = "no cutoff of the ladder down to 0.05 pi passes the robust small-gain check";
  return best;
}

}  // namespace magctl::commission
