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
#
# Runs of more than one thread print the core-to-core round trip beside them (`core_round_trip_ns`, see
# `vibrobowl bench`); a shared host moves it between ~80 ns (two virtual cores on one core complex) and
# ~450 ns (far apart), and two threads' throughput with it. Rounds whose two runs saw it on the same side of
# 200 ns are then also summed per side, so that a change is judged against its baseline in the same state.
set -euo pipefail
pinned=0
if [ "${1:-}" = "--pinned" ]; then pinned=1; shift; fi
A=$1; B=$2; R=$3; shift 3
read -r C0 C1 <<< "${CORES:-0 1}"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
rate() { grep -o 'particle_steps_per_s=[0-9.e+-]*' "$1" | head -1 | cut -d= -f2; }
trip() { grep -o 'core_round_trip_ns=[0-9]*' "$1" | head -1 | cut -d= -f2 || true; }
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
  pairs+=("$(rate "$TMP/a"):$(rate "$TMP/b"):$(trip "$TMP/a"):$(trip "$TMP/b")")
done
python3 - "${pairs[@]}" <<'PY'
import statistics as s, sys
rows = [x.split(":") for x in sys.argv[1:]]
pairs = [(float(a), float(b)) for a, b, _, _ in rows]
trips = [(int(ta), int(tb)) if ta and tb else None for _, _, ta, tb in rows]
r = [b / a for a, b in pairs]
print("A median %.3e, B median %.3e particle-steps/s; B/A per round %s; median B/A %.3f"
      % (s.median(a for a, _ in pairs), s.median(b for _, b in pairs), " ".join("%.3f" % x for x in r), s.median(r)))
if any(trips):
    print("core round trip per round (A/B, ns): " + " ".join("%d/%d" % t if t else "-" for t in trips))
    for name, near in (("near (both < 200 ns)", True), ("far (both >= 200 ns)", False)):
        side = [(p, x) for p, t, x in zip(pairs, trips, r) if t and (max(t) < 200 if near else min(t) >= 200)]
        if side:
            print("%s: %d rounds, A median %.3e, B median %.3e, median B/A %.3f"
                  % (name, len(side), s.median(p[0] for p, _ in side), s.median(p[1] for p, _ in side), s.median(x for _, x in side)))
PY
