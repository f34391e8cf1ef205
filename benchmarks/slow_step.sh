#!/usr/bin/env bash
# The multirate slow step H (integrator.slow_step) of auto's rule 2, by hand: P7 on the 3D control bed at Θ/Θ_c =
# 0.5, 0.8, 1.0 over 5e3 time units (fast DEMARK_DAMPED_5_2_3 under the stability bound) and on the 2D one at 0.8 to
# rest (fast BS3(2)), each at H = STEPS, the steps alternated within each round, one run at a time. Run it on a
# quiet machine.
#   bash benchmarks/slow_step.sh BUILD OUT THETA_C FLOW_3D.h5 FLOW_2D.h5
# Environment: STEPS (default "20 40 80"), ROUNDS (default 1).
# Appends to OUT/slow_step.csv: case, Θ/Θ_c, H, round, wall s, slow and fast evaluations, ⟨u_g⟩, f_p, the outcome
# and the time units run.
set -euo pipefail
build=$1 out=$2 theta_c=$3 flow3d=$4 flow2d=$5
demark="$build/src/app/demark"
mkdir -p "$out"
source "$(dirname "$0")/auto_settings.sh"
fast3d=(--set 'integrator.table="DEMARK_DAMPED_5_2_3"' --set integrator.stability_bound=true)
fast2d=(--set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"')
csv="$out/slow_step.csv"
[ -f "$csv" ] || echo "case,theta_ratio,slow_step,round,wall_s,slow_evals,fast_evals,u_g_mean,f_p,outcome,duration" > "$csv"
record() {  # the last /protocol record (the MRI counters are stats.mri_* after a hand-over)
  /usr/bin/python3 - "$1" <<'PY'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    g = f["protocol"]
    a = g[sorted(g.keys())[-1]].attrs
    s = lambda k: float(a.get("stats." + k, a.get("stats.mri_" + k, 0)) or 0)
    print(f'{float(a["wall_s"]):.3f},{s("rhs_evals_slow"):.0f},{s("rhs_evals_fast"):.0f},{float(a["u_g_mean"]):.6g},'
          f'{float(a["f_p"]):.6g},{a["outcome"]},{float(a["t_end"]) - float(a["t_start"]):.6g}')
PY
}
one() {  # case ratio H bed window fast-args...
  local case=$1 ratio=$2 h=$3 bed=$4 window=$5
  shift 5
  local f="$out/$case.$ratio.$h.$round.h5"
  rm -f "$f" "${f%.h5}".*
  "$demark" phase flow "$bed" "$f" --quiet "${rule2[@]}" "$@" --set integrator.slow_step="$h.0" \
    --set protocol.theta_c="$theta_c" --set protocol.theta_ratio="$ratio" --set protocol.window="$window" > /dev/null
  echo "$case,$ratio,$h,$round,$(record "$f")" | tee -a "$csv"
}
for round in $(seq 1 "${ROUNDS:-1}"); do
  for ratio in 0.5 0.8 1.0; do
    for h in ${STEPS:-20 40 80}; do one 3d "$ratio" "$h" "$flow3d" 5e3 "${fast3d[@]}"; done
  done
  for h in ${STEPS:-20 40 80}; do one 2d 0.8 "$h" "$flow2d" 1e5 "${fast2d[@]}"; done
done
