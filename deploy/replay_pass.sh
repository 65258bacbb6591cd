#!/usr/bin/env bash
# The main job's last stage: the pass just archived is reconstructed (spin state, tracks, bed
# profiles), its experiments listed, the first penetrometer experiment replayed in the DEM twin
# on the pass's own clock (preset preview: minutes on 2 cores) and its telemetry plotted against
# the twin, the pass checked for anomalies (docs/checks.md: /anomalies and the catalogue's table,
# printed as a table) and the static report written (docs/report.md).
# Usage: bash deploy/replay_pass.sh BUILD_DIR PASS.h5 [PRESET]
set -euo pipefail
build="$1"
pass="$2"
preset="${3:-preview}"
aosat="$build/services/aosat/aosat"
dir="$(dirname "$pass")"
# aosat-twind in deploy/demo_pass_dds.sh already reconstructed the pass and replayed it (marker
# twind.done beside the product): those two steps are not run twice.
twind_done=0
[ -f "$dir/twind.done" ] && twind_done=1
echo
if [ "$twind_done" = 1 ]; then
  echo "== reconstructed by the DDS part (for aosat-twind)"
else
  echo "== aosat reconstruct $pass"
  "$aosat" reconstruct "$pass"
fi
echo
echo "== aosat experiments $pass"
"$aosat" experiments "$pass"
# The anomaly checks (docs/checks.md), after reconstruct and the twin replay, so the spin rule
# uses /reconstruct/spin and the twin rule sees the run. The catalogue beside the product
# (aosat-archiverd's) gets the anomalies table rows. A failed check does not stop the job.
check_pass() {
  echo
  cat="$dir/catalogue.sqlite"
  if [ -f "$cat" ]; then
    echo "== aosat check $pass --catalogue $cat"
    "$aosat" check "$pass" --catalogue "$cat" || echo "replay_pass: aosat check failed (above)"
  else
    echo "== aosat check $pass"
    "$aosat" check "$pass" || echo "replay_pass: aosat check failed (above)"
  fi
}
# Where to look at the pass in the web console (docs/console.md): a console config for this pass
# (its catalogue, the built front end), and the two commands to run by hand. Nothing is started
# here, so the job leaves no server behind.
console_hint() {
  local src consoled cfg
  src="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  consoled="$(realpath -m "$build/services/consoled/aosat-consoled")"
  cfg="$dir/consoled.toml"
  {
    echo "# Written by deploy/replay_pass.sh for $pass (docs/console.md)."
    echo "[console]"
    echo "port = 8642"
    echo "web_root = \"$(realpath -m "$build/services/consoled/web")\""
    echo "catalogue = \"$dir/catalogue.sqlite\""
    echo "[dds]"
    echo "domain_id = 0"
    echo "cyclone_config = \"$src/deploy/cyclonedds-loopback.xml\""
  } > "$cfg"
  echo
  echo "replay_pass: to look at this pass in the web console, run (two shells):"
  echo "  $consoled $cfg"
  echo "  $(realpath -m "$aosat") replay $pass --loop --config $src/configs/playback.toml"
  echo "replay_pass: then open http://127.0.0.1:8642/ (timeline, telemetry, frames, anomalies with acknowledgement, replay controls)"
}
# The static report of the pass (docs/report.md): the job's last step, whichever way it ends.
report_pass() {
  echo
  echo "== aosat report $pass --out $dir/report"
  "$aosat" report "$pass" --out "$dir/report"
  echo "replay_pass: report $dir/report/index.html (open it in a browser: summary, timeline, losses, telemetry, spin, frames with tracks, bed profiles, twin against telemetry)"
  console_hint
}
id=$("$aosat" experiments "$pass" --json |
     /usr/bin/python3 -c 'import json,sys; e=[x for p in json.load(sys.stdin)["passes"] for x in p["experiments"] if x["kind"]==2]; print(e[0]["experiment_id"] if e else "")')
if [ -z "$id" ]; then
  echo "replay_pass: no penetrometer experiment in $pass: nothing to replay"
  check_pass
  report_pass
  exit 0
fi
echo
if [ "$twind_done" = 1 ] && [ "$preset" = preview ]; then
  echo "== experiment $id replayed by aosat-twind (preset preview, above)"
else
  echo "== aosat twin --pass $pass --experiment $id --preset $preset"
  # The bed library lives beside the outputs unless AOSAT_BED_LIBRARY says otherwise; a second run
  # reuses the bed it made.
  "$aosat" twin --pass "$pass" --experiment "$id" --preset "$preset" \
    --bed-library "${AOSAT_BED_LIBRARY:-$dir/beds}"
fi
echo
echo "== aosat plot $pass --experiment $id"
"$aosat" plot "$pass" --experiment "$id" --out "$dir/experiment_${id}.png"
echo "replay_pass: figure $dir/experiment_${id}.png (telemetry against the twin, residuals under each)"
check_pass
report_pass
