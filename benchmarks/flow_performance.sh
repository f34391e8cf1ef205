#!/usr/bin/env bash
# The workflow's flow response (P7, `demark phase flow`) on control beds (P0–P4: basal layer fixed, surface found) at
# Θ/Θ_c = RATIOS, over T_w = SPAN time units, by each method in turn: methods alternated within each round, one run
# at a time. Appends one row per run to OUT/flow_performance.csv: bed, Θ/Θ_c, span, method, round, wall s, steps,
# rhs evaluations (slow and fast for mri), f_p, ⟨u_g⟩, the contacts at the end, the outcome (`capped`: T_w reached;
# `rest`: S(1e-10) first) and the time units run. Run it on a quiet machine.
#   bash benchmarks/flow_performance.sh BUILD OUT THETA_C BED.h5... 
# Environment: RATIOS (default "0.5 0.8 1.0"), SPAN (default 1e5), METHODS (default "verlet erk mri auto"; also
# "mri_freeze", "mri_damped" and "mri_bounded"), ROUNDS (default 1), FAST_TABLE (mri_freeze's fast ERK table).
set -euo pipefail
build=$1 out=$2 theta_c=$3
shift 3
demark="$build/src/app/demark"
mkdir -p "$out"
# every method without a hand-over (the beds' configs may carry one from their settle)
none=(--set 'integrator.handover_method="none"' --set 'integrator.handover_table=""' --set integrator.handover_rtol=0.0)
verlet=(--set 'integrator.method="verlet"' "${none[@]}")
erk=(--set 'integrator.method="erk"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' --set integrator.rtol=1e-3
     "${none[@]}")
mri=(--set 'integrator.method="mri"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' --set integrator.rtol=1e-3
     --set integrator.slow_step=20.0 "${none[@]}")
auto=(--set 'integrator.method="auto"' --set 'integrator.table=""' --set integrator.rtol=1e-6 "${none[@]}")
# auto's rule 2 by hand at the slow step 20, with the fast table FAST_TABLE (default BS3, auto's in 2D)
source "$(dirname "$0")/auto_settings.sh"
mri_freeze=("${rule2[@]}" --set integrator.slow_step=20.0
            --set "integrator.table=\"${FAST_TABLE:-ARKODE_BOGACKI_SHAMPINE_4_2_3}\"")
# the same with auto's 3D fast table DEMARK_DAMPED_5_2_3 but without the stability bound auto adds in 3D, and
# with both but the slow step 20 (auto's is 40 in 3D)
mri_damped=("${rule2[@]}" --set integrator.slow_step=20.0 --set 'integrator.table="DEMARK_DAMPED_5_2_3"')
mri_bounded=("${mri_damped[@]}" --set integrator.stability_bound=true)
csv="$out/flow_performance.csv"
header="bed,theta_ratio,span,method,round,wall_s,steps,rhs_evals,fast_rhs_evals,f_p,u_g_mean,contacts,outcome,duration"
[ -f "$csv" ] || echo "$header" > "$csv"
record() {  # the flow record of a state file and its stored contacts
  /usr/bin/python3 - "$1" <<'PY'
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    g = f["protocol"]
    a = g[sorted(g.keys())[-1]].attrs
    s = lambda k: float(a.get("stats." + k, 0) or 0)
    contacts = f["contacts/first"].shape[0] if "contacts/first" in f else 0  # (stored ζ: the contacts)
    evals = s("rhs_evals_explicit") + s("rhs_evals_implicit") + s("rhs_evals_slow")
    print(f'{float(a["wall_s"]):.3f},{s("steps"):.0f},{evals:.0f},{s("rhs_evals_fast"):.0f},'
          f'{float(a["f_p"]):.6g},{float(a["u_g_mean"]):.6g},{contacts},{a["outcome"]},'
          f'{float(a["t_end"]) - float(a["t_start"]):.6g}')
PY
}
for round in $(seq 1 "${ROUNDS:-1}"); do
  for ratio in ${RATIOS:-0.5 0.8 1.0}; do
    for bed in "$@"; do
      for method in ${METHODS:-verlet erk mri auto}; do
        declare -n m=$method
        f="$out/$(basename "$(dirname "$bed")").$(basename "$bed" .h5).$ratio.$method.$round.h5"
        rm -f "$f" "${f%.h5}".*
        "$demark" phase flow "$bed" "$f" --quiet "${m[@]}" --set protocol.theta_c="$theta_c" \
          --set protocol.theta_ratio="$ratio" --set protocol.window="${SPAN:-1e5}" > /dev/null
        echo "$bed,$ratio,${SPAN:-1e5},$method,$round,$(record "$f")" | tee -a "$csv"
      done
    done
  done
done
