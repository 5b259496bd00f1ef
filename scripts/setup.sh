#!/usr/bin/env bash
# Installs what magctl needs from Debian's archive, and nothing when it is all present.
# Usage: scripts/setup.sh [demo|test|bench]   (demo adds gnuplot for the plots; test includes
# demo and adds clang/libFuzzer, comedilib, the Cortex-M4F toolchain with QEMU for the firmware
# tests; bench includes test and adds valgrind and rt-tests' cyclictest)
set -euo pipefail
profile=${1:-test}

packages=(cmake g++ make libeigen3-dev catch2 libnlopt-dev libbenchmark-dev nlohmann-json3-dev gnuplot-nox)
test_packages=(time clang libclang-rt-14-dev libcomedi-dev gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib libnewlib-arm-none-eabi qemu-system-arm)
case "$profile" in
  demo) ;;
  test) packages+=("${test_packages[@]}") ;;
  bench) packages+=("${test_packages[@]}" valgrind rt-tests) ;;
  *) echo "setup.sh: unknown profile '$profile' (expected demo, test or bench)" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "setup.sh: missing packages ${missing[*]}; run as root (or install them with apt-get)" >&2
  exit 1
fi
echo "setup.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
