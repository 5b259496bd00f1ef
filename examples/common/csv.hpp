#pragma once
/// \file examples/common/csv.hpp
/// A strict reader for the numeric CSV files the tools take (magctl-identify --data).
///
/// Format (docs/tools.md, "CSV input"):
/// - the first line that is neither blank nor a comment is the header: comma-separated column
///   names, each optionally in double quotes (no escapes, no commas inside);
/// - every following non-blank, non-comment line is a data row with exactly as many fields as
///   the header; a field is a decimal number (`std::from_chars`, general format, an optional
///   leading '+'), surrounded by optional spaces or tabs;
/// - a comment is a line whose first non-blank character is '#'; blank lines are skipped;
/// - line ends may be LF or CRLF; a UTF-8 byte-order mark at the start is skipped.
/// Refused, with an `Error{parse_error}` whose message starts "FILE:LINE:COLUMN:": an empty
/// file or a file without a header, empty or duplicate column names, rows with too few or too
/// many fields, empty fields, anything that is not a number, and numbers outside the range of
/// double. `std::from_chars` accepts "inf" and "nan": they are refused after parsing.
///
/// Lines and columns count from 1; a column is the byte position in its line where the
/// offending field (after leading blanks) starts. Reading is O(file size); the whole file is
/// held in memory once, then the columns as std::vector<double>.
///
/// This lives in examples/, not include/: text I/O is not part of the per-sample library.

#include <charconv>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "magctl/core/error.hpp"

namespace magctl::tools {

struct CsvOptions {
  /// Data rows beyond this many are not read (the fuzz harness caps its inputs' cost with it).
  std::size_t max_rows = std::numeric_limits<std::size_t>::max();
};

/// A parsed CSV file: the header and one std::vector<double> per column.
struct CsvTable {
  std::string source;                        ///< file name, as messages print it
  std::vector<std::string> names;            ///< column names in file order
  std::vector<std::vector<double>> columns;  ///< columns[j][i] = row i of column j
  std::vector<std::size_t> row_lines;        ///< line number of each data row
  std::size_t header_line = 0;               ///< line number of the header

  [[nodiscard]] std::size_t rows() const noexcept { return row_lines.size(); }

  /// Index of the column called `name`, if there is one.
  [[nodiscard]] std::optional<std::size_t> find(std::string_view name) const noexcept {
    for (std::size_t j = 0; j < names.size(); ++j)
      if (names[j] == name) return j;
    return std::nullopt;
  }
};

/// Text quoted in a message: non-printable bytes become '?', long text is cut with "...".
inline std::string printable(std::string_view text, std::size_t max_chars = 24) {
  std::string s;
  for (char ch : text.substr(0, max_chars)) {
    const auto uc = static_cast<unsigned char>(ch);
    s.push_back(uc >= 0x20 && uc < 0x7f ? ch : '?');
  }
  if (text.size() > max_chars) s += "...";
  return s;
}

namespace detail {

/// "FILE:LINE:COLUMN: " — a long file name keeps its tail, so the location always fits.
inline std::string location(std::string_view source, std::size_t line, std::size_t column) {
  constexpr std::size_t max_name = 100;
  std::string where;
  if (source.size() > max_name) {
    where = "...";
    where += printable(source.substr(source.size() - max_name), max_name);
  } else {
    where = printable(source, max_name);
  }
  where += ':';
  where += std::to_string(line);
  where += ':';
  where += std::to_string(column);
  where += ": ";
  return where;
}

inline bool is_blank(char ch) noexcept { return ch == ' ' || ch == '\t' || ch == '\r'; }

/// One field of a line: its text without surrounding blanks and its 1-based start column.
struct Field {
  std::string_view text;
  std::size_t column;
};

inline void split_fields(std::string_view line, std::vector<Field>& fields) {
  fields.clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    const std::size_t end = comma == std::string_view::npos ? line.size() : comma;
    std::size_t b = start, e = end;
    while (b < e && is_blank(line[b])) ++b;
    while (e > b && is_blank(line[e - 1])) --e;
    fields.push_back({line.substr(b, e - b), (b < e ? b : start) + 1});  // empty: where it starts
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
}

inline bool is_skipped(std::string_view line) noexcept {
  std::size_t i = 0;
  while (i < line.size() && is_blank(line[i])) ++i;
  return i == line.size() || line[i] == '#';
}

/// Parses a whole field as a finite double; on failure, says why (without the location).
inline std::optional<std::string> parse_number(std::string_view text, double& value) {
  if (text.empty()) return std::string("empty field (expected a number)");
  std::string_view digits = text;
  if (digits.front() == '+') {  // from_chars refuses a leading '+'; "+-1" stays refused
    digits.remove_prefix(1);
    if (digits.empty() || digits.front() == '+' || digits.front() == '-')
      return "'" + printable(text) + "' is not a number";
  }
  const char* first = digits.data();
  const char* last = digits.data() + digits.size();
  const auto [ptr, ec] = std::from_chars(first, last, value, std::chars_format::general);
  if (ec == std::errc::result_out_of_range)
    return "'" + printable(text) + "' is outside the range of double (1e-308 to 1.8e308 in magnitude)";
  if (ec != std::errc() || ptr == first) return "'" + printable(text) + "' is not a number";
  if (ptr != last)
    return "unexpected '" + printable(std::string_view(ptr, static_cast<std::size_t>(last - ptr))) +
           "' after the number in '" + printable(text) + "'";
  if (!std::isfinite(value)) return "'" + printable(text) + "' is not a finite number";
  return std::nullopt;
}

inline bool looks_numeric(const std::vector<std::string>& names) {
  double v = 0.0;
  for (const auto& n : names)
    if (parse_number(n, v).has_value()) return false;
  return !names.empty();
}

}  // namespace detail

/// Parses CSV `text`; `source` names it in messages (normally the file name).
[[nodiscard]] inline Result<CsvTable> parse_csv(std::string_view text, std::string_view source,
                                                const CsvOptions& options = {}) {
  using detail::location;
  CsvTable table;
  table.source = std::string(source);
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);

  std::vector<detail::Field> fields;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  bool have_header = false;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    const std::string_view line = text.substr(pos, end - pos);
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++line_no;
    if (detail::is_skipped(line)) continue;

    detail::split_fields(line, fields);
    if (!have_header) {
      for (const auto& f : fields) {
        std::string_view name = f.text;
        if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
        if (name.empty())
          return make_error(ErrorCode::parse_error, location(source, line_no, f.column),
                            "empty column name in the header");
        if (name.find('"') != std::string_view::npos)
          return make_error(ErrorCode::parse_error, location(source, line_no, f.column),
                            "stray '\"' in column name '", printable(f.text), "'");
        for (const auto& seen : table.names)
          if (seen == name)
            return make_error(ErrorCode::parse_error, location(source, line_no, f.column),
                              "duplicate column name '", printable(name), "'");
        table.names.emplace_back(name);
      }
      table.columns.resize(table.names.size());
      table.header_line = line_no;
      have_header = true;
      continue;
    }

    if (table.rows() >= options.max_rows) break;
    if (fields.size() != table.names.size()) {
      const bool extra = fields.size() > table.names.size();
      const std::size_t column = extra ? fields[table.names.size()].column : line.size() + 1;
      return make_error(ErrorCode::parse_error, location(source, line_no, column), "row has ",
                        fields.size(), extra ? " fields, more than" : " fields, fewer than",
                        " the header's ", table.names.size(), " (line ", table.header_line, ")");
    }
    for (std::size_t j = 0; j < fields.size(); ++j) {
      double v = 0.0;
      if (auto why = detail::parse_number(fields[j].text, v))
        return make_error(ErrorCode::parse_error, location(source, line_no, fields[j].column),
                          "column '", printable(table.names[j]), "': ", *why);
      table.columns[j].push_back(v);
    }
    table.row_lines.push_back(line_no);
  }
  if (!have_header)
    return make_error(ErrorCode::parse_error, location(source, line_no + 1, 1),
                      line_no == 0 ? "empty file (expected a header row, e.g. 'u,y')"
                                   : "no header row (the file holds only blank or comment lines)");
  return table;
}

/// The whole content of a file; `io_error` naming the file if it cannot be read.
[[nodiscard]] inline Result<std::string> read_text_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return make_error(ErrorCode::io_error, printable(path, 160), ": is a directory, not a CSV file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(ErrorCode::io_error, printable(path, 160), ": cannot open for reading");
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) return make_error(ErrorCode::io_error, printable(path, 160), ": read failed");
  return content.str();
}

/// Reads and parses the CSV file at `path`.
[[nodiscard]] inline Result<CsvTable> read_csv(const std::string& path, const CsvOptions& options = {}) {
  auto text = read_text_file(path);
  if (!text.ok()) return text.error();
  return parse_csv(*text, path, options);
}

/// The column called `name`; a missing column is an error at the header line that lists the
/// columns there are.
[[nodiscard]] inline Result<std::vector<double>> column(const CsvTable& table, std::string_view name) {
  if (auto j = table.find(name)) return table.columns[*j];
  std::string have;
  for (const auto& n : table.names) {
    if (!have.empty()) have += ", ";
    have += printable(n, 16);
    if (have.size() > 60) {
      have += ", ...";
      break;
    }
  }
  return make_error(ErrorCode::parse_error, detail::location(table.source, table.header_line, 1),
                    "no column '", printable(name), "' in the header (columns: ", have, ")",
                    detail::looks_numeric(table.names) ? "; this line looks like data: the file needs a header row" : "");
}

}  // namespace magctl::tools
