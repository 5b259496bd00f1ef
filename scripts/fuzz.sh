#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for a bounded time, starting from its
# committed seeds (fuzz/seeds/<name>/) and the corpus of earlier runs (build-fuzz/corpus/<name>/).
# A crash, a sanitizer report, an input slower than 1 s or a peak RSS over 256 MB fails the run:
# every target still runs, then fuzz.sh exits 1 naming the failed ones (the end of each one's
# report is printed, the whole of it is in build-fuzz/logs/, the input in build-fuzz/artifacts/).
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
scripts/setup.sh test
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j"$(nproc)"
shopt -s nullglob
targets=(build-fuzz/fuzz/*-fuzz)
if [ ${#targets[@]} -eq 0 ]; then echo "fuzz.sh: no fuzz targets"; exit 0; fi
mkdir -p build-fuzz/artifacts build-fuzz/logs
# ASan keeps up to 256 MB of freed blocks in quarantine (to catch use after free), which alone
# would reach the RSS limit in a long run; 64 MB keeps the limit about the code. UBSan reports
# with a stack.
export ASAN_OPTIONS=${ASAN_OPTIONS:-quarantine_size_mb=64}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
failed=()
for t in "${targets[@]}"; do
  name=$(basename "$t")
  corpus=build-fuzz/corpus/$name; mkdir -p "$corpus"
  seeds=fuzz/seeds/${name%-fuzz}
  log=build-fuzz/logs/$name.log
  echo "fuzz.sh: $name for ${seconds}s"
  if "$t" -max_total_time="$seconds" -max_len=4096 -timeout=1 -rss_limit_mb=256 \
       -artifact_prefix="build-fuzz/artifacts/$name-" "$corpus" $( [ -d "$seeds" ] && echo "$seeds" ) >"$log" 2>&1; then
    tail -n 3 "$log"
  else
    tail -n 80 "$log"
    echo "fuzz.sh: $name FAILED (log: $log)"
    failed+=("$name")
  fi
done
if [ ${#failed[@]} -ne 0 ]; then echo "fuzz.sh: failed: ${failed[*]}" >&2; exit 1; fi
echo "fuzz.sh: ${#targets[@]} targets, no failure"
