#!/usr/bin/env bash
# Per-TU compile times of a build: wall and CPU seconds and peak RSS of every compile and link,
# the ten slowest, and the total CPU time.
#
# Usage: scripts/build-times.sh [--preset NAME] [--dir DIR] [--source DIR] [--reuse] [-j N]
#                               [--target T]... [--top N] [-- extra cmake configure args]
#   --preset NAME  configure with CMakePresets.json's preset NAME (default: default)
#   --dir DIR      build directory (default: the preset's binaryDir)
#   --source DIR   source tree (default: this repository)
#   --reuse        keep what is built (only what is out of date is compiled and timed);
#                  without it the directory is cleaned first (`cmake --build DIR --target clean`)
#   -j N           parallel jobs (default 1: CPU time is what is measured, and -j1 keeps the
#                  peak RSS of one TU from disturbing another)
#   --target T     build only T (repeatable; default: all)
#   --top N        how many of the slowest steps to list (default 10)
#   --budget S     fail (exit 3) when one compile step costs more than S CPU seconds (user + sys),
#                  naming each: the per-TU budget of the build (scripts/test.sh checks 240)
# The compiler and linker are run through this script (CMAKE_CXX_COMPILER_LAUNCHER and
# CMAKE_CXX_LINKER_LAUNCHER, set in the cache), which writes one line per step to
# DIR/build-times.log: wall s, user s, sys s, peak RSS KiB, output file.
# Outside a timed build (MAGCTL_BUILD_TIMES_LOG unset) the launcher just runs the command.
#
#   scripts/build-times.sh --check LOG S   the budget check alone, on a log a build wrote
#                                          through the launcher (scripts/test.sh does this)
set -euo pipefail

self=$(readlink -f "$0")

# over_budget LOG S DIR: the compile steps of LOG above S CPU seconds, one per line.
over_budget() {
  awk -v b="$2" '$5 ~ /\.o$/ && $2 + $3 > b { printf "  %.1f CPU-s  %s\n", $2 + $3, $5 }' "$1" | sed "s|$3/||"
}

if [ "${1:-}" = "--check" ]; then
  [ $# = 3 ] || { echo "usage: build-times.sh --check LOG BUDGET_S" >&2; exit 2; }
  over=$(over_budget "$2" "$3" "$(dirname "$(readlink -f "$2")")")
  if [ -n "$over" ]; then
    echo "build-times: over the per-TU budget of $3 CPU-s:"
    echo "$over"
    exit 3
  fi
  echo "build-times: $(grep -c '\.o$' "$2" || true) compiled TUs, each within the per-TU budget of $3 CPU-s"
  exit 0
fi

if [ "${1:-}" = "--wrap" ]; then
  shift
  if [ -z "${MAGCTL_BUILD_TIMES_LOG:-}" ]; then exec "$@"; fi
  out=?
  prev=
  for a in "$@"; do
    [ "$prev" = "-o" ] && out=$a
    prev=$a
  done
  case "$out" in /*|\?) ;; *) out=$PWD/$out ;; esac
  tfile=$(mktemp)
  status=0
  /usr/bin/time -o "$tfile" -f "%e %U %S %M" "$@" || status=$?
  # time(1) prefixes "Command exited with non-zero status N" on failure: keep the last line.
  printf '%s %s\n' "$(tail -n 1 "$tfile")" "$out" >>"$MAGCTL_BUILD_TIMES_LOG"
  rm -f "$tfile"
  exit "$status"
fi

preset=default
dir=
src=$(cd "$(dirname "$self")/.." && pwd)
reuse=0
jobs=1
top=10
budget=
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --preset) preset=$2; shift 2 ;;
    --dir) dir=$2; shift 2 ;;
    --source) src=$(cd "$2" && pwd); shift 2 ;;
    --reuse) reuse=1; shift ;;
    -j) jobs=$2; shift 2 ;;
    -j*) jobs=${1#-j}; shift ;;
    --target) targets+=(--target "$2"); shift 2 ;;
    --top) top=$2; shift 2 ;;
    --budget) budget=$2; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n '2,26p' "$self"; exit 0 ;;
    *) echo "build-times.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done

configure=(cmake -S "$src" --preset "$preset")
[ -n "$dir" ] && configure+=(-B "$dir")
"${configure[@]}" -DCMAKE_CXX_COMPILER_LAUNCHER="$self;--wrap" \
  -DCMAKE_CXX_LINKER_LAUNCHER="$self;--wrap" "$@" >/dev/null
if [ -z "$dir" ]; then  # the preset's binaryDir (the presets here spell it ${sourceDir}/NAME)
  dir=$(grep -A3 "\"name\": *\"$preset\"" "$src/CMakePresets.json" \
        | sed -n 's/.*"binaryDir": *"\${sourceDir}\/\([^"]*\)".*/\1/p' | head -n 1)
  [ -n "$dir" ] || { echo "build-times.sh: no binaryDir for preset '$preset'; give --dir" >&2; exit 2; }
  dir=$src/$dir
fi
dir=$(cd "$dir" && pwd)
log=$dir/build-times.log
[ "$reuse" = 1 ] || cmake --build "$dir" --target clean >/dev/null
: >"$log"

load_before=$(cut -d' ' -f1-3 /proc/loadavg)
total_file=$(mktemp)
status=0
MAGCTL_BUILD_TIMES_LOG=$log /usr/bin/time -o "$total_file" -f "%e %U %S" \
  cmake --build "$dir" -j"$jobs" "${targets[@]}" >"$dir/build-times.out" 2>&1 || status=$?
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
read -r wall user sys < <(tail -n 1 "$total_file")
rm -f "$total_file"

echo "build-times: $dir ($preset preset, -j$jobs), $(wc -l <"$log") steps"
[ "$status" = 0 ] || echo "build-times: THE BUILD FAILED (status $status); see $dir/build-times.out"
echo "slowest $top (wall s, CPU s = user + sys, peak RSS MiB, output):"
awk '{ printf "%8.1f %8.1f %7.0f  %s\n", $1, $2 + $3, $4 / 1024, $5 }' "$log" \
  | sort -k2,2 -g -r | awk -v n="$top" 'NR <= n' \
  | sed "s|$dir/||"
awk -v wall="$wall" -v user="$user" -v sys="$sys" '
  { cpu += $2 + $3; if ($4 > rss) rss = $4 }
  /header_check/ { hc += $2 + $3; nhc++ }
  $5 !~ /\.(o|gch|pch)$/ { ln += $2 + $3; nln++ }
  END {
    printf "steps: %.1f CPU-min (largest peak RSS %.0f MiB); of which %d header self-checks %.0f CPU-s, %d links %.0f CPU-s\n",
           cpu / 60, rss / 1024, nhc, hc, nln, ln
    printf "whole build: %.1f min wall, %.1f CPU-min (user + sys, make and cmake included)\n",
           wall / 60, (user + sys) / 60
  }' "$log"
echo "load average: $load_before before, $load_after after"
if [ -n "$budget" ] && [ "$status" = 0 ]; then
  over=$(over_budget "$log" "$budget" "$dir")
  if [ -n "$over" ]; then
    echo "build-times: over the per-TU budget of $budget CPU-s:"
    echo "$over"
    exit 3
  fi
  echo "build-times: every compiled TU within the per-TU budget of $budget CPU-s"
fi
exit "$status"
