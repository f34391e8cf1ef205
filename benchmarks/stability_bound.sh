#!/usr/bin/env bash
# integrator.stability_bound on and off (integrators/stability_bound.hpp), with fixed caps integrator.h_max beside
# them, on three windows of the workflow: P7 on the 3D control bed at Θ/Θ_c = 0.8 over 5e3 time units and on the
# 2D one to rest (auto's rule 2 by hand: MRI with the fast table of each dimension), and the 3D settle after P1 to
# t ≈ 5e4 (rule 4 by hand: ERK DEMARK_DAMPED_5_2_3 at rtol 1e-2). The runs alternate within each round, one at a
# time. Run it on a quiet machine.
#   bash benchmarks/stability_bound.sh BUILD OUT THETA_C FLOW_3D.h5 FLOW_2D.h5 VIBRATED_3D.h5
# Environment: ROUNDS (default 1), CAPS (the fixed caps of the 3D flow window, default "0.786").
# Appends to OUT/stability_bound.csv: case, setting, round, wall s, fast (or ERK) steps, attempted steps, error-test
# failures, rhs evaluations (fast for mri), the bound's Jacobian-vector products, ⟨u_g⟩ (flow) and the time units run.
set -euo pipefail
build=$1 out=$2 theta_c=$3 flow3d=$4 flow2d=$5 vibrated3d=$6
demark="$build/src/app/demark"
mkdir -p "$out"
source "$(dirname "$0")/auto_settings.sh"
rule2+=(--set integrator.slow_step=20.0)
csv="$out/stability_bound.csv"
[ -f "$csv" ] || echo "case,setting,round,wall_s,steps,attempted_steps,error_test_failures,rhs_evals,jtimes,u_g_mean,duration" > "$csv"
record() {  # the last /protocol record: the fast stepper's counters for mri (stats.mri_* after a hand-over)
  /usr/bin/python3 - "$1" <<'PY'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    g = f["protocol"]
    a = g[sorted(g.keys())[-1]].attrs
    def s(*names):
        for n in names:
            if "stats." + n in a:
                return float(a["stats." + n])
        return 0.0
    fast = "stats.fast_steps" in a or "stats.mri_fast_steps" in a
    p = ("fast_", "mri_fast_") if fast else ("", "")
    steps = s(p[0] + "steps", p[1] + "steps")
    attempted = s(p[0] + "attempted_steps", p[1] + "attempted_steps")
    fails = s("mri_error_test_failures", "error_test_failures")
    evals = s("rhs_evals_fast", "mri_rhs_evals_fast") if fast else s("rhs_evals_explicit")
    jv = s("stability_jtimes_evals", "mri_stability_jtimes_evals")
    print(f'{float(a["wall_s"]):.3f},{steps:.0f},{attempted:.0f},{fails:.0f},{evals:.0f},{jv:.0f},'
          f'{float(a.get("u_g_mean", 0)):.6g},{float(a["t_end"]) - float(a["t_start"]):.6g}')
PY
}
one() {  # case setting phase input args...
  local case=$1 setting=$2 phase=$3 input=$4
  shift 4
  local f="$out/$case.$setting.$round.h5"
  rm -f "$f" "${f%.h5}".*
  "$demark" phase "$phase" "$input" "$f" --quiet "$@" > /dev/null
  echo "$case,$setting,$round,$(record "$f")" | tee -a "$csv"
}
flow=(--set protocol.theta_c="$theta_c" --set protocol.theta_ratio=0.8)
for round in $(seq 1 "${ROUNDS:-1}"); do
  for setting in none bound ${CAPS:-0.786}; do
    case $setting in
      none) extra=() ;;
      bound) extra=(--set integrator.stability_bound=true) ;;
      *) extra=(--set integrator.h_max="$setting") ;;
    esac
    one flow3d_0.8_5e3 "$setting" flow "$flow3d" "${rule2[@]}" --set 'integrator.table="DEMARK_DAMPED_5_2_3"' \
      "${flow[@]}" --set protocol.window=5e3 "${extra[@]}"
  done
  for setting in none bound; do
    extra=(); [ "$setting" = bound ] && extra=(--set integrator.stability_bound=true)
    one flow2d_0.8_rest "$setting" flow "$flow2d" "${rule2[@]}" --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' \
      "${flow[@]}" --set protocol.window=1e5 "${extra[@]}"
    one settle3d_5e4 "$setting" settle "$vibrated3d" "${rule4[@]}" --set protocol.rest_cap=5e4 "${extra[@]}"
  done
done
