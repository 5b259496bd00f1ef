#pragma once
/// \file io/csv.hpp
/// A strict, streaming reader for numeric CSV files (the tools' --data, docs/tools.md "CSV
/// input"). Opt-in and offline: it allocates, and no core header includes it.
///
///     Result<CsvTable> read_csv(path, options)         // a file, read line by line
///     Result<CsvTable> parse_csv(text, source, options) // text in memory, same rules
///     Result<std::span<const double>> column(table, name)
///
/// Format:
/// - the first line that is neither blank nor a comment is the header: comma-separated column
///   names, each optionally in double quotes (no escapes, no commas inside);
/// - every following non-blank, non-comment line is a data row with exactly as many fields as
///   the header; a field is a decimal number (`std::from_chars`, general format, an optional
///   leading '+'), surrounded by optional spaces or tabs;
/// - a comment is a line whose first non-blank character is '#'; blank lines are skipped;
/// - line ends may be LF or CRLF; a UTF-8 byte-order mark at the start is skipped.
/// Refused, with an `Error{parse_error}` whose message starts "FILE:LINE:COLUMN:": an empty
/// file or a file without a header, empty or duplicate column names, a selected column the
/// header does not have (reported at the header, before any row is read), rows with too few or
/// too many fields, and in a selected column: empty fields, anything that is not a number,
/// numbers outside the range of double, "inf" and "nan" (`from_chars` accepts them; they are
/// refused after parsing). Lines and columns count from 1; a column is the byte position in
/// its line where the offending field (after leading blanks) starts.
///
/// Limits (`CsvOptions`): a line longer than `max_line_bytes` (1 MiB) or a header of more than
/// `max_columns` (4096) names is refused at its FILE:LINE:COLUMN, so input that is not CSV
/// text (`/dev/zero`, a binary file) costs at most one line's buffer, not memory without end.
///
/// Selection (`CsvOptions::columns`): only the named columns are parsed and kept; the fields
/// of the others are counted (every row must still have the header's field count) but neither
/// parsed nor stored. An empty selection keeps every column.
///
/// Cost: O(file size) time (the header's names are checked for duplicates through a hash set).
/// Memory: the kept columns as `double` (8 bytes per row and kept column; `read_csv` reserves
/// them from the file size, so they do not grow by doubling) plus one line buffer as long as
/// the longest line, at most `max_line_bytes` — not the file. Row line numbers are not kept
/// per row: the table keeps the first and last.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include "magctl/core/error.hpp"

namespace magctl::io {

struct CsvOptions {
  /// Data rows beyond this many are not read (the fuzz harness caps its inputs' cost with it).
  std::size_t max_rows = std::numeric_limits<std::size_t>::max();
  /// The columns to keep, by name, in the order wanted; empty: every column, in file order.
  std::vector<std::string> columns;
  /// A longer line (without its line end) is an error: what bounds the reader's buffer.
  std::size_t max_line_bytes = std::size_t(1) << 20;
  /// A header with more names is an error.
  std::size_t max_columns = 4096;
};

/// A parsed CSV file: the header and one std::vector<double> per kept column.
struct CsvTable {
  std::string source;                        ///< file name, as messages print it
  std::vector<std::string> header;           ///< every column name, in file order
  std::vector<std::string> names;            ///< the kept columns' names
  std::vector<std::vector<double>> columns;  ///< columns[j][i] = row i of column names[j]
  std::size_t header_line = 0;               ///< line number of the header
  std::size_t first_row_line = 0;            ///< line number of the first data row (0: none)
  std::size_t last_row_line = 0;             ///< line number of the last data row (0: none)
  std::size_t row_count = 0;

  [[nodiscard]] std::size_t rows() const noexcept { return row_count; }

  /// Index in `names`/`columns` of the kept column called `name`, if there is one.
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

inline bool is_skipped(std::string_view line) noexcept {
  std::size_t i = 0;
  while (i < line.size() && is_blank(line[i])) ++i;
  return i == line.size() || line[i] == '#';
}

/// One field of a line: its text without surrounding blanks and its 1-based start column.
struct Field {
  std::string_view text;
  std::size_t column;
};

/// The field of `line` that starts at byte `start` and ends before `end` (a comma or the end).
inline Field trim_field(std::string_view line, std::size_t start, std::size_t end) noexcept {
  std::size_t b = start, e = end;
  while (b < e && is_blank(line[b])) ++b;
  while (e > b && is_blank(line[e - 1])) --e;
  return {line.substr(b, e - b), (b < e ? b : start) + 1};  // an empty field: where it starts
}

/// Appends "'TEXT'" to `s` (appending only: GCC 12's -Warray-bounds misfires on string
/// temporaries moved into a result).
inline void append_quoted(std::string& s, std::string_view text) {
  s += '\'';
  s += printable(text);
  s += '\'';
}

/// Parses a whole field as a finite double; on failure, says why in `why` (without the
/// location) and returns false.
inline bool parse_number(std::string_view text, double& value, std::string& why) {
  why.clear();
  if (text.empty()) {
    why += "empty field (expected a number)";
    return false;
  }
  std::string_view digits = text;
  bool ok = true;
  if (digits.front() == '+') {  // from_chars refuses a leading '+'; "+-1" stays refused
    digits.remove_prefix(1);
    ok = !digits.empty() && digits.front() != '+' && digits.front() != '-';
  }
  const char* first = digits.data();
  const char* last = digits.data() + digits.size();
  std::from_chars_result res{first, std::errc::invalid_argument};
  if (ok) res = std::from_chars(first, last, value, std::chars_format::general);
  if (res.ec == std::errc::result_out_of_range) {
    append_quoted(why, text);
    why += " is outside the range of double (1e-308 to 1.8e308 in magnitude)";
  } else if (res.ec != std::errc() || res.ptr == first) {
    append_quoted(why, text);
    why += " is not a number";
  } else if (res.ptr != last) {
    why += "unexpected ";
    append_quoted(why, std::string_view(res.ptr, static_cast<std::size_t>(last - res.ptr)));
    why += " after the number in ";
    append_quoted(why, text);
  } else if (!std::isfinite(value)) {
    append_quoted(why, text);
    why += " is not a finite number";
  } else {
    return true;
  }
  return false;
}

inline bool looks_numeric(const std::vector<std::string>& names) {
  double v = 0.0;
  std::string why;
  for (const auto& n : names)
    if (!parse_number(n, v, why)) return false;
  return !names.empty();
}

/// "no column 'x' in the header (columns: ...)", located at the header line.
inline Error missing_column(std::string_view source, std::size_t header_line, const std::vector<std::string>& header,
                            std::string_view name) {
  std::string have;
  for (const auto& n : header) {
    if (!have.empty()) have += ", ";
    have += printable(n, 16);
    if (have.size() > 60) {
      have += ", ...";
      break;
    }
  }
  return make_error(ErrorCode::parse_error, location(source, header_line, 1), "no column '", printable(name),
                    "' in the header (columns: ", have, ")",
                    looks_numeric(header) ? "; this line looks like data: the file needs a header row" : "");
}

/// The parser's state between lines: `feed` each line (without its '\n'), then `finish`.
class CsvParser {
 public:
  CsvParser(std::string_view source, const CsvOptions& options) : options_(options) {
    table_.source = std::string(source);
  }

  /// False once max_rows rows are read: the caller may stop feeding.
  [[nodiscard]] bool wants_more() const noexcept { return table_.row_count < options_.max_rows; }
  [[nodiscard]] const CsvTable& table() const noexcept { return table_; }
  [[nodiscard]] bool have_header() const noexcept { return have_header_; }

  /// Reserves room for about `rows` more rows in every kept column.
  void reserve(std::size_t rows) {
    for (auto& c : table_.columns) c.reserve(c.size() + rows);
  }

  [[nodiscard]] Status feed(std::string_view line) {
    ++line_no_;
    if (line.size() > options_.max_line_bytes) return line_too_long(line_no_);
    if (line_no_ == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    if (is_skipped(line)) return {};
    if (!have_header_) return header(line);
    if (!wants_more()) return {};
    return row(line);
  }

  /// The error for line `line` (1-based) exceeding max_line_bytes.
  [[nodiscard]] Error line_too_long(std::size_t line) const {
    return make_error(ErrorCode::parse_error, location(table_.source, line, 1), "line longer than ",
                      options_.max_line_bytes, " bytes (not CSV text?)");
  }
  /// The number the next line fed will have.
  [[nodiscard]] std::size_t next_line() const noexcept { return line_no_ + 1; }
  [[nodiscard]] std::size_t max_line_bytes() const noexcept { return options_.max_line_bytes; }

  [[nodiscard]] Result<CsvTable> finish() && {
    if (!have_header_)
      return make_error(ErrorCode::parse_error, location(table_.source, line_no_ + 1, 1),
                        line_no_ == 0 ? "empty file (expected a header row, e.g. 'u,y')"
                                      : "no header row (the file holds only blank or comment lines)");
    return std::move(table_);
  }

 private:
  Status header(std::string_view line) {
    auto& names = table_.header;
    // Name → index in the header, over views into `line` (alive for this call): one hash
    // lookup per name instead of a scan of the names before it.
    std::unordered_map<std::string_view, std::size_t> index;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      const std::size_t end = comma == std::string_view::npos ? line.size() : comma;
      const Field f = trim_field(line, start, end);
      std::string_view name = f.text;
      if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
      if (name.empty())
        return make_error(ErrorCode::parse_error, location(table_.source, line_no_, f.column),
                          "empty column name in the header");
      if (name.find('"') != std::string_view::npos)
        return make_error(ErrorCode::parse_error, location(table_.source, line_no_, f.column),
                          "stray '\"' in column name '", printable(f.text), "'");
      if (names.size() >= options_.max_columns)
        return make_error(ErrorCode::parse_error, location(table_.source, line_no_, f.column),
                          "the header has more than ", options_.max_columns, " columns");
      if (!index.emplace(name, names.size()).second)
        return make_error(ErrorCode::parse_error, location(table_.source, line_no_, f.column),
                          "duplicate column name '", printable(name), "'");
      names.emplace_back(name);
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    table_.header_line = line_no_;
    have_header_ = true;

    slot_.assign(names.size(), npos);
    if (options_.columns.empty()) {
      table_.names = names;
      for (std::size_t j = 0; j < names.size(); ++j) slot_[j] = j;
    } else {
      for (const auto& want : options_.columns) {
        const auto it = index.find(want);
        if (it == index.end()) return missing_column(table_.source, line_no_, names, want);
        const std::size_t j = it->second;
        if (slot_[j] != npos)
          return make_error(ErrorCode::invalid_argument, location(table_.source, line_no_, 1), "column '",
                            printable(want), "' selected twice");
        slot_[j] = table_.names.size();
        table_.names.push_back(want);
      }
    }
    table_.columns.resize(table_.names.size());
    values_.resize(table_.names.size());
    return {};
  }

  Status row(std::string_view line) {
    const std::size_t width = table_.header.size();
    std::size_t count = 0, start = 0, extra_column = 0;
    std::optional<Error> bad;  // the first bad kept field; reported only if the field count is right
    while (true) {
      const std::size_t comma = line.find(',', start);
      const std::size_t end = comma == std::string_view::npos ? line.size() : comma;
      if (count < width) {
        if (const std::size_t s = slot_[count]; s != npos && !bad) {
          const Field f = trim_field(line, start, end);
          if (!parse_number(f.text, values_[s], why_))
            bad = make_error(ErrorCode::parse_error, location(table_.source, line_no_, f.column), "column '",
                             printable(table_.header[count]), "': ", why_);
        }
      } else if (count == width) {
        extra_column = trim_field(line, start, end).column;
      }
      ++count;
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (count != width) {
      const bool extra = count > width;
      return make_error(ErrorCode::parse_error, location(table_.source, line_no_, extra ? extra_column : line.size() + 1),
                        "row has ", count, extra ? " fields, more than" : " fields, fewer than", " the header's ", width,
                        " (line ", table_.header_line, ")");
    }
    if (bad) return *bad;
    for (std::size_t s = 0; s < values_.size(); ++s) table_.columns[s].push_back(values_[s]);
    if (table_.row_count == 0) table_.first_row_line = line_no_;
    table_.last_row_line = line_no_;
    ++table_.row_count;
    return {};
  }

  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
  CsvOptions options_;
  CsvTable table_;
  std::vector<std::size_t> slot_;  ///< header index → kept-column index, or npos
  std::vector<double> values_;     ///< the current row's kept values
  std::string why_;                ///< why the last field was refused
  std::size_t line_no_ = 0;
  bool have_header_ = false;
};

}  // namespace detail

/// Parses CSV `text`; `source` names it in messages (normally the file name).
[[nodiscard]] inline Result<CsvTable> parse_csv(std::string_view text, std::string_view source,
                                                const CsvOptions& options = {}) {
  detail::CsvParser parser(source, options);
  std::size_t pos = 0;
  while (pos < text.size() && parser.wants_more()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    MAGCTL_TRY(parser.feed(text.substr(pos, end - pos)));
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
  }
  return std::move(parser).finish();
}

/// Reads and parses the CSV file at `path`, one line at a time (file comment: memory).
/// `io_error` naming the file if it cannot be read.
[[nodiscard]] inline Result<CsvTable> read_csv(const std::string& path, const CsvOptions& options = {}) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return make_error(ErrorCode::io_error, printable(path, 160), ": is a directory, not a CSV file");
  const auto file_size = std::filesystem::file_size(path, ec);
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return make_error(ErrorCode::io_error, printable(path, 160), ": cannot open for reading");
  struct Closer {
    std::FILE* f;
    ~Closer() { std::fclose(f); }
  } closer{file};

  detail::CsvParser parser(path, options);
  constexpr std::size_t chunk = std::size_t(1) << 16;
  std::vector<char> buffer(chunk);
  std::string partial;  // a line that crosses a chunk boundary
  std::size_t consumed = 0, reserved_at = 0;
  bool done = false;
  while (!done && parser.wants_more()) {
    const std::size_t got = std::fread(buffer.data(), 1, chunk, file);
    if (got < chunk) {
      if (std::ferror(file)) return make_error(ErrorCode::io_error, printable(path, 160), ": read failed");
      done = true;
    }
    const std::string_view block(buffer.data(), got);
    std::size_t pos = 0;
    while (pos < block.size() && parser.wants_more()) {
      const std::size_t nl = block.find('\n', pos);
      if (nl == std::string_view::npos) {
        // A line without its end yet: bounded, so that a file without line ends (/dev/zero)
        // is refused after max_line_bytes, not buffered whole.
        if (partial.size() + (block.size() - pos) > parser.max_line_bytes())
          return parser.line_too_long(parser.next_line());
        partial.append(block.substr(pos));
        break;
      }
      const std::string_view piece = block.substr(pos, nl - pos);
      if (partial.empty()) {
        MAGCTL_TRY(parser.feed(piece));
      } else {
        partial.append(piece);
        MAGCTL_TRY(parser.feed(partial));
        partial.clear();
      }
      pos = nl + 1;
    }
    consumed += got;
    // Once the first rows show the bytes per row, reserve the columns for the rest of the file
    // (5 % spare), so they do not grow by doubling (peak 3× the data while a vector moves).
    const std::size_t rows = parser.table().rows();
    if (!ec && reserved_at == 0 && rows >= 256 && consumed < file_size) {
      const double per_row = double(consumed) / double(rows);
      parser.reserve(static_cast<std::size_t>(1.05 * double(file_size - consumed) / per_row) + 16);
      reserved_at = rows;
    }
  }
  if (!partial.empty() && parser.wants_more()) MAGCTL_TRY(parser.feed(partial));
  return std::move(parser).finish();
}

/// The kept column called `name`, as a view into `table`. A column the file does not have is
/// an error at the header line that lists the columns there are; one that it has but that was
/// not selected when reading is an `invalid_argument`.
[[nodiscard]] inline Result<std::span<const double>> column(const CsvTable& table, std::string_view name) {
  if (auto j = table.find(name)) return std::span<const double>(table.columns[*j]);
  if (std::find(table.header.begin(), table.header.end(), name) != table.header.end())
    return make_error(ErrorCode::invalid_argument, detail::location(table.source, table.header_line, 1), "column '",
                      printable(name), "' was not selected when the file was read");
  return detail::missing_column(table.source, table.header_line, table.header, name);
}

}  // namespace magctl::io
