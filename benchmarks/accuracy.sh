#!/usr/bin/env bash
# Work-precision charts and stability maps (issue 8), one command:
#   benchmarks/accuracy.sh [build] [outdir] [quick|full] [accuracy.py options: --scenes r1,walton --refdir DIR ...]
# defaults: build, runs/accuracy-<mode>, quick. The committed charts: accuracy.sh build benchmarks/results full
# Runs bench_accuracy once per point (benchmarks/accuracy.py: one process per point, round-robin repeats),
# writes wp_<scene>.csv, stability_<scene>.csv and their PNGs into outdir. quick ≈ 2–4 min, full ≈ 7 min (measured
# 2026-12-22 on a quiet machine, references included; 9 min when the 2 cores were shared). References of the
# scenes without closed form go to outdir/refs/ (reused when present).
# Charts need matplotlib: Debian's /usr/bin/python3 (a pyenv python3 on PATH may lack it).
set -euo pipefail
build=${1:-build}
mode=${3:-quick}
outdir=${2:-runs/accuracy-$mode}  # benchmarks/results holds the committed full-mode charts
here=$(cd "$(dirname "$0")" && pwd)
[ -x "$build/benchmarks/bench_accuracy" ] || { echo "accuracy.sh: $build/benchmarks/bench_accuracy not built" >&2; exit 1; }
py=/usr/bin/python3
[ -x "$py" ] || py=python3
"$py" "$here/accuracy.py" "$build" "$outdir" "$mode" "${@:4}"
"$py" "$here/plot_accuracy.py" "$outdir"
