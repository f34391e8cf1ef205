#!/usr/bin/env bash
# What the order in which grains are stored costs the Verlet pass at N = 80,000 (RESULTS.md "Verlet cost against
# N"): the tiled beds of verlet_scaling.sh (each 800-grain tile in its settled bed's order, the tiles in a row)
# against the same beds in Morton order and shuffled (build/benchmarks/reorder_bed), bench_verlet as in
# verlet_scaling.sh (3 repeats, median), the three orders alternated in each of ROUNDS rounds (default 3).
# Writes OUT/grain_order.csv: dim, order, N, ns per grain-step (the median of the rounds' medians).
#   benchmarks/grain_order.sh [build] [outdir]   (outdir default runs/scale: tile_bed's beds are reused there)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-runs/scale}
mkdir -p "$out"
bench=$build/benchmarks/bench_verlet
for spec in "2 100" "3 10"; do
  set -- $spec
  tiled="$out/bed${1}d_x$2.h5"
  [ -f "$tiled" ] || "$build/benchmarks/tile_bed" "data/beds/settled_${1}d.h5" "$tiled" "$2" >&2
  for order in morton shuffle; do
    [ -f "$out/bed${1}d_x$2_$order.h5" ] || "$build/benchmarks/reorder_bed" "$tiled" "$out/bed${1}d_x$2_$order.h5" "$order" >&2
  done
done
raw="$out/grain_order_runs.txt"
: > "$raw"
for round in $(seq 1 "${ROUNDS:-3}"); do
  for spec in "2 100" "3 10"; do
    set -- $spec
    for order in tiled morton shuffle; do
      bed="$out/bed${1}d_x$2.h5"; [ $order = tiled ] || bed="$out/bed${1}d_x$2_$order.h5"
      ns=$("$bench" "$bed" --repeats 3 --steps 200 | awk '/^ns per grain-step/ { for (i = 1; i <= NF; ++i) if ($i == "median") print $(i + 1) }')
      echo "$1 $order $ns" | tee -a "$raw" >&2
    done
  done
done
{
  echo "# benchmarks/grain_order.sh $build $out: bench_verlet --repeats 3 --steps 200 on the 80,000-grain tiled beds in three grain orders, alternated, the median of ${ROUNDS:-3} rounds"
  echo "dim,order,N,ns_per_grain_step"
  /usr/bin/python3 - "$raw" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for dim in ("2", "3"):
    for order in ("tiled", "morton", "shuffle"):
        xs = [float(r[2]) for r in rows if r[0] == dim and r[1] == order]
        print(f"{dim},{order},80000,{statistics.median(xs):.1f}")
PY
} > "$out/grain_order.csv"
cat "$out/grain_order.csv"
