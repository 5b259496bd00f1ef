// The histogram's statistics against values worked out by hand on small synthetic sets, and
// against an independent nearest-rank percentile (sort, take element ⌈q/100 · n⌉) on a large one.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "latency_stats.hpp"

using magctl::rt::Histogram;

TEST_CASE("Histogram: 1..100 us, whole microseconds", "[rt][latency_stats]") {
  Histogram h(1000, 10000);
  for (std::int64_t us = 100; us >= 1; --us) h.record(us * 1000);  // order must not matter
  CHECK(h.count() == 100);
  CHECK(h.min() == 1000);
  CHECK(h.max() == 100'000);
  CHECK(h.mean() == Approx(50'500.0));  // (1 + 100) / 2 us
  // Nearest rank: p50 is the 50th smallest (50 us), p99 the 99th, p100 the largest; a value on
  // a bin edge is reported exactly.
  CHECK(h.p50() == 50'000);
  CHECK(h.p99() == 99'000);
  CHECK(h.percentile(100.0) == 100'000);
  CHECK(h.percentile(1.0) == 1000);
  CHECK(h.percentile(0.5) == 1000);  // rank ⌈0.5⌉ = 1
  CHECK(h.percentile(0.0) == 1000);  // the minimum
  CHECK(h.overflow() == 0);
}

TEST_CASE("Histogram: bin rounding, the overflow bin and the exact mean", "[rt][latency_stats]") {
  Histogram h(1000, 10000);  // regular bins up to 10 ms
  for (std::int64_t v : {9999, 1500, 12'345'678, 2500, 2500}) h.record(v);
  // sorted: 1500, 2500, 2500, 9999, 12345678
  CHECK(h.count() == 5);
  CHECK(h.overflow() == 1);
  CHECK(h.p50() == 2000);                // rank ⌈2.5⌉ = 3 → 2500 ns, in bin [2000, 3000)
  CHECK(h.percentile(80.0) == 9000);     // rank 4 → 9999 ns, in bin [9000, 10000)
  CHECK(h.percentile(20.0) == 1500);     // rank 1 → 1500 ns: its bin's edge is below the minimum
  CHECK(h.percentile(40.0) == 2000);     // rank 2 → 2500 ns
  CHECK(h.p99() == 12'345'678);          // rank 5 is in the overflow bin: the exact maximum
  CHECK(h.mean() == Approx(12'362'177.0 / 5.0));
  CHECK(h.min() == 1500);
  CHECK(h.max() == 12'345'678);
  CHECK(h.at(2) == 2);
  CHECK(h.at(9) == 1);
  CHECK(h.at(h.bins()) == 1);
  CHECK(h.at(h.bins() + 5) == 0);
}

TEST_CASE("Histogram: empty, negative values, reset", "[rt][latency_stats]") {
  Histogram h(100, 50);
  CHECK(h.count() == 0);
  CHECK(h.p50() == 0);
  CHECK(h.max() == 0);
  CHECK(h.mean() == 0.0);
  h.record(-40);
  h.record(250);
  CHECK(h.min() == -40);
  CHECK(h.at(0) == 1);  // below zero counts in the first bin
  CHECK(h.at(2) == 1);
  CHECK(h.mean() == Approx(105.0));
  CHECK(h.p99() == 200);
  h.reset();
  CHECK(h.count() == 0);
  CHECK(h.at(2) == 0);
  h.record(70);
  CHECK(h.min() == 70);
  CHECK(h.max() == 70);
}

TEST_CASE("Histogram: percentiles agree with nearest rank on sorted data", "[rt][latency_stats]") {
  std::mt19937_64 rng(20261217);
  std::lognormal_distribution<double> latency(std::log(30'000.0), 0.6);  // ≈ 30 us median
  constexpr std::int64_t bin = 1000;
  Histogram h(bin, 10000);
  std::vector<std::int64_t> values;
  for (int i = 0; i < 20001; ++i) {
    const auto v = static_cast<std::int64_t>(latency(rng));
    values.push_back(v);
    h.record(v);
  }
  std::sort(values.begin(), values.end());
  const auto n = static_cast<double>(values.size());
  for (double q : {1.0, 10.0, 50.0, 90.0, 99.0, 99.9}) {
    const auto rank = static_cast<std::size_t>(std::ceil(q / 100.0 * n));
    const std::int64_t exact = values[rank - 1];
    const std::int64_t expected = exact >= 10000 * bin ? values.back() : std::max(exact / bin * bin, values.front());
    INFO("q = " << q << ", exact value " << exact);
    CHECK(h.percentile(q) == expected);
  }
  std::int64_t sum = 0;
  for (auto v : values) sum += v;
  CHECK(h.mean() == Approx(static_cast<double>(sum) / n).epsilon(1e-12));
  CHECK(h.max() == values.back());
  CHECK(h.min() == values.front());
}
