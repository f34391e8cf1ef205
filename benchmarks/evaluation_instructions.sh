#!/usr/bin/env bash
# Instructions per grain-evaluation (callgrind, stable on a loaded machine) of Verlet's force pass and of the
# continuous rhs an ERK stage calls, on a saved bed: bench_evaluation under valgrind --tool=callgrind for N1 and N2
# calls of one pass; (I(N2) − I(N1)) / ((N2 − N1) · mobile grains) removes set-up and file reading.
# Usage: benchmarks/evaluation_instructions.sh BENCH_EVALUATION BED.h5 [N1 N2] [-- bench_evaluation options...]
# (e.g. -- --set fluid.shields=0.432 for the bed under flow)
set -euo pipefail
bench=$1; bed=$2; shift 2
n1=20; n2=120
if [ $# -ge 2 ] && [ "$1" != "--" ]; then n1=$1; n2=$2; shift 2; fi
[ "${1:-}" = "--" ] && shift
count() {  # pass, calls, bench_evaluation options
  local pass=$1 n=$2; shift 2
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bench" "$bed" --repeats 1 --calls "$n" --pass "$pass" "$@" 2>&1 |
    awk '/Collected/ { gsub(",", "", $4); print $4 }'
}
n_mobile=$("$bench" "$bed" --repeats 1 --calls 1 "$@" | awk '/mobile grains/ { for (i = 1; i <= NF; ++i) if ($i == "mobile") print $(i - 1) }')
for pass in verlet rhs; do
  i1=$(count "$pass" "$n1" "$@"); i2=$(count "$pass" "$n2" "$@")
  awk -v p="$pass" -v a="$i1" -v b="$i2" -v n1="$n1" -v n2="$n2" -v m="$n_mobile" \
    'BEGIN { printf "%s: %.1f instructions per grain-evaluation (%d mobile grains, calls %d and %d)\n", p, (b - a) / ((n2 - n1) * m), m, n1, n2 }'
done
