// magctl-identify: identify a polynomial model (fir, arx, armax, oe, bj) from a CSV file.
// The work is in identify_app.hpp (run_identify); docs/tools.md is the reference.
#include <cstdio>
#include <iostream>
#include <string_view>
#include <vector>

#include <unistd.h>  // isatty: progress lines by default only on a terminal

#include "identify_app.hpp"

int main(int argc, char** argv) {
  std::vector<std::string_view> args(argv + (argc > 0 ? 1 : 0), argv + argc);
  return magctl::tools::run_identify(args, std::cout, std::cerr, isatty(fileno(stderr)) != 0);
}
