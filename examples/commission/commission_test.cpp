// The timing rule across loop delays 0–3 (docs/timing.md), the controller file's round trip and
// refusals. Expectations from the rig's own equations: a plant whose difference equation is
// y(t) = B/A u(t) (b0 ≠ 0), behind d samples of transport delay, reports at the end of period k
// the value computed from u(k − d); under the rule (row k: u(k) and the measurement received
// before it) the records hold y(k) = B/A u(k − 1 − d): nk = 1 + d, the same A and B.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>
#include <string>

#include "magctl/commission/procedure.hpp"
#include "magctl/io/controller_file.hpp"

#include "sim_rig.hpp"
#include "tool.hpp"

namespace {

using namespace magctl::commission;

std::string rig_json(int delay) {
  return R"({"name": "linear", "sample_rate_hz": 10000,
             "plant": {"type": "transfer_function", "num": [0.2, 0.1], "den": [1, -1.2, 0.5]},
             "noise": {"std_um": 0.001, "seed": 5}, "delay_samples": )" +
         std::to_string(delay) + R"(, "u_min": -5, "u_max": 5})";
}

SpecReference sine(double amplitude, double f, double fs) {
  magctl::commission::tool::Failure fail;
  nlohmann::json j = {{"type", "sine"}, {"amplitude_um", amplitude}, {"frequency_hz", f}};
  auto r = magctl::commission::tool::make_reference(j, fs, "", "test", fail);
  REQUIRE(r);
  return *r;
}

}  // namespace

TEST_CASE("timing rule: a record's model has nk = 1 + d, and the commissioned loop tracks at the floor, d = 0 … 3") {
  for (int d = 0; d <= 3; ++d) {
    INFO("loop delay " << d);
    auto rig = SimRig::from_text(rig_json(d), "linear.json");
    REQUIRE(rig);
    Spec spec;
    spec.references.push_back(sine(2, 50, 10000));
    auto c = commission(**rig, spec);
    REQUIRE(c);
    REQUIRE(c->outcome == Commissioning::Outcome::written);
    for (const auto& id : c->identifications) {
      CHECK(id.fir_delay == 1 + d);
      CHECK(id.model.nk == 1 + d);
    }
    // The design model's A and B are the plant's (noise 0.001 on a ±1.5 um excitation).
    const auto& m = c->identifications[c->chosen_level].model;
    REQUIRE(m.a.size() >= 3);
    CHECK(m.dc_gain() == Approx(0.3 / 0.3).epsilon(0.02));
    // Tracking with the written controller: steady error at the noise floor (σ = 0.001 um on a
    // 2 um amplitude is 0.05 %; the memory's Q passes part of it: ≤ 0.2 %).
    const auto& v = c->verification.back();
    CHECK(v.metrics.steady.rms_percent < 0.2);
    CHECK_FALSE(v.metrics.guard_tripped);
  }
}

TEST_CASE("an actuator whose output falls with the command is commissioned with negative gains") {
  auto rig = SimRig::from_text(R"({"name": "inverted", "sample_rate_hz": 10000,
             "plant": {"type": "transfer_function", "num": [-0.2, -0.1], "den": [1, -1.2, 0.5]},
             "noise": {"std_um": 0.001, "seed": 5}, "delay_samples": 1, "u_min": -5, "u_max": 5})",
                               "inverted.json");
  REQUIRE(rig);
  Spec spec;
  spec.references.push_back(sine(2, 50, 10000));
  auto c = commission(**rig, spec);
  REQUIRE(c);
  REQUIRE(c->outcome == Commissioning::Outcome::written);
  CHECK(c->identifications[c->chosen_level].model.dc_gain() == Approx(-1).epsilon(0.02));
  CHECK(c->feedback.kp <= 0);
  CHECK(c->feedback.ki_alone <= 0);
  CHECK(c->verification.back().metrics.steady.rms_percent < 0.2);
}

TEST_CASE("controller file: what to_json writes, load_controller_file reads back") {
  magctl::io::ControllerFile f;
  f.sample_rate_hz = 4000;
  f.u_min = -4;
  f.u_max = 4;
  f.u_bias = -0.5;
  f.y_min = -120;
  f.y_max = 90;
  f.kp = 0.01;
  f.kp_alone = 0.003;
  f.ki_alone = 0.002;
  f.memory = true;
  f.lead = 7;
  f.filter = {0.5, -0.25, 0.125};
  f.q.assign(17, 0.0);
  f.q[0] = 0.5;
  f.q[1] = 0.25;
  f.memory_limit = 8;
  f.guard_floor = 1e-3;
  const std::string text = magctl::io::to_json(f).dump();
  auto g = magctl::io::load_controller_file(text, "c.json");
  REQUIRE(g);
  CHECK(g->sample_rate_hz == f.sample_rate_hz);
  CHECK(g->u_bias == f.u_bias);
  CHECK(g->y_min == f.y_min);
  CHECK(g->kp == f.kp);
  CHECK(g->ki_alone == f.ki_alone);
  CHECK(g->filter == f.filter);
  CHECK(g->q == f.q);
  CHECK(g->lead == f.lead);
  CHECK(g->guard_floor == f.guard_floor);
  // The period is the reference's: 4000 / 50 = 80 samples.
  auto p = magctl::io::controller_params_for<16384, 32, 16>(*g, 50);
  REQUIRE(p);
  CHECK(p->memory);
  CHECK(p->period == 80);
  // A reference whose period is shorter than the memory's taps: a whole multiple (4000/400 = 10 → 40).
  auto p2 = magctl::io::controller_params_for<16384, 32, 16>(*g, 400);
  REQUIRE(p2);
  CHECK(p2->period == 40);
  // No period: the feedback without the memory.
  auto p0 = magctl::io::controller_params_for<16384, 32, 16>(*g, 0);
  REQUIRE(p0);
  CHECK_FALSE(p0->memory);
  CHECK(p0->kp == f.kp_alone);
  CHECK(p0->ki == f.ki_alone);
}

TEST_CASE("controller file: refusals name the JSON pointer") {
  magctl::io::ControllerFile f;
  f.sample_rate_hz = 4000;
  f.u_min = -4;
  f.u_max = 4;
  f.memory = true;
  f.filter = {1};
  f.q.assign(17, 0.0);
  f.q[0] = 1;
  const auto good = magctl::io::to_json(f);
  const auto refused = [](nlohmann::json j, const std::string& expect) {
    auto r = magctl::io::load_controller_file(j.dump(), "c.json");
    REQUIRE_FALSE(r);
    CHECK_THAT(std::string(r.error().what()), Catch::Contains(expect));
  };
  auto j = good;
  j["memory"]["gaurd"] = 1;
  refused(j, "c.json: /memory/gaurd: unknown key");
  j = good;
  j["format"] = "magctl-controller/0";
  refused(j, "/format: must be");
  j = good;
  j["timing"] = "other";
  refused(j, "/timing");
  j = good;
  j["limits"]["u_min"] = 5;
  refused(j, "/limits: u_min must be < u_max");
  j = good;
  j["memory"]["q"][3] = "x";
  refused(j, "/memory/q/3: must be a number");
  j = good;
  j["feedback"].erase("kp");
  refused(j, "/feedback: missing required key \"kp\"");
  j = good;
  j["memory"]["period"] = 80;
  refused(j, "/memory/period: must be \"reference\"");
  CHECK_FALSE(magctl::io::load_controller_file("{not json", "c.json"));
  // Q(1) > 1 passes the shape but not the controller's rules.
  j = good;
  j["memory"]["q"][1] = 0.5;
  auto loaded = magctl::io::load_controller_file(j.dump(), "c.json");
  REQUIRE(loaded);
  CHECK_FALSE(magctl::io::controller_params_for<16384, 32, 16>(*loaded, 50));
}

TEST_CASE("memory target: a reference's tones and the harmonics a hysteresis loop adds to them") {
  using namespace magctl::commission;
  // 20 um at 200 Hz sampled at 4 kHz, 10 whole periods: tone 1 only.
  const double w0 = 2 * std::numbers::pi * 200 / 4000;
  std::vector<double> x(200);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = 5 + 20 * std::sin(w0 * static_cast<double>(k));
  const auto t = memory_target(x, w0, 400);
  REQUIRE(t.weight.size() == 9);  // harmonics 1 … 9 lie below the Nyquist angle (10 w0 = pi)
  CHECK(t.weight[0] == Approx(1.0).epsilon(1e-9));          // R1 / A
  CHECK(t.weight[1] == Approx(0.1 / 4).epsilon(1e-9));      // 10 % of the tone over k^2
  CHECK(t.weight[2] == Approx(0.1 / 9).epsilon(1e-9));
  CHECK(t.weight[8] == Approx(0.1 / 81).epsilon(1e-9));
  // Two tones 6 at f0 and 3 at 3 f0: harmonic 3 holds the second tone and the first's distortion.
  std::vector<double> y(400);
  const double v0 = 2 * std::numbers::pi * 10 / 4000;
  for (std::size_t k = 0; k < y.size(); ++k)
    y[k] = 6 * std::sin(v0 * static_cast<double>(k)) + 3 * std::sin(3 * v0 * static_cast<double>(k));
  double lo = 1e9, hi = -1e9;
  for (double v : y) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  const double a = 0.5 * (hi - lo);
  const auto u = memory_target(y, v0, 20);
  CHECK(u.weight[0] == Approx(6 / a).epsilon(1e-9));
  CHECK(u.weight[2] == Approx((3 + 0.1 * 6 / 9) / a).epsilon(1e-9));
  CHECK(u.weight[5] == Approx((0.1 * 6 / 36 + 0.1 * 3 / 4) / a).epsilon(1e-9));  // 6 = 6·1 = 2·3
}

TEST_CASE("predicted residual: no memory leaves the error the feedback leaves; an exact inverse with Q = 1 removes it") {
  using namespace magctl::commission;
  LinearModel m;  // y(k) = 0.5 u(k − 1): P = G/(1 + G kp) = 0.5 z^-1 / (1 + 0.5 kp z^-1)
  m.a = {1.0};
  m.b = {0.5};
  m.nk = 1;
  MemoryTarget t;
  t.omega0 = 0.2;
  t.weight = {0.3, 0.04};
  t.periods = 1e6;
  const std::vector<double> q_one = {1.0, 0.0};  // Q = 1 (half taps q0, q1)
  // No memory (Q = 0): each harmonic keeps its weight: sqrt((0.3² + 0.04²)/2).
  CHECK(predicted_residual(m, 0.0, 0.0, {1.0}, 0, {0.0, 0.0}, {t}) == Approx(std::sqrt((0.09 + 0.0016) / 2)));
  // A memory that does not contract (Q = 1, L = 0) is never chosen: a large penalty.
  CHECK(predicted_residual(m, 0.0, 0.0, {0.0}, 0, q_one, {t}) > 100);
  // kp = 0: P = 0.5 z^-1, L = 2 with lead 1 inverts it exactly: kr = 1 leaves nothing.
  CHECK(predicted_residual(m, 0.0, 0.0, {2.0}, 1, q_one, {t}) == Approx(0.0).margin(1e-12));
  // Q = 0.5 flat, kr = 0.5: per harmonic |1 − Q| / |1 − Q (1 − kr)| = 0.5 / 0.75.
  const std::vector<double> q_half = {0.5, 0.0};
  CHECK(predicted_residual(m, 0.0, 0.0, {1.0}, 1, q_half, {t}) ==
        Approx(std::sqrt((0.09 + 0.0016) / 2) * (0.5 / 0.75)));
}

TEST_CASE("controller file: the adaptation section round-trips and bad values are refused by pointer") {
  magctl::io::ControllerFile f;
  f.sample_rate_hz = 4000;
  f.u_min = -4;
  f.u_max = 4;
  f.memory = true;
  f.filter = {1};
  f.q.assign(17, 0.0);
  f.q[0] = 1;
  magctl::io::AdaptationFile a;
  a.a = {1, -0.3, 0.1};
  a.b = {1.9, 2.7, 0.8};
  a.nk = 2;
  a.forgetting = 0.9995;
  a.update_every = 200;
  a.warmup = 4000;
  a.min_power = 0.0123;
  a.reference_gain = 1;
  a.min_ratio = 0.25;
  a.max_ratio = 4;
  f.adaptation = a;
  auto g = magctl::io::load_controller_file(magctl::io::to_json(f).dump(), "c.json");
  REQUIRE(g);
  REQUIRE(g->adaptation);
  CHECK(g->adaptation->a == a.a);
  CHECK(g->adaptation->b == a.b);
  CHECK(g->adaptation->nk == 2);
  CHECK(g->adaptation->min_power == a.min_power);
  CHECK(g->adaptation->max_ratio == 4);
  auto p = magctl::io::adaptation_params_for<8, 16>(*g->adaptation);
  REQUIRE(p);
  CHECK(p->na == 2);
  CHECK(p->nb == 3);
  CHECK(p->reference_gain == 1);
  auto params = magctl::io::controller_params_for<16384, 32, 16>(*g, 50);
  REQUIRE(params);
  CHECK(magctl::io::HostAdaptiveController::make_unique(*params, *p));

  auto j = magctl::io::to_json(f);
  j["adaptation"]["model"]["a"][0] = 2;
  auto bad = magctl::io::load_controller_file(j.dump(), "c.json");
  REQUIRE_FALSE(bad);
  CHECK_THAT(std::string(bad.error().what()), Catch::Contains("/adaptation/model/a/0"));
  j = magctl::io::to_json(f);
  j["adaptation"]["forgetting"] = 0.5;
  bad = magctl::io::load_controller_file(j.dump(), "c.json");
  REQUIRE_FALSE(bad);
  CHECK_THAT(std::string(bad.error().what()), Catch::Contains("/adaptation") && Catch::Contains("forgetting"));
  j = magctl::io::to_json(f);
  j["adaptation"].erase("min_power");
  bad = magctl::io::load_controller_file(j.dump(), "c.json");
  REQUIRE_FALSE(bad);
  CHECK_THAT(std::string(bad.error().what()), Catch::Contains("min_power"));
  j = magctl::io::to_json(f);
  j["adaptation"]["gain"] = 1;
  bad = magctl::io::load_controller_file(j.dump(), "c.json");
  REQUIRE_FALSE(bad);
  CHECK_THAT(std::string(bad.error().what()), Catch::Contains("/adaptation"));
}
