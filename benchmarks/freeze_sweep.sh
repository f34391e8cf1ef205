#!/usr/bin/env bash
# What freezing quiet grains (integrator.freeze_speed = v_q, MODEL.md §11) costs and changes, against v_q, on three
# workflow runs: P7 on a control bed at Θ/Θ_c = RATIO and one P5 run at Θ = 0.3 (MRI → IMEX, as auto's rule 2), and
# the settle after P1 (ERK → IMEX, as auto's rule 3), each to S(1e-10); v_q = 0 is the same method without
# freezing. One run at a time; run it on a quiet machine.
#   bash benchmarks/freeze_sweep.sh BUILD OUT VIBRATED.h5 CONTROL.h5 THETA_C
# Environment: SPEEDS (default "0 1e-8 1e-7 1e-6 1e-5"), RATIO (default 0.8), SCENES (default "flow theta settle").
# Appends to OUT/freeze_sweep.csv: scene, v_q, wall s, steps, outcome, time units run, the time units from the start
# to the hand-over, f_p and ⟨u_g⟩ (flow, theta; else empty), bed height, packing fraction and grain-grain contacts
# at the end (`demark inspect`).
set -euo pipefail
build=$1 out=$2 vibrated=$3 control=$4 theta_c=$5
demark="$build/src/app/demark"
mkdir -p "$out"
source "$(dirname "$0")/auto_settings.sh"
imex=("${imex_handover[@]}")
flow=(--set 'integrator.method="mri"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' --set integrator.rtol=1e-3
      --set integrator.slow_step=20.0 "${imex[@]}" --set protocol.theta_c="$theta_c"
      --set protocol.theta_ratio="${RATIO:-0.8}" --set protocol.window=1e5)
theta=(--set 'integrator.method="mri"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' --set integrator.rtol=1e-3
       --set integrator.slow_step=20.0 "${imex[@]}" --set protocol.theta_min=0.3 --set protocol.theta_max=0.3
       --set protocol.theta_refine=0.0 --set protocol.flow_duration=2e5)
settle=(--set 'integrator.method="erk"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"' --set integrator.rtol=1e-3
        "${imex[@]}" --set protocol.rest_cap=1e7)
csv="$out/freeze_sweep.csv"
[ -f "$csv" ] || echo "scene,freeze_speed,wall_s,steps,outcome,duration,handover_after,f_p,u_g_mean,bed_height,packing,contacts" > "$csv"
record() {  # the last /protocol record and the end state of a state file
  /usr/bin/python3 - "$1" "$("$demark" inspect "$1")" <<'PY'
import re, sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    g = f["protocol"]
    a = g[sorted(g.keys())[-1]].attrs
    state = [re.search(k + r" +([0-9.]+)", sys.argv[2]).group(1) for k in ("bed height", "packing fraction", "contacts")]
    steps = float(a.get("stats.steps", 0)) + float(a.get("stats.erk_steps", 0)) + float(a.get("stats.mri_steps", 0))
    flow = f'{float(a["f_p"]):.6g},{float(a["u_g_mean"]):.6g}' if "u_g_mean" in a else ","
    handover = float(a.get("stats.handover_time", "nan")) - float(a["t_start"])
    print(f'{float(a["wall_s"]):.3f},{steps:.0f},{a["outcome"]},{float(a["t_end"]) - float(a["t_start"]):.9g},'
          f'{handover:.9g},{flow},{state[0]},{state[1]},{state[2]}')
PY
}
for scene in ${SCENES:-flow theta settle}; do
  for vq in ${SPEEDS:-0 1e-8 1e-7 1e-6 1e-5}; do
    f="$out/$scene.$vq.h5"
    rm -rf "$f" "${f%.h5}".*
    if [ "$scene" = flow ]; then
      "$demark" phase flow "$control" "$f" --quiet "${flow[@]}" --set integrator.freeze_speed="$vq" > /dev/null
    elif [ "$scene" = theta ]; then  # (the Θ run's own state file is in the phase's .runs directory)
      "$demark" phase theta-c "$control" "$f" --quiet "${theta[@]}" --set integrator.freeze_speed="$vq" > /dev/null
      f="${f%.h5}.runs/theta_0.3000.h5"
    else
      "$demark" phase settle "$vibrated" "$f" --quiet "${settle[@]}" --set integrator.freeze_speed="$vq" > /dev/null
    fi
    echo "$scene,$vq,$(record "$f")" | tee -a "$csv"
  done
done
