// libFuzzer target: arbitrary bytes as a model file (magctl/io/model_json.hpp,
// parse_model_json). Whatever the bytes, the loader returns a model or a parse_error naming the
// source; a model it accepts is written back (model_to_json) and reads back to the same JSON —
// the file comment's "save then load is bit-exact" — with its sizes in agreement.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "magctl/io/model_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto m = magctl::io::parse_model_json(text, "fuzz.json");
  if (!m.ok()) {
    if (m.error().code != magctl::ErrorCode::parse_error) std::abort();
    if (m.error().what().substr(0, 10) != "fuzz.json:") std::abort();
    return 0;
  }
  const int p = magctl::io::parameter_count(*m);
  if (!m->std_errors.empty() && m->std_errors.size() != std::size_t(p)) std::abort();
  if (m->covariance.size() != 0 && (m->covariance.rows() != p || m->covariance.cols() != p)) std::abort();

  const std::string saved = magctl::io::model_to_json(*m).dump();
  auto again = magctl::io::parse_model_json(saved, "saved.json");
  if (!again.ok()) std::abort();
  if (magctl::io::model_to_json(*again).dump() != saved) std::abort();
  return 0;
}
