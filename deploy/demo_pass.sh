#!/usr/bin/env bash
# One whole pass end to end, as the ground segment runs it: the emulated spacecraft serves a
# 10-minute pass as a CADU stream on loopback TCP (as fast as possible), `aosat ingest` decodes
# it into an HDF5 pass product, a SQLite catalogue and a raw CADU archive, then `aosat info`
# summarizes the product. Called by deploy/run_pass.sh.
# Usage: bash deploy/demo_pass.sh AOSAT_BINARY OUT_DIR   (env: AOSAT_PASS_SECONDS=600, AOSAT_SEED=1)
set -euo pipefail
if [ "$#" -ne 2 ]; then
  echo "usage: $0 AOSAT_BINARY OUT_DIR" >&2
  exit 2
fi
aosat="$1"
out="$2"
seconds="${AOSAT_PASS_SECONDS:-600}"
seed="${AOSAT_SEED:-1}"
mkdir -p "$out"
rm -f "$out/emulator.port" "$out/pass.h5" "$out/pass.cadu" "$out/pass.cadu.json" "$out/catalogue.sqlite"

# Port 0: the emulator takes any free port and writes it to emulator.port.
"$aosat" emulate --tcp 0 --port-file "$out/emulator.port" --duration "$seconds" --seed "$seed" \
  --truth "$out/truth.json" 2> "$out/emulator.log" &
emulator_pid=$!
trap 'kill "$emulator_pid" 2>/dev/null || true' EXIT

for _ in $(seq 1 300); do
  [ -s "$out/emulator.port" ] && break
  if ! kill -0 "$emulator_pid" 2>/dev/null; then
    echo "demo_pass: the emulator exited early:" >&2
    cat "$out/emulator.log" >&2
    exit 1
  fi
  sleep 0.1
done
if [ ! -s "$out/emulator.port" ]; then
  echo "demo_pass: the emulator did not start listening within 30 s" >&2
  exit 1
fi
port="$(cat "$out/emulator.port")"
echo "== emulating a ${seconds} s pass (seed ${seed}) on tcp://127.0.0.1:${port}, ingesting"
start=$(date +%s)
"$aosat" ingest "tcp://127.0.0.1:${port}" --out "$out/pass.h5" --catalogue "$out/catalogue.sqlite" \
  --raw "$out/pass.cadu" --station lab-loopback 2> "$out/ingest.log"
wait "$emulator_pid"
trap - EXIT
echo "   done in $(( $(date +%s) - start )) s (progress: $out/ingest.log, $out/emulator.log)"
echo
echo "== outputs"
echo "   product     $out/pass.h5            (docs/products.md)"
echo "   catalogue   $out/catalogue.sqlite   (docs/catalogue.md)"
echo "   raw archive $out/pass.cadu (+ .json; 'aosat ingest $out/pass.cadu --out X.h5' decodes it again)"
echo "   truth       $out/truth.json          (what the emulator sent)"
echo
echo "== aosat info $out/pass.h5"
"$aosat" info "$out/pass.h5"
