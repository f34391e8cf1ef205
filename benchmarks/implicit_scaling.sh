#!/usr/bin/env bash
# Issue 10 §2: cost of an implicit step against N, full KLU ("klu") vs the reduced solve ("klu_reduced").
# IMEX ARK436L2SA, rtol 1e-4, from settled beds, for SPAN time units (or SPAN_BIG for the tiled beds and the full
# KLU in 3D at N = 800). Prints one line per run: dim, N, solver, steps, Newton iterations, Newton matrices
# (lin_setups), nnz(L+U) max, CPU seconds (user + sys, /usr/bin/time; less sensitive to a loaded machine than the
# wall time, which is printed too) and CPU ms per step.
# Usage: benchmarks/implicit_scaling.sh [build] BED...   (beds: e.g. tile_bed output, settled piles)
set -euo pipefail
cd "$(dirname "$0")/.."
build=$1; shift
demark=$build/src/app/demark
SPAN=${SPAN:-200}
SOLVERS=${SOLVERS:-"klu klu_reduced"}
tmp=$(mktemp -d)
printf "%-40s %3s %6s %-12s %6s %7s %7s %10s %9s %9s %9s\n" bed dim N solver steps newton setups lu_nnz_max cpu_s wall_s cpu_ms/step
for bed in "$@"; do
  info=$("$demark" inspect "$bed")
  t0=$(awk '$1 == "time" { print $2 }' <<< "$info")
  dim=$(awk '$1 == "dimension" { print $2 }' <<< "$info")
  n=$(awk '$1 == "grains" { print $2 }' <<< "$info")
  for solver in $SOLVERS; do
    span=$SPAN
    t_end=$(python3 -c "print($t0 + $span)")
    /usr/bin/time -f "%U %S %e" -o "$tmp/time" timeout "${LIMIT:-1800}" "$demark" run --quiet \
      --set "bed.source=\"$bed\"" --set integrator.method=imex --set integrator.rtol=1e-4 \
      --set integrator.linear_solver=$solver --set run.t_end=$t_end --set run.stop_at_rest=false \
      --set run.check_interval=100 --set run.checkpoint_interval=0 --set "run.output=\"$tmp/out.h5\"" \
      > "$tmp/out.txt" 2>&1 || { echo "$bed $solver: failed or timed out"; continue; }
    get() { awk -v k="$1" '$1 == k { print $2 }' "$tmp/out.txt"; }
    read -r u s e < "$tmp/time"
    steps=$(get steps)
    printf "%-40s %3s %6s %-12s %6s %7s %7s %10s %9.2f %9.2f %9.1f\n" "$(basename "$bed")" "$dim" "$n" "$solver" "$steps" \
      "$(get newton_iters)" "$(get lin_setups)" "$(get lu_nnz_max)" "$(python3 -c "print($u+$s)")" "$e" \
      "$(python3 -c "print(1e3*($u+$s)/max(1,$steps))")"
  done
done
rm -rf "$tmp"
