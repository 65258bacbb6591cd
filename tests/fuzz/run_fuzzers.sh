#!/usr/bin/env bash
# Runs every libFuzzer target of tests/fuzz for about SECONDS each, starting from the committed
# seed corpus (copied, so the repository's corpus is not modified). Exits non-zero if a target
# crashes, leaks, times out or is missing. Crash inputs go to BUILD/tests/fuzz/artifacts/.
# Usage: tests/fuzz/run_fuzzers.sh <build-dir> <seconds-per-target>
#   (build-dir configured with CC=clang CXX=clang++ -DAOSAT_FUZZ=ON and target aosat_fuzz_targets built)
set -uo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 <build-dir> <seconds-per-target>" >&2
  exit 2
fi
HERE=$(cd "$(dirname "$0")" && pwd)
BUILD=$(cd "$1" && pwd)
SECONDS_PER_TARGET=$2
TARGETS="fuzz_link_chain fuzz_frame_chain"
ART=$BUILD/tests/fuzz/artifacts
mkdir -p "$ART"
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
status=0
for t in $TARGETS; do
  exe=$BUILD/tests/fuzz/$t
  if [ ! -x "$exe" ]; then
    echo "FAIL $t: $exe not built (cmake --build $BUILD --target aosat_fuzz_targets)" >&2
    status=1
    continue
  fi
  mkdir -p "$WORK/$t"
  cp "$HERE/corpus/$t"/* "$WORK/$t"/ 2> /dev/null || true
  # -timeout: one input taking over 10 s is a hang; -rss_limit_mb bounds memory.
  if "$exe" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 \
      -artifact_prefix="$ART/$t-" -print_final_stats=1 "$WORK/$t" > "$WORK/$t.log" 2>&1; then
    echo "ok   $t: $(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' "$WORK/$t.log" | grep -o '[0-9]*$') runs, corpus $(ls "$WORK/$t" | wc -l) inputs"
  else
    echo "FAIL $t (exit $?): see below; inputs in $ART" >&2
    tail -40 "$WORK/$t.log" >&2
    status=1
  fi
done
exit $status
