#!/usr/bin/env bash
# Fingerprints of the engine's results, to tell a change that keeps them bit for bit from one that does
# not: the md5 of particles.csv and timeseries.csv of three headless runs (box-settle as it is,
# bowl-small for 0.1 s of spinning, a 12000-sphere box-settle settled then shaken for 0.02 s on 2
# threads), and the big box again on 1 thread, which must match its 2-thread run (results do not depend
# on the thread count). Run it on the old and the new build of a change and compare.
#
#   benches/bitcheck.sh [BINARY]        default: builds and uses the release binary (in $CARGO_TARGET_DIR if set)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-}
if [ -z "$BIN" ]; then
  cargo build --release --quiet --no-default-features
  BIN=${CARGO_TARGET_DIR:-target}/release/vibrobowl
fi
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
run() { # name, then run arguments
  local name=$1; shift
  "$BIN" run --headless --quiet --out "$OUT/$name" "$@" >/dev/null
  local sum
  sum=$(cat "$OUT/$name/particles.csv" "$OUT/$name/timeseries.csv" | md5sum | cut -d' ' -f1)
  echo "$name $sum"
}
run box-settle presets/box-settle.toml
run bowl-small presets/bowl-small.toml --duration 0.1
# the box and its fill region 1.25 m tall, so that 12000 spheres fit as a lattice
BIG=(presets/box-settle.toml --set fill.count=12000 --set "fill.region.max=[0.06,0.06,1.25]" --set "walls[0].max=[0.06,0.06,1.25]" --duration 0.02)
two=$(run box-12000-2threads "${BIG[@]}" --threads 2)
one=$(run box-12000-1thread "${BIG[@]}" --threads 1)
echo "$two"
echo "$one"
if [ "${two##* }" != "${one##* }" ]; then
  echo "the 12000-sphere box differs between 1 and 2 threads: results depend on the thread count" >&2
  exit 1
fi
