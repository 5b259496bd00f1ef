// libFuzzer target: arbitrary bytes to the CSV reader (magctl/io/csv.hpp), reading every
// column and then only the columns "y" and "u". Whatever the bytes, the reader returns a table
// or a parse_error whose message starts with the file name and a line:column location; a
// parsed table is rectangular and finite, and the selection agrees with the full read.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "magctl/io/csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto table = magctl::io::parse_csv(text, "fuzz.csv");
  if (!table.ok()) {
    if (table.error().code != magctl::ErrorCode::parse_error) std::abort();
    if (table.error().what().substr(0, 9) != "fuzz.csv:") std::abort();
    return 0;
  }
  const auto& t = *table;
  if (t.columns.size() != t.names.size() || t.names != t.header) std::abort();
  for (const auto& col : t.columns) {
    if (col.size() != t.rows()) std::abort();
    for (double v : col)
      if (!std::isfinite(v)) std::abort();
  }
  for (const char* name : {"u", "y", "t"}) {
    auto c = magctl::io::column(t, name);
    if (!c.ok() && c.error().what().substr(0, 9) != "fuzz.csv:") std::abort();
  }

  // Selecting columns reads the same numbers (the full read parsed every field, so the
  // selection cannot fail unless a column is missing).
  magctl::io::CsvOptions o;
  o.columns = {"y", "u"};
  auto some = magctl::io::parse_csv(text, "fuzz.csv", o);
  const auto ju = t.find("u"), jy = t.find("y");
  if (some.ok() != (ju && jy)) std::abort();
  if (some.ok() && (some->rows() != t.rows() || some->columns[0] != t.columns[*jy] || some->columns[1] != t.columns[*ju]))
    std::abort();
  return 0;
}
