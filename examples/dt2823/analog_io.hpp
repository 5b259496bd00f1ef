#pragma once
// `AnalogIo`: the sample-level interface a control loop uses, one A/D input and one D/A output
// in volts. Modelled by the DT2823 adapter (dt2823.hpp, on any `PortIo`) and by the comedilib
// backend (comedi_io.hpp), so the same loop runs on the register-level board, on the hundreds
// of boards Comedi drives, and on the simulated board.
//
// | expression           | meaning                                                          |
// |----------------------|------------------------------------------------------------------|
// | `A::scalar_type`     | float or double                                                  |
// | `a.read_volts()`     | `Result<S>`: one A/D sample in volts, or why not (timeout, error bit, driver error) |
// | `a.write_volts(v)`   | `Status`: v clamped to the command limit, converted, written      |
// | `a.zero_output()`    | `Status`: the D/A driven to 0 V, best effort even when the board misbehaves |
// | `ca.faults()`        | `Fault`: `saturated` if the last command was clamped, `sensor_timeout` if the last read timed out |
//
// All noexcept and heap-free per sample.
#include <concepts>

#include <magctl/core/error.hpp>
#include <magctl/core/status.hpp>
#include <magctl/core/types.hpp>

namespace dt2823 {

template <class A>
concept AnalogIo = requires(A a, const A ca, typename A::scalar_type v) {
  requires magctl::Scalar<typename A::scalar_type>;
  { a.read_volts() } noexcept -> std::same_as<magctl::Result<typename A::scalar_type>>;
  { a.write_volts(v) } noexcept -> std::same_as<magctl::Status>;
  { a.zero_output() } noexcept -> std::same_as<magctl::Status>;
  { ca.faults() } noexcept -> std::convertible_to<magctl::Fault>;
};

}  // namespace dt2823
