#pragma once
/// \file core/error.hpp
/// `Error{code, message}` and `Result<T>`: how construction-time failures are reported.
///
/// magctl never throws. A factory returns `Result<Component>`; the error names the parameter
/// and the rule it broke. The message lives in a fixed buffer, so errors can be made in
/// firmware without a heap (and without pulling in printf). Accessing the value of a failed
/// `Result` aborts; a hosted build first writes the error to stderr (`MAGCTL_REPORT_BAD_ACCESS`,
/// core/result.hpp), a terse or bare-metal one links no stdio for it.
///
/// ## `MAGCTL_TERSE_ERRORS` (opt-in, for small firmware)
/// By default `Message::append(double)` formats numbers in double with `std::log10`, `std::pow`
/// and `std::llround`. On a core without a double-precision FPU (Cortex-M4F) that one function
/// links soft-float double arithmetic and libm's `pow`/`log` — about 6 KB of flash — even when
/// the program never makes an error, because every factory's error path refers to it.
/// Defining `MAGCTL_TERSE_ERRORS` (the same way in every translation unit of a program:
/// `Message`'s inline members differ, so mixing is an ODR violation) replaces that formatter
/// by one in float arithmetic with no libm call and no double operation:
/// - error codes and the literal text of every message are unchanged, and numbers keep the
///   default's layout ("0.5", "1.2872", "2e14", "1.23457e-7", "inf", "nan");
/// - numbers are scaled into [1, 10) by exact float powers of ten (at most five roundings, one
///   for |exponent| ≤ 10), so the last printed digit can differ by one from the default's
///   correctly rounded digit; at most 7 significant digits (`sig` is clamped to 1 … 7);
/// - a double is narrowed to float first; one beyond float's range is written as a bound
///   (">3.40282e38", "<-3.40282e38", "<1.4013e-45", ">-1.4013e-45");
/// - integers are formatted with 32-bit divisions only (no libgcc `__udivmoddi4`, 0.7 KB);
/// - the three number formatters are kept out of line (GCC/Clang `noinline`): one copy each.
/// Numbers are kept rather than dropped because some are not the caller's input (the spectral
/// radius a stability check computed, the overflowing 1/φ), and the formatter costs ≈ 0.8 KB
/// once on a Cortex-M4F, not per message. The macro changes nothing but the formatting: the
/// float-only spectral numerics of core/spectral.hpp have their own macro,
/// `MAGCTL_FLOAT_SPECTRAL` (a firmware image for such a core defines both).
///
/// The pieces, one header each: core/error_code.hpp (`ErrorCode`, `to_string`),
/// core/message.hpp (`Message`; its number formatters in core/detail/number_format.hpp),
/// core/result.hpp (`Error`, `make_error`, `Result`, `Status`, `MAGCTL_TRY`).

#include "magctl/core/error_code.hpp"
#include "magctl/core/message.hpp"
#include "magctl/core/result.hpp"
