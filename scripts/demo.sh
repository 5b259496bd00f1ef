#!/usr/bin/env bash
# README's first command: set up, build and run the main demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh demo
cmake --preset default >/dev/null
cmake --build --preset default --target magctl-walkthrough -j"$(nproc)"
./build/examples/identify/magctl-walkthrough build/walkthrough
