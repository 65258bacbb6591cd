#!/usr/bin/env bash
# The main job's pass through all five daemons on loopback (issue 20, first "must be shown"): an
# emulated pass (default 600 s) served at 10x the link rate by `aosat emulate --tcp`, through
# aosat-ingestd -> aosat-archiverd + aosat-reconstructd + aosat-checkd + aosat-twind, exactly as
# deploy/demo_pass_dds.sh runs them (twind live: it replays the penetrometer experiment once the
# archiver announces the product final). Then it shows, from the outputs:
#   1. every sample archived once: per stream, the product holds the emulator's samples less its
#      re-sent copies (truth.json samples - samples_redump); the missing report names nothing;
#   2. the product equals `aosat ingest` of ingestd's raw archive: h5diff of every dataset and
#      attribute outside what the later stages add (/reconstruct, /anomalies, /twin) and the root's
#      attributes (software_version names the writer);
#   3. /reconstruct equals `aosat reconstruct` of that product within floating-point tolerance
#      (h5diff --relative 1e-9 under /reconstruct, attributes of its datasets included);
#   4. /twin holds the replayed experiment's run.
# Prints a table and writes bench/results/five_daemon_pass.txt. Exit 1 if a check fails.
# Usage: bash bench/run_five_daemon_pass.sh BUILD_DIR [PASS_S]
set -euo pipefail
build="$(realpath "${1:?usage: run_five_daemon_pass.sh BUILD_DIR [PASS_S]}")"
pass_s="${2:-600}"
src="$(cd "$(dirname "$0")/.." && pwd)"
aosat="$build/services/aosat/aosat"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/aosat-five-daemons-XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
results="$src/bench/results/five_daemon_pass.txt"
mkdir -p "$(dirname "$results")"

t0=$(date +%s.%N)
# The settled beds of the twin: a persistent library (as aosat-twind defaults to), so only the
# first run settles one (about 90 s on 2 cores, bench/results/replay.txt).
beds="${AOSAT_BED_LIBRARY:-${XDG_CACHE_HOME:-$HOME/.cache}/aosat/beds}"
mkdir -p "$beds"
if ! AOSAT_DEMO_PASS_S="$pass_s" AOSAT_BED_LIBRARY="$beds" \
  bash "$src/deploy/demo_pass_dds.sh" "$build" "$tmp" > "$tmp/demo.log" 2>&1; then
  tail -60 "$tmp/demo.log"
  echo "run_five_daemon_pass.sh: the main job failed" >&2
  exit 1
fi
t1=$(date +%s.%N)
d="$tmp/dds"
fail=0
row() { printf '%-58s %s\n' "$1" "$2"; }

# 1. every sample once
"$aosat" info "$d/pass.h5" --json > "$tmp/info.json"
read -r samples_ok samples_total streams_line < <(python3 - "$d/truth.json" "$tmp/info.json" << 'PY'
import json, sys
truth = json.load(open(sys.argv[1]))["streams"]
info = json.load(open(sys.argv[2]))
have = {s["name"]: s["samples"] for s in info["streams"]}
want = {k: v["samples"] - v["samples_redump"] for k, v in truth.items()}
bad = [f"{k}:{have.get(k, 0)}/{v}" for k, v in want.items() if have.get(k, 0) != v]
bad += [f"{k}:{n}/0" for k, n in have.items() if k not in want and n]
print(1 if not bad else 0, sum(have.values()), ",".join(bad) or "-")
PY
)
missing=$(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['missing_packet_count'], r['missing_image_count'], r['duplicates_dropped'], r['complete'])" "$d/pass.h5.missing.json")
read -r miss_pk miss_im dups complete <<< "$missing"
[ "$samples_ok" = 1 ] && [ "$miss_pk" = 0 ] && [ "$miss_im" = 0 ] && [ "$complete" = True ] || fail=1

# 2. the product against `aosat ingest` of the raw archive
"$aosat" ingest "$d/pass.cadu" --out "$tmp/cli.h5" --quiet > /dev/null 2>&1
excl=(--exclude-attribute / --exclude-path /reconstruct --exclude-path /anomalies
  --exclude-path /twin)
if h5diff -c "${excl[@]}" "$tmp/cli.h5" "$d/pass.h5" > "$tmp/h5diff_ingest.txt" 2>&1 &&
  ! grep "^Not comparable" "$tmp/h5diff_ingest.txt" | grep -qv "is an empty dataset"; then
  same_ingest=yes
else
  same_ingest=NO
  fail=1
fi
# Same objects and shapes too (h5diff compares only objects both files hold).
h5ls -r "$tmp/cli.h5" > "$tmp/ls_cli.txt"
h5ls -r "$d/pass.h5" | grep -Ev '^/(reconstruct|anomalies|twin)( |/)' > "$tmp/ls_dds.txt"
if ! diff -q "$tmp/ls_cli.txt" "$tmp/ls_dds.txt" > /dev/null; then
  same_ingest=NO
  fail=1
fi

# 3. /reconstruct against `aosat reconstruct` of a copy of the product
cp "$d/pass.h5" "$tmp/rc.h5"
rc_t0=$(date +%s.%N)
"$aosat" reconstruct "$tmp/rc.h5" > /dev/null 2>&1
rc_t1=$(date +%s.%N)
if h5diff -c --relative=1e-9 --exclude-attribute /reconstruct "$d/pass.h5" "$tmp/rc.h5" \
  /reconstruct /reconstruct > "$tmp/h5diff_rc.txt" 2>&1 &&
  ! grep "^Not comparable" "$tmp/h5diff_rc.txt" | grep -qv "is an empty dataset"; then
  same_rc=yes
else
  same_rc=NO
  fail=1
fi

# 4. /twin
twin_runs=$(h5ls -r "$d/pass.h5" 2> /dev/null | grep -cE '^/twin/[0-9]+/[^/ ]+ +Group' || true)
[ "$twin_runs" -ge 1 ] || fail=1
twin_line=$(grep -E "replayed experiment|FAILED experiment" "$d/twind.log" | tail -1 | sed 's/.*replayed/replayed/')
anomalies=$(grep -o "final check of .*: [0-9]* anomalies" "$d/checkd.log" | grep -o "[0-9]* anomalies$" || echo "?")

{
  echo "# bench/run_five_daemon_pass.sh: a ${pass_s} s emulated pass at 10x through ingestd, archiverd,"
  echo "# reconstructd, checkd, twind on loopback ($(date -u +%Y-%m-%dT%H:%MZ), $(nproc) cores, shared: times are noisy)"
  row "main job wall time (emulator, 10x playback, daemons, twin)" "$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f s", b - a}')"
  row "samples archived (product)" "$samples_total"
  row "every sample once (truth - re-sent copies, per stream)" "$([ "$samples_ok" = 1 ] && echo yes || echo "NO ($streams_line)")"
  row "missing packets / images, duplicates dropped, complete" "$miss_pk / $miss_im, $dups, $complete"
  row "product == aosat ingest of the raw archive (h5diff, h5ls)" "$same_ingest"
  row "/reconstruct == aosat reconstruct (h5diff --relative 1e-9)" "$same_rc"
  row "aosat reconstruct of the product (for comparison)" "$(awk -v a="$rc_t0" -v b="$rc_t1" 'BEGIN{printf "%.1f s", b - a}')"
  row "/twin runs in the product (aosat-twind, live)" "$twin_runs"
  row "twind" "${twin_line:-none}"
  row "checkd final anomalies" "$anomalies"
} | tee "$results"
if [ "$fail" != 0 ]; then
  echo "--- h5diff (ingest):"
  head -20 "$tmp/h5diff_ingest.txt"
  echo "--- h5diff (reconstruct):"
  head -20 "$tmp/h5diff_rc.txt"
  diff "$tmp/ls_cli.txt" "$tmp/ls_dds.txt" | head -20 || true
  tail -40 "$tmp/demo.log"
  exit 1
fi
