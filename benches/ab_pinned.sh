#!/usr/bin/env bash
# A/B throughput of two vibrobowl binaries run at the same time, one pinned to each of two cores
# (`taskset`), the cores swapped every round; prints the median of the per-round ratios B / A.
#
#   benches/ab_pinned.sh OLD_BINARY NEW_BINARY ROUNDS [vibrobowl bench arguments, one thread...]
#   e.g. benches/ab_pinned.sh /tmp/vibrobowl-old target/release/vibrobowl 4 --particles 10000 --threads 1 --frictionless false
#
# Both runs see the same host load, so the ratio moves far less than with `ab.sh`'s runs one after the
# other (here: per-round ratios within +-1.5 % of their median, against up to +-20 % interleaved). For
# one-thread benches only: each binary has one core. Needs two cores (CORES="a b" picks them).
set -euo pipefail
A=$1; B=$2; R=$3; shift 3
read -r C0 C1 <<< "${CORES:-0 1}"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
rate() { grep -o 'particle_steps_per_s=[0-9.e+-]*' "$1" | head -1 | cut -d= -f2; }
ratios=()
for i in $(seq 1 "$R"); do
  if (( i % 2 )); then ca=$C0; cb=$C1; else ca=$C1; cb=$C0; fi
  taskset -c "$ca" "$A" bench "$@" > "$TMP/a" 2>&1 &
  taskset -c "$cb" "$B" bench "$@" > "$TMP/b" 2>&1 &
  wait
  a=$(rate "$TMP/a"); b=$(rate "$TMP/b")
  echo "round $i: A $a (core $ca), B $b (core $cb) particle-steps/s"
  ratios+=("$a:$b")
done
python3 - "${ratios[@]}" <<'PY'
import statistics as s, sys
pairs = [tuple(float(v) for v in x.split(":")) for x in sys.argv[1:]]
r = [b / a for a, b in pairs]
print("A median %.3e, B median %.3e particle-steps/s; B/A per round %s; median B/A %.3f"
      % (s.median(a for a, _ in pairs), s.median(b for _, b in pairs), " ".join("%.3f" % x for x in r), s.median(r)))
PY
