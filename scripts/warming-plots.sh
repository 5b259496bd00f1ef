#!/usr/bin/env bash
# Draws docs/plots/adaptive-warming.png (docs/adaptive.md): the simulated Terfenol-D rig
# commissioned cold for 20 um at 50 Hz about 10 um, then the fixed and the adaptive controller
# files for 60 s on the actuator warming up (heat capacity 20 J/K): the RMS error of every
# second, and the mean command of every second (the working point the memory moves).
#   scripts/warming-plots.sh [build-dir]     (default build-dir: build)
# magctl-commission and magctl-track write the records; gnuplot (gnuplot-nox) draws them.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
bin="$build/examples/commission"
for t in magctl-commission magctl-track; do
  [[ -x "$bin/$t" ]] || cmake --build "$build" --target "$t"
done
data=$(mktemp -d)
trap 'rm -rf "$data"' EXIT
ref='{"type": "sine", "amplitude_um": 20, "frequency_hz": 50, "offset_um": 10}'
echo "{\"references\": [$ref]}" >"$data/spec.json"
echo "$ref" >"$data/ref.json"
sed 's/"plant": {"type": "jiles_atherton"}/"plant": {"type": "jiles_atherton", "thermal": {"heat_capacity": 20}}/' \
  examples/commission/rigs/terfenol.json >"$data/warm.json"
grep -q thermal "$data/warm.json" || { echo "warming-plots.sh: could not make the warming rig" >&2; exit 1; }
for kind in fixed adaptive; do
  flag=
  [[ $kind = adaptive ]] && flag=--adaptive
  "$bin/magctl-commission" --rig sim:examples/commission/rigs/terfenol.json --spec "$data/spec.json" \
    --out "$data/$kind" $flag >/dev/null
  "$bin/magctl-track" --rig "sim:$data/warm.json" --controller "$data/$kind/controller.json" \
    --reference "$data/ref.json" --duration 60 --trace "$data/$kind.csv" >/dev/null
  # Per second: RMS of r - y in % of 20 um, and the mean command (rows: k,t,r,u,y,faults).
  awk -F, 'NR > 2 { s = int($1 / 4000); e = $3 - $5; e2[s] += e * e; u[s] += $4; n[s]++ }
           END { for (i = 0; i in n; i++) printf "%d,%.6f,%.6f\n", i + 0.5, 100 * sqrt(e2[i] / n[i]) / 20, u[i] / n[i] }' \
    "$data/$kind.csv" >"$data/$kind-seconds.csv"
done
out=docs/plots
mkdir -p "$out"
gnuplot <<GNUPLOT
set terminal pngcairo size 800,640 font ",11"
set datafile separator ","
set output "$out/adaptive-warming.png"
set multiplot layout 2,1 title "The actuator warming up: 20 µm at 50 Hz about 10 µm, 60 s, the rod +38 K"
set grid
set key top left
set ylabel "RMS error of the second [% of 20 µm]"
set yrange [0:0.6]
set xrange [0:60]
plot "$data/fixed-seconds.csv" using 1:2 with linespoints title "commissioned file (fixed)", \
     "$data/adaptive-seconds.csv" using 1:2 with linespoints title "with --adaptive"
set ylabel "mean command of the second [V]"
set xlabel "time [s]"
set autoscale y
plot "$data/fixed-seconds.csv" using 1:3 with lines lw 2 title "fixed", \
     "$data/adaptive-seconds.csv" using 1:3 with lines lw 2 title "adaptive"
unset multiplot
GNUPLOT
echo "warming-plots.sh: wrote $out/adaptive-warming.png"
