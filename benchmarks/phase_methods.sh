#!/usr/bin/env bash
# Wall time of single phases of the workflow (MODEL.md §8) with velocity Verlet and with ERK BS3 (rtol 1e-3)
# handing over to IMEX ARK548L2SAb (rtol 1e-5, klu_reduced, lsetup_frequency 20) once |v|max < 1e-5, the methods
# alternated in each repeat, one run at a time. Run it on a quiet machine.
#   bash benchmarks/phase_methods.sh BUILD_DIR OUT_DIR VIBRATED.h5 CONTROL.h5 [REPEATS]
# PHASES (default "settle theta flow") and METHODS (default "verlet erk_imex"; also "erk_imex_freeze", "auto") choose a part; REST_CAP
# (default 1e7) caps the settle; rows are appended to an existing CSV.
# VIBRATED.h5: a bed after P1 (the settle starts from it); CONTROL.h5: a control bed with its surface (P3, P4).
# Writes OUT_DIR/phase_methods.csv: phase, method, repeat, wall_s (the phase's own), outcome, duration reached, and
# the end state: bed height (E32), packing fraction and grain-grain contacts (`demark inspect`).
set -euo pipefail
build=$1 out=$2 vibrated=$3 control=$4 repeats=${5:-1}
demark="$build/src/app/demark"
mkdir -p "$out"
verlet=(--set 'integrator.method="verlet"' --set 'integrator.handover_method="none"' --set 'integrator.handover_table=""'
        --set integrator.handover_rtol=0.0)
source "$(dirname "$0")/auto_settings.sh"
erk_imex=(--set 'integrator.method="erk"' --set 'integrator.table="ARKODE_BOGACKI_SHAMPINE_4_2_3"'
          --set integrator.rtol=1e-3 "${imex_handover[@]}")
# the same, freezing quiet grains at 1e-6 (as auto's rule 3 in 2D)
erk_imex_freeze=("${erk_imex[@]}" --set integrator.freeze_speed=1e-6)
# integrator.method = "auto" (the keys it chooses reset to their defaults: a bed's /config may carry a method's)
auto=(--set 'integrator.method="auto"' --set 'integrator.table=""' --set integrator.rtol=1e-6
      --set 'integrator.handover_method="none"' --set 'integrator.handover_table=""' --set integrator.handover_rtol=0.0)
# one Θ of P5 (Θ = 0.3, T_d = 2e5, stopping at rest), and P7 (Θ = 0.8 · 0.54, T_w = 1e4)
theta=(--set protocol.theta_min=0.3 --set protocol.theta_max=0.3 --set protocol.theta_refine=0.0
       --set protocol.flow_duration=2e5)
flow=(--set protocol.theta_c=0.54 --set protocol.window=1e4)
csv="$out/phase_methods.csv"
[ -f "$csv" ] || echo "phase,method,repeat,wall_s,outcome,duration,bed_height,packing,contacts" > "$csv"
phases=${PHASES:-settle theta flow}
record() {  # the last /protocol record of a state file: wall_s, outcome, t_end - t_start; its end state
  /usr/bin/python3 - "$1" "$("$demark" inspect "$1")" <<'PY'
import re, sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    g = f["protocol"]
    last = g[sorted(g.keys())[-1]].attrs
    state = [re.search(k + r" +([0-9.]+)", sys.argv[2]).group(1) for k in ("bed height", "packing fraction", "contacts")]
    print(f'{float(last["wall_s"]):.3f},{last["outcome"]},{float(last["t_end"]) - float(last["t_start"]):.9g},'
          f'{state[0]},{state[1]},{state[2]}')
PY
}
for rep in $(seq 1 "$repeats"); do
  for method in ${METHODS:-verlet erk_imex}; do
    declare -n m=$method
    d="$out/$method.$rep.${phases// /_}"
    rm -rf "$d" && mkdir -p "$d"
    if [[ " $phases " == *" settle "* ]]; then
      "$demark" phase settle "$vibrated" "$d/settle.h5" --quiet "${m[@]}" --set protocol.rest_cap="${REST_CAP:-1e7}" > /dev/null
      echo "settle,$method,$rep,$(record "$d/settle.h5")" >> "$csv"
    fi
    if [[ " $phases " == *" theta "* ]]; then
      "$demark" phase theta-c "$control" "$d/theta.h5" --quiet "${m[@]}" "${theta[@]}" > /dev/null
      echo "theta_c_run,$method,$rep,$(record "$d/theta.runs/theta_0.3000.h5")" >> "$csv"
    fi
    if [[ " $phases " == *" flow "* ]]; then
      "$demark" phase flow "$control" "$d/flow.h5" --quiet "${m[@]}" "${flow[@]}" > /dev/null
      echo "flow,$method,$rep,$(record "$d/flow.h5")" >> "$csv"
    fi
    echo "phase_methods: repeat $rep, $method done" >&2
  done
done
cat "$csv"
