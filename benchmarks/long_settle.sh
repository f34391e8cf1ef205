#!/usr/bin/env bash
# Issue 10 §1: the long-settle benchmark. Verlet against ARKODE (ERK, IMEX, DIRK) on three scenes, one run at a
# time (the machine is shared), each under `timeout`:
#   a  2D N = 800 from P0 (velocity noise 1e-3, seed s) settling in fluid at rest to S(1e-10) or the cap
#   b  the same in 3D (rotational drag on: fluid.rotational_drag = "auto")
#   c  the creep tail: a settled 2D bed (BED2D, default data/beds/settled_2d.h5, t = 1e6) continued
#      for SPAN_C time units or to S(1e-10)
# Every run writes <out>/<scene>_<method>[_s<seed>].txt (demark's summary); benchmarks/long_settle_table.py turns
# them into <out>/long_settle.csv (t reached, at rest, wall, counters, contacts, H, φ, largest overlap, |v|max).
# Verlet runs scenes a and b with seeds 1, 2, 3 (the seed-to-seed spread of the observables); the ARKODE
# methods run seed 1 (ARKODE_SEEDS).
# Usage: benchmarks/long_settle.sh [build] [outdir] [quick|full] [BED2D]
#   quick: caps a, b = 1e4, span c = 2e4 (≈ 15–25 min on a loaded 2-core machine)
#   full:  caps a, b = 2e5, span c = 1e6 (issue 10 §1; hours: Verlet alone ≈ 3.8 ms per time unit in 2D)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
demark=$build/src/app/demark
out=${2:-runs/long_settle}
mode=${3:-quick}
bed2d=${4:-data/beds/settled_2d.h5}
case $mode in
  quick) cap=1e4; span_c=2e4; limit=3600 ;;
  full) cap=2e5; span_c=1e6; limit=36000 ;;
  *) echo "long_settle.sh: mode must be quick or full, not '$mode'" >&2; exit 1 ;;
esac
# environment overrides: SCENES (default "a b c"), METHODS (below), CAP_A, CAP_B, SPAN_C, LIMIT (s per run),
# RTOLS_C (e.g. "1e-4 3e-5 1e-5 3e-6": scene c again with the imex setting at each rtol, runs c_imex_rtol<r>),
# ARKODE_SEEDS (default "1": the seeds the ARKODE settings run on scenes a and b)
cap_a=${CAP_A:-$cap}; cap_b=${CAP_B:-$cap}; span_c=${SPAN_C:-$span_c}; limit=${LIMIT:-$limit}
read -r -a scenes <<< "${SCENES:-a b c}"
mkdir -p "$out"

# the settings compared (name: --set ...), default atols, S tested every 100 time units. The ARKODE settings are the
# best found on scene c (benchmarks/RESULTS.md "Long settles"): the 8-stage ARK548L2SAb pair, klu_reduced; imex436 is
# the landed default pair for reference. handover: Verlet through the collapse, then that imex setting from the first
# check with |v|max < 1e-5 (integrator.handover_method); erk_handover: the same from ERK BS3(2) rtol 1e-3.
declare -A methods=(
  [verlet]="--set integrator.method=verlet"
  [erk]="--set integrator.method=erk --set integrator.rtol=1e-4"
  [imex]="--set integrator.method=imex --set integrator.table=ARK548L2SAb --set integrator.rtol=1e-5 --set integrator.linear_solver=klu_reduced --set integrator.lsetup_frequency=20"
  [handover]="--set integrator.method=verlet --set integrator.handover_method=imex --set integrator.handover_speed=1e-5 --set integrator.table=ARK548L2SAb --set integrator.rtol=1e-5 --set integrator.linear_solver=klu_reduced --set integrator.lsetup_frequency=20"
  [erk_handover]="--set integrator.method=erk --set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-3 --set integrator.handover_method=imex --set integrator.handover_speed=1e-5 --set integrator.handover_table=ARK548L2SAb --set integrator.handover_rtol=1e-5 --set integrator.linear_solver=klu_reduced --set integrator.lsetup_frequency=20"
  [imex436]="--set integrator.method=imex --set integrator.rtol=1e-4 --set integrator.linear_solver=klu_reduced"
  [dirk]="--set integrator.method=dirk --set integrator.table=ARK548L2SAb --set integrator.rtol=1e-4 --set integrator.linear_solver=klu_reduced"
)
read -r -a order <<< "${METHODS:-verlet imex dirk erk}"  # e.g. METHODS="verlet imex"

run() {  # name, then demark --set arguments
  local name=$1; shift
  [ -f "$out/$name.txt" ] && { echo "$name: done before"; return; }
  echo "== $name"
  local status=0
  timeout "$limit" "$demark" run --set run.check_interval=100 --set run.checkpoint_interval=0 \
    --set run.progress_interval=600 --set "run.output=\"$out/$name.h5\"" "$@" > "$out/$name.tmp" 2> "$out/$name.log" ||
    status=$?
  if [ $status -eq 0 ]; then mv "$out/$name.tmp" "$out/$name.txt"; head -n 1 "$out/$name.txt"
  else echo "$name: exit $status (timeout $limit s or failure; see $out/$name.log)"; mv "$out/$name.tmp" "$out/$name.failed.txt"; fi
}

for scene in "${scenes[@]}"; do
  [ "$scene" = c ] && continue
  dim=2 cap=$cap_a; [ "$scene" = b ] && dim=3 cap=$cap_b
  for m in "${order[@]}"; do
    seeds=${ARKODE_SEEDS:-1}; [ $m = verlet ] && seeds="1 2 3"
    for s in $seeds; do
      # shellcheck disable=SC2086
      run "${scene}_${m}_s$s" --set scene.dim=$dim --set bed.seed=$s --set run.t_end=$cap ${methods[$m]}
    done
  done
done
if [[ " ${scenes[*]} " == *" c "* ]]; then
  t0=$("$demark" inspect "$bed2d" | awk '$1 == "time" { print $2 }')
  t_end_c=$(python3 -c "print($t0 + $span_c)")
  for m in "${order[@]}"; do
    # shellcheck disable=SC2086
    run "c_${m}" --set "bed.source=\"$bed2d\"" --set run.t_end=$t_end_c ${methods[$m]}
  done
  for r in ${RTOLS_C:-}; do
    # shellcheck disable=SC2086
    run "c_imex_rtol$r" --set "bed.source=\"$bed2d\"" --set run.t_end=$t_end_c ${methods[imex]} --set integrator.rtol=$r
  done
fi
/usr/bin/python3 benchmarks/long_settle_table.py "$out" > "$out/long_settle.csv"
cat "$out/long_settle.csv"
