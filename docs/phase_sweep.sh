#!/usr/bin/env bash
# Phase-angle study of the paper machine (presets/paper-table1.toml, 6000 media): the sweep
# presets/sweeps/phase.toml (six phase angles, two seeds, one fill per seed, 2 s of spin per point, two
# points at a time), its plots with each seed's range, and docs/phase-sweep.md with the table, the spread
# and the conclusions in words, all from the sweep's results.csv.
#
#   docs/phase_sweep.sh                 # ~25 min on 2 cores
#   OUT=out/phase-sweep docs/phase_sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/phase-sweep}
cargo build --release --quiet --no-default-features --features plots
B=./target/release/vibrobowl
$B sweep presets/sweeps/phase.toml --out "$OUT"
$B sweep collect "$OUT" --plot rollover --plot amp_x --plot tilt_x
mkdir -p docs/phase-sweep
for f in results.png results_rollover.png results_amp_x.png results_tilt_x.png; do cp "$OUT/$f" docs/phase-sweep/; done
python3 - "$OUT/results.csv" <<'PY' > docs/phase-sweep.md
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r["status"] == "completed"]
phases = sorted({float(r["drive.phase_deg"]) for r in rows})
seeds = sorted({r["seed"] for r in rows})
def vals(p, key, scale=1.0):
    return [scale * float(r[key]) for r in rows if float(r["drive.phase_deg"]) == p]
def mean(v): return sum(v) / len(v)
def spread(v): return max(v) - min(v)
Q = [("circulation_m_s", 1e3, "circulation [mm/s]", 1), ("rollover_m_s", 1e3, "roll-over [mm/s]", 1),
     ("amp_x_m", 1e3, "CG amplitude x [mm]", 3), ("amp_z_m", 1e3, "CG amplitude z [mm]", 4),
     ("tilt_x_rad", 1e3, "tilt amplitude x [mrad]", 2), ("impact_speed_mean_m_s", 1.0, "wall impact speed mean [m/s]", 3)]
print("# Phase-angle study of the paper machine\n")
print(f"`docs/phase_sweep.sh`: the sweep `presets/sweeps/phase.toml` over presets/paper-table1.toml (6000 media,")
print(f"Table 1's 146.9 rad/s), phase angles {', '.join(f'{p:g}' for p in phases)} deg, seeds {', '.join(seeds)} (one fill")
print("each, shared by that seed's phases), 2 s of spin per point; statistics over the whole shaft periods of each")
print("run's second half (23 periods). Circulation: mean azimuthal velocity in the bowl frame, positive in the shaft's")
print("sense (counter-clockwise from above). Roll-over: mean velocity round the bed's centroid in the trough")
print("cross-section, positive up the outer wall. Amplitudes: first harmonic at the shaft speed. Phase: the bottom")
print("weight leads. Each cell: the mean over the seeds, and in brackets the two seeds' range (the study's error bar:")
print("the seeds change the fill, not the machine, so the container's amplitudes hardly differ between them).\n")
print("| phase [deg] | " + " | ".join(q[2] for q in Q) + " |")
print("|---" * (len(Q) + 1) + "|")
for p in phases:
    cells = []
    for key, scale, _, digits in Q:
        v = vals(p, key, scale)
        cells.append(f"{mean(v):.{digits}f} ({min(v):.{digits}f} .. {max(v):.{digits}f})")
    print(f"| {p:g} | " + " | ".join(cells) + " |")
print("\n![circulation against phase angle, bars from seed to seed](phase-sweep/results.png)\n")
print("![roll-over](phase-sweep/results_rollover.png) ![CG amplitude x](phase-sweep/results_amp_x.png) ![tilt amplitude x](phase-sweep/results_tilt_x.png)\n")
circ = {p: mean(vals(p, "circulation_m_s", 1e3)) for p in phases}
best = max(phases, key=lambda p: abs(circ[p]))
worst_spread = max(spread(vals(p, "circulation_m_s", 1e3)) for p in phases)
tilt = {p: mean(vals(p, "tilt_x_rad", 1e3)) for p in phases}
amp = {p: mean(vals(p, "amp_x_m", 1e3)) for p in phases}
lo, hi = phases[0], phases[-1]
print("## What it says\n")
print(f"- Of the phases run, the media circulate fastest at {best:g} deg ({circ[best]:.1f} mm/s; the sign is the sense: against the shaft),")
print(f"  {abs(circ[best]) / abs(circ[lo]):.1f} times the {lo:g} deg value ({circ[lo]:.1f} mm/s) and {abs(circ[best]) / abs(circ[hi]):.1f} times the {hi:g} deg one ({circ[hi]:.1f} mm/s).")
print(f"  The two seeds differ by at most {worst_spread:.1f} mm/s at any phase, so the ranking of the phases stands on")
print("  both seeds" + ("." if all(abs(circ[best]) - abs(circ[p]) > spread(vals(p, 'circulation_m_s', 1e3)) for p in phases if p != best) else ", except where the ranges in the table overlap."))
trade = amp[hi] < amp[lo] and tilt[hi] > tilt[lo]
print(f"- From {lo:g} to {hi:g} deg the CG amplitude x goes from {amp[lo]:.3f} to {amp[hi]:.3f} mm and the tilt amplitude from")
print(f"  {tilt[lo]:.2f} to {tilt[hi]:.2f} mrad" + (": the phase trades the container's sway for its rocking (with the weights in phase the" if trade else "."))
if trade:
    print("  drive is a rotating force; as they oppose, a rotating moment).")
near = min(phases, key=lambda p: abs(p - 67.0))
if near == best:
    k = phases.index(best)
    around = [phases[i] for i in (k - 1, k + 1) if 0 <= i < len(phases)]
    print(f"- The paper's 67 deg is the fastest of the phases run: the peak lies between {around[0]:g} and {around[-1]:g} deg, where")
    print(f"  the circulation is {', '.join(f'{circ[p]:.1f}' for p in around)} mm/s.")
else:
    print(f"- The paper's 67 deg gives {circ[near]:.1f} mm/s, {100 * abs(circ[near]) / abs(circ[best]):.0f} % of the fastest circulation.")
roll = max(abs(mean(vals(p, "rollover_m_s", 1e3))) for p in phases)
print(f"- Roll-over stays below {roll:.1f} mm/s at every phase (against {abs(circ[best]):.0f} mm/s of circulation): in this partly")
print("  filled bowl the bed hardly turns in its cross-section. What the phase does to a part's surface is in")
print("  docs/finishing-study.md.")
PY
echo "wrote docs/phase-sweep.md"
