#!/usr/bin/env bash
# Load bench of aosat-consoled (docs/console.md "Memory is bounded"): a 120 s emulated pass with
# images at 2 Hz replayed at 10x in a loop for DURATION s into the console, with small rings
# (values_per_stream 20000: the IMU rings wrap within every round) and two live clients (curl on
# /api/live for IMU_A, PEN and SKIN), the daemon's RSS sampled every second. Memory must stay
# flat: the table shows RSS against time and the samples/images the console received.
# Usage: bash bench/run_console_bench.sh BUILD_DIR [DURATION_S]
set -euo pipefail
build="$(realpath "$1")"
duration="${2:-60}"
src="$(cd "$(dirname "$0")/.." && pwd)"
aosat="$build/services/aosat/aosat"
consoled="$build/services/consoled/aosat-consoled"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/aosat-console-bench-XXXXXX")"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  wait 2> /dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
cd "$tmp"
cat > emulator.toml << 'TOML'
[pass]
seed = 5
duration_s = 120.0
recorded_s = 60.0
playback_age_s = 70.0
image_rate_hz = 2.0
TOML
"$aosat" emulate --out pass.cadu --config emulator.toml --quiet
"$aosat" ingest pass.cadu --out pass.h5 --quiet
domain=$((1 + $$ % 200))
dds="[dds]
domain_id = $domain
cyclone_config = \"$src/deploy/cyclonedds-loopback.xml\""
cat > consoled.toml << TOML
[console]
port = 0
web_root = "$build/services/consoled/web"
[console.capacity]
values_per_stream = 20000
images_per_camera = 8
$dds
TOML
printf '[playback]\nack_timeout_s = 5\n%s\n' "$dds" > playback.toml
"$consoled" consoled.toml > consoled.out 2> consoled.err &
cpid=$!
pids+=("$cpid")
for _ in $(seq 100); do grep -q "listening on" consoled.out && break; sleep 0.1; done
url="$(sed -n 's/.*listening on \(http[^ ]*\).*/\1/p' consoled.out)"
[ -n "$url" ] || { echo "console_load_bench: aosat-consoled did not start"; cat consoled.err; exit 1; }
for _ in 1 2; do
  curl -sN "${url}api/live?streams=IMU_A,PEN,SKIN" > /dev/null &
  pids+=("$!")
done
"$aosat" replay pass.h5 --order arrival --loop --speed 10 --config playback.toml > replay.out 2> replay.err &
pids+=("$!")
rows=()
for t in $(seq 0 "$duration"); do
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$cpid/status")
  counts=$(curl -s "${url}api/summary" | /usr/bin/python3 -c 'import json,sys; s=json.load(sys.stdin); print(s["samples_received"], s["images_received"], s["dds_samples_lost"])')
  rows+=("$(printf '%6d %10d %14s %10s %12s' "$t" "$rss" $counts)")
  sleep 1
done
out="$src/bench/results/console_load.txt"
mkdir -p "$(dirname "$out")"
{
  echo "# aosat-consoled load: 120 s pass (images 2 Hz), --order arrival --loop --speed 10, values_per_stream 20000,"
  echo "# 2 SSE clients (IMU_A, PEN, SKIN); $(date -u +%Y-%m-%dT%H:%M:%SZ), $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)"
  printf '%6s %10s %14s %10s %12s\n' t_s rss_kb samples_rx images_rx dds_lost
  printf '%s\n' "${rows[@]}"
  first=$(echo "${rows[5]}" | awk '{print $2}')
  last=$(echo "${rows[-1]}" | awk '{print $2}')
  max=$(printf '%s\n' "${rows[@]:5}" | awk 'm<$2 {m=$2} END {print m}')
  echo "# RSS at 5 s $first kB, at the end $last kB, max after 5 s $max kB: growth $((last - first)) kB"
} | tee "$out"
