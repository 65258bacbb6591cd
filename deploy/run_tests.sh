#!/usr/bin/env bash
# Builds and runs the whole test suite: the normal build, the same suite under AddressSanitizer +
# UndefinedBehaviorSanitizer, and a bounded libFuzzer run of every byte decoder.
# Usage: bash deploy/run_tests.sh      (env: AOSAT_JOBS=2, AOSAT_FUZZ_SECONDS=60, AOSAT_SKIP_SANITIZE=1)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install_deps.sh
jobs="${AOSAT_JOBS:-2}"
fuzz_seconds="${AOSAT_FUZZ_SECONDS:-60}"
status=0
# ctest -j runs tests side by side, so the twin's OpenMP threads share the cores with other tests:
# threads that wait passively at a barrier instead of spinning (docs/twin.md "Threads on a shared
# machine") keep a twin test from running several times slower than on one thread.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-passive}"
# ccache, where the machine has it, makes a rebuild of an unchanged tree cheap (CI reruns on the same
# machine); paths are taken relative to the checkout, and the build folder is left out of the
# hash (debug info names it), so another clone of the same tree hits too.
launcher=()
if command -v ccache > /dev/null; then
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

echo "== build (RelWithDebInfo)"
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAOSAT_BUILD_BENCH=ON "${launcher[@]}" > build.cmake.log
cmake --build build -j"$jobs"
echo "== tests"
# (pipefail: the pipeline fails when ctest does; the log feeds the summary at the end)
if ! (cd build && ctest --output-on-failure -j"$jobs" --timeout 600 --output-junit ctest-junit.xml) \
  2>&1 | tee build/ctest.log; then status=1; fi

if [ "${AOSAT_SKIP_SANITIZE:-0}" != "1" ]; then
  echo "== build (ASan + UBSan)"
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DAOSAT_SANITIZE=ON -DAOSAT_BUILD_BENCH=OFF \
    -DCMAKE_CXX_FLAGS="-O1" "${launcher[@]}" > build-asan.cmake.log
  cmake --build build-asan -j"$jobs"
  echo "== tests under ASan + UBSan"
  if ! (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1 \
     AOSAT_UNDER_SANITIZER=1 ctest --output-on-failure -j"$jobs" --timeout 900 -LE no_sanitizer) \
     2>&1 | tee build-asan/ctest.log; then status=1; fi
fi

if [ "$fuzz_seconds" != "0" ]; then
  echo "== libFuzzer (clang), ${fuzz_seconds} s per target"
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAOSAT_FUZZ=ON \
    -DAOSAT_BUILD_TESTS=OFF -DAOSAT_BUILD_BENCH=OFF "${launcher[@]}" > build-fuzz.cmake.log
  cmake --build build-fuzz -j"$jobs" --target aosat_fuzz_targets
  bash tests/fuzz/run_fuzzers.sh build-fuzz "$fuzz_seconds" || status=1
fi

# A CI log is often read from its end only: repeat each failed test's name and the lines of its
# output that say why (Catch2's failure lines and their expansions), so the tail is enough.
summarise_failures() {
  local log="$1"
  [ -f "$log" ] || return 0
  grep -qE '\*\*\*(Failed|Timeout|Exception)|Not Run' "$log" || return 0
  echo "== failed in $(dirname "$log")"
  sed -n '/The following tests FAILED/,$p' "$log" | grep -E '^[[:space:]]+[0-9]+ - ' | head -20
  awk '/Test +#[0-9]+: .*(\*\*\*Failed|\*\*\*Timeout|\*\*\*Exception)/ { on = 1; n = 0; print; next }
       on && /^ *(Start +[0-9]+:|[0-9]+\/[0-9]+ Test +#)/ { on = 0 }
       on && /FAILED:|ERROR:|runtime error|==[0-9]+==ERROR|[Tt]imeout/ { k = 7 }
       on && k > 0 && n < 24 { k--; n++; print "    " $0 }' "$log" | cut -c1-240 | head -60
}
if [ "$status" -ne 0 ]; then
  summarise_failures build/ctest.log
  summarise_failures build-asan/ctest.log
fi
if [ "$status" -eq 0 ]; then echo "run_tests: all passed"; else echo "run_tests: FAILURES"; fi
exit "$status"
