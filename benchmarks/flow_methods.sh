#!/usr/bin/env bash
# Which integrator under flow (the paper's P5–P7): a settled N = 800 bed (data/beds/settled_{2,3}d.h5) with the
# flow switched on at Θ, continued for SPAN time units by each method in turn (one run at a time, alternated,
# `repeats` rounds); prints each run's wall time and end state and the medians per method.
# Usage: benchmarks/flow_methods.sh [build] [outdir] [dim] [span] [repeats] [shields]
#   defaults: build, runs/flow_methods, 2, 2000, 3, 0.5. METHODS (default "verlet erk_bs3 erk_dp5 imex") picks
#   from the settings below. Do not run it while the machine builds or runs something else.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-runs/flow_methods}
dim=${3:-2}
span=${4:-2000}
repeats=${5:-3}
shields=${6:-0.5}
demark=$build/src/app/demark
bed=data/beds/settled_${dim}d.h5
declare -A methods=(
  [verlet]="--set integrator.method=verlet"
  [erk_bs3]="--set integrator.method=erk --set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-3"
  [erk_bs3_1e-4]="--set integrator.method=erk --set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-4"
  [erk_dp5]="--set integrator.method=erk --set integrator.table=ARKODE_DORMAND_PRINCE_7_4_5 --set integrator.rtol=1e-4"
  [imex]="--set integrator.method=imex --set integrator.rtol=1e-4 --set integrator.linear_solver=klu_reduced"
)
read -r -a order <<< "${METHODS:-verlet erk_bs3 erk_dp5 imex}"
mkdir -p "$out"
t0=$("$demark" inspect "$bed" | awk '$1 == "time" { print $2 }')
t_end=$(python3 -c "print($t0 + $span)")
echo "flow_methods: $(date -u +%FT%TZ), ${dim}D, Theta $shields, t = $t0 + $span, $repeats rounds, $(git describe --always --dirty)"
declare -A walls
for ((k = 1; k <= repeats; ++k)); do
  for m in "${order[@]}"; do
    f="$out/${dim}d_${m}_$k"
    # shellcheck disable=SC2086
    "$demark" run --set "bed.source=\"$bed\"" --set fluid.shields="$shields" --set run.t_end="$t_end" \
      --set run.check_interval=100 --set run.checkpoint_interval=0 --set run.stop_at_rest=false \
      --set "run.output=\"$f.h5\"" ${methods[$m]} > "$f.txt" 2> "$f.log"
    wall=$(head -n 1 "$f.txt" | awk '{ for (i = 1; i < NF; ++i) if ($i == "wall") print $(i + 1) }')
    walls[$m]="${walls[$m]:-} $wall"
    evals=$(awk '$1 == "force_evals" || $1 == "rhs_evals_explicit" { printf "%s %s ", $1, $2 }' "$f.txt")
    echo "round $k $m: wall $wall s; $(sed -n 2p "$f.txt" | grep -o 'contacts.*'); $(grep '^max |v|' "$f.txt" | tr -s ' '); $evals"
  done
done
for m in "${order[@]}"; do
  echo "$m: median wall $(echo "${walls[$m]}" | tr ' ' '\n' | grep . | sort -g | awk '{ a[NR] = $1 } END { print a[int((NR + 1) / 2)] }') s"
done
