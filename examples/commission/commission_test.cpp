// The timing rule across loop delays 0–3 (docs/timing.md), the controller file's round trip and
// refusals. Expectations from the rig's own equations: a plant whose difference equation is
// y(t) = B/A u(t) (b0 ≠ 0), behind d samples of transport delay, reports at the end of period k
// the value computed from u(k − d); under the rule (row k: u(k) and the measurement received
// before it) the records hold y(k) = B/A u(k − 1 − d): nk = 1 + d, the same A and B.
#include <catch2/catch.hpp>

#include <cmath>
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
