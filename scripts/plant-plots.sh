#!/usr/bin/env bash
# Draws the plots of docs/plants.md (docs/plots/plant-*.png) from the Terfenol-D preset:
#   scripts/plant-plots.sh [build-dir]     (default build-dir: build)
# magctl-calibrate --data writes the CSV files; gnuplot (package gnuplot-nox) draws them.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
tool="$build/examples/calibrate/magctl-calibrate"
if [[ ! -x "$tool" ]]; then
  cmake --build "$build" --target magctl-calibrate
fi
data=$(mktemp -d)
trap 'rm -rf "$data"' EXIT
"$tool" --data "$data"
out=docs/plots
mkdir -p "$out"
gnuplot <<GNUPLOT
set terminal pngcairo size 800,520 font ",11"
set datafile separator ","
set key top left
set grid

set output "$out/plant-dc-sweep.png"
set title "Quasi-static sweep 0 → +11 → −11 → +11 V (1 V steps, 0.05 s each)"
set xlabel "command u [V]"
set ylabel "displacement y [µm]"
plot "$data/sweep.csv" skip 1 using 1:2 with linespoints title "descending", \
     "$data/sweep.csv" skip 1 using 1:3 with linespoints title "ascending", \
     "$data/sweep_fine.csv" skip 1 using 1:4 with lines lc rgb "#999999" title "0.1 V steps"

set output "$out/plant-sine-50hz.png"
set title "50 Hz sine, periodic steady state (one period)"
set xlabel "command u [V]"
set ylabel "displacement y [µm]"
plot "$data/sine50.csv" skip 1 index 0 using 2:3 with lines lw 2 title "1 V", \
     "" skip 1 index 1 using 2:3 with lines lw 2 title "2 V", \
     "" skip 1 index 2 using 2:3 with lines lw 2 title "3 V"

set output "$out/plant-mh.png"
set title "Magnetisation along the 0.1 V sweep (±11 V around the 39.8 kA/m bias)"
set xlabel "field H [kA/m]"
set ylabel "magnetisation M [kA/m]"
plot "$data/sweep_fine.csv" skip 1 using 2:3 with lines lw 2 title "M(H)"
GNUPLOT
echo "wrote $out/plant-dc-sweep.png $out/plant-sine-50hz.png $out/plant-mh.png"
