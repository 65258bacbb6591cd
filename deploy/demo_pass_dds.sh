#!/usr/bin/env bash
# The main job through the daemons (docs/dds.md): an emulated pass served by the station front
# end at 10x the link rate -> aosat-ingestd (raw archive, DDS) -> aosat-archiverd (HDF5 product,
# SQLite catalogue) + aosat-reconstructd (live spin state and bed profiles, the pass's
# reconstruction at its end, which the archiver writes as /reconstruct) + aosat-checkd (anomaly
# checks: live per-field, final on the archived product, stored by the archiver) + aosat-twind
# (the penetrometer experiment replayed in the twin once the archiver announces the product
# final), everything on loopback without multicast (deploy/cyclonedds-loopback.xml).
# The station front end is `aosat emulate --tcp` (services/aosat).
# Usage: bash deploy/demo_pass_dds.sh BUILD_DIR [OUT_DIR]    (default out/; env AOSAT_DEMO_PASS_S)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:?usage: demo_pass_dds.sh BUILD_DIR [OUT_DIR]}"
out="$(realpath -m "${2:-out}")/dds"
mkdir -p "$out"
rm -f "$out/pass.cadu" "$out/pass.cadu.json" "$out/pass.cadu.restarts" "$out/pass.h5"* \
  "$out/twin_queue.sqlite" "$out/twind.done"
aosat="$build/services/aosat/aosat"
checkd_bin="$build/services/checkd/aosat-checkd"
twind_bin="$build/services/twind/aosat-twind"
for b in "$aosat" "$build/services/ingestd/aosat-ingestd" "$build/services/archiverd/aosat-archiverd" \
  "$checkd_bin" "$twind_bin"; do
  [ -x "$b" ] || { echo "demo_pass_dds.sh: $b not built" >&2; exit 1; }
done
pids=()
trap 'for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done' EXIT
domain=$(( 1 + $$ % 200 ))
loopback="$(pwd)/deploy/cyclonedds-loopback.xml"

rm -f "$out/station.port"
"$aosat" emulate --tcp 0 --port-file "$out/station.port" --rate-x 10 \
  --duration "${AOSAT_DEMO_PASS_S:-600}" --truth "$out/truth.json" --quiet 2> "$out/station.log" &
pids+=($!)
for _ in $(seq 1 1200); do [ -s "$out/station.port" ] && break; sleep 0.1; done
port=$(cat "$out/station.port")
cat > "$out/ingestd.toml" <<TOML
[ingestd]
source = "tcp://127.0.0.1:$port"
pass_id = 1
pass_name = "AOSAT-DEMO"
raw_archive = "pass.cadu"
exit_after_pass = false
[dds]
domain_id = $domain
cyclone_config = "$loopback"
TOML
cat > "$out/archiverd.toml" <<TOML
[archiverd]
product = "pass.h5"
catalogue = "catalogue.sqlite"
pass_name = "AOSAT-DEMO"
reconstruct_wait_s = 300
anomalies_wait_s = 120
[dds]
domain_id = $domain
cyclone_config = "$loopback"
TOML
# -- reconstructd (issue 20 item 2): live SpinState/BedProfile, /reconstruct at the pass end --
recd="$build/services/reconstructd/aosat-reconstructd"
[ -x "$recd" ] || { echo "demo_pass_dds.sh: $recd not built" >&2; exit 1; }
cat > "$out/reconstructd.toml" <<TOML
[reconstructd]
product = "pass.h5"
[dds]
domain_id = $domain
cyclone_config = "$loopback"
TOML
"$recd" "$out/reconstructd.toml" 2> "$out/reconstructd.log" &
recpid=$!
pids+=($recpid)
# -- end reconstructd --

# --- aosat-checkd (docs/checks.md "The check daemon"): per-field rules live as samples arrive,
# every rule on the archived product at the pass end; archiverd stores its final anomalies.
cat > "$out/checkd.toml" <<TOML
[checkd]
pass_name = "AOSAT-DEMO"
product_wait_s = 120
[dds]
domain_id = $domain
cyclone_config = "$loopback"
TOML
"$checkd_bin" "$out/checkd.toml" 2> "$out/checkd.log" &
chk=$!
pids+=($chk)
# --- end of aosat-checkd

# --- aosat-twind (docs/twin_replay.md "The twin daemon"): live beside the others. It queues the
# penetrometer experiment when its EXPERIMENT stop arrives and replays it (preset preview) once
# the archiver announces the product final (ProductStatus without pending_writes: /reconstruct
# and /anomalies written, the archiver closed it for good), then writes /twin and exits.
cat > "$out/twind.toml" <<TOML
[twind]
queue = "twin_queue.sqlite"
bed_library = "${AOSAT_BED_LIBRARY:-$out/beds}"
exit_when_idle = true
[dds]
domain_id = $domain
cyclone_config = "$loopback"
TOML
"$twind_bin" "$out/twind.toml" 2> "$out/twind.log" &
twpid=$!
pids+=($twpid)
# --- end of aosat-twind

"$build/services/archiverd/aosat-archiverd" "$out/archiverd.toml" 2> "$out/archiverd.log" &
arch=$!
pids+=($arch)
"$build/services/ingestd/aosat-ingestd" "$out/ingestd.toml" 2> "$out/ingestd.log" &
ing=$!
pids+=($ing)
wait "$arch"
wait "$recpid" || echo "demo_pass_dds.sh: reconstructd failed (see $out/reconstructd.log)" >&2
kill -TERM "$ing"
wait "$ing" || true
cat "$out/ingestd.log" "$out/archiverd.log" "$out/reconstructd.log"
wait "$chk" || echo "demo_pass_dds: aosat-checkd exited with $?"
cat "$out/checkd.log"
echo "demo_pass_dds: product $out/pass.h5, catalogue $out/catalogue.sqlite, raw archive $out/pass.cadu"
echo "demo_pass_dds: missing report $out/pass.h5.missing.json:"
cat "$out/pass.h5.missing.json" | head -20

if ! h5ls "$out/pass.h5" 2> /dev/null | grep -q "^reconstruct "; then
  echo "demo_pass_dds: the product has no /reconstruct from aosat-reconstructd; reconstructing it here"
  "$aosat" reconstruct "$out/pass.h5"
fi
if wait "$twpid"; then
  touch "$out/twind.done"
else
  echo "demo_pass_dds: aosat-twind failed (its log below); deploy/replay_pass.sh replays instead"
fi
cat "$out/twind.log"
echo "demo_pass_dds: twin residual summary from aosat-twind:"
grep -E "replayed experiment|FAILED experiment" "$out/twind.log" || echo "  (no replay)"
# Read once twind has written /twin: the product has no writer now.
echo "demo_pass_dds: anomalies raised by aosat-checkd, stored by aosat-archiverd:"
"$aosat" anomalies "$out/pass.h5" || true
