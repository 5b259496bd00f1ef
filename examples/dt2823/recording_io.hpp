#pragma once
// `RecordingIo<Io>`: a `PortIo` that forwards every access to another and keeps it — offset,
// value, read or write — so tests can compare the register sequences with the thesis's
// (sine.c, msmc.c) and a user can log what the adapter did to a real board.
//
// The log has a fixed capacity chosen at construction (one allocation then); accesses beyond it
// are counted in `dropped()`, never allocate, so the per-access path stays heap-free.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "port_io.hpp"

namespace dt2823 {

struct Access {
  std::uint16_t offset = 0;
  std::uint16_t value = 0;
  bool write = false;
  friend bool operator==(const Access&, const Access&) = default;
};

template <PortIo Io>
class RecordingIo {
 public:
  explicit RecordingIo(Io&& inner, std::size_t capacity = 1u << 16) : inner_(static_cast<Io&&>(inner)) {
    log_.reserve(capacity);
  }

  [[nodiscard]] std::uint16_t read16(std::uint16_t offset) noexcept {
    const std::uint16_t v = inner_.read16(offset);
    keep({offset, v, false});
    return v;
  }
  void write16(std::uint16_t offset, std::uint16_t value) noexcept {
    inner_.write16(offset, value);
    keep({offset, value, true});
  }

  [[nodiscard]] const std::vector<Access>& log() const noexcept { return log_; }
  /// Only the writes, in order (what a sequence "does").
  [[nodiscard]] std::vector<Access> writes() const {
    std::vector<Access> w;
    for (const Access& a : log_)
      if (a.write) w.push_back(a);
    return w;
  }
  [[nodiscard]] std::size_t dropped() const noexcept { return dropped_; }
  void clear() noexcept {
    log_.clear();
    dropped_ = 0;
  }
  [[nodiscard]] Io& inner() noexcept { return inner_; }
  [[nodiscard]] const Io& inner() const noexcept { return inner_; }

 private:
  void keep(const Access& a) noexcept {
    if (log_.size() < log_.capacity()) log_.push_back(a);  // no reallocation: capacity reserved
    else ++dropped_;
  }

  Io inner_;
  std::vector<Access> log_;
  std::size_t dropped_ = 0;
};

}  // namespace dt2823
