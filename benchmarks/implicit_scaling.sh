#!/usr/bin/env bash
# Issue 10 §2, §4: cost of an implicit step against N: full KLU ("klu"), the reduced direct solve ("klu_reduced"),
# the reduced iterative solve ("gmres_reduced").
# IMEX ARK436L2SA, rtol 1e-4, from settled beds, for SPAN time units (environment; default 200).
# Prints one line per run: dim, N, solver, steps, Newton iterations, Newton matrices
# (lin_setups), KLU analyses (klu_reduced), nnz(L+U) max, GMRES iterations (gmres_reduced), CPU and wall seconds
# of the whole process (/usr/bin/time: reading the bed and building the model included), peak RSS (MB) and
# step_ms = the integrator's own wall_time_s per step (the step loop only; wall time on a shared machine, so
# compare it with the CPU column). Each run is under `ulimit -v` $MEM_KB (default 16 GB) and `timeout` $LIMIT.
# Usage: benchmarks/implicit_scaling.sh [build] BED...   (beds: e.g. tile_bed output, settled piles)
set -euo pipefail
cd "$(dirname "$0")/.."
build=$1; shift
demark=$build/src/app/demark
SPAN=${SPAN:-200}
SOLVERS=${SOLVERS:-"klu klu_reduced gmres_reduced"}
tmp=$(mktemp -d)
printf "%-22s %3s %6s %-13s %6s %7s %7s %9s %11s %9s %9s %9s %8s %11s\n" bed dim N solver steps newton setups analyses lu_nnz_max gmres_its cpu_s wall_s rss_MB step_ms
for bed in "$@"; do
  info=$("$demark" inspect "$bed")
  t0=$(awk '$1 == "time" { print $2 }' <<< "$info")
  dim=$(awk '$1 == "dimension" { print $2 }' <<< "$info")
  n=$(awk '$1 == "grains" { print $2 }' <<< "$info")
  for solver in $SOLVERS; do
    span=$SPAN
    t_end=$(python3 -c "print($t0 + $span)")
    ( ulimit -v "${MEM_KB:-16777216}"; exec /usr/bin/time -f "%U %S %e %M" -o "$tmp/time" timeout "${LIMIT:-1800}" "$demark" run --quiet \
      --set "bed.source=\"$bed\"" --set integrator.method=imex --set integrator.rtol=1e-4 \
      --set integrator.linear_solver=$solver --set run.t_end=$t_end --set run.stop_at_rest=false \
      --set run.check_interval=100 --set run.checkpoint_interval=0 --set "run.output=\"$tmp/out.h5\"" \
      > "$tmp/out.txt" 2>&1 ) || { echo "$bed $solver: failed, out of memory or timed out: $(tail -n 2 "$tmp/out.txt" | tr '\n' ' ')"; continue; }
    get() { awk -v k="$1" '$1 == k { print $2 }' "$tmp/out.txt"; }
    read -r u s e m < "$tmp/time"
    steps=$(get steps)
    its=$(get lin_iters); [ "$solver" = gmres_reduced ] || its=""
    printf "%-22s %3s %6s %-13s %6s %7s %7s %9s %11s %9s %9.2f %9.2f %8.0f %11.2f\n" "$(basename "$bed")" "$dim" "$n" "$solver" \
      "$steps" "$(get newton_iters)" "$(get lin_setups)" "$(get klu_analyses)" "$(get lu_nnz_max)" "$its" \
      "$(python3 -c "print($u+$s)")" "$e" "$(python3 -c "print($m/1024)")" "$(python3 -c "print(1e3*$(get wall_time_s)/max(1,$steps))")"
  done
done
rm -rf "$tmp"
