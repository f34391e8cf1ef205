#!/usr/bin/env bash
# Build the settled benchmark beds in runs/bench/: P0 lattice → P1 vibration (z0 = 1, ω_b = 1, ν = 0, until
# t = 319π) → P2 settling (ν = 0.1) to S(1e-10), μ = 1, for 2D and 3D. Usage: benchmarks/make_beds.sh [build]
set -euo pipefail
cd "$(dirname "$0")/.."
demark=${1:-build}/src/app/demark
mkdir -p runs/bench
for dim in 2 3; do
  "$demark" run --quiet --set scene.dim=$dim --set contact.friction=1.0 --set fluid.viscosity=0.0 \
    --set plate.vibrate=true --set run.stop_at_rest=false --set run.t_end=1002.1680565 \
    --set "run.output=\"runs/bench/vibrated_${dim}d.h5\"" > "runs/bench/vibrated_${dim}d.txt"
  "$demark" run --quiet --set scene.dim=$dim --set contact.friction=1.0 --set plate.vibrate=true \
    --set "bed.source=\"runs/bench/vibrated_${dim}d.h5\"" --set run.t_end=1e6 \
    --set "run.output=\"runs/bench/settled_${dim}d.h5\"" > "runs/bench/settled_${dim}d.txt"
  tail -n 12 "runs/bench/settled_${dim}d.txt"
done
