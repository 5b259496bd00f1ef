#pragma once
// From a recorded CSV to a running controller, every step a library call (docs/pipeline.md):
//
//   CSV ──io::read_csv──▶ (u, y) ──ident::fit_pem──▶ model ──model_to_json, write_output_file / load_model──▶ model
//       ──realise_minimal──▶ state space ──suggest_sliding_mode / suggest_pid──▶ parameters
//       ──LuenbergerObserver + SlidingModeLaw / Pid──▶ controller ──▶ closed loop on the rig
//
// The "rig" is simulated here so the example runs anywhere: a known plant generates the
// identification record (written as CSV, then read back like any recorded file) and is the
// plant the controllers are run against. Two rigs: a Box–Jenkins plant whose structure
// (nb = 2, nf = 2, nk = 2) needs the minimal realisation, and the thesis's model.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>
#include <tuple>
#include <utility>
#include <span>
#include <string>
#include <vector>

#include "magctl/control/design.hpp"
#include "magctl/control/error_feedback.hpp"
#include "magctl/control/observer_controller.hpp"
#include "magctl/control/pid.hpp"
#include "magctl/control/sliding_mode.hpp"
#include "magctl/ident/fit_metrics.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/io/csv.hpp"
#include "magctl/io/model_json.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/observe/luenberger.hpp"
#include "magctl/observe/pole_placement.hpp"

#include "../common/output_file.hpp"

namespace magctl::pipeline {

/// A simulated rig: the true plant y = B/F u(t − nk) + C/D e, and how it is excited.
struct Rig {
  std::string name;
  std::vector<double> b, f;       ///< true plant, B(q) and F(q) (f[0] = 1)
  int nk = 0;                     ///< true dead time, samples
  std::vector<double> c{1.0}, d{1.0};  ///< noise colouring C/D (monic)
  double noise_std = 0.02;        ///< σ of the white e(t) [µm]
  ident::PemOrders orders;        ///< the structure identified
};

/// Box–Jenkins rig: a damped resonance (poles 0.8 ± 0.2j), one sample of transport and one of
/// the converter (nk = 2), B with two coefficients and no direct term: nb = nf = 2, nk = 2, the
/// structure that needs the minimal realisation.
inline Rig bj_rig() {
  Rig r;
  r.name = "bj-rig";
  r.b = {0.6, 0.4};
  r.f = {1.0, -1.6, 0.68};
  r.nk = 2;
  r.c = {1.0, 0.5};
  r.d = {1.0, -0.9};
  r.noise_std = 0.02;
  r.orders = ident::PemOrders::bj(2, 1, 1, 2, 2);
  return r;
}

/// The thesis's model read as discrete time at 4 kHz (docs/thesis.md, corrections 1, 2, 9):
/// B = [7.56088, −7.5816, 0.2708], F = [1, −1.2872, 0.29768], dead time 3, white output noise.
inline Rig thesis_rig() {
  Rig r;
  r.name = "thesis";
  r.b = {7.56088, -7.5816, 0.2708};
  r.f = {1.0, -1.2872, 0.29768};
  r.nk = 3;
  r.noise_std = 0.05;
  r.orders = ident::PemOrders::oe(3, 2, 3);
  return r;
}

inline constexpr double sample_rate_hz = 4000;
inline constexpr double sample_time_s = 1.0 / sample_rate_hz;
inline constexpr double command_limit_v = 4;

/// Runs the difference equation of B/F (delay nk) and C/D on u and e, directly (no state
/// space: an independent computation of the rig).
inline std::vector<double> simulate_rig(const Rig& rig, std::span<const double> u, std::span<const double> e) {
  const auto filter = [](const std::vector<double>& num, const std::vector<double>& den, int delay,
                         std::span<const double> x) {
    std::vector<double> y(x.size(), 0.0);
    for (std::size_t t = 0; t < x.size(); ++t) {
      double acc = 0;
      for (std::size_t i = 0; i < num.size(); ++i)
        if (t >= i + std::size_t(delay)) acc += num[i] * x[t - i - std::size_t(delay)];
      for (std::size_t i = 1; i < den.size(); ++i)
        if (t >= i) acc -= den[i] * y[t - i];
      y[t] = acc;
    }
    return y;
  };
  std::vector<double> y = filter(rig.b, rig.f, rig.nk, u);
  const std::vector<double> v = filter(rig.c, rig.d, 0, e);
  for (std::size_t t = 0; t < y.size(); ++t) y[t] += v[t];
  return y;
}

/// Step 0 (the rig, simulated): an identification record, written as CSV with columns t, u, y.
/// The input is a random binary signal of ±1 V that switches with probability 0.15 per sample:
/// it excites every frequency (a single sine or the thesis's two sines would leave an
/// OE(3, 2) or BJ(2, 1, 1, 2) regressor rank deficient).
inline Status write_record(const Rig& rig, const std::string& path, int samples, unsigned seed) {
  std::mt19937 gen(seed);
  std::bernoulli_distribution flip(0.15);
  std::normal_distribution<double> noise(0.0, rig.noise_std);
  std::vector<double> u(static_cast<std::size_t>(samples)), e(static_cast<std::size_t>(samples));
  double level = 1.0;
  for (std::size_t t = 0; t < u.size(); ++t) {
    if (flip(gen)) level = -level;
    u[t] = level;
    e[t] = noise(gen);
  }
  const std::vector<double> y = simulate_rig(rig, u, e);
  std::string text = "t,u,y\n";
  text.reserve(text.size() + u.size() * 72);
  char line[96];
  for (std::size_t t = 0; t < u.size(); ++t) {
    const int n = std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g\n", double(t) * sample_time_s, u[t], y[t]);
    text.append(line, std::size_t(n));
  }
  // Written whole or not at all (docs/tools.md, "Output files"): an interrupted run leaves the
  // old record or none, never a truncated one under the final name.
  if (auto err = tools::write_output_file(path, text)) return make_error(ErrorCode::io_error, *err);
  return {};
}

/// Step 3's hand-over: the model file as io::save_model writes it, by the same output rule.
inline Status write_model(const std::string& path, const io::IdentifiedModel& m) {
  if (auto err = tools::write_output_file(path, io::model_to_json(m).dump(2) + "\n"))
    return make_error(ErrorCode::io_error, *err);
  return {};
}

/// What one run of the pipeline found and reached.
struct Report {
  std::string rig;
  ident::PolyModel<double> identified;  ///< as loaded back from the JSON file
  double fit_percent = 0;                ///< simulation fit on the record
  int states = 0;                        ///< order of the minimal realisation
  SlidingModeSuggestion<double, up_to<8>> smc;
  PidSuggestion<double> pid;
  double rms_open = 0;  ///< RMS of the reference itself (no control)
  double rms_smc = 0, max_smc = 0;
  double rms_pid = 0, max_pid = 0;
};

/// The closed-loop test: a 20 µm, 50 Hz sine for 2 s at 4 kHz; errors over the last second.
inline constexpr double amplitude_um = 20;
inline constexpr double frequency_hz = 50;
inline constexpr long loop_samples = 8000;

inline double reference(long k) {
  return amplitude_um * std::sin(2 * std::numbers::pi * frequency_hz * double(k) * sample_time_s);
}

/// Runs `controller` (u = c.step(r, y)) against the rig's true plant with white measurement
/// noise of σ = 0.02 µm; the reference passed is r(k + preview) (a periodic reference is
/// known ahead). Returns {RMS, max} of r(k) − y(k) over the last second.
template <class Controller>
std::pair<double, double> closed_loop(const Rig& rig, Controller& c, int preview, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  // The true plant, run by its difference equation as the record was.
  std::vector<double> us(std::size_t(loop_samples), 0.0), ys(std::size_t(loop_samples), 0.0);
  double y_measured = 0, ss = 0, mx = 0;
  for (long k = 0; k < loop_samples; ++k) {
    const double uk = c.step(reference(k + preview), y_measured);
    us[std::size_t(k)] = uk;
    double acc = 0;
    for (std::size_t i = 0; i < rig.b.size(); ++i) {
      const long j = k - long(i) - rig.nk;
      if (j >= 0) acc += rig.b[i] * us[std::size_t(j)];
    }
    for (std::size_t i = 1; i < rig.f.size(); ++i)
      if (k >= long(i)) acc -= rig.f[i] * ys[std::size_t(k) - i];
    ys[std::size_t(k)] = acc;
    y_measured = acc + noise(gen);
    if (k >= loop_samples - long(sample_rate_hz)) {
      const double e = reference(k) - acc;
      ss += e * e;
      mx = std::max(mx, std::abs(e));
    }
  }
  return {std::sqrt(ss / sample_rate_hz), mx};
}

/// The plant part of an identified model as a rig (y = B/(A F) u(t − nk), no noise): what
/// the controllers can be tried on when the real rig is not at hand.
inline Result<Rig> rig_from_model(const ident::PolyModel<double>& m, std::string name) {
  auto den = multiply(m.a, m.f);
  if (!den) return den.error();
  Rig r;
  r.name = std::move(name);
  for (int i = 0; i < int(m.b.size()); ++i) r.b.push_back(m.b[i]);
  for (int i = 0; i < int(den->size()); ++i) r.f.push_back((*den)[i]);
  r.nk = m.nk;
  r.noise_std = 0;
  return r;
}

/// Steps 4–7 for an identified model: realise, design, build both controllers, run them
/// against `truth`.
inline Result<Report> control(const Rig& truth, const ident::PolyModel<double>& model, double T) {
  Report rep;
  rep.rig = truth.name;
  rep.identified = model;

  // 4. Minimal realisation, dead time included, order decided at run time (≤ 8).
  auto sys = realise_minimal<8>(model, T);
  if (!sys) return sys.error();
  rep.states = int(sys->order());

  // 5. Sliding mode: starting values and observer poles from the model.
  const Limits<double> limits{-command_limit_v, command_limit_v};
  auto smc_design = suggest_sliding_mode(*sys, SlidingModeSpec<double>{.limits = limits});
  if (!smc_design) return smc_design.error();
  rep.smc = *smc_design;
  auto gain = place_observer_poles(*sys, smc_design->poles());
  if (!gain) return gain.error();
  auto obs = LuenbergerObserver<double, up_to<8>>::make(*sys, *gain);
  if (!obs) return obs.error();
  auto law = SlidingModeLaw<double, up_to<8>, Saturation>::make(*sys, smc_design->params);
  if (!law) return law.error();
  auto smc = make_observer_controller<Sampling::command_first, 8>(*obs, *law, limits);
  if (!smc) return smc.error();

  // 6. PID: loop-shaping starting values from the same model.
  auto pid_design = suggest_pid(*sys, 0, PidSpec<double>{.limits = limits});
  if (!pid_design) return pid_design.error();
  rep.pid = *pid_design;
  auto pid = Pid<double>::make(pid_design->params);  // the suggestion carries the limits
  if (!pid) return pid.error();

  // 7. Both against the true plant.
  rep.rms_open = amplitude_um / std::sqrt(2.0);
  std::tie(rep.rms_smc, rep.max_smc) = closed_loop(truth, *smc, smc->horizon(), 2);
  std::tie(rep.rms_pid, rep.max_pid) = closed_loop(truth, *pid, 0, 2);
  return rep;
}

/// The whole pipeline on one rig; files go to `dir` (<rig>-record.csv, <rig>-model.json).
inline Result<Report> run(const Rig& rig, const std::filesystem::path& dir) {
  const std::string csv = (dir / (rig.name + "-record.csv")).string();
  const std::string json = (dir / (rig.name + "-model.json")).string();
  MAGCTL_TRY(write_record(rig, csv, 16000, 1));

  // 1. Read the recorded data (only the columns used are kept).
  auto table = io::read_csv(csv, {.columns = {"u", "y"}});
  if (!table) return table.error();
  auto u = io::column(*table, "u");
  auto y = io::column(*table, "y");
  if (!u || !y) return !u ? u.error() : y.error();

  // 2. Identify the structure the rig's engineer chose.
  auto fit = ident::fit_pem<double>(*u, *y, rig.orders);
  if (!fit) return fit.error();
  auto fitp = ident::fit_percent<double>(fit->model, *u, *y);
  if (!fitp) return fitp.error();

  // 3. Save the model as magctl-identify would, and load it back: the file is the hand-over.
  io::IdentifiedModel saved;
  saved.model = fit->model;
  saved.intercept_estimated = rig.orders.intercept;
  saved.sample_time = sample_time_s;
  saved.std_errors.assign(fit->std_errors.data(), fit->std_errors.data() + fit->std_errors.size());
  saved.covariance = fit->covariance;
  MAGCTL_TRY(write_model(json, saved));
  auto loaded = io::load_model(json);
  if (!loaded) return loaded.error();

  auto rep = control(rig, loaded->model, loaded->sample_time.value_or(sample_time_s));
  if (rep) rep->fit_percent = *fitp;
  return rep;
}

/// The report as a few readable lines.
inline void print(const Report& rep, const Rig& truth, std::FILE* out) {
  std::fprintf(out, "== %s\n", rep.rig.c_str());
  if (rep.fit_percent != 0)
    std::fprintf(out, "identified %s, simulation fit %.2f %%; ", std::string(ident::to_string(rep.identified.kind)).c_str(),
                 rep.fit_percent);
  std::fprintf(out, "minimal realisation: %d states\n", rep.states);
  const auto coeffs = [&](const char* name, const Polynomial<double>& p, const std::vector<double>& truth_coeffs) {
    std::fprintf(out, "  %s =", name);
    for (int i = 0; i < int(p.size()); ++i) std::fprintf(out, " %.5f", p[i]);
    if (!truth_coeffs.empty() && rep.fit_percent != 0) {
      std::fprintf(out, "   (true");
      for (double v : truth_coeffs) std::fprintf(out, " %.5f", v);
      std::fprintf(out, ")");
    }
    std::fprintf(out, "\n");
  };
  coeffs("B", rep.identified.b, truth.b);
  coeffs("F", rep.identified.f, truth.f);
  std::fprintf(out, "  nk = %d\n", rep.identified.nk);
  std::fprintf(out, "sliding mode: lambda = %.4g 1/s, K = %.4g V, phi = %.4g (phi* = %.4g), preview %d samples\n",
               double(rep.smc.params.surface.lambda), double(rep.smc.params.switching.gain),
               double(rep.smc.params.switching.boundary_layer), double(rep.smc.critical_boundary_layer), rep.smc.horizon);
  std::fprintf(out, "PID: kp = %.4g, ki = %.4g 1/s, kd = %.4g s, crossover %.1f Hz, phase margin %.1f deg, Ms %.2f\n",
               double(rep.pid.params.kp), double(rep.pid.params.ki), double(rep.pid.params.kd), double(rep.pid.crossover_hz),
               double(rep.pid.phase_margin_deg), double(rep.pid.max_sensitivity));
  std::fprintf(out, "tracking %g um at %g Hz, last second of 2 s | no control | SMC | PID\n", amplitude_um, frequency_hz);
  std::fprintf(out, "  RMS error [um]                          | %10.3f | %.3f | %.3f\n", rep.rms_open, rep.rms_smc, rep.rms_pid);
  std::fprintf(out, "  max error [um]                          | %10.3f | %.3f | %.3f\n", amplitude_um, rep.max_smc, rep.max_pid);
}

}  // namespace magctl::pipeline
