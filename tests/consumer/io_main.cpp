// Uses the opt-in targets the way a downstream project would: magctl::io reads an output-error
// model from JSON, magctl::nlopt fits the same structure to data simulated from it. Exits 0
// when the fit recovers the file's coefficients.
#include <cmath>
#include <cstdint>
#include <vector>

#include <magctl/ident/pem.hpp>
#include <magctl/ident/predict.hpp>
#include <magctl/io/model_json.hpp>

int main() {
  // y(t) = 0.5 / (1 - 0.8 q^-1) u(t-1): gain 2.5, one pole at 0.8.
  auto file = magctl::io::parse_model_json(R"({"model": "oe", "a": [1.0], "b": [0.5], "c": [1.0], "d": [1.0],
      "f": [1.0, -0.8], "nk": 1, "diff": 0, "intercept": null, "sample_time": 0.001})", "model.json");
  if (!file.ok() || !file->sample_time || *file->sample_time != 0.001) return 1;

  // A pseudo-random binary input (LCG sign bits) and a little white measurement noise.
  const std::size_t n = 400;
  std::vector<double> u(n), y(n);
  std::uint32_t state = 12345;
  auto next = [&] { return (state = state * 1664525u + 1013904223u) >> 8; };
  for (auto& v : u) v = (next() & 1u) ? 1.0 : -1.0;
  if (!magctl::ident::simulate<double>(file->model, u, y).ok()) return 2;
  for (auto& v : y) v += 0.01 * (double(next() % 2001) / 1000.0 - 1.0);

  auto fit = magctl::ident::fit_pem<double>(u, y, magctl::ident::PemOrders::oe(1, 1, 1));
  if (!fit.ok()) return 3;
  // Noise of variance 0.01²/3 over 400 samples: the estimates' standard errors are ~1e-3.
  if (std::abs(fit->model.b[0] - 0.5) > 0.01 || std::abs(fit->model.f[1] + 0.8) > 0.01) return 4;
  return 0;
}
