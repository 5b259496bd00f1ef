#pragma once
// A fixed-bin latency histogram: the distribution of wake-up latencies and compute times of a
// periodic loop (periodic_loop.hpp), recorded in O(1) without touching the heap.
//
//   bins:       [0, w), [w, 2w), ..., [(n−1)w, n·w), and one overflow bin [n·w, ∞)
//   exact:      count, min, max, sum (so the mean is exact, not binned)
//   percentile: nearest rank (Hyndman & Fan 1996, definition 1): the q-th percentile is the
//               smallest recorded value v such that at least ⌈q/100 · count⌉ samples are ≤ v;
//               reported as the lower edge of the bin holding it (a resolution of one bin,
//               rounded down — as cyclictest's µs histogram truncates) or the exact minimum
//               when that is larger, and as the exact maximum when it falls in the overflow bin.
//
// Memory: (n + 1) counters allocated once, by the constructor; `record()` is noexcept, O(1),
// allocation-free. Values below zero are recorded in the first bin (and as the minimum).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace magctl::rt {

class Histogram {
 public:
  /// `bins` bins of `bin_ns` nanoseconds each (both at least 1), plus the overflow bin.
  Histogram(std::int64_t bin_ns, std::size_t bins)
      : bin_ns_(std::max<std::int64_t>(bin_ns, 1)), counts_(std::max<std::size_t>(bins, 1) + 1, 0) {}

  void record(std::int64_t ns) noexcept {
    const std::size_t last = counts_.size() - 1;
    const std::size_t bin =
        ns <= 0 ? 0 : std::min<std::size_t>(static_cast<std::size_t>(ns / bin_ns_), last);
    ++counts_[bin];
    ++count_;
    sum_ += ns;
    min_ = std::min(min_, ns);
    max_ = std::max(max_, ns);
  }

  /// Forgets every sample (the bins stay allocated).
  void reset() noexcept {
    std::fill(counts_.begin(), counts_.end(), 0);
    count_ = 0;
    sum_ = 0;
    min_ = std::numeric_limits<std::int64_t>::max();
    max_ = std::numeric_limits<std::int64_t>::min();
  }

  [[nodiscard]] long count() const noexcept { return count_; }
  /// Samples at or beyond the last regular bin's upper edge, `bins() · bin_ns()`.
  [[nodiscard]] long overflow() const noexcept { return counts_.back(); }
  [[nodiscard]] std::int64_t bin_ns() const noexcept { return bin_ns_; }
  [[nodiscard]] std::size_t bins() const noexcept { return counts_.size() - 1; }
  /// The count of bin `i` (`i == bins()` is the overflow bin); 0 out of range.
  [[nodiscard]] long at(std::size_t i) const noexcept { return i < counts_.size() ? counts_[i] : 0; }

  /// Exact; 0 when empty.
  [[nodiscard]] std::int64_t min() const noexcept { return count_ ? min_ : 0; }
  [[nodiscard]] std::int64_t max() const noexcept { return count_ ? max_ : 0; }
  [[nodiscard]] double mean() const noexcept {
    return count_ ? static_cast<double>(sum_) / static_cast<double>(count_) : 0.0;
  }

  /// Nearest-rank percentile, `q` in [0, 100] (clamped), rounded down to its bin; 0 when empty.
  [[nodiscard]] std::int64_t percentile(double q) const noexcept {
    if (count_ == 0) return 0;
    if (!(q > 0.0)) return min();  // also NaN: the smallest sample
    const double rank_real = std::ceil(std::min(q, 100.0) / 100.0 * static_cast<double>(count_));
    const long rank = std::clamp(static_cast<long>(rank_real), 1L, count_);
    long seen = 0;
    for (std::size_t i = 0; i + 1 < counts_.size(); ++i) {
      seen += counts_[i];
      if (seen >= rank) return std::max(static_cast<std::int64_t>(i) * bin_ns_, min_);
    }
    return max_;  // the rank lies in the overflow bin
  }
  [[nodiscard]] std::int64_t p50() const noexcept { return percentile(50.0); }
  [[nodiscard]] std::int64_t p99() const noexcept { return percentile(99.0); }

 private:
  std::int64_t bin_ns_;
  std::vector<long> counts_;
  long count_ = 0;
  std::int64_t sum_ = 0;
  std::int64_t min_ = std::numeric_limits<std::int64_t>::max();
  std::int64_t max_ = std::numeric_limits<std::int64_t>::min();
};

}  // namespace magctl::rt
