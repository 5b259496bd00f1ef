// The identification walkthrough (docs/identification.md; the README's demo for now).
//
// Generates data at 4 kHz from the two models of Mou (2002), chapter III, read as its errata
// (docs/identification.md) say they must be read, and identifies them back with every model type magctl has:
//   (i)  the SAS PROC ARIMA transfer function, discrete time, num/den swapped back, 3-sample
//        dead time kept (errata 1, 2, 9), with AR(1) noise and the intercept:
//          y(t) = 0.901033 + B(q)/F(q) u(t−3) + 1/(1 − 0.6 q⁻¹) e(t)
//          B = 7.56088 − 7.5816 q⁻¹ + 0.2708 q⁻², F = 1 − 1.2872 q⁻¹ + 0.29768 q⁻²
//  (ii)  the time-delay (FIR) model of eq. 3.8: y(t) = 2.88980 u(t) + 6.156454 u(t−4) + e(t)
// driven by the thesis's two-sine input (eq. 3.7) u = 2 sin(2π·40t) + sin(2π·60t + π/3) V.
// The noise levels, the AR coefficient 0.6 and the dither are this walkthrough's choices
// (the thesis reports none of them). Deterministic: fixed seed, own Gaussian generator.
//
// Usage: magctl-walkthrough [OUTPUT_DIR]   (where the CSV files go; default: the current directory)
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include "magctl/ident/arx.hpp"
#include "magctl/ident/pem.hpp"
#include "magctl/ident/poly_model.hpp"
#include "magctl/ident/predict.hpp"
#include "magctl/ident/quality.hpp"
#include "magctl/model/polynomial.hpp"
#include "magctl/model/transfer_function.hpp"

namespace {

using magctl::Polynomial;
using magctl::ident::ModelKind;
using magctl::ident::PolyModel;
using Signal = std::vector<double>;
using Poly = Polynomial<double>;

constexpr double fs = 4000.0;        // Hz (thesis: 4 kHz loop; the data's rate is unstated, erratum 10)
constexpr std::size_t n = 16000;     // 4 s: 80 periods of the two-sine input (period 50 ms)
constexpr std::uint64_t seed = 2002;
constexpr double dither_std = 0.2;   // V, white Gaussian, added to the two sines in part 2
constexpr double noise_std = 0.3;    // µm, std of e(t) driving the AR(1) noise of model (i)
constexpr double ar_noise = 0.6;     // D(q) = 1 − 0.6 q⁻¹
constexpr double fir_noise_std = 0.2;  // µm, white, model (ii)
constexpr double intercept = 0.901033;

/// Standard normal numbers from mt19937_64 (whose output the standard fixes) by Box–Muller,
/// so the data are the same with every standard library.
class Gauss {
 public:
  explicit Gauss(std::uint64_t s) : g_(s) {}
  double operator()() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double u1 = (double(g_() >> 11) + 0.5) * 0x1p-53;  // (0, 1)
    const double u2 = double(g_() >> 11) * 0x1p-53;          // [0, 1)
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * std::numbers::pi * u2);
    have_spare_ = true;
    return r * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 g_;
  double spare_ = 0.0;
  bool have_spare_ = false;
};

Signal two_sine_input(Gauss* dither) {
  Signal u(n);
  for (std::size_t t = 0; t < n; ++t) {
    const double time = double(t) / fs;
    u[t] = 2.0 * std::sin(2.0 * std::numbers::pi * 40.0 * time) +
           1.0 * std::sin(2.0 * std::numbers::pi * 60.0 * time + std::numbers::pi / 3.0);
    if (dither) u[t] += dither_std * (*dither)();
  }
  return u;
}

Poly poly(std::initializer_list<double> c) { return Poly::make(c).value(); }

/// Model (i) as a PolyModel (kind bj: B/F input path, 1/D noise, intercept).
PolyModel<double> thesis_tf_model() {
  PolyModel<double> m;
  m.kind = ModelKind::bj;
  m.b = poly({7.56088, -7.5816, 0.2708});
  m.f = poly({1.0, -1.2872, 0.29768});
  m.d = poly({1.0, -ar_noise});
  m.nk = 3;
  m.intercept = intercept;
  return m;
}

/// Model (ii): eq. 3.8 as a FIR PolyModel.
PolyModel<double> thesis_fir_model() {
  PolyModel<double> m;
  m.kind = ModelKind::fir;
  m.b = poly({2.88980, 0.0, 0.0, 0.0, 6.156454});
  m.nk = 0;
  return m;
}

/// y = intercept + B/F u(t−3) + 1/(1 − φq⁻¹) e, from rest, by the library's TransferFunction
/// for the input path and the AR(1) recursion written out for the noise.
Signal simulate_tf(const Signal& u, Gauss& noise) {
  const auto m = thesis_tf_model();
  auto g = magctl::TransferFunction<double>::make(m.b, m.f, m.nk).value();
  Signal y(n);
  double v = 0.0;
  for (std::size_t t = 0; t < n; ++t) {
    v = ar_noise * v + noise_std * noise();
    y[t] = intercept + g.step(u[t]) + v;
  }
  return y;
}

Signal simulate_fir(const Signal& u, Gauss& noise) {
  Signal y(n);
  for (std::size_t t = 0; t < n; ++t)
    y[t] = 2.88980 * u[t] + (t >= 4 ? 6.156454 * u[t - 4] : 0.0) + fir_noise_std * noise();
  return y;
}

bool write_csv(const std::filesystem::path& path, const Signal& u, const Signal& y) {
  std::FILE* f = std::fopen(path.string().c_str(), "w");
  if (!f) return false;
  std::fprintf(f, "t,u,y\n");
  for (std::size_t t = 0; t < u.size(); ++t) std::fprintf(f, "%.6f,%.17g,%.17g\n", double(t) / fs, u[t], y[t]);  // exact round trip
  return std::fclose(f) == 0;
}

void print_poly(const char* name, const Poly& p) {
  std::printf("%s = [", name);
  for (magctl::Index i = 0; i < p.size(); ++i) std::printf("%s%.5g", i ? " " : "", p[i]);
  std::printf("]");
}

/// Singular values of the column-normalised lag matrix [u(t) … u(t−lags+1)], largest first.
Eigen::VectorXd lag_singular_values(const Signal& u, int lags) {
  const auto rows = static_cast<Eigen::Index>(n) - lags + 1;
  Eigen::MatrixXd phi(rows, lags);
  for (int k = 0; k < lags; ++k)
    for (Eigen::Index r = 0; r < rows; ++r) phi(r, k) = u[static_cast<std::size_t>(r + lags - 1 - k)];
  for (int k = 0; k < lags; ++k) phi.col(k).normalize();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(phi);
  return svd.singularValues();
}

/// One row of the comparison table.
struct Row {
  std::string name;
  bool ok = false;
  std::string error;
  PolyModel<double> model;
  bool f_is_a = false;  // ARX/ARMAX: the input path is B/A, so A sits in the F columns
  double fit = NAN, pred = NAN, aic = NAN;
  bool white = false, indep = false;
  int white_out = 0, indep_out = 0;
  double r1 = NAN, r2 = NAN, max_ree = NAN, max_reu = NAN, bound_ee = NAN, bound_eu = NAN;
  std::string note;
};

/// A path as the user would type it: relative to the working directory when inside it.
std::string display(const std::filesystem::path& p) {
  std::error_code ec;
  const auto rel = std::filesystem::relative(p, ec);
  if (!ec && !rel.empty() && *rel.begin() != "..") return rel.string();
  return p.string();
}

Row refused(std::string name, std::string_view why) {
  Row r;
  r.name = std::move(name);
  r.error = std::string(why);
  return r;
}

Row assess(std::string name, const PolyModel<double>& m, const Signal& u, const Signal& y, bool intercept_estimated) {
  Row r;
  r.name = std::move(name);
  r.model = m;
  r.f_is_a = m.kind == ModelKind::arx || m.kind == ModelKind::armax;
  auto q = magctl::ident::assess<double>(m, u, y, intercept_estimated);
  if (!q.ok()) {
    r.error = std::string(q.error().what());
    return r;
  }
  r.ok = true;
  r.fit = q->fit_percent;
  r.pred = q->prediction_fit_percent;
  r.aic = q->criteria.aic;
  auto t = magctl::ident::residual_test<double>(m, u, y, 25);
  if (t.ok()) {
    r.white = t->whiteness_passed;
    r.indep = t->independence_passed;
    r.white_out = t->whiteness_outside;
    r.indep_out = t->independence_outside;
    r.r1 = t->autocorrelation[1];
    r.r2 = t->autocorrelation[2];
    r.max_ree = r.max_reu = 0.0;
    for (int tau = 1; tau <= t->max_lag; ++tau)
      r.max_ree = std::max(r.max_ree, std::abs(double(t->autocorrelation[static_cast<std::size_t>(tau)])));
    for (int tau = 0; tau <= t->max_lag; ++tau) r.max_reu = std::max(r.max_reu, std::abs(double(t->cross(tau))));
    r.bound_ee = t->whiteness_bound;
    r.bound_eu = t->independence_bound;
  }
  return r;
}

std::string coef(const Poly& p, magctl::Index i) {
  if (i >= p.size()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", p[i]);
  return buf;
}

void print_table(const std::vector<Row>& rows) {
  std::printf("| model | b0 | b1 | b2 | f1 (a1) | f2 (a2) | noise | offset | fit %% (sim) | fit %% (1-step) | AIC | white | indep |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& r : rows) {
    if (!r.ok) {
      std::printf("| %s | refused: %s |\n", r.name.c_str(), r.error.c_str());
      continue;
    }
    const auto& m = r.model;
    const Poly& f = r.f_is_a ? m.a : m.f;
    std::string noise;
    if (m.c.order() > 0) noise += (r.f_is_a ? "C/A, c1 " : "c1 ") + coef(m.c, 1);
    if (m.d.order() > 0) noise += std::string(noise.empty() ? "" : ", ") + "d1 " + coef(m.d, 1);
    if (noise.empty()) noise = r.f_is_a ? "1/A" : "white";
    std::string b0 = coef(m.b, 0), b1 = coef(m.b, 1), b2 = coef(m.b, 2);
    if (m.b.size() > 3) b2 += " (+" + std::to_string(m.b.size() - 3) + " more)";
    std::printf("| %s | %s | %s | %s | %s | %s | %s | %.4f | %.2f | %.2f | %.0f | %s (%d) | %s (%d) |\n",
                r.name.c_str(), b0.c_str(), b1.c_str(), b2.c_str(), f.size() > 1 ? coef(f, 1).c_str() : "-",
                f.size() > 2 ? coef(f, 2).c_str() : "-", noise.c_str(), r.f_is_a ? m.intercept / m.a.sum() : m.intercept,
                r.fit, r.pred, r.aic,
                r.white ? "pass" : "FAIL", r.white_out, r.indep ? "pass" : "FAIL", r.indep_out);
  }
}

}  // namespace

int main(int argc, char** argv) {
  namespace ident = magctl::ident;
  const std::filesystem::path out_dir = argc > 1 ? std::filesystem::path(argv[1]) : std::filesystem::path(".");

  std::printf("magctl identification walkthrough: Mou (2002), chapter III, read with the errata listed at the end\n");
  std::printf("%zu samples at %.0f Hz (%.0f s), seed %llu; input eq. 3.7: u = 2 sin(2 pi 40 t) + sin(2 pi 60 t + pi/3) V\n\n",
              n, fs, double(n) / fs, static_cast<unsigned long long>(seed));

  // ---- The thesis's transfer function, read as discrete time (errata 1, 2, 9) ------------------
  {
    const auto m = thesis_tf_model();
    auto g = magctl::TransferFunction<double>::make(m.b, m.f, m.nk).value();
    const auto p = g.poles();
    const auto z = g.zeros();
    std::printf("== Model (i): the SAS transfer function as a discrete-time model\n");
    std::printf("   y(t) = %.6g + B(q)/F(q) u(t-3) + 1/(1 - %.1f q^-1) e(t),  std e = %.2f um\n", intercept, ar_noise,
                noise_std);
    std::printf("   ");
    print_poly("B", m.b);
    std::printf("   ");
    print_poly("F", m.f);
    std::printf("   (erratum 2: the thesis prints them as den and num)\n");
    std::printf("   poles %.4f %.4f (stable; erratum 1: the thesis calls it unstable), zeros %.4f %.4f\n",
                p[0].real(), p[1].real(), z[0].real(), z[1].real());
    std::printf("   DC gain %.2f um/V; |G| at 40, 50, 60 Hz: %.2f, %.2f, %.2f um/V; dead time 3 samples kept (erratum 9)\n\n",
                g.dc_gain().value(), g.magnitude(40.0, fs).value(), g.magnitude(50.0, fs).value(), g.magnitude(60.0, fs).value());
  }

  // ---- Part 1: what two sines can identify --------------------------------------------------------
  Gauss noise_gen(seed);
  const Signal u_sines = two_sine_input(nullptr);
  const Signal y_fir_sines = simulate_fir(u_sines, noise_gen);
  std::printf("== Part 1: what the two-sine input can identify\n");
  {
    const Eigen::VectorXd sv = lag_singular_values(u_sines, 5);
    std::printf("   singular values of the normalised lag matrix [u(t) .. u(t-4)]:");
    for (Eigen::Index i = 0; i < sv.size(); ++i) std::printf(" %.3g", sv[i]);
    std::printf("\n   -> rank 4: two sines carry 4 numbers (an amplitude and a phase at 40 Hz and at 60 Hz), so\n"
                "      at most 4 dynamic parameters are identifiable; eq. 3.8's FIR has 5 taps (lags 0..4),\n"
                "      model (i) has 5 (b0 b1 b2 f1 f2).\n");
    auto fir5 = ident::fit_fir<double>(u_sines, y_fir_sines, 5, 0, false);
    std::printf("   model (ii), FIR nb = 5, two sines only: %s\n",
                fir5.ok() ? "accepted (unexpected)" : std::string(fir5.error().what()).c_str());
    auto fir4 = ident::fit_fir<double>(u_sines, y_fir_sines, 4, 0, false);
    if (fir4.ok()) {
      auto truth = magctl::TransferFunction<double>::make(thesis_fir_model().b, Poly{}, 0).value();
      auto est = magctl::TransferFunction<double>::make(fir4->model.b, Poly{}, 0).value();
      std::printf("   model (ii), FIR nb = 4 (lags 0..3), two sines only: accepted, condition %.3g\n",
                  fir4->condition_number);
      std::printf("      b = [%.3f %.3f %.3f %.3f]  vs the truth [2.8898 0 0 0 6.1565] at lags 0..4\n",
                  fir4->model.b[0], fir4->model.b[1], fir4->model.b[2], fir4->model.b[3]);
      std::printf("      yet G(40 Hz) = %.3f%+.3fj (truth %.3f%+.3fj), G(60 Hz) = %.3f%+.3fj (truth %.3f%+.3fj):\n"
                  "      the data fix the response at the two input frequencies and nothing else.\n",
                  est.frequency_response(40.0, fs)->real(), est.frequency_response(40.0, fs)->imag(),
                  truth.frequency_response(40.0, fs)->real(), truth.frequency_response(40.0, fs)->imag(),
                  est.frequency_response(60.0, fs)->real(), est.frequency_response(60.0, fs)->imag(),
                  truth.frequency_response(60.0, fs)->real(), truth.frequency_response(60.0, fs)->imag());
    } else {
      std::printf("   model (ii), FIR nb = 4: %s\n", fir4.error().what().data());
    }
  }
  {
    // The DT2823's D/A: 16 bits over +-10 V, 3276.8 counts per volt (the rig of the thesis, chapter II).
    Signal u_q(u_sines);
    for (double& v : u_q) v = std::round(v * 3276.8) / 3276.8;
    Gauss noise_q(seed + 2);
    const Signal y_q = simulate_fir(u_q, noise_q);
    auto fir5q = ident::fit_fir<double>(u_q, y_q, 5, 0, false);
    if (fir5q.ok()) {
      std::printf("   model (ii), FIR nb = 5, two sines quantised to the 16-bit D/A's steps (1/3276.8 V):\n"
                  "      accepted, condition %.3g: b = [%.4g %.4g %.4g %.4g %.4g], std. errors ~%.2g --\n"
                  "      quantisation makes the regressor technically full rank, not informative.\n"
                  "      magctl-identify warns above condition 1e4 (docs/tools.md).\n",
                  fir5q->condition_number, fir5q->model.b[0], fir5q->model.b[1], fir5q->model.b[2],
                  fir5q->model.b[3], fir5q->model.b[4], fir5q->std_errors[0]);
    } else {
      std::printf("   model (ii), FIR nb = 5, quantised two sines: %s\n", fir5q.error().what().data());
    }
  }
  std::printf("   The thesis's own fit (eq. 3.8) had 2 free taps (lags 0 and 4): identifiable from two sines.\n");
  std::printf("   Remedy used below: a white Gaussian dither of %.1f V std added to the two sines (peak stays < 4 V).\n\n",
              dither_std);

  // ---- Part 2: dithered input, both models ---------------------------------------------------------
  Gauss dither_gen(seed + 1);
  const Signal u = two_sine_input(&dither_gen);
  const Signal y_fir = simulate_fir(u, noise_gen);
  const Signal y = simulate_tf(u, noise_gen);

  std::printf("== Part 2: model (ii), eq. 3.8, dithered input: FIR nb = 5, nk = 0, with intercept\n");
  {
    auto fir = ident::fit_fir<double>(u, y_fir, 5, 0, true);
    if (fir.ok()) {
      std::printf("   | lag | truth | estimate | std. error |\n   |---|---|---|---|\n");
      const double truth[5] = {2.88980, 0, 0, 0, 6.156454};
      for (int k = 0; k < 5; ++k)
        std::printf("   | %d | %.5f | %.5f | %.5f |\n", k, truth[k], fir->theta[k], fir->std_errors[k]);
      std::printf("   | intercept | 0 | %.5f | %.5f |\n", fir->theta[5], fir->std_errors[5]);
      std::printf("   condition number %.3g; noise variance %.4f (truth %.4f)\n\n", fir->condition_number,
                  fir->noise_variance, fir_noise_std * fir_noise_std);
    } else {
      std::printf("   refused: %s\n\n", fir.error().what().data());
    }
  }

  std::printf("== Part 3: model (i), dithered input, identified with every model type (intercept estimated)\n");
  {
    auto sel = ident::select_arx_orders<double>(u, y, ident::ArxOrderGrid{1, 3, 1, 3, 0, 6, true});
    if (sel.ok())
      std::printf("   ARX order/delay selection by AIC over na 1..3, nb 1..3, nk 0..6 (%zu fits): na = %d, nb = %d, nk = %d\n",
                  sel->candidates.size(), sel->best.na, sel->best.nb, sel->best.nk);
  }
  std::vector<Row> rows;
  rows.push_back(assess("truth", thesis_tf_model(), u, y, true));
  {
    auto fir = ident::fit_fir<double>(u, y, 24, 3, true);
    if (fir.ok()) rows.push_back(assess("fir nb=24 nk=3", fir->model, u, y, true));
    else rows.push_back(refused("fir nb=24 nk=3", fir.error().what()));
  }
  {
    auto arx = ident::fit_arx<double>(u, y, {2, 3, 3, true});
    if (arx.ok()) rows.push_back(assess("arx 2,3,3", arx->model, u, y, true));
    else rows.push_back(refused("arx 2,3,3", arx.error().what()));
  }
  struct PemCase {
    const char* name;
    ident::PemOrders orders;
    std::vector<double> truth;  // θ in fit_pem's order [a, b, c, d, f, μ]; empty: no true value
  };
  const PemCase pem_cases[] = {
      {"armax 2,3,1,3", {.na = 2, .nb = 3, .nc = 1, .nd = 0, .nf = 0, .nk = 3, .diff = 0, .intercept = true}, {}},
      {"oe 3,2,3", {.na = 0, .nb = 3, .nc = 0, .nd = 0, .nf = 2, .nk = 3, .diff = 0, .intercept = true},
       {7.56088, -7.5816, 0.2708, -1.2872, 0.29768, intercept}},
      {"bj 3,0,1,2,3", {.na = 0, .nb = 3, .nc = 0, .nd = 1, .nf = 2, .nk = 3, .diff = 0, .intercept = true},
       {7.56088, -7.5816, 0.2708, -ar_noise, -1.2872, 0.29768, intercept}},
  };
  for (const auto& c : pem_cases) {
    auto fit = ident::fit_pem<double>(u, y, c.orders);
    if (fit.ok()) {
      rows.push_back(assess(c.name, fit->model, u, y, true));
      char note[128];
      std::snprintf(note, sizeof note, "%d iterations, %s", fit->iterations, std::string(fit->stop_reason).c_str());
      rows.back().note = note;
      if (c.truth.size() == static_cast<std::size_t>(fit->theta.size())) {
        double worst = 0.0;
        for (std::size_t i = 0; i < c.truth.size(); ++i) {
          const auto k = static_cast<Eigen::Index>(i);
          worst = std::max(worst, std::abs(fit->theta[k] - c.truth[i]) / fit->std_errors[k]);
        }
        std::snprintf(note, sizeof note, "; every parameter within %.1f standard errors of the truth", worst);
        rows.back().note += note;
      }
    } else {
      rows.push_back(refused(c.name, fit.error().what()));
    }
  }
  print_table(rows);
  std::printf("\n   offset: the constant part of y, intercept/A(1) for arx/armax (whose intercept enters A(q) y),\n"
              "   the intercept itself for the others. white/indep: residual whiteness and input-independence\n"
              "   tests at 99 %% (lags 1..25 / 0..25; in parentheses the lags outside the bound, 2 allowed).\n"
              "   fit %% (sim) is the model driven by u alone; fit %% (1-step) also uses past outputs, so it\n"
              "   gains what the noise model can predict (the AR(1) part here); for fir and oe they coincide.\n");
  for (const auto& r : rows)
    if (!r.note.empty()) std::printf("   %s: %s\n", r.name.c_str(), r.note.c_str());

  std::printf("\n== Residual tests in detail (prediction errors e of each model; 99 %% bounds)\n");
  std::printf("| model | r_ee(1) | r_ee(2) | max r_ee, lags 1..25 | bound | max r_eu, lags 0..25 | bound |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const auto& r : rows)
    if (r.ok)
      std::printf("| %s | %.4f | %.4f | %.4f | %.4f | %.4f | %.4f |\n", r.name.c_str(), r.r1, r.r2, r.max_ree,
                  r.bound_ee, r.max_reu, r.bound_eu);
  std::printf("   ARX leaves correlated residuals that also correlate with u (its dynamics absorbed the noise);\n"
              "   OE's residuals are the coloured noise itself (r_ee(1) ~ 0.6, the AR(1) coefficient) but are\n"
              "   independent of u; BJ whitens them. A model is adequate when both columns stay inside.\n");

  std::printf("\n== Errata that matter here\n"
              "   1  PROC ARIMA models are discrete time (backshift operator): the poles 0.985 and 0.302 lie\n"
              "      inside the unit circle. The thesis's \"eigenvalues > 0, unstable\" reads the model as continuous.\n"
              "   2  num and den are swapped in the thesis: F (the poles) = [1 -1.2872 0.29768], B = [7.56088 -7.5816 0.2708].\n"
              "   8  Octave's arx(..., 'nk', k) regresses on u(t-k-1): its k is magctl's nk - 1. Where the input does not\n"
              "      excite the orders (one sine; two sines and 5 taps) Octave returns coefficients ~1e9 silently;\n"
              "      magctl refuses a singular regressor and magctl-identify warns above condition 1e4.\n"
              "   9  The 3-sample dead time (SAS '3$') is kept as nk = 3. Eq. 3.10 puts the lag-3 gain at lag 0\n"
              "      (D = 7.56, direct feedthrough); a faithful realisation has D = 0 and three delay states.\n"
              "  10  The data's sample rate is not stated; this walkthrough assumes the control loop's 4 kHz.\n");

  // ---- Files and the tool -------------------------------------------------------------------------
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  const auto data_csv = out_dir / "data.csv";
  const auto fir_csv = out_dir / "fir.csv";
  const auto sines_csv = out_dir / "two_sine.csv";
  const bool written = !ec && write_csv(data_csv, u, y) && write_csv(fir_csv, u, y_fir) &&
                       write_csv(sines_csv, u_sines, y_fir_sines);
  std::printf("\n== Data written for magctl-identify\n");
  if (!written) {
    std::printf("   could not write CSV files to %s\n", out_dir.string().c_str());
    return 1;
  }
  const auto tool = std::filesystem::path(argc > 0 ? argv[0] : "").parent_path() / "magctl-identify";
  std::printf("   %s      model (i), dithered input (columns t, u, y)\n", display(data_csv).c_str());
  std::printf("   %s       model (ii), dithered input\n", display(fir_csv).c_str());
  std::printf("   %s  model (ii), two sines only (FIR nb = 5 is refused on it)\n", display(sines_csv).c_str());
  std::printf("   try: %s --data %s --model bj --nb 3 --nc 0 --nd 1 --nf 2 --nk 3 --intercept\n",
              display(tool).c_str(), display(data_csv).c_str());
  return 0;
}
