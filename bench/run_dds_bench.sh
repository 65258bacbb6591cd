#!/usr/bin/env bash
# Image-topic throughput and round-trip latency through aosat_dds next to Cyclone's own ddsperf,
# same machine, same run, same loopback configuration (deploy/cyclonedds-loopback.xml), two
# processes each. Writes the table to bench/results/dds_bench.txt.
# Usage: bash bench/run_dds_bench.sh [BUILD_DIR]   (default build/)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
bench="$build/bench/services/aosat-dds-bench"
[ -x "$bench" ] || { echo "run_dds_bench.sh: $bench not built (cmake --build $build --target aosat-dds-bench)" >&2; exit 1; }
command -v ddsperf > /dev/null || { echo "run_dds_bench.sh: ddsperf not found (cyclonedds-tools)" >&2; exit 1; }
export CYCLONEDDS_URI="file://$(pwd)/deploy/cyclonedds-loopback.xml"
domain=$(( 100 + $$ % 100 ))
export AOSAT_BENCH_DOMAIN=$domain
export AOSAT_BENCH_CYCLONE="$(pwd)/deploy/cyclonedds-loopback.xml"
size=307200      # one raw 640 x 480 mono8 image (ICD 5)
ping_size=1024
secs=6
# Both sides run at the same raised priority when we may (root): on a shared 2-core machine the
# other jobs' compilers otherwise decide the numbers. AOSAT_BENCH_NICE=0 turns it off.
prio="${AOSAT_BENCH_NICE:--15}"
run() { if [ "$(id -u)" = 0 ] && [ "$prio" != 0 ]; then nice -n "$prio" "$@"; else "$@"; fi; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# ddsperf throughput: reliable, keep-all, KS topic (sequence of octets), one writer one reader.
# "waitset": ddsperf takes on a waitset, as aosat_dds does (its default, a listener, takes on
# Cyclone's receive thread and saves a thread wake-up per sample).
run ddsperf -i "$domain" -D $((secs + 2)) -k all sub waitset > "$tmp/ddsperf_sub.txt" 2>&1 &
sub_pid=$!
sleep 0.5
run ddsperf -i "$domain" -D "$secs" -k all pub size "$size" > "$tmp/ddsperf_pub.txt" 2>&1 || true
wait "$sub_pid" || true
# "[pid] T size 307200 total N lost 0 delta D lost 0 rate X kS/s Y Mb/s" per second: mean of
# the full seconds (the first and last are partial).
ddsperf_mbps=$( (grep -oE 'rate [0-9.]+ kS/s +[0-9.]+ Mb/s' "$tmp/ddsperf_sub.txt" || true) |
  awk '{print $4}' |
  awk 'NR>1 {a[NR]=$1} END {n=0; s=0; for (i in a) if (i < NR) {s+=a[i]; n++} if (n) printf "%.1f", s/n/8; else print 0}')

# aosat_dds throughput on aosat_tm_IMAGE.
run "$bench" sub $((secs + 2)) > "$tmp/aosat_sub.txt" 2>&1 &
sub_pid=$!
sleep 0.5
run "$bench" pub "$size" "$secs" > "$tmp/aosat_pub.txt" 2>&1 || true
wait "$sub_pid" || true
aosat_mbps=$(awk '/throughput/ {print $2}' "$tmp/aosat_sub.txt")
aosat_lost=$(awk '/throughput/ {print $7}' "$tmp/aosat_sub.txt")

# Latency: ddsperf ping/pong (round trip), then ours.
run ddsperf -i "$domain" -D $((secs + 2)) pong waitset > "$tmp/ddsperf_pong.txt" 2>&1 &
pong_pid=$!
sleep 0.5
run ddsperf -i "$domain" -D "$secs" ping size "$ping_size" waitset > "$tmp/ddsperf_ping.txt" 2>&1 || true
kill "$pong_pid" 2> /dev/null || true
wait "$pong_pid" 2> /dev/null || true
# "... size 1024 mean Xus min Xus 50% Xus 90% ..." per second: median of the per-second medians.
# ddsperf prints half the round trip: process_pong() records (t_now - t_source) / 2
# (cyclonedds src/tools/ddsperf/ddsperf.c), so its figure is doubled to compare round trips.
ddsperf_half_rtt=$( (grep -oE ' 50% [0-9.]+us' "$tmp/ddsperf_ping.txt" || true) | tr -d 'us' |
  awk '{print $2}' | sort -n | awk '{a[NR]=$1} END {if (NR) print a[int((NR+1)/2)]; else print 0}')
ddsperf_rtt=$(awk -v h="$ddsperf_half_rtt" 'BEGIN {printf "%.1f", 2 * h}')

run "$bench" pong $((secs + 2)) > "$tmp/aosat_pong.txt" 2>&1 &
pong_pid=$!
sleep 0.5
run "$bench" ping "$ping_size" 20000 > "$tmp/aosat_ping.txt" 2>&1 || true
kill "$pong_pid" 2> /dev/null || true
wait "$pong_pid" 2> /dev/null || true
aosat_rtt=$(awk '/latency_us/ {print $3}' "$tmp/aosat_ping.txt")

ratio_tp=$(awk -v a="$aosat_mbps" -v b="$ddsperf_mbps" 'BEGIN {if (b > 0) printf "%.2f", a / b; else print "n/a"}')
ratio_rtt=$(awk -v a="$aosat_rtt" -v b="$ddsperf_rtt" 'BEGIN {if (a > 0) printf "%.2f", b / a; else print "n/a"}')
mkdir -p bench/results
{
  echo "# DDS benchmark: aosat_dds (C++ layer) vs Cyclone ddsperf, same run, loopback, 2 processes"
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ)  $(uname -n)  $(nproc) cores  Cyclone $(dpkg-query -W -f='${Version}' cyclonedds-tools 2>/dev/null)"
  echo "# throughput: reliable keep-all, ${size}-byte samples (one raw image), ${secs} s"
  echo "# latency: round trip of a ${ping_size}-byte sample, median; both sides take on waitsets;"
  echo "#   ddsperf reports half the round trip (${ddsperf_half_rtt} us here), doubled below"
  echo "# load average at start: $(cut -d' ' -f1-3 /proc/loadavg) (other builds share these cores; nice ${prio} for both)"
  printf "%-28s %14s %14s %10s\n" "measure" "aosat_dds" "ddsperf" "ratio"
  printf "%-28s %14s %14s %10s\n" "image throughput (MB/s)" "$aosat_mbps" "$ddsperf_mbps" "$ratio_tp"
  printf "%-28s %14s %14s %10s\n" "round trip 1 KiB (us)" "$aosat_rtt" "$ddsperf_rtt" "$ratio_rtt"
  printf "%-28s %14s\n" "aosat samples lost" "${aosat_lost:-n/a}"
  echo "# ratio: aosat_dds / ddsperf for throughput, ddsperf / aosat_dds for latency (1.00 = equal;"
  echo "# goal >= 0.80)"
} | tee bench/results/dds_bench.txt
