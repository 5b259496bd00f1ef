// magctl-sim against independent computations: the open-loop error of a linear plant from its
// frequency response, the gain perturbation, the trace's shape, --json against the table, and
// the refusals of the command line (exit 2, nothing written); the fitted compensation against
// the bound its own fit error sets, and its run without the heap (support/counting_new.hpp).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "magctl/ident/arx.hpp"
#include "sim_app.hpp"
#include "support/counting_new.hpp"

using namespace magctl::sim_tool;
namespace fs = std::filesystem;

namespace {

const fs::path work = "sim_test_work";

std::string write_file(const std::string& name, const std::string& text) {
  fs::create_directories(work);
  const fs::path p = work / name;
  std::ofstream(p) << text;
  return p.string();
}

int run(std::vector<std::string> args, std::string& out, std::string& err) {
  std::vector<std::string_view> views(args.begin(), args.end());
  std::ostringstream o, e;
  const int rc = run_sim(views, o, e);
  out = o.str();
  err = e.str();
  return rc;
}

/// y = B/F u(t − nk) with B = [b0], F = [1, −a]: a first-order plant, as scenario text.
std::string first_order(double b0, double a, int nk, const std::string& perturb = "") {
  std::ostringstream s;
  s << R"({"type": "transfer_function", "num": [)" << b0 << R"(], "den": [1, )" << -a << R"(], "dead_time": )" << nk
    << perturb << "}";
  return s.str();
}

std::string open_loop_scenario(const std::string& plant, double amp, double f, int delay) {
  std::ostringstream s;
  s << R"({"name": "open", "sample_rate_hz": 4000, "duration_s": 0.5, "plant": )" << plant
    << R"(, "reference": {"type": "sine", "amplitude_um": )" << amp << R"(, "frequency_hz": )" << f
    << R"(}, "delay_samples": )" << delay << R"(, "metrics": [{"from_s": 0.1}]})";
  return s.str();
}

}  // namespace

TEST_CASE("sim: open loop on a linear plant has the error of its frequency response") {
  // The runner reads a plant's step(u(k)) as y_true(k + 1) (sim/closed_loop.hpp), so the
  // loop's map r → y_true is z^−(1 + nk + delay) b0/(1 − a z⁻¹), evaluated here directly.
  struct Case {
    double b0, a;
    int nk, delay;
    double f;
  };
  const double amp = 20, fs_hz = 4000;
  for (const Case c : {Case{0.5, 0.5, 0, 0, 200}, Case{0.3, 0.8, 2, 1, 100}, Case{1.2, -0.3, 1, 0, 400}}) {
    INFO("b0 " << c.b0 << " a " << c.a << " nk " << c.nk << " delay " << c.delay << " f " << c.f);
    auto s = parse_scenario(open_loop_scenario(first_order(c.b0, c.a, c.nk), amp, c.f, c.delay));
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE(r.ok());
    const double w = 2 * std::numbers::pi * c.f / fs_hz;
    const std::complex<double> zinv = std::polar(1.0, -w);
    const std::complex<double> g = std::pow(zinv, 1 + c.nk + c.delay) * c.b0 / (1.0 - c.a * zinv);
    const double rms_expected = std::abs(1.0 - g) * amp / std::sqrt(2.0);
    REQUIRE(r->windows.size() == 1);
    const auto& m = r->windows[0].metrics;
    // The window (0.1 s … 0.5 s) is a whole number of periods; the transient a^400 is gone.
    CHECK(m.samples == 1600);
    CHECK(m.rms_error == Approx(rms_expected).epsilon(1e-9));
    CHECK(m.rms_percent == Approx(100 * rms_expected / amp).epsilon(1e-9));
    CHECK(m.gain == Approx(std::abs(g)).epsilon(1e-9));
    CHECK(m.phase_rad == Approx(std::arg(g)).margin(1e-9));
    // u = r in open loop: control RMS is the reference's A/√2.
    CHECK(m.control_rms == Approx(amp / std::sqrt(2.0)).epsilon(1e-9));
  }
}

TEST_CASE("sim: the trace's (u_command, y_measured) gives the identifier the loop's whole dead time 1 + nk + delay") {
  // docs/timing.md: row k holds the command of tick k and the measurement that tick saw. The
  // runner reads step(u(k)) as y(k + 1) and delays the command by `delay`: an FIR fit of
  // y_measured on u_command has its first tap at 1 + nk + delay (on the applied u: 1 + nk).
  for (int delay : {0, 1, 3}) {
    INFO("delay " << delay);
    std::ostringstream sc;
    sc << R"({"sample_rate_hz": 4000, "duration_s": 1, "plant": )" << first_order(0.8, 0.5, 1)
       << R"(, "reference": {"type": "prbs", "amplitude_um": 1, "order": 9}, "delay_samples": )" << delay
       << R"(, "controller": {"type": "none", "gain": 1}})";
    auto s = parse_scenario(sc.str());
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE(r.ok());
    const auto first_tap = [&](const std::vector<double>& u) {
      auto fir = magctl::ident::fit_fir<double>(u, r->y_measured, 12, 0, false);
      REQUIRE(fir);
      for (int i = 0; i < 12; ++i)
        if (std::abs(fir->theta(i)) > 0.1) return i;
      return -1;
    };
    CHECK(first_tap(r->u_command) == 1 + 1 + delay);
    CHECK(first_tap(r->u) == 1 + 1);
  }
}

TEST_CASE("sim: a gain perturbation of +20 % scales the open-loop output by 1.2") {
  auto nominal = parse_scenario(open_loop_scenario(first_order(0.4, 0.6, 1), 10, 50, 0));
  auto perturbed = parse_scenario(open_loop_scenario(first_order(0.4, 0.6, 1, R"(, "perturb": {"gain": 0.2})"), 10, 50, 0));
  REQUIRE(nominal.ok());
  REQUIRE(perturbed.ok());
  auto a = simulate(*nominal);
  auto b = simulate(*perturbed);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  REQUIRE(a->y_true.size() == b->y_true.size());
  for (std::size_t k = 0; k < a->y_true.size(); k += 97) CHECK(b->y_true[k] == Approx(1.2 * a->y_true[k]).margin(1e-12));
  CHECK(b->windows[0].metrics.gain == Approx(1.2 * a->windows[0].metrics.gain).epsilon(1e-9));
  // The preset's perturbation does the same to the thesis's model.
  const std::string preset = R"({"type": "preset", "perturb": {"gain": 0.2}})";
  auto p = parse_scenario(open_loop_scenario(preset, 0.5, 50, 0));
  auto q = parse_scenario(open_loop_scenario(R"({"type": "preset"})", 0.5, 50, 0));
  REQUIRE(p.ok());
  REQUIRE(q.ok());
  auto pr = simulate(*p);
  auto qr = simulate(*q);
  REQUIRE(pr.ok());
  REQUIRE(qr.ok());
  CHECK(pr->windows[0].metrics.gain == Approx(1.2 * qr->windows[0].metrics.gain).epsilon(1e-9));
}

TEST_CASE("sim: the trace has a header and duration * fs rows; --json holds the table's numbers") {
  const std::string scenario = write_file("trace.json", R"({"name": "trace", "duration_s": 0.25,
    "plant": {"type": "preset"}, "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50},
    "noise": {"std_um": 0.02, "seed": 3}, "quantisation": true, "delay_samples": 1, "saturation_v": 4,
    "controller": {"type": "pid", "kp": 0.01, "ki": 20},
    "metrics": [{"from_s": 0.05}, {"last_s": 0.1}]})");
  const std::string trace = (work / "trace.csv").string();
  std::string out, err;
  REQUIRE(run({"--scenario", scenario, "--trace", trace}, out, err) == 0);
  INFO(err);
  std::ifstream in(trace);
  std::string line, header;
  std::getline(in, header);
  CHECK(header == "t,r,y_measured,y_true,u,faults,u_command");
  long rows = 0;
  while (std::getline(in, line)) ++rows;
  CHECK(rows == 1000);  // 0.25 s at 4 kHz
  CHECK_FALSE(fs::exists(trace + ".tmp"));

  // The table: after the header line, one row per window; its last nine fields are numbers.
  std::vector<std::vector<double>> table;
  {
    std::istringstream t(out);
    bool in_rows = false;
    while (std::getline(t, line)) {
      if (line.rfind("window", 0) == 0) {
        in_rows = true;
        continue;
      }
      if (!in_rows) continue;
      std::istringstream f(line);
      std::vector<std::string> fields;
      for (std::string x; f >> x;) fields.push_back(x);
      REQUIRE(fields.size() >= 9);
      std::vector<double> v;
      for (std::size_t i = fields.size() - 9; i < fields.size(); ++i) v.push_back(std::stod(fields[i]));
      table.push_back(v);
    }
  }
  REQUIRE(table.size() == 2);

  std::string json_out;
  REQUIRE(run({"--scenario", scenario, "--json"}, json_out, err) == 0);
  const auto j = nlohmann::json::parse(json_out);
  REQUIRE(j.at("windows").size() == 2);
  CHECK(j.at("samples") == 1000);
  const char* keys[] = {"rms_error_um",      "max_error_um", "rms_percent", "max_percent", "control_rms_v",
                        "saturated_percent", "control_total_variation_v", "gain", "phase_deg"};
  for (std::size_t w = 0; w < 2; ++w)
    for (std::size_t i = 0; i < 9; ++i) {
      INFO("window " << w << " " << keys[i]);
      const double v = j["windows"][w][keys[i]].get<double>();
      CHECK(table[w][i] == Approx(v).epsilon(5e-4).margin(1e-12));  // the table prints 4 digits
    }
  // And the JSON is the simulation's own numbers, not a rounding of the table.
  auto s = parse_scenario(*read_text(scenario));
  REQUIRE(s.ok());
  auto r = simulate(*s);
  REQUIRE(r.ok());
  CHECK(j["windows"][1]["rms_error_um"].get<double>() == r->windows[1].metrics.rms_error);
}

TEST_CASE("sim: refused runs exit 2 and write nothing; divergence exits 1") {
  const std::string good = write_file("good.json", open_loop_scenario(R"({"type": "preset"})", 1, 50, 0));
  std::string out, err;

  SECTION("a trace that cannot be written") {
    const std::string trace = (work / "no-such-dir" / "t.csv").string();
    CHECK(run({"--scenario", good, "--trace", trace}, out, err) == exit_usage);
    CHECK(err.find("--trace") != std::string::npos);
    CHECK(err.find("cannot be written") != std::string::npos);
    CHECK(out.empty());
    CHECK_FALSE(fs::exists(trace));
  }
  SECTION("a malformed scenario keeps an existing trace file untouched") {
    const std::string bad = write_file("bad.json", R"({"duration_s": 1, "plant": {"type": "preset", "gian": 2},
      "reference": {"type": "sine", "amplitude_um": 1, "frequency_hz": 5}})");
    const std::string trace = write_file("keep.csv", "old\n");
    CHECK(run({"--scenario", bad, "--trace", trace}, out, err) == exit_usage);
    CHECK(err.find("/plant/gian: unknown key") != std::string::npos);
    std::ifstream in(trace);
    std::string first;
    std::getline(in, first);
    CHECK(first == "old");
  }
  SECTION("usage errors") {
    CHECK(run({}, out, err) == exit_usage);
    CHECK(err.find("--scenario FILE.json is required") != std::string::npos);
    CHECK(run({"--scenario", good, "--frobnicate"}, out, err) == exit_usage);
    CHECK(run({"--scenario", (work / "missing.json").string()}, out, err) == exit_usage);
    CHECK(err.find("cannot be read") != std::string::npos);
  }
  SECTION("an unstable plant diverges: exit 1, and the table says so") {
    const std::string unstable = write_file("unstable.json", open_loop_scenario(first_order(1, 1.5, 0), 1, 50, 0));
    CHECK(run({"--scenario", unstable}, out, err) == exit_diverged);
    CHECK(out.find("DIVERGED") != std::string::npos);
  }
}

TEST_CASE("sim: the hysteretic plants are built from the file") {
  SECTION("a Prandtl-Ishlinskii plant with one play of threshold 0 is the static gain w") {
    // A play of threshold 0 is the identity, so y = w u, read by the runner one tick later:
    // gain w and phase −ωT against r at 50 Hz.
    auto s = parse_scenario(open_loop_scenario(R"({"type": "prandtl_ishlinskii", "thresholds": [0], "weights": [0.5]})", 4, 50, 0));
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE(r.ok());
    CHECK(r->windows[0].metrics.gain == Approx(0.5).epsilon(1e-9));
    CHECK(r->windows[0].metrics.phase_rad == Approx(-2 * std::numbers::pi * 50 / 4000).margin(1e-9));
  }
  SECTION("Jiles-Atherton: the gain perturbation scales, a parameter perturbation changes the plant") {
    const std::string ja = R"({"type": "jiles_atherton"})";
    auto a = parse_scenario(open_loop_scenario(ja, 20, 50, 0));
    auto b = parse_scenario(open_loop_scenario(R"({"type": "jiles_atherton", "perturb": {"gain": 0.2}})", 20, 50, 0));
    auto c = parse_scenario(open_loop_scenario(R"({"type": "jiles_atherton", "perturb": {"pinning": -0.2}})", 20, 50, 0));
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    REQUIRE(c.ok());
    for (auto* s : {&*a, &*b, &*c}) s->controller.feedforward_gain = 0.09;
    auto ra = simulate(*a);
    auto rb = simulate(*b);
    auto rc = simulate(*c);
    REQUIRE(ra.ok());
    REQUIRE(rb.ok());
    REQUIRE(rc.ok());
    CHECK(rb->windows[0].metrics.gain == Approx(1.2 * ra->windows[0].metrics.gain).epsilon(1e-9));
    CHECK(std::abs(rc->windows[0].metrics.gain - ra->windows[0].metrics.gain) > 1e-3);
  }
  SECTION("an observer-based controller on a plant without a linear model needs one in the file") {
    auto s = parse_scenario(R"({"duration_s": 0.1, "plant": {"type": "prandtl_ishlinskii", "thresholds": [0], "weights": [1]},
      "reference": {"type": "sine", "amplitude_um": 1, "frequency_hz": 50}, "controller": {"type": "smc"}})");
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE_FALSE(r.ok());
    CHECK(std::string(r.error().message.view()).find("/controller/model") != std::string::npos);
  }
}

TEST_CASE("sim: the PI inverse in series with its own PI plant leaves only the runner's tick") {
  // Plant y = PI[u] (no linear stage), compensation u = PI⁻¹(g·c) with the same PI and g = 1,
  // controller u = r: y_true(k) = r(k − 1), so the error is |1 − e^{−jωT}| A/√2 exactly.
  const std::string pi = R"("thresholds": [0, 0.5, 1.0], "weights": [1.0, 0.4, 0.2])";
  const std::string base = R"({"duration_s": 0.5, "plant": {"type": "prandtl_ishlinskii", )" + pi +
                           R"(}, "reference": {"type": "sine", "amplitude_um": 3, "frequency_hz": 50}, "metrics": [{"from_s": 0.1}])";
  auto plain = parse_scenario(base + "}");
  auto compensated = parse_scenario(base + R"(, "compensation": {"type": "inverse_pi", )" + pi + "}}");
  REQUIRE(plain.ok());
  REQUIRE(compensated.ok());
  auto rp = simulate(*plain);
  auto rc = simulate(*compensated);
  REQUIRE(rp.ok());
  REQUIRE(rc.ok());
  const double w = 2 * std::numbers::pi * 50 / 4000;
  const double expected = std::abs(1.0 - std::polar(1.0, -w)) * 3 / std::sqrt(2.0);
  CHECK(rc->windows[0].metrics.rms_error == Approx(expected).epsilon(1e-9));
  CHECK(rc->windows[0].metrics.gain == Approx(1).epsilon(1e-9));
  // Uncompensated, each play of threshold r_j swings ±(A − r_j) on a sine of amplitude A = 3
  // (50 Hz at 4 kHz samples the crest exactly): max y = 3 + 0.4·2.5 + 0.2·2 = 4.4, against 3.
  const auto peak = [](const std::vector<double>& y) { return *std::max_element(y.begin() + 400, y.end()); };
  CHECK(peak(rp->y_true) == Approx(4.4).epsilon(1e-9));
  CHECK(peak(rc->y_true) == Approx(3.0).epsilon(1e-9));
}

namespace {

/// A modified PI plant whose plays are off the fit's threshold grid (j · 4/16 V) and whose output
/// polynomial is cubic, behind a first-order stage of 0.2 ms: |H(5 Hz)| = 1/√(1 + (2π·5·2e−4)²)
/// = 1 − 2·10⁻⁵, so at 5 Hz the plant is its static hysteresis.
const std::string fit_pi_plant = R"({"type": "prandtl_ishlinskii", "thresholds": [0, 0.7, 1.5, 2.6],
  "weights": [1.0, 0.5, 0.3, 0.2], "polynomial": [0, 1, 0.02, 0.005], "time_constant_s": 0.0002})";

std::string fit_open_loop(double amp, const std::string& compensation, const std::string& extra = "") {
  return R"({"duration_s": 0.6, "plant": )" + fit_pi_plant + R"(, "reference": {"type": "sine", "amplitude_um": )" +
         std::to_string(amp) + R"(, "frequency_hz": 5}, "saturation_v": 4, )" + extra +
         R"("controller": {"type": "none", "gain": 1}, "compensation": )" + compensation +
         R"(, "metrics": [{"from_s": 0.2}]})";
}

/// The shipped fitted scenario with its compensation replaced.
std::string ja_fit(const std::string& compensation) {
  auto text = read_text(std::string(MAGCTL_SIM_SCENARIOS) + "/ja-fit-compensated.json");
  REQUIRE(text.ok());
  auto j = nlohmann::json::parse(*text);
  j["compensation"] = nlohmann::json::parse(compensation);
  return j.dump();
}

}  // namespace

TEST_CASE("sim: fit true on a PI plant makes the compensated open loop a gain g") {
  // Behind the fitted inverse, y = g·v − e(u) with e = plant − fitted model: at the fundamental
  // |gain − g| ≤ |E₁|/A_v, and E₁, the fundamental's amplitude of e, is at most √2 · rms(e)
  // (Parseval). The sweep's RMS error ε is the fit's figure; the test's own loops lie inside the
  // sweep's range, so rms(e) is taken ≤ 3ε: |gain − g| ≤ 3√2 ε / A_v.
  const double g = 2;
  for (const double amp : {1.5, 3.0}) {  // v = r; g·v up to 6 µm, inside the sweep's ±8.9 µm
    INFO("amplitude " << amp);
    auto s = parse_scenario(fit_open_loop(amp, R"({"type": "inverse_pi", "fit": true, "gain": 2})"));
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE(r.ok());
    REQUIRE(r->fit.has_value());
    CHECK(r->fit->operators == 16);
    CHECK(r->fit->degree == 3);
    CHECK(r->fit->amplitude_v == 4);  // saturation_v
    const double eps = r->fit->rms_error;
    REQUIRE(eps > 0);
    const double tolerance = 3 * std::sqrt(2.0) * eps / amp;
    INFO("fit RMS " << eps << " um, tolerance " << tolerance);
    CHECK(tolerance < 0.05 * g);  // "within a few %"
    CHECK(std::abs(r->windows[0].metrics.gain - g) <= tolerance);

    // Without the compensation the same loop is the hysteresis itself: far from g.
    auto plain = parse_scenario(fit_open_loop(amp, R"({"type": "none"})"));
    REQUIRE(plain.ok());
    auto rp = simulate(*plain);
    REQUIRE(rp.ok());
    CHECK_FALSE(rp->fit.has_value());
    CHECK(std::abs(rp->windows[0].metrics.gain - g) > 10 * tolerance);
  }
  SECTION("through noise and the converters the fit's error grows, and so does the bound") {
    const double amp = 3;
    auto s = parse_scenario(fit_open_loop(amp, R"({"type": "inverse_pi", "fit": true, "gain": 2})",
                                          R"("noise": {"std_um": 0.02, "seed": 4}, "quantisation": true, )"));
    REQUIRE(s.ok());
    auto r = simulate(*s);
    REQUIRE(r.ok());
    const double tolerance = 3 * std::sqrt(2.0) * r->fit->rms_error / amp;
    CHECK(r->fit->rms_error > 0.02);  // at least the sensor noise's σ
    CHECK(std::abs(r->windows[0].metrics.gain - g) <= tolerance);
  }
}

TEST_CASE("sim: fit true on the Jiles-Atherton plant tracks better than the same loop uncompensated") {
  // The shipped scenario: a boundary-layer SMC designed on y = 10 q⁻² u µm/V, 20 µm at 50 Hz,
  // the rig's noise, converters, delay and ±4 V. Uncompensated the model misses the loop's
  // gain change (6–11 µm/V); behind the fitted inverse with g = 10 the actuator is that model.
  auto fitted = parse_scenario(ja_fit(R"({"type": "inverse_pi", "fit": true, "gain": 10})"));
  auto plain = parse_scenario(ja_fit(R"({"type": "none"})"));
  REQUIRE(fitted.ok());
  REQUIRE(plain.ok());
  auto rf = simulate(*fitted);
  auto rp = simulate(*plain);
  REQUIRE(rf.ok());
  REQUIRE(rp.ok());
  REQUIRE(rf->fit.has_value());
  CHECK(rf->fit->rms_percent > 0);
  CHECK(rf->fit->rms_percent < 5);  // docs/results.md: 1.49 % for the demo's sweep of the same plant
  CHECK_FALSE(rf->summary.diverged);
  for (std::size_t w = 0; w < rf->windows.size(); ++w) {
    INFO("window " << rf->windows[w].window.label << ": fitted " << rf->windows[w].metrics.rms_percent
                   << " %, uncompensated " << rp->windows[w].metrics.rms_percent << " %");
    CHECK(rf->windows[w].metrics.rms_error < rp->windows[w].metrics.rms_error);
  }
}

TEST_CASE("sim: the fit is reported in the table and --json, and a fit that cannot be made is refused") {
  const std::string file = std::string(MAGCTL_SIM_SCENARIOS) + "/ja-fit-compensated.json";
  std::string out, err;
  REQUIRE(run({"--scenario", file}, out, err) == exit_ok);
  CHECK(out.find("compensation: inverse of a PI model (16 plays, output polynomial degree 3) fitted to a 5 Hz sweep") !=
        std::string::npos);
  CHECK(out.find("fit RMS") != std::string::npos);
  REQUIRE(run({"--scenario", file, "--json"}, out, err) == exit_ok);
  const auto j = nlohmann::json::parse(out);
  auto s = parse_scenario(*read_text(file));
  REQUIRE(s.ok());
  auto r = simulate(*s);
  REQUIRE(r.ok());
  CHECK(j.at("fit").at("rms_error_um").get<double>() == r->fit->rms_error);
  CHECK(j.at("fit").at("rms_percent").get<double>() == r->fit->rms_percent);
  CHECK(j.at("fit").at("operators") == 16);

  // 32 plays up to 31/32 · 4 V = 3.875 V on a 1 Hz sweep, whose first crest is
  // 4 (1 − 0.9 · 0.25/3) = 3.7 V: the top play never moves, and the fit says so.
  auto bad = parse_scenario(
      fit_open_loop(1, R"({"type": "inverse_pi", "fit": true, "operators": 32, "fit_frequency_hz": 1})"));
  REQUIRE(bad.ok());
  auto rb = simulate(*bad);
  REQUIRE_FALSE(rb.ok());
  const std::string msg(rb.error().message.view());
  INFO(msg);
  CHECK(msg.rfind("/compensation/fit: fit_prandtl_ishlinskii: rank deficient", 0) == 0);
}

TEST_CASE("sim: the fitted, compensated run allocates nothing per sample") {
  auto s = parse_scenario(ja_fit(R"({"type": "inverse_pi", "fit": true, "gain": 10})"));
  REQUIRE(s.ok());
  auto plant = build_plant(*s);
  REQUIRE(plant.ok());
  auto ref = build_reference(*s);
  REQUIRE(ref.ok());
  auto fitted = fit_inverse(*s, plant->plant);
  REQUIRE(fitted.ok());
  auto reach = compensated_reach(*s, fitted->params);
  REQUIRE(reach.ok());
  auto ctl = build_controller(*s, plant->model, *reach / s->compensation.gain);
  REQUIRE(ctl.ok());
  auto compensated = compensate(*s, std::move(ctl->controller), fitted->params);
  REQUIRE(compensated.ok());
  auto options = loop_options(*s, auto_preview(*s, *ctl));
  REQUIRE(options.ok());
  double sum = 0;
  auto sink = [&sum](const magctl::sim::LoopSample<double>& x) noexcept { sum += x.y_true; };
  long allocations = -1;
  magctl::Result<magctl::sim::LoopSummary<double>> summary = magctl::make_error(magctl::ErrorCode::invalid_argument, "not run");
  {
    magctl::test::CountingNew guard;
    summary = std::visit([&](auto& c) { return magctl::sim::run_closed_loop(plant->plant, c, *ref, *options, sink); },
                         *compensated);
    allocations = guard.count();
  }
  REQUIRE(summary.ok());
  CHECK(summary->samples_run == s->samples);
  CHECK(std::isfinite(sum));
  CHECK(allocations == 0);
}

namespace {

/// Peak resident memory (kB) of a child process that runs `scenario` with `keep`: a fork
/// starts from the parent's pages, so two children differ by what their runs allocated.
long child_peak_kb(const Scenario& scenario, const SimRecording& keep) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    auto r = simulate(scenario, keep);
    ::_exit(r.ok() && r->summary.samples_run == scenario.samples ? 0 : 1);
  }
  int status = 0;
  struct rusage usage{};
  REQUIRE(::wait4(pid, &status, 0, &usage) == pid);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  return usage.ru_maxrss;
}

std::string long_scenario(double duration_s) {
  std::ostringstream s;
  s << R"({"name": "long", "duration_s": )" << duration_s << R"(, "plant": {"type": "preset"},
    "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50}, "noise": {"std_um": 0.02},
    "quantisation": true, "delay_samples": 1, "saturation_v": 4, "controller": {"type": "pid", "kp": 0.02, "ki": 40},
    "metrics": [{"from_s": 0.05}, {"last_s": 1}]})";
  return s.str();
}

}  // namespace

TEST_CASE("sim: the streamed metrics are tracking_metrics over the recorded samples") {
  auto s = parse_scenario(long_scenario(2.5));
  REQUIRE(s.ok());
  auto recorded = simulate(*s);
  REQUIRE(recorded.ok());
  auto streamed = simulate(*s, {.samples = false});
  REQUIRE(streamed.ok());
  CHECK(streamed->t.empty());
  CHECK(streamed->y_true.empty());
  CHECK(streamed->faults.empty());
  REQUIRE(recorded->t.size() == 10000);
  REQUIRE(streamed->windows.size() == 2);
  for (std::size_t i = 0; i < 2; ++i) {
    const WindowSpec& w = s->windows[i];
    magctl::sim::MetricOptions<double> mo;
    mo.amplitude = 20;
    mo.window = {w.from_s, w.to_s};
    mo.fundamental_hz = 50;
    mo.u_limit = 4;
    mo.saturation_tolerance = 8.0 / 65536;  // the 16-bit ±4 V D/A's LSB (quantisation: true)
    auto oracle = magctl::sim::tracking_metrics<double>(recorded->r, recorded->y_true, recorded->u, 1.0 / 4000, mo);
    REQUIRE(oracle.ok());
    const auto& m = streamed->windows[i].metrics;
    CHECK(m.samples == oracle->samples);
    CHECK(m.rms_error == oracle->rms_error);
    CHECK(m.max_error == oracle->max_error);
    CHECK(m.control_rms == oracle->control_rms);
    CHECK(m.control_total_variation == oracle->control_total_variation);
    CHECK(m.gain == oracle->gain);
    CHECK(m.phase_rad == oracle->phase_rad);
  }
}

TEST_CASE("sim: without a trace a run keeps no per-sample storage (peak memory flat in its length)") {
  auto short_run = parse_scenario(long_scenario(25));   // 10^5 samples
  auto long_run = parse_scenario(long_scenario(250));   // 10^6 samples
  REQUIRE(short_run.ok());
  REQUIRE(long_run.ok());
  const SimRecording metrics_only{.samples = false};
  const long streamed = child_peak_kb(*long_run, metrics_only) - child_peak_kb(*short_run, metrics_only);
  // Recording every sample (what a trace needs) costs 44 bytes each: 9 · 10^5 more samples,
  // about 39 MB — the measurement sees it.
  const long recorded = child_peak_kb(*long_run, {}) - child_peak_kb(*short_run, {});
  INFO("peak growth from 10^5 to 10^6 samples: " << streamed << " kB streamed, " << recorded << " kB recorded");
  CHECK(streamed < 4096);
  CHECK(recorded > 30000);
}

TEST_CASE("sim: the plot's curves are decimated to min/max per column, the error axis on the last window") {
  // 8·10^6 samples: a start-up error of 100 um for the first 1000 samples, then ±0.01 um, one
  // sample of 5 um at k = 6·10^6 — in the last window, so the axis must include it.
  const std::int64_t n = 8'000'000;
  const double T = 1.0 / 4000;
  const WindowSpec steady{1500, 2000, "last 500 s"};
  PlotDecimator d(n, T, steady);
  for (std::int64_t k = 0; k < n; ++k) {
    magctl::sim::LoopSample<double> x;
    x.t = double(k) * T;
    x.r = 20 * std::sin(2 * std::numbers::pi * 50 * x.t);
    const double e = k < 1000 ? 100.0 : k == 6'000'000 ? 5.0 : (k % 2 == 0 ? 0.01 : -0.01);
    x.y_true = x.r - e;
    d(x);
  }
  for (auto curve : {PlotDecimator::reference, PlotDecimator::output, PlotDecimator::error}) {
    const std::string pts = d.points(curve);
    const auto lines = std::count(pts.begin(), pts.end(), '\n');
    CHECK(lines <= 2 * PlotDecimator::max_columns);
    CHECK(lines >= PlotDecimator::max_columns);
  }
  const std::string err = d.points(PlotDecimator::error);
  CHECK(err.find(",100\n") != std::string::npos);  // the start-up peak is drawn …
  CHECK(err.find("1500,5\n") != std::string::npos);  // … and so is the one-sample spike
  const auto range = d.error_range();
  REQUIRE(range);
  // The axis: the last window's -0.01 … 5 with 5 % room, not the start-up's 100.
  CHECK(range->first == Approx(-0.01 - 0.05 * 5.01));
  CHECK(range->second == Approx(5 + 0.05 * 5.01));
  const std::string script = plot_script("d.csv", "o.png", "it's", d);
  CHECK(script.find("set yrange [") != std::string::npos);
  CHECK(script.find("'it''s'") != std::string::npos);  // quotes in a title stay inside the string
}

namespace {

/// A 0.05 s open-loop run u = 0.5 r(k + 3) on the preset plant, the reference given.
std::string stepped_scenario(const std::string& reference) {
  return R"({"name": "steps", "sample_rate_hz": 4000, "duration_s": 0.05, "plant": {"type": "preset"},
    "reference": )" + reference + R"(, "preview_samples": 3, "controller": {"type": "none", "gain": 0.5},
    "metrics": [{"from_s": 0, "to_s": 0.01}, {"from_s": 0.01, "to_s": 0.02}, {"from_s": 0}]})";
}

}  // namespace

TEST_CASE("sim: amplitude_steps change the amplitude from the step's sample on, phase-continuous; the preview meets them early") {
  // k_j = ⌈time_j fs − 1/4⌉: 0.01 s → 40, 0.02001 s (80.04 samples) → 80, 0.03 s → 120.
  const double fs = 4000, offset = 10, f = 50;
  const auto amplitude = [](long k) { return k < 40 ? 20.0 : k < 80 ? 5.0 : k < 120 ? 0.0 : 12.0; };
  const auto s = parse_scenario(stepped_scenario(R"({"type": "sine", "amplitude_um": 20, "frequency_hz": 50, "offset_um": 10,
      "amplitude_steps": [{"time_s": 0.01, "amplitude_um": 5}, {"time_s": 0.02001, "amplitude_um": 0},
                          {"time_s": 0.03, "amplitude_um": 12}]})"));
  REQUIRE(s.ok());
  auto r = simulate(*s);
  REQUIRE(r.ok());
  REQUIRE(r->r.size() == 200);
  const auto expected = [&](long k) { return offset + amplitude(k) * std::sin(2 * std::numbers::pi * f * double(k) / fs); };
  for (long k = 0; k < 200; ++k) {
    INFO("k = " << k);
    CHECK(r->r[std::size_t(k)] == Approx(expected(k)).margin(1e-9));
    // The controller is given r(k + 3): its command meets each step three samples before r does.
    if (k + 3 < 200) CHECK(r->u_command[std::size_t(k)] == Approx(0.5 * expected(k + 3)).margin(1e-9));
  }
  // The percentages are of the amplitude in force: 20 µm, then 5 µm; the whole run's largest, 20.
  REQUIRE(r->windows.size() == 3);
  CHECK(r->windows[0].metrics.rms_percent == Approx(100 * r->windows[0].metrics.rms_error / 20).epsilon(1e-12));
  CHECK(r->windows[1].metrics.rms_percent == Approx(100 * r->windows[1].metrics.rms_error / 5).epsilon(1e-12));
  CHECK(r->windows[2].metrics.rms_percent == Approx(100 * r->windows[2].metrics.rms_error / 20).epsilon(1e-12));

  // A sum of tones is scaled as a whole: r = c + s(k) (a1 sin(2π f1 kT) + a2 sin(2π f2 kT + φ2)).
  const auto t = parse_scenario(stepped_scenario(R"({"type": "two_sine", "a1_um": 2, "f1_hz": 40, "a2_um": 1, "f2_hz": 120,
      "phase2_rad": 0.5, "offset_um": -3, "amplitude_steps": [{"time_s": 0.01, "scale": 0.5}, {"time_s": 0.03, "scale": 3}]})"));
  REQUIRE(t.ok());
  auto rt = simulate(*t);
  REQUIRE(rt.ok());
  for (long k = 0; k < 200; ++k) {
    const double kt = double(k) / fs, scale = k < 40 ? 1.0 : k < 120 ? 0.5 : 3.0;
    const double want = -3 + scale * (2 * std::sin(2 * std::numbers::pi * 40 * kt) +
                                      std::sin(2 * std::numbers::pi * 120 * kt + 0.5));
    INFO("k = " << k);
    CHECK(rt->r[std::size_t(k)] == Approx(want).margin(1e-9));
  }
  CHECK(rt->windows[1].metrics.rms_percent == Approx(100 * rt->windows[1].metrics.rms_error / (0.5 * 3)).epsilon(1e-12));
  CHECK(rt->windows[2].metrics.rms_percent == Approx(100 * rt->windows[2].metrics.rms_error / (3 * 3)).epsilon(1e-12));

  // Square and triangle: the waveform of unit amplitude (sim/reference.hpp, run here on its own)
  // times the amplitude in force.
  for (const std::string type : {"square", "triangle"}) {
    INFO(type);
    const auto q = parse_scenario(stepped_scenario(R"({"type": ")" + type + R"(", "amplitude_um": 20, "frequency_hz": 50,
        "phase_rad": 0.3, "offset_um": 10, "amplitude_steps": [{"time_s": 0.01, "amplitude_um": 5}, {"time_s": 0.02001, "amplitude_um": 0},
                          {"time_s": 0.03, "amplitude_um": 12}]})"));
    REQUIRE(q.ok());
    auto rq = simulate(*q);
    REQUIRE(rq.ok());
    auto unit_square = magctl::sim::Square<double>::make({.amplitude = 1, .frequency_hz = f, .sample_time = 1 / fs, .phase_rad = 0.3}).value();
    auto unit_triangle = magctl::sim::Triangle<double>::make({.amplitude = 1, .frequency_hz = f, .sample_time = 1 / fs, .phase_rad = 0.3}).value();
    for (long k = 0; k < 200; ++k) {
      const double w = type == "square" ? unit_square.step() : unit_triangle.step();
      INFO("k = " << k);
      CHECK(rq->r[std::size_t(k)] == Approx(offset + amplitude(k) * w).margin(1e-9));
    }
  }
  // A step whose amplitude the reference itself refuses is named by its pointer.
  const auto big = parse_scenario(stepped_scenario(R"({"type": "sine", "amplitude_um": 1, "frequency_hz": 50,
      "amplitude_steps": [{"time_s": 0.01, "amplitude_um": 1e300}]})"));
  REQUIRE(big.ok());
  const auto rb = simulate(*big);
  REQUIRE_FALSE(rb.ok());
  CHECK(std::string(rb.error().message.view()).find("/reference/amplitude_steps/0: /reference: Sine: amplitude") != std::string::npos);
}

TEST_CASE("sim: sliding_sector with plant = model leaves only the start-up error, which the loop's delay sets") {
  // The faithful preset: y_true(k) = 0 for k ≤ 3 (nk = 3 plus the runner's tick), so e(k) = r(k)
  // there, the largest r(3) = 20 sin(2π · 3/80). The preview h + 1 = 4 aims every command at
  // the sample it reaches; the observer starts where the plant does, so x̂ = x, and on the
  // nominal error system V falls by γ x̃ᵀQx̃ per sample: after the start only rounding is left.
  const auto s = parse_scenario(R"({"name": "sector", "sample_rate_hz": 4000, "duration_s": 1, "plant": {"type": "preset"},
    "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50}, "saturation_v": 4,
    "controller": {"type": "sliding_sector"}, "metrics": [{"from_s": 0, "to_s": 0.1}, {"from_s": 0.5}]})");
  REQUIRE(s.ok());
  auto r = simulate(*s, {.samples = false});
  REQUIRE(r.ok());
  CHECK(r->preview == 4);
  CHECK(r->windows[0].metrics.max_error == Approx(20 * std::sin(2 * std::numbers::pi * 3 / 80)).epsilon(1e-9));
  CHECK(r->windows[1].metrics.max_error <= 1e-9);
  CHECK_FALSE(r->summary.diverged);
}

TEST_CASE("sim: mrac's delay counts the loop, its preview is that delay, and on the thesis's model it tracks to its dead zone") {
  const auto scenario = [](const std::string& plant, int delay, const std::string& rest) {
    return R"({"name": "mrac", "sample_rate_hz": 4000, "duration_s": 2, "plant": )" + plant +
           R"(, "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50}, "delay_samples": )" +
           std::to_string(delay) + rest + R"(, "controller": {"type": "mrac"}, "metrics": [{"from_s": 1.5}]})";
  };
  // The loop of tests/control/mrac_test.cpp: the delay-free model (D ≠ 0) read as y(k + 1),
  // d = 1; the header's bound 3 (d = 1, one-step model, no noise, unclipped): |r − y| ≤ δ = 0.05 µm
  // once the updates have stopped.
  const auto nominal = parse_scenario(scenario(R"({"type": "preset", "realisation": "delay_free"})", 0, R"(, "saturation_v": 4)"));
  REQUIRE(nominal.ok());
  auto r = simulate(*nominal, {.samples = false});
  REQUIRE(r.ok());
  CHECK(r->preview == 1);
  CHECK(r->windows[0].metrics.max_error <= 0.05);
  CHECK(r->summary.saturated == 0);
  // d = delay_samples + 1 + the plant's relative degree: 1 + 1 + 3 with the faithful preset
  // (nk = 3), 1 + 1 on the Jiles–Atherton plant (its step holds u for one period).
  for (const auto& [plant, delay, d] : {std::tuple{std::string(R"({"type": "preset"})"), 1, 5},
                                        std::tuple{std::string(R"({"type": "jiles_atherton"})"), 1, 2},
                                        std::tuple{std::string(R"({"type": "preset"})"), 4, 8}}) {
    INFO(plant << " delay " << delay);
    auto sc = parse_scenario(scenario(plant, delay, R"(, "saturation_v": 4)"));
    REQUIRE(sc.ok());
    sc->duration_s = 0.01;
    sc->samples = 40;
    sc->windows = {WindowSpec{0, std::numeric_limits<double>::infinity(), "whole run"}};
    auto run = simulate(*sc, {.samples = false});
    REQUIRE(run.ok());
    CHECK(run->preview == d);
  }
  const auto refused = [&](const std::string& text, const std::string& fragment) {
    auto sc = parse_scenario(text);
    REQUIRE(sc.ok());
    const auto run = simulate(*sc, {.samples = false});
    REQUIRE_FALSE(run.ok());
    CHECK(std::string(run.error().message.view()).find(fragment) != std::string::npos);
  };
  refused(scenario(R"({"type": "preset"})", 5, R"(, "saturation_v": 4)"),
          "/controller/delay: the loop's dead time is 9 samples, more than the MRAC's 8");
  refused(scenario(R"({"type": "preset"})", 0, ""), "/saturation_v: the mrac controller needs a finite command limit");
}

TEST_CASE("sim: the sliding_sector and mrac runs, and a reference with amplitude_steps, allocate nothing per sample") {
  for (const std::string controller : {R"({"type": "sliding_sector"})", R"({"type": "mrac", "delay": 3})"}) {
    INFO(controller);
    auto s = parse_scenario(R"({"name": "heap", "duration_s": 0.25, "plant": {"type": "jiles_atherton", "thermal": {}},
      "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50, "offset_um": 10,
                    "amplitude_steps": [{"time_s": 0.1, "amplitude_um": 10}]},
      "noise": {"std_um": 0.02}, "quantisation": true, "delay_samples": 1, "saturation_v": 4, "controller": )" +
                            controller + "}");
    REQUIRE(s.ok());
    auto plant = build_plant(*s);
    REQUIRE(plant.ok());
    auto ref = build_reference(*s);
    REQUIRE(ref.ok());
    auto ctl = build_controller(*s, plant->model, s->saturation_v);
    REQUIRE(ctl.ok());
    auto options = loop_options(*s, auto_preview(*s, *ctl));
    REQUIRE(options.ok());
    double sum = 0;
    auto sink = [&sum](const magctl::sim::LoopSample<double>& x) noexcept { sum += x.y_true; };
    long allocations = -1;
    magctl::Result<magctl::sim::LoopSummary<double>> summary =
        magctl::make_error(magctl::ErrorCode::invalid_argument, "not run");
    {
      magctl::test::CountingNew guard;
      summary = std::visit([&](auto& c) { return magctl::sim::run_closed_loop(plant->plant, c, *ref, *options, sink); },
                           ctl->controller);
      allocations = guard.count();
    }
    REQUIRE(summary.ok());
    CHECK(summary->samples_run == s->samples);
    CHECK(std::isfinite(sum));
    CHECK(allocations == 0);
  }
}
