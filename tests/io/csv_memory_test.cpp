// The CSV reader's memory bound (magctl/io/csv.hpp, file comment): reading two columns of a
// 50 MB file with 20 columns holds the two columns as double plus a line buffer, not the file.
//
// Measured with a replaced global operator new that counts the bytes live on the heap and
// their high-water mark: exact, deterministic, and about this call alone. (getrusage's
// maxrss is the process's high-water mark: it never falls, so writing the file first, or any
// earlier test, would hide the reader's own peak; and it counts pages, not bytes.)
#include <catch2/catch.hpp>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include "magctl/io/csv.hpp"

namespace {

std::size_t live_bytes = 0;
std::size_t peak_bytes = 0;

// Each block carries its size in a 16-byte prefix (keeps malloc's 16-byte alignment).
constexpr std::size_t prefix = 16;

void* counted_alloc(std::size_t n) {
  void* p = std::malloc(n + prefix);
  if (p == nullptr) throw std::bad_alloc();
  *static_cast<std::size_t*>(p) = n;
  live_bytes += n;
  if (live_bytes > peak_bytes) peak_bytes = live_bytes;
  return static_cast<char*>(p) + prefix;
}

void counted_free(void* q) noexcept {
  if (q == nullptr) return;
  void* p = static_cast<char*>(q) - prefix;
  live_bytes -= *static_cast<std::size_t*>(p);
  std::free(p);
}

}  // namespace

// Every overload that pairs with the deletes below (Catch2 allocates with nothrow new).
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }

TEST_CASE("CSV: reading 2 of 20 columns of a 50 MB file holds the 2 columns, not the file", "[io][csv]") {
  const std::string path = "magctl_csv_memory_test.csv";
  constexpr int unused = 18;
  std::size_t rows = 0;
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    REQUIRE(f != nullptr);
    std::fputs("t", f);
    for (int j = 0; j < unused / 2; ++j) std::fprintf(f, ",x%d", j);
    std::fputs(",u", f);
    for (int j = unused / 2; j < unused; ++j) std::fprintf(f, ",x%d", j);
    std::fputs(",y\n", f);
    long bytes = 0;
    char line[512];
    while (bytes < 50'000'000L) {
      const auto i = static_cast<long>(rows);
      int n = std::snprintf(line, sizeof line, "%ld", i);
      for (int j = 0; j < unused / 2; ++j) n += std::snprintf(line + n, sizeof line - std::size_t(n), ",%ld.%03d", i % 9973, j);
      n += std::snprintf(line + n, sizeof line - std::size_t(n), ",%ld.5", i % 1000);
      for (int j = unused / 2; j < unused; ++j) n += std::snprintf(line + n, sizeof line - std::size_t(n), ",%d.25e-3", j);
      n += std::snprintf(line + n, sizeof line - std::size_t(n), ",-%ld\n", i);
      std::fwrite(line, 1, std::size_t(n), f);
      bytes += n;
      ++rows;
    }
    std::fclose(f);
  }

  magctl::io::CsvOptions o;
  o.columns = {"u", "y"};
  const std::size_t before = live_bytes;
  peak_bytes = live_bytes;
  auto table = magctl::io::read_csv(path, o);
  const std::size_t peak = peak_bytes - before;
  std::remove(path.c_str());

  REQUIRE(table.ok());
  REQUIRE(table->rows() == rows);
  CHECK(table->columns[0][rows - 1] == double((rows - 1) % 1000) + 0.5);
  CHECK(table->columns[1][rows - 1] == -double(rows - 1));
  // The data: 2 columns × 8 bytes × rows (4.4 MB for 277 652 rows), reserved once from the
  // file size and the bytes per row of the first rows, with 5 % spare — here 17 % in all, as
  // the first rows' numbers have fewer digits than the later ones' (measured peak 5.19 MB) —
  // plus a 64 KiB block and the header's names. Holding the file would be 50 MB, all 20
  // columns 44 MB.
  const double data = 2.0 * sizeof(double) * double(rows);
  INFO("rows " << rows << ", peak heap " << peak << " bytes, selected data " << data << " bytes");
  CHECK(double(peak) <= 1.06 * data + 1'000'000.0);
  CHECK(double(peak) >= data);  // the bound is not vacuous: the counter sees the columns
}
