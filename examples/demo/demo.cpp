// magctl-demo: the thesis's experiment in simulation, data to model to controller (docs/results.md).
//
//   magctl-demo [--out DIR] [--budget N] [--no-plot] [--quick]
//
// 1. excite the simulated Jiles–Atherton actuator with the thesis's two-sine input, record (u, y)
//    with sensor noise and a 16-bit A/D;
// 2. identify the linear model from the record (output error, the thesis's structure) and print
//    it beside the thesis's eq. 3.9; fit a modified Prandtl–Ishlinskii model to a slow sweep and
//    identify the actuator behind its inverse;
// 3. design the observer and the controllers from the identified models with the library's
//    design helpers, and tune the compensated one with NLopt;
// 4. run every controller at 15, 20 and 30 µm, 50 Hz, on the actuator with 0.02 µm noise, 16-bit
//    converters and one sample of computation delay;
// 5. print one table, write CSV traces and PNG plots (gnuplot) to DIR.
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "experiment.hpp"

namespace {

using namespace demo;

struct Row {
  std::string name;
  double amplitude = 0;
  Metrics m;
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

/// The learning path measured: d(k) = a sin(θk) added to the output of `fb` (r = 0), through the
/// rig's one-sample delay into `plant`, y/d by a DFT over the second half of 8000 samples.
template <class Fb, class P>
std::complex<double> measure_path(Fb fb, P plant, double theta, double a) {
  fb.reset();
  plant.reset();
  constexpr int n = 8000;
  double y = 0, u_prev = 0;
  std::complex<double> yy = 0, dd = 0;
  for (int k = 0; k < n; ++k) {
    const double d = a * std::sin(theta * k);
    const double u = fb.step(0, y) + d;
    y = plant.step(u_prev);
    u_prev = u;
    if (k >= n / 2) yy += y * std::polar(1.0, -theta * k), dd += d * std::polar(1.0, -theta * k);
  }
  return yy / dd;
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
      std::fprintf(stderr, "usage: magctl-demo [--out DIR] [--budget N] [--no-plot] [--quick] [--fidelity-traces] [--rc KR M KRV MV] [--rc-margin M] [--rc-model]\n");
      return 2;
    }
  }
  if (budget < 1) {
    std::fprintf(stderr, "magctl-demo: --budget must be at least 1\n");
    return 2;
  }
  std::filesystem::create_directories(out);
  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&](const char* what) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "[%5.1f s] %s\n", s, what);
  };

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
  const auto v_response = impulse_response(bl, 400);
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
  std::function<std::complex<double>(double)> path_g_c = model_g(cid.poly), path_g_v = model_g(id.poly);
  std::vector<std::complex<double>> g_table;
  if (rc_measured && !rc_manual) {
    progress("3c. measuring the memory's learning path (sine injection, 81 frequencies)");
    auto fb = take("compensated feedback", compensated_feedback(cid.sys, best));
    CompensatedActuator behind_c{actuator, comp.inverse};
    for (int h = 0; h <= 80; ++h) {
      const double th = std::clamp(h * std::numbers::pi / 80, std::numbers::pi / 160, std::numbers::pi - 0.01);
      const auto p = measure_path(fb, behind_c, th, 2.0);
      g_table.push_back(p / (1.0 - p * c_response(th)));
    }
    path_g_c = [&g_table](double th) {
      const double x = std::clamp(th / (std::numbers::pi / 80), 0.0, 80.0);
      const int i = std::min(int(x), 79);
      return g_table[std::size_t(i)] + (x - i) * (g_table[std::size_t(i + 1)] - g_table[std::size_t(i)]);
    };
  }
  learn_c = design_memory("tuned SMC + inverse PI", path_g_c, c_response, learn_c, fs / f_ref, learn_c.q0);
  learn_v = design_memory("boundary-layer SMC", path_g_v, v_response, learn_v, fs / f_ref, learn_v.q0);
  auto compensated_rc = take("compensated SMC + repetitive", compensated_smc<true>(cid.sys, comp.inverse, best, learn_c, cpreview));
  auto bl_rc = take("boundary-layer SMC + repetitive", with_learning(bl, learn_v, preview));

  // ---- 4. Runs ---------------------------------------------------------------------------------
  std::vector<Row> rows;
  const bool gp = plots && have_gnuplot();
  if (plots && !gp) std::fprintf(stderr, "magctl-demo: gnuplot not found: no plots (traces are written)\n");
  auto run_all = [&](const char* name, const char* file, auto& controller, int pv) {
    char msg[160];
    std::snprintf(msg, sizeof msg, "4. running %s", name);
    progress(msg);
    for (double a : mou::reference_amplitudes_um<double>) {
      Trace trace;
      std::function<void(const sim::LoopSample<double>&)> sink;
      if (a == 20) sink = std::ref(trace);
      const auto m = take(name, run(actuator, controller, pv, a, rig, sink));
      rows.push_back({name, a, m});
      if (a == 20) {
        const auto csv = out / (std::string(file) + ".csv");
        if (!trace.write(csv)) std::fprintf(stderr, "magctl-demo: cannot write %s\n", csv.string().c_str());
        if (gp) plot(csv, out / (std::string(file) + ".png"), std::string(name) + ", 20 um at 50 Hz", rig.duration_s);
      }
    }
  };
  run_all("open loop, u = r/|G|", "open-loop", open, 0);
  run_all("thesis PID (kp 0.45, kd 1e-5)", "thesis-pid", pid, 0);
  run_all("PID (suggested)", "suggested-pid", spid, 0);
  run_all("thesis SMC (lambda 10, K 9.5)", "thesis-smc", smc, preview);
  run_all("boundary-layer SMC (suggested)", "boundary-layer-smc", bl, preview);
  run_all("variable-gain SMC", "variable-gain-smc", vg, preview);
  run_all("super-twisting SMC", "super-twisting", st, preview);
  run_all("tuned SMC + inverse PI", "tuned-compensated", compensated, cpreview);
  run_all("boundary-layer SMC + repetitive", "boundary-layer-smc-repetitive", bl_rc, preview);
  run_all("tuned SMC + inverse PI + repetitive", "tuned-compensated-repetitive", compensated_rc, cpreview);

  // ---- 5. Table ----------------------------------------------------------------------------------
  std::printf("\n== 4. On the Jiles-Atherton actuator: 50 Hz, 0.02 um noise, 16-bit A/D and D/A, 1 sample delay, |u| <= 4 V\n");
  std::printf("   window from t = 0.1 s (steady: the last 1 s of %.1f s)\n", rig.duration_s);
  std::printf("%-38s %5s %8s %7s %8s %7s %8s %6s %8s %8s\n", "controller", "A um", "RMS um", "RMS %", "max um", "max %",
              "u RMS V", "sat %", "steady %", "st.max %");
  for (const auto& r : rows) {
    if (r.m.diverged) {
      std::printf("%-38s %5.0f   diverged\n", r.name.c_str(), r.amplitude);
      continue;
    }
    std::printf("%-38s %5.0f %8.3f %7.2f %8.3f %7.2f %8.3f %6.1f %8.2f %8.2f\n", r.name.c_str(), r.amplitude,
                r.m.early.rms_error, r.m.early.rms_percent, r.m.early.max_error, r.m.early.max_percent,
                r.m.early.control_rms, r.m.early.saturated_percent, r.m.steady.rms_percent, r.m.steady.max_percent);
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
