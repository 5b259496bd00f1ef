// libFuzzer target: arbitrary bytes as magctl-commission's SPEC.json (examples/commission/spec.hpp,
// tool::parse_spec_file), then its first reference read as the tool reads each one once the rig's
// rate is known (examples/commission/tool.hpp, tool::make_reference at a fixed 10 kHz). Whatever
// the bytes, each step returns a value or a usage failure (exit 2) naming the file; an accepted
// spec keeps its ranges, an accepted reference has a finite, non-negative fundamental and a
// range min <= max. One reference only: make_reference runs the signal over up to 10^6 samples
// (a 16-tone multisine: 0.4 s under the sanitizers), and a spec may hold 32 of them, so reading
// all would make the fuzzer's 1 s limit a test of that design rather than of the reader; every
// reference goes through the same code.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "../examples/commission/spec.hpp"

namespace {
constexpr double sample_rate_hz = 10000;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace t = magctl::commission::tool;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string src = "spec.json";
  t::Failure fail;
  auto spec = t::parse_spec_file(text, src, fail);
  if (!spec) {
    if (fail.status != t::exit_usage || fail.message.rfind(src + ": ", 0) != 0) std::abort();
    return 0;
  }
  if (!spec->references.is_array() || spec->references.empty() || spec->references.size() > 32) std::abort();
  if (!(spec->budget > 0 && spec->budget <= 86400) || !(spec->u_limit > 0) || !(spec->goal > 0 && spec->goal <= 100))
    std::abort();
  t::Failure rfail;
  auto r = t::make_reference(spec->references[0], sample_rate_hz, "/references/0", src, rfail);
  if (!r) {
    if (rfail.status != t::exit_usage || rfail.message.rfind(src + ": /references/0", 0) != 0) std::abort();
    return 0;
  }
  const double f0 = r->signal.fundamental_hz;
  if (!std::isfinite(f0) || f0 < 0) std::abort();
  if (!(r->min <= r->max)) std::abort();
  return 0;
}
