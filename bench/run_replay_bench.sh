#!/usr/bin/env bash
# Wall time of the synchronised twin's replay (aosat twin --pass) of each experiment kind the
# replay builds, at each preset, and the share spent outside the engine (scene building, reading
# the pass, sampling, writing the matched product): the goal is <= 5 %. Each preset is run twice:
# first with an empty bed library (the bed is made: settling counts as engine time), then again
# (the bed comes from the library). On demand, not a timed test.
# Usage: bash bench/run_replay_bench.sh [BUILD_DIR] [PRESETS]   (default build, "preview standard")
# Writes bench/results/replay.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
presets="${2:-preview standard}"
aosat="$build/services/aosat/aosat"
[ -x "$aosat" ] || { echo "$aosat not built" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
out=bench/results/replay.txt
duration="${DURATION:-120}"
"$aosat" emulate --out "$work/pass.cadu" --duration "$duration" --seed 3 --quiet
"$aosat" ingest "$work/pass.cadu" --out "$work/pass.h5" > /dev/null
"$aosat" reconstruct "$work/pass.h5" > /dev/null
id=$("$aosat" experiments "$work/pass.h5" --json |
     /usr/bin/python3 -c 'import json,sys; e=[x for p in json.load(sys.stdin)["passes"] for x in p["experiments"] if x["kind"]==2]; print(e[0]["experiment_id"])')
{
  echo "# aosat twin --pass replay timing, $(date -u +%Y-%m-%dT%H:%MZ), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "# pass: aosat emulate --duration $duration --seed 3 (experiment $id, penetrometer: the only kind the replay builds so far)"
  echo "# outside = (wall - engine) / wall: scene building, reading the pass, sampling, writing; the bed's settling is engine time"
  printf "%-12s %-8s %8s %8s %8s %8s %9s %9s\n" kind preset bed grains steps wall_s engine_s outside_%
} > "$out"
for preset in $presets; do
  for pass in made library; do
    [ "$pass" = made ] && rm -rf "$work/beds"
    "$aosat" twin --pass "$work/pass.h5" --experiment "$id" --preset "$preset" \
      --bed-library "$work/beds" --run "$preset" --quiet > "$work/twin.out"
    /usr/bin/python3 - "$work/pass.h5" "$id" "$preset" "$pass" >> "$out" <<'PY'
import h5py, sys
path, eid, preset, bed = sys.argv[1:5]
a = h5py.File(path, "r")["twin"][eid][preset].attrs
wall, eng = float(a["wall_time_s"]), float(a["engine_wall_time_s"])
print("%-12s %-8s %8s %8d %8d %8.1f %9.1f %9.1f" % ("penetrometer", preset, bed, int(a["grains"]),
      int(a["steps"]), wall, eng, 100.0 * (wall - eng) / wall))
PY
  done
done
cat "$out"
