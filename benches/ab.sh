#!/usr/bin/env bash
# Interleaved A/B throughput of two vibrobowl binaries on the same bench, for judging a change on a noisy
# machine: A, B, A, B, ... for ROUNDS rounds, then the median of the per-round ratios B / A.
#
#   benches/ab.sh OLD_BINARY NEW_BINARY ROUNDS [vibrobowl bench arguments...]
#   e.g. benches/ab.sh /tmp/vibrobowl-old target/release/vibrobowl 5 --particles 10000 --threads 1 --frictionless false
set -euo pipefail
A=$1; B=$2; R=$3; shift 3
ra=(); rb=()
rate() { "$1" bench "${@:2}" 2>&1 | grep -o 'particle_steps_per_s=[0-9.e+-]*' | head -1 | cut -d= -f2; }
for _ in $(seq 1 "$R"); do
  ra+=("$(rate "$A" "$@")")
  rb+=("$(rate "$B" "$@")")
done
python3 - "${ra[*]}" "${rb[*]}" <<'PY'
import statistics as s, sys
a = [float(x) for x in sys.argv[1].split()]
b = [float(x) for x in sys.argv[2].split()]
r = [y / x for x, y in zip(a, b)]
print("A median %.3e, B median %.3e particle-steps/s; B/A per round %s; median B/A %.3f"
      % (s.median(a), s.median(b), " ".join("%.2f" % x for x in r), s.median(r)))
PY
