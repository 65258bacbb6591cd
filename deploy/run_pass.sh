#!/usr/bin/env bash
# The main job: emulate a whole pass, stream it as a ground-station front end would (loopback
# TCP), ingest it into an HDF5 product + SQLite catalogue, and print where they are and a summary.
# Usage: bash deploy/run_pass.sh [OUT_DIR]   (default out/)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install_deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo > build.cmake.log
cmake --build build -j"${AOSAT_JOBS:-2}" --target aosat
exec bash deploy/demo_pass.sh build/services/aosat/aosat "${1:-out}"
