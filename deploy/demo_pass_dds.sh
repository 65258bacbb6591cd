#!/usr/bin/env bash
# The main job through the daemons (docs/dds.md): an emulated pass served by the station front
# end at 10x the link rate -> aosat-ingestd (raw archive, DDS) -> aosat-archiverd (HDF5 product,
# SQLite catalogue) + aosat-reconstructd (live spin state and bed profiles, the pass's
# reconstruction at its end, which the archiver writes as /reconstruct), everything on loopback
# without multicast (deploy/cyclonedds-loopback.xml).
# The station front end is `aosat emulate --tcp` (services/aosat).
# Usage: bash deploy/demo_pass_dds.sh BUILD_DIR [OUT_DIR]    (default out/; env AOSAT_DEMO_PASS_S)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:?usage: demo_pass_dds.sh BUILD_DIR [OUT_DIR]}"
out="$(realpath -m "${2:-out}")/dds"
mkdir -p "$out"
rm -f "$out/pass.cadu" "$out/pass.cadu.json" "$out/pass.cadu.restarts" "$out/pass.h5"*
aosat="$build/services/aosat/aosat"
for b in "$aosat" "$build/services/ingestd/aosat-ingestd" "$build/services/archiverd/aosat-archiverd"; do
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
echo "demo_pass_dds: product $out/pass.h5, catalogue $out/catalogue.sqlite, raw archive $out/pass.cadu"
echo "demo_pass_dds: missing report $out/pass.h5.missing.json:"
cat "$out/pass.h5.missing.json" | head -20
