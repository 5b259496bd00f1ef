// Tests of identified models as JSON (magctl/io/model_json.hpp): save then load is bit-exact
// for every model kind, and every malformed file is refused naming the JSON location.
#include <catch2/catch.hpp>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magctl/io/model_json.hpp"

using magctl::ErrorCode;
using magctl::Polynomial;
using magctl::ident::ModelKind;
using magctl::io::IdentifiedModel;
using nlohmann::json;

namespace {

// Doubles from random bit patterns (all exponents, subnormals), plus the awkward ones.
double awkward(std::mt19937_64& rng, int i) {
  static constexpr double fixed[] = {0.1, -0.0, 1e-310, -1.7976931348623157e308, 1.0 / 3.0, 5e-324};
  if (i < 6) return fixed[i];
  while (true) {
    const double v = std::bit_cast<double>(rng());
    if (std::isfinite(v)) return v;
  }
}

Polynomial<double> poly(std::mt19937_64& rng, int n, bool monic, int& k) {
  std::vector<double> c(static_cast<std::size_t>(n));
  for (auto& x : c) x = awkward(rng, k++);
  if (monic) c[0] = 1.0;
  return Polynomial<double>::make(std::span<const double>(c)).value();
}

IdentifiedModel random_model(ModelKind kind, bool intercept, std::mt19937_64& rng) {
  const auto has = magctl::io::polynomials_of(kind);
  IdentifiedModel m;
  int k = 0;
  m.model.kind = kind;
  if (has.a) m.model.a = poly(rng, 3, true, k);
  m.model.b = poly(rng, 4, false, k);
  if (has.c) m.model.c = poly(rng, 2, true, k);
  if (has.d) m.model.d = poly(rng, 3, true, k);
  if (has.f) m.model.f = poly(rng, 2, true, k);
  m.model.nk = 7;
  m.model.diff = kind == ModelKind::arx ? 1 : 0;
  m.intercept_estimated = intercept;
  m.model.intercept = intercept ? awkward(rng, k++) : 0.0;
  m.sample_time = 1.0 / 3000.0;
  const int p = magctl::io::parameter_count(m);
  for (int i = 0; i < p; ++i) m.std_errors.push_back(std::abs(awkward(rng, k++)));
  m.covariance.resize(p, p);
  for (int r = 0; r < p; ++r)
    for (int c = 0; c < p; ++c) m.covariance(r, c) = r == c ? std::abs(awkward(rng, k++)) : awkward(rng, k++);
  return m;
}

bool same_bits(double x, double y) { return std::bit_cast<std::uint64_t>(x) == std::bit_cast<std::uint64_t>(y); }

void check_same_bits(const Polynomial<double>& p, const Polynomial<double>& q) {
  REQUIRE(p.size() == q.size());
  for (magctl::Index i = 0; i < p.size(); ++i) CHECK(same_bits(p[i], q[i]));
}

// The JSON of a valid BJ model with an intercept, p = nb + nc + nd + nf + 1 = 2 + 1 + 1 + 1 + 1 = 6.
json valid() {
  return json::parse(R"({"model": "bj", "a": [1.0], "b": [0.5, 0.25], "c": [1.0, 0.3], "d": [1.0, -0.7],
    "f": [1.0, -0.9], "nk": 2, "diff": 0, "intercept": 0.125, "sample_time": 0.001,
    "std_errors": [0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
    "covariance": [[1,0,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,1,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1]],
    "fit_percent": 93.2, "warnings": ["a tool's extra keys are ignored"]})");
}

std::string refusal(const json& j) {
  auto r = magctl::io::model_from_json(j, "m.json");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::parse_error);
  return std::string(r.error().what());
}

}  // namespace

TEST_CASE("model JSON: every kind round-trips bit-exactly", "[io][json]") {
  std::mt19937_64 rng(2002);
  for (ModelKind kind : {ModelKind::fir, ModelKind::arx, ModelKind::armax, ModelKind::oe, ModelKind::bj}) {
    for (bool intercept : {false, true}) {
      CAPTURE(magctl::ident::to_string(kind), intercept);
      const IdentifiedModel m = random_model(kind, intercept, rng);
      const std::string text = magctl::io::model_to_json(m).dump(2);
      auto back = magctl::io::parse_model_json(text, "rt.json");
      REQUIRE(back.ok());
      const auto& b = back->model;
      CHECK(b.kind == kind);
      check_same_bits(b.a, m.model.a);
      check_same_bits(b.b, m.model.b);
      check_same_bits(b.c, m.model.c);
      check_same_bits(b.d, m.model.d);
      check_same_bits(b.f, m.model.f);
      CHECK(b.nk == 7);
      CHECK(b.diff == m.model.diff);
      CHECK(back->intercept_estimated == intercept);
      CHECK(same_bits(b.intercept, m.model.intercept));
      REQUIRE(back->sample_time.has_value());
      CHECK(same_bits(*back->sample_time, *m.sample_time));
      REQUIRE(back->std_errors.size() == m.std_errors.size());
      for (std::size_t i = 0; i < m.std_errors.size(); ++i) CHECK(same_bits(back->std_errors[i], m.std_errors[i]));
      REQUIRE(back->covariance.rows() == m.covariance.rows());
      REQUIRE(back->covariance.cols() == m.covariance.cols());
      for (magctl::Index i = 0; i < m.covariance.size(); ++i)
        CHECK(same_bits(back->covariance.data()[i], m.covariance.data()[i]));
    }
  }
}

TEST_CASE("model JSON: a model without input (ARIMA) round-trips with b = []", "[io][json]") {
  // What fit_arima returns: kind bj, B = 0 (not a parameter), C the MA and D the AR part.
  IdentifiedModel m;
  m.model.kind = ModelKind::bj;
  m.no_input = true;
  m.model.b = Polynomial<double>::make({0.0}).value();
  m.model.c = Polynomial<double>::monic(std::vector<double>{0.3}).value();
  m.model.d = Polynomial<double>::monic(std::vector<double>{-0.7, 0.1}).value();
  m.model.diff = 1;
  m.intercept_estimated = true;
  m.model.intercept = 0.25;
  m.std_errors = {0.01, 0.02, 0.03, 0.004};  // p = nc + nd + 1 = 4
  const json j = magctl::io::model_to_json(m);
  CHECK(j["b"] == json::array());
  auto back = magctl::io::model_from_json(j, "arima.json");
  REQUIRE(back.ok());
  CHECK(back->no_input);
  CHECK(magctl::io::parameter_count(*back) == 4);
  CHECK(back->model.b.size() == 1);
  CHECK(back->model.b[0] == 0.0);
  check_same_bits(back->model.d, m.model.d);
  CHECK(back->model.diff == 1);

  json other = j;
  other["model"] = "oe";
  other["c"] = json::array({1.0});
  other["d"] = json::array({1.0});
  other["f"] = json::array({1.0, 0.5});
  CHECK(refusal(other) == "m.json: /b: empty: only a bj model may have no input (an ARIMA model, B = 0)");
}

TEST_CASE("model JSON: save_model and load_model through a file; unknowns stay unknown", "[io][json]") {
  IdentifiedModel m;
  m.model.kind = ModelKind::oe;
  m.model.b = Polynomial<double>::make({0.0, 0.5}).value();
  m.model.f = Polynomial<double>::monic(std::vector<double>{-0.8}).value();
  m.model.nk = 1;
  const std::string path = "magctl_model_json_test.json";
  REQUIRE(magctl::io::save_model(path, m).ok());
  auto back = magctl::io::load_model(path);
  std::ifstream in(path);
  const json j = json::parse(in);
  std::remove(path.c_str());
  REQUIRE(back.ok());
  CHECK(j["intercept"].is_null());
  CHECK(j["sample_time"].is_null());
  CHECK(j["std_errors"].is_null());
  CHECK(j["covariance"].is_null());
  CHECK(j["a"] == json::array({1.0}));
  CHECK_FALSE(back->intercept_estimated);
  CHECK_FALSE(back->sample_time.has_value());
  CHECK(back->std_errors.empty());
  CHECK(back->covariance.size() == 0);
  CHECK(back->model.f[1] == -0.8);

  auto missing = magctl::io::load_model("/nonexistent/dir/m.json");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().code == ErrorCode::io_error);
  CHECK(magctl::io::save_model("/nonexistent/dir/m.json", m).error().code == ErrorCode::io_error);
}

TEST_CASE("model JSON: the valid fixture loads, extra keys ignored, optional keys may be absent", "[io][json]") {
  auto r = magctl::io::model_from_json(valid(), "m.json");
  REQUIRE(r.ok());
  CHECK(r->model.kind == ModelKind::bj);
  CHECK(r->model.intercept == 0.125);
  CHECK(magctl::io::parameter_count(*r) == 6);
  json j = valid();
  j.erase("sample_time");
  j.erase("std_errors");
  j.erase("covariance");
  auto q = magctl::io::model_from_json(j, "m.json");
  REQUIRE(q.ok());
  CHECK_FALSE(q->sample_time.has_value());
}

TEST_CASE("model JSON: malformed models are refused naming the JSON location", "[io][json]") {
  auto with = [](const char* pointer, json value) {
    json j = valid();
    j[json::json_pointer(pointer)] = std::move(value);
    return j;
  };
  auto without = [](const char* key) {
    json j = valid();
    j.erase(key);
    return j;
  };
  CHECK(refusal(json::array()) == "m.json: /: expected an object, got array");
  CHECK(refusal(without("b")) == "m.json: /b: missing (a model file needs it)");
  CHECK(refusal(without("intercept")) == "m.json: /intercept: missing (a model file needs it)");
  CHECK(refusal(without("nk")) == "m.json: /nk: missing (a model file needs it)");
  CHECK(refusal(with("/model", "arimax")).rfind("m.json: /model: expected one of", 0) == 0);
  CHECK(refusal(with("/model", 3)).rfind("m.json: /model: expected one of", 0) == 0);
  CHECK(refusal(with("/b/1", "0.25")) == "m.json: /b/1: expected a finite number, got string");
  CHECK(refusal(with("/b", 0.5)) == "m.json: /b: expected an array of numbers, got number");
  CHECK(refusal(with("/c/0", 2.0)) == "m.json: /c/0: the leading coefficient of a monic polynomial must be 1");
  CHECK(refusal(with("/a", json::array({1.0, 0.5}))) == "m.json: /a: a bj model has no A polynomial: expected [1.0]");
  CHECK(refusal(with("/b", std::vector<double>(25, 1.0))).rfind("m.json: /b: 25 coefficients; a model polynomial holds at most 24", 0) == 0);
  CHECK(refusal(with("/nk", -1)) == "m.json: /nk: must be an integer in [0, " + std::to_string(magctl::ident::max_dead_time) + "]");
  CHECK(refusal(with("/nk", 1.5)) == "m.json: /nk: expected an integer, got a fraction");
  CHECK(refusal(with("/nk", true)) == "m.json: /nk: expected an integer, got boolean");
  CHECK(refusal(with("/diff", 3)) == "m.json: /diff: must be an integer in [0, 2]");
  CHECK(refusal(with("/intercept", "0")) == "m.json: /intercept: expected a finite number, got string");
  CHECK(refusal(with("/sample_time", 0.0)) == "m.json: /sample_time: must be > 0 (seconds per sample)");
  CHECK(refusal(with("/sample_time", -1e-3)) == "m.json: /sample_time: must be > 0 (seconds per sample)");
  CHECK(refusal(with("/std_errors", std::vector<double>(5, 0.1))).rfind("m.json: /std_errors: 5 values, expected 6", 0) == 0);
  CHECK(refusal(with("/std_errors/3", -0.1)) == "m.json: /std_errors/3: a standard error must be >= 0");
  CHECK(refusal(with("/covariance", json::array())).rfind("m.json: /covariance: 0 rows, expected 6", 0) == 0);
  CHECK(refusal(with("/covariance/2", json::array({0, 0, 1}))) == "m.json: /covariance/2: 3 values, expected 6");
  CHECK(refusal(with("/covariance/4/4", -1.0)) == "m.json: /covariance/4/4: a variance must be >= 0");
  CHECK(refusal(with("/covariance/1/0", nullptr)) == "m.json: /covariance/1/0: expected a finite number, got null");
  // Without the intercept p = 5: the valid file's 6 standard errors disagree.
  CHECK(refusal(with("/intercept", nullptr)).rfind("m.json: /std_errors: 6 values, expected 5", 0) == 0);
}

TEST_CASE("model JSON: non-finite numbers and broken syntax are refused", "[io][json]") {
  // JSON has no NaN or infinity; nlohmann's reader refuses 1e999 (it would overflow).
  std::string text = valid().dump();
  const auto at = text.find("0.125");
  REQUIRE(at != std::string::npos);
  text.replace(at, 5, "1e999");
  auto big = magctl::io::parse_model_json(text, "m.json");
  REQUIRE_FALSE(big.ok());
  const std::string why = std::string(big.error().what());
  CHECK(why.rfind("m.json:1:", 0) == 0);
  CHECK(why.find("not valid JSON: unexpected '1e999") != std::string::npos);

  auto broken = magctl::io::parse_model_json("{\n  \"model\": \"arx\",\n  \"a\": [1.0,, 2]\n}", "m.json");
  REQUIRE_FALSE(broken.ok());
  CHECK(broken.error().code == ErrorCode::parse_error);
  CHECK(std::string(broken.error().what()).rfind("m.json:3:13: not valid JSON", 0) == 0);
  auto empty = magctl::io::parse_model_json("", "m.json");
  REQUIRE_FALSE(empty.ok());
  CHECK(std::string(empty.error().what()).rfind("m.json:1:1: not valid JSON", 0) == 0);
}
