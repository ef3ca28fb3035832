#!/usr/bin/env bash
# Side-by-side throughput of vibrobowl and LIGGGHTS 3.8 on the same shaken box bed
# (benches/liggghts-bench), measured in one run on this machine.
#
#   benches/vs_liggghts.sh [N] [REPEATS] [RANKS]        defaults: 10000 3 1
#
# Needs Debian's `liggghts` (installed here if missing); the peer scene is benches/liggghts-bench
# (or PEERS=path/to/liggghts-bench). Times LIGGGHTS on RANKS MPI ranks and vibrobowl on RANKS threads,
# and prints both figures and their ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10000}
REPEATS=${2:-3}
RANKS=${3:-1}
PEERS=${PEERS:-benches/liggghts-bench}
if ! command -v liggghts >/dev/null; then
  apt-get update -qq && apt-get install -y -qq --no-install-recommends liggghts >/dev/null
fi
export OUT_DIR=${OUT_DIR:-$PWD/target/liggghts-bench}
mkdir -p "$OUT_DIR"
cargo build --release --quiet --no-default-features
# The machine drifts by tens of percent over minutes, so the two are interleaved: LIGGGHTS, vibrobowl,
# LIGGGHTS, ... (the LIGGGHTS bed is settled once and cached; vibrobowl settles its own each run). Each
# pair of neighbouring runs gives a ratio; the median of those is the figure.
LS=(); VS=()
for r in $(seq 1 "$REPEATS"); do
  L=$("$PEERS/bench_box.sh" "$N" "$RANKS" 1 | tail -1)
  LS+=("$(sed -E 's/.*particle_steps_per_s median=([0-9.e+-]+).*/\1/' <<<"$L")")
  V=$(./target/release/vibrobowl bench --particles "$N" --threads "$RANKS" --frictionless false | grep -o 'particle_steps_per_s=[0-9.e+-]*' | cut -d= -f2)
  VS+=("$V")
  echo "round $r: LIGGGHTS $RANKS rank(s) ${LS[-1]}, vibrobowl $RANKS thread(s) $V particle-steps/s"
done
python3 - "$N" "$RANKS" "${#LS[@]}" "${LS[@]}" "${VS[@]}" <<'PY'
import statistics, sys
n, ranks, k = sys.argv[1], sys.argv[2], int(sys.argv[3])
l = [float(x) for x in sys.argv[4:4 + k]]
v = [float(x) for x in sys.argv[4 + k:4 + 2 * k]]
pairs = [b / a for a, b in zip(l, v)]
print("ratio N=%s: vibrobowl %s thread(s) / LIGGGHTS %s rank(s) = %.2f (median of %d interleaved rounds: %s; medians %.3e / %.3e particle-steps/s)"
      % (n, ranks, ranks, statistics.median(pairs), k, " ".join("%.2f" % x for x in pairs), statistics.median(v), statistics.median(l)))
PY
