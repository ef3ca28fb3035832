#!/usr/bin/env bash
# A/B throughput of two vibrobowl binaries on the same bench, for judging a change on a noisy machine; prints
# the median of the per-round ratios B / A.
#
#   benches/ab.sh [--pinned] OLD_BINARY NEW_BINARY ROUNDS [vibrobowl bench arguments...]
#   e.g. benches/ab.sh --pinned /tmp/vibrobowl-old target/release/vibrobowl 4 --particles 10000 --threads 1 --frictionless false
#
# Plain: A, B, A, B, ... one after the other. `--pinned`: A and B at the same time, one pinned to each of two
# cores (`taskset`; CORES="a b" picks them), the cores swapped every round. Both then see the same host load,
# so the ratio moves far less (here: per-round ratios within ~1.5 % of their median, against up to +-20 %
# one after the other); for one-thread benches only, each binary having one core.
set -euo pipefail
pinned=0
if [ "${1:-}" = "--pinned" ]; then pinned=1; shift; fi
A=$1; B=$2; R=$3; shift 3
read -r C0 C1 <<< "${CORES:-0 1}"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
rate() { grep -o 'particle_steps_per_s=[0-9.e+-]*' "$1" | head -1 | cut -d= -f2; }
pairs=()
for i in $(seq 1 "$R"); do
  if [ "$pinned" = 1 ]; then
    if (( i % 2 )); then ca=$C0; cb=$C1; else ca=$C1; cb=$C0; fi
    taskset -c "$ca" "$A" bench "$@" > "$TMP/a" 2>&1 &
    taskset -c "$cb" "$B" bench "$@" > "$TMP/b" 2>&1 &
    wait
  else
    "$A" bench "$@" > "$TMP/a" 2>&1
    "$B" bench "$@" > "$TMP/b" 2>&1
  fi
  pairs+=("$(rate "$TMP/a"):$(rate "$TMP/b")")
done
python3 - "${pairs[@]}" <<'PY'
import statistics as s, sys
pairs = [tuple(float(v) for v in x.split(":")) for x in sys.argv[1:]]
r = [b / a for a, b in pairs]
print("A median %.3e, B median %.3e particle-steps/s; B/A per round %s; median B/A %.3f"
      % (s.median(a for a, _ in pairs), s.median(b for _, b in pairs), " ".join("%.3f" % x for x in r), s.median(r)))
PY
