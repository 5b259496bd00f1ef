// The end-to-end example checked against what can be computed without it: the rig's true
// frequency response, the minimal order derived by hand, and the closed-loop error of the
// suggested PID predicted from the true plant's frequency response.
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <filesystem>
#include <numbers>

#include "pipeline.hpp"

using namespace magctl;
namespace pl = magctl::pipeline;

namespace {

using cd = std::complex<double>;

// Σ c_i w^i with w = z⁻¹.
cd poly(const std::vector<double>& c, cd w) {
  cd acc = 0, p = 1;
  for (double v : c) {
    acc += v * p;
    p *= w;
  }
  return acc;
}

// The rig's (or a model's) G(z) = z⁻ⁿᵏ B/F at f Hz.
cd response(const std::vector<double>& b, const std::vector<double>& f, int nk, double hz) {
  const cd w = std::polar(1.0, -2 * std::numbers::pi * hz * pl::sample_time_s);
  return std::pow(w, nk) * poly(b, w) / poly(f, w);
}

// The positional PID of the suggestion (trapezoidal integral, Tustin-filtered derivative,
// b = c = 1) as a discrete transfer function, written out from docs/control.md's equations.
cd pid_response(const PidParams<double>& p, double hz) {
  const double T = p.sample_time;
  const cd w = std::polar(1.0, -2 * std::numbers::pi * hz * T);
  double tf = p.filter_tf;
  if (p.filter_n > 0 && p.kp > 0) tf = p.kd / (p.kp * p.filter_n);
  cd c = p.kp + p.ki * T / 2 * (1.0 + w) / (1.0 - w);
  if (p.kd > 0) {
    if (tf == 0) {
      c += p.kd / T * (1.0 - w);
    } else {
      const double ad = (2 * tf - T) / (2 * tf + T), bd = 2 * p.kd / (2 * tf + T);
      c += bd * (1.0 - w) / (1.0 - ad * w);
    }
  }
  return c;
}

}  // namespace

TEST_CASE("The pipeline on the Box-Jenkins rig and on the thesis's model", "[examples][pipeline]") {
  const std::filesystem::path dir = std::filesystem::current_path() / "pipeline_test_out";
  std::filesystem::create_directories(dir);
  for (const pl::Rig& rig : {pl::bj_rig(), pl::thesis_rig()}) {
    CAPTURE(rig.name);
    auto rep = pl::run(rig, dir);
    if (!rep) FAIL(std::string(rep.error().what()));
    pl::print(*rep, rig, stdout);

    // The identified model's response at DC and at the 50 Hz of the task: within 1 % of the
    // truth (16 000 samples of a ±1 V binary input against 0.02–0.05 µm of noise).
    auto den = multiply(rep->identified.a, rep->identified.f);
    REQUIRE(den.ok());
    std::vector<double> bi, fi;
    for (int i = 0; i < int(rep->identified.b.size()); ++i) bi.push_back(rep->identified.b[i]);
    for (int i = 0; i < int(den->size()); ++i) fi.push_back((*den)[i]);
    for (double hz : {0.0, 50.0}) {
      const cd truth = response(rig.b, rig.f, rig.nk, hz);
      const cd model = response(bi, fi, rep->identified.nk, hz);
      CAPTURE(hz, std::abs(truth), std::abs(model));
      CHECK(std::abs(model - truth) < 0.01 * std::abs(truth));
    }
    CHECK(rep->fit_percent > 95);

    // Minimal order max(nf, nk + nb − 1), derived by hand: BJ rig max(2, 2 + 2 − 1) = 3,
    // thesis max(2, 3 + 3 − 1) = 5.
    CHECK(rep->states == (rig.name == "thesis" ? 5 : 3));

    // The suggested PID on the true plant: the loop u(k) = C (r(k) − y(k−1)), y = G u gives
    // E/R = 1 − G C / (1 + z⁻¹ G C); its magnitude at 50 Hz times the RMS of r predicts the
    // steady-state RMS error (the 0.02 µm measurement noise adds at most a few 0.01 µm).
    const cd G = response(rig.b, rig.f, rig.nk, pl::frequency_hz);
    const cd C = pid_response(rep->pid.params, pl::frequency_hz);
    const cd w = std::polar(1.0, -2 * std::numbers::pi * pl::frequency_hz * pl::sample_time_s);
    const double predicted = std::abs(1.0 - G * C / (1.0 + w * G * C)) * pl::amplitude_um / std::sqrt(2.0);
    CAPTURE(rep->rms_pid, predicted);
    CHECK(rep->rms_pid == Approx(predicted).epsilon(0.03).margin(0.03));
    CHECK(rep->pid.closed_loop_radius < 1);

    // The suggested sliding mode with its observer: stable, and well below the PID and the
    // uncontrolled error (its stated target here: ≤ 2 % of the amplitude, RMS).
    CHECK(rep->rms_smc < 0.02 * pl::amplitude_um);
    CHECK(rep->rms_smc < rep->rms_pid);
  }
}

TEST_CASE("The pipeline refuses a model it cannot realise, with the reason", "[examples][pipeline]") {
  ident::PolyModel<double> m;
  m.kind = ident::ModelKind::oe;
  m.b = Polynomial<double>::make({0.0, 0.0}).value();
  m.f = Polynomial<double>::make({1.0, -0.5}).value();
  m.nk = 1;
  auto truth = pl::rig_from_model(m, "zero");
  REQUIRE(truth.ok());
  auto rep = pl::control(*truth, m, pl::sample_time_s);
  REQUIRE_FALSE(rep.ok());
  CHECK_THAT(std::string(rep.error().what()), Catch::Contains("B(q) is zero"));
}

TEST_CASE("The record and the model replace old files whole, never truncating them in place", "[examples][pipeline]") {
  const std::filesystem::path dir = std::filesystem::current_path() / "pipeline_test_replace";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto old_file = [](const std::filesystem::path& p) {
    std::FILE* f = std::fopen(p.c_str(), "w");
    REQUIRE(f != nullptr);
    for (int i = 0; i < 1000; ++i) std::fprintf(f, "old line %d\n", i);
    std::fclose(f);
  };
  // A reader that opened the old file before (a plotting script, a copy in progress) still reads
  // all of it: the new file is written beside it and renamed over its name.
  const auto reads_old_whole = [](std::FILE* reader) {
    char line[64];
    int lines = 0;
    while (std::fgets(line, sizeof line, reader) != nullptr) {
      if (std::string(line) != "old line " + std::to_string(lines) + "\n") return false;
      ++lines;
    }
    return lines == 1000;
  };
  const std::filesystem::path csv = dir / "rig-record.csv", json = dir / "rig-model.json";
  old_file(csv);
  old_file(json);
  std::FILE* csv_reader = std::fopen(csv.c_str(), "r");
  std::FILE* json_reader = std::fopen(json.c_str(), "r");
  REQUIRE(csv_reader != nullptr);
  REQUIRE(json_reader != nullptr);

  REQUIRE(pl::write_record(pl::bj_rig(), csv.string(), 2000, 1).ok());
  io::IdentifiedModel m;
  m.model.kind = ident::ModelKind::oe;
  m.model.b = Polynomial<double>::make({1.0, 0.5}).value();
  m.model.f = Polynomial<double>::make({1.0, -0.5}).value();
  m.model.nk = 1;
  REQUIRE(pl::write_model(json.string(), m).ok());

  CHECK(reads_old_whole(csv_reader));
  CHECK(reads_old_whole(json_reader));
  std::fclose(csv_reader);
  std::fclose(json_reader);
  auto table = io::read_csv(csv.string(), {.columns = {"u", "y"}});
  REQUIRE(table.ok());
  CHECK(table->rows() == 2000);
  auto loaded = io::load_model(json.string());
  REQUIRE(loaded.ok());
  CHECK(loaded->model.nk == 1);
  for (const auto& e : std::filesystem::directory_iterator(dir))
    CHECK(e.path().filename().string().find(".tmp") == std::string::npos);

  SECTION("a record that cannot be written is an error naming the file") {
    auto st = pl::write_record(pl::bj_rig(), (dir / "no-such-dir" / "r.csv").string(), 10, 1);
    REQUIRE_FALSE(st.ok());
    CHECK_THAT(std::string(st.error().what()), Catch::Contains("no-such-dir/r.csv"));
  }
}
