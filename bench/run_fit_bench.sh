#!/usr/bin/env bash
# Material-parameter fit (docs/fit.md) on a twin-driven emulated penetrometer pass (the only
# experiment kind the replay builds so far: no bead impact): recovery of PARAMS (default
# e_n,mu_s,mu_r) against the emulator's truth, with intervals, evaluations and wall time; then the
# same fit with 1 and 2 MPI ranks (fresh records, beds already in the library) for the speed-up.
# On demand, not a timed test. Writes bench/results/fit.txt.
# Usage: bash bench/run_fit_bench.sh [BUILD_DIR]
#   env: PARAMS, TRUTH_E_N (0.5), TRUTH_MU_S (0.6), TRUTH_MU_R (0.1), DURATION (30),
#        REGION (0.015), ENSEMBLE (6), MAX_EVAL (30), PRESET (preview)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
aosat="$build/services/aosat/aosat"
[ -x "$aosat" ] || { echo "$aosat not built" >&2; exit 1; }
params="${PARAMS:-e_n,mu_s,mu_r}"
e_n="${TRUTH_E_N:-0.5}" mu_s="${TRUTH_MU_S:-0.6}" mu_r="${TRUTH_MU_R:-0.1}"
duration="${DURATION:-30}" region="${REGION:-0.015}" ensemble="${ENSEMBLE:-6}"
max_eval="${MAX_EVAL:-30}" preset="${PRESET:-preview}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
out=bench/results/fit.txt
material() {  # FILE E_N MU_S MU_R
  printf '[[material]]\nname = "regolith"\ndensity_kg_m3 = 3000.0\ne_n = %s\ne_t = 0.8\nmu_s = %s\nmu_r = %s\nmu_t = 0.1\n\n[[material]]\nname = "wall"\ndensity_kg_m3 = 2700.0\ne_n = 0.5\nmu_s = 0.5\n' "$2" "$3" "$4" > "$1"
}
material "$work/truth.toml" "$e_n" "$mu_s" "$mu_r"
material "$work/base.toml" 0.5 0.5 0.1
printf '[pass]\nspin_rpm = 3.0\nspin_cmd_rpm = 3.0\nimage_rate_hz = 2.0\n' > "$work/emu.toml"
t0=$(date +%s.%N)
"$aosat" emulate --out "$work/pass.cadu" --duration "$duration" --seed 5 --config "$work/emu.toml" \
  --twin-materials "$work/truth.toml" --twin-region-half-width "$region" --twin-preset "$preset" \
  --twin-bed-library "$work/beds" --twin-threads 1 --quiet
"$aosat" ingest "$work/pass.cadu" --out "$work/pass.h5" > /dev/null
"$aosat" reconstruct "$work/pass.h5" > /dev/null
id=$("$aosat" experiments "$work/pass.h5" --json |
     /usr/bin/python3 -c 'import json,sys; e=[x for p in json.load(sys.stdin)["passes"] for x in p["experiments"] if x["kind"]==2]; print(e[0]["experiment_id"])')
t1=$(date +%s.%N)
common=(--experiments "$id" --params "$params" --materials "$work/base.toml" --preset "$preset"
        --ensemble "$ensemble" --region-half-width "$region" --bed-library "$work/beds"
        --max-evaluations "$max_eval" --xtol 0.01 --quiet)
"$aosat" fit "$work/pass.h5" "${common[@]}" --name bench > "$work/fit.out"
t2=$(date +%s.%N)
{
  echo "# aosat fit bench, $(date -u +%Y-%m-%dT%H:%MZ), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) (shared machine: timings noisy)"
  echo "# pass: twin-driven emulation, ${duration} s, region half-width ${region} m, preset ${preset}; truth e_n ${e_n} mu_s ${mu_s} mu_r ${mu_r}"
  echo "# penetrometer only: the replay builds no bead-impact scene yet"
  echo "# emulate+ingest+reconstruct: $(echo "$t1 - $t0" | bc) s; fit: $(echo "$t2 - $t1" | bc) s"
  cat "$work/fit.out"
} > "$out"
/usr/bin/python3 - "$work/pass.h5" "$e_n" "$mu_s" "$mu_r" >> "$out" <<'PY'
import h5py, math, sys
f = h5py.File(sys.argv[1], "r")["fits"]["bench"]
truth = {"e_n": float(sys.argv[2]), "mu_s": float(sys.argv[3]), "mu_r": float(sys.argv[4])}
print("%-8s %10s %10s %8s %10s %22s %s" % ("param", "truth", "fitted", "err_%", "sigma", "2-sigma", "within"))
for i, n in enumerate(x.decode() for x in f["parameter"][()]):
    t, b, s = truth[n], f["best"][i], f["sigma"][i]
    lo, hi = f["lower_2sigma"][i], f["upper_2sigma"][i]
    err = 100.0 * (b - t) / t if t else float("nan")
    print("%-8s %10.4g %10.4g %8.1f %10.3g [%9.4g, %9.4g] %s" % (n, t, b, err, s, lo, hi,
          "10%%:%s 2sig:%s" % (abs(err) <= 10, lo <= t <= hi)))
PY
if command -v mpirun > /dev/null; then
  for k in 1 2; do
    s=$(date +%s.%N)
    mpirun --allow-run-as-root --oversubscribe -n "$k" "$aosat" fit "$work/pass.h5" "${common[@]}" \
      --name "mpi$k" --max-evaluations 4 > "$work/mpi$k.out"
    e=$(date +%s.%N)
    echo "mpi ranks $k: $(echo "$e - $s" | bc) s (4 optimiser evaluations + the design), best $(grep -E '^(mu_s|e_n|mu_r) ' "$work/mpi$k.out" | awk '{print $1"="$2}' | tr '\n' ' ')" >> "$out"
  done
fi
cat "$out"
