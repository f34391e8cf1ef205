#!/usr/bin/env bash
# Issue 10 §2: cost of an implicit step against N, full KLU ("klu") vs the reduced solve ("klu_reduced").
# IMEX ARK436L2SA, rtol 1e-4, from settled beds, for SPAN time units (environment; default 200).
# Prints one line per run: dim, N, solver, steps, Newton iterations, Newton matrices
# (lin_setups), KLU analyses (klu_reduced), nnz(L+U) max, CPU and wall seconds of the whole process (/usr/bin/time:
# reading the bed and building the model included) and step_ms = the integrator's own wall_time_s per step (the
# step loop only; wall time on a shared machine, so compare it with the CPU column).
# Usage: benchmarks/implicit_scaling.sh [build] BED...   (beds: e.g. tile_bed output, settled piles)
set -euo pipefail
cd "$(dirname "$0")/.."
build=$1; shift
demark=$build/src/app/demark
SPAN=${SPAN:-200}
SOLVERS=${SOLVERS:-"klu klu_reduced"}
tmp=$(mktemp -d)
printf "%-22s %3s %6s %-12s %6s %7s %7s %9s %10s %9s %9s %11s\n" bed dim N solver steps newton setups analyses lu_nnz_max cpu_s wall_s step_ms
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
    printf "%-22s %3s %6s %-12s %6s %7s %7s %9s %10s %9.2f %9.2f %11.2f\n" "$(basename "$bed")" "$dim" "$n" "$solver" \
      "$steps" "$(get newton_iters)" "$(get lin_setups)" "$(get klu_analyses)" "$(get lu_nnz_max)" \
      "$(python3 -c "print($u+$s)")" "$e" "$(python3 -c "print(1e3*$(get wall_time_s)/max(1,$steps))")"
  done
done
rm -rf "$tmp"
