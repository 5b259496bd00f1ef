// Runs N steps of one variant of one control case (benchmarks/control_cases.hpp), for counting
// instructions under callgrind: scripts/callgrind-steps.sh runs it for N and 2N steps and
// prints (Ir(2N) − Ir(N)) / N, so that start-up and construction cancel.
//
//   bench_callgrind_steps CASE VARIANT SCALAR N
//     CASE     pid | pid_incremental | observer | smc | vg_smc | super_twisting | thesis |
//              thesis_sgn | loop   (loop: the harness alone, an empty step)
//     VARIANT  lib | scalar | dynamic | floor | minimal | dynamic_naive (the last two: thesis*,
//              observer and thesis* only; pid_repetitive: lib, and minimal = the memory's
//              equation written bare, without its guards; exit status 3 where a case has none)
//     SCALAR   float | double
//   bench_callgrind_steps --list   prints every CASE
//
// Not a Google Benchmark program (it has its own main); the build names it bench_callgrind_steps.
// Build with -march=x86-64-v3: valgrind 3.19 cannot decode AVX-512.

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "bare_repetitive.hpp"
#include "control_cases.hpp"

#include <magctl/control/repetitive.hpp>

namespace bench {
namespace {

template <class S>
struct Loop {  // the harness alone: read a sample, produce something from it
  S step(const Sample<S>& s) { return s.r; }
};

template <class V, class S>
int run(long n) {
  V v;
  asm volatile("" : : "r"(&v) : "memory");  // the state lives in memory, as in bench_control
  const Inputs<S>& in = inputs<S>();
  std::size_t i = 0;
  S sum = 0;
  for (long k = 0; k < n; ++k) {
    S u = v.step(in.s[i]);
    asm volatile("" : "+m"(u) : : "memory");  // as benchmark::DoNotOptimize
    sum += u;
    i = i + 1 == table_size ? 0 : i + 1;
  }
  std::printf("%.17g\n", double(sum));
  return 0;
}

/// The PID of PidCase with a period memory (N = 80, 3-tap Q): against "pid lib", the memory's
/// own instructions per step.
template <class S>
struct RepetitivePid {
  Repetitive<Pid<S>> rc = make_repetitive<256>(Pid<S>::make(pid_params<S>()).value(),
                                               RepetitiveParams<S>{.period = S(80), .gain = S(0.05), .lead = 3})
                              .value();
  S step(const Sample<S>& s) noexcept { return rc.step(s.r, s.y); }
};

/// bare_repetitive.hpp's memory on the same PID: the floor of the memory's formulation.
template <class S>
struct BareRepetitivePid {
  BareRepetitive<Pid<S>, S> rc{Pid<S>::make(pid_params<S>()).value()};
  S step(const Sample<S>& s) noexcept { return rc.step(s.r, s.y); }
};

template <class Case, class S>
int run_variant(std::string_view variant, long n) {
  if (variant == "lib") return run<typename Case::Lib, S>(n);
  if (variant == "scalar") return run<typename Case::Scalar, S>(n);
  if (variant == "dynamic") return run<typename Case::Dynamic, S>(n);
  if (variant == "floor") return run<Floor<S, Case::floor_fmas>, S>(n);
  if constexpr (HasMinimal<Case>)
    if (variant == "minimal") return run<typename Case::Minimal, S>(n);
  if constexpr (HasDynamicNaive<Case>)
    if (variant == "dynamic_naive") return run<typename Case::DynamicNaive, S>(n);
  if (variant == "minimal" || variant == "dynamic_naive") {
    std::printf("n/a\n");  // this case has no such variant
    return 3;
  }
  std::fprintf(stderr, "unknown variant '%.*s' (lib, scalar, dynamic, floor, minimal, dynamic_naive)\n",
               int(variant.size()), variant.data());
  return 2;
}

template <class S>
int run_case(std::string_view c, std::string_view variant, long n) {
  if (c == "pid") return run_variant<PidCase<S>, S>(variant, n);
  if (c == "pid_incremental") return run_variant<IncrementalPidCase<S>, S>(variant, n);
  if (c == "observer") return run_variant<ObserverCase<S>, S>(variant, n);
  if (c == "smc") return run_variant<SmcCase<S>, S>(variant, n);
  if (c == "vg_smc") return run_variant<VariableGainCase<S>, S>(variant, n);
  if (c == "super_twisting") return run_variant<SuperTwistingCase<S>, S>(variant, n);
  if (c == "pid_repetitive") {
    if (variant == "lib") return run<RepetitivePid<S>, S>(n);
    if (variant == "minimal") return run<BareRepetitivePid<S>, S>(n);
    std::printf("n/a\n");
    return 3;
  }
  if (c == "thesis") return run_variant<ControllerCase<S, false>, S>(variant, n);
  if (c == "thesis_sgn") return run_variant<ControllerCase<S, true>, S>(variant, n);
  if (c == "loop") return run<Loop<S>, S>(n);
  std::fprintf(stderr, "unknown case '%.*s' (try --list)\n", int(c.size()), c.data());
  return 2;
}

}  // namespace
}  // namespace bench

int main(int argc, char** argv) {
  if (argc == 2 && std::strcmp(argv[1], "--list") == 0) {
    std::puts("pid\npid_repetitive\npid_incremental\nobserver\nsmc\nvg_smc\nsuper_twisting\nthesis\nthesis_sgn\nloop");
    return 0;
  }
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s CASE lib|scalar|dynamic|floor|minimal|dynamic_naive float|double N   (or --list)\n", argv[0]);
    return 2;
  }
  const long n = std::strtol(argv[4], nullptr, 10);
  if (n <= 0) {
    std::fprintf(stderr, "N = %s must be a positive number of steps\n", argv[4]);
    return 2;
  }
  const std::string_view scalar = argv[3];
  if (scalar == "float") return bench::run_case<float>(argv[1], argv[2], n);
  if (scalar == "double") return bench::run_case<double>(argv[1], argv[2], n);
  std::fprintf(stderr, "unknown scalar '%s' (float, double)\n", argv[3]);
  return 2;
}
