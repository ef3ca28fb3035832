#!/usr/bin/env bash
# The prepared device check (issue 27): the CPU/GPU agreement tests on the device, then the GPU engine's
# throughput on the box bed at 1e4, 1e5 and 1e6 media, on the paper preset with its dynamic container and
# on its fixtured ring (a mesh part with surface accounts), and what the re-sort by cell gives at the
# largest size (the bed's spheres shuffled in memory first, never sorted against sorted every 100 steps),
# as one table: particle-steps/s, steps/s, real-time factor and bytes per sphere. Sized for under 8 min on
# one H100; on Mesa's lavapipe give smaller SIZES.
#
#   scripts/gpu-check.sh                          # builds with cargo, runs everything
#   SIZES=2000 PAPER_SECONDS=0.01 PAPER_SET="--set fill.count=300" scripts/gpu-check.sh   # lavapipe
#   VIBROBOWL_BIN=path/to/vibrobowl SKIP_TESTS=1 scripts/gpu-check.sh   # a prebuilt binary, no cargo
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-10000,100000,1000000}
PAPER_SECONDS=${PAPER_SECONDS:-0.3}
PAPER_SET=${PAPER_SET:-}
OUT=${OUT:-$(mktemp -d)}
if [ -z "${VIBROBOWL_BIN:-}" ]; then
  cargo build --release --quiet --no-default-features --features gpu
  VIBROBOWL_BIN=target/release/vibrobowl
fi
if [ -z "${SKIP_TESTS:-}" ]; then
  echo "== CPU/GPU agreement tests (tests/gpu.rs, required on this machine's adapter)"
  VIBROBOWL_REQUIRE_GPU_TESTS=1 cargo test --release --quiet --no-default-features --features gpu --test gpu 2>&1 | tail -4
fi
echo "== GPU engine, box bed with plane walls: ${SIZES}"
"$VIBROBOWL_BIN" bench --backend gpu --particles "$SIZES" --settle-steps 2000 --warm-steps 200 --timed-steps 1000 | tee "$OUT/bench.txt"
LARGEST=${SIZES##*,}
echo "== GPU engine, box bed of ${LARGEST} shuffled in memory: never re-sorted, then sorted every 100 steps"
for every in 0 100; do
  "$VIBROBOWL_BIN" bench --backend gpu --particles "$LARGEST" --settle-steps 2000 --warm-steps 200 --timed-steps 1000 \
    --shuffle --sort-every "$every" | tee -a "$OUT/bench.txt"
done
echo "== GPU engine, the paper preset (dynamic container), ${PAPER_SECONDS} s of spin"
"$VIBROBOWL_BIN" run presets/paper-table1.toml --headless --quiet --overwrite --backend gpu --duration "$PAPER_SECONDS" \
  --set fill.settle_time=0.3 $PAPER_SET --out "$OUT/paper" 2>&1 | tail -2
echo "== GPU engine, the paper's fixtured ring (a mesh part, its surface accounts), ${PAPER_SECONDS} s of spin"
"$VIBROBOWL_BIN" run presets/paper-part-fixtured.toml --headless --quiet --overwrite --backend gpu --duration "$PAPER_SECONDS" \
  --set fill.settle_time=0.3 $PAPER_SET --out "$OUT/part" 2>&1 | tail -2
python3 - "$OUT" <<'PY'
import json, re, sys
out = sys.argv[1]
print("| scene | adapter | media | particle-steps/s | steps/s | real-time factor | bytes per sphere |")
print("|---|---|---|---|---|---|---|")
for line in open(f"{out}/bench.txt"):
    if not line.startswith("bench box-bed-planes"):
        continue
    f = dict(re.findall(r"(\w+)=(\S+)", line))
    n, pss, dt = int(f["N"]), float(f["particle_steps_per_s"]), float(f["dt_s"])
    adapter = re.search(r"backend=(.*?) N=", line).group(1)
    scene = "box bed" if f["shuffled"] == "false" else f"box bed, shuffled, sort every {f['sort_every']}"
    print(f"| {scene} | {adapter} | {n} | {pss:.3e} | {pss / n:.0f} | {pss / n * dt:.3g} | {float(f['gpu_bytes_per_particle']):.0f} |")
for name, folder in [("paper preset", "paper"), ("fixtured ring", "part")]:
    s = json.load(open(f"{out}/{folder}/summary.json"))
    n, pss, dt = s["particles"], s["particle_steps_per_second"], s["dt"]
    print(f"| {name} | {s['backend']} | {n} | {pss:.3e} | {pss / n:.0f} | {pss / n * dt:.3g} | |")
PY
