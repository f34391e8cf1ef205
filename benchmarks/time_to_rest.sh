#!/usr/bin/env bash
# Issue 6 benchmark: time to rest S(1e-10) of N = 800 beds, μ = 1, Verlet dt = t_c/50, in 2D and 3D:
#   unvibrated: P0 lattice (velocity noise 1e-3) → P2 settling in fluid at rest (ν = 0.1);
#   vibrated:   P0 → P1 (ν = 0, z0 = 1, ω_b = 1, T_b = 1000: the plate stops at 319π) → P2.
# Each P2 run goes to S(1e-10) or the cap, writes <out>/<bed>.h5, its summary <bed>.txt and the rest report
# every history_interval time units to <bed>.h5.history.csv (plotted by benchmarks/plot_rest.py). Runs
# checkpoint every 5 wall minutes; running the script again resumes an unfinished run from its checkpoint.
# Usage: benchmarks/time_to_rest.sh [build] [outdir] [quick|full] [jobs]
#   quick: cap 2e4 (a few minutes); full: cap 1e6 (2D ~45–60 min, 3D ~25–50 min per bed with two runs sharing
#   the 2 cores; the figures of benchmarks/RESULTS.md "Time to rest")
set -euo pipefail
cd "$(dirname "$0")/.."
demark=${1:-build}/src/app/demark
out=${2:-runs/rest}
mode=${3:-quick}
jobs=${4:-1}
case $mode in
  quick) cap2=2e4; cap3=2e4; hist=200 ;;
  full) cap2=1e6; cap3=1e6; hist=2000 ;;
  *) echo "time_to_rest.sh: mode must be quick or full, not '$mode'" >&2; exit 1 ;;
esac
mkdir -p "$out"
t_vib=1002.168056495144  # 319π: the first (2k+1)π/ω_b ≥ T_b (P1)

settle() {  # name dim [--set ...]: P2 to S(1e-10) or the cap, resuming from a checkpoint if one is left
  local name=$1 dim=$2; shift 2
  local bed="$out/$name.h5"
  [ -f "$bed" ] && { echo "$name: done before ($bed)"; return; }
  local resume=()
  [ -f "$bed.checkpoint.h5" ] && resume=(--resume "$bed.checkpoint.h5")
  local cap=$cap2
  [ "$dim" = 3 ] && cap=$cap3
  "$demark" run --set scene.dim=$dim --set run.t_end=$cap --set run.history_interval=$hist \
    --set run.checkpoint_interval=300 --set run.progress_interval=60 --set "run.output=\"$bed\"" "$@" \
    "${resume[@]}" > "$out/$name.txt" 2> "$out/$name.log"
  echo "== $name"; head -n 12 "$out/$name.txt"
}

vibrate() {  # dim: P1 from the P0 lattice, ν = 0, to the plate's stop at 319π
  local dim=$1 bed="$out/p1_${1}d.h5"
  [ -f "$bed" ] || "$demark" run --quiet --set scene.dim=$dim --set fluid.viscosity=0.0 --set plate.vibrate=true \
    --set plate.vibration_end=$t_vib --set run.t_end=$t_vib --set run.stop_at_rest=false \
    --set "run.output=\"$bed\"" > "$out/p1_${dim}d.txt"
}

pids=()
launch() {  # run "$@" in the background, at most $jobs at once
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n; done
  "$@" &
  pids+=($!)
}
vibrated() {  # dim: P1 then P2 from its end state
  vibrate "$1" && settle "vibrated_${1}d" "$1" --set "bed.source=\"$out/p1_${1}d.h5\""
}
for dim in 2 3; do
  launch settle "unvibrated_${dim}d" $dim
  launch vibrated $dim
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=1; done
exit $status
