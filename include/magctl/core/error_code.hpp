#pragma once
/// \file core/error_code.hpp
/// `ErrorCode`: why something could not be made or run, and its name (`to_string`).
/// Per-sample faults are not errors: they are status flags (core/status.hpp).

#include <cstdint>
#include <string_view>

namespace magctl {

/// Why something could not be made or run (not per-sample faults: those are status flags).
enum class ErrorCode : std::uint8_t {
  invalid_argument,    ///< a parameter breaks its rule (negative gain, inverted limits, ...)
  size_mismatch,       ///< lengths or dimensions that must agree do not
  non_finite,          ///< a NaN or infinity where a finite number is required
  insufficient_data,   ///< too few samples for the requested orders
  rank_deficient,      ///< data or a matrix is numerically singular (not exciting, unobservable)
  unstable,            ///< a polynomial or system that must be stable is not
  not_converged,       ///< an iterative method stopped without meeting its criterion
  parse_error,         ///< malformed text input (files, command lines)
  io_error,            ///< a file or device could not be read or written
  timeout,             ///< hardware that did not answer in time
};

/// The name of an error code, for messages and logs.
[[nodiscard]] constexpr std::string_view to_string(ErrorCode code) noexcept {
  switch (code) {
    case ErrorCode::invalid_argument: return "invalid argument";
    case ErrorCode::size_mismatch: return "size mismatch";
    case ErrorCode::non_finite: return "non-finite value";
    case ErrorCode::insufficient_data: return "insufficient data";
    case ErrorCode::rank_deficient: return "rank deficient";
    case ErrorCode::unstable: return "unstable";
    case ErrorCode::not_converged: return "not converged";
    case ErrorCode::parse_error: return "parse error";
    case ErrorCode::io_error: return "I/O error";
    case ErrorCode::timeout: return "timeout";
  }
  return "unknown error";
}

}  // namespace magctl
