// Accessing the value of a failed Result: run by ctest through expect_abort.cmake, which checks
// that the program aborts and what it wrote to stderr (Catch2 v2 has no death tests).
//   bad_result_access MODE     MODE = value | const_value | rvalue | deref | arrow | ok
// "ok" accesses a successful Result and exits 0: the probe itself works.
#include <cstdio>
#include <string_view>

#include "magctl/core/error.hpp"

namespace {
struct Gain {
  double k = 0;
};

magctl::Result<Gain> make_gain(double k) noexcept {
  if (!(k >= 0)) return magctl::make_error(magctl::ErrorCode::invalid_argument, "Gain: k = ", k, " must be >= 0");
  return Gain{k};
}
}  // namespace

int main(int argc, char** argv) {
  const std::string_view mode = argc > 1 ? argv[1] : "value";
  const double k = mode == "ok" ? 2.0 : -1.5;
  double got = 0;
  if (mode == "value" || mode == "ok") {
    auto r = make_gain(k);
    got = r.value().k;
  } else if (mode == "const_value") {
    const auto r = make_gain(k);
    got = r.value().k;
  } else if (mode == "rvalue") {
    got = make_gain(k).value().k;
  } else if (mode == "deref") {
    auto r = make_gain(k);
    got = (*r).k;
  } else if (mode == "arrow") {
    const auto r = make_gain(k);
    got = r->k;
  } else {
    std::fputs("unknown mode\n", stderr);
    return 2;
  }
  std::printf("k = %g\n", got);  // reached only for a successful Result
  return got == 2.0 ? 0 : 3;
}
