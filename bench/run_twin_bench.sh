#!/usr/bin/env bash
# Twin vs LAMMPS on the peer scene (../shared/bench/lammps/README.md), side by side in one run:
# particle-steps per second (grains x steps / loop time, set-up excluded) for bed20k and
# dense100k, hooke and hertz, uniform field and rotating frame, 1 and 2 cores, and then the same
# on a jammed bed settled once by the twin and kept (in BUILD/bench_cache, reused by later runs).
# Memory per grain = peak RSS / grains of the 1-core runs. The twin runs at its own Verlet skin
# (EngineDef::skin_over_min_radius, 0.3 r_min) and again at LAMMPS's (in.chamber's `skin`, 0.5 mm):
# the "LAMMPS skin" columns compare the two codes at equal skin. LAMMPS's rotating-frame rows
# apply the centrifugal and Coriolis forces with `fix addforce` and atom-style variables
# (force_rotframe.lmp), evaluated every step; the twin has them built into its kick.
# Usage: bench/run_twin_bench.sh [BUILD_DIR]   (needs `apt-get install lammps`; not a project
# dependency). Writes OUT (default bench/results/twin_vs_lammps.txt). Step counts: STEPS20K,
# STEPS100K; REPEAT (best of); SCENES, MODELS, FORCES pick rows; JAMMED=0 skips the jammed-bed
# rows; SETTLE_STEPS for its preparation; EQSKIN=0 skips the equal-skin runs.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-$ROOT/build}
PEER=${PEER:-$ROOT/../shared/bench/lammps}
STEPS20K=${STEPS20K:-1000}
STEPS100K=${STEPS100K:-200}
REPEAT=${REPEAT:-2}  # best of REPEAT runs (the machine is shared and noisy)
OUT=${OUT:-$ROOT/bench/results/twin_vs_lammps.txt}
MODELS=${MODELS:-hooke hertz}
FORCES=${FORCES:-gravity rotframe}
EQSKIN=${EQSKIN:-1}
BENCH=$BUILD/bench/twin/twin_bench
command -v lmp > /dev/null || { echo "lmp not found: apt-get install lammps" >&2; exit 1; }
[ -x "$BENCH" ] || { echo "$BENCH not built: cmake --build $BUILD --target twin_bench" >&2; exit 1; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cp -r "$PEER"/* "$WORK"/
chmod -R u+w "$WORK"
CACHE=$BUILD/bench_cache
mkdir -p "$CACHE"

# The jammed bed: bed20k compacted by the twin (restitution 0.1, field x100, then relaxed at the
# benchmark field).
JAM=$CACHE/jammed20k.data
SCENES="${SCENES:-bed20k dense100k jammed20k}"
if [ "${JAMMED:-1}" = 0 ]; then
  SCENES=$(echo "$SCENES" | tr ' ' '\n' | { grep -vx jammed20k || true; } | tr '\n' ' ')
elif [[ " $SCENES " == *" jammed20k "* ]] && [ ! -f "$JAM" ]; then
  echo "preparing the jammed bed (once) ..." >&2
  "$BENCH" --data "$WORK/data/bed20k.data" --model hooke --force gravity --steps 1 --threads 2 \
    --settle-out "$JAM" --settle-steps "${SETTLE_STEPS:-200000}" | tee "$CACHE/jammed20k.txt" >&2
fi
[ -f "$JAM" ] && cp "$JAM" "$WORK/data/jammed20k.data"
# LAMMPS's neighbour skin: in.chamber's default (neigh_bin.lmp: `neighbor ${skin} bin`), which
# lmp_run does not override.
LSKIN=$(awk '$1 == "variable" && $2 == "skin" && $3 == "index" {print $4; exit}' "$WORK/in.chamber")
[ -n "$LSKIN" ] || { echo "no 'variable skin index' in $WORK/in.chamber" >&2; exit 1; }

# One LAMMPS run; prints "rate rss_kib" ("0 0" if it failed).
lmp_run() {  # np data model force steps
  local np=$1 data=$2 model=$3 force=$4 steps=$5
  local cmd=(lmp -in in.chamber -var data "data/$data.data" -var model "$model" -var force "$force"
             -var nsteps "$steps" -log log.lmp -screen none)
  if [ "$np" -gt 1 ]; then cmd=(mpirun -np "$np" --allow-run-as-root --oversubscribe "${cmd[@]}"); fi
  (cd "$WORK" && /usr/bin/time -f "%M" -o time.txt "${cmd[@]}" > /dev/null 2>&1) || { echo "0 0"; return; }
  # "Loop time of T on P procs for N steps with A atoms"
  grep -m1 "^Loop time" "$WORK/log.lmp" | awk -v rss="$(cat "$WORK/time.txt")" '{print $12 * $9 / $4, rss}'
}

# One twin run; prints "rate rss_kib skin_m". With 2 threads they are bound one per core, as
# mpirun binds LAMMPS's ranks (Open MPI's default for 2 ranks, --report-bindings shows it);
# 1-thread runs are left unbound like the serial LAMMPS run. SKIN_M (metres): run at that skin
# instead of the twin's own.
twin_run() {  # threads data model force steps [skin_m]
  local th=$1 data=$2 model=$3 force=$4 steps=$5 skin=() line bind=()
  [ -n "${6:-}" ] && skin=(--skin-m "$6")
  [ "$th" -gt 1 ] && bind=(env OMP_PROC_BIND=true OMP_PLACES=cores)
  line=$(OMP_NUM_THREADS=$th "${bind[@]}" "$BENCH" --data "$WORK/data/$data.data" --model "$model" \
    --force "$force" --steps "$steps" --threads "$th" "${skin[@]}" | grep '^RESULT') || { echo "0 0 0"; return; }
  echo "$line" | sed -E 's/.*psteps_per_s=([^ ]+).*rss_kib=([^ ]+).*skin_m=([^ ]+).*/\1 \2 \3/'
}

# Two 1-thread twin runs of the same row at once, one pinned to each core; prints their summed
# rate. Divided by the 1-thread rate it is what this machine gives two independent copies of the
# work (caches, memory and whatever else the host runs beside them): the reference for the
# 2-thread speed-up, measured in the same spell as the runs it is compared with.
twin_pair_run() {  # data model force steps
  local data=$1 model=$2 force=$3 steps=$4 a b
  local args=(--data "$WORK/data/$data.data" --model "$model" --force "$force" --steps "$steps" --threads 1)
  OMP_NUM_THREADS=1 taskset -c 0 "$BENCH" "${args[@]}" | grep '^RESULT' > "$WORK/pair0.txt" &
  a=$(OMP_NUM_THREADS=1 taskset -c 1 "$BENCH" "${args[@]}" | grep '^RESULT') || a=""
  wait || { echo 0; return; }
  b=$(cat "$WORK/pair0.txt")
  [ -n "$a" ] && [ -n "$b" ] || { echo 0; return; }
  awk -v a="$a" -v b="$b" 'BEGIN{ sub(/.*psteps_per_s=/, "", a); sub(/ .*/, "", a);
    sub(/.*psteps_per_s=/, "", b); sub(/ .*/, "", b); print a + b }'
}

skins=""
max() { awk -v a="$1" -v b="$2" 'BEGIN{print (b > a) ? b : a}'; }

{
  echo "# twin vs LAMMPS ($(lmp -h 2> /dev/null | grep -m1 -o 'LAMMPS ([^)]*)' || echo LAMMPS)), peer scene ../shared/bench/lammps"
  echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "# particle-steps/s (best of $REPEAT, LAMMPS and twin runs interleaved); steps: 20k grains $STEPS20K, 100k grains $STEPS100K"
  echo "# 'uniform' = LAMMPS fix gravity, twin EngineDef::uniform_acceleration_B_m_s2; 'rotframe' = spin about x, floor 0.30 m from the axis"
  echo "# 2-thread twin runs bound one thread per core (OMP_PROC_BIND=true OMP_PLACES=cores), as mpirun binds LAMMPS's 2 ranks"
  echo "# twin grains sorted spatially once at load (GrainSample::sort_spatially: slabs, Z-order within; LAMMPS sorts atoms by default, atom_modify sort)"
  echo "# goals: twin/LAMMPS >= 1.5 per core on every row, twin 2-thread speed-up >= 1.8, memory/grain <= LAMMPS"
  echo "# twin x2 = twin 2t / twin 1t; lmp x2 = lmp 2r / lmp 1c; 2 x 1t = two 1-thread twin runs at once (one per core), summed, / twin 1t:"
  echo "#   what the machine gives two independent copies of the work in the same spell (the reference for twin x2)"
  echo "# neighbour skin: LAMMPS $LSKIN m (in.chamber 'skin', neigh_bin.lmp); the twin's own 0.3 r_min (EngineDef::skin_over_min_radius;"
  echo "#   the runs' skin_m below); 'at LAMMPS skin' = the twin run again with --skin-m $LSKIN (ratio against the same LAMMPS runs)"
  echo "# LAMMPS rotframe rows: centrifugal + Coriolis by 'fix addforce' with atom-style variables (force_rotframe.lmp), evaluated"
  echo "#   every step (its README: 0.5-0.7x its uniform-field rate); the twin's frame terms are built into its kick"
  printf "%-10s %-6s %-8s | %9s %9s %6s | %9s %9s %6s | %7s %7s %7s | %8s %8s | %9s %6s %9s %6s\n" scene model field \
    "lmp 1c" "twin 1t" ratio "lmp 2r" "twin 2t" ratio "twin x2" "lmp x2" "2 x 1t" "lmp B/gr" "twin B/gr" \
    "1t Lskin" ratio "2t Lskin" ratio
  printf "%-10s %-6s %-8s | %9s %9s %6s | %9s %9s %6s | %7s %7s %7s | %8s %8s | %-33s\n" "" "" "" \
    "" "" "" "" "" "" "" "" "" "" "" "twin at LAMMPS skin ($LSKIN m)"
} > "$OUT.tmp"

for data in $SCENES; do
  steps=$STEPS20K
  n=20000
  if [ "$data" = dense100k ]; then steps=$STEPS100K; n=100000; fi
  for model in $MODELS; do
    for force in $FORCES; do
      # Best of REPEAT, the two codes interleaved run by run so that both see the same spells of
      # load on this shared machine.
      l1=0 l2=0 t1=0 t2=0 tp=0 lrss=0 trss=0 e1=0 e2=0
      for _ in $(seq "$REPEAT"); do
        read -r r rss < <(lmp_run 1 "$data" "$model" "$force" "$steps"); l1=$(max "$l1" "$r"); lrss=$rss
        read -r r _ < <(lmp_run 2 "$data" "$model" "$force" "$steps"); l2=$(max "$l2" "$r")
        read -r r rss tskin < <(twin_run 1 "$data" "$model" "$force" "$steps"); t1=$(max "$t1" "$r"); trss=$rss
        read -r r _ _ < <(twin_run 2 "$data" "$model" "$force" "$steps"); t2=$(max "$t2" "$r")
        tp=$(max "$tp" "$(twin_pair_run "$data" "$model" "$force" "$steps")")
        if [ "$EQSKIN" != 0 ]; then
          read -r r _ _ < <(twin_run 1 "$data" "$model" "$force" "$steps" "$LSKIN"); e1=$(max "$e1" "$r")
          read -r r _ _ < <(twin_run 2 "$data" "$model" "$force" "$steps" "$LSKIN"); e2=$(max "$e2" "$r")
        fi
      done
      skins="$skins $data:$tskin"
      field=$force
      [ "$force" = gravity ] && field=uniform
      awk -v s="$data" -v m="$model" -v f="$field" -v l1="$l1" -v l2="$l2" -v t1="$t1" -v t2="$t2" \
          -v tp="$tp" -v lr="$lrss" -v tr="$trss" -v n="$n" -v e1="$e1" -v e2="$e2" 'BEGIN{
        r1 = (l1 > 0) ? t1 / l1 : 0; r2 = (l2 > 0) ? t2 / l2 : 0; sp = (t1 > 0) ? t2 / t1 : 0;
        ls = (l1 > 0) ? l2 / l1 : 0; ms = (t1 > 0) ? tp / t1 : 0;
        q1 = (l1 > 0) ? e1 / l1 : 0; q2 = (l2 > 0) ? e2 / l2 : 0;
        printf "%-10s %-6s %-8s | %9.3e %9.3e %6.2f | %9.3e %9.3e %6.2f | %7.2f %7.2f %7.2f | %8.0f %8.0f | %9.3e %6.2f %9.3e %6.2f\n",
          s, m, f, l1, t1, r1, l2, t2, r2, sp, ls, ms, lr * 1024 / n, tr * 1024 / n, e1, q1, e2, q2 }' | tee -a "$OUT.tmp"
    done
  done
done
echo "# twin's own skin (skin_m of its runs, 0.3 r_min):$(echo "$skins" | tr ' ' '\n' | sort -u | tr '\n' ' ')" >> "$OUT.tmp"
[ "$EQSKIN" = 0 ] && echo "# EQSKIN=0: no runs at LAMMPS's skin (those columns are 0)" >> "$OUT.tmp"
echo "# load average at end: $(cut -d' ' -f1-3 /proc/loadavg)" >> "$OUT.tmp"
[ -f "$CACHE/jammed20k.txt" ] && sed 's/^/# jammed bed preparation: /' "$CACHE/jammed20k.txt" >> "$OUT.tmp"
mv "$OUT.tmp" "$OUT"
cat "$OUT"
