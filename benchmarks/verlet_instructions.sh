#!/usr/bin/env bash
# Instructions per grain-step of demark's Verlet (callgrind, stable on a loaded machine): bench_verlet under
# valgrind --tool=callgrind for N1 and N2 steps; (I(N2) - I(N1)) / ((N2 - N1) · mobile grains) removes set-up and
# file reading. Extra arguments go to bench_verlet (e.g. --set contact.convention=lammps --zero-history).
# Usage: benchmarks/verlet_instructions.sh BENCH_VERLET BED.h5 [N1 N2] [-- bench_verlet options...]
set -euo pipefail
bench=$1; bed=$2; shift 2
n1=200; n2=1200
if [ $# -ge 2 ] && [ "$1" != "--" ]; then n1=$1; n2=$2; shift 2; fi
[ "${1:-}" = "--" ] && shift
count() {  # steps, bench_verlet options
  local n=$1; shift
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bench" "$bed" --repeats 1 --steps "$n" "$@" 2>&1 |
    awk '/Collected/ { gsub(",", "", $4); print $4 }'
}
n_mobile=$("$bench" "$bed" --repeats 1 --steps 1 "$@" | awk '/mobile grains/ { for (i = 1; i <= NF; ++i) if ($i == "mobile") print $(i - 1) }')
i1=$(count "$n1" "$@"); i2=$(count "$n2" "$@")
awk -v a="$i1" -v b="$i2" -v n1="$n1" -v n2="$n2" -v m="$n_mobile" \
  'BEGIN { printf "%.1f instructions per grain-step (%d mobile grains, steps %d and %d)\n", (b - a) / ((n2 - n1) * m), m, n1, n2 }'
