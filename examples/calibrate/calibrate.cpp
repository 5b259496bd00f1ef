// magctl-calibrate: calibrates the Jiles–Atherton Terfenol-D preset (sim/presets/terfenol.hpp)
// against the thesis's measurements with NLopt (BOBYQA, bounded), then prints the preset's
// calibrated lines and a table of targets beside the model's values.
//
//   magctl-calibrate            calibrate, starting from the committed preset
//   magctl-calibrate --check    only measure the committed preset (no optimisation)
//   magctl-calibrate --data DIR measure the committed preset and write the plot data of
//                               docs/plants.md to DIR (scripts/plant-plots.sh draws them)
//
// Calibrated: pinning k, field per volt g_v, reversibility c, coil time constant τ. The other
// parameters stay as the preset has them (docs/plants.md says where each comes from).
// Objective: 100·[((gain − 11.1)/0.111)² + ((phase + 15°)/0.5°)²] + ((W − 100 µm)/100 µm)²
//            + ((H_w − 130 Oe)/130 Oe)²,
// i.e. gain and phase at 50 Hz, 3 V are held to about 1 % and 0.5°, while the ±11 V sweep's
// loop width W is pushed toward the thesis's ≈ 100 µm and the loop's field width at the rest
// displacement H_w toward the published ≈ 130 Oe, as far as they allow. The two pull k apart
// (W grows with k, and H_w with it), so they are weighed equally. BOBYQA is run from three
// starts (the committed preset and two fixed points) and the best result kept: the cost has
// a second valley at large k and c.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include <nlopt.h>

#include "magctl/sim/presets/terfenol.hpp"
#include "measure.hpp"

namespace {

using magctl::tools::Actuator;
using Params = magctl::sim::JilesAthertonParams<double>;

constexpr double sample_time = 1.0 / 4000.0;
constexpr double target_gain = 11.1;     // µm/V, 50 Hz, 3 V (thesis model at 4 kHz)
constexpr double target_phase = -15.0;   // deg
constexpr double target_width = 100.0;   // µm, ±11 V sweep (thesis, possibly with thermal drift)
constexpr double target_field_width = 130.0;  // Oe, the loop at the rest displacement (published)
constexpr double sweep_hold = 0.05;      // s per 1 V level (quasi-static: coil and mechanics settle in ms)

struct Knobs {
  const char* name;
  double lower, upper;
};
constexpr std::array<Knobs, 4> knobs{{{"pinning", 3000, 20000},
                                      {"field_per_volt", 5000, 15000},
                                      {"reversibility", 0.02, 0.6},
                                      {"coil_time_constant", 0, 2e-3}}};

Params with(Params p, const double* x) {
  p.pinning = x[0];
  p.field_per_volt = x[1];
  p.reversibility = x[2];
  p.coil_time_constant = x[3];
  return p;
}

struct Measured {
  magctl::tools::SineResponse s1, s2, s3, s100_2, s100_3;
  double width = 0, width_working = 0, rest_width_oe = 0;
};

Measured measure(const Params& p, bool full) {
  auto made = Actuator::make(p);
  if (!made.ok()) return {};
  const Actuator plant = made.value();
  Measured m;
  m.s3 = magctl::tools::sine_response(plant, 3.0, 50.0);
  const auto sweep = magctl::tools::dc_sweep(plant, 11.0, 1.0, sweep_hold);
  m.width = magctl::tools::loop_width(sweep);
  const auto fine = magctl::tools::dc_sweep(plant, 11.0, 0.1, 0.01);
  m.rest_width_oe =
      magctl::tools::rest_width_volts(fine) * p.field_per_volt / magctl::tools::ampere_per_metre_per_oersted;
  if (full) {
    m.s1 = magctl::tools::sine_response(plant, 1.0, 50.0);
    m.s2 = magctl::tools::sine_response(plant, 2.0, 50.0);
    m.s100_2 = magctl::tools::sine_response(plant, 2.0, 100.0);
    m.s100_3 = magctl::tools::sine_response(plant, 3.0, 100.0);
    m.width_working = magctl::tools::loop_width(sweep, -4.0);
  }
  return m;
}

double cost(const Measured& m) {
  const double g = (m.s3.gain - target_gain) / (0.01 * target_gain);
  const double ph = (m.s3.phase_deg - target_phase) / 0.5;
  const double w = (m.width - target_width) / target_width;
  const double hw = (m.rest_width_oe - target_field_width) / target_field_width;
  if (!std::isfinite(hw)) return 1e12;
  return 100.0 * (g * g + ph * ph) + w * w + hw * hw;
}

struct Context {
  Params base;
  int evaluations = 0;
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  (void)n;
  (void)grad;
  auto* ctx = static_cast<Context*>(data);
  ++ctx->evaluations;
  const Params p = with(ctx->base, x);
  if (!Actuator::make(p).ok()) return 1e12;
  return cost(measure(p, false));
}

void report(const Params& p) {
  const Measured m = measure(p, true);
  std::printf("// calibrated (magctl-calibrate):\n");
  std::printf("  p.pinning = S(%.6g);\n", p.pinning);
  std::printf("  p.reversibility = S(%.6g);\n", p.reversibility);
  std::printf("  p.field_per_volt = S(%.6g);\n", p.field_per_volt);
  std::printf("  p.coil_time_constant = S(%.6g);\n\n", p.coil_time_constant);
  std::printf("| target | thesis | tolerance | model |\n|---|---|---|---|\n");
  std::printf("| gain, 50 Hz, 3 V [µm/V] | 11.1 | ±3 %% | %.3f |\n", m.s3.gain);
  std::printf("| phase, 50 Hz, 3 V [deg] | −15 | ±3° | %.2f |\n", m.s3.phase_deg);
  std::printf("| loop width, ±11 V sweep, 1 V steps [µm] | ≈ 100 (may include thermal drift) | tens of µm: ≥ 20 | %.1f |\n",
              m.width);
  std::printf("| loop width over −4..+11 V of that sweep [µm] | — | — | %.1f |\n", m.width_working);
  std::printf("| field width of the loop at y = 0 [Oe] | ≈ 130 (published) | sanity: 65–260 | %.0f |\n",
              m.rest_width_oe);
  std::printf("| amplitude, 50 Hz, 1 / 2 / 3 V [µm] | grows faster than linearly | ratios > 2, > 1.5 | %.2f / %.2f / %.2f |\n",
              m.s1.amplitude, m.s2.amplitude, m.s3.amplitude);
  std::printf("| gain, 50 Hz, 1 / 2 / 3 V [µm/V] | — | — | %.2f / %.2f / %.2f |\n", m.s1.gain, m.s2.gain, m.s3.gain);
  std::printf("| amplitude, 100 Hz, 2 V / 3 V [µm] | ≈ 25 / ≈ 150 (qualitative) | — | %.1f / %.1f |\n",
              m.s100_2.amplitude, m.s100_3.amplitude);
  std::printf("\nthe model explains %.0f %% of the thesis's %.0f µm loop\n", 100.0 * m.width / target_width, target_width);
}

/// The plot data: sweep.csv (u, y down, y up: ±11 V in 1 V steps), sweep_fine.csv (u, H, M,
/// y, branch: 0.1 V steps), sine50.csv (amplitude, u, y over the last period at 50 Hz).
bool write_data(const Params& p, const std::string& dir) {
  const Actuator plant = Actuator::make(p).value();
  const auto open = [&](const char* name) { return std::fopen((dir + "/" + name).c_str(), "w"); };
  std::FILE* f = open("sweep.csv");
  if (f == nullptr) return false;
  const auto sweep = magctl::tools::dc_sweep(plant, 11.0, 1.0, sweep_hold);
  std::fprintf(f, "u_V,y_down_um,y_up_um\n");
  for (std::size_t i = 0; i < sweep.u.size(); ++i) std::fprintf(f, "%g,%.6g,%.6g\n", sweep.u[i], sweep.down[i], sweep.up[i]);
  std::fclose(f);

  f = open("sweep_fine.csv");
  if (f == nullptr) return false;
  std::fprintf(f, "u_V,H_kA_per_m,M_kA_per_m,y_um\n");
  Actuator a = plant;
  const auto level = [&](double u) {
    for (int i = 0; i < 40; ++i) a.step(u);
    std::fprintf(f, "%g,%.6g,%.6g,%.6g\n", u, a.field() / 1e3, a.magnetisation() / 1e3, a.output());
  };
  for (int i = 0; i <= 110; ++i) level(0.1 * i);
  for (int i = 110; i >= -110; --i) level(0.1 * i);
  for (int i = -110; i <= 110; ++i) level(0.1 * i);
  std::fclose(f);

  f = open("sine50.csv");
  if (f == nullptr) return false;
  std::fprintf(f, "amplitude_V,u_V,y_um\n");
  for (const double amp : {1.0, 2.0, 3.0}) {
    Actuator b = plant;
    for (int k = 0; k <= 6 * 80; ++k) {  // the last period and its closing sample
      const double u = amp * std::sin(2 * 3.141592653589793 * (k % 80) / 80.0);
      const double y = b.step(u);
      if (k >= 5 * 80) std::fprintf(f, "%g,%.6g,%.6g\n", amp, u, y);
    }
    std::fprintf(f, "\n\n");
  }
  std::fclose(f);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const bool data = argc == 3 && std::string_view(argv[1]) == "--data";
  const bool check = data || (argc == 2 && std::string_view(argv[1]) == "--check");
  if (!(argc == 1 || check)) {
    std::fprintf(stderr, "usage: magctl-calibrate [--check | --data DIR]\n");
    return 2;
  }
  Context ctx{magctl::sim::terfenol_actuator(sample_time)};
  if (data) {
    if (!write_data(ctx.base, argv[2])) {
      std::fprintf(stderr, "magctl-calibrate: cannot write to %s\n", argv[2]);
      return 1;
    }
    return 0;
  }
  if (!check) {
    std::array<double, 4> lo{}, hi{}, step{};
    for (std::size_t i = 0; i < knobs.size(); ++i) {
      lo[i] = knobs[i].lower;
      hi[i] = knobs[i].upper;
      step[i] = 0.1 * (hi[i] - lo[i]);
    }
    const std::array<std::array<double, 4>, 3> starts{{
        {ctx.base.pinning, ctx.base.field_per_volt, ctx.base.reversibility, ctx.base.coil_time_constant},
        {5000, 8000, 0.2, 0},
        {12000, 9000, 0.4, 0},
    }};
    std::array<double, 4> best{};
    double best_cost = HUGE_VAL;
    for (const auto& start : starts) {
      std::array<double, 4> x = start;
      for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::clamp(x[i], lo[i], hi[i]);
      nlopt_opt opt = nlopt_create(NLOPT_LN_BOBYQA, 4);
      nlopt_set_lower_bounds(opt, lo.data());
      nlopt_set_upper_bounds(opt, hi.data());
      nlopt_set_initial_step(opt, step.data());
      nlopt_set_min_objective(opt, objective, &ctx);
      nlopt_set_maxeval(opt, 500);
      nlopt_set_xtol_rel(opt, 1e-6);
      double f = 0;
      const int before = ctx.evaluations;
      const nlopt_result res = nlopt_optimize(opt, x.data(), &f);
      nlopt_destroy(opt);
      std::printf("BOBYQA from k = %g, g_v = %g, c = %g, tau = %g: %d evaluations, cost %.4g (NLopt code %d)\n",
                  start[0], start[1], start[2], start[3], ctx.evaluations - before, f, static_cast<int>(res));
      if (res > 0 && f < best_cost) {
        best_cost = f;
        best = x;
      }
    }
    if (!(best_cost < HUGE_VAL)) {
      std::fprintf(stderr, "magctl-calibrate: NLopt failed from every start\n");
      return 1;
    }
    std::printf("\n");
    ctx.base = with(ctx.base, best.data());
  }
  report(ctx.base);
  return 0;
}
