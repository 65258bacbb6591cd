#!/usr/bin/env bash
# The main job: emulate a whole pass, serve it as a ground-station front end would (loopback TCP),
# and process it through the daemons: aosat-ingestd (raw archive, DDS out) -> aosat-archiverd
# (HDF5 product + SQLite catalogue), aosat-checkd (anomalies), all on loopback without multicast; then print where the
# outputs are and a summary of what was decoded.
# Then the pass is reconstructed and its penetrometer experiment replayed in the DEM twin
# (deploy/replay_pass.sh): matched telemetry/twin product in the pass, a PNG figure beside it.
# Usage: bash deploy/run_pass.sh [OUT_DIR]   (default out/; AOSAT_MAIN_JOB=direct skips DDS and
# runs `aosat ingest` straight off the TCP stream, deploy/demo_pass.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
# Five daemons, the twin's OpenMP threads among them, share 2 cores: threads wait passively at a
# barrier instead of spinning (docs/twin.md "Threads on a shared machine": a spinning replay ran 7x
# slower than on one thread on a loaded machine).
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-passive}"
bash deploy/install_deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo > build.cmake.log
out="${1:-out}"
if [ "${AOSAT_MAIN_JOB:-dds}" = "direct" ]; then
  cmake --build build -j"${AOSAT_JOBS:-2}" --target aosat aosat-consoled
  bash deploy/demo_pass.sh build/services/aosat/aosat "$out"
  exec bash deploy/replay_pass.sh build "$(realpath -m "$out")/pass.h5"
fi
cmake --build build -j"${AOSAT_JOBS:-2}" --target aosat aosat-ingestd aosat-archiverd \
  aosat-reconstructd aosat-checkd aosat-twind aosat-consoled
bash deploy/demo_pass_dds.sh build "$out"
echo
echo "== summary of the archived product"
build/services/aosat/aosat info "$(realpath -m "$out")/dds/pass.h5"
bash deploy/replay_pass.sh build "$(realpath -m "$out")/dds/pass.h5"
