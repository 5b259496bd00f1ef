// sim/quantiser.hpp: round to the nearest code, clamp to the two's-complement range, flag clipping.
//
// Expectations are written from the converter's definition: 16 bits over ±10 V is
// 65536 codes over 20 V, one LSB = 20/65536 V = 305.176 µV, and through the sensor's
// 217.8 µm/V, 66.467 nm. Codes run from −32768 (−10 V) to +32767 (+10 V − 1 LSB).
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "magctl/model/presets/mou2002.hpp"
#include "magctl/sim/quantiser.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::sim::Quantiser;
using magctl::test::made;
using magctl::test::mentions;
using magctl::test::near;

TEMPLATE_TEST_CASE("Quantiser: the thesis's converters have LSB 305.2 µV and 66.5 nm", "[sim][quantiser]", float,
                   double) {
  using S = TestType;
  const auto dac = sim::mou2002_dac<S>();
  const auto adc = sim::mou2002_adc<S>();
  CHECK(dac.lsb() == near(S(20.0 / 65536.0)));
  CHECK(double(dac.lsb()) == Approx(305.2e-6).epsilon(1e-4));
  CHECK(adc.lsb() == near(S(20.0 / 65536.0 * 217.8)));
  CHECK(double(adc.lsb()) == Approx(0.0665).epsilon(1e-3));  // µm: 66.5 nm
  // The presets' numbers are those of model/presets/mou2002.hpp.
  CHECK(adc.params().units_per_volt == presets::mou2002::sensor_gain_um_per_v<S>);
  CHECK(adc.params().full_scale_v == presets::mou2002::daq_full_scale_v<S>);
  CHECK(S(1) / dac.lsb() == near(presets::mou2002::daq_counts_per_volt<S>));
}

TEMPLATE_TEST_CASE("Quantiser: full scale clamps to −32768 and +32767 codes and is flagged", "[sim][quantiser]", float,
                   double) {
  using S = TestType;
  const auto adc = sim::mou2002_adc<S>();
  const S lsb = adc.lsb();
  const S fs = S(10) * S(217.8);  // ±10 V in µm
  // −full scale is a code (−32768); +full scale is not: it reads as 32767 codes and clips.
  CHECK(adc(-fs) == near(-fs));
  CHECK_FALSE(adc.clips(-fs));
  CHECK(adc(fs) == near(fs - lsb));
  CHECK(adc.clips(fs));
  CHECK(adc.code(fs) == S(32767));
  CHECK(adc.code(-fs) == S(-32768));
  CHECK(adc.max_output() == near(fs - lsb));
  CHECK(adc.min_output() == near(-fs));
  // Just inside the top code, no clipping; far outside, the extreme codes.
  CHECK_FALSE(adc.clips(fs - lsb));
  CHECK(adc(S(1e6)) == near(fs - lsb));
  CHECK(adc(S(-1e6)) == near(-fs));
  CHECK(adc.clips(S(-1e6)));
  CHECK(adc.clips(-fs - lsb));
  // Infinity clamps; NaN stays NaN and is not "clipped".
  CHECK(adc(std::numeric_limits<S>::infinity()) == near(fs - lsb));
  CHECK(std::isnan(adc(std::numeric_limits<S>::quiet_NaN())));
  CHECK_FALSE(adc.clips(std::numeric_limits<S>::quiet_NaN()));
}

TEMPLATE_TEST_CASE("Quantiser: rounds to the nearest code, halves away from zero", "[sim][quantiser]", float, double) {
  using S = TestType;
  // 16 bits over ±16 V: LSB = 2⁻¹¹ V exactly, so n ± ½ LSB is exact in float and double.
  const auto q = made(Quantiser<S>::make({16, S(16), S(1)}));
  const S lsb = std::ldexp(S(1), -11);
  REQUIRE(q.lsb() == lsb);
  for (int n : {0, 1, 7, 1000, 32766, -1, -7, -1000, -32767}) {
    const S x = S(n) * lsb;
    CHECK(q(x) == x);                            // a code maps to itself
    CHECK(q(x + S(0.25) * lsb) == x);            // a quarter LSB rounds back
    CHECK(q(x - S(0.25) * lsb) == x);
    const S half_up = x + S(0.5) * lsb;          // halves: away from zero
    CHECK(q(half_up) == (n >= 0 ? x + lsb : x));
    const S half_down = x - S(0.5) * lsb;
    CHECK(q(half_down) == (n > 0 ? x : x - lsb));
  }
  // The thesis's ADC: 0.49 and 0.51 LSB either side of a code.
  const auto adc = sim::mou2002_adc<S>();
  const S l = adc.lsb();
  for (int n : {0, 3, 15000, -15000}) {
    CHECK(adc(S(n) * l + S(0.49) * l) == near(S(n) * l));
    CHECK(adc(S(n) * l + S(0.51) * l) == near(S(n + 1) * l));
    CHECK(adc(S(n) * l - S(0.51) * l) == near(S(n - 1) * l));
  }
}

TEMPLATE_TEST_CASE("Quantiser: the error of an in-range value is at most half an LSB, and Q is idempotent",
                   "[sim][quantiser]", float, double) {
  using S = TestType;
  const auto adc = sim::mou2002_adc<S>();
  const S l = adc.lsb();
  for (int i = 0; i < 2000; ++i) {
    const S x = S(-2000) + S(i) * S(1.9987);  // −2000 … +1996 µm, inside ±2178
    const S y = adc(x);
    // half an LSB, plus float's rounding of x·counts (≈ 30000 counts × 2⁻²⁴ ≈ 0.002 LSB)
    CHECK(std::abs(double(y) - double(x)) <= (0.5 + double(magctl::test::tol<S>(1e-9, 0.01))) * double(l));
    CHECK(adc(y) == y);
    CHECK_FALSE(adc.clips(x));
  }
}

TEMPLATE_TEST_CASE("Quantiser: bad parameters are refused, naming the field", "[sim][quantiser]", float, double) {
  using S = TestType;
  using P = typename Quantiser<S>::Params;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  struct Case {
    P p;
    const char* field;
  };
  for (const Case& c : {Case{{1, S(10), S(1)}, "bits"}, Case{{25, S(10), S(1)}, "bits"},
                        Case{{16, S(0), S(1)}, "full_scale_v"}, Case{{16, nan, S(1)}, "full_scale_v"},
                        Case{{16, S(10), S(-1)}, "units_per_volt"},
                        Case{{16, S(10), std::numeric_limits<S>::infinity()}, "units_per_volt"}}) {
    const auto r = Quantiser<S>::make(c.p);
    REQUIRE_FALSE(r.ok());
    CHECK(mentions(r.error(), c.field));
  }
  // 24 bits is the largest: every code is exact in float.
  const auto q24 = made(Quantiser<S>::make({24, S(1), S(1)}));
  CHECK(q24.code(S(1)) == S(8388607));
}
