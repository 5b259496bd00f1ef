#!/usr/bin/env bash
# README's first command: set up, build and run the main demo — the thesis's experiment in
# simulation (docs/results.md): excite the simulated Terfenol-D actuator, identify, design, tune,
# and track 15/20/30 um at 50 Hz with every controller; table on stdout, traces and plots in
# build/demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh demo
cmake --preset default >/dev/null
cmake --build --preset default --target magctl-demo -j"$(nproc)"
./build/examples/demo/magctl-demo --out build/demo "$@"
