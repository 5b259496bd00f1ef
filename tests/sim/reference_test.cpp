// sim/reference.hpp: each generator's step() recursion against its closed form written out here,
// phase continuity, PRBS maximal length (by running the register and, independently, by
// proving its feedback polynomial primitive over GF(2)), and refused parameters.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

#include "magctl/model/presets/mou2002.hpp"
#include "magctl/sim/reference.hpp"
#include "support/check.hpp"

using namespace magctl;
using namespace magctl::sim;
using magctl::test::made;
using magctl::test::mentions;

static_assert(Reference<Sine<float>> && Reference<Sine<double>>);
static_assert(Reference<TwoSine<double>> && Reference<Square<float>> && Reference<Triangle<double>>);
static_assert(Reference<Chirp<float>> && Reference<Prbs<double>> && Reference<Multisine<float, 8>>);

namespace {

constexpr double pi = std::numbers::pi;
constexpr double fs = 4000, dt = 1 / fs;

/// |a − b| within a few float/double roundings of a value of size `scale`.
template <class S>
bool close(S a, double b, double scale) {
  return std::abs(double(a) - b) <= double(magctl::test::tol<S>(1e-9, 2e-6)) * scale;
}

}  // namespace

TEMPLATE_TEST_CASE("Sine: step() is c + A sin(2π f kT + φ) and equals value_at(k)", "[sim][reference]", float, double) {
  using S = TestType;
  auto sine = made(Sine<S>::make({S(30), S(50), S(dt), S(0.3), S(2)}));
  const double T = double(S(dt));  // the sample time as S holds it
  for (std::int64_t k = 0; k < 200000; ++k) {  // 50 s
    const double expected = 2 + 30 * std::sin(2 * pi * 50 * double(k) * T + double(S(0.3)));
    const S v = sine.step();
    if (!close(v, expected, 30) || !close(sine.value_at(k), expected, 30)) {
      FAIL_CHECK("k = " << k << ": step " << v << ", value_at " << sine.value_at(k) << ", expected " << expected);
      break;
    }
  }
  sine.reset();
  CHECK(sine.index() == 0);
  CHECK(close(sine.step(), 2 + 30 * std::sin(double(S(0.3))), 30));
}

TEMPLATE_TEST_CASE("Sine: set_frequency keeps the phase (no jump) and value_at follows from the change", "[sim][reference]",
                   float, double) {
  using S = TestType;
  const double a = 10, f1 = 50, f2 = 130;
  auto sine = made(Sine<S>::make({S(a), S(f1), S(dt)}));
  const double T = double(S(dt));
  const std::int64_t k0 = 1237;  // mid-period: sin(2π·50·1237/4000) ≠ 0
  std::vector<S> r;
  for (std::int64_t k = 0; k < k0; ++k) r.push_back(sine.step());
  REQUIRE(sine.set_frequency(S(f2)).ok());
  CHECK(sine.frequency_hz() == S(f2));
  for (std::int64_t k = k0; k < k0 + 4000; ++k) {
    // phase = f1 k0 T + f2 (k − k0) T cycles: the integral of the frequency.
    const double expected = a * std::sin(2 * pi * (f1 * double(k0) * T + f2 * double(k - k0) * T));
    const S v = sine.step();
    r.push_back(v);
    CHECK(close(v, expected, a));
    CHECK(close(sine.value_at(k), expected, a));
  }
  // No jump: every increment is at most A·2π f_max T (the sine's largest slope times T).
  double largest = 0;
  for (std::size_t k = 1; k < r.size(); ++k) largest = std::max(largest, std::abs(double(r[k]) - double(r[k - 1])));
  CHECK(largest <= a * 2 * pi * f2 * T * (1 + 1e-6));
  // A refused change changes nothing.
  const S before = sine.value_at(9000);
  const auto refused = sine.set_frequency(S(2001));
  REQUIRE_FALSE(refused.ok());
  CHECK(mentions(refused.error(), "frequency_hz"));
  CHECK(sine.frequency_hz() == S(f2));
  CHECK(sine.value_at(9000) == before);
  // reset goes back to the frequency given to make.
  sine.reset();
  CHECK(sine.frequency_hz() == S(f1));
}

TEMPLATE_TEST_CASE("TwoSine: the thesis's excitation, eq. 3.7", "[sim][reference]", float, double) {
  using S = TestType;
  namespace m = presets::mou2002;
  const auto p = thesis_excitation<S>(S(dt));
  CHECK(p.a1 == m::ident_amplitude1_v<S>);
  CHECK(p.f1 == m::ident_frequency1_hz<S>);
  CHECK(p.a2 == m::ident_amplitude2_v<S>);
  CHECK(p.f2 == m::ident_frequency2_hz<S>);
  CHECK(p.phase2_rad == m::ident_phase2_rad<S>);
  CHECK(thesis_excitation<S>(S(dt), m::ident_phase2_second_set_rad<S>).phase2_rad == m::ident_phase2_second_set_rad<S>);
  auto u = made(TwoSine<S>::make(p));
  const double T = double(S(dt));
  for (std::int64_t k = 0; k < 40000; ++k) {
    const double t = double(k) * T;
    const double expected = 2 * std::sin(2 * pi * 40 * t) + 1 * std::sin(2 * pi * 60 * t + pi / 3);
    const S v = u.step();
    if (!close(v, expected, 3) || !close(u.value_at(k), expected, 3)) {
      FAIL_CHECK("k = " << k << ": " << v << " vs " << expected);
      break;
    }
  }
}

TEMPLATE_TEST_CASE("Square and Triangle: sign(sin) and (2/π) asin(sin), phase and offset included", "[sim][reference]",
                   float, double) {
  using S = TestType;
  const double a = 3, f = 37, phi = 0.7, c = -1;
  auto sq = made(Square<S>::make({S(a), S(f), S(dt), S(phi), S(c)}));
  auto tr = made(Triangle<S>::make({S(a), S(f), S(dt), S(phi), S(c)}));
  const double T = double(S(dt));
  int compared = 0;
  for (std::int64_t k = 0; k < 20000; ++k) {
    const double s = std::sin(2 * pi * f * double(k) * T + double(S(phi)));
    const S vs = sq.step(), vt = tr.step();
    const double expected_tri = c + a * (2 / pi) * std::asin(std::clamp(s, -1.0, 1.0));
    // asin near ±1 is ill-conditioned (a 10⁻¹⁶ error in sin moves it by 10⁻⁸): a looser margin
    const double margin = double(magctl::test::tol<S>(1e-6, 1e-5)) * a;
    CHECK(std::abs(double(vt) - expected_tri) < margin);
    CHECK(std::abs(double(tr.value_at(k)) - expected_tri) < margin);
    if (std::abs(s) > 1e-6) {  // away from the switching instants
      CHECK(double(vs) == c + a * (s > 0 ? 1 : -1));
      CHECK(sq.value_at(k) == vs);
      ++compared;
    }
  }
  CHECK(compared > 19900);
}

TEMPLATE_TEST_CASE("Chirp: the phase is the integral of the instantaneous frequency", "[sim][reference]", float, double) {
  using S = TestType;
  const double a = 2, f0 = 5, f1 = 400, d = 2.5;
  auto chirp = made(Chirp<S>::make({S(a), S(f0), S(f1), S(d), S(dt)}));
  const double fs0 = double(S(f0)), fs1 = double(S(f1)), T = double(S(dt));
  const auto phase = [&](double t) {  // Φ(t) in cycles, written out
    const double slope = (fs1 - fs0) / d;
    if (t <= d) return fs0 * t + slope * t * t / 2;
    return fs0 * d + slope * d * d / 2 + fs1 * (t - d);
  };
  for (std::int64_t k = 0; k < std::int64_t(4 * fs); ++k) {  // 1.5 s past the sweep's end
    const double t = double(k) * T;
    const double expected = a * std::sin(2 * pi * phase(t));
    const S v = chirp.step();
    if (!close(v, expected, 100 * a) || !close(chirp.value_at(k), expected, 100 * a)) {
      FAIL_CHECK("k = " << k << ": " << v << " vs " << expected);
      break;
    }
  }
  CHECK(double(chirp.frequency_at(0)) == Approx(f0));
  CHECK(double(chirp.frequency_at(std::int64_t(d / 2 * fs))) == Approx((f0 + f1) / 2));
  CHECK(double(chirp.frequency_at(std::int64_t(3 * fs))) == Approx(f1));
  // Zero crossings count the cycles: Φ(D) = (f0 + f1) D / 2 = 506.25 cycles → 1012 crossings.
  chirp.reset();
  int crossings = 0;
  S prev = chirp.step();
  for (std::int64_t k = 1; k <= std::int64_t(d * fs); ++k) {
    const S v = chirp.step();
    crossings += (prev < S(0)) != (v < S(0));
    prev = v;
  }
  CHECK(std::abs(crossings - 1012) <= 1);
}

namespace {

// ---- GF(2) polynomial arithmetic, to prove the LFSR feedback polynomials primitive ----------
// A polynomial is a bit mask (bit i: coefficient of xⁱ), degree ≤ 31 for the modulus.

std::uint64_t mulmod(std::uint64_t a, std::uint64_t b, std::uint64_t p, int n) {
  std::uint64_t r = 0;
  for (; b != 0; b >>= 1) {
    if (b & 1) r ^= a;
    a <<= 1;
    if ((a >> n) & 1) a ^= p;
  }
  return r;
}

std::uint64_t powmod_x(std::uint64_t e, std::uint64_t p, int n) {  // xᵉ mod p
  std::uint64_t result = 1, base = 2;
  for (; e != 0; e >>= 1) {
    if (e & 1) result = mulmod(result, base, p, n);
    base = mulmod(base, base, p, n);
  }
  return result;
}

/// p of degree n is primitive iff x^(2ⁿ−1) = 1 and x^((2ⁿ−1)/q) ≠ 1 for every prime q | 2ⁿ−1.
bool primitive(std::uint64_t p, int n) {
  const std::uint64_t order = (std::uint64_t{1} << n) - 1;
  if (powmod_x(order, p, n) != 1) return false;
  std::uint64_t m = order;
  for (std::uint64_t q = 2; q * q <= m; ++q) {
    if (m % q != 0) continue;
    while (m % q == 0) m /= q;
    if (powmod_x(order / q, p, n) == 1) return false;
  }
  if (m > 1 && powmod_x(order / m, p, n) == 1) return false;
  return true;
}

}  // namespace

TEST_CASE("Prbs: every order's feedback polynomial is primitive over GF(2)", "[sim][reference]") {
  // The register shifts left and feeds b = ⊕ s[t−1] over the taps t into bit 0, so the output
  // obeys s(m+1) = Σ_t s(m+1−t): characteristic polynomial xⁿ + Σ_{t<n} x^{n−t} + 1.
  for (int n = 2; n <= 31; ++n) {
    const std::uint32_t taps = sim::detail::lfsr_taps(n);
    REQUIRE(((taps >> (n - 1)) & 1) == 1);  // tap n present
    REQUIRE((taps >> n) == 0);
    std::uint64_t p = (std::uint64_t{1} << n) | 1;
    for (int t = 1; t < n; ++t)
      if ((taps >> (t - 1)) & 1) p ^= std::uint64_t{1} << (n - t);
    INFO("order " << n);
    CHECK(primitive(p, n));
  }
  // The check can fail: x⁴ + x² + 1 = (x² + x + 1)² is not primitive, nor x⁵ + x⁴ + x + 1.
  CHECK_FALSE(primitive(0b10101, 4));
  CHECK_FALSE(primitive(0b110011, 5));
  CHECK(primitive(0b10011, 4));  // x⁴ + x + 1 is
}

TEST_CASE("Prbs: the register's period is 2ⁿ − 1 for orders 2 … 22, with 2ⁿ⁻¹ ones per period", "[sim][reference]") {
  for (int n = 2; n <= 22; ++n) {
    auto prbs = made(Prbs<double>::make({1.0, n, 1, 1, dt}));
    const std::uint32_t s0 = prbs.state();
    const std::int64_t expected = (std::int64_t{1} << n) - 1;
    std::int64_t period = 0, ones = 0;
    do {
      ones += prbs.step() > 0;
      ++period;
    } while (prbs.state() != s0 && period <= expected);
    INFO("order " << n);
    CHECK(period == expected);
    CHECK(prbs.period() == expected);
    CHECK(ones == (std::int64_t{1} << (n - 1)));
  }
}

TEMPLATE_TEST_CASE("Prbs: levels ±A + c, bits held hold_samples, reset repeats, period holds", "[sim][reference]", float,
                   double) {
  using S = TestType;
  const int n = 7, hold = 3;
  auto prbs = made(Prbs<S>::make({S(0.5), n, hold, 0x55, S(dt), S(1)}));
  const std::int64_t period = hold * ((1 << n) - 1);
  CHECK(prbs.period() == period);
  std::vector<S> first(std::size_t(2 * period));
  for (auto& v : first) v = prbs.step();
  for (std::size_t k = 0; k < first.size(); ++k) {
    CHECK((first[k] == S(1.5) || first[k] == S(0.5)));
    if (k % hold != 0) CHECK(first[k] == first[k - 1]);  // held within a bit
    if (k >= std::size_t(period)) CHECK(first[k] == first[k - std::size_t(period)]);
  }
  prbs.reset();
  for (std::size_t k = 0; k < 50; ++k) CHECK(prbs.step() == first[k]);
}

TEMPLATE_TEST_CASE("Multisine: the sum of its tones", "[sim][reference]", float, double) {
  using S = TestType;
  const std::array<S, 3> amp{S(1), S(0.5), S(0.25)}, freq{S(10), S(33), S(1000)}, ph{S(0), S(1), S(-2)};
  auto ms = made(Multisine<S, 4>::make({amp, freq, ph, S(dt), S(0.1)}));
  CHECK(ms.tones() == 3);
  const double T = double(S(dt));
  for (std::int64_t k = 0; k < 8000; ++k) {
    double expected = 0.1;
    for (std::size_t i = 0; i < 3; ++i)
      expected += double(amp[i]) * std::sin(2 * pi * double(freq[i]) * double(k) * T + double(ph[i]));
    const S v = ms.step();
    CHECK(close(v, expected, 2));
    CHECK(close(ms.value_at(k), expected, 2));
  }
  // Phases may be omitted (all 0).
  auto zero_phase = made(Multisine<S, 4>::make({amp, freq, {}, S(dt)}));
  CHECK(zero_phase.step() == S(0));
}

TEMPLATE_TEST_CASE("References: bad parameters are refused, naming the field", "[sim][reference]", float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  const S t = S(dt);
  const auto refused = [](const auto& result, const char* field) {
    REQUIRE_FALSE(result.ok());
    INFO(result.error().what());
    CHECK(mentions(result.error(), field));
  };
  refused(Sine<S>::make({S(-1), S(50), t}), "amplitude");
  refused(Sine<S>::make({nan, S(50), t}), "amplitude");
  refused(Sine<S>::make({S(1), S(2000.5), t}), "frequency_hz");  // > fs/2 = 2000
  refused(Sine<S>::make({S(1), S(-1), t}), "frequency_hz");
  refused(Sine<S>::make({S(1), S(50), S(0)}), "sample_time");
  refused(Sine<S>::make({S(1), S(50), inf}), "sample_time");
  refused(Sine<S>::make({S(1), S(50), t, nan}), "phase_rad");
  refused(Sine<S>::make({S(1), S(50), t, S(0), inf}), "offset");
  CHECK(Sine<S>::make({S(1), S(2000), t}).ok());  // exactly Nyquist is allowed

  refused(TwoSine<S>::make({S(1), S(40), S(-1), S(60), S(0), t}), "a2");
  refused(TwoSine<S>::make({S(1), S(4000), S(1), S(60), S(0), t}), "f1");
  refused(TwoSine<S>::make({S(1), S(40), S(1), nan, S(0), t}), "f2");
  refused(TwoSine<S>::make({S(1), S(40), S(1), S(60), nan, t}), "phase2_rad");

  refused(Square<S>::make({S(1), S(3000), t}), "frequency_hz");
  refused(Triangle<S>::make({S(-2), S(30), t}), "amplitude");

  refused(Chirp<S>::make({S(1), S(10), S(2500), S(1), t}), "f1_hz");
  refused(Chirp<S>::make({S(1), nan, S(100), S(1), t}), "f0_hz");
  refused(Chirp<S>::make({S(1), S(10), S(100), S(0), t}), "duration_s");
  refused(Chirp<S>::make({S(1), S(10), S(100), inf, t}), "duration_s");

  refused(Prbs<S>::make({S(1), 1, 1, 1, t}), "order");
  refused(Prbs<S>::make({S(1), 32, 1, 1, t}), "order");
  refused(Prbs<S>::make({S(1), 10, 0, 1, t}), "hold_samples");
  refused(Prbs<S>::make({S(1), 5, 1, 0, t}), "seed");
  refused(Prbs<S>::make({S(1), 5, 1, 32, t}), "seed");  // bit 5 is outside a 5-bit register
  refused(Prbs<S>::make({S(-1), 5, 1, 1, t}), "amplitude");

  const std::array<S, 2> a{S(1), S(1)}, f{S(10), S(20)}, f_bad{S(10), S(2100)}, a_bad{S(1), S(-1)};
  const std::array<S, 1> one{S(0)};
  const std::array<S, 5> five{};
  refused(Multisine<S, 4>::make({a, f_bad, {}, t}), "frequencies_hz");
  refused(Multisine<S, 4>::make({a_bad, f, {}, t}), "amplitudes");
  refused(Multisine<S, 4>::make({a, one, {}, t}), "frequencies_hz");
  refused(Multisine<S, 4>::make({a, f, one, t}), "phases_rad");
  refused(Multisine<S, 4>::make({five, five, {}, t}), "MaxTones");
  refused(Multisine<S, 4>::make({{}, {}, {}, t}), "amplitudes");
}
