// Samples per second through the exec rig (examples/rig/exec_rig.hpp, magctl-rig/1), beside
// the floors it is made of, in the same run:
//   exec_rig_trivial      ExecRig::apply against magctl-rig-misbehaving --trivial (replies "0")
//   exec_rig_bouc_wen     ExecRig::apply against magctl-rig-bouc-wen (a Bouc–Wen + mode simulation)
//   pipe_round_trip_cat   baseline: one 4-byte line written to /bin/cat and read back, plain
//                         blocking write/read (the operating system's pipe round trip)
//   in_process_rig        baseline: Rig::apply on a Rig that returns u (the virtual interface)
// items_per_second = samples/s. Target: exec_rig_trivial >= 50 000 samples/s.
//
// Build (see docs/benchmarks.md; the rigs are examples, so examples must be on):
//   cmake -S . -B build-bench-rig -DCMAKE_BUILD_TYPE=Release
//     -DCMAKE_CXX_FLAGS_RELEASE="-O3 -DNDEBUG -march=x86-64-v3" -DMAGCTL_BUILD_TESTS=OFF
//     -DMAGCTL_BUILD_BENCHMARKS=ON -DMAGCTL_BUILD_CHECKS=OFF
//   cmake --build build-bench-rig --target bench_rig -j2
#include <benchmark/benchmark.h>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "../examples/rig/exec_rig.hpp"

namespace {

using magctl::commission::ExecRig;
using magctl::commission::Rig;
using magctl::commission::RigInfo;

std::unique_ptr<ExecRig> start_or_exit(const std::string& command) {
  auto rig = ExecRig::start(command);
  if (!rig.ok()) {
    std::fprintf(stderr, "bench_rig: %s\n", rig.error().what().data());
    std::exit(1);
  }
  return std::move(rig).value();
}

void drive(benchmark::State& state, Rig& rig) {
  double u = 0;
  for (auto _ : state) {
    auto y = rig.apply(u);
    if (!y.ok()) {
      state.SkipWithError(y.error().what().data());
      break;
    }
    benchmark::DoNotOptimize(*y);
    u = u == 0 ? 0.5 : 0;
  }
  state.SetItemsProcessed(state.iterations());
}

void exec_rig_trivial(benchmark::State& state) {
  auto rig = start_or_exit(std::string("'") + MAGCTL_RIG_MISBEHAVING + "' --trivial");
  drive(state, *rig);
}
BENCHMARK(exec_rig_trivial)->UseRealTime();

void exec_rig_bouc_wen(benchmark::State& state) {
  auto rig = start_or_exit(std::string("'") + MAGCTL_RIG_BOUC_WEN + "'");
  drive(state, *rig);
}
BENCHMARK(exec_rig_bouc_wen)->UseRealTime();

void pipe_round_trip_cat(benchmark::State& state) {
  int to[2], from[2];
  if (pipe(to) != 0 || pipe(from) != 0) std::exit(1);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, to[0], 0);
  posix_spawn_file_actions_adddup2(&actions, from[1], 1);
  posix_spawn_file_actions_addclose(&actions, to[1]);
  posix_spawn_file_actions_addclose(&actions, from[0]);
  char arg0[] = "cat";
  char* argv[] = {arg0, nullptr};
  pid_t pid = -1;
  if (posix_spawn(&pid, "/bin/cat", &actions, nullptr, argv, environ) != 0) std::exit(1);
  posix_spawn_file_actions_destroy(&actions);
  close(to[0]);
  close(from[1]);
  char line[64];
  for (auto _ : state) {
    if (write(to[1], "0.5\n", 4) != 4) {
      state.SkipWithError("write to cat failed");
      break;
    }
    std::size_t got = 0;
    while (got == 0 || line[got - 1] != '\n') {
      const ssize_t n = read(from[0], line + got, sizeof line - got);
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    benchmark::DoNotOptimize(line[0]);
  }
  state.SetItemsProcessed(state.iterations());
  close(to[1]);
  close(from[0]);
  int status = 0;
  waitpid(pid, &status, 0);
}
BENCHMARK(pipe_round_trip_cat)->UseRealTime();

class EchoRig final : public Rig {
 public:
  EchoRig() { info_.sample_rate_hz = 10000, info_.u_min = -10, info_.u_max = 10; }
  [[nodiscard]] const RigInfo& info() const noexcept override { return info_; }

 protected:
  [[nodiscard]] magctl::Result<double> do_apply(double u, std::int64_t) override { return u; }

 private:
  RigInfo info_;
};

void in_process_rig(benchmark::State& state) {
  EchoRig rig;
  drive(state, rig);
}
BENCHMARK(in_process_rig);

}  // namespace

BENCHMARK_MAIN();
