#pragma once
/// \file commission/procedure.hpp
/// The commissioning procedure: a chain of named steps over one rig, each keeping its result for
/// the report. noise floor → stroke → feasibility of the references → identification excitation
/// (two levels) → delay and model → feedback → memory → verification on the rig per reference.
///
/// Every step's rig time is summed against the budget; the design runs on the identified model
/// only (no rig time); the verification runs the deployed controller for a few seconds per
/// reference and, when it does not settle, retries once with half the learning gain.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "magctl/commission/design.hpp"
#include "magctl/commission/experiments.hpp"
#include "magctl/commission/rig.hpp"
#include "magctl/control/learning_controller.hpp"
#include "magctl/core/error.hpp"
#include "magctl/io/controller_file.hpp"

namespace magctl::commission {

/// The deployed controller of the host tools (double, periods up to 16384 samples).
using DeployedController = io::HostController;
using DeployedParams = DeployedController::Params;

/// A reference the user asks for, with what feasibility needs of it.
struct SpecReference {
  ReferenceSignal signal;
  double min = 0, max = 0;  ///< its range over a long stretch
};

struct Spec {
  std::vector<SpecReference> references;
  double experiment_budget_s = 120;
  double u_limit = std::numeric_limits<double>::infinity();  ///< |u| ≤ u_limit on top of the rig's range
  double goal_rms_percent = 1;
};

struct VerificationResult {
  std::string label;
  Record record;
  RunMetrics metrics;
  double kr = 0;
  bool deployed = true;  ///< run with the design the controller file holds (false: a design tried and not kept)
};

/// Everything the commissioning found and chose (the provenance of the controller file).
struct Commissioning {
  enum class Outcome { written, infeasible } outcome = Outcome::written;
  RigInfo rig;
  double u_lo = 0, u_hi = 0;  ///< the command range used (rig range ∩ ±u_limit)
  NoiseFloor noise;
  Stroke stroke;
  std::vector<Record> excitation;
  std::vector<Identification> identifications;
  std::size_t chosen_level = 0;
  FeedbackDesign feedback;
  Uncertainty uncertainty;  ///< the design model against its record's empirical response
  MemoryDesign memory;
  DeployedParams params{};
  std::vector<VerificationResult> verification;
  std::vector<std::string> log;          ///< every step, a sentence each
  std::string infeasible;                ///< why, naming what is reachable
  double rig_seconds = 0;
};

namespace detail {

/// Random binary ±level about u_c, a new value every `hold` samples.
inline std::vector<double> random_binary(double u_c, double level, std::size_t n, int hold, unsigned seed) {
  std::mt19937 gen(seed);
  std::bernoulli_distribution coin(0.5);
  std::vector<double> u(n);
  double v = u_c + level;
  for (std::size_t k = 0; k < n; ++k) {
    if (k % static_cast<std::size_t>(hold) == 0) v = u_c + (coin(gen) ? level : -level);
    u[k] = v;
  }
  return u;
}

inline std::string fmt(double v, int digits = 4) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

}  // namespace detail

/// The largest lead the memory design may choose.
/// (The memory runs over whole multiples of a short period: `learning_period`.)
[[nodiscard]] inline int max_lead_for(const Spec& /*spec*/, double /*fs*/) { return 48; }

/// Runs the whole procedure. An Error: the rig failed (or the data could not be used); an
/// `infeasible` outcome: the references lie beyond what the rig reaches (the message says what).
[[nodiscard]] inline Result<Commissioning> commission(Rig& rig, const Spec& spec,
                                                      const std::function<void(const std::string&)>& progress = {}) {
  Commissioning c;
  c.rig = rig.info();
  const double fs = c.rig.sample_rate_hz;
  const auto say = [&](std::string s) {
    if (progress) progress(s);
    c.log.push_back(std::move(s));
  };
  c.u_lo = std::max(c.rig.u_min, -spec.u_limit);
  c.u_hi = std::min(c.rig.u_max, spec.u_limit);
  if (!(c.u_lo < c.u_hi))
    return make_error(ErrorCode::invalid_argument, "commission: u_limit_v = ", spec.u_limit, " leaves no command range inside [",
                      c.rig.u_min, ", ", c.rig.u_max, "]");
  // The experiments see the narrowed range: a rig view that clips to it.
  struct Narrowed final : Rig {
    Narrowed(Rig& r, double lo, double hi) : inner(r), info_(r.info()) {
      info_.u_min = lo;
      info_.u_max = hi;
    }
    const RigInfo& info() const noexcept override { return info_; }
    Result<double> do_apply(double u, std::int64_t) override { return inner.apply(u); }
    Rig& inner;
    RigInfo info_;
  } narrowed(rig, c.u_lo, c.u_hi);
  Session s(narrowed);
  const auto budget_left = [&] { return spec.experiment_budget_s - narrowed.seconds(); };

  auto nf = measure_noise_floor(s, 0.25);
  if (!nf) return nf.error();
  c.noise = std::move(*nf);
  say("noise floor: rest at " + detail::fmt(c.noise.rest_y) + " " + c.rig.y_unit + ", sigma " + detail::fmt(c.noise.sigma) +
      " " + c.rig.y_unit + " (" + std::to_string(c.noise.failed) + " failed samples)");

  auto st = measure_stroke(s, std::min(2.0, std::max(0.5, 0.05 * spec.experiment_budget_s)), c.noise.sigma);
  if (!st) return st.error();
  c.stroke = std::move(*st);
  if (c.stroke.u_low > c.u_lo || c.stroke.u_high < c.u_hi) {
    // Keep 5 % of the folded range's width away from the fold.
    const double w = c.stroke.u_high - c.stroke.u_low;
    if (c.stroke.u_low > c.u_lo) c.u_lo = c.stroke.u_low + 0.05 * w;
    if (c.stroke.u_high < c.u_hi) c.u_hi = c.stroke.u_high - 0.05 * w;
    narrowed.info_.u_min = c.u_lo;
    narrowed.info_.u_max = c.u_hi;
    say("stroke: the output folds back beyond commands " + detail::fmt(c.stroke.u_low) + " ... " +
        detail::fmt(c.stroke.u_high) + " " + c.rig.u_unit + ": commands limited to " + detail::fmt(c.u_lo) + " ... " +
        detail::fmt(c.u_hi));
  }
  const double span = c.stroke.span_max - c.stroke.span_min;
  say("stroke: " + detail::fmt(c.stroke.span_min) + " ... " + detail::fmt(c.stroke.span_max) + " " + c.rig.y_unit +
      " over commands " + detail::fmt(c.u_lo) + " ... " + detail::fmt(c.u_hi) + " " + c.rig.u_unit + " (centre " +
      detail::fmt(c.stroke.centre) + ", loop width " + detail::fmt(c.stroke.loop_width) + ")");
  if (!(span > 10 * c.noise.sigma))
    return make_error(ErrorCode::rank_deficient, "commission: the stroke (", span, " ", c.rig.y_unit.c_str(),
                      ") is not above the noise (sigma ", c.noise.sigma, "): the command does not move the output");

  // Feasibility: every reference inside the stroke with a 2 % guard band (the noise, and the
  // branch the loop runs on near a limit).
  const double lo = c.stroke.span_min + 0.02 * span, hi = c.stroke.span_max - 0.02 * span;
  double mean_target = 0;
  for (std::size_t i = 0; i < spec.references.size(); ++i) {
    const auto& r = spec.references[i];
    mean_target += 0.5 * (r.min + r.max) / static_cast<double>(spec.references.size());
    if (r.min < lo || r.max > hi) {
      const double mid = 0.5 * (r.min + r.max);
      const double reach = std::max(0.0, std::min(hi - mid, mid - lo));
      c.outcome = Commissioning::Outcome::infeasible;
      c.infeasible = "reference " + std::to_string(i) + " (" + r.signal.label + ") spans " + detail::fmt(r.min) + " ... " +
                     detail::fmt(r.max) + " " + c.rig.y_unit + ", beyond the reachable " + detail::fmt(lo) + " ... " +
                     detail::fmt(hi) + " " + c.rig.y_unit + " (the stroke less 2 % each end): about its centre " +
                     detail::fmt(mid) + " the amplitude can be at most " + detail::fmt(reach) + "; about the stroke's centre " +
                     detail::fmt(0.5 * (lo + hi)) + " at most " + detail::fmt(0.5 * (hi - lo));
      say("infeasible: " + c.infeasible);
      c.rig_seconds = narrowed.seconds();
      return c;
    }
    if (r.signal.fundamental_hz > 0 && fs / r.signal.fundamental_hz > static_cast<double>(DeployedController::max_period) / 2) {
      say("reference " + std::to_string(i) + ": its period " + detail::fmt(fs / r.signal.fundamental_hz) +
          " samples exceeds the memory (" + std::to_string(DeployedController::max_period) + "): feedback only for it");
    }
  }
  const double u_work = std::clamp(c.stroke.command_for(mean_target), c.u_lo, c.u_hi);
  say("working point: command " + detail::fmt(u_work) + " " + c.rig.u_unit + " holds the references' mean " +
      detail::fmt(mean_target) + " " + c.rig.y_unit);

  // Identification: random binary about the working point at two levels.
  const double room = std::min(u_work - c.u_lo, c.u_hi - u_work);
  const double levels[] = {0.35 * room, 0.7 * room};
  const double each = std::clamp(0.08 * budget_left(), 0.5, 2.0);
  for (int i = 0; i < 2; ++i) {
    const auto n = static_cast<std::size_t>(each * fs);
    auto u = detail::random_binary(u_work, levels[i], n, 1, 17u + static_cast<unsigned>(i));
    MAGCTL_TRY(s.ramp(c.rig.clip(s.rig().info().rest_command()), u_work, static_cast<std::int64_t>(0.02 * fs) + 1));
    MAGCTL_TRY(s.hold(u_work, static_cast<std::int64_t>(0.05 * fs) + 1));
    auto rec = run_open_loop(s, "excitation_" + std::to_string(i + 1), u);
    if (!rec) return rec.error();
    auto id = identify(rec->u, rec->y);
    if (!id) return make_error(id.error().code, "commission: identification from ", rec->name.c_str(), ": ", id.error().what());
    say(rec->name + ": level +-" + detail::fmt(levels[i]) + " " + c.rig.u_unit + ", FIR delay nk = " +
        std::to_string(id->fir_delay) + "; " + id->choice + ", DC gain " + detail::fmt(id->model.dc_gain()));
    c.excitation.push_back(std::move(*rec));
    c.identifications.push_back(std::move(*id));
  }
  MAGCTL_TRY(s.ramp(u_work, c.rig.rest_command(), static_cast<std::int64_t>(0.02 * fs) + 1));
  // The level whose model predicts its validation data best; the other's model bounds the
  // design's uncertainty (the memory's check holds on it too).
  double best = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < c.identifications.size(); ++i)
    if (c.identifications[i].model.fit_percent > best) {
      best = c.identifications[i].model.fit_percent;
      c.chosen_level = i;
    }
  const LinearModel& model = c.identifications[c.chosen_level].model;
  std::vector<LinearModel> others;
  for (std::size_t i = 0; i < c.identifications.size(); ++i)
    if (i != c.chosen_level) others.push_back(c.identifications[i].model);
  say("design model: " + c.excitation[c.chosen_level].name + " (the best validation fit, " + detail::fmt(best) +
      " %); the other level's model is a member of the robust set");

  c.feedback = design_feedback(model);
  say("feedback: " + c.feedback.note);
  const int max_lead = max_lead_for(spec, fs);
  const auto& design_record = c.excitation[c.chosen_level];
  c.uncertainty = model_uncertainty(model, design_record.u, design_record.y);
  // What the memory must remove: each periodic reference's harmonics (samples over whole periods,
  // about 2 s of tracking for the transient's share).
  std::vector<MemoryTarget> targets;
  for (const auto& r : spec.references) {
    const double f0 = r.signal.fundamental_hz;
    if (!(f0 > 0) || fs / f0 > static_cast<double>(DeployedController::max_period) / 2) continue;
    const double per = fs / f0;
    const double whole = std::max(1.0, std::ceil(512 / per));
    auto sig = r.signal;
    sig.reset();
    std::vector<double> x(static_cast<std::size_t>(std::llround(whole * per)));
    for (auto& v : x) v = sig.next();
    sig.reset();
    targets.push_back(memory_target(x, 2 * std::numbers::pi * f0 / fs, std::max(1.0, 2 * f0)));
  }
  const auto design = [&](double transient_rate) {
    auto d = design_memory(model, c.feedback.kp, 0, max_lead, others, &c.uncertainty, 32,
                           static_cast<int>(DeployedController::q_half), 0.03, targets, transient_rate);
    if (d.ok) d.cutoff_hz = d.cutoff * fs / (2 * std::numbers::pi);
    return d;
  };
  c.memory = design(1);
  say("memory: " + c.memory.note + (c.memory.ok ? " (Q cutoff " + detail::fmt(c.memory.cutoff_hz) + " Hz)" : ""));

  DeployedParams& p = c.params;
  p.sample_time = 1 / fs;
  p.u_min = c.u_lo;
  p.u_max = c.u_hi;
  p.u_bias = u_work;
  // The sensor's range: the stroke widened by its span each way (a reading beyond is a glitch).
  p.y_min = c.stroke.span_min - span;
  p.y_max = c.stroke.span_max + span;
  const auto deploy = [&](const MemoryDesign& md) {
    p.memory = md.ok;
    p.kp = md.ok ? c.feedback.kp : c.feedback.kp_alone;
    p.ki = md.ok ? 0 : c.feedback.ki_alone;
    if (md.ok) {
      p.lead = md.lead;
      p.filter_taps = static_cast<int>(md.filter.size());
      for (std::size_t i = 0; i < md.filter.size(); ++i) p.filter[i] = md.filter[i];
      for (std::size_t i = 0; i < md.q.size(); ++i) p.q[i] = md.q[i];
      p.memory_limit = c.u_hi - c.u_lo;
      p.guard_floor = 9 * c.noise.sigma * c.noise.sigma + 1e-12 * span * span;
    }
  };
  deploy(c.memory);

  // Verification on the rig: each reference for about 25 periods (1 … 3 s), within the budget.
  // `share`: the part of the budget left that this pass may use.
  const auto verify_all = [&](double share) -> Result<std::vector<VerificationResult>> {
    std::vector<VerificationResult> out;
    const double pass_budget = share * budget_left();
    const double pass_start = narrowed.seconds();
    for (std::size_t i = 0; i < spec.references.size(); ++i) {
      auto ref = spec.references[i].signal;
      const double f0 = ref.fundamental_hz;
      double seconds = f0 > 0 ? std::clamp(25 / f0, 1.0, 3.0) : 1.0;
      const double left = (pass_budget - (narrowed.seconds() - pass_start)) / static_cast<double>(spec.references.size() - i);
      seconds = std::min(seconds, std::max(0.2, left - 0.1));
      DeployedParams vp = p;
      const double np = f0 > 0 ? learning_period(fs / f0, vp.lead, static_cast<int>(DeployedController::q_half),
                                                 static_cast<double>(DeployedController::max_period))
                               : 0;
      const bool periodic = np > 0;
      if (vp.memory && periodic) vp.period = np;
      else if (vp.memory) {
        vp.memory = false;
        vp.kp = c.feedback.kp_alone;
        vp.ki = c.feedback.ki_alone;
      }
      for (int attempt = 0; attempt < 2; ++attempt) {
        auto holder = DeployedController::make_unique(vp);
        if (!holder) return make_error(holder.error().code, "commission: the designed controller is refused: ", holder.error().what());
        auto rec = run_closed_loop(s, "verify_" + std::to_string(c.verification.size() + out.size() + 1), **holder, ref,
                                   static_cast<std::int64_t>(std::llround(seconds * fs)));
        if (!rec) return rec.error();
        VerificationResult v;
        v.label = ref.label;
        v.metrics = run_metrics(*rec);
        v.kr = vp.memory ? c.memory.gain : 0;
        v.record = std::move(*rec);
        say(v.record.name + " (" + v.label + ", " + detail::fmt(seconds) + " s): steady RMS " +
            detail::fmt(v.metrics.steady.rms_percent) + " %, max " + detail::fmt(v.metrics.steady.max_percent) + " %" +
            (v.metrics.guard_tripped ? ", guard tripped" : ""));
        const bool bad = v.metrics.guard_tripped || !(v.metrics.steady.rms_percent <= 100);
        out.push_back(std::move(v));
        if (!bad || !vp.memory || attempt == 1) break;
        // Half the learning gain, for every reference from now on.
        for (int t = 0; t < p.filter_taps; ++t) p.filter[static_cast<std::size_t>(t)] *= 0.5;
        vp.filter = p.filter;
        c.memory.gain *= 0.5;
        c.memory.gain_low *= 0.5;
        for (auto& x : c.memory.filter) x *= 0.5;
        say("verification: the memory did not settle; learning gain halved to " + detail::fmt(c.memory.gain));
      }
    }
    return out;
  };
  const auto worst_of = [](const std::vector<VerificationResult>& vs) {
    double w = 0;
    for (const auto& v : vs) w = std::max(w, v.metrics.guard_tripped ? 1e9 : v.metrics.steady.rms_percent);
    return w;
  };
  auto first = verify_all(0.5);
  if (!first) return first.error();
  double worst = worst_of(*first);
  for (auto& v : *first) c.verification.push_back(std::move(v));
  // A reference above the goal: the actuator may learn slower than its linear model (hysteresis).
  // The design for half the model's learning rate (it favours a faster memory for slow
  // references) is verified too, and the better of the two on the rig is kept.
  if (c.memory.ok && worst > spec.goal_rms_percent && budget_left() > 1) {
    MemoryDesign alt = design(0.5);
    if (alt.ok && (alt.lead != c.memory.lead || alt.gain != c.memory.gain || alt.cutoff != c.memory.cutoff ||
                   alt.gain_low != c.memory.gain_low)) {
      say("memory: verified at " + detail::fmt(worst) + " % against the goal of " + detail::fmt(spec.goal_rms_percent) +
          " %: the design for half the model's learning rate, " + alt.note);
      const DeployedParams kept = p;
      const MemoryDesign kept_design = c.memory;
      c.memory = alt;
      deploy(c.memory);
      auto second = verify_all(1.0);
      if (!second) return second.error();
      const double worst2 = worst_of(*second);
      for (auto& v : *second) c.verification.push_back(std::move(v));
      const std::size_t n2 = second->size();
      const auto mark = [&](bool second_kept) {
        for (std::size_t i = 0; i < c.verification.size(); ++i) {
          const bool in_second = i + n2 >= c.verification.size();
          c.verification[i].deployed = second_kept == in_second;
        }
      };
      if (worst2 < worst) {
        mark(true);
        say("memory: kept the design for half the learning rate (worst verified " + detail::fmt(worst2) + " % against " +
            detail::fmt(worst) + " %)");
      } else {
        mark(false);
        c.memory = kept_design;
        p = kept;
        say("memory: kept the first design (worst verified " + detail::fmt(worst) + " % against " + detail::fmt(worst2) + " %)");
      }
    }
  }
  for (const auto& v : c.verification)
    if (v.deployed && v.metrics.steady.rms_percent > spec.goal_rms_percent)
      say("goal: " + v.label + " verified at " + detail::fmt(v.metrics.steady.rms_percent) + " % steady RMS, above the goal of " +
          detail::fmt(spec.goal_rms_percent) + " % (a verification run is short: track longer to see the settled figure)");
  c.rig_seconds = narrowed.seconds();
  say("rig time used: " + detail::fmt(c.rig_seconds) + " s of " + detail::fmt(spec.experiment_budget_s) + " s");
  return c;
}

/// The controller file's `"adaptation"` section for a commissioning (`magctl-commission
/// --adaptive`, docs/adaptive.md): the design model as identified (ρ₀ = 1), a 0.5 s estimator
/// memory, 20 re-scalings a second by at most 5 % each after 1 s of estimates, plausible within
/// × 4 either way, and the excitation floor: the power of Δŷ for 10 % of the slowest, smallest
/// reference (a sine of amplitude A at ω: A² (1 − cos ω)).
[[nodiscard]] inline io::AdaptationFile default_adaptation(const Commissioning& c, const Spec& spec) {
  const auto& m = c.identifications[c.chosen_level].model;
  io::AdaptationFile a;
  a.a = m.a;
  a.b = m.b;
  a.nk = m.nk;
  const double fs = c.rig.sample_rate_hz;
  a.forgetting = std::clamp(1 - 1 / (0.5 * fs), 0.9001, 1.0);
  a.update_every = std::max(1, static_cast<int>(std::lround(fs / 20)));
  a.warmup = std::max(1, static_cast<int>(std::lround(fs)));
  a.reference_gain = 1;
  a.min_ratio = 0.25;
  a.max_ratio = 4;
  double floor = std::numeric_limits<double>::infinity();
  for (const auto& r : spec.references) {
    const double amp = 0.1 * 0.5 * (r.max - r.min);
    const double f0 = r.signal.fundamental_hz > 0 ? r.signal.fundamental_hz : 10;
    floor = std::min(floor, amp * amp * (1 - std::cos(2 * std::numbers::pi * f0 / fs)));
  }
  if (!(floor > 0) || !std::isfinite(floor)) {
    const double amp = 0.01 * (c.stroke.span_max - c.stroke.span_min);
    floor = amp * amp * (1 - std::cos(2 * std::numbers::pi * 10 / fs));
  }
  a.min_power = floor;
  return a;
}

/// The controller file of a commissioning (its provenance is the caller's).
[[nodiscard]] inline io::ControllerFile controller_file_of(const Commissioning& c) {
  io::ControllerFile f;
  const auto& p = c.params;
  f.sample_rate_hz = c.rig.sample_rate_hz;
  f.u_unit = c.rig.u_unit;
  f.y_unit = c.rig.y_unit;
  f.u_min = p.u_min;
  f.u_max = p.u_max;
  f.u_bias = p.u_bias;
  f.y_min = p.y_min;
  f.y_max = p.y_max;
  f.kp = c.memory.ok ? c.feedback.kp : c.feedback.kp_alone;
  f.ki = c.memory.ok ? 0 : c.feedback.ki_alone;
  f.kp_alone = c.feedback.kp_alone;
  f.ki_alone = c.feedback.ki_alone;
  f.memory = p.memory;
  if (p.memory) {
    f.lead = p.lead;
    f.filter.assign(p.filter.begin(), p.filter.begin() + p.filter_taps);
    f.q.assign(p.q.begin(), p.q.end());
    f.memory_limit = p.memory_limit;
    f.guard_ratio = p.guard_ratio;
    f.guard_periods = p.guard_periods;
    f.guard_floor = p.guard_floor;
    f.guard_decay = p.guard_decay;
  }
  return f;
}

}  // namespace magctl::commission
