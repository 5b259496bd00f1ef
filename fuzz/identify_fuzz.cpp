// libFuzzer target: arbitrary bytes as the CSV data of magctl-identify (run_identify_on_text),
// under one of a few fixed flag sets chosen by the first byte. Each input is kept cheap: at
// most 256 data rows are read. Whatever the bytes, the exit status is 0 (identified) or 1 (bad
// data / identification failure) — never 2, since the flags are valid — and a failure says
// why on stderr naming the file; success writes nothing to stderr; JSON output parses back.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <sstream>
#include <string_view>

#include <nlohmann/json.hpp>

#include "../examples/identify/identify_app.hpp"

namespace {
using Args = std::array<std::string_view, 14>;
constexpr std::string_view none = "";

// Flag sets: every model type, an intercept, differencing, order selection, JSON output.
constexpr Args flag_sets[] = {
    {"--data", "f.csv", "--model", "arx", "--na", "2", "--nb", "2", "--nk", "1", "--json", none, none, none},
    {"--data", "f.csv", "--model", "fir", "--nb", "3", "--nk", "0", "--intercept", none, none, none, none, none},
    {"--data", "f.csv", "--model", "oe", "--nb", "2", "--nf", "1", "--nk", "1", "--json", none, none, none},
    {"--data", "f.csv", "--model", "armax", "--na", "1", "--nb", "1", "--nc", "1", "--nk", "1", "--intercept", none},
    {"--data", "f.csv", "--model", "bj", "--nb", "1", "--nc", "1", "--nd", "1", "--nf", "1", "--nk", "1"},
    {"--data", "f.csv", "--model", "arx", "--na", "1", "--nb", "2", "--nk", "0", "--diff", "1", "--json", none},
    {"--data", "f.csv", "--model", "arx", "--na", "2", "--nb", "2", "--nk", "2", "--select", "--json", none, none},
    {"--data", "f.csv", "--model", "oe", "--nb", "1", "--nf", "1", "--nk", "3", "--select", "--input-col", "x", none},
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const auto& flags = flag_sets[data[0] % std::size(flag_sets)];
  std::size_t count = 0;
  while (count < flags.size() && !flags[count].empty()) ++count;
  const std::string_view csv(reinterpret_cast<const char*>(data) + 1, size - 1);

  magctl::io::CsvOptions options;
  options.max_rows = 256;
  std::ostringstream out, err;
  const int rc = magctl::tools::run_identify_on_text(std::span(flags.data(), count), csv, out, err, options);
  if (rc == 0) {
    if (!err.str().empty()) std::abort();  // warnings go with the summary / the JSON
    const bool json = std::find(flags.begin(), flags.begin() + count, "--json") != flags.begin() + count;
    if (json) {
      const auto j = nlohmann::json::parse(out.str(), nullptr, /*allow_exceptions=*/false);
      if (!j.is_object() || !j.contains("model") || !j.contains("fit_percent")) std::abort();
    }
  } else if (rc == 1) {
    if (err.str().find("f.csv") == std::string::npos) std::abort();  // every failure names the file
  } else {
    std::abort();
  }
  return 0;
}
