#pragma once
// `StuckBitMonitor`: stuck A/D data bits and a reading pinned at one code, found from the codes
// themselves while the command moves. The adapter (dt2823.hpp) feeds it every command it writes
// and every A/D word it reads; a verdict is an Error from read_volts, so the loop that reads
// trips its guard (0 V) like on any other A/D fault.
//
// For each data bit j (0 … 14), and for the word as a whole, it keeps what happened since it
// last changed: the readings, the reading-to-reading changes, the span of the readings' signed
// counts and the span of the commands written. A verdict needs `window` readings since then
// and a command that spanned at least `min_command_span_v` over them:
//   pinned      the word has not changed: stuck data lines, or a sensor that does not follow
//               the actuator.
//   stuck bit   bit j has not changed although the readings spanned ≥ 4·2^j counts in at least
//               `min_changes` changes: a signal that moves across four blocks of 2^j counts in
//               that many steps cannot keep bit j (which alternates every 2^j counts) constant.
// Measured from the bit's last change, not over fixed windows, so a bit that sticks while the
// loop runs is judged on what followed: the run-away it causes (the command driven to the
// limit) is in the span. A still command decides nothing (a still actuator reads one code).
//
// What it cannot see: a bit the signal never crosses (a high bit stuck at the level the signal
// has anyway, or one that shifts the reading by more than four times the span — e.g. bit 15,
// or bit 14 while the output moves by less than 4·2^14 counts), and anything while the command
// stays still. docs/dt2823.md, "Safety", lists it.
//
// Per reading: O(16) updates, noexcept, no heap.
#include <algorithm>
#include <array>
#include <cstdint>

#include <magctl/core/error.hpp>

#include "conversions.hpp"

namespace dt2823 {

struct StuckBitParams {
  long window = 400;               ///< readings per verdict (0.1 s at 4 kHz); 0: the monitor is off
  double min_command_span_v = 0.1; ///< the command must move this much in a window for a verdict, > 0
  long min_changes = 64;           ///< reading-to-reading changes before a never-changing bit is stuck, ≥ 1
};

[[nodiscard]] inline magctl::Status check(const StuckBitParams& p, const char* who) noexcept {
  if (p.window < 0 || p.window > 100'000'000)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": window = ", p.window,
                              " must be 0 (off) ... 1e8 samples");
  if (!(p.min_command_span_v > 0) || !(p.min_command_span_v < 1e3))
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": min_command_span_v = ", p.min_command_span_v,
                              " must be > 0 and finite");
  if (p.min_changes < 1 || (p.window > 0 && p.min_changes >= p.window))
    return magctl::make_error(magctl::ErrorCode::invalid_argument, who, ": min_changes = ", p.min_changes,
                              " must be >= 1 and below the window (", p.window, ")");
  return {};
}

class StuckBitMonitor {
 public:
  StuckBitMonitor() noexcept = default;
  explicit StuckBitMonitor(const StuckBitParams& p) noexcept : p_(p) {}

  /// A command written (volts, after the clamp).
  void command(double v) noexcept {
    if (p_.window == 0 || v != v) return;
    last_command_ = v;
    have_command_ = true;
    for (Since& s : since_) {
      s.cmd_min = std::min(s.cmd_min, v);
      s.cmd_max = std::max(s.cmd_max, v);
    }
  }

  /// A word read, with its signed count: an io_error naming the stuck bit or the pinned word
  /// once the evidence is there, else ok.
  [[nodiscard]] magctl::Status reading(std::uint16_t word, std::int32_t count) noexcept {
    if (p_.window == 0) return {};
    const bool first = !started_;
    started_ = true;
    const std::uint16_t flipped = first ? 0xFFFF : std::uint16_t(word ^ last_);
    last_ = word;
    for (int j = 0; j <= word_slot; ++j) {
      Since& s = since_[std::size_t(j)];
      const bool changed = j == word_slot ? flipped != 0 : ((flipped >> j) & 1u) != 0;
      if (changed) {  // from this reading on, and the command held while it was taken
        s = Since{};
        s.readings = 1;
        s.count_min = s.count_max = count;
        if (have_command_) s.cmd_min = s.cmd_max = last_command_;
        continue;
      }
      ++s.readings;
      s.changes += flipped != 0;
      s.count_min = std::min(s.count_min, count);
      s.count_max = std::max(s.count_max, count);
    }
    const Since& w = since_[word_slot];
    if (w.readings >= p_.window && w.cmd_max - w.cmd_min >= p_.min_command_span_v)
      return magctl::make_error(magctl::ErrorCode::io_error, "Dt2823: A/D reading pinned at ", hex16(word).view(),
                                " for ", w.readings, " samples while the command moved ", w.cmd_max - w.cmd_min,
                                " V (stuck data bits, or a sensor that does not follow the actuator)");
    for (int j = 0; j < word_slot; ++j) {
      const Since& s = since_[std::size_t(j)];
      if (s.readings >= p_.window && s.cmd_max - s.cmd_min >= p_.min_command_span_v && s.changes >= p_.min_changes &&
          std::int64_t(s.count_max) - s.count_min >= (std::int64_t(4) << j))
        return magctl::make_error(magctl::ErrorCode::io_error, "Dt2823: A/D data bit ", j, " stuck at ", (word >> j) & 1,
                                  ": it has not changed in ", s.readings, " samples whose readings span ",
                                  s.count_max - s.count_min, " counts in ", s.changes,
                                  " changes while the command moved ", s.cmd_max - s.cmd_min, " V");
    }
    return {};
  }

  void reset() noexcept {
    since_ = {};
    started_ = have_command_ = false;
  }
  [[nodiscard]] const StuckBitParams& params() const noexcept { return p_; }

 private:
  static constexpr int word_slot = 15;  ///< since_[0 … 14]: the data bits; since_[15]: the word
  struct Since {
    long readings = 0, changes = 0;
    std::int32_t count_min = 0, count_max = 0;
    double cmd_min = 1e300, cmd_max = -1e300;
  };

  StuckBitParams p_{};
  std::array<Since, 16> since_{};
  std::uint16_t last_ = 0;
  bool started_ = false;
  double last_command_ = 0;
  bool have_command_ = false;
};

}  // namespace dt2823
