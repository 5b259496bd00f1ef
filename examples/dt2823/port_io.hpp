#pragma once
// Port I/O for a 16-bit ISA register board: the `PortIo` concept and the Linux x86 backend.
//
// | expression            | meaning                                              |
// |-----------------------|------------------------------------------------------|
// | `io.read16(off)`      | `std::uint16_t`: one 16-bit read at base + off, noexcept  |
// | `io.write16(off, v)`  | one 16-bit write of v at base + off, noexcept        |
//
// Offsets are the register offsets of docs/dt2823.md (0x0 … 0xE). A backend is a value; the adapter
// (dt2823.hpp) holds it. Three backends: `LinuxPortIo` here (ioperm + inw/outw), the register
// model `SimulatedBoard` (simulated_board.hpp) and `RecordingIo` (recording_io.hpp), which
// wraps any other and keeps every access.
//
// `LinuxPortIo` exists only where <sys/io.h> does (Linux on x86: `DT2823_HAS_PORT_IO` is 1).
// `open(base)` asks the kernel for the 16 ports with ioperm(2); without the privilege
// (CAP_SYS_RAWIO, i.e. root) the call fails with EPERM, in a sandbox or a kernel without port
// I/O with ENOSYS, and `open` returns an Error saying which — no inw/outw is ever executed
// without permission, so there is no SIGSEGV.
#include <cerrno>
#include <concepts>
#include <cstdint>
#include <cstring>

#include <magctl/core/error.hpp>

#include "conversions.hpp"

#if defined(__linux__) && (defined(__x86_64__) || defined(__i386__)) && __has_include(<sys/io.h>)
#include <sys/io.h>
#define DT2823_HAS_PORT_IO 1
#else
#define DT2823_HAS_PORT_IO 0
#endif

namespace dt2823 {

template <class Io>
concept PortIo = requires(Io io, std::uint16_t offset, std::uint16_t value) {
  { io.read16(offset) } noexcept -> std::same_as<std::uint16_t>;
  { io.write16(offset, value) } noexcept;
};

/// Size of the board's I/O window: 16 bytes from the base address.
inline constexpr unsigned port_window = 16;

#if DT2823_HAS_PORT_IO
/// Real port I/O on Linux x86: ioperm for [base, base + 16), inw/outw at base + offset.
/// Move-only; the destructor gives the ports back.
class LinuxPortIo {
 public:
  /// Asks for the ports. Errors: base not 16-byte aligned or beyond 0x3F0 (ISA I/O space
  /// ioperm can grant is 0 … 0x3FF); ioperm refused (EPERM: run as root or with CAP_SYS_RAWIO).
  [[nodiscard]] static magctl::Result<LinuxPortIo> open(unsigned base) noexcept {
    if (base % port_window != 0 || base > 0x3FFu - (port_window - 1))
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "LinuxPortIo: base address ",
                                hex16(static_cast<std::uint16_t>(base)).view(),
                                " must be 16-byte aligned and at most 0x03F0 (ISA I/O space)");
    if (::ioperm(base, port_window, 1) != 0) {
      const int err = errno;
      return magctl::make_error(magctl::ErrorCode::io_error, "LinuxPortIo: ioperm(", hex16(static_cast<std::uint16_t>(base)).view(),
                                ", 16) failed: ", std::strerror(err),
                                err == EPERM    ? " (port I/O needs root or CAP_SYS_RAWIO)"
                                : err == ENOSYS ? " (this kernel or sandbox offers no port I/O)"
                                                : "");
    }
    return LinuxPortIo(base);
  }

  LinuxPortIo(LinuxPortIo&& o) noexcept : base_(o.base_), owned_(o.owned_) { o.owned_ = false; }
  LinuxPortIo& operator=(LinuxPortIo&&) = delete;
  LinuxPortIo(const LinuxPortIo&) = delete;
  LinuxPortIo& operator=(const LinuxPortIo&) = delete;
  ~LinuxPortIo() {
    if (owned_) (void)::ioperm(base_, port_window, 0);
  }

  [[nodiscard]] std::uint16_t read16(std::uint16_t offset) noexcept {
    return ::inw(static_cast<unsigned short>(base_ + offset));
  }
  void write16(std::uint16_t offset, std::uint16_t value) noexcept {
    ::outw(value, static_cast<unsigned short>(base_ + offset));
  }
  [[nodiscard]] unsigned base() const noexcept { return base_; }

 private:
  explicit LinuxPortIo(unsigned base) noexcept : base_(base), owned_(true) {}
  unsigned base_;
  bool owned_;
};
#endif

}  // namespace dt2823
