#!/usr/bin/python3
"""LAMMPS references for tests/regression/test_lammps_reference.cpp (demark's contact.convention = "lammps").

    cd data/lammps && /usr/bin/python3 make_references.py [--lmp lmp]

For each scene writes <scene>.data (LAMMPS data file: the initial state, also read by the test), <scene>.in
(the input) and runs `lmp -in <scene>.in -log none -screen none`, which writes <scene>.dump (unwrapped
positions, velocities, spins at every `every` steps, %.17g). Scenes:
  collision3d  two spheres (σ = 1 and 1.2), oblique impact with spins, μ = 0.5, gravity, 600 steps
  collision2d  the same with disks in the x–y plane (demark's x–z), μ = 0.5
  pile2d       50 disks (10 × 5 lattice, l_c = 1.01σ_l, random species and velocities ±0.01), μ = 0, falling
               onto the plate under g' = 1e-4 for 4500 steps (t = 199.93); frames every 500 steps
Physics (models/MODEL.md §3a): Kn = 1, Kt = 1/3, γ_n = E10's γ for m_ij = 1/2 with e_n = 0.05 ("paper"),
γ_t = 0, dampflag 0, ν = 0, dt = t_c,ss/50 = π√(1/2)/50, fix wall/gran hooke/history at z = 0 (2D: y = 0).
Masses m = σ^d, inertia 0.4 m a² (sphere) or 0.5 m a² (nve/sphere disc), as demark's grain_mass/grain_inertia.
"""
import argparse
import math
import os
import subprocess
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import numpy as np
except ImportError as e:
    sys.exit(f"make_references.py: needs the Python module {e.name} (Debian packages: python3-numpy); run it with /usr/bin/python3")

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "benchmarks"))
from lammps_bed import write_data  # noqa: E402  (the data-file writer, shared)

KN, KT, E_N, G = 1.0, 1.0 / 3.0, 0.05, 1e-4
GAMMA_N = -2.0 * math.log(E_N) / (math.pi * math.sqrt(0.5 / KN))
DT = math.pi * math.sqrt(0.5 / KN) / 50.0


def write_scene(name, dim, box, grains, mu, steps, every):
    """grains: list of (sigma, x[3], v[3], w[3]) in LAMMPS's frame (2D: x–y plane, z = 0)."""
    write_data(f"{name}.data", f"LAMMPS data file: {name} (data/lammps/make_references.py)", dim, box,
               [(1 if s == 1.0 else 2, s, x, v, w) for s, x, v, w in grains])
    sizes = sorted({s for s, _, _, _ in grains})
    lines = [f"# {name}: demark reference, contact.convention = lammps (data/lammps/make_references.py)",
             "units lj", f"dimension {dim}", "atom_style sphere",
             "boundary p p f" if dim == 3 else "boundary p f p", "newton off", "comm_modify vel yes",
             f"read_data {name}.data"]
    for t, s in ((1, 1.0), (2, max(sizes))):
        lines.append(f"set type {t} mass {s ** dim!r}")
    lines += [f"pair_style gran/hooke/history {KN!r} {KT!r} {GAMMA_N!r} 0.0 {mu!r} 0", "pair_coeff * *",
              "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes", f"timestep {DT!r}",
              "fix integrate all nve/sphere" + (" disc" if dim == 2 else ""),
              f"fix weight all gravity {G!r} vector 0 {'0 -1' if dim == 3 else '-1 0'}",
              f"fix plate all wall/gran hooke/history {KN!r} {KT!r} {GAMMA_N!r} 0.0 {mu!r} 0 "
              f"{'zplane' if dim == 3 else 'yplane'} 0.0 NULL"]
    if dim == 2:
        lines.append("fix plane all enforce2d")
    lines += [f"dump state all custom {every} {name}.dump id xu yu zu vx vy vz omegax omegay omegaz",
              "dump_modify state sort id format float %.17g", "thermo_style custom step ke", f"thermo {steps}",
              f"run {steps}"]
    with open(f"{name}.in", "w") as f:
        f.write("\n".join(lines) + "\n")


def collision(dim):
    # grain 1 (σ = 1) moving +x, grain 2 (σ = 1.2) moving −x, offset 0.45 sideways: oblique, sliding (μ = 0.5)
    if dim == 3:
        g = [(1.0, [3.0, 5.0, 5.0], [0.08, 0.01, -0.005], [0.3, -0.2, 0.4]),
             (1.2, [4.3, 5.45, 5.1], [-0.05, 0.0, 0.002], [-0.1, 0.25, 0.2])]
        box = [10.0, 10.0, 12.0]
    else:
        g = [(1.0, [3.0, 5.0, 0.0], [0.08, -0.005, 0.0], [0.0, 0.0, 0.4]),
             (1.2, [4.3, 5.45, 0.0], [-0.05, 0.002, 0.0], [0.0, 0.0, -0.2])]
        box = [10.0, 12.0]
    write_scene(f"collision{dim}d", dim, box, g, 0.5, 600, 50)


def pile2d():
    # The bottom row starts 0.01 above touching: LAMMPS's fix wall/gran counts a grain at distance exactly a_i
    # from the plane as a contact (rsq <= r², so a δ = 0 contact with its dashpot force), demark does not (δ > 0).
    rng = np.random.RandomState(20260101)
    s_l = 1.4
    lc = 1.01 * s_l
    nx, nz = 10, 5
    grains = []
    species = rng.permutation([0] * 25 + [1] * 25)
    for k in range(nx * nz):
        s = s_l if species[k] else 1.0
        x = [(k % nx + 0.5) * lc, 0.5 * s_l + 0.01 + (k // nx) * lc, 0.0]  # + 0.01: see below
        v = [float(rng.uniform(-0.01, 0.01)), float(rng.uniform(-0.01, 0.01)), 0.0]
        grains.append((s, x, v, [0.0, 0.0, 0.0]))
    write_scene("pile2d", 2, [nx * lc, 20.0], grains, 0.0, 4500, 500)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lmp", default="lmp")
    a = ap.parse_args()
    os.chdir(os.path.dirname(os.path.abspath(__file__)))
    collision(3)
    collision(2)
    pile2d()
    for name in ("collision3d", "collision2d", "pile2d"):
        subprocess.run([a.lmp, "-in", f"{name}.in", "-log", "none", "-screen", "none"], check=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
        print(name, os.path.getsize(f"{name}.dump"), "bytes")


if __name__ == "__main__":
    main()
