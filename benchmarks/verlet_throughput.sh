#!/usr/bin/env bash
# Issue 2 benchmark: Verlet ns per grain-step (one thread, median of 5 repeats of 20000 steps, dt = t_c/50,
# μ = 1) on settled N = 800 beds in 2D and 3D. The beds are made here from the P0 lattice with
# bed.velocity_noise = 1e-3 (so they do not settle into columns) and settled under gravity in fluid at rest.
# Usage: benchmarks/verlet_throughput.sh [build] [outdir]   (outdir default runs/bench)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-runs/bench}
mkdir -p "$out"
for dim in 2 3; do
  bed="$out/noise_${dim}d.h5"
  t_end=$([ $dim = 2 ] && echo 2e5 || echo 1e5)  # time caps: neither bed reaches S(1e-10) (benchmarks/RESULTS.md "Time to rest")
  [ -f "$bed" ] || "$build/src/app/demark" run --quiet --set scene.dim=$dim --set bed.velocity_noise=1e-3 \
    --set run.t_end=$t_end --set "run.output=\"$bed\"" > "$out/noise_${dim}d.txt"
  "$build/benchmarks/bench_verlet" "$bed" --repeats 5 --steps 20000 | tail -n 2
done
