#!/usr/bin/env bash
# Issue 3 comparison: settle the default 2D 800-grain bed (P0 lattice, ν = 0.1, μ = 1) to S(1e-10) with
# Verlet (t_c/50), ERK and IMEX/DIRK settings, in one run of this script, and print each run's statistics.
# Usage: benchmarks/settle_compare.sh [build] [outdir]   (outdir default runs/settle_compare)
set -euo pipefail
cd "$(dirname "$0")/.."
demark=${1:-build}/src/app/demark
out=${2:-runs/settle_compare}
mkdir -p "$out"
run() {  # name, then --set arguments
  local name=$1; shift
  timeout 900 "$demark" run --quiet --set "run.output=\"$out/$name.h5\"" "$@" > "$out/$name.txt" 2>&1 \
    || echo "$name: FAILED or over 900 s (see $out/$name.txt)"
  echo "== $name"; grep -E "^t = |steps |attempted|rhs_evals|jac_evals|newton_iters|lin_iters|resizes|rebuilds|error_test|wall_time" "$out/$name.txt" || true
}
run verlet
run erk_dp5_1e-6   --set integrator.method=erk --set integrator.table=ARKODE_DORMAND_PRINCE_7_4_5 --set integrator.rtol=1e-6
run erk_bs3_1e-4   --set integrator.method=erk --set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-4
run imex_ark436_1e-4 --set integrator.method=imex --set integrator.rtol=1e-4
run imex_ark436_1e-4_tangential_explicit --set integrator.method=imex --set integrator.rtol=1e-4 \
  --set 'integrator.implicit_terms=["kinematics","normal_spring","normal_dashpot","drag_linear"]'
run dirk_ark436_1e-4 --set integrator.method=dirk --set integrator.rtol=1e-4
