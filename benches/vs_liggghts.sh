#!/usr/bin/env bash
# Side-by-side throughput of vibrobowl and LIGGGHTS 3.8 on the same shaken box bed
# (shared/peers/liggghts-bench), measured in one run on this machine.
#
#   benches/vs_liggghts.sh [N] [REPEATS] [RANKS]        defaults: 10000 3 1
#
# Needs Debian's `liggghts` (installed here if missing) and the shared folder beside the checkout
# (or PEERS=path/to/liggghts-bench). Times LIGGGHTS on RANKS MPI ranks and vibrobowl on RANKS threads,
# and prints both figures and their ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10000}
REPEATS=${2:-3}
RANKS=${3:-1}
PEERS=${PEERS:-../shared/peers/liggghts-bench}
if ! command -v liggghts >/dev/null; then
  apt-get update -qq && apt-get install -y -qq --no-install-recommends liggghts >/dev/null
fi
export OUT_DIR=${OUT_DIR:-$PWD/target/liggghts-bench}
mkdir -p "$OUT_DIR"
cargo build --release --quiet --no-default-features
echo "# LIGGGHTS 3.8, $RANKS rank(s)"
L=$("$PEERS/bench_box.sh" "$N" "$RANKS" "$REPEATS")
echo "$L"
L=$(tail -1 <<<"$L")
LPSS=$(sed -E 's/.*particle_steps_per_s median=([0-9.e+-]+).*/\1/' <<<"$L")
echo "# vibrobowl, $RANKS thread(s)"
V=$(for r in $(seq 1 "$REPEATS"); do ./target/release/vibrobowl bench --particles "$N" --threads "$RANKS" --frictionless false; done)
echo "$V"
VPSS=$(grep -o 'particle_steps_per_s=[0-9.e+-]*' <<<"$V" | cut -d= -f2 | sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')
python3 -c "print('ratio N=$N: vibrobowl $RANKS thread(s) / LIGGGHTS $RANKS rank(s) = %.2f (%.3e / %.3e particle-steps/s, medians of $REPEATS)' % ($VPSS/$LPSS, $VPSS, $LPSS))"
