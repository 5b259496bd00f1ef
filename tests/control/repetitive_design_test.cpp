#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "magctl/control/pid.hpp"
#include "magctl/control/repetitive.hpp"
#include "magctl/control/repetitive_design.hpp"
#include "magctl/model/presets/mou2002.hpp"
#include "magctl/model/realisation.hpp"
#include "magctl/model/state_space.hpp"
#include "magctl/model/transfer_function.hpp"
#include "support/check.hpp"

using namespace magctl;
using magctl::test::made;
using magctl::test::mentions;

namespace {

constexpr double pi = std::numbers::pi;
namespace mou = presets::mou2002;

PidParams<double> loop_pid() { return {.kp = 0.01, .ki = 20, .sample_time = 1.0 / 4000}; }

/// RMS of e = r − y over each block of 10 periods, the thesis plant as identified (5 states,
/// D = 0, y(k) = C x(k)) under the PI plus the memory, r = 20 sin(2π 50 t) µm.
std::vector<double> block_rms(double kr, int lead, int blocks) {
  auto plant = made(DiscretePlant<double, 5>::make(mou::faithful_state_space<double>()));
  auto rc = made(Repetitive<Pid<double>>::make(made(Pid<double>::make(loop_pid())),
                                              {.period = 80, .gain = kr, .lead = lead}));
  std::vector<double> out;
  double acc = 0;
  for (int k = 0; k < blocks * 800; ++k) {
    const double r = 20 * std::sin(2 * pi * k / 80);
    const double y = plant.model().C().row(0).dot(plant.state());
    (void)plant.step(rc.step(r, y));
    acc += (r - y) * (r - y);
    if ((k + 1) % 800 == 0) {
      out.push_back(std::sqrt(acc / 800));
      acc = 0;
    }
  }
  return out;
}

/// G(e^{jθ}) = B(w)/F(w) w³ at w = e^{−jθ}: the thesis plant written out term by term (the oracle).
std::complex<double> thesis_plant_by_hand(double theta) {
  const std::complex<double> w = std::polar(1.0, -theta);
  return (7.56088 - 7.5816 * w + 0.2708 * w * w) / (1.0 - 1.2872 * w + 0.29768 * w * w) * w * w * w;
}

/// The thesis plant as identification hands it over: the minimal realisation of B/F with its
/// 3-sample dead time, 5 states in a run-time-order model of capacity 8.
template <class S>
DiscreteStateSpace<S, up_to<8>, 1, 1> run_time_order_plant() {
  return made(realise_minimal<8>(mou::transfer_numerator<S>(), mou::transfer_denominator<S>(), mou::transfer_dead_time,
                                 S(1) / S(4000)));
}

}  // namespace

TEST_CASE("pid_response is the PID's steady-state sinusoidal gain", "[repetitive_design]") {
  // Drive a Pid with y = cos(θk), r = 0; in steady state u(k) = −Re(C(e^{jθ}) e^{jθk}) plus the
  // constant the integrator kept from the start, removed by subtracting the mean over a period.
  for (IntegralRule rule : {IntegralRule::trapezoidal, IntegralRule::backward_euler, IntegralRule::forward_euler}) {
    const PidParams<double> p{.kp = 0.4, .ki = 30, .kd = 2e-4, .sample_time = 1.0 / 4000, .filter_tf = 5e-4,
                              .integral_rule = rule};
    auto pid = made(Pid<double>::make(p));
    const int period = 40;
    const double th = 2 * pi / period;
    std::vector<double> u;
    for (int k = 0; k < 4000; ++k) u.push_back(pid.step(0.0, std::cos(th * k)));
    double mean = 0;
    for (int k = 4000 - period; k < 4000; ++k) mean += u[static_cast<std::size_t>(k)] / period;
    const std::complex<double> c = pid_response(p)(th);
    for (int k = 4000 - period; k < 4000; ++k)
      CHECK(u[static_cast<std::size_t>(k)] - mean ==
            Approx(-(c * std::polar(1.0, th * k)).real()).margin(1e-9));
  }
  CHECK(std::isinf(pid_response(loop_pid())(0.0).real()));
}

TEST_CASE("check_repetitive: accepted designs converge, rejected ones diverge, in simulation", "[repetitive_design]") {
  const auto g = mou::faithful_state_space<double>();
  const auto c = pid_response(loop_pid());
  struct Case { double kr; int lead; };
  // The lead matters: without it the 3-sample dead time turns the learning around above ~450 Hz.
  const Case cases[] = {{0.05, 2}, {0.1, 2}, {0.05, 4}, {0.05, 0}, {0.1, 0}, {0.2, 2}, {0.05, 6}};
  int accepted = 0, rejected = 0;
  for (const Case& cs : cases) {
    CAPTURE(cs.kr, cs.lead);
    const RepetitiveParams<double, 1> rc{.period = 80, .gain = cs.kr, .lead = cs.lead};
    auto report = check_repetitive(g, c, rc);
    const std::vector<double> e = block_rms(cs.kr, cs.lead, 8);
    INFO("rms per 10 periods: " << e[0] << " " << e[1] << " " << e[3] << " " << e[7] << " um");
    if (report.ok()) {
      ++accepted;
      INFO("margin " << report.value().margin << " at " << report.value().worst_frequency_hz << " Hz");
      CHECK(report.value().margin > 0);
      CHECK(e[7] < 0.01 * e[0]);  // decays period over period to the level Q leaves
      CHECK(e[7] <= e[3] * 1.05);
      CHECK(report.value().dc_value == Approx(1.0));  // the integrator's DC mode (see the header)
    } else {
      ++rejected;
      INFO(report.error().what());
      CHECK(report.error().code == ErrorCode::unstable);
      CHECK(mentions(report.error(), "Hz"));
      CHECK(e[7] > 3 * e[3]);  // grows period over period
      CHECK(e[3] > e[1]);
    }
  }
  CHECK(accepted == 3);
  CHECK(rejected == 4);
}

TEST_CASE("check_repetitive: a transfer function and its state-space realisation agree", "[repetitive_design]") {
  auto tf = made(TransferFunction<double>::make(mou::transfer_numerator<double>(), mou::transfer_denominator<double>(),
                                               mou::transfer_dead_time));
  const auto c = pid_response(loop_pid());
  const RepetitiveParams<double, 1> rc{.period = 80, .gain = 0.05, .lead = 2};
  RepetitiveDesignOptions<double> o;
  o.sample_rate_hz = 4000;
  const auto a = made(check_repetitive(tf, c, rc, o));
  const auto b = made(check_repetitive(mou::faithful_state_space<double>(), c, rc));
  CHECK(a.margin == Approx(b.margin).margin(1e-9));
  CHECK(a.worst_frequency_hz == Approx(b.worst_frequency_hz).margin(1e-6));
  RepetitiveDesignOptions<double> none;
  CHECK_FALSE(check_repetitive(tf, c, rc, none).ok());  // no sample rate to name Hz with
}

TEST_CASE("suggest_repetitive: the largest gain that keeps the margin, and it converges", "[repetitive_design][long]") {
  const auto g = mou::faithful_state_space<double>();
  const auto c = pid_response(loop_pid());
  const std::array<double, 2> q{0.5, 0.25};
  const auto s = made(suggest_repetitive<double, 1>(g, c, 80.0, q));
  INFO("m = " << s.lead << ", kr = " << s.gain << ", margin " << s.report.margin << " at "
              << s.report.worst_frequency_hz << " Hz");
  // The loop's phase (3 samples of dead time plus the plant's lag) is matched by 2 to 4 samples.
  CHECK(s.lead >= 2);
  CHECK(s.lead <= 4);
  CHECK(s.report.margin >= 0.1 - 1e-9);
  CHECK(s.report.margin < 0.1 + 1e-3);
  const auto path = learning_path<double>(g, c);
  const auto above = made(analyse_repetitive<double, 1>(path, 80.0, s.gain * 1.02, s.lead, q, 4000.0));
  CHECK(above.margin < 0.1);
  const std::vector<double> e = block_rms(s.gain, s.lead, 6);
  CHECK(e[5] < 0.01 * e[0]);

  RepetitiveDesignOptions<double> strict;
  strict.min_margin = 0.5;
  auto no = suggest_repetitive<double, 1>(g, c, 80.0, q, strict);
  REQUIRE_FALSE(no.ok());
  CHECK(no.error().code == ErrorCode::unstable);
  CHECK(mentions(no.error(), "best margin"));
  RepetitiveDesignOptions<double> bad;
  bad.min_margin = 1.5;
  CHECK_FALSE(suggest_repetitive<double, 1>(g, c, 80.0, q, bad).ok());
}

TEST_CASE("check_repetitive works in float", "[repetitive_design]") {
  const auto g = mou::faithful_state_space<float>();
  const PidParams<float> p{.kp = 0.01f, .ki = 20, .sample_time = 1.0f / 4000};
  const auto c = pid_response(p);
  const auto rf = made(check_repetitive(g, c, RepetitiveParams<float, 1>{.period = 80, .gain = 0.05f, .lead = 2}));
  const auto rd = made(check_repetitive(mou::faithful_state_space<double>(), pid_response(loop_pid()),
                                        RepetitiveParams<double, 1>{.period = 80, .gain = 0.05, .lead = 2}));
  CHECK(rf.margin == Approx(rd.margin).margin(1e-4));
  CHECK_FALSE(check_repetitive(g, c, RepetitiveParams<float, 1>{.period = 80, .gain = 0.05f, .lead = 0}).ok());
}

TEST_CASE("A run-time-order plant (realise_minimal<8>): the same learning path and checks as the fixed one",
          "[repetitive_design]") {
  const auto rt = run_time_order_plant<double>();
  REQUIRE(rt.order() == 5);
  const auto g = mou::faithful_state_space<double>();  // fixed 5 states: controllable form + delay chain
  const auto c = pid_response(loop_pid());
  const auto path_rt = learning_path<double>(rt, c);
  const auto path_fixed = learning_path<double>(g, c);
  for (double theta : {pi / 80, 2 * pi / 80, 0.3, 1.0, 2.5, pi}) {
    CAPTURE(theta);
    const std::complex<double> gh = thesis_plant_by_hand(theta);
    const std::complex<double> p = gh / (1.0 + gh * c(theta));  // P = G/(1 + G C)
    CHECK(std::abs(path_rt(theta) - p) <= 1e-10 * std::abs(p));
    CHECK(std::abs(path_rt(theta) - path_fixed(theta)) <= 1e-10 * std::abs(p));
  }
  CHECK(std::abs(path_rt(0.0)) == 0.0);  // the integrator's infinite C at DC
  struct Case { double kr; int lead; };
  const Case cases[] = {{0.05, 2}, {0.1, 2}, {0.05, 4}, {0.05, 0}, {0.1, 0}, {0.2, 2}, {0.05, 6}};
  int accepted = 0;
  for (const Case& cs : cases) {
    CAPTURE(cs.kr, cs.lead);
    const RepetitiveParams<double, 1> rc{.period = 80, .gain = cs.kr, .lead = cs.lead};
    const auto a = check_repetitive(rt, c, rc);  // Hz from the model's own sample time
    const auto b = check_repetitive(g, c, rc);
    REQUIRE(a.ok() == b.ok());
    if (a.ok()) {
      ++accepted;
      CHECK(a.value().margin == Approx(b.value().margin).margin(1e-9));
      CHECK(a.value().worst_frequency_hz == Approx(b.value().worst_frequency_hz).margin(1e-6));
      CHECK(a.value().points == b.value().points);
    } else {
      CHECK(a.error().code == ErrorCode::unstable);
      CHECK(b.error().code == ErrorCode::unstable);
      CHECK(mentions(a.error(), "Hz"));
    }
  }
  CHECK(accepted == 3);  // as the fixed model's, which simulation confirms (test above)
}

TEST_CASE("A run-time-order plant in float: check_repetitive as the fixed one", "[repetitive_design]") {
  const auto rt = run_time_order_plant<float>();
  const auto g = mou::faithful_state_space<float>();
  const PidParams<float> p{.kp = 0.01f, .ki = 20, .sample_time = 1.0f / 4000};
  const auto c = pid_response(p);
  const RepetitiveParams<float, 1> good{.period = 80, .gain = 0.05f, .lead = 2};
  const auto a = made(check_repetitive(rt, c, good));
  const auto b = made(check_repetitive(g, c, good));
  CHECK(a.margin == Approx(b.margin).margin(1e-4));
  CHECK(a.worst_frequency_hz == Approx(b.worst_frequency_hz).margin(1.0));
  const auto bad = check_repetitive(rt, c, RepetitiveParams<float, 1>{.period = 80, .gain = 0.05f, .lead = 0});
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::unstable);
}

TEST_CASE("suggest_repetitive on a run-time-order plant: the fixed one's lead and gain", "[repetitive_design][long]") {
  const auto rt = run_time_order_plant<double>();
  const auto g = mou::faithful_state_space<double>();
  const auto c = pid_response(loop_pid());
  const std::array<double, 2> q{0.5, 0.25};
  RepetitiveDesignOptions<double> o;
  o.grid = 1024;  // a coarser grid than the default: the comparison, not the design, is tested
  const auto a = made(suggest_repetitive<double, 1>(rt, c, 80.0, q, o));
  const auto b = made(suggest_repetitive<double, 1>(g, c, 80.0, q, o));
  INFO("m = " << a.lead << ", kr = " << a.gain << ", margin " << a.report.margin);
  CHECK(a.lead == b.lead);
  CHECK(a.gain == Approx(b.gain).epsilon(1e-6));
  CHECK(a.report.margin == Approx(b.report.margin).margin(1e-6));
  CHECK(a.report.margin >= 0.1 - 1e-9);
  RepetitiveDesignOptions<double> strict = o;
  strict.min_margin = 0.5;
  const auto no = suggest_repetitive<double, 1>(rt, c, 80.0, q, strict);
  REQUIRE_FALSE(no.ok());
  CHECK(no.error().code == suggest_repetitive<double, 1>(g, c, 80.0, q, strict).error().code);
}
