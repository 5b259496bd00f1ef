#pragma once
// The D/A goes to 0 V whenever control stops — on a fault, on a normal exit, when an exception
// unwinds, and on SIGINT / SIGTERM:
//
//   install_stop_handlers()   SIGINT and SIGTERM set `stop_requested` (a volatile
//                             std::sig_atomic_t: the only thing the handler does, so it is
//                             async-signal-safe); the loop reads it before every tick
//                             (rt::run_periodic's `stop`) and ends; no I/O from the handler.
//   SafeOutput<A> guard(io)   RAII: its destructor calls io.zero_output() (normal return and
//                             exception unwinding alike); `trip()` zeroes at once (a fault in
//                             the tick) and remembers that it did.
//
// The zeroing itself is the backend's (Dt2823::zero_output writes 0 V even when the ready bit
// hangs; ComediIo writes comedi_from_phys(0)).
#include <csignal>

#include <magctl/core/error.hpp>

#include "analog_io.hpp"

namespace dt2823 {

/// Set to 1 by SIGINT / SIGTERM once `install_stop_handlers` ran; cleared by the caller.
inline volatile std::sig_atomic_t stop_requested = 0;

extern "C" inline void dt2823_stop_handler(int) { stop_requested = 1; }

/// SIGINT and SIGTERM → `stop_requested = 1` (sigaction, SA_RESTART off so a sleeping loop wakes).
[[nodiscard]] inline magctl::Status install_stop_handlers() noexcept {
  struct sigaction sa {};
  sa.sa_handler = dt2823_stop_handler;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  for (int sig : {SIGINT, SIGTERM})
    if (sigaction(sig, &sa, nullptr) != 0)
      return magctl::make_error(magctl::ErrorCode::io_error, "install_stop_handlers: sigaction(", sig, ") failed");
  return {};
}

template <AnalogIo A>
class SafeOutput {
 public:
  explicit SafeOutput(A& io) noexcept : io_(io) {}
  SafeOutput(const SafeOutput&) = delete;
  SafeOutput& operator=(const SafeOutput&) = delete;
  ~SafeOutput() { (void)io_.zero_output(); }

  /// Zeroes the output now (a fault); the destructor zeroes it again.
  magctl::Status trip() noexcept {
    tripped_ = true;
    return io_.zero_output();
  }
  [[nodiscard]] bool tripped() const noexcept { return tripped_; }

 private:
  A& io_;
  bool tripped_ = false;
};

}  // namespace dt2823
