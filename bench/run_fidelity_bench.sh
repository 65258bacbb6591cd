#!/usr/bin/env bash
# The fidelity trade of the synchronised twin (issue 16): for each preset and bed seed, the
# wall time of a penetrometer replay (aosat twin --pass, 2 threads) against the error of its
# force-depth curve and its bed height relative to the reference preset (REF, default science),
# with the seed-to-seed scatter; a table in bench/results/twin_fidelity_presets.txt and the Pareto
# plot bench/results/twin_fidelity_pareto.png (twin_fidelity_pareto). Each (preset, seed) is run
# twice: first its bed is made (settling, reported apart), then the timed replay takes it from
# the library, as an operator's replay would.
# Errors: force = RMS over the telemetry times where both curves exist of (twin - reference mean),
# in % of the reference's peak force; bed = mean |twin - reference mean| of the bed height, in %
# of the reference bed's depth above the floor. The reference's own seed scatter is each of its
# seeds against the mean of the others (the floor below which no error can be resolved).
# Usage: bash bench/run_fidelity_bench.sh [BUILD_DIR]
# Env: PRESETS ("preview standard science"), REF (science), SEEDS ("1 2 3"), DURATION (120 s of
# emulated pass), REGION (a region half-width in m for every preset, to shrink the scene).
# Slow at science (a full chamber bed): see docs/twin_fidelity.md for what ran and what it costs.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
aosat="$build/services/aosat/aosat"
pareto="$build/bench/twin/twin_fidelity_pareto"
[ -x "$aosat" ] || { echo "$aosat not built" >&2; exit 1; }
presets="${PRESETS:-preview standard science}"
ref="${REF:-science}"
seeds="${SEEDS:-1 2 3}"
duration="${DURATION:-120}"
region_opt=()
[ -n "${REGION:-}" ] && region_opt=(--region-half-width "$REGION")
case " $presets " in *" $ref "*) ;; *) echo "REF=$ref must be one of PRESETS" >&2; exit 2 ;; esac
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
out=bench/results/twin_fidelity_presets.txt
"$aosat" emulate --out "$work/pass.cadu" --duration "$duration" --seed 3 --quiet
"$aosat" ingest "$work/pass.cadu" --out "$work/pass.h5" > /dev/null
"$aosat" reconstruct "$work/pass.h5" > /dev/null
id=$("$aosat" experiments "$work/pass.h5" --json |
     /usr/bin/python3 -c 'import json,sys; e=[x for p in json.load(sys.stdin)["passes"] for x in p["experiments"] if x["kind"]==2]; print(e[0]["experiment_id"])')
for preset in $presets; do
  for seed in $seeds; do
    run="${preset}_s${seed}"
    t0=$(date +%s.%N)
    "$aosat" twin --pass "$work/pass.h5" --experiment "$id" --preset "$preset" --seed "$seed" \
      --ensemble 1 --threads 2 --bed-library "$work/beds" --run "${run}_bed" --quiet "${region_opt[@]}"
    t1=$(date +%s.%N)
    "$aosat" twin --pass "$work/pass.h5" --experiment "$id" --preset "$preset" --seed "$seed" \
      --ensemble 1 --threads 2 --bed-library "$work/beds" --run "$run" --quiet "${region_opt[@]}"
    echo "$preset $seed bed_made_s $(echo "$t1 - $t0" | bc)" >> "$work/beds.txt"
  done
done
/usr/bin/python3 - "$work/pass.h5" "$id" "$ref" "$work/beds.txt" "$presets" "$seeds" "$out" \
  "$(date -u +%Y-%m-%dT%H:%MZ)" "$(cut -d' ' -f1-3 /proc/loadavg)" "$duration" "${REGION:-}" <<'PY'
import h5py, numpy as np, sys
path, eid, ref, beds_txt, presets, seeds, out, when, load, duration, region = sys.argv[1:12]
presets, seeds = presets.split(), [int(s) for s in seeds.split()]
floor_z = -0.16  # configs/geometry.toml [chamber] min_m z
made = {}
for line in open(beds_txt):
    p, s, _, t = line.split()
    made[(p, int(s))] = float(t)
f = h5py.File(path, "r")
runs = {}
for p in presets:
    for s in seeds:
        g = f["twin"][eid]["%s_s%d" % (p, s)]
        a = g.attrs
        flight = (int(a["stop_tai_ns"]) - int(a["start_tai_ns"])) * 1e-9
        runs[(p, s)] = dict(wall=float(a["wall_time_s"]), flight=flight, grains=int(a["grains"]),
                            steps=int(a["steps"]), force=g["pen_force"]["twin"][...],
                            bed=g["bed_height"]["twin"][...] if "bed_height" in g else None)
def mean_of(p, skip=None):
    fs = [runs[(p, s)]["force"] for s in seeds if s != skip]
    bs = [runs[(p, s)]["bed"] for s in seeds if s != skip and runs[(p, s)]["bed"] is not None]
    return np.nanmean(fs, axis=0), (np.nanmean(bs, axis=0) if bs else None)
def errors(r, force_ref, bed_ref):
    ok = np.isfinite(r["force"]) & np.isfinite(force_ref)
    peak = np.nanmax(np.abs(force_ref)) if ok.any() else np.nan
    fe = 100 * np.sqrt(np.mean((r["force"][ok] - force_ref[ok]) ** 2)) / peak if ok.any() else np.nan
    be = np.nan
    if r["bed"] is not None and bed_ref is not None:
        okb = np.isfinite(r["bed"]) & np.isfinite(bed_ref)
        if okb.any():
            be = 100 * np.mean(np.abs(r["bed"][okb] - bed_ref[okb])) / np.mean(bed_ref[okb] - floor_z)
    return fe, be
force_ref, bed_ref = mean_of(ref)
lines = ["# penetrometer replay fidelity, %s, load %s; pass: aosat emulate --duration %s --seed 3 "
         "(experiment %s)%s; reference %s (mean of seeds %s); 2 threads" %
         (when, load, duration, eid, ", region half-width " + region + " m for every preset" if region else "",
          ref, " ".join(map(str, seeds))),
         "# wall_x = replay wall time (bed from the library) / flight time of the experiment; bed_s = making its bed",
         "# kind          preset    seed  wall_x  force_err_%  bed_err_%  wall_s  flight_s  grains    steps   bed_s"]
table = []
for p in presets:
    for s in seeds:
        r = runs[(p, s)]
        fr, br = mean_of(ref, skip=s) if p == ref and len(seeds) > 1 else (force_ref, bed_ref)
        fe, be = errors(r, fr, br)
        table.append((p, s, r["wall"] / r["flight"], fe, be))
        lines.append("penetrometer  %-8s %5d %7.3f %12.3g %10.3g %7.1f %9.1f %7d %8d %7.1f" %
                     (p, s, r["wall"] / r["flight"], fe, be, r["wall"], r["flight"], r["grains"], r["steps"], made[(p, s)]))
lines.append("# per preset: mean +- seed scatter (standard deviation over seeds)%s" %
             ("; the reference's row is its own seed scatter" ))
for p in presets:
    rows = [t for t in table if t[0] == p]
    w = np.array([t[2] for t in rows]); fe = np.array([t[3] for t in rows]); be = np.array([t[4] for t in rows])
    lines.append("# %-8s wall_x %.3g +- %.2g   force_err %.3g +- %.2g %%   bed_err %.3g +- %.2g %%" %
                 (p, w.mean(), w.std(), np.nanmean(fe), np.nanstd(fe), np.nanmean(be), np.nanstd(be)))
open(out, "w").write("\n".join(lines) + "\n")
with open(out + ".points", "w") as pts:
    for p, s, w, fe, be in table:
        pts.write("penetrometer %s %d %.6g %.6g %.6g\n" % (p, s, w, fe if np.isfinite(fe) else -1, be if np.isfinite(be) else -1))
print("\n".join(lines))
PY
if [ -x "$pareto" ]; then
  "$pareto" "$out.points" bench/results/twin_fidelity_pareto.png
fi
rm -f "$out.points"
