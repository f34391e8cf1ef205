#!/usr/bin/env bash
# Work-precision charts and stability maps (issue 8), one command:
#   benchmarks/accuracy.sh [build] [outdir] [quick|full]
# Runs bench_accuracy once per point (benchmarks/accuracy.py: one process per point, round-robin repeats),
# writes wp_<scene>.csv, stability_<scene>.csv and their PNGs into outdir. quick ≈ 2–4 min, full ≈ 30–60 min on
# 2 shared cores. References of the scenes without closed form go to outdir/refs/ (reused when present).
# Charts need matplotlib: Debian's /usr/bin/python3 (a pyenv python3 on PATH may lack it).
set -euo pipefail
build=${1:-build}
outdir=${2:-benchmarks/results}
mode=${3:-quick}
here=$(cd "$(dirname "$0")" && pwd)
[ -x "$build/benchmarks/bench_accuracy" ] || { echo "accuracy.sh: $build/benchmarks/bench_accuracy not built" >&2; exit 1; }
py=/usr/bin/python3
[ -x "$py" ] || py=python3
"$py" "$here/accuracy.py" "$build" "$outdir" "$mode" "${@:4}"
"$py" "$here/plot_accuracy.py" "$outdir"
