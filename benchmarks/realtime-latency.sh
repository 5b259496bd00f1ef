#!/usr/bin/env bash
# The periodic loop (examples/rt, magctl-rt-latency) side by side with rt-tests' cyclictest: the
# same 250 µs period, duration, priority, memory locking and CPU, on this machine, one after the
# other in one run; prints a markdown table of wake-up latency (average, p50, p99, max), the
# overruns and the loop/cyclictest ratios (docs/realtime.md).
#
#   benchmarks/realtime-latency.sh [DURATION_S] [BUILD_DIR]
#
# Defaults: DURATION_S = 20, BUILD_DIR = build-rt-bench (configured and magctl-rt-latency built
# there when missing). Environment: PRIORITY (80), CPU (the last CPU), LOAD_US (the loop's dummy
# compute per tick, 0).
#
# SCHED_FIFO and mlockall need root: without it both programs run at SCHED_OTHER with pageable
# memory, and the table says so. cyclictest comes from rt-tests (scripts/setup.sh bench).
# Percentiles are nearest rank on 1 µs bins, rounded down, for both programs; cyclictest's
# histogram is in whole µs, so are its minimum and maximum.
set -euo pipefail

duration=${1:-20}
build=${2:-build-rt-bench}
priority=${PRIORITY:-80}
cpu=${CPU:-$(($(nproc) - 1))}
load_us=${LOAD_US:-0}
rate=4000
interval_us=250
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

[[ "$duration" =~ ^[0-9]+$ && "$duration" -gt 0 ]] || { echo "realtime-latency: DURATION_S = $duration must be a positive integer" >&2; exit 1; }
[[ "$priority" =~ ^[0-9]+$ && "$priority" -le 99 ]] || { echo "realtime-latency: PRIORITY = $priority must be 0..99" >&2; exit 1; }

if ! command -v cyclictest >/dev/null; then
  "$root/scripts/setup.sh" bench || true
  command -v cyclictest >/dev/null || { echo "realtime-latency: cyclictest not found (rt-tests; scripts/setup.sh bench as root)" >&2; exit 1; }
fi

bin="$build/examples/rt/magctl-rt-latency"
if [[ ! -x "$bin" ]]; then
  cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DMAGCTL_BUILD_TESTS=OFF -DMAGCTL_BUILD_CHECKS=OFF >/dev/null
  cmake --build "$build" --target magctl-rt-latency -j2 >/dev/null
fi

note=""
loop_flags=(--rate "$rate" --duration "$duration" --cpu "$cpu" --load-us "$load_us" --json)
ct_flags=(-q -t1 -i "$interval_us" -D "$duration" -a "$cpu" -h 10000 --laptop)
if [[ "$(id -u)" -eq 0 && "$priority" -gt 0 ]]; then
  loop_flags+=(--priority "$priority" --lock)
  ct_flags+=(-p "$priority" -m)
  sched="SCHED_FIFO $priority, mlockall"
else
  sched="SCHED_OTHER, pageable memory"
  note="Not root: both ran at SCHED_OTHER without mlockall (SCHED_FIFO needs root or CAP_SYS_NICE)."
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Both programs run under the same power-management request: /dev/cpu_dma_latency held at 0
# by this shell when it may (cyclictest's own request is turned off with --laptop).
if { exec 3>/dev/cpu_dma_latency; } 2>/dev/null; then
  printf '\0\0\0\0' >&3
  pmqos="cpu_dma_latency 0 for both"
else
  pmqos="cpu_dma_latency not set"
fi

load_before=$(cut -d' ' -f1-3 /proc/loadavg)
"$bin" "${loop_flags[@]}" >"$tmp/loop.json"
cyclictest "${ct_flags[@]}" --json="$tmp/ct.json" >"$tmp/ct.txt" 2>"$tmp/ct.err" || {
  echo "realtime-latency: cyclictest failed:" >&2; cat "$tmp/ct.err" >&2; exit 1; }
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

# One JSON number by key, from the first line that has it (both files are flat enough).
num() { grep -o "\"$2\": *[-0-9.e+]*" "$1" | head -n "${3:-1}" | tail -n 1 | sed 's/.*: *//'; }

# The loop: wakeup_ns is the first histogram object in its JSON.
wake=$(grep '"wakeup_ns"' "$tmp/loop.json")
l_avg=$(grep -o '"mean": [-0-9.e+]*' <<<"$wake" | sed 's/.*: //')
l_p50=$(grep -o '"p50": [-0-9]*' <<<"$wake" | sed 's/.*: //')
l_p99=$(grep -o '"p99": [-0-9]*' <<<"$wake" | sed 's/.*: //')
l_max=$(grep -o '"max": [-0-9]*' <<<"$wake" | sed 's/.*: //')
l_ticks=$(num "$tmp/loop.json" ticks)
l_over=$(num "$tmp/loop.json" overruns)
l_skip=$(num "$tmp/loop.json" skipped)
l_deadlines=$(num "$tmp/loop.json" deadlines)
l_warn=$(grep -o '"warnings": \[.*\]' "$tmp/loop.json" | sed 's/"warnings": //')

# cyclictest: its average from the JSON (two decimals), percentiles from the µs histogram
# ("NNNNNN count" lines), the maximum from the histogram summary.
c_avg=$(num "$tmp/ct.json" avg)
c_cycles=$(num "$tmp/ct.json" cycles)
read -r c_p50 c_p99 c_max c_total <<<"$(awk '
  /^[0-9]+[ \t]+[0-9]+/ { bin[n] = $1 + 0; cnt[n] = $2 + 0; total += $2; n++ }
  /^# Max Latencies:/ { max = $4 + 0 }
  END {
    r50 = int(total * 0.50); if (r50 < total * 0.50) r50++; if (r50 < 1) r50 = 1
    r99 = int(total * 0.99); if (r99 < total * 0.99) r99++; if (r99 < 1) r99 = 1
    seen = 0; p50 = -1; p99 = -1
    for (i = 0; i < n; i++) {
      seen += cnt[i]
      if (p50 < 0 && seen >= r50) p50 = bin[i]
      if (p99 < 0 && seen >= r99) p99 = bin[i]
    }
    if (p50 < 0) p50 = max
    if (p99 < 0) p99 = max      # the rank is beyond the histogram: its overflow
    print p50, p99, max, total
  }' "$tmp/ct.txt")"
c_overflow=$(awk '/^# Histogram Overflows:/ { print $4 + 0 }' "$tmp/ct.txt")
c_missed=$((duration * rate - c_cycles))
((c_missed < 0)) && c_missed=0

awk -v l_avg="$l_avg" -v l_p50="$l_p50" -v l_p99="$l_p99" -v l_max="$l_max" \
    -v l_over="$l_over" -v l_skip="$l_skip" -v l_ticks="$l_ticks" \
    -v c_avg="$c_avg" -v c_p50="$c_p50" -v c_p99="$c_p99" -v c_max="$c_max" \
    -v c_cycles="$c_cycles" -v c_missed="$c_missed" '
  function ratio(a, b) { return b > 0 ? sprintf("%.2f", a / b) : "n/a" }
  BEGIN {
    la = l_avg / 1000; l5 = int(l_p50 / 1000); l9 = int(l_p99 / 1000); lm = l_max / 1000
    print "| wake-up latency (µs) | average | p50 | p99 | max | ticks run | overruns / missed deadlines |"
    print "|---|---:|---:|---:|---:|---:|---|"
    printf "| magctl-rt-latency | %.1f | %d | %d | %.0f | %d | %d overruns, %d skipped |\n", la, l5, l9, lm, l_ticks, l_over, l_skip
    printf "| cyclictest | %.1f | %d | %d | %d | %d | %d missed (from its cycle count) |\n", c_avg, c_p50, c_p99, c_max, c_cycles, c_missed
    printf "| ratio loop / cyclictest | %s | %s | %s | %s | | |\n", ratio(la, c_avg), ratio(l5, c_p50), ratio(l9, c_p99), ratio(lm, c_max)
    met = (c_avg > 0 && c_p99 > 0 && la / c_avg <= 1.2 && l9 / c_p99 <= 1.2) ? "met" : "not met"
    printf "\nTarget (average and p99 within 1.2x of cyclictest): %s.\n", met
  }'
echo
echo "Run: ${duration} s each at ${interval_us} µs (${rate} Hz), $sched, cpu $cpu, loop load ${load_us} µs/tick, $pmqos;" \
     "$(nproc) CPUs, kernel $(uname -r); load average before $load_before, after $load_after."
echo "Command: benchmarks/realtime-latency.sh $duration   (PRIORITY=$priority CPU=$cpu LOAD_US=$load_us)"
if [[ -n "$note" ]]; then echo "$note"; fi
if [[ -n "$l_warn" && "$l_warn" != "[]" ]]; then echo "magctl-rt-latency warnings: $l_warn"; fi
if (( c_overflow > 0 )); then echo "cyclictest: $c_overflow samples beyond its 10 ms histogram."; fi
if (( l_deadlines != duration * rate )); then echo "realtime-latency: the loop ran $l_deadlines deadlines, expected $((duration * rate))" >&2; fi
