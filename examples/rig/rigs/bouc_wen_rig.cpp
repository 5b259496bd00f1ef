// magctl-rig-bouc-wen: a simulated hysteretic actuator speaking magctl-rig/1
// (docs/rig-protocol.md), written for the tests of exec_rig.hpp. Standalone: no magctl
// dependency, and none of magctl's plant models (the library has no Bouc–Wen model).
//
// Per sample k the command u(k) (clipped to [u_min, u_max]) is held for one period T = 1/rate:
//
//   hysteresis  ḣ = A u̇ − β |u̇| |h|^(n−1) h − γ u̇ |h|^n          (Bouc–Wen; Ismail, Ikhouane
//               x = gain (α u + (1 − α) h)                         & Rodellar, Arch. Comput.
//                                                                  Methods Eng. 16, 2009)
//   mode        p̈ = ωn² (x − p) − 2 ζ ωn ṗ,   ωn = 2π fn           (unit DC gain)
//   sensor      y(k) = p((k + 1 − D) T) + offset + σ e(k),  e ~ N(0, 1)
//
// Bouc–Wen is rate-independent, so with a piecewise-constant command h changes only at the
// command's jumps: dh/du = A − β sgn(Δu) |h|^(n−1) h − γ |h|^n is integrated in u from
// u(k−1) to u(k) by RK4 in steps of at most 0.02 (units of u). Within the period x is then
// constant, so the mode is advanced by its exact zero-order-hold discretisation (the 3 × 3
// augmented matrix exponential, computed once). D samples of pure delay, then Gaussian noise
// from a fixed seed (splitmix64 + Box–Muller: the same numbers on every platform). At rest
// (before sample 0) u = h = p = ṗ = 0. Deterministic for given options.
//
// Options (defaults): --rate HZ (10000) --delay N (0) --noise STD (0.01, um) --fn HZ (1500)
//   --zeta Z (0.2) --gain G (10, um per V) --umin V (0) --umax V (10: a piezo-like 0–10 V
//   stack) --A (1) --beta (0.15) --gamma (0.05) --n (1) --alpha (0.5) --offset UM (0)
//   --seed S (1) --name TEXT ("bouc-wen"). The defaults give a loop 18 % of its span wide
//   (second cycle of a 0–10 V triangle: the branches 15.6 um apart at 5 V, span 87 um).
// A line that is not a number exits 2, EOF exits 0; invalid options exit 2 before the header.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Options {
  double rate = 10000, noise = 0.01, fn = 1500, zeta = 0.2, gain = 10, u_min = 0, u_max = 10;
  double A = 1, beta = 0.15, gamma = 0.05, n = 1, alpha = 0.5, offset = 0;
  long delay = 0;
  std::uint64_t seed = 1;
  std::string name = "bouc-wen";
};

[[noreturn]] void refuse(const char* what, const char* value) {
  std::fprintf(stderr, "magctl-rig-bouc-wen: %s%s\n", what, value);
  std::exit(2);
}

double number(const char* text, const char* option) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v)) refuse("not a finite number for ", option);
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  struct Real {
    const char* name;
    double* value;
  };
  const Real reals[] = {{"--rate", &o.rate}, {"--noise", &o.noise}, {"--fn", &o.fn}, {"--zeta", &o.zeta},
                        {"--gain", &o.gain}, {"--umin", &o.u_min}, {"--umax", &o.u_max}, {"--A", &o.A},
                        {"--beta", &o.beta}, {"--gamma", &o.gamma}, {"--n", &o.n}, {"--alpha", &o.alpha},
                        {"--offset", &o.offset}};
  for (int i = 1; i < argc; i += 2) {
    const char* key = argv[i];
    if (i + 1 >= argc) refuse("missing value after ", key);
    const char* value = argv[i + 1];
    bool known = false;
    for (const auto& r : reals)
      if (std::strcmp(key, r.name) == 0) {
        *r.value = number(value, key);
        known = true;
      }
    if (std::strcmp(key, "--delay") == 0) {
      const double d = number(value, key);
      if (d < 0 || d > 1e6 || d != std::floor(d)) refuse("--delay must be an integer in [0, 1e6]: ", value);
      o.delay = static_cast<long>(d);
      known = true;
    } else if (std::strcmp(key, "--seed") == 0) {
      o.seed = std::strtoull(value, nullptr, 10);
      known = true;
    } else if (std::strcmp(key, "--name") == 0) {
      o.name = value;
      known = true;
    }
    if (!known) refuse("unknown option ", key);
  }
  if (!(o.rate > 0)) refuse("--rate must be > 0", "");
  if (!(o.fn > 0) || !(o.fn < o.rate)) refuse("--fn must be in (0, rate)", "");
  if (!(o.zeta >= 0)) refuse("--zeta must be >= 0", "");
  if (!(o.noise >= 0)) refuse("--noise must be >= 0", "");
  if (!(o.u_min < o.u_max)) refuse("--umin must be < --umax", "");
  if (!(o.n >= 1)) refuse("--n must be >= 1", "");
  if (!(o.alpha >= 0 && o.alpha <= 1)) refuse("--alpha must be in [0, 1]", "");
  if (!(o.A > 0)) refuse("--A must be > 0", "");
  return o;
}

using M3 = double[3][3];

void multiply(const M3& a, const M3& b, M3& out) {
  M3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i][j] += a[i][k] * b[k][j];
  std::memcpy(out, r, sizeof r);
}

// exp(m) by scaling and squaring with a 20-term Taylor series (m is small after scaling).
void expm(const M3& m, M3& out) {
  double norm = 0;
  for (const auto& row : m)
    for (double v : row) norm = std::fmax(norm, std::fabs(v));
  int squarings = 0;
  while (norm * 3 > 0.25) {
    norm /= 2;
    ++squarings;
  }
  M3 a{}, term{}, sum{};
  const double scale = std::ldexp(1.0, -squarings);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      a[i][j] = m[i][j] * scale;
      term[i][j] = sum[i][j] = (i == j) ? 1.0 : 0.0;
    }
  for (int k = 1; k <= 20; ++k) {
    multiply(term, a, term);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        term[i][j] /= k;
        sum[i][j] += term[i][j];
      }
  }
  for (int s = 0; s < squarings; ++s) multiply(sum, sum, sum);
  std::memcpy(out, sum, sizeof sum);
}

class Noise {
 public:
  explicit Noise(std::uint64_t seed) : state_(seed) {}
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // Box–Muller on two uniforms in (0, 1].
    const double u1 = uniform(), u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1)), phi = 6.283185307179586 * u2;
    spare_ = r * std::sin(phi);
    has_spare_ = true;
    return r * std::cos(phi);
  }

 private:
  double uniform() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return (static_cast<double>(z >> 11) + 1.0) * 0x1.0p-53;
  }
  std::uint64_t state_;
  double spare_ = 0;
  bool has_spare_ = false;
};

class BoucWen {
 public:
  explicit BoucWen(const Options& o) : o_(o) {}
  // h after the command moves from u_ to u.
  double move_to(double u) {
    const double du_total = u - u_;
    if (du_total != 0) {
      const double s = du_total > 0 ? 1.0 : -1.0;
      const int steps = static_cast<int>(std::ceil(std::fabs(du_total) / 0.02));
      const double du = du_total / steps;
      for (int i = 0; i < steps; ++i) {
        const double k1 = slope(h_, s), k2 = slope(h_ + 0.5 * du * k1, s), k3 = slope(h_ + 0.5 * du * k2, s),
                     k4 = slope(h_ + du * k3, s);
        h_ += du / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
      }
      u_ = u;
    }
    return h_;
  }

 private:
  double slope(double h, double s) const {
    const double a = std::fabs(h);
    if (o_.n == 1) return o_.A - o_.beta * s * h - o_.gamma * a;
    const double an1 = std::pow(a, o_.n - 1);
    return o_.A - o_.beta * s * an1 * h - o_.gamma * an1 * a;
  }
  const Options& o_;
  double u_ = 0, h_ = 0;
};

bool read_number(const char* line, double& u) {
  char* end = nullptr;
  u = std::strtod(line, &end);
  if (end == line || !std::isfinite(u)) return false;
  while (*end == ' ' || *end == '\t' || *end == '\r') ++end;
  return *end == '\n' || *end == '\0';
}

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\u%04x", static_cast<unsigned>(c));
      out += esc;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  static char out_buffer[1 << 16];
  std::setvbuf(stdout, out_buffer, _IOFBF, sizeof out_buffer);

  // The mode in the scaled state (p, ṗ/ωn): A = ωn [0 1; −1 −2ζ], B = ωn [0; 1], so ‖A T‖ ≈ ωn T.
  const double wn = 2 * 3.141592653589793 * o.fn, T = 1 / o.rate;
  const M3 aug = {{0, wn * T, 0}, {-wn * T, -2 * o.zeta * wn * T, wn * T}, {0, 0, 0}};
  M3 e{};
  expm(aug, e);
  const double phi[2][2] = {{e[0][0], e[0][1]}, {e[1][0], e[1][1]}}, gam[2] = {e[0][2], e[1][2]};

  BoucWen hysteresis(o);
  Noise noise(o.seed);
  std::vector<double> delay_line(static_cast<std::size_t>(o.delay) + 1, o.offset);
  std::size_t head = 0;
  double p = 0, v = 0;

  std::printf(R"({"protocol": "magctl-rig/1", "sample_rate_hz": %.17g, "u_min": %.17g, "u_max": %.17g, )"
              R"("u_unit": "V", "y_unit": "um", "name": %s, "model": "bouc-wen", "delay_samples": %ld})"
              "\n",
              o.rate, o.u_min, o.u_max, json_string(o.name).c_str(), o.delay);
  std::fflush(stdout);

  char line[512];
  while (std::fgets(line, sizeof line, stdin)) {
    double u = 0;
    const std::size_t len = std::strlen(line);
    if ((len == sizeof line - 1 && line[len - 1] != '\n') || !read_number(line, u)) return 2;
    u = std::fmin(std::fmax(u, o.u_min), o.u_max);
    const double h = hysteresis.move_to(u);
    const double x = o.gain * (o.alpha * u + (1 - o.alpha) * h);
    const double p1 = phi[0][0] * p + phi[0][1] * v + gam[0] * x;
    v = phi[1][0] * p + phi[1][1] * v + gam[1] * x;
    p = p1;
    // The delay line holds the last D + 1 clean outputs; the oldest is this sample's reply.
    delay_line[head] = p + o.offset;
    head = head == delay_line.size() - 1 ? 0 : head + 1;
    const double clean = delay_line[head];
    const double y = o.noise > 0 ? clean + o.noise * noise.next() : clean;
    std::printf("%.17g\n", y);
    std::fflush(stdout);
  }
  return 0;
}
