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
// `check_port_base(base)` is the one rule for a base address (the program's `--hardware`, the
// `dt2823:` rig and `LinuxPortIo::open` all apply it before any port is touched): it must fit 16
// bits (no truncation to some other port), be aligned to the board's 16-byte register block,
// stay out of 0x000–0x0FF (the system board's: DMA controllers, interrupt controllers, timer,
// keyboard controller, RTC — no ISA board may decode there) and end at or below 0x3FF (an ISA
// board decodes 10 address lines; a higher base would alias a lower one).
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
#include <string_view>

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

/// The lowest base an ISA board may use: 0x000–0x0FF belong to the system board.
inline constexpr unsigned long long first_isa_board_port = 0x100;
/// The highest base whose 16-byte window ends inside the ISA board's 10-bit decode (0x3FF).
inline constexpr unsigned long long last_isa_board_base = 0x400 - port_window;

/// "0x1000000000": a port base for messages, whatever its width.
struct HexAddress {
  char text[19];
  int size;
  [[nodiscard]] constexpr std::string_view view() const noexcept { return {text, std::size_t(size)}; }
};
[[nodiscard]] constexpr HexAddress hex_address(unsigned long long v) noexcept {
  constexpr const char* digits = "0123456789ABCDEF";
  HexAddress h{{'0', 'x'}, 2};
  int n = 1;
  while (n < 16 && (v >> (4 * n)) != 0) ++n;
  n = n < 3 ? 3 : n;  // "0x240", "0x000"
  for (int i = n - 1; i >= 0; --i) h.text[h.size++] = digits[(v >> (4 * i)) & 0xF];
  h.text[h.size] = '\0';
  return h;
}

/// The base-address rule (header comment): an Error naming the base and the reason, or ok.
[[nodiscard]] inline magctl::Status check_port_base(unsigned long long base) noexcept {
  const auto hex = hex_address(base);
  if (base > 0xFFFF)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, "port base ", hex.view(),
                              " does not fit 16 bits (the x86 I/O space is 0x0000 ... 0xFFFF)");
  if (base % port_window != 0)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, "port base ", hex.view(),
                              " must be 16-byte aligned (the board's register block is 16 bytes: 0x200, 0x210, ... 0x240 ...)");
  if (base < first_isa_board_port)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, "port base ", hex.view(),
                              " lies in 0x000 ... 0x0FF, the system board's ports (DMA and interrupt controllers, timer, "
                              "keyboard controller, RTC): no ISA board may use them");
  if (base > last_isa_board_base)
    return magctl::make_error(magctl::ErrorCode::invalid_argument, "port base ", hex.view(),
                              " must be at most 0x3F0: an ISA board decodes 10 address lines (0x000 ... 0x3FF)");
  return {};
}

#if DT2823_HAS_PORT_IO
/// Real port I/O on Linux x86: ioperm for [base, base + 16), inw/outw at base + offset.
/// Move-only; the destructor gives the ports back.
class LinuxPortIo {
 public:
  /// Asks for the ports. Errors: a base `check_port_base` refuses (no port touched, ioperm not
  /// called); ioperm refused (EPERM: run as root or with CAP_SYS_RAWIO; ENOSYS: no port I/O).
  [[nodiscard]] static magctl::Result<LinuxPortIo> open(unsigned long long base_address) noexcept {
    if (auto s = check_port_base(base_address); !s.ok())
      return magctl::make_error(s.error().code, "LinuxPortIo: ", s.error().what());
    const auto base = static_cast<unsigned>(base_address);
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
