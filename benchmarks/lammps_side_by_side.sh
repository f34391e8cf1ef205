#!/usr/bin/env bash
# Issue 10 §3: demark's velocity Verlet against LAMMPS (Debian 12 `lammps` 20220106, "29 Sep 2021 - Update 2") on the same settled
# N = 800 beds, side by side, in ns per grain-step (one thread, dt = t_c,ss/50, 20000 steps, ν = 0 in both).
#
# Both codes run the same equations: demark with contact.convention = "lammps" (models/MODEL.md §3a), LAMMPS with
# pair gran/hooke/history + fix wall/gran hooke/history (Kn = 1, Kt = 1/3, γ_n = E10's s–s γ, γ_t = 0, dampflag 0,
# μ = 1), fix nve/sphere (2D: disc, enforce2d), fix gravity. The beds are converted by benchmarks/lammps_bed.py
# (positions, radii, masses, velocities, spins, box, plate); a LAMMPS data file cannot carry the contact history,
# so both codes start from ζ = 0 (bench_verlet --zero-history). The neighbour skin is tuned first for each code
# (LAMMPS: skin × newton on/off; demark: skin; the best of two short runs per setting, the fastest setting
# kept; demark's trajectory does not depend on its skin, bitwise). Then the codes run alternately, `repeats`
# times each, and the script prints both medians and their ratio; demark with its SPEC forms
# (contact.convention = "spec", also ν = 0, same skin) runs in the same alternation for reference.
# Before timing, both codes run 2000 steps from the bed and their final states are compared
# (benchmarks/lammps_compare.py): the same equations must give the same trajectory to rounding, amplified by
# the bed's many contacts. Everything printed is also written to outdir/side_by_side.txt.
#
# Usage: benchmarks/lammps_side_by_side.sh [build] [outdir] [steps] [repeats]
#   defaults: build, runs/lammps, 20000, 5. Beds: $BED_2D, $BED_3D (default data/beds/settled_{2,3}d.h5, the
#   settled beds of time_to_rest.sh: 2D at t = 1e6, 3D at S(1e-10), t = 729150; copied into outdir; never modified). Python with h5py: $PYTHON (default /usr/bin/python3).
# Do not time on a machine that is building: the medians of alternated runs are only as good as the machine.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
out=${2:-runs/lammps}
steps=${3:-20000}
repeats=${4:-5}
py=${PYTHON:-/usr/bin/python3}
bed2=${BED_2D:-data/beds/settled_2d.h5}
bed3=${BED_3D:-data/beds/settled_3d.h5}
export OMP_NUM_THREADS=1

if ! command -v lmp > /dev/null; then
  sudo=""; [ "$(id -u)" = 0 ] || sudo=sudo
  $sudo apt-get install -y lammps > /dev/null
fi
[ -x "$build/benchmarks/bench_verlet" ] || { echo "build $build/benchmarks/bench_verlet first" >&2; exit 1; }
mkdir -p "$out"
bench=$(cd "$build/benchmarks" && pwd)/bench_verlet

# ns per grain-step of one LAMMPS run in directory $1 (its log), for $2 mobile grains
lammps_ns() {
  (cd "$1" && lmp -in in.bed -log log.lammps -screen none)
  awk -v n="$2" '/^Loop time of/ { printf "%.2f\n", 1e9 * $4 / ($9 * n) }' "$1/log.lammps"
}
demark_ns() {  # bed, convention, skin[, steps]
  "$bench" "$1" --repeats 1 --steps "${4:-$steps}" --set fluid.viscosity=0 --set "contact.convention=$2" \
    --set "neighbor.skin=$3" --zero-history | awk '/^repeat 1:/ { print $3 }'
}
min2() { awk -v a="$1" -v b="$2" 'BEGIN { print (a < b ? a : b) }'; }
less() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a < b) }'; }
median() { tr ' ' '\n' | grep . | sort -g | awk '{ a[NR] = $1 } END { print a[int((NR + 1) / 2)] }'; }

exec > >(tee "$out/side_by_side.txt") 2>&1
echo "lammps_side_by_side: $(date -u +%FT%TZ), $(nproc --all) cores, load $(cut -d' ' -f1-3 /proc/loadavg), steps $steps, repeats $repeats"
echo "LAMMPS $(lmp -h | awk '/^Large-scale/ { print; exit }') ; demark $(git describe --always --dirty)"
for dim in 2 3; do
  src=$([ $dim = 2 ] && echo "$bed2" || echo "$bed3")
  bed="$out/bed_${dim}d.h5"
  cp "$src" "$bed"
  n_mobile=$($py -c "import h5py,sys; f=h5py.File(sys.argv[1]); print(int((f['grains/fixed'][:] == 0).sum()))" "$bed")
  # same equations: both codes 2000 steps from the bed, final states compared
  v="$out/check_${dim}d"
  $py benchmarks/lammps_bed.py "$bed" "$v" --steps 2000 --dump 2000 > /dev/null
  (cd "$v" && lmp -in in.bed -log none -screen none)
  "$bench" "$bed" --repeats 1 --steps 2000 --set fluid.viscosity=0 --set contact.convention=lammps --zero-history \
    --output "$v/demark.h5" > /dev/null
  echo "  ${dim}D check, demark against LAMMPS after $($py benchmarks/lammps_compare.py "$v/demark.h5" "$v/dump.txt")"
  # tune LAMMPS (skin × newton) and demark (skin): the better of two runs of steps/5 per setting
  best=""; best_ns=1e9
  for newton in off on; do
    for skin in 0.1 0.2 0.3 0.4 0.6; do
      d="$out/tune_${dim}d_${newton}_$skin"
      $py benchmarks/lammps_bed.py "$bed" "$d" --steps $((steps / 5)) --skin $skin --newton $newton > /dev/null
      ns=$(min2 "$(lammps_ns "$d" "$n_mobile")" "$(lammps_ns "$d" "$n_mobile")")
      echo "  tune ${dim}D LAMMPS newton $newton skin $skin: $ns ns/grain-step"
      if less "$ns" "$best_ns"; then best_ns=$ns; best="$skin $newton"; fi
    done
  done
  read -r skin newton <<< "$best"
  dskin=0.3; best_ns=1e9
  for s in 0.1 0.15 0.2 0.3 0.4; do
    ns=$(min2 "$(demark_ns "$bed" lammps $s $((steps / 5)))" "$(demark_ns "$bed" lammps $s $((steps / 5)))")
    echo "  tune ${dim}D demark skin $s: $ns ns/grain-step"
    if less "$ns" "$best_ns"; then best_ns=$ns; dskin=$s; fi
  done
  run="$out/lammps_${dim}d"
  $py benchmarks/lammps_bed.py "$bed" "$run" --steps "$steps" --skin "$skin" --newton "$newton"
  d_ns=(); l_ns=(); s_ns=()
  for r in $(seq 1 "$repeats"); do
    d_ns+=("$(demark_ns "$bed" lammps "$dskin")")
    l_ns+=("$(lammps_ns "$run" "$n_mobile")")
    s_ns+=("$(demark_ns "$bed" spec "$dskin")")
    echo "  ${dim}D repeat $r: demark(lammps forms) ${d_ns[-1]}  LAMMPS ${l_ns[-1]}  demark(spec forms) ${s_ns[-1]} ns/grain-step"
  done
  dm=$(echo "${d_ns[*]}" | median); lm=$(echo "${l_ns[*]}" | median); sm=$(echo "${s_ns[*]}" | median)
  echo "${dim}D: LAMMPS skin $skin newton $newton, demark skin $dskin; medians (ns per grain-step, $n_mobile mobile grains):" \
       "demark $dm, LAMMPS $lm, ratio demark/LAMMPS $(awk -v a="$dm" -v b="$lm" 'BEGIN { printf "%.3f", a / b }');" \
       "demark with SPEC forms $sm (ratio $(awk -v a="$sm" -v b="$lm" 'BEGIN { printf "%.3f", a / b }'))"
done
