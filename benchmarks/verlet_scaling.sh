#!/usr/bin/env bash
# Issue 10 §4: Verlet cost and peak memory against N. The settled N = 800 beds of data/beds/ are tiled
# periodically (tile_bed: 2D ×10, ×100 → 8,000, 80,000; 3D ×3², ×10² → 7,200, 80,000 — the 3D box stays square),
# then bench_verlet runs each (dt = t_c/50, the beds' own physics) with about 1.6e7 grain-steps per repeat,
# 3 repeats (median), under `ulimit -v` (16 GB) and /usr/bin/time for the peak RSS; and callgrind counts the
# instructions per grain-step (verlet_instructions.sh: the difference of two step counts, ~1e7 grain-steps apart).
# Prints a markdown table. Usage: benchmarks/verlet_scaling.sh [build] [outdir]   (outdir default runs/scale)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-runs/scale}
mkdir -p "$out"
tile=$build/benchmarks/tile_bed
bench=$build/benchmarks/bench_verlet
for spec in "2 10" "2 100" "3 3" "3 10"; do
  set -- $spec
  bed="$out/bed${1}d_x$2.h5"
  [ -f "$bed" ] || "$tile" "data/beds/settled_${1}d.h5" "$bed" "$2" >&2
done
echo "| bed | N | slots | ns per grain-step (median of 3) | instructions per grain-step | peak RSS (MB) | bytes per grain |"
echo "|---|---|---|---|---|---|---|"
for spec in "2d settled_2d data/beds/settled_2d.h5" "2d x10 $out/bed2d_x10.h5" "2d x100 $out/bed2d_x100.h5" \
            "3d settled_3d data/beds/settled_3d.h5" "3d x3 $out/bed3d_x3.h5" "3d x10 $out/bed3d_x10.h5"; do
  set -- $spec
  bed=$3
  n=$("$bench" "$bed" --repeats 1 --steps 1 | awk '/mobile grains/ { for (i = 1; i <= NF; ++i) if ($i == "mobile") print $(i - 1) }')
  steps=$(( 16000000 / n )); [ "$steps" -lt 100 ] && steps=100
  log="$out/verlet_$(basename "$bed" .h5).txt"
  ( ulimit -v $((16 * 1024 * 1024)); /usr/bin/time -f "peak_rss_kb %M" "$bench" "$bed" --repeats 3 --steps "$steps" ) > "$log" 2>&1
  ns=$(awk '/^ns per grain-step/ { for (i = 1; i <= NF; ++i) if ($i == "median") print $(i + 1) }' "$log")
  slots=$(awk '/slots/ { for (i = 1; i <= NF; ++i) if ($i ~ /^slots,?$/) { print $(i - 1); exit } }' "$log")
  rss=$(awk '/peak_rss_kb/ { print $2 }' "$log")
  c1=$(( 2000000 / n )); [ "$c1" -lt 20 ] && c1=20
  instr=$(benchmarks/verlet_instructions.sh "$bench" "$bed" "$c1" $(( 6 * c1 )) | awk '{ print $1 }')
  awk -v b="$1 $2" -v n="$n" -v s="$slots" -v ns="$ns" -v i="$instr" -v r="$rss" 'BEGIN {
    printf "| %s | %d | %s | %s | %s | %.0f | %.0f |\n", b, n, s, ns, i, r / 1024, r * 1024 / n }'
done
