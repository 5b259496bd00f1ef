// libFuzzer target: arbitrary bytes as what a magctl-rig/1 rig prints (examples/rig/exec_rig.hpp):
// the first line to parse_rig_header, every further line to parse_rig_reply, as ExecRig reads
// them. A header is refused with a message starting "rig: header: " or gives finite limits with
// u_min < u_max and fs > 0; a reply is refused or is NaN (the sensor failed) or a finite number
// that reads back unchanged from its shortest decimal, with and without surrounding blanks.
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "../examples/rig/exec_rig.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace magctl::commission;
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  const auto eol = rest.find('\n');
  const std::string_view first = rest.substr(0, eol);
  rest = eol == std::string_view::npos ? std::string_view() : rest.substr(eol + 1);

  auto info = parse_rig_header(first);
  if (!info.ok()) {
    if (!info.error().what().starts_with("rig: header: ")) std::abort();
  } else {
    if (!std::isfinite(info->sample_rate_hz) || !(info->sample_rate_hz > 0)) std::abort();
    if (!std::isfinite(info->u_min) || !std::isfinite(info->u_max) || !(info->u_min < info->u_max)) std::abort();
  }

  while (!rest.empty()) {
    const auto end = rest.find('\n');
    const std::string_view line = rest.substr(0, end);
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
    const auto v = parse_rig_reply(line);
    if (!v || std::isnan(*v)) continue;
    if (!std::isfinite(*v)) std::abort();
    char buf[64];
    const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, *v);
    if (ec != std::errc()) std::abort();
    const std::string shortest(buf, p);
    const auto back = parse_rig_reply(shortest);
    if (!back || *back != *v || std::signbit(*back) != std::signbit(*v)) std::abort();
    const auto padded = parse_rig_reply(" \t" + shortest + "\r");
    if (!padded || *padded != *v) std::abort();
  }
  return 0;
}
