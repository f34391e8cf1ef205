#!/usr/bin/env bash
# Two demark binaries on the same ARKODE runs, alternated ROUNDS times in one script (median wall times and
# whether the state files are bitwise identical): an ERK settle from P0 and the IMEX creep tail with klu_reduced and
# with klu. Used for the compiled vector and matrix operations (benchmarks/RESULTS.md "Compiled vector operations").
# Usage: benchmarks/arkode_ab.sh OLD_DEMARK NEW_DEMARK [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
old=$1 new=$2 rounds=${3:-3}
tmp=$(mktemp -d)
common="--set run.check_interval=100 --set run.checkpoint_interval=0 --quiet"
bed="--set bed.source=\"data/beds/settled_2d.h5\" --set run.t_end=1.02e6"
imex="--set integrator.method=imex --set integrator.table=ARK548L2SAb --set integrator.rtol=1e-5"
declare -A runs=(
  [erk]="--set scene.dim=2 --set bed.seed=1 --set run.t_end=3e3 --set integrator.method=erk --set integrator.table=ARKODE_BOGACKI_SHAMPINE_4_2_3 --set integrator.rtol=1e-3"
  [imex_klu_reduced]="$bed $imex --set integrator.linear_solver=klu_reduced --set integrator.lsetup_frequency=20"
  [imex_klu]="$bed $imex --set integrator.linear_solver=klu"
)
printf "%-18s %10s %10s %7s  %s\n" run old_s new_s ratio "state files"
for name in erk imex_klu_reduced imex_klu; do
  for r in $(seq "$rounds"); do
    for which in old new; do
      bin=$old; [ $which = new ] && bin=$new
      # shellcheck disable=SC2086
      eval /usr/bin/time -f %e -a -o "$tmp/$name.$which.t" "$bin" run $common ${runs[$name]} \
        "--set 'run.output=\"$tmp/$name.$which.h5\"'" > /dev/null
    done
  done
  same=$(/usr/bin/python3 - "$tmp/$name.old.h5" "$tmp/$name.new.h5" <<'PY'
import sys, h5py, numpy as np
a, b = h5py.File(sys.argv[1]), h5py.File(sys.argv[2])
bad = []
def visit(name, obj):
    if isinstance(obj, h5py.Dataset):
        x, y = np.asarray(obj[()]), np.asarray(b[name][()])
        if x.dtype.kind in "fiu" and x.tobytes() != y.tobytes(): bad.append(name)  # numbers (not the config text)
a.visititems(visit)
print("identical" if not bad else "differ: " + " ".join(bad))
PY
)
  mo=$(sort -n "$tmp/$name.old.t" | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  mn=$(sort -n "$tmp/$name.new.t" | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  printf "%-18s %10s %10s %7.2f  %s\n" "$name" "$mo" "$mn" "$(python3 -c "print($mo/$mn)")" "$same"
done
rm -rf "$tmp"
