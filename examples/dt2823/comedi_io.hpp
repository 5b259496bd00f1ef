#pragma once
// `ComediIo`: the `AnalogIo` interface (analog_io.hpp) on comedilib, so the controller that runs
// on the DT2823 adapter also runs on any board a Comedi driver supports — the DT2823 itself
// through the kernel's dt282x driver (docs/dt2823.md, "Through Comedi").
//
//   open:   comedi_open(device); the first analog-input and analog-output subdevices
//           (comedi_find_subdevice_by_type); each channel's range and maxdata
//   read:   comedi_data_read(ai, channel, range, aref) → comedi_to_phys → volts
//   write:  clamp (±4 V) → comedi_from_phys → comedi_data_write(ao, channel, range, aref)
//
// Comedi's values are straight binary counts 0 … maxdata; comedi_to_phys / comedi_from_phys
// apply the range the driver reports, so no coding is assumed here (the dt282x driver flips
// bit 15 for two's-complement jumpers itself). A reading at either end of the range is
// reported by comedi_to_phys as NaN (out-of-range behaviour COMEDI_OOR_NAN): an Error here.
//
// Built only when comedilib is found (`DT2823_HAS_COMEDI`, set by CMake). Per sample: one
// ioctl, noexcept, no heap. Move-only; the destructor zeroes the output and closes the device.
#include <cmath>
#include <utility>

#include <comedilib.h>

#include <magctl/core/error.hpp>
#include <magctl/core/status.hpp>

#include "conversions.hpp"

namespace dt2823 {

template <magctl::Scalar S>
struct ComediParams {
  const char* device = "/dev/comedi0";
  unsigned ai_channel = 0, ao_channel = 0;
  unsigned ai_range = 0, ao_range = 0;  ///< range indices (comedi_get_range; 0 is ±10 V on the DT2823)
  unsigned aref = AREF_DIFF;            ///< the DT2823's inputs are differential
  CommandClamp<S> clamp{};
};

template <magctl::Scalar S = double>
class ComediIo {
 public:
  using scalar_type = S;
  using Params = ComediParams<S>;

  /// Opens the device and finds its subdevices. Errors (io_error / invalid_argument) name the
  /// device and comedilib's reason (no such device: the driver is not configured, see
  /// comedi_config).
  [[nodiscard]] static magctl::Result<ComediIo> open(const Params& p) noexcept {
    MAGCTL_TRY(check(p.clamp, "ComediIo: clamp"));
    if (p.device == nullptr || *p.device == '\0')
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "ComediIo: device name is empty");
    comedi_loglevel(0);  // errors come back as Error values, not as comedilib's own prints
    comedi_t* dev = comedi_open(p.device);
    if (dev == nullptr)
      return magctl::make_error(magctl::ErrorCode::io_error, "ComediIo: comedi_open(", p.device,
                                ") failed: ", comedi_strerror(comedi_errno()),
                                " (is a Comedi driver attached? comedi_config ", p.device, " dt282x 0x240,...)");
    ComediIo io(dev, p);
    const int ai = comedi_find_subdevice_by_type(dev, COMEDI_SUBD_AI, 0);
    const int ao = comedi_find_subdevice_by_type(dev, COMEDI_SUBD_AO, 0);
    if (ai < 0 || ao < 0)
      return magctl::make_error(magctl::ErrorCode::io_error, "ComediIo: ", p.device, " has no ",
                                ai < 0 ? "analog input" : "analog output", " subdevice");
    io.ai_ = unsigned(ai);
    io.ao_ = unsigned(ao);
    io.ai_range_ = comedi_get_range(dev, io.ai_, p.ai_channel, p.ai_range);
    io.ao_range_ = comedi_get_range(dev, io.ao_, p.ao_channel, p.ao_range);
    io.ai_max_ = comedi_get_maxdata(dev, io.ai_, p.ai_channel);
    io.ao_max_ = comedi_get_maxdata(dev, io.ao_, p.ao_channel);
    if (io.ai_range_ == nullptr || io.ao_range_ == nullptr || io.ai_max_ == 0 || io.ao_max_ == 0)
      return magctl::make_error(magctl::ErrorCode::invalid_argument, "ComediIo: ", p.device, ": channel or range out of bounds (ai ",
                                p.ai_channel, " range ", p.ai_range, ", ao ", p.ao_channel, " range ", p.ao_range, "): ",
                                comedi_strerror(comedi_errno()));
    comedi_set_global_oor_behavior(COMEDI_OOR_NAN);
    return io;
  }

  ComediIo(ComediIo&& o) noexcept
      : dev_(std::exchange(o.dev_, nullptr)), p_(o.p_), ai_(o.ai_), ao_(o.ao_), ai_range_(o.ai_range_),
        ao_range_(o.ao_range_), ai_max_(o.ai_max_), ao_max_(o.ao_max_) {}
  ComediIo& operator=(ComediIo&&) = delete;
  ComediIo(const ComediIo&) = delete;
  ComediIo& operator=(const ComediIo&) = delete;
  ~ComediIo() {
    if (dev_ == nullptr) return;
    if (ao_range_ != nullptr) (void)zero_output();
    comedi_close(dev_);
  }

  [[nodiscard]] magctl::Result<S> read_volts() noexcept {
    lsampl_t data = 0;
    if (comedi_data_read(dev_, ai_, p_.ai_channel, p_.ai_range, p_.aref, &data) < 0) {
      faults_ = magctl::Fault::sensor_timeout;
      return magctl::make_error(magctl::ErrorCode::io_error, "ComediIo: comedi_data_read: ", comedi_strerror(comedi_errno()));
    }
    const double v = comedi_to_phys(data, ai_range_, ai_max_);
    if (std::isnan(v)) {
      faults_ = magctl::Fault::sensor_timeout;
      return magctl::make_error(magctl::ErrorCode::io_error, "ComediIo: A/D reading ", static_cast<long long>(data),
                                " is at the end of the range (over-range)");
    }
    faults_ = magctl::Fault::none;
    return S(v);
  }

  [[nodiscard]] magctl::Status write_volts(S v) noexcept {
    bool clamped = false;
    const S c = p_.clamp.apply(v, clamped);
    command_faults_ = clamped ? magctl::Fault::saturated : magctl::Fault::none;
    return write(double(c));
  }

  [[nodiscard]] magctl::Status zero_output() noexcept { return write(0.0); }

  [[nodiscard]] magctl::Fault faults() const noexcept { return faults_ | command_faults_; }

 private:
  ComediIo(comedi_t* dev, const Params& p) noexcept : dev_(dev), p_(p) {}

  [[nodiscard]] magctl::Status write(double v) noexcept {
    const lsampl_t data = comedi_from_phys(v, ao_range_, ao_max_);
    if (comedi_data_write(dev_, ao_, p_.ao_channel, p_.ao_range, p_.aref, data) < 0)
      return magctl::make_error(magctl::ErrorCode::io_error, "ComediIo: comedi_data_write: ", comedi_strerror(comedi_errno()));
    return {};
  }

  comedi_t* dev_ = nullptr;
  Params p_;
  unsigned ai_ = 0, ao_ = 0;
  comedi_range* ai_range_ = nullptr;
  comedi_range* ao_range_ = nullptr;
  lsampl_t ai_max_ = 0, ao_max_ = 0;
  magctl::Fault faults_ = magctl::Fault::none;
  magctl::Fault command_faults_ = magctl::Fault::none;
};

}  // namespace dt2823
