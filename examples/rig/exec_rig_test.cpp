// The exec rig (exec_rig.hpp) against the protocol's rules (docs/rig-protocol.md): the header
// and reply grammars alone, then every refusal and fault against magctl-rig-misbehaving, with
// the message checked for the sample and what went wrong, bounded times and no child left
// behind; then the Bouc–Wen rig against its model written out here in closed form.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "exec_rig.hpp"

using namespace magctl::commission;
using magctl::ErrorCode;

namespace {

const std::string misbehaving = std::string("'") + MAGCTL_RIG_MISBEHAVING + "'";
const std::string bouc_wen = std::string("'") + MAGCTL_RIG_BOUC_WEN + "'";

bool contains(std::string_view text, std::string_view part) { return text.find(part) != std::string_view::npos; }

/// No child of this process is left, running or zombie.
bool no_children() {
  int status = 0;
  return waitpid(-1, &status, WNOHANG) == -1 && errno == ECHILD;
}

/// `pid` is no child of ours any more (it was reaped).
bool reaped(pid_t pid) {
  int status = 0;
  return waitpid(pid, &status, WNOHANG) == -1 && errno == ECHILD;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The replies of a rig to `commands` (every apply must succeed).
std::vector<double> run(const std::string& command, const std::vector<double>& commands) {
  auto rig = ExecRig::start(command);
  REQUIRE(rig.ok());
  std::vector<double> y;
  y.reserve(commands.size());
  for (const double u : commands) {
    auto r = (*rig)->apply(u);
    REQUIRE(r.ok());
    y.push_back(*r);
  }
  return y;
}

}  // namespace

TEST_CASE("rig reply grammar: finite decimals, nan is a sensor failure, the rest is refused") {
  struct Ok {
    const char* text;
    double value;
  };
  for (const Ok& c : {Ok{"1.5", 1.5}, Ok{"-3e-2", -0.03}, Ok{" 2 ", 2.0}, Ok{"\t7\r", 7.0}, Ok{"+4", 4.0}, Ok{"5.", 5.0},
                      Ok{".25", 0.25}, Ok{"-0", 0.0}, Ok{"0.10000000000000001", 0.1}, Ok{"1e300", 1e300},
                      Ok{"4.9406564584124654e-324", 4.9406564584124654e-324}}) {
    INFO(c.text);
    const auto v = parse_rig_reply(c.text);
    REQUIRE(v.has_value());
    CHECK(*v == c.value);
  }
  for (const char* text : {"nan", "NaN", "NAN", "-nan", "+nan", " nan\r"}) {
    INFO(text);
    const auto v = parse_rig_reply(text);
    REQUIRE(v.has_value());
    CHECK(std::isnan(*v));
  }
  for (const char* text : {"", " ", "\r", "abc", "inf", "-inf", "infinity", "1e400", "-1e400", "1e-400", "1.5x", "1 2", "++1",
                           "+-1", "--1", "0x10", "nan(1)", "nanx", "1e", "1,5", "+", "-", "."}) {
    INFO('"' << text << '"');
    CHECK_FALSE(parse_rig_reply(text).has_value());
  }
}

TEST_CASE("rig header: the required keys, the defaults, extra keys ignored") {
  auto minimal = parse_rig_header(R"({"protocol": "magctl-rig/1", "sample_rate_hz": 5000, "u_min": -2, "u_max": 3.5})");
  REQUIRE(minimal.ok());
  CHECK(minimal->sample_rate_hz == 5000);
  CHECK(minimal->u_min == -2);
  CHECK(minimal->u_max == 3.5);
  CHECK(minimal->u_unit == "V");
  CHECK(minimal->y_unit == "um");
  CHECK(minimal->name.empty());

  auto full = parse_rig_header(
      R"( {"name": "stack", "u_unit": "mA", "y_unit": "nm", "protocol": "magctl-rig/1", "sample_rate_hz": 2.5e4,)"
      R"( "u_min": 0, "u_max": 150, "serial": 12, "notes": {"a": [1, null]}} )"
      "\r");
  REQUIRE(full.ok());
  CHECK(full->name == "stack");
  CHECK(full->u_unit == "mA");
  CHECK(full->y_unit == "nm");
  CHECK(full->sample_rate_hz == 25000);
}

TEST_CASE("rig header: each refusal names the key and the rule") {
  struct Bad {
    std::string text;
    std::string fragment;
  };
  const std::string p = R"("protocol": "magctl-rig/1")";
  const std::vector<Bad> cases{
      {"hello", "the first line is not valid JSON: \"hello\""},
      {"", "not valid JSON"},
      {"{\"protocol\": \"magctl-rig/1\",", "not valid JSON"},
      {"[1, 2]", "not a JSON object: \"[1, 2]\""},
      {std::string(30000, '[') + std::string(30000, ']'), "not a JSON object"},  // deep, not a crash
      {"\"magctl-rig/1\"", "not a JSON object"},
      {R"({"sample_rate_hz": 1000, "u_min": 0, "u_max": 1})", "required key \"protocol\" is missing"},
      {R"({"protocol": 1, "sample_rate_hz": 1000, "u_min": 0, "u_max": 1})", "\"protocol\" must be a string, not number"},
      {R"({"protocol": "magctl-rig/2", "sample_rate_hz": 1000, "u_min": 0, "u_max": 1})",
       "protocol \"magctl-rig/2\" is not \"magctl-rig/1\""},
      {"{" + p + R"(, "u_min": 0, "u_max": 1})", "required key \"sample_rate_hz\" is missing"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_max": 1})", "required key \"u_min\" is missing"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0})", "required key \"u_max\" is missing"},
      {"{" + p + R"(, "sample_rate_hz": "1000", "u_min": 0, "u_max": 1})", "\"sample_rate_hz\" must be a number, not string"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": true, "u_max": 1})", "\"u_min\" must be a number, not boolean"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0, "u_max": null})", "\"u_max\" must be a number, not null"},
      {"{" + p + R"(, "sample_rate_hz": 0, "u_min": 0, "u_max": 1})", "rig: header: sample_rate_hz = 0 must be finite and > 0"},
      {"{" + p + R"(, "sample_rate_hz": -10, "u_min": 0, "u_max": 1})", "sample_rate_hz = -10 must be finite and > 0"},
      // JSON numbers beyond double's range: nlohmann's parser refuses them (never inf).
      {"{" + p + R"(, "sample_rate_hz": 1e400, "u_min": 0, "u_max": 1})", "not valid JSON"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": -1e999, "u_max": 1})", "not valid JSON"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 5, "u_max": 5})", "rig: header: u_min = 5 must be < u_max = 5"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 6, "u_max": 5})", "u_min = 6 must be < u_max = 5"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0, "u_max": 1, "name": 5})", "\"name\" must be a string, not number"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0, "u_max": 1, "u_unit": null})", "\"u_unit\" must be a string, not null"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0, "u_max": 1, "y_unit": ["um"]})", "\"y_unit\" must be a string, not array"},
      {"{" + p + R"(, "sample_rate_hz": 1000, "u_min": 0, "u_max": 1, "name": ")" + std::string(70000, 'x') + "\"}",
       "longer than 65536 bytes"},
  };
  for (const Bad& c : cases) {
    INFO(c.text.substr(0, 200));
    auto r = parse_rig_header(c.text);
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(std::string(r.error().what()), Catch::Contains(c.fragment));
    CHECK_THAT(std::string(r.error().what()), Catch::StartsWith("rig: header: "));
  }
}

TEST_CASE("exec rig: a well-behaved rig round-trips every command exactly and exits 0 at EOF") {
  pid_t pid = -1;
  {
    auto rig = ExecRig::start(misbehaving);
    REQUIRE(rig.ok());
    pid = (*rig)->pid();
    const RigInfo& info = (*rig)->info();
    CHECK(info.sample_rate_hz == 1000);
    CHECK(info.u_min == -10);
    CHECK(info.u_max == 10);
    CHECK(info.name == "misbehaving");
    // The rig echoes what it read: the shortest round-trip decimal must come back bit for bit.
    for (const double u : {0.1, 1.0 / 3.0, -7.123456789012345e-5, 9.999999999999998, -0.0, 5e-11}) {
      auto y = (*rig)->apply(u);
      REQUIRE(y.ok());
      CHECK(*y == u);
    }
    // Below 10⁻¹² of the span (20 V here: 2e-11) a command is written as 0.
    for (const double u : {5e-324, 2.2250738585072014e-308, -1e-12}) {
      auto y = (*rig)->apply(u);
      REQUIRE(y.ok());
      CHECK(*y == 0.0);
    }
    // The tool clips before sending; a non-finite command becomes the rest command 0.
    CHECK(*(*rig)->apply(25.0) == 10.0);
    CHECK(*(*rig)->apply(-1e300) == -10.0);
    CHECK(*(*rig)->apply(std::nan("")) == 0.0);
    CHECK((*rig)->samples() == 12);
    CHECK((*rig)->seconds() == Approx(0.012));
    CHECK_FALSE((*rig)->faulted());
  }
  CHECK(reaped(pid));
  CHECK(no_children());
}

TEST_CASE("exec rig: commands are plain decimals, never an exponent (a strict rig accepts every one)") {
  auto rig = ExecRig::start(misbehaving + " --decimal-only");
  REQUIRE(rig.ok());
  for (const double u : {7.5e-05, -1.25e-7, 1e-10, 9.75, -10.0, 0.0, 3e-30, 1.0 / 7.0}) {
    auto y = (*rig)->apply(u);
    REQUIRE(y.ok());  // the rig exits 2 on "7.5e-05"
    CHECK(*y == (std::abs(u) < 2e-11 ? 0.0 : u));
  }
}

TEST_CASE("exec rig: start refuses bad options and bad headers with the key named, and reaps the rig") {
  SECTION("options") {
    auto r = ExecRig::start(misbehaving, {.reply_timeout_s = 0});
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("reply_timeout_s = 0 must be finite and > 0"));
    auto e = ExecRig::start(misbehaving, {.reply_timeout_s = 1, .exit_timeout_s = -1});
    REQUIRE_FALSE(e.ok());
    CHECK_THAT(std::string(e.error().what()), Catch::Contains("exit_timeout_s = -1 must be finite and >= 0"));
    CHECK(no_children());
  }
  SECTION("headers") {
    struct Bad {
      std::string options;
      std::string fragment;
    };
    const std::vector<Bad> cases{
        {"--bad-header not-json", "rig: header: the first line is not valid JSON: \"hello, I am a rig\""},
        {"--bad-header wrong-protocol", "protocol \"magctl-rig/2\" is not \"magctl-rig/1\""},
        {"--bad-header rate-zero", "sample_rate_hz = 0 must be finite and > 0"},
        {"--bad-header umin-ge-umax", "u_min = 5 must be < u_max = 5"},
        {"--bad-header missing-key", "required key \"u_max\" is missing"},
        {"--bad-header no-newline-then-exit",
         "rig: header: the rig exited with status 0 before ending its header line: \"{\\\"protocol\\\": \\\"magctl-rig/1\\\"\""},
        {"--bad-header huge-line", "rig: header: the first line is longer than 65536 bytes"},
        {"--header '{\"protocol\": \"magctl-rig/1\", \"sample_rate_hz\": 1000, \"u_min\": 0, \"u_max\": 1, \"name\": 7}'",
         "\"name\" must be a string, not number"},
    };
    for (const Bad& c : cases) {
      INFO(c.options);
      const auto t0 = std::chrono::steady_clock::now();
      auto r = ExecRig::start(misbehaving + " " + c.options, {.reply_timeout_s = 5, .exit_timeout_s = 0.2});
      REQUIRE_FALSE(r.ok());
      CHECK_THAT(std::string(r.error().what()), Catch::Contains(c.fragment));
      CHECK(seconds_since(t0) < 3.0);  // the huge line hangs after 1 MiB: killed, not waited for
      CHECK(no_children());
    }
  }
  SECTION("a command the shell cannot find: its status 127") {
    auto r = ExecRig::start("/nonexistent/magctl-rig-nothing", {.reply_timeout_s = 5, .exit_timeout_s = 1});
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(std::string(r.error().what()), Catch::Contains("rig: header: the rig exited with status 127 before its header line"));
    CHECK(r.error().code == ErrorCode::io_error);
    CHECK(no_children());
  }
  SECTION("a rig that never prints its header: the timeout, bounded") {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = ExecRig::start(misbehaving + " --bad-header silent", {.reply_timeout_s = 0.3, .exit_timeout_s = 0.2});
    const double elapsed = seconds_since(t0);
    REQUIRE_FALSE(r.ok());
    CHECK(std::string(r.error().what()) == "rig: header: no line within 0.3 s");
    CHECK(r.error().code == ErrorCode::timeout);
    CHECK(elapsed >= 0.3);
    CHECK(elapsed < 0.3 + 0.2 + 1.0);
    CHECK(no_children());
  }
}

TEST_CASE("exec rig: faults name the sample and what happened; the rig is then faulted for good") {
  struct Fault {
    std::string options;
    std::int64_t k;
    std::string message;
    ErrorCode code;
  };
  const std::vector<Fault> cases{
      {"--garbage-at 17", 17, "rig: sample 17: reply \"abc\" is not a number", ErrorCode::parse_error},
      {"--exit-at 5", 5, "rig: sample 5: the rig exited with status 3 before replying", ErrorCode::io_error},
      // exec: the rig replaces the shell, so its stdout is closed when it closes it.
      {"--close-at 4", 4, "rig: sample 4: the rig closed its output before replying", ErrorCode::io_error},
      {"--twice-at 2", 3, "rig: sample 3: the rig wrote \"1\\x0a\" before it was commanded", ErrorCode::parse_error},
      {"--long-at 6", 6, "rig: sample 6: reply longer than 256 bytes: \"0000000000000000000000000000000000000000\"...",
       ErrorCode::parse_error},
  };
  for (const Fault& c : cases) {
    INFO(c.options);
    const std::string shell = c.options.starts_with("--close") ? "exec " : "";
    auto rig = ExecRig::start(shell + misbehaving + " " + c.options, {.reply_timeout_s = 5, .exit_timeout_s = 0.3});
    REQUIRE(rig.ok());
    const pid_t pid = (*rig)->pid();
    for (std::int64_t k = 0; k < c.k; ++k) {
      auto y = (*rig)->apply(0.5 * static_cast<double>(k));
      REQUIRE(y.ok());
      CHECK(*y == 0.5 * static_cast<double>(k));
    }
    auto bad = (*rig)->apply(1.0);
    REQUIRE_FALSE(bad.ok());
    CHECK(std::string(bad.error().what()) == c.message);
    CHECK(bad.error().code == c.code);
    CHECK((*rig)->faulted());
    CHECK((*rig)->samples() == c.k);
    // Reaped at the fault, while the object still exists; every later apply repeats the error.
    CHECK(reaped(pid));
    for (int i = 0; i < 3; ++i) {
      auto again = (*rig)->apply(0.5);
      REQUIRE_FALSE(again.ok());
      CHECK(std::string(again.error().what()) == c.message);
    }
  }
  CHECK(no_children());
}

TEST_CASE("exec rig: a rig that hangs gives the timeout naming the sample, within a bounded time") {
  auto rig = ExecRig::start(misbehaving + " --hang-at 7", {.reply_timeout_s = 0.3, .exit_timeout_s = 0.2});
  REQUIRE(rig.ok());
  const pid_t pid = (*rig)->pid();
  for (int k = 0; k < 7; ++k) REQUIRE((*rig)->apply(1.0).ok());
  const auto t0 = std::chrono::steady_clock::now();
  auto bad = (*rig)->apply(1.0);
  const double elapsed = seconds_since(t0);
  REQUIRE_FALSE(bad.ok());
  CHECK(std::string(bad.error().what()) == "rig: sample 7: no reply within 0.3 s");
  CHECK(bad.error().code == ErrorCode::timeout);
  // 0.3 s for the reply, 0.2 s for an exit that never comes (the rig ignores EOF), SIGKILL.
  CHECK(elapsed >= 0.3);
  CHECK(elapsed < 0.3 + 0.2 + 1.0);
  CHECK(reaped(pid));
  CHECK(no_children());
}

TEST_CASE("exec rig: nan is a failed sensor sample, not a fault") {
  auto rig = ExecRig::start(misbehaving + " --nan-at 3");
  REQUIRE(rig.ok());
  for (int k = 0; k < 10; ++k) {
    auto y = (*rig)->apply(0.25 * k);
    REQUIRE(y.ok());
    if (k == 3) CHECK(std::isnan(*y));
    else CHECK(*y == 0.25 * k);
  }
  CHECK_FALSE((*rig)->faulted());
  CHECK((*rig)->samples() == 10);
}

TEST_CASE("exec rig: a rig that exits between samples gives EPIPE, not SIGPIPE") {
  for (const SigpipeHandling how : {SigpipeHandling::block_per_write, SigpipeHandling::ignore}) {
    INFO("sigpipe handling " << static_cast<int>(how));
    // SIGPIPE at its default (earlier cases ignored it): an unguarded write would kill the test.
    std::signal(SIGPIPE, SIG_DFL);
    struct sigaction before {};
    sigaction(SIGPIPE, nullptr, &before);
    auto rig = ExecRig::start(misbehaving + " --exit-after 2", {.reply_timeout_s = 5, .exit_timeout_s = 0.3, .sigpipe = how});
    REQUIRE(rig.ok());
    for (int k = 0; k < 3; ++k) REQUIRE((*rig)->apply(1.0).ok());
    // Generous: the rig has exited (and closed its stdin) before the next command is written.
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    auto bad = (*rig)->apply(1.0);
    REQUIRE_FALSE(bad.ok());
    CHECK(std::string(bad.error().what()) == "rig: sample 3: the rig exited with status 4 before reading its command");
    // Still alive (this line runs), and no SIGPIPE left pending.
    sigset_t pending;
    sigpending(&pending);
    CHECK(sigismember(&pending, SIGPIPE) == 0);
    struct sigaction after {};
    sigaction(SIGPIPE, nullptr, &after);
    if (how == SigpipeHandling::block_per_write) CHECK(after.sa_handler == before.sa_handler);
    else CHECK(after.sa_handler == SIG_IGN);
    CHECK(no_children());
  }
}

TEST_CASE("exec rig: the destructor ends a rig that ignores EOF within exit_timeout_s and reaps it") {
  pid_t pid = -1;
  const auto t0 = std::chrono::steady_clock::now();
  {
    auto rig = ExecRig::start(misbehaving + " --ignore-eof", {.reply_timeout_s = 5, .exit_timeout_s = 0.2});
    REQUIRE(rig.ok());
    pid = (*rig)->pid();
    REQUIRE((*rig)->apply(1.0).ok());
  }
  const double elapsed = seconds_since(t0);
  CHECK(elapsed >= 0.2);
  CHECK(elapsed < 0.2 + 1.5);
  CHECK(reaped(pid));
  CHECK(no_children());
}

TEST_CASE("exec rig: the rig's stderr passes through to the tool's") {
  std::FILE* file = std::tmpfile();
  REQUIRE(file != nullptr);
  std::fflush(stderr);
  const int saved = dup(2);
  dup2(fileno(file), 2);
  {
    auto rig = ExecRig::start(misbehaving + " --stderr-text 'the rig speaks on fd 2'");
    if (rig.ok()) (void)(*rig)->apply(0.0);
  }
  dup2(saved, 2);
  close(saved);
  std::string text(256, '\0');
  std::rewind(file);
  text.resize(std::fread(text.data(), 1, text.size(), file));
  std::fclose(file);
  CHECK(contains(text, "the rig speaks on fd 2\n"));
}

TEST_CASE("test rigs: a line that is not a number exits 2, EOF exits 0") {
  for (const std::string& rig : {misbehaving, bouc_wen}) {
    INFO(rig);
    const auto status = [&](const std::string& input) {
      const int s = std::system(("printf '" + input + "' | " + rig + " > /dev/null").c_str());
      return WIFEXITED(s) ? WEXITSTATUS(s) : -1;
    };
    CHECK(status("1\\n2.5\\n") == 0);
    CHECK(status("") == 0);
    CHECK(status("1\\nabc\\n") == 2);
    CHECK(status("nan\\n") == 2);
    CHECK(status("\\n") == 2);
  }
}

namespace {

// The Bouc–Wen rig's defaults (bouc_wen_rig.cpp), n = 1.
struct BoucWen {
  double A = 1, beta = 0.15, gamma = 0.05, alpha = 0.5, gain = 10;

  // dh/du = A − c h from h0 over a distance d >= 0 (c ≠ 0).
  [[nodiscard]] double linear(double h0, double c, double d) const { return A / c + (h0 - A / c) * std::exp(-c * d); }

  // h after u increases by d >= 0: dh/du = A − β h − γ |h| is A − (β − γ) h below h = 0 and
  // A − (β + γ) h above; both linear, solved exactly, joined where h crosses 0.
  [[nodiscard]] double ascend(double h0, double d) const {
    if (h0 < 0) {
      const double c = beta - gamma;
      const double to_zero = std::log(1 - h0 * c / A) / c;
      if (d <= to_zero) return linear(h0, c, d);
      d -= to_zero;
      h0 = 0;
    }
    return linear(h0, beta + gamma, d);
  }
  // Decreasing u is ascending for (−u, −h): dh/du = A + β h − γ |h| maps onto the same rule.
  [[nodiscard]] double descend(double h0, double d) const { return -ascend(-h0, d); }
};

}  // namespace

TEST_CASE("Bouc-Wen rig: the quasi-static loop is as wide as the model's closed form") {
  // Two cycles of a 0 -> 10 -> 0 V triangle, N commands per half cycle (1 s at 10 kHz).
  constexpr int N = 10000;
  const double du_dt = 10.0 / (N * 1e-4);
  std::vector<double> u;
  for (int cycle = 0; cycle < 2; ++cycle) {
    for (int k = 1; k <= N; ++k) u.push_back(10.0 * k / N);
    for (int k = 1; k <= N; ++k) u.push_back(10.0 - 10.0 * k / N);
  }
  const auto y = run(bouc_wen + " --noise 0", u);
  const std::size_t up = 2 * N + N / 2 - 1, down = 3 * N + N / 2 - 1;  // u = 5 V in the second cycle
  REQUIRE(u[up] == 5.0);
  REQUIRE(u[down] == 5.0);

  const BoucWen m;
  double h = m.ascend(0, 10);
  h = m.descend(h, 10);
  const double h_up = m.ascend(h, 5);
  const double h_down = m.descend(m.ascend(h_up, 5), 5);
  // The α u parts are equal at the same u: the branches differ by gain (1 − α) (h_up − h_down).
  const double width = m.gain * (1 - m.alpha) * (h_up - h_down);
  // The mode (fn = 1500 Hz, ζ = 0.2) lags a ramp by 2ζ/ωn seconds, in opposite directions on
  // the two branches; |dx/dt| <= gain (α + (1 − α) 2A) |du/dt| (|dh/du| <= 2A here).
  const double wn = 2 * M_PI * 1500, lag = 2 * 0.2 / wn;
  const double tolerance = 2 * lag * m.gain * (m.alpha + (1 - m.alpha) * 2 * m.A) * du_dt + 1e-4;
  INFO("width " << width << " um, tolerance " << tolerance);
  CHECK(std::fabs((y[up] - y[down]) - width) < tolerance);
  CHECK(width > 10);  // visibly hysteretic: ascending above descending

  // The loop is 10–20 % of the output span (the rig's documented defaults).
  double lo = y[2 * N], hi = y[2 * N];
  for (std::size_t k = 2 * N; k < 4 * N; ++k) {
    lo = std::fmin(lo, y[k]);
    hi = std::fmax(hi, y[k]);
  }
  CHECK(width / (hi - lo) > 0.10);
  CHECK(width / (hi - lo) < 0.20);
}

TEST_CASE("Bouc-Wen rig: the mode is the exact zero-order hold of the second-order system") {
  // α = 1: x = gain u, no hysteresis; a 1 V step at k = 0, measured at the end of each period.
  const double fn = 1500, zeta = 0.2, gain = 10, T = 1e-4;
  const auto y = run(bouc_wen + " --alpha 1 --noise 0", std::vector<double>(60, 1.0));
  const double wn = 2 * M_PI * fn, wd = wn * std::sqrt(1 - zeta * zeta);
  for (std::size_t k = 0; k < y.size(); ++k) {
    const double t = static_cast<double>(k + 1) * T;
    const double step = 1 - std::exp(-zeta * wn * t) * (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t));
    INFO("k = " << k);
    CHECK(y[k] == Approx(gain * step).margin(1e-9));
  }
}

TEST_CASE("Bouc-Wen rig: --delay D shifts the step response by D samples") {
  std::vector<double> u(10, 0.0);
  u.resize(40, 5.0);
  const auto y0 = run(bouc_wen + " --noise 0", u);
  const auto y4 = run(bouc_wen + " --noise 0 --delay 4", u);
  const auto first_moving = [](const std::vector<double>& y) {
    for (std::size_t k = 0; k < y.size(); ++k)
      if (std::fabs(y[k]) > 1e-12) return static_cast<int>(k);
    return -1;
  };
  CHECK(first_moving(y0) == 10);
  CHECK(first_moving(y4) == 14);
  for (std::size_t k = 4; k < y4.size(); ++k) CHECK(y4[k] == y0[k - 4]);
}

TEST_CASE("Bouc-Wen rig: sensor noise has the requested deviation and a fixed seed") {
  const std::vector<double> rest(10000, 0.0);
  const auto y = run(bouc_wen, rest);  // default --noise 0.01
  double sum = 0, sum2 = 0;
  for (const double v : y) {
    sum += v;
    sum2 += v * v;
  }
  const double n = static_cast<double>(y.size()), mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  CHECK(std::fabs(mean) < 4 * 0.01 / std::sqrt(n));
  CHECK(sd == Approx(0.01).epsilon(0.03));  // the deviation's standard error is 0.7 %
  const std::vector<double> few(100, 3.0);
  CHECK(run(bouc_wen, few) == run(bouc_wen, few));
  CHECK(run(bouc_wen, few) != run(bouc_wen + " --seed 2", few));
}
