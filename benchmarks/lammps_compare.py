#!/usr/bin/python3
"""Compare a demark state file with the last frame of a LAMMPS dump made from the same bed (lammps_bed.py --dump).

    lammps_compare.py DEMARK_FINAL.h5 LAMMPS_DUMP

The dump has columns id xu yu zu vx vy vz omegax omegay omegaz (ids = demark's bed order + 1). Positions are
compared modulo the periodic box (the data file wraps them into the box); 2D maps LAMMPS's x–y plane to demark's
x–z plane and ω_z = −ω_y (benchmarks/lammps_bed.py). Prints the largest |Δx|, |Δv|, |Δω| over all grains.
"""
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import h5py
    import numpy as np
except ImportError as e:
    sys.exit(f"lammps_compare.py: needs the Python module {e.name} (Debian packages: python3-h5py, python3-numpy); run it with /usr/bin/python3")


def last_frame(path):
    lines = open(path).read().split("ITEM: TIMESTEP\n")[-1].strip().split("\n")
    step = int(lines[0])
    start = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS")) + 1
    a = np.array([[float(x) for x in l.split()] for l in lines[start:]])
    return step, a[np.argsort(a[:, 0])]


def main():
    with h5py.File(sys.argv[1], "r") as f:
        dim = int(f.attrs["dim"])
        n = f["grains/radius"].shape[0]
        x = f["grains/x"][:].reshape(n, dim)
        v = f["grains/v"][:].reshape(n, dim)
        w = f["grains/w"][:].reshape(n, -1)
        L = float(f["parameters"].attrs["scene.box_length"])
    step, a = last_frame(sys.argv[2])
    if dim == 3:
        xl, vl, wl, periodic = a[:, 1:4], a[:, 4:7], a[:, 7:10], [0, 1]
    else:
        xl, vl, wl, periodic = a[:, [1, 2]], a[:, [4, 5]], -a[:, [9]], [0]
    dx = x - xl
    for c in periodic:
        dx[:, c] -= L * np.round(dx[:, c] / L)
    print(f"step {step}: max |x - x_LAMMPS| = {np.abs(dx).max():.3e}, |v - v_LAMMPS| = {np.abs(v - vl).max():.3e}, "
          f"|w - w_LAMMPS| = {np.abs(w - wl).max():.3e}  (max |v| {np.abs(v).max():.3e}, max |w| {np.abs(w).max():.3e})")


if __name__ == "__main__":
    main()
