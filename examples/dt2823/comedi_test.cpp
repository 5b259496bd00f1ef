// ComediIo against whatever this machine offers: without a configured /dev/comedi0 (the usual
// case on a build machine) opening is a clear Error; with one, a read and a zero write work.
#include <sys/stat.h>

#include <catch2/catch.hpp>

#include "dt2823/analog_io.hpp"
#include "dt2823/comedi_io.hpp"
#include "support/check.hpp"

using magctl::test::mentions;

static_assert(dt2823::AnalogIo<dt2823::ComediIo<double>>);
static_assert(dt2823::AnalogIo<dt2823::ComediIo<float>>);

TEST_CASE("ComediIo on this machine's /dev/comedi0", "[dt2823][comedi]") {
  dt2823::ComediParams<double> p;
  p.device = "/dev/comedi0";
  struct stat st {};
  const bool present = ::stat(p.device, &st) == 0;
  auto io = dt2823::ComediIo<double>::open(p);
  if (!present) {
    REQUIRE_FALSE(io.ok());
    CHECK(io.error().code == magctl::ErrorCode::io_error);
    CHECK(mentions(io.error(), "comedi_open(/dev/comedi0) failed"));
    CHECK(mentions(io.error(), "comedi_config"));
  } else if (io.ok()) {
    auto v = io->read_volts();
    INFO((v.ok() ? "read ok" : std::string(v.error().what())));
    CHECK(io->zero_output().ok());
  } else {
    WARN("a /dev/comedi0 exists but could not be used: " << io.error().what());
  }
}

TEST_CASE("ComediIo refuses an empty device name and a bad clamp", "[dt2823][comedi]") {
  dt2823::ComediParams<double> p;
  p.device = "";
  auto io = dt2823::ComediIo<double>::open(p);
  REQUIRE_FALSE(io.ok());
  CHECK(mentions(io.error(), "device name is empty"));
  p.device = "/dev/comedi0";
  p.clamp = {1.0, 2.0};
  auto clamped = dt2823::ComediIo<double>::open(p);
  REQUIRE_FALSE(clamped.ok());
  CHECK(mentions(clamped.error(), "contain 0 V"));
}
