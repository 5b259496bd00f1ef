// magctl-rig-misbehaving: a magctl-rig/1 rig (docs/rig-protocol.md) for the tests of
// exec_rig.hpp, which breaks the protocol on request. Standalone: no magctl dependency.
//
// Without options it is a well-behaved rig: header {"protocol": "magctl-rig/1",
// "sample_rate_hz": 1000, "u_min": -10, "u_max": 10, ...}, and each reply is the clipped
// command echoed with %.17g (so a test sees exactly what arrived).
//
//   --trivial            reply "0" to every command (the throughput rig of bench_rig)
//   --bad-header KIND    not-json | wrong-protocol | rate-zero | umin-ge-umax | missing-key |
//                        no-newline-then-exit | huge-line (1 MiB, no newline, then waits) |
//                        silent (no header; waits forever)
//   --header TEXT        print TEXT as the first line instead of the header
//   --garbage-at K       reply "abc" at sample K
//   --nan-at K           reply "nan" at sample K
//   --exit-at K          exit(3) instead of replying at sample K
//   --hang-at K          stop replying at sample K: read nothing more, stay alive (until killed)
//   --close-at K         close stdout at sample K and keep reading stdin (exit 0 at EOF)
//   --twice-at K         reply twice at sample K
//   --exit-after K       reply at sample K, then exit(4)
//   --long-at K          reply with 300 digits at sample K
//   --stderr-text TEXT   print TEXT and "\n" to stderr at start
//   --ignore-eof         at EOF of stdin, wait forever instead of exiting
//   --decimal-only       a command that is not [-]digits[.digits] (an exponent, a '+') exits 2
//
// A line that is not a number makes it exit 2; EOF on stdin exits 0 (the protocol's rules).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

long long option_index(int argc, char** argv, const char* name) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return std::atoll(argv[i + 1]);
  return -1;
}
const char* option_text(int argc, char** argv, const char* name) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return argv[i + 1];
  return nullptr;
}
bool flag(int argc, char** argv, const char* name) {
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return true;
  return false;
}

[[noreturn]] void hang() {
  for (;;) pause();
}

// A whole line that is one finite number (strtod, the C locale), else false.
bool read_number(const char* line, double& u) {
  char* end = nullptr;
  u = std::strtod(line, &end);
  if (end == line || !std::isfinite(u)) return false;
  while (*end == ' ' || *end == '\t' || *end == '\r') ++end;
  return *end == '\n' || *end == '\0';
}

}  // namespace

int main(int argc, char** argv) {
  static char out_buffer[1 << 16];
  std::setvbuf(stdout, out_buffer, _IOFBF, sizeof out_buffer);
  if (const char* text = option_text(argc, argv, "--stderr-text")) std::fprintf(stderr, "%s\n", text);

  const double u_min = -10, u_max = 10;
  const std::string good = R"({"protocol": "magctl-rig/1", "sample_rate_hz": 1000, "u_min": -10, "u_max": 10, )"
                           R"("u_unit": "V", "y_unit": "um", "name": "misbehaving", "extra": [1, 2]})";
  if (const char* text = option_text(argc, argv, "--header")) {
    std::printf("%s\n", text);
  } else if (const char* kind = option_text(argc, argv, "--bad-header")) {
    const std::string k = kind;
    if (k == "not-json") std::printf("hello, I am a rig\n");
    else if (k == "wrong-protocol") std::printf(R"({"protocol": "magctl-rig/2", "sample_rate_hz": 1000, "u_min": -10, "u_max": 10})" "\n");
    else if (k == "rate-zero") std::printf(R"({"protocol": "magctl-rig/1", "sample_rate_hz": 0, "u_min": -10, "u_max": 10})" "\n");
    else if (k == "umin-ge-umax") std::printf(R"({"protocol": "magctl-rig/1", "sample_rate_hz": 1000, "u_min": 5, "u_max": 5})" "\n");
    else if (k == "missing-key") std::printf(R"({"protocol": "magctl-rig/1", "sample_rate_hz": 1000, "u_min": -10})" "\n");
    else if (k == "no-newline-then-exit") {
      std::printf(R"({"protocol": "magctl-rig/1")");
      std::fflush(stdout);
      return 0;
    } else if (k == "huge-line") {
      for (int i = 0; i < 1024; ++i) std::printf("%01024d", 0);
      std::fflush(stdout);
      hang();
    } else if (k == "silent") {
      hang();
    } else {
      std::fprintf(stderr, "magctl-rig-misbehaving: unknown --bad-header %s\n", kind);
      return 2;
    }
  } else {
    std::printf("%s\n", good.c_str());
  }
  std::fflush(stdout);

  const bool trivial = flag(argc, argv, "--trivial"), decimal_only = flag(argc, argv, "--decimal-only");
  const long long garbage_at = option_index(argc, argv, "--garbage-at"), nan_at = option_index(argc, argv, "--nan-at"),
                  exit_at = option_index(argc, argv, "--exit-at"), hang_at = option_index(argc, argv, "--hang-at"),
                  close_at = option_index(argc, argv, "--close-at"), twice_at = option_index(argc, argv, "--twice-at"),
                  long_at = option_index(argc, argv, "--long-at"), exit_after = option_index(argc, argv, "--exit-after");
  bool closed = false;
  char line[512];
  for (long long k = 0; std::fgets(line, sizeof line, stdin); ++k) {
    double u = 0;
    const std::size_t n = std::strlen(line);
    if ((n == sizeof line - 1 && line[n - 1] != '\n') || !read_number(line, u)) return 2;
    if (decimal_only) {
      std::size_t i = line[0] == '-' ? 1 : 0, digits = 0, dots = 0;
      for (; i < n && line[i] != '\n'; ++i) {
        if (line[i] >= '0' && line[i] <= '9') ++digits;
        else if (line[i] == '.' && dots == 0) ++dots;
        else return 2;
      }
      if (digits == 0) return 2;
    }
    if (closed) continue;
    if (trivial) {
      std::fputs("0\n", stdout);
      std::fflush(stdout);
      continue;
    }
    if (k == exit_at) std::exit(3);
    if (k == hang_at) hang();
    if (k == close_at) {
      std::fclose(stdout);
      closed = true;
      continue;
    }
    const double y = std::fmin(std::fmax(u, u_min), u_max);
    if (k == garbage_at) std::printf("abc\n");
    else if (k == nan_at) std::printf("nan\n");
    else if (k == long_at) std::printf("%0300d\n", 1);
    else std::printf("%.17g\n", y);
    if (k == twice_at) std::printf("%.17g\n", y);
    std::fflush(stdout);
    if (k == exit_after) std::exit(4);
  }
  if (flag(argc, argv, "--ignore-eof")) hang();
  return 0;
}
