#!/usr/bin/env bash
# Two builds of demark's Verlet on one bed, alternated in one script (the way to compare builds on a shared,
# noisy machine): bench_verlet of build A, then of build B, `rounds` times, each run the median of `repeats`
# repeats of `steps` steps; prints every pair, both medians over the rounds and the ratio B/A. Extra arguments
# go to both (e.g. --set fluid.viscosity=0 --set contact.convention=lammps --zero-history).
# Usage: benchmarks/verlet_ab.sh BENCH_A BENCH_B BED.h5 [rounds [steps [repeats]]] [-- bench_verlet options...]
#   defaults: 5 rounds of 3 × 10000 steps. Do not run it while the machine builds or runs something else.
set -euo pipefail
a=$1; b=$2; bed=$3; shift 3
rounds=5; steps=10000; repeats=3
for v in rounds steps repeats; do
  if [ $# -gt 0 ] && [ "$1" != "--" ]; then printf -v "$v" '%s' "$1"; shift; fi
done
[ "${1:-}" = "--" ] && shift
ns() { "$1" "$bed" --steps "$steps" --repeats "$repeats" "${@:2}" | awk '/^ns per grain-step/ { print $5 }'; }
median() { tr ' ' '\n' | grep . | sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
ta=(); tb=()
for ((k = 1; k <= rounds; ++k)); do
  x=$(ns "$a" "$@"); y=$(ns "$b" "$@")
  ta+=("$x"); tb+=("$y")
  echo "round $k: A $x  B $y ns per grain-step"
done
ma=$(echo "${ta[*]}" | median); mb=$(echo "${tb[*]}" | median)
awk -v a="$ma" -v b="$mb" 'BEGIN { printf "medians: A %.2f  B %.2f ns per grain-step, B/A %.3f\n", a, b, b / a }'
