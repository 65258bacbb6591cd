#!/usr/bin/env bash
# Soak (on demand, never in the suite): N emulated passes back to back at K x the link rate
# (default 50 at 10x) through the station's daemons (bench/services/pipeline_bench.py): per pass
# a fresh aosat-ingestd, -archiverd, -reconstructd and -checkd (systemd restarts them per pass,
# deploy/systemd), while aosat-twind (replaying each announced pass's experiment) and
# aosat-consoled stay up across all of them. Records after every pass each daemon's RSS (peak of
# the per-pass ones, current of the long-running ones), the loss checks and the pass's wall time;
# prints the RSS growth after the first pass (goal < 5 %), the passes lost and whether the passes
# slowed down. Writes bench/results/soak_bench.txt.
# Usage: bash bench/run_soak_bench.sh [BUILD_DIR] [N]   (default build/, 50)
#   env: AOSAT_SOAK_PASS_S (600: a whole pass), AOSAT_SOAK_RATE_X (10), AOSAT_SOAK_TWIN (1),
#        AOSAT_SOAK_QOS (a QoS file for every daemon; default the embedded configs/qos.toml),
#        AOSAT_BENCH_NICE (-15 when root, 0 = off), AOSAT_KEEP_BENCH_FILES=1
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
passes="${2:-50}"
for d in aosat/aosat ingestd/aosat-ingestd archiverd/aosat-archiverd reconstructd/aosat-reconstructd \
  checkd/aosat-checkd twind/aosat-twind consoled/aosat-consoled; do
  [ -x "$build/services/$d" ] || { echo "run_soak_bench.sh: $build/services/$d not built" >&2; exit 1; }
done
prio="${AOSAT_BENCH_NICE:--15}"
[ "$(id -u)" = 0 ] || prio=0
# The harness (the paced sender) and the daemons it starts at the same raised priority, as
# bench/run_dds_bench.sh does: on a shared machine the other jobs' compilers otherwise decide.
run() { if [ "$prio" != 0 ]; then nice -n "$prio" "$@"; else "$@"; fi; }
tmp=$(mktemp -d)
if [ "${AOSAT_KEEP_BENCH_FILES:-0}" = 1 ]; then echo "run_soak_bench.sh: keeping $tmp" >&2; else trap 'rm -rf "$tmp"' EXIT; fi
load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
run python3 bench/services/pipeline_bench.py soak --build "$build" --work "$tmp" \
  --cyclone deploy/cyclonedds-loopback.xml --pass-s "${AOSAT_SOAK_PASS_S:-600}" \
  --rate-x "${AOSAT_SOAK_RATE_X:-10}" --passes "$passes" --twin "${AOSAT_SOAK_TWIN:-1}" \
  --domain $(( 1 + $$ % 200 )) --nice 0 --qos "${AOSAT_SOAK_QOS:-}" --json-out "$tmp/soak.json"
mkdir -p bench/results
python3 - "$tmp/soak.json" "$load_start" "$prio" <<'PY' | tee bench/results/soak_bench.txt
import json, os, statistics, subprocess, sys
r = json.load(open(sys.argv[1]))
rows = r["rows"]
ref = r["reference"]
names = [n for n in ["ingestd", "archiverd", "reconstructd", "checkd", "twind", "consoled"]
         if any(n in row["daemons"] for row in rows)]
n = len(rows)
print(f"# Soak benchmark: {n} passes back to back at {rows[0]['rate_x']:g}x the link rate (loopback)")
print(f"# {subprocess.run(['date', '-u', '+%Y-%m-%dT%H:%M:%SZ'], capture_output=True, text=True).stdout.strip()}"
      f"  {os.uname().nodename}  {os.cpu_count()} cores  load average at start: {sys.argv[2]}"
      f"  (other jobs share these cores; nice {sys.argv[3]} for the sender and daemons)")
print(f"# QoS: {r.get('qos') or 'embedded configs/qos.toml'}")
print(f"# pass: {r['pass_s']:.0f} s of pass time, {ref['bytes']} bytes, {ref['samples']} samples, {ref['images']} images")
print("# RSS in MB: ingestd/archiverd/reconstructd/checkd run one pass each (peak RSS of that pass);")
print("#   twind and consoled stay up (RSS after the pass); wall_s: first byte -> product announced")
print("#   twind's RSS is read once it has replayed the pass's experiment (twin: job state, seconds waited):")
print("#   a station's next pass comes an orbit later")
print(f"{'pass':>4} {'wall_s':>7} {'lossless':>8}  " + " ".join(f"{x:>12}" for x in names) + "  twin")
for row in rows:
    cells = []
    for x in names:
        d = row["daemons"].get(x)
        cells.append(f"{d['rss_mb']:12.1f}" if d and d.get("rss_mb") is not None else f"{'-':>12}")
    tj = f"  {row['twin_job']} {row['twin_wait_s']:.0f} s" if "twin_job" in row else ""
    print(f"{row['pass']:4d} {row['pass_wall_s']:7.1f} {str(row['lossless']):>8}  " + " ".join(cells) + tj)
    if row["why"]:
        print(f"#   pass {row['pass']}: {row['why']}")
print("# RSS growth after the first pass (last pass vs pass 1; max of passes 2..N vs pass 1); goal < 5 %")
worst = 0.0
for x in names:
    v = [row["daemons"][x]["rss_mb"] for row in rows if x in row["daemons"] and row["daemons"][x].get("rss_mb")]
    if len(v) < 2:
        continue
    last = 100.0 * (v[-1] - v[0]) / v[0]
    peak = 100.0 * (max(v[1:]) - v[0]) / v[0]
    worst = max(worst, last)
    print(f"#   {x:>12}: {v[0]:7.1f} MB after pass 1, {v[-1]:7.1f} MB after pass {n}: {last:+6.1f} %   (max {peak:+6.1f} %)")
lost = sum(1 for row in rows if not row["lossless"])
walls = [row["pass_wall_s"] for row in rows]
third = max(1, (n - 1) // 3)
early = statistics.median(walls[1:1 + third]) if n > 1 else walls[0]
late = statistics.median(walls[-third:])
slowed = late > 1.10 * early
print(f"# passes lost: {lost} of {n}; passes not kept up with: {sum(1 for row in rows if not row['kept_up'])}")
print(f"# wall per pass: pass 1 {walls[0]:.1f} s, median of passes 2..{1 + third} {early:.1f} s, median of the last {third} {late:.1f} s:"
      f" {'SLOWED DOWN' if slowed else 'no slow-down'} (threshold +10 %)")
print(f"# verdict: RSS growth {'< 5 %' if worst < 5.0 else '>= 5 %'} (worst {worst:+.1f} %), {lost} lost, "
      f"{'slowed' if slowed else 'steady'}; long-running daemons' exit: {r.get('persistent_exit')}")
PY
