#!/usr/bin/env bash
# Issue 10 §2: instruction counts (valgrind callgrind, stable on a shared machine) of the implicit step loop,
# broken down by what it spends them on. Collects inside ArkodeIntegrator::advance_past only (no file reading,
# no model set-up). The library's vector and matrix operations (N_V*_Serial, SUNMat*_Sparse) appear in runs of a
# build before the compiled ones (integrators/serial_vector_ops.cpp, sparse_matrix_ops.cpp), which appear as
# sundials::(anonymous namespace)::... after.
# Usage: benchmarks/profile_implicit.sh BUILD BED SOLVER SPAN [extra demark --set arguments...]
set -euo pipefail
build=$1 bed=$2 solver=$3 span=$4; shift 4
demark=$build/src/app/demark
tmp=$(mktemp -d)
t0=$("$demark" inspect "$bed" | awk '$1 == "time" { print $2 }')
t_end=$(python3 -c "print($t0 + $span)")
valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" --toggle-collect='*ArkodeIntegrator::advance_past*' \
  "$demark" run --quiet --set "bed.source=\"$bed\"" --set integrator.method=imex --set integrator.rtol=1e-4 \
  --set integrator.linear_solver="$solver" --set run.t_end="$t_end" --set run.stop_at_rest=false \
  --set run.check_interval=100 --set run.checkpoint_interval=0 --set "run.output=\"$tmp/out.h5\"" "$@" \
  > "$tmp/out.txt" 2> "$tmp/vg.log"
steps=$(awk '$1 == "steps" { print $2 }' "$tmp/out.txt")
callgrind_annotate --inclusive=yes --threshold=100 "$tmp/cg.out" 2> /dev/null > "$tmp/incl.txt"
[ -n "${KEEP:-}" ] && cp "$tmp/cg.out" "$KEEP"
total=$(awk '/PROGRAM TOTALS/ { gsub(",", "", $1); print $1 }' "$tmp/incl.txt")
echo "$(basename "$bed") $solver span $span: $steps steps, $total instructions in advance_past ($(python3 -c "print(f'{$total/max(1,$steps):.4g}')") per step)"
# inclusive instruction counts of the parts (a function's count includes its callees)
for f in 'ArkodeIntegrator::rhs_explicit' 'ArkodeIntegrator::rhs_implicit' 'ArkodeIntegrator::jac_fn' 'SUNMatCopy_Sparse' \
  'SUNMatScaleAddI_Sparse' 'arkLsSetup' 'arkLsSolve' 'SUNLinSolSetup_KLU' 'klu_l_analyze' 'klu_l_factor' 'klu_l_refactor' 'klu_l_rcond' \
  'klu_l_condest' 'SUNLinSolSolve_KLU' 'ReducedKlu::setup' 'ReducedKlu::solve' 'klu_l_solve' \
  'SchurGmres::setup' 'SchurGmres::solve' 'SchurGmres::atimes' 'SchurGmres::psolve' \
  'delete_separated_history' 'DemSystem<2>::rebuild' 'DemSystem<3>::rebuild' 'N_VLinearCombination_Serial' \
  'N_VWrmsNorm_Serial' 'N_VLinearSum_Serial' 'SUNMatZero_Sparse' 'arkStep_TakeStep_Z' \
  'sundials::(anonymous namespace)::linear_combination' 'sundials::(anonymous namespace)::wrms_norm' \
  'sundials::(anonymous namespace)::linear_sum' 'sundials::(anonymous namespace)::copy' \
  'sundials::(anonymous namespace)::zero' 'sundials::(anonymous namespace)::scale_add_identity'; do
  c=$(grep -F "$f" "$tmp/incl.txt" | grep -v "'" | head -n 1 | awk '{ gsub(",", "", $1); print $1 }' || true)
  [ -n "$c" ] && printf "  %-36s %14s  %5.1f %%\n" "$f" "$c" "$(python3 -c "print(100*$c/$total)")"
done
rm -rf "$tmp"
