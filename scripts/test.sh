#!/usr/bin/env bash
# README's second command: set up, build everything and run the whole test suite.
# Options: --sanitize (ASan + UBSan build of the tests/ suite in build-sanitize/; the tools are
# fuzzed under ASan + UBSan by scripts/fuzz.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
preset=default
[ "${1:-}" = "--sanitize" ] && preset=sanitize
scripts/setup.sh test
if [ "$preset" = default ]; then
  # Every compile through the timing launcher; then no test TU may cost more than 240 CPU-s
  # (the slowest here costs 78: docs/benchmarks.md, "Build").
  cmake --preset "$preset" -DCMAKE_CXX_COMPILER_LAUNCHER="$PWD/scripts/build-times.sh;--wrap" >/dev/null
  : >build/build-times.log
  MAGCTL_BUILD_TIMES_LOG=$PWD/build/build-times.log cmake --build --preset "$preset" -j"$(nproc)"
  scripts/build-times.sh --check build/build-times.log 240
else
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j"$(nproc)"
fi
ctest --preset "$preset"
