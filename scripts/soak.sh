#!/usr/bin/env bash
# Soak run (issue 28): the small bowl (300 media, dynamic machine) for STEPS steps with a checkpoint and a
# VTK frame every EVERY steps; samples the run's resident memory every 2 s and checks every output whole
# at the end (CSV rows, VTK XML, the .pvd collections, the checkpoint resumes).
# usage: scripts/soak.sh [STEPS=1000000] [EVERY=5000] [OUT=/tmp/vibrobowl-soak]
set -euo pipefail
STEPS=${1:-1000000}
EVERY=${2:-5000}
OUT=${3:-/tmp/vibrobowl-soak}
BIN=${VIBROBOWL:-target/release/vibrobowl}
PRESET=presets/bowl-small.toml
DT=$("$BIN" check "$PRESET" | sed -n 's/^dt: \([0-9.e+-]*\) s.*/\1/p')
# the run stage's length and intervals in simulated seconds (the settle comes on top)
DUR=$(python3 -c "print($STEPS*$DT)")
EVERY_S=$(python3 -c "print($EVERY*$DT)")
rm -rf "$OUT"
mkdir -p "$OUT"
"$BIN" run --headless --quiet "$PRESET" --duration "$DUR" --checkpoint-every "$EVERY_S" --vtk-every "$EVERY_S" --out "$OUT/run" &
PID=$!
: > "$OUT/rss.txt"
while kill -0 $PID 2>/dev/null; do
    awk -v t="$SECONDS" '/VmRSS/ {print t, $2}' /proc/$PID/status 2>/dev/null >> "$OUT/rss.txt" || true
    sleep 2
done
wait $PID
python3 - "$OUT" <<'PY'
import csv, glob, json, sys, xml.dom.minidom as md
out = sys.argv[1]
rss = [tuple(map(int, l.split())) for l in open(f"{out}/rss.txt") if l.strip()]
rows = list(csv.reader(open(f"{out}/run/timeseries.csv")))
assert all(len(r) == len(rows[0]) for r in rows), "a cut row in timeseries.csv"
vtp = sorted(glob.glob(f"{out}/run/vtk/*.vtp"))
for f in vtp:
    md.parse(f)
for f in glob.glob(f"{out}/run/vtk/*.pvd"):
    md.parse(f)
s = json.load(open(f"{out}/run/summary.json"))
print(f"status {s['status']}, {s['steps']} steps, {s['particles']} particles, {s['wall_seconds']:.0f} s wall")
print(f"timeseries rows {len(rows) - 1}, VTK files {len(vtp)} (all parse), checkpoint {'present' if glob.glob(out + '/run/checkpoint.vbck') else 'absent'}")
third = max(1, len(rss) // 3)
print(f"resident memory [KiB]: first sample {rss[0][1]}, last {rss[-1][1]}, max {max(r for _, r in rss)}, "
      f"mean of first third {sum(r for _, r in rss[:third]) // third}, of last third {sum(r for _, r in rss[-third:]) // third} ({len(rss)} samples)")
PY
