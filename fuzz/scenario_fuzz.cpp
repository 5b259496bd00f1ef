// libFuzzer target: arbitrary bytes as a magctl-sim scenario file (examples/sim/scenario.hpp,
// parse_scenario). The parser throws inside and catches: whatever the bytes, it returns a
// scenario or an error naming the source, and nothing escapes (an escaping exception, an
// assertion or a sanitizer report is a crash). An accepted scenario keeps the schema's bounds.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "../examples/sim/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace st = magctl::sim_tool;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto s = st::parse_scenario(text, "fuzz.json");
  if (!s.ok()) {
    if (s.error().message.rfind("fuzz.json: ", 0) != 0) std::abort();
    return 0;
  }
  if (!(std::isfinite(s->sample_rate_hz) && s->sample_rate_hz > 0)) std::abort();
  if (s->samples < 1 || s->samples > st::max_samples) std::abort();
  if (s->delay_samples < 0 || s->delay_samples > st::max_delay_samples) std::abort();
  if (s->windows.empty()) std::abort();
  return 0;
}
