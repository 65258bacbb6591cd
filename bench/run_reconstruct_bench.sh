#!/usr/bin/env bash
# Reconstruct benchmarks: builds them (RelWithDebInfo) and runs them; each prints its table and
# writes it under bench/results/ (reconstruct_grains.txt, reconstruct_emulator.txt,
# reconstruct_scenes.txt: needs python3-skimage and python3-scipy for the baseline).
# Usage: bash bench/run_reconstruct_bench.sh [build_dir]     (env: AOSAT_JOBS=2)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
jobs="${AOSAT_JOBS:-2}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAOSAT_BUILD_BENCH=ON > /dev/null
cmake --build "$build" -j"$jobs" --target reconstruct_bench_grains reconstruct_bench_emulator reconstruct_bench_scenes
mkdir -p bench/results
"$build/bench/reconstruct/reconstruct_bench_grains" bench/results/reconstruct_grains.txt
"$build/bench/reconstruct/reconstruct_bench_emulator" 600 bench/results/reconstruct_emulator.txt
"$build/bench/reconstruct/reconstruct_bench_scenes" bench/results/reconstruct_scenes.txt
