#!/usr/bin/env bash
# README's first command: set up, build and run the main demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh demo
cmake --preset default >/dev/null
cmake --build --preset default --target magctl-walkthrough magctl-pipeline -j"$(nproc)"
# Identification: the thesis's two models from simulated records, every estimator compared.
./build/examples/identify/magctl-walkthrough build/walkthrough
# From a recorded CSV to a running controller (docs/pipeline.md): identify, hand over as JSON,
# realise minimally, design sliding-mode and PID controllers, close the loop.
./build/examples/pipeline/magctl-pipeline --out build/pipeline
