// magctl-sim: run one closed-loop scenario (plant, reference, noise, delay, controller) and
// print its tracking metrics. The work is in sim_app.hpp (run_sim); docs/scenarios.md is the
// scenario schema.
#include <iostream>
#include <string_view>
#include <vector>

#include "sim_app.hpp"

int main(int argc, char** argv) {
  std::vector<std::string_view> args(argv + (argc > 0 ? 1 : 0), argv + argc);
  return magctl::sim_tool::run_sim(args, std::cout, std::cerr);
}
