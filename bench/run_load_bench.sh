#!/usr/bin/env bash
# Load: the station's daemons (aosat-ingestd -> aosat-archiverd, aosat-reconstructd, aosat-checkd,
# then aosat-twind on the archived product) fed one emulated pass at 10x, 20x, 40x ... the link
# rate over loopback TCP until a pass is lost or not kept up with (bench/services/pipeline_bench.py
# says exactly what counts). Reports the highest rate sustained without loss as a multiple of the
# link rate, and per daemon its CPU time and peak RSS at each rate. Writes
# bench/results/load_bench.txt. A whole 10-minute pass by default (AOSAT_LOAD_PASS_S=600 s of pass time, so
# that even 160x streams for 4 s): about 6 minutes in all.
# Usage: bash bench/run_load_bench.sh [BUILD_DIR]   (default build/)
#   env: AOSAT_LOAD_PASS_S (600), AOSAT_LOAD_RATES (10,20,40,80,160,320), AOSAT_LOAD_TWIN (1),
#        AOSAT_BENCH_NICE (-15 when root, 0 = off), AOSAT_KEEP_BENCH_FILES=1 keeps the passes
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
for d in aosat/aosat ingestd/aosat-ingestd archiverd/aosat-archiverd reconstructd/aosat-reconstructd \
  checkd/aosat-checkd twind/aosat-twind; do
  [ -x "$build/services/$d" ] || { echo "run_load_bench.sh: $build/services/$d not built" >&2; exit 1; }
done
prio="${AOSAT_BENCH_NICE:--15}"
[ "$(id -u)" = 0 ] || prio=0
# The harness (the paced sender) and the daemons it starts at the same raised priority, as
# bench/run_dds_bench.sh does: on a shared machine the other jobs' compilers otherwise decide.
run() { if [ "$prio" != 0 ]; then nice -n "$prio" "$@"; else "$@"; fi; }
pass_s="${AOSAT_LOAD_PASS_S:-600}"
tmp=$(mktemp -d)
if [ "${AOSAT_KEEP_BENCH_FILES:-0}" = 1 ]; then echo "run_load_bench.sh: keeping $tmp" >&2; else trap 'rm -rf "$tmp"' EXIT; fi
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
run python3 bench/services/pipeline_bench.py load --build "$build" --work "$tmp" \
  --cyclone deploy/cyclonedds-loopback.xml --pass-s "$pass_s" \
  --rates "${AOSAT_LOAD_RATES:-10,20,40,80,160,320}" --twin "${AOSAT_LOAD_TWIN:-1}" \
  --domain $(( 1 + $$ % 200 )) --nice 0 --json-out "$tmp/load.json"
mkdir -p bench/results
python3 - "$tmp/load.json" "$load_start" "$prio" <<'PY' | tee bench/results/load_bench.txt
import json, os, sys, subprocess
r = json.load(open(sys.argv[1]))
rows = r["rows"]
ref = r["reference"]
names = ["ingestd", "archiverd", "reconstructd", "checkd", "twind"]
print("# Load benchmark: the station's daemons fed one emulated pass at K x the link rate (loopback)")
print(f"# {subprocess.run(['date', '-u', '+%Y-%m-%dT%H:%M:%SZ'], capture_output=True, text=True).stdout.strip()}"
      f"  {os.uname().nodename}  {os.cpu_count()} cores  load average at start: {sys.argv[2]}"
      f"  (other jobs share these cores; nice {sys.argv[3]} for the sender and daemons)")
print(f"# pass: {r['pass_s']:.0f} s of pass time, {ref['bytes']} bytes, {ref['samples']} samples, "
      f"{ref['images']} images; link rate {r['link_bps']:.3g} bit/s")
print("# kept up: the sender reached >= 97 % of K (TCP pushes back on a station that falls behind)")
print("#   and archiver + reconstructor finished; lossless: raw archive = bytes sent, product = aosat")
print("#   ingest of those bytes (samples, images), missing report empty")
print("# after_s: pass end (last byte) -> product finished, reconstructed, announced (finish_idle 2 s incl.)")
print("# blocked_s: time the sender waited on a full socket buffer (the station pushing back)")
print(f"{'K':>5} {'achieved':>8} {'stream_s':>8} {'blocked_s':>9} {'after_s':>7} {'kept_up':>7} {'lossless':>8}  "
      + "  ".join(f"{n + ' cpu_s/rss_MB':>22}" for n in names))
for row in rows:
    cells = []
    for n in names:
        d = row["daemons"].get(n)
        cells.append(f"{d['cpu_s']:8.2f} / {d['rss_mb']:7.1f}" if d and d["cpu_s"] is not None else "-")
    print(f"{row['rate_x']:5g} {row['achieved_x']:8.1f} {row['stream_s']:8.1f} {row['blocked_s']:9.2f} {row['archived_after_s']:7.1f} "
          f"{str(row['kept_up']):>7} {str(row['lossless']):>8}  " + "  ".join(f"{c:>22}" for c in cells))
    if row["why"]:
        print(f"#   {row['rate_x']:g}x: {row['why']}")
good = [row["rate_x"] for row in rows if row["kept_up"] and row["lossless"]]
best = max(good) if good else 0
last = rows[-1]
limit = ("stopped at the last rate asked" if last["kept_up"] and last["lossless"]
         else f"{last['rate_x']:g}x failed")
print(f"# highest rate sustained without loss: {best:g}x the link rate ({limit}); goal >= 10x")
tw = rows[0]["daemons"].get("twind")
if tw:
    print(f"# twind (after the first pass, on its product): replay wall {tw.get('wall_s', 0):.1f} s, exit {tw['rc']}"
          " (its work follows the archived product, not the link rate: run once)")
PY
