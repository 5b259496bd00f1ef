// Tests of the CSV reader (magctl/io/csv.hpp): what it accepts, and that every
// refusal is a parse_error whose message starts with "FILE:LINE:COLUMN:" pointing at the
// offending byte (positions counted by hand from the literal inputs below).
#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include "magctl/io/csv.hpp"

using magctl::ErrorCode;
using magctl::io::CsvOptions;
using magctl::io::parse_csv;

namespace {

std::string error_of(std::string_view text, std::string_view source = "data.csv") {
  auto r = parse_csv(text, source);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::parse_error);
  return std::string(r.error().what());
}

bool starts_with(const std::string& s, std::string_view prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

TEST_CASE("CSV: header, named columns, blanks, comments and CRLF", "[io][csv]") {
  const std::string_view text =
      "\xEF\xBB\xBF# recorded 2002-05-01\r\n"
      " t , \"u\" ,y\r\n"
      "0, 1.5 ,-2\r\n"
      "\r\n"
      "# a comment between rows\n"
      "1e-3,\t+0.25,3E2\n"
      "2,.5,7.";  // last line without a newline
  auto r = parse_csv(text, "rig.csv");
  REQUIRE(r.ok());
  const auto& t = *r;
  REQUIRE(t.names == std::vector<std::string>{"t", "u", "y"});
  CHECK(t.header_line == 2);
  REQUIRE(t.rows() == 3);
  CHECK(t.first_row_line == 3);
  CHECK(t.last_row_line == 7);
  CHECK(t.header == t.names);
  CHECK(t.columns[0] == std::vector<double>{0.0, 1e-3, 2.0});
  CHECK(t.columns[1] == std::vector<double>{1.5, 0.25, 0.5});
  CHECK(t.columns[2] == std::vector<double>{-2.0, 300.0, 7.0});
  auto u = magctl::io::column(t, "u");
  REQUIRE(u.ok());
  CHECK(std::vector<double>(u->begin(), u->end()) == std::vector<double>{1.5, 0.25, 0.5});
}

TEST_CASE("CSV: numbers round-trip exactly and subnormals are accepted", "[io][csv]") {
  auto r = parse_csv("x\n0.1\n-1.7976931348623157e308\n4.9406564584124654e-324\n", "n.csv");
  REQUIRE(r.ok());
  CHECK(r->columns[0][0] == 0.1);
  CHECK(r->columns[0][1] == -1.7976931348623157e308);
  CHECK(r->columns[0][2] > 0.0);
}

TEST_CASE("CSV: a header without rows is a valid, empty table", "[io][csv]") {
  auto r = parse_csv("u,y\n\n", "h.csv");
  REQUIRE(r.ok());
  CHECK(r->rows() == 0);
  CHECK(r->columns.size() == 2);
}

TEST_CASE("CSV: max_rows stops reading (and parsing) after that many rows", "[io][csv]") {
  CsvOptions o;
  o.max_rows = 2;
  auto r = parse_csv("u\n1\n2\n3\nnot a number\n", "m.csv", o);
  REQUIRE(r.ok());
  CHECK(r->rows() == 2);
}

TEST_CASE("CSV: every error names file, line and column", "[io][csv]") {
  SECTION("empty file") {
    CHECK(starts_with(error_of(""), "data.csv:1:1: empty file"));
  }
  SECTION("only comments and blank lines") {
    CHECK(starts_with(error_of("# c\n\n"), "data.csv:3:1: no header row"));
  }
  SECTION("empty column name") {
    CHECK(starts_with(error_of("u,,y\n"), "data.csv:1:3: empty column name"));
  }
  SECTION("duplicate column name") {
    CHECK(starts_with(error_of("u, y, u\n"), "data.csv:1:7: duplicate column name 'u'"));
  }
  SECTION("too many fields") {
    const auto m = error_of("u,y\n1,2\n3,4,5\n");
    CHECK(starts_with(m, "data.csv:3:5: row has 3 fields, more than the header's 2"));
  }
  SECTION("too few fields") {
    const auto m = error_of("u,y\n1,2\n3\n");
    CHECK(starts_with(m, "data.csv:3:2: row has 1 fields, fewer than the header's 2"));
  }
  SECTION("empty field") {
    CHECK(starts_with(error_of("u,y\n1, \n"), "data.csv:2:3: column 'y': empty field"));
  }
  SECTION("not a number") {
    CHECK(starts_with(error_of("u,y\n1,2\n1,abc\n"), "data.csv:3:3: column 'y': 'abc' is not a number"));
  }
  SECTION("trailing garbage") {
    const auto m = error_of("u,y\n  1.5x,2\n");
    CHECK(starts_with(m, "data.csv:2:3: column 'u': unexpected 'x' after the number"));
  }
  SECTION("from_chars accepts inf and nan: the reader refuses them") {
    CHECK(starts_with(error_of("u,y\n1,inf\n"), "data.csv:2:3: column 'y': 'inf' is not a finite number"));
    CHECK(starts_with(error_of("u,y\nnan,1\n"), "data.csv:2:1: column 'u': 'nan' is not a finite number"));
    CHECK(starts_with(error_of("u,y\n-infinity,1\n"), "data.csv:2:1: column 'u': '-infinity' is not a finite"));
    CHECK(starts_with(error_of("u,y\n1,+nan\n"), "data.csv:2:3: column 'y': '+nan' is not a finite"));
  }
  SECTION("numbers too large or too small for double") {
    CHECK(starts_with(error_of("u,y\n1,1e400\n"), "data.csv:2:3: column 'y': '1e400' is outside the range"));
    CHECK(starts_with(error_of("u,y\n-1e-400,1\n"), "data.csv:2:1: column 'u': '-1e-400' is outside the range"));
  }
  SECTION("sign and hexadecimal oddities") {
    CHECK(starts_with(error_of("u\n+-1\n"), "data.csv:2:1: column 'u': '+-1' is not a number"));
    CHECK(starts_with(error_of("u\n++1\n"), "data.csv:2:1: column 'u': '++1' is not a number"));
    CHECK(starts_with(error_of("u\n-\n"), "data.csv:2:1: column 'u': '-' is not a number"));
    CHECK(starts_with(error_of("u\n0x10\n"), "data.csv:2:1: column 'u': unexpected 'x10'"));
  }
  SECTION("quotes only around whole header names") {
    CHECK(starts_with(error_of("u\"x,y\n"), "data.csv:1:1: stray '\"'"));
  }
  SECTION("CRLF does not shift columns") {
    CHECK(starts_with(error_of("u,y\r\n1,q\r\n"), "data.csv:2:3: column 'y': 'q' is not a number"));
  }
  SECTION("non-printable bytes are not echoed raw") {
    const auto m = error_of(std::string_view("u\n\x01\x02\n", 5));
    CHECK(starts_with(m, "data.csv:2:1: column 'u': '?" "?' is not a number"));
  }
}

TEST_CASE("CSV: a missing column is an error at the header line listing the columns", "[io][csv]") {
  auto t = parse_csv("# c\nt,x,y\n0,1,2\n", "rig.csv");
  REQUIRE(t.ok());
  auto u = magctl::io::column(*t, "u");
  REQUIRE_FALSE(u.ok());
  CHECK(u.error().code == ErrorCode::parse_error);
  CHECK(std::string(u.error().what()) == "rig.csv:2:1: no column 'u' in the header (columns: t, x, y)");

  auto headerless = parse_csv("1.0,2.0\n3,4\n", "raw.csv");
  REQUIRE(headerless.ok());
  auto y = magctl::io::column(*headerless, "y");
  REQUIRE_FALSE(y.ok());
  CHECK(std::string(y.error().what()).find("looks like data: the file needs a header row") != std::string::npos);
}

TEST_CASE("CSV: files — unreadable paths are io_error naming the file", "[io][csv]") {
  auto missing = magctl::io::read_csv("/nonexistent/dir/data.csv");
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.error().code == ErrorCode::io_error);
  CHECK(std::string(missing.error().what()) == "/nonexistent/dir/data.csv: cannot open for reading");

  auto dir = magctl::io::read_csv("/tmp");
  REQUIRE_FALSE(dir.ok());
  CHECK(dir.error().code == ErrorCode::io_error);

  const std::string path = "magctl_csv_test_data.csv";
  {
    std::ofstream f(path, std::ios::binary);
    f << "u,y\n1,2\n3,x\n";
  }
  auto bad = magctl::io::read_csv(path);
  std::remove(path.c_str());
  REQUIRE_FALSE(bad.ok());
  CHECK(std::string(bad.error().what()) == path + ":3:3: column 'y': 'x' is not a number");
}

TEST_CASE("CSV: a very long file name keeps its tail and the location", "[io][csv]") {
  std::string name(300, 'd');  // built in place: GCC 12's -Warray-bounds misfires on string + literal
  name.append("/data.csv");
  const auto m = error_of("u\nz\n", name);
  CHECK(starts_with(m, "..."));
  CHECK(m.find("/data.csv:2:1: column 'u': 'z' is not a number") != std::string::npos);
}

TEST_CASE("CSV: a selection keeps only the named columns, in the order asked", "[io][csv]") {
  CsvOptions o;
  o.columns = {"y", "u"};
  // Column 'note' holds text: it is not selected, so it is counted but never parsed.
  auto r = parse_csv("u,note,y\n1,abc,10\n2,,20\n", "s.csv", o);
  REQUIRE(r.ok());
  CHECK(r->header == std::vector<std::string>{"u", "note", "y"});
  CHECK(r->names == std::vector<std::string>{"y", "u"});
  REQUIRE(r->columns.size() == 2);
  CHECK(r->columns[0] == std::vector<double>{10.0, 20.0});
  CHECK(r->columns[1] == std::vector<double>{1.0, 2.0});
  auto note = magctl::io::column(*r, "note");
  REQUIRE_FALSE(note.ok());
  CHECK(std::string(note.error().what()) == "s.csv:1:1: column 'note' was not selected when the file was read");

  SECTION("the field count is still checked in every row") {
    const auto bad = parse_csv("u,note,y\n1,abc,10\n2,20\n", "s.csv", o);
    REQUIRE_FALSE(bad.ok());
    CHECK(starts_with(std::string(bad.error().what()), "s.csv:3:5: row has 2 fields, fewer than the header's 3"));
  }
  SECTION("a selected column the header lacks fails at the header, before any row") {
    CsvOptions w;
    w.columns = {"u", "v"};
    const auto bad = parse_csv("# c\nu,y\n1,not a number\n", "s.csv", w);
    REQUIRE_FALSE(bad.ok());
    CHECK(std::string(bad.error().what()) == "s.csv:2:1: no column 'v' in the header (columns: u, y)");
  }
  SECTION("a bad number in a selected column is still refused") {
    const auto bad = parse_csv("u,note,y\n1,abc,1x\n", "s.csv", o);
    REQUIRE_FALSE(bad.ok());
    CHECK(starts_with(std::string(bad.error().what()), "s.csv:2:7: column 'y': unexpected 'x'"));
  }
}

TEST_CASE("CSV: read_csv gives what parse_csv gives, lines crossing its 64 KiB blocks", "[io][csv]") {
  // Rows of varying length (some far longer than a block), CRLF and LF mixed, comments, and a
  // last line without a newline: the file reader must join the pieces exactly as the text
  // reader splits them.
  std::string text = "\xEF\xBB\xBFt,u,y\n";
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pad(0, 40);
  for (int i = 0; i < 20000; ++i) {
    text += std::to_string(i) + "," + std::string(static_cast<std::size_t>(pad(rng)), ' ') + std::to_string(i % 97) +
            ".25," + std::to_string(-i) + "e-3";
    if (i % 5000 == 17) text += std::string(70000, ' ');  // one line longer than a block
    text += i % 3 == 0 ? "\r\n" : "\n";
    if (i % 1000 == 999) text += "# comment\n\n";
  }
  text += "1,2,3";
  const std::string path = "magctl_csv_test_blocks.csv";
  {
    std::ofstream f(path, std::ios::binary);
    f << text;
  }
  CsvOptions o;
  o.columns = {"y", "t"};
  auto from_file = magctl::io::read_csv(path, o);
  std::remove(path.c_str());
  auto from_text = parse_csv(text, path, o);
  REQUIRE(from_file.ok());
  REQUIRE(from_text.ok());
  CHECK(from_file->rows() == 20001);
  CHECK(from_file->columns == from_text->columns);
  CHECK(from_file->first_row_line == 2);
  CHECK(from_file->last_row_line == from_text->last_row_line);
  CHECK(from_file->columns[0][20000] == 3.0);
  CHECK(from_file->columns[1][123] == 123.0);
  CHECK(from_file->columns[0][123] == -0.123);
}

TEST_CASE("CSV: a line longer than 1 MiB is refused at its line, in memory and from a file", "[io][csv]") {
  const std::string long_line(std::size_t(3) << 20, '1');  // 3 MiB of digits, one "number"
  const std::string text = "u,y\n1,2\n" + long_line + ",2\n3,4\n";
  const std::string e = error_of(text, "long.csv");
  CHECK(starts_with(e, "long.csv:3:1: line longer than 1048576 bytes"));

  const std::string path = "csv_test_long_line.csv";
  {
    std::ofstream f(path, std::ios::binary);
    f << "u,y\n1,2\n" << long_line;  // and no line end at all
  }
  auto r = magctl::io::read_csv(path);
  std::remove(path.c_str());
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::parse_error);
  CHECK(starts_with(std::string(r.error().what()), path + ":3:1: line longer than 1048576 bytes"));
}

TEST_CASE("CSV: a header of more than 4096 columns is refused", "[io][csv]") {
  std::string header;
  for (int j = 0; j < 5000; ++j) header += (j ? ",c" : "c") + std::to_string(j);
  const std::string e = error_of("# wide\n" + header + "\n", "wide.csv");
  // Column 4097 starts after "c0,c1,...,c4095," : 4096 names and commas.
  std::size_t col = 1;
  for (int j = 0; j < 4096; ++j) col += std::to_string(j).size() + 2;
  CHECK(starts_with(e, "wide.csv:2:" + std::to_string(col) + ": the header has more than 4096 columns"));
}

TEST_CASE("CSV: the limits are options; a 10^5-column header is checked in linear time", "[io][csv]") {
  std::string header;
  for (int j = 0; j < 100000; ++j) header += (j ? ",c" : "c") + std::to_string(j);
  CsvOptions wide;
  wide.max_columns = 200000;
  wide.columns = {"c99999", "c0"};
  const auto start = std::chrono::steady_clock::now();
  auto r = parse_csv(header + "\n", "wide.csv", wide);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  REQUIRE(r.ok());
  CHECK(r->header.size() == 100000);
  CHECK(r->names == std::vector<std::string>{"c99999", "c0"});
  CHECK(seconds < 2.0);  // a pairwise check of the names took 21 s

  // A duplicate among them is still found, at its own column.
  const std::string dup = header + ",c50000";
  auto d = parse_csv(dup + "\n", "wide.csv", wide);
  REQUIRE_FALSE(d.ok());
  CHECK(starts_with(std::string(d.error().what()), "wide.csv:1:" + std::to_string(header.size() + 2) +
                                                       ": duplicate column name 'c50000'"));

  CsvOptions narrow;
  narrow.max_line_bytes = 16;
  CHECK(starts_with(std::string(parse_csv("u,y\n1,2\n12345678901234567\n", "n.csv", narrow).error().what()),
                    "n.csv:3:1: line longer than 16 bytes"));
}

TEST_CASE("CSV: /dev/zero is refused at its first line, not read without end", "[io][csv]") {
  std::ifstream probe("/dev/zero");
  if (!probe) return;
  auto r = magctl::io::read_csv("/dev/zero");
  REQUIRE_FALSE(r.ok());
  CHECK(starts_with(std::string(r.error().what()), "/dev/zero:1:1: line longer than 1048576 bytes"));
}
