#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string_view>

#include "magctl/control/limiter.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::mentions;

TEMPLATE_TEST_CASE("OutputLimiter clamps the amplitude and flags saturation", "[control][limiter]", float, double) {
  using S = TestType;
  auto lim = OutputLimiter<S>::make({S(-4), S(4)});
  REQUIRE(lim.ok());
  CHECK(lim->output() == S(0));  // starts at clamp(0)
  CHECK(lim->apply(S(3.5)) == S(3.5));
  CHECK(lim->faults() == Fault::none);
  CHECK(lim->apply(S(7)) == S(4));
  CHECK(lim->faults() == Fault::saturated);
  CHECK(lim->apply(S(-100)) == S(-4));
  CHECK(lim->faults() == Fault::saturated);
  CHECK(lim->apply(S(-4)) == S(-4));  // on the limit is not beyond it
  CHECK(lim->faults() == Fault::none);
  CHECK(lim->apply(std::numeric_limits<S>::max()) == S(4));
}

TEMPLATE_TEST_CASE("OutputLimiter limits the change per sample", "[control][limiter]", float, double) {
  using S = TestType;
  auto lim = OutputLimiter<S>::make({}, S(0.5)).value();
  // A step request of 10 becomes a ramp of slope 0.5 per sample: u(k) = min(10, 0.5 (k + 1)).
  for (int k = 0; k < 25; ++k) {
    const S u = lim.apply(S(10));
    const S expected = std::min(S(10), S(0.5) * S(k + 1));
    REQUIRE(u == Approx(expected));
    CHECK(has(lim.faults(), Fault::rate_limited) == (k < 19));
    CHECK_FALSE(has(lim.faults(), Fault::saturated));
  }
  // Down again, at the same rate.
  CHECK(lim.apply(S(-10)) == Approx(S(9.5)));
  CHECK(lim.faults() == Fault::rate_limited);
}

TEMPLATE_TEST_CASE("OutputLimiter with both limits stays inside both", "[control][limiter]", float, double) {
  using S = TestType;
  auto lim = OutputLimiter<S>::make({S(-4), S(4)}, S(1)).value();
  const S expected[] = {1, 2, 3, 4, 4, 4};
  for (S e : expected) {
    CHECK(lim.apply(S(10)) == e);
    CHECK(has(lim.faults(), Fault::saturated));
  }
  // After reaching the limit only the amplitude clamp acts.
  CHECK(lim.faults() == Fault::saturated);
  // A request far below: rate first (4 → 3), amplitude flag because −10 < −4.
  CHECK(lim.apply(S(-10)) == S(3));
  CHECK(lim.faults() == (Fault::saturated | Fault::rate_limited));
}

TEMPLATE_TEST_CASE("OutputLimiter holds the last output on non-finite requests and recovers", "[control][limiter]",
                   float, double) {
  using S = TestType;
  auto lim = OutputLimiter<S>::make({S(-2), S(2)}, S(0.25)).value();
  (void)lim.apply(S(0.2));
  for (S bad : {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity(),
                -std::numeric_limits<S>::infinity()}) {
    CHECK(lim.apply(bad) == S(0.2));
    CHECK(lim.faults() == Fault::non_finite_input);
    CHECK(lim.output() == S(0.2));
  }
  CHECK(lim.apply(S(0.3)) == S(0.3));
  CHECK(lim.faults() == Fault::none);
}

TEMPLATE_TEST_CASE("OutputLimiter reset places the output inside the limits", "[control][limiter]", float, double) {
  using S = TestType;
  auto lim = OutputLimiter<S>::make({S(1), S(3)}, S(0.5)).value();
  CHECK(lim.output() == S(1));  // clamp(0) into [1, 3]
  lim.reset(S(10));
  CHECK(lim.output() == S(3));
  CHECK(lim.apply(S(1)) == S(2.5));  // the rate is measured from the reset value
  lim.reset(std::numeric_limits<S>::quiet_NaN());
  CHECK(lim.output() == S(1));
  CHECK(lim.faults() == Fault::none);
}

TEMPLATE_TEST_CASE("OutputLimiter defaults to no limits", "[control][limiter]", float, double) {
  using S = TestType;
  OutputLimiter<S> lim;
  CHECK(lim.apply(S(1e30)) == S(1e30));
  CHECK(lim.apply(S(-1e30)) == S(-1e30));
  CHECK(lim.faults() == Fault::none);
  auto made = OutputLimiter<S>::make();
  REQUIRE(made.ok());
  CHECK(made->apply(S(123)) == S(123));
}

TEMPLATE_TEST_CASE("OutputLimiter refuses invalid limits, naming the parameter", "[control][limiter]", float, double) {
  using S = TestType;
  constexpr S inf = std::numeric_limits<S>::infinity();
  constexpr S nan = std::numeric_limits<S>::quiet_NaN();
  struct Case {
    Limits<S> lim;
    S rate;
    ErrorCode code;
    std::string_view name;
  };
  const Case cases[] = {
      {{S(4), S(-4)}, inf, ErrorCode::invalid_argument, "amplitude.lo = 4"},
      {{nan, S(4)}, inf, ErrorCode::non_finite, "amplitude.lo"},
      {{S(-4), nan}, inf, ErrorCode::non_finite, "amplitude.hi"},
      {{inf, inf}, inf, ErrorCode::non_finite, "amplitude.lo"},
      {{-inf, -inf}, inf, ErrorCode::non_finite, "amplitude.hi"},
      {{S(-4), S(4)}, S(-1), ErrorCode::invalid_argument, "max_rate_per_sample"},
      {{S(-4), S(4)}, S(0), ErrorCode::invalid_argument, "max_rate_per_sample"},
      {{S(-4), S(4)}, nan, ErrorCode::invalid_argument, "max_rate_per_sample"},
  };
  for (const Case& c : cases) {
    auto lim = OutputLimiter<S>::make(c.lim, c.rate);
    REQUIRE_FALSE(lim.ok());
    CHECK(lim.error().code == c.code);
    CHECK(mentions(lim.error(), "OutputLimiter"));
    CHECK(mentions(lim.error(), c.name));
  }
  // Equal limits are a valid (constant) output.
  auto fixed = OutputLimiter<S>::make({S(1), S(1)});
  REQUIRE(fixed.ok());
  CHECK(fixed->apply(S(-5)) == S(1));
}

TEMPLATE_TEST_CASE("AmplitudeLimiter clamps the amplitude only and refuses a finite rate", "[control][limiter]", float,
                   double) {
  using S = TestType;
  constexpr S inf = std::numeric_limits<S>::infinity();
  STATIC_REQUIRE_FALSE(AmplitudeLimiter<S>::rate_limited);
  STATIC_REQUIRE(OutputLimiter<S>::rate_limited);
  auto lim = AmplitudeLimiter<S>::make({S(-4), S(4)});
  REQUIRE(lim.ok());
  CHECK(lim->max_rate() == inf);
  // Steps far larger than any rate limit pass at once: no ramp, no rate flag.
  CHECK(lim->apply(S(3.75)) == S(3.75));
  CHECK(lim->faults() == Fault::none);
  CHECK(lim->apply(S(-3.75)) == S(-3.75));
  CHECK(lim->faults() == Fault::none);
  CHECK(lim->apply(S(100)) == S(4));
  CHECK(lim->faults() == Fault::saturated);
  CHECK(lim->apply(S(-100)) == S(-4));
  CHECK(lim->faults() == Fault::saturated);
  // The same requests through a rate-limited limiter with Δmax = 0.5 do ramp (the contrast).
  auto ramp = OutputLimiter<S>::make({S(-4), S(4)}, S(0.5)).value();
  CHECK(ramp.apply(S(3.75)) == S(0.5));
  CHECK(ramp.faults() == Fault::rate_limited);

  // A finite rate is refused, naming the parameter and the type to use instead; +inf is "none".
  for (S rate : {S(0.5), S(1e30), S(-1)}) {
    auto r = AmplitudeLimiter<S>::make({S(-4), S(4)}, rate);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_argument);
    CHECK(mentions(r.error(), "max_rate_per_sample"));
  }
  auto refused = AmplitudeLimiter<S>::make({S(-4), S(4)}, S(0.5));
  CHECK(mentions(refused.error(), "AmplitudeLimiter"));
  CHECK(mentions(refused.error(), "OutputLimiter<S>"));
  CHECK(AmplitudeLimiter<S>::make({S(-4), S(4)}, inf).ok());
  // The amplitude rules are the same as OutputLimiter's.
  auto inverted = AmplitudeLimiter<S>::make({S(4), S(-4)});
  REQUIRE_FALSE(inverted.ok());
  CHECK(mentions(inverted.error(), "amplitude.lo = 4"));
}

TEMPLATE_TEST_CASE("limit(v, flags) ORs its flags into the caller's and leaves faults() as it was",
                   "[control][limiter]", float, double) {
  using S = TestType;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto check_limit = [&](auto lim) {
    // faults() set by an apply() beforehand: non_finite_input, output held at clamp(0) = 0.
    (void)lim.apply(nan);
    REQUIRE(lim.faults() == Fault::non_finite_input);
    Fault f = Fault::sensor_timeout;  // a flag the caller already gathered this sample
    CHECK(lim.limit(S(7), f) == S(1));  // amplitude [−1, 1], or [−2, 2] and a rate of 1 from 0
    CHECK(lim.output() == S(1));        // the output is stored
    CHECK(has(f, Fault::sensor_timeout));  // kept, not overwritten
    CHECK(lim.faults() == Fault::non_finite_input);  // untouched
    Fault g = Fault::none;
    CHECK(lim.limit(S(0.5), g) == S(0.5));  // inside both limits: adds nothing
    CHECK(g == Fault::none);
    Fault h = Fault::rate_limited;
    CHECK(lim.limit(nan, h) == S(0.5));  // held
    CHECK(h == (Fault::rate_limited | Fault::non_finite_input));
    CHECK(lim.faults() == Fault::non_finite_input);
    return f;
  };
  // Amplitude only: 7 → clamp to [−1, 1]: saturated.
  const Fault amp = check_limit(AmplitudeLimiter<S>::make({S(-1), S(1)}).value());
  CHECK(amp == (Fault::sensor_timeout | Fault::saturated));
  // Rate 1 per sample, [−2, 2]: 7 → 2 (saturated) → 1 (rate limited).
  const Fault rate = check_limit(OutputLimiter<S>::make({S(-2), S(2)}, S(1)).value());
  CHECK(rate == (Fault::sensor_timeout | Fault::saturated | Fault::rate_limited));

  // limit() and apply() compute the same outputs and flags on the same requests.
  auto a = OutputLimiter<S>::make({S(-2), S(2)}, S(0.3)).value();
  auto b = a;
  for (int k = 0; k < 60; ++k) {
    const S v = k % 11 == 4 ? nan : S(3 * std::sin(0.4 * k));
    Fault f = Fault::none;
    const S ub = b.limit(v, f);
    CHECK(a.apply(v) == ub);
    CHECK(a.faults() == f);
    CHECK(b.faults() == Fault::none);
  }
}
