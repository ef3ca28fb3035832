#!/usr/bin/env bash
# Phase-angle study of the paper machine (presets/paper-table1.toml): one fill, then one spin per phase
# angle from the same settled state, two at a time; writes docs/phase-sweep.md from the summaries.
#
#   docs/phase_sweep.sh                 # phases 0 45 67 90 135, 3 s of spinning each
#   PHASES="0 90" DURATION=1 docs/phase_sweep.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/phase-sweep}
DURATION=${DURATION:-3.0}
PHASES=${PHASES:-0 45 67 90 135}
cargo build --release --quiet
B=./target/release/vibrobowl
mkdir -p "$OUT"
if [[ ! -f "$OUT/fill/settled.json" ]]; then
  $B run presets/paper-table1.toml --headless --quiet --overwrite --duration 1e-4 --out "$OUT/fill"
fi
for p in $PHASES; do echo "$p"; done | xargs -P 2 -I{} $B run presets/paper-table1.toml --headless --quiet --overwrite \
  --start-from "$OUT/fill/settled.json" --set drive.phase_deg={} --duration "$DURATION" --out "$OUT/phase-{}"
python3 - "$OUT" "$DURATION" $PHASES <<'PY' > docs/phase-sweep.md
import json, sys
out, dur, phases = sys.argv[1], sys.argv[2], sys.argv[3:]
print("# Phase-angle study of the paper machine\n")
print(f"`docs/phase_sweep.sh` (presets/paper-table1.toml, 6000 media, one fill, {dur} s of spinning per phase;")
print("averages over the whole shaft periods of the second half of each run). Circulation: mean azimuthal")
print("velocity in the bowl frame, positive in the shaft's sense (counter-clockwise from above). Roll-over: mean")
print("velocity round the bed's centroid in the trough cross-section, positive up the outer wall. Amplitudes:")
print("first harmonic at the shaft speed of the CG displacement and rotation. Phase: the bottom weight leads.\n")
print("| phase (deg) | circulation (mm/s) | roll-over (mm/s) | CG x, y, z (mm) | tilt x, y (mrad) | impacts/s | impact speed mean, p90 (m/s) | wall force mean (N) | wall s (two runs at a time) |")
print("|---|---|---|---|---|---|---|---|---|")
for p in phases:
    s = json.load(open(f"{out}/phase-{p}/summary.json"))
    m = s["machine"]; a = m["amplitude"]; w = m.get("wall_impacts") or {}
    print(f"| {p} | {1e3*m['circulation']:.1f} | {1e3*m['rollover']:.1f} | {1e3*a[0]:.3f}, {1e3*a[1]:.3f}, {1e3*a[2]:.4f} | "
          f"{1e3*a[3]:.2f}, {1e3*a[4]:.2f} | {w.get('impacts',0)/float(dur):.0f} | {w.get('impact_speed_mean',0):.3f}, {w.get('impact_speed_p90',0):.3f} | "
          f"{w.get('normal_force_mean',0):.3f} | {s['wall_seconds']:.0f} |")
PY
cat docs/phase-sweep.md
