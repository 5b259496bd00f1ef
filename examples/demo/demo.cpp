// magctl-demo: the thesis's experiment in simulation, data to model to controller (docs/results.md).
//
//   magctl-demo [--out DIR] [--budget N] [--no-plot] [--quick]
//
// 0. commission the simulated actuator as any actuator is commissioned (magctl-commission's
//    procedure, docs/commissioning.md) and track 15/20/30 um with the written controller file;
//    then the thesis's experiment step by step, by hand:
// 1. excite the simulated Jiles–Atherton actuator with the thesis's two-sine input, record (u, y)
//    with sensor noise and a 16-bit A/D;
// 2. identify the linear model from the record (output error, the thesis's structure) and print
//    it beside the thesis's eq. 3.9; fit a modified Prandtl–Ishlinskii model to a slow sweep and
//    identify the actuator behind its inverse;
// 3. design the observer and the controllers from the identified models with the library's
//    design helpers, each feedback kind without and behind the inverse, and tune the compensated
//    one with NLopt; give each stable loop a period memory whose m and kr come from the small-gain
//    check on its measured learning path;
// 4. run every controller at 15, 20 and 30 µm, 50 Hz, on the actuator with 0.02 µm noise, 16-bit
//    converters and one sample of computation delay; check that each memory row ends below its
//    feedback-only row;
// 5. print one table, write CSV traces and PNG plots (gnuplot) to DIR; run the learning
//    controller on perturbed actuators and other references, and measure the ±4 V span.
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "experiment.hpp"
#if defined(MAGCTL_DEMO_COMMISSIONING)
#include "commissioned.hpp"
#endif

namespace {

using namespace demo;

struct Row {
  std::string name;
  double amplitude = 0;
  Metrics m;
  std::string base;  ///< a memory row's feedback-only row (the same controller without the memory)
  std::string note;  ///< instead of numbers: why the row was not run
};

void fail(const char* step, const Error& e) {
  std::fprintf(stderr, "magctl-demo: %s: %.*s\n", step, int(e.what().size()), e.what().data());
  std::exit(1);
}

template <class R>
auto take(const char* step, R&& r) {
  if (!r) fail(step, r.error());
  return std::move(*r);
}

void print_poly(const char* name, std::span<const double> c) {
  std::printf("  %s =", name);
  for (double v : c) std::printf(" %+.5f", v);
  std::printf("\n");
}

/// One trace file per controller at 20 µm.
struct Trace {
  std::vector<sim::LoopSample<double>> samples;
  void operator()(const sim::LoopSample<double>& s) { samples.push_back(s); }
  bool write(const std::filesystem::path& file) const {
    std::ofstream out(file);
    out << "t,r,y_measured,y_true,u,faults\n";
    char line[160];
    for (const auto& s : samples) {
      std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.6f,%.6f,%u\n", s.t, s.r, s.y_measured, s.y_true, s.u,
                    unsigned(s.faults));
      out << line;
    }
    return bool(out);
  }
};

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

/// Reference and true displacement over the last 0.1 s, the error over the whole run: the thesis's
/// figures, one PNG per controller.
bool plot(const std::filesystem::path& csv, const std::filesystem::path& png, const std::string& title, double end_s) {
  const auto script = png.string() + ".gp";
  {
    std::ofstream gp(script);
    gp << "set terminal pngcairo size 900,640 noenhanced\n"
       << "set output '" << png.string() << "'\n"
       << "set datafile separator ','\n"
       << "set multiplot layout 2,1 title '" << title << "'\n"
       << "set xlabel 't [s]'\nset ylabel 'displacement [um]'\nset grid\n"
       << "set xrange [" << end_s - 0.1 << ":" << end_s << "]\n"
       << "plot '" << csv.string() << "' every ::1 using 1:2 with lines lw 2 title 'reference', '' every ::1 using 1:4 with lines title 'true displacement'\n"
       << "set xrange [0:" << end_s << "]\nset ylabel 'error [um]'\n"
       << "plot '" << csv.string() << "' every ::1 using 1:($2-$4) with lines title 'r - y'\n"
       << "unset multiplot\n";
  }
  const std::string cmd = "gnuplot '" + script + "' 2>/dev/null";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path out = "demo-out";
  int budget = 160;
  bool plots = true;
  bool fidelity_traces = false;
  double robust_gain = 0.3, robust_weight = 3, tune_s = 0.6;
  std::vector<double> robust_amps{10, 20, 30};
  bool rc_manual = false, rc_measured = true;
  double rc_margin = 0.01;
  double bare_injection_um = 2;  // the learning path's test sine without the inverse, um / |G(50 Hz)| in volts
  const std::vector<double> rc_gains{0.8, 1.0, 1.2};
  Rig rig;
  int nb = 2, nf = 1, nk = 0, design_delay = 1, cdesign_delay = 1, pi_degree = 3;
  double st_scale = 1;
  Learning learn_c{0.2, 3, 20}, learn_v{0.03, 3, 2};
  double pi_volts = 3.8, pi_top = 3.5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) out = argv[++i];
    else if (a == "--orders" && i + 3 < argc) nb = std::atoi(argv[++i]), nf = std::atoi(argv[++i]), nk = std::atoi(argv[++i]);
    else if (a == "--design-delay" && i + 2 < argc) design_delay = std::atoi(argv[++i]), cdesign_delay = std::atoi(argv[++i]);
    else if (a == "--st-scale" && i + 1 < argc) st_scale = std::atof(argv[++i]);
    else if (a == "--rc" && i + 4 < argc)
      learn_c.gain = std::atof(argv[++i]), learn_c.lead = std::atoi(argv[++i]), learn_v.gain = std::atof(argv[++i]),
      learn_v.lead = std::atoi(argv[++i]), rc_manual = true;
    else if (a == "--rc-q0" && i + 1 < argc) learn_c.q0 = std::atof(argv[++i]);
    else if (a == "--rc-model") rc_measured = false;
    else if (a == "--rc-margin" && i + 1 < argc) rc_margin = std::atof(argv[++i]);
    else if (a == "--rc-injection" && i + 1 < argc) bare_injection_um = std::atof(argv[++i]);
    else if (a == "--pi" && i + 3 < argc) pi_volts = std::atof(argv[++i]), pi_top = std::atof(argv[++i]), pi_degree = std::atoi(argv[++i]);
    else if (a == "--budget" && i + 1 < argc) budget = std::atoi(argv[++i]);
    else if (a == "--no-plot") plots = false;
    else if (a == "--fidelity-traces") fidelity_traces = true;
    else if (a == "--robust" && i + 2 < argc) robust_gain = std::atof(argv[++i]), robust_weight = std::atof(argv[++i]);
    else if (a == "--robust-amps" && i + 1 < argc) {
      robust_amps.clear();
      for (char* p = argv[++i]; *p;) {
        robust_amps.push_back(std::strtod(p, &p));
        if (*p == ',') ++p;
        else break;
      }
    } else if (a == "--tune-s" && i + 1 < argc) tune_s = std::atof(argv[++i]);
    else if (a == "--quick") budget = 40, rig.duration_s = 1.5;
    else {
      std::fprintf(stderr, "usage: magctl-demo [--out DIR] [--budget N] [--no-plot] [--quick] [--fidelity-traces] [--rc KR M KRV MV] [--rc-margin M] [--rc-model] [--rc-injection UM]\n");
      return 2;
    }
  }
  const Learning manual_c = learn_c, manual_v = learn_v;  // kept where a design finds no kr
  if (budget < 1) {
    std::fprintf(stderr, "magctl-demo: --budget must be at least 1\n");
    return 2;
  }
  std::filesystem::create_directories(out);
  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&](const char* what) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fflush(stdout);  // the table's rows end before the progress line, when both go to one file
    std::fprintf(stderr, "[%5.1f s] %s\n", s, what);
  };

#if defined(MAGCTL_DEMO_COMMISSIONING)
  // ---- 0. The actuator commissioned with one call (docs/commissioning.md) --------------------
  if (demo::run_commissioning(out.string()) != 0) return 1;
  if (demo::run_warming(out.string()) != 0) return 1;
#endif

  // ---- 1. Excitation ----------------------------------------------------------------------
  progress("1. exciting the Jiles-Atherton actuator with the thesis's two-sine input (2 s)");
  auto actuator = take("actuator", make_actuator());
  auto excitation = take("excitation", sim::TwoSine<double>::make(sim::thesis_excitation<double>(T)));
  const Record rec = take("record", record(actuator, excitation, 8000, rig));
  {
    std::ofstream csv(out / "excitation.csv");
    csv << "u,y\n";
    char line[64];
    for (std::size_t k = 0; k < rec.u.size(); ++k) {
      std::snprintf(line, sizeof line, "%.6f,%.6f\n", rec.u[k], rec.y[k]);
      csv << line;
    }
  }

  // ---- 2. Identification --------------------------------------------------------------------
  progress("2. identifying the linear model (output error)");
  auto id = take("identify", identify(rec, ident::PemOrders::oe(nb, nf, nk, true), 400));
  if (design_delay > 0) {
    id.poly.nk += design_delay;
    id.sys = take("realise", realise_minimal<max_states>(id.poly, T));
  }
  const auto g_id = response(id.poly, f_ref);
  const auto th_num = mou::transfer_numerator<double>(), th_den = mou::transfer_denominator<double>();
  const std::span<const double> th_b(th_num.coeffs().data(), std::size_t(th_num.size()));
  const std::span<const double> th_f(th_den.coeffs().data(), std::size_t(th_den.size()));
  const auto g_th = response(th_b, th_f, 0, f_ref);
  std::printf("== 2. Identified from the record (fit %.1f %%), beside the thesis's eq. 3.9\n", id.fit_percent);
  print_poly("B (identified)", std::span<const double>(id.poly.b.coeffs().data(), std::size_t(id.poly.b.size())));
  print_poly("F (identified)", std::span<const double>(id.poly.f.coeffs().data(), std::size_t(id.poly.f.size())));
  print_poly("B (thesis)    ", th_b);
  print_poly("F (thesis)    ", th_f);
  std::printf("  at 50 Hz: identified %.2f um/V at %.1f deg; thesis %.2f um/V at %.1f deg (dead time dropped)\n",
              std::abs(g_id), std::arg(g_id) * 180 / std::numbers::pi, std::abs(g_th),
              std::arg(g_th) * 180 / std::numbers::pi);
  std::printf("  realised minimally: %d states\n", int(id.sys.order()));

  progress("2b. fitting a modified Prandtl-Ishlinskii model to a 5 Hz sweep, identifying the compensated actuator");
  auto sweep = signal([pi_volts](long k) {
    const double t = double(k) * T;
    return pi_volts * (1 - 0.9 * t / 3.0) * std::sin(2 * std::numbers::pi * 5 * t);
  });
  const Record slow = take("sweep", record(actuator, sweep, 12000, rig));
  const auto comp = take("PI fit", fit_compensation(slow, pi_top, pi_degree));
  std::printf("  modified PI (%d plays, cubic output): %.3f um RMS on the sweep (%.2f %% of its half range)\n",
              pi_operators, comp.fit.rms_error, comp.fit.rms_percent);
  CompensatedActuator behind{actuator, comp.inverse};
  auto two_sine_um = take("excitation", sim::TwoSine<double>::make(
      {.a1 = 14, .f1 = 40, .a2 = 7, .f2 = 60, .phase2_rad = std::numbers::pi / 3, .sample_time = T}));
  const Record crec = take("record", record(behind, two_sine_um, 8000, rig));
  auto cid = take("identify", identify(crec, ident::PemOrders::oe(2, 2, 0, true), 400));
  if (cdesign_delay > 0) {
    cid.poly.nk += cdesign_delay;
    cid.sys = take("realise", realise_minimal<max_states>(cid.poly, T));
  }
  const auto g_c = response(cid.poly, f_ref);
  std::printf("  behind the inverse: fit %.1f %%, %.4f um/um at %.2f deg at 50 Hz, %d states\n", cid.fit_percent,
              std::abs(g_c), std::arg(g_c) * 180 / std::numbers::pi, int(cid.sys.order()));

  // ---- 3. Design and tuning -------------------------------------------------------------------
  progress("3. designing from the identified models");
  const auto sugg = take("suggest_sliding_mode", suggest_sliding_mode(id.sys, SlidingModeSpec<double>{.limits = command_limits}));
  const auto csugg = take("suggest_sliding_mode (compensated)",
                          suggest_sliding_mode(cid.sys, SlidingModeSpec<double>{.limits = Limits<double>{-60, 60}}));
  auto pid = take("thesis PID", thesis_pid());
  const auto pid_sugg = take("suggest_pid", suggest_pid(id.sys, 0, PidSpec<double>{.limits = command_limits}));
  auto spid = take("suggested PID", Pid<double>::make(pid_sugg.params));
  auto smc = take("thesis SMC", thesis_smc(id.sys));
  auto bl = take("boundary-layer SMC", boundary_layer_smc(id.sys, sugg));
  auto vg = take("variable-gain SMC", variable_gain_smc(id.sys, sugg));
  auto st = take("super-twisting", super_twisting_smc(id.sys, sugg, st_scale));
  OpenLoop open{1.0 / std::abs(g_id)};
  std::printf("== 3. Suggested from the identified model: lambda %.1f /s, K %.3g V, phi %.3g, input gain d %.3g, horizon %d\n",
              sugg.params.surface.lambda, sugg.params.switching.gain, sugg.params.switching.boundary_layer,
              sugg.input_gain, sugg.horizon);
  const int preview = sugg.horizon + rig.delay;
  const int cpreview = csugg.horizon + rig.delay;

  TunedSmc start{csugg.params.surface.lambda, csugg.params.switching.gain, csugg.params.switching.boundary_layer, 5.0};
  const std::vector<double> x0{std::log10(start.lambda), std::log10(start.gain), std::log10(start.boundary_layer),
                               start.observer_speed};
  const std::vector<double> lo{x0[0] - 1, x0[1] - 2, x0[2] - 4, 0.5}, hi{x0[0] + 0.5, x0[1] + 1, x0[2] + 1, 20};
  auto from_x = [](std::span<const double> x) {
    return TunedSmc{std::pow(10.0, x[0]), std::pow(10.0, x[1]), std::pow(10.0, x[2]), x[3]};
  };
  auto make_controller = [&](std::span<const double> x) { return compensated_smc(cid.sys, comp.inverse, from_x(x)); };
  Rig tune_rig = rig;
  tune_rig.duration_s = tune_s;
  auto make_ref = [](double a) {
    return [a] { return sim::Sine<double>::make({.amplitude = a, .frequency_hz = f_ref, .sample_time = T}); };
  };
  using Sc = tune::Scenario<double, MakeGainedActuator, decltype(make_ref(1.0))>;
  std::vector<Sc> scenarios;
  const long tune_n = std::lround(tune_rig.duration_s * fs);
  auto add_scenario = [&](double gain, double a, double w) {
    scenarios.push_back(tune::make_scenario(MakeGainedActuator{gain}, make_ref(a), loop_options(tune_rig, tune_n, cpreview),
                                            sim::MetricOptions<double>{.window = sim::from(0.1), .amplitude = a}, w));
  };
  for (double a : mou::reference_amplitudes_um<double>) add_scenario(1.0, a, 1.0);
  if (robust_gain > 0)
    for (double g : {1 - robust_gain, 1 + robust_gain})
      for (double a : robust_amps) add_scenario(g, a, robust_weight);
  char what[160];
  std::snprintf(what, sizeof what, "3b. tuning the compensated sliding-mode controller (NLopt Sbplx, %d evaluations)", budget);
  progress(what);
  tune::Options topt;
  topt.max_evaluations = budget;
  const auto tuned = take("tune", tune::tune(x0, lo, hi, make_controller, scenarios, topt));
  const TunedSmc best = from_x(tuned.x);
  std::printf("== 3. Tuned (compensated SMC): cost %.4f -> %.4f in %d evaluations: lambda %.1f /s, K %.3g, phi %.3g, observer speed %.2f\n",
              tuned.start_cost, tuned.cost, tuned.evaluations, best.lambda, best.gain, best.boundary_layer,
              best.observer_speed);
  auto compensated = take("compensated SMC", compensated_smc(cid.sys, comp.inverse, best));
  // The memories' m and kr from repetitive_design.hpp on the linear learning path (identified
  // model, the feedback controller's measured response), kr kept stable for the model's gain ±20 %.
  const auto c_response = impulse_response(take("compensated feedback", compensated_feedback(cid.sys, best)), 400);
  auto design_memory = [&](const char* name, const std::function<std::complex<double>(double)>& g,
                           const ImpulseResponse& c, const Learning& manual, double period, double q0,
                           bool print = true) {
    Learning l = manual;
    l.period = period;
    l.q0 = q0;
    if (rc_manual) return l;
    const auto r = design_learning(g, c, l, rc_gains, rc_margin);
    if (!r) {
      if (print)
        std::printf("  memory (%s, N = %.0f): %.*s; kept kr %.3g, m %d\n", name, period, int(r.error().what().size()),
                  r.error().what().data(), l.gain, l.lead);
      return l;
    }
    if (print)
      std::printf("  memory (%s, N = %.0f, q0 %.3f): m %d, kr %.3g (nominal alone %.3g); margin %.3f / %.3f / %.3f at gain 0.8 / 1 / 1.2\n",
                name, period, q0, r->learning.lead, r->learning.gain, r->nominal_gain, r->margins[0], r->margins[1],
                r->margins[2]);
    return r->learning;
  };
  // G seen by the memory. The boundary-layer SMC's: the identified model behind the loop's one
  // sample (u(k) first reaches the y of step k + 1). The compensated SMC's: measured on the rig
  // (the nominal actuator behind its inverse) by a 2 um sine added to the feedback's output at
  // 0, 25, ..., 2000 Hz, G = P/(1 − P C); --rc-model takes the identified model instead.
  auto model_g = [](const ident::PolyModel<double>& m) {
    return std::function<std::complex<double>(double)>(
        [&m](double th) { return std::polar(1.0, -th) * response(m, th * fs / (2 * std::numbers::pi)); });
  };
  std::function<std::complex<double>(double)> path_g_c = model_g(cid.poly);
  const CompensatedActuator behind_c{actuator, comp.inverse};
  if (rc_measured && !rc_manual) {
    progress("3c. measuring the memory's learning path (sine injection, 81 frequencies)");
    path_g_c = measure_learning_path(take("compensated feedback", compensated_feedback(cid.sys, best)), behind_c,
                                     c_response, 2.0);
  }
  learn_c = design_memory("tuned SMC + inverse PI", path_g_c, c_response, learn_c, fs / f_ref, learn_c.q0);
  auto compensated_rc = take("compensated SMC + repetitive", compensated_smc<true>(cid.sys, comp.inverse, best, learn_c, cpreview));

  // Every other stable feedback controller with a memory: designed on the identified model (no
  // feed-forward), and the same kind designed on the compensated model behind the inverse. Each
  // memory's G measured as the tuned one's (--rc-model: the identified model's), by a sine added to
  // the feedback's output: 2 um behind the inverse, 2 um/|G(50 Hz)| in volts without it.
  const auto cpid_sugg = take("suggest_pid (compensated)",
                              suggest_pid(cid.sys, 0, PidSpec<double>{.limits = displacement_limits}));
  auto cpid = take("suggested PID (compensated)", Pid<double>::make(cpid_sugg.params));
  auto cbl = take("boundary-layer SMC (compensated)", boundary_layer_smc(cid.sys, csugg, displacement_limits));
  auto cvg = take("variable-gain SMC (compensated)", variable_gain_smc(cid.sys, csugg, displacement_limits));
  auto cst = take("super-twisting (compensated)", super_twisting_smc(cid.sys, csugg, st_scale, displacement_limits));
  // m and kr for a memory at `fb`'s output, or nothing (and why) when no kr passes the check.
  struct MemoryDesign {
    std::optional<Learning> learning;
    std::string why;
  };
  auto memory_for = [&](const std::string& name, const auto& fb, const auto& plant, const ident::PolyModel<double>& m,
                        const Learning& manual, double a, std::span<const double> gains,
                        const ImpulseResponse* linear) -> MemoryDesign {
    if (rc_manual) return {manual, {}};
    const auto c = linear ? *linear : impulse_response(fb, 400);
    std::function<std::complex<double>(double)> g = model_g(m);
    const char* path = "model path";
    if (rc_measured) {
      char msg[160];
      std::snprintf(msg, sizeof msg, "3c. measuring the learning path of %s", name.c_str());
      progress(msg);
      g = measure_learning_path(fb, plant, c, a);
      path = "measured path";
    }
    // Q(1) = 1 first; where no kr passes (an integrating C makes P ≈ jω/ki near DC, where
    // |1 − kr e^{jωm} P| > 1), a leaky Q: Q(1) = ρ bounds |R| by ρ there.
    Learning l = manual;
    auto r = design_learning(g, c, l, gains, rc_margin);
    for (double rho : {0.98, 0.95, 0.9}) {
      if (r) break;
      l.dc = rho;
      r = design_learning(g, c, l, gains, rc_margin);
    }
    // The learning path P = G/(1 + G C) at the lowest frequency checked (f/2) and at f.
    auto p_at = [&](double hz) {
      const double th = 2 * std::numbers::pi * hz / fs;
      return g(th) / (1.0 + g(th) * c(th));
    };
    const auto p25 = p_at(f_ref / 2), p50 = p_at(f_ref);
    std::printf("  memory (%s): P = %.3g at %.0f deg at 25 Hz, %.3g at %.0f deg at 50 Hz\n", name.c_str(), std::abs(p25),
                std::arg(p25) * 180 / std::numbers::pi, std::abs(p50), std::arg(p50) * 180 / std::numbers::pi);
    if (!r) {
      std::printf("  memory (%s, %s, N = %.0f, Q(1) 1 ... 0.9): %.*s: no memory\n", name.c_str(), path, manual.period,
                  int(r.error().what().size()), r.error().what().data());
      return {std::nullopt, "no memory: no kr passes the check (design line above)"};
    }
    std::printf("  memory (%s, %s, N = %.0f, q0 %.3f, Q(1) %.2f): m %d, kr %.3g (nominal alone %.3g); margin", name.c_str(),
                path, manual.period, manual.q0, r->learning.dc, r->learning.lead, r->learning.gain, r->nominal_gain);
    for (std::size_t i = 0; i < gains.size(); ++i) std::printf("%s%.3f", i ? " / " : " ", r->margins[i]);
    std::printf(" at gain");
    for (std::size_t i = 0; i < gains.size(); ++i) std::printf("%s%.2g", i ? " / " : " ", gains[i]);
    std::printf("\n");
    return {r->learning, {}};
  };
  std::printf("  PID suggested: kp %.3g, ki %.3g /s, kd %.3g s; behind the inverse (on the compensated model): kp %.3g, ki %.3g /s, kd %.3g s\n",
              pid_sugg.params.kp, pid_sugg.params.ki, pid_sugg.params.kd, cpid_sugg.params.kp, cpid_sugg.params.ki,
              cpid_sugg.params.kd);
  const double volts_per_um = 1 / std::abs(g_id);
  const std::span<const double> gains(rc_gains);
  auto cpid_i = take("PID + inverse PI", behind_inverse(cpid, comp.inverse));
  auto cbl_i = take("boundary-layer SMC + inverse PI", behind_inverse(cbl, comp.inverse));
  auto cvg_i = take("variable-gain SMC + inverse PI", behind_inverse(cvg, comp.inverse));
  auto cst_i = take("super-twisting SMC + inverse PI", behind_inverse(cst, comp.inverse));

  // ---- 4. Runs ---------------------------------------------------------------------------------
  std::vector<Row> rows;
  const bool gp = plots && have_gnuplot();
  if (plots && !gp) std::fprintf(stderr, "magctl-demo: gnuplot not found: no plots (traces are written)\n");
  // `file`: the 20 um trace's name (nullptr: none); `base`: a memory row's feedback-only row.
  auto run_all = [&](const char* name, const char* file, auto& controller, int pv, const char* base = "") {
    char msg[160];
    std::snprintf(msg, sizeof msg, "4. running %s", name);
    progress(msg);
    for (double a : mou::reference_amplitudes_um<double>) {
      Trace trace;
      std::function<void(const sim::LoopSample<double>&)> sink;
      if (a == 20 && file) sink = std::ref(trace);
      const auto m = take(name, run(actuator, controller, pv, a, rig, sink));
      rows.push_back({name, a, m, base, {}});
      if (a == 20 && file) {
        const auto csv = out / (std::string(file) + ".csv");
        if (!trace.write(csv)) std::fprintf(stderr, "magctl-demo: cannot write %s\n", csv.string().c_str());
        if (gp) plot(csv, out / (std::string(file) + ".png"), std::string(name) + ", 20 um at 50 Hz", rig.duration_s);
      }
    }
  };
  run_all("open loop, u = r/|G|", "open-loop", open, 0);
  run_all("thesis PID (kp 0.45, kd 1e-5)", "thesis-pid", pid, 0);
  run_all("thesis SMC (lambda 10, K 9.5)", "thesis-smc", smc, preview);
  // A memory on `fb` (no feed-forward) or behind the inverse (`behind`), and its rows.
  auto memory_rows = [&](const char* name, const char* base, const auto& fb, bool behind, int pv,
                         const ImpulseResponse* linear = nullptr) {
    const auto d = behind ? memory_for(name, fb, behind_c, cid.poly, manual_c, 2.0, gains, linear)
                          : memory_for(name, fb, actuator, id.poly, manual_v, bare_injection_um * volts_per_um, gains,
                                       linear);
    if (!d.learning) {
      for (double a : mou::reference_amplitudes_um<double>) rows.push_back({name, a, {}, "", d.why});
      return;
    }
    auto rc = take(name, with_learning(fb, *d.learning, pv));
    if (behind) {
      auto c = take(name, behind_inverse(std::move(rc), comp.inverse));
      run_all(name, nullptr, c, pv, base);
    } else {
      run_all(name, nullptr, rc, pv, base);
    }
  };
  const char* const pid_name = "PID (suggested)";
  run_all(pid_name, "suggested-pid", spid, 0);
  memory_rows("PID (suggested) + repetitive", pid_name, spid, false, 0);
  run_all("PID (suggested) + inverse PI", nullptr, cpid_i, 0);
  memory_rows("PID (suggested) + inverse PI + repetitive", "PID (suggested) + inverse PI", cpid, true, 0);
  const char* const bl_name = "boundary-layer SMC (suggested)";
  run_all(bl_name, "boundary-layer-smc", bl, preview);
  memory_rows("boundary-layer SMC + repetitive", bl_name, bl, false, preview);
  run_all("boundary-layer SMC + inverse PI", nullptr, cbl_i, cpreview);
  memory_rows("boundary-layer SMC + inverse PI + repetitive", "boundary-layer SMC + inverse PI", cbl, true, cpreview);
  const char* const vg_name = "variable-gain SMC";
  run_all(vg_name, "variable-gain-smc", vg, preview);
  // The variable gain starts from 0 after a reset, so an impulse sees the law without its switching
  // term; its C is taken at the gain's bound 2K, where it runs: the boundary-layer law with K = 2K.
  auto at_bound = [](SlidingModeSuggestion<double, up_to<max_states>> d) {
    d.params.switching.gain *= 2;
    return d;
  };
  const auto vg_linear = impulse_response(take("variable-gain SMC", boundary_layer_smc(id.sys, at_bound(sugg))), 400);
  const auto cvg_linear = impulse_response(
      take("variable-gain SMC", boundary_layer_smc(cid.sys, at_bound(csugg), displacement_limits)), 400);
  memory_rows("variable-gain SMC + repetitive", vg_name, vg, false, preview, &vg_linear);
  run_all("variable-gain SMC + inverse PI", nullptr, cvg_i, cpreview);
  memory_rows("variable-gain SMC + inverse PI + repetitive", "variable-gain SMC + inverse PI", cvg, true, cpreview,
              &cvg_linear);
  const char* const st_name = "super-twisting SMC";
  run_all(st_name, "super-twisting", st, preview);
  // Not compared with its feedback-only row: the super-twisting law is not linear in e (√|s| and
  // an integrated sign), so the small-gain design, made on a measured describing function, does
  // not promise the memory helps.
  memory_rows("super-twisting SMC + repetitive", "", st, false, preview);
  run_all("super-twisting SMC + inverse PI", nullptr, cst_i, cpreview);
  memory_rows("super-twisting SMC + inverse PI + repetitive", "", cst, true, cpreview);
  const char* const tuned_name = "tuned SMC + inverse PI";
  run_all(tuned_name, "tuned-compensated", compensated, cpreview);
  run_all("tuned SMC + inverse PI + repetitive", "tuned-compensated-repetitive", compensated_rc, cpreview, tuned_name);

  // ---- 5. Table ----------------------------------------------------------------------------------
  std::printf("\n== 4. On the Jiles-Atherton actuator: 50 Hz, 0.02 um noise, 16-bit A/D and D/A, 1 sample delay, |u| <= 4 V\n");
  std::printf("   window from t = 0.1 s (steady: the last 1 s of %.1f s)\n", rig.duration_s);
  std::printf("%-44s %5s %8s %7s %8s %7s %8s %6s %8s %8s\n", "controller", "A um", "RMS um", "RMS %", "max um", "max %",
              "u RMS V", "sat %", "steady %", "st.max %");
  for (const auto& r : rows) {
    if (!r.note.empty()) {
      std::printf("%-44s %5.0f   %s\n", r.name.c_str(), r.amplitude, r.note.c_str());
      continue;
    }
    if (r.m.diverged) {
      std::printf("%-44s %5.0f   diverged\n", r.name.c_str(), r.amplitude);
      continue;
    }
    std::printf("%-44s %5.0f %8.3f %7.2f %8.3f %7.2f %8.3f %6.1f %8.2f %8.2f\n", r.name.c_str(), r.amplitude,
                r.m.early.rms_error, r.m.early.rms_percent, r.m.early.max_error, r.m.early.max_percent,
                r.m.early.control_rms, r.m.early.saturated_percent, r.m.steady.rms_percent, r.m.steady.max_percent);
  }
  std::printf("no memory on the thesis PID or the thesis SMC: the one is unstable with the loop's sample of delay, the\n"
              "other chatters between the limits (saturated most of the time); a memory cannot fix either, and\n"
              "it stops learning while the command is saturated. The tuned SMC is tuned behind the inverse only:\n"
              "without it, the same law is the boundary-layer SMC. Q(1) below 1: a leaky memory, where no design\n"
              "with Q(1) = 1 passes the check (an integrating law). The super-twisting rows are not checked\n"
              "against their feedback-only rows: the law is not linear in e, and the small-gain design does not apply.\n");
  // The memory learns what repeats every period: in steady state each memory row must be below
  // the same controller without it.
  {
    int checked = 0;
    std::vector<std::string> worse;
    for (const auto& r : rows) {
      if (r.base.empty()) continue;
      for (const auto& b : rows)
        if (b.name == r.base && b.amplitude == r.amplitude) {
          ++checked;
          if (r.m.diverged || !(r.m.steady.rms_percent < b.m.steady.rms_percent)) {
            char line[200];
            std::snprintf(line, sizeof line, "%s at %.0f um: steady %.2f %% against %.2f %%", r.name.c_str(),
                          r.amplitude, r.m.steady.rms_percent, b.m.steady.rms_percent);
            worse.push_back(line);
          }
        }
    }
    if (worse.empty())
      std::printf("every memory row learned: %d rows, each below its feedback-only row in steady state\n", checked);
    else
      for (const auto& w : worse) std::printf("memory row NOT below its feedback-only row: %s\n", w.c_str());
  }
  std::printf("\nthesis, experiment (SMC, 20 um): about 2 um error, 10 %% of amplitude\n");

  // ---- 6. Fidelity: the learning controller on perturbed plants and other references ---------
  progress("5. the learning controller on perturbed plants and other references");
  std::printf("\n== 5. Tuned SMC + inverse PI + repetitive, designed on the nominal identified models\n");
  std::printf("%-38s %8s %8s %8s %8s %5s\n", "case", "RMS %", "max %", "steady %", "st.max %", "ok");
  // With --fidelity-traces each case's samples go to fidelity-<case>.csv.
  Trace fid_trace;
  auto fid_sink = [&]() -> std::function<void(const sim::LoopSample<double>&)> {
    fid_trace.samples.clear();
    if (!fidelity_traces) return {};
    return std::ref(fid_trace);
  };
  auto report = [&](const std::string& name, const Metrics& m) {
    if (fidelity_traces) {
      std::string file = "fidelity-";
      for (char ch : name) file += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '-';
      fid_trace.write(out / (file + ".csv"));
    }
    const bool ok = !m.diverged && m.steady.rms_percent <= 1.0;
    if (m.diverged) std::printf("%-38s   diverged\n", name.c_str());
    else std::printf("%-38s %8.2f %8.2f %8.2f %8.2f %5s\n", name.c_str(), m.early.rms_percent, m.early.max_percent,
                     m.steady.rms_percent, m.steady.max_percent, ok ? "yes" : "no");
  };
  struct Perturbation {
    const char* name;
    double sim::JilesAthertonParams<double>::*field;
  };
  const Perturbation perturbations[] = {
      {"field per volt (actuator gain)", &sim::JilesAthertonParams<double>::field_per_volt},
      {"saturation magnetostriction", &sim::JilesAthertonParams<double>::saturation_magnetostriction},
      {"pinning k", &sim::JilesAthertonParams<double>::pinning},
      {"reversibility c", &sim::JilesAthertonParams<double>::reversibility},
      {"anhysteretic shape a", &sim::JilesAthertonParams<double>::anhysteretic_shape},
      {"mechanical resonance", &sim::JilesAthertonParams<double>::natural_frequency_hz},
  };
  for (const auto& pert : perturbations)
    for (double f : {0.8, 1.2}) {
      auto params = sim::terfenol_actuator<double>(T);
      params.*(pert.field) *= f;
      auto perturbed = take("perturbed plant", Actuator::make(params));
      char name[96];
      std::snprintf(name, sizeof name, "%s x %.1f", pert.name, f);
      report(name, take(name, run(perturbed, compensated_rc, cpreview, 20.0, rig, fid_sink())));
    }
  for (double a : {10.0, 40.0}) {
    char name[96];
    std::snprintf(name, sizeof name, "%.0f um at 50 Hz", a);
    report(name, take(name, run(actuator, compensated_rc, cpreview, a, rig, fid_sink())));
  }
  {
    // What +-4 V can reach at all: the actuator's quasi-static range, open loop.
    const Span span = quasi_static_span(actuator, u_max, 1.0, 3);
    const double around_mean = std::min(span.hi, -span.lo);  // the reference's mean is 0
    const ClipCost clip = clipping_cost(40, span);
    std::printf("  +-4 V reaches %.1f ... %+.1f um (1 Hz triangle, open loop, after the first period): %.1f um\n"
                "  peak to peak against the 80 um a 40 um sine needs; around its mean 0 at most %.1f um. Clipping a\n"
                "  40 um sine to that range alone costs %.2f %% RMS, %.1f %% max.\n",
                span.lo, span.hi, span.hi - span.lo, around_mean, clip.rms_percent, clip.max_percent);
    // The range is not centred on 0: a 40 um sine around its centre fits.
    const double centre = std::round((span.lo + span.hi) / 2);
    auto shifted = take("reference", sim::Sine<double>::make(
        {.amplitude = 40, .frequency_hz = f_ref, .sample_time = T, .offset = centre}));
    char name[96];
    std::snprintf(name, sizeof name, "40 um at 50 Hz around %+.0f um", centre);
    report(name, take(name, run(actuator, compensated_rc, cpreview, shifted, 40.0, f_ref, rig, fid_sink())));
  }
  // Q's leakage at the fundamental, 1 − Q(2π/N) = (1 − q0)(1 − cos 2π/N), kept at the 50 Hz
  // memory's (0.0015): Q = [1/4, 1/2, 1/4] at N = 20 leaks 2.4 % a period, and the memory
  // settles where that leak balances its learning (2.6 % RMS at 200 Hz).
  const double leak = (1 - learn_c.q0) * (1 - std::cos(2 * std::numbers::pi / learn_c.period));
  for (double hz : {25.0, 100.0, 200.0}) {
    const double period = fs / hz;
    const double q0 = 1 - std::min(0.5, leak / (1 - std::cos(2 * std::numbers::pi / period)));
    // Q so near 1 leaves the check no margin at π/N: it keeps the 50 Hz memory's kr and m.
    const Learning l = design_memory("tuned SMC + inverse PI", path_g_c, c_response, learn_c, period, q0, false);
    auto c = take("learning controller", compensated_smc<true>(cid.sys, comp.inverse, best, l, cpreview));
    char name[96];
    std::snprintf(name, sizeof name, "20 um at %.0f Hz", hz);
    report(name, take(name, run(actuator, c, cpreview, 20.0, rig, fid_sink(), hz)));
  }
  {
    // The out-of-round part: a fundamental and its second harmonic, 50 Hz.
    auto two = take("reference", sim::TwoSine<double>::make(
        {.a1 = 16, .f1 = 50, .a2 = 6, .f2 = 100, .phase2_rad = 1.0, .sample_time = T}));
    report("two harmonics (16 + 6 um, 50 + 100 Hz)", take("two harmonics", run(actuator, compensated_rc, cpreview, two, 0.0, 0.0, rig, fid_sink())));
  }
  std::printf("traces%s in %s\n", gp ? " and plots" : "", out.string().c_str());
  progress("done");
  return 0;
}
