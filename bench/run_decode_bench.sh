#!/usr/bin/env bash
# Builds and runs the link-layer decode throughput benchmark (bench/ingest/decode_throughput.cpp)
# on one core and writes bench/results/decode_throughput.txt.
# Usage: bench/run_decode_bench.sh [BUILD_DIR]   (env: CADUS=6000 REPEAT=5)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-$ROOT/build}
OUT=$ROOT/bench/results/decode_throughput.txt
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
fi
cmake --build "$BUILD" --target decode_throughput -j2
mkdir -p "$(dirname "$OUT")"
{
  "$BUILD/bench/ingest/decode_throughput" --cadus "${CADUS:-6000}" --repeat "${REPEAT:-5}" \
    --out "$OUT.tmp"
}
{
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load average: $(cut -d' ' -f1-3 /proc/loadavg)"
  cat "$OUT.tmp"
} > "$OUT"
rm -f "$OUT.tmp"
echo "wrote $OUT"
