#!/usr/bin/python3
"""Convert a demark state file (HDF5) into a LAMMPS data file and input script (gran/hooke/history).

    lammps_bed.py STATE.h5 OUTDIR [--steps N] [--skin S] [--newton on|off]

Writes OUTDIR/bed.data and OUTDIR/in.bed: the same grains (positions wrapped into the periodic box, radii,
masses, velocities, spins), the same box and plate, and the physics of demark's `contact.convention = "lammps"`
(models/MODEL.md §3a) with ν = 0: Kn = K, Kt = K_t, γ_n = γ of E10 for the s–s pair (m_ij = 1/2), γ_t = 0,
dampflag 0, xmu = μ, fix wall/gran hooke/history with μ_wall for the plate, gravity g', dt = t_c,ss/50 (demark's
default Verlet step), one thread. The contact history ζ is not carried over (a data file has no place for it):
both codes start from ζ = 0 (bench_verlet --zero-history).

Frames. 3D: identical. 2D: demark's x–z plane becomes LAMMPS's x–y plane (z -> y); the map
(x, y, z)_demark -> (x, -z, y)_LAMMPS is a proper rotation, so demark's spin ω_y is LAMMPS's ω_z = -ω_y.
Fixed grains (none in the settled beds) are frozen (fix freeze: infinite mass in the pair and wall forces, as in
demark) and left out of the integration.
"""
import argparse
import math
import os
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import h5py
    import numpy as np
except ImportError as e:
    sys.exit(f"lammps_bed.py: needs the Python module {e.name} (Debian packages: python3-h5py, python3-numpy); run it with /usr/bin/python3")


def write_data(path, title, dim, box, atoms):
    """A LAMMPS data file for atom_style sphere (density 1; masses set in the input): box = [L_x, L_y, z_top] in
    3D or [L_x, y_top] in 2D (LAMMPS's x-y plane, z in [-0.5, 0.5]), periodic from 0, the wall side from -1;
    atoms = [(type, diameter, x[3], v[3], w[3])] in LAMMPS's frame. Shared with data/lammps/make_references.py."""
    with open(path, "w") as d:
        d.write(f"{title}\n\n")
        d.write(f"{len(atoms)} atoms\n2 atom types\n\n")
        d.write(f"0 {box[0]!r} xlo xhi\n")
        if dim == 3:
            d.write(f"0 {box[1]!r} ylo yhi\n-1.0 {box[2]!r} zlo zhi\n\n")
        else:
            d.write(f"-1.0 {box[1]!r} ylo yhi\n-0.5 0.5 zlo zhi\n\n")
        d.write("Atoms # sphere\n\n")
        for i, (t, diameter, x, _, _) in enumerate(atoms):  # id type diameter density x y z
            d.write(f"{i + 1} {t} {diameter!r} 1.0 {x[0]!r} {x[1]!r} {x[2]!r}\n")
        d.write("\nVelocities\n\n")
        for i, (_, _, _, v, w) in enumerate(atoms):  # id vx vy vz wx wy wz
            d.write(f"{i + 1} {v[0]!r} {v[1]!r} {v[2]!r} {w[0]!r} {w[1]!r} {w[2]!r}\n")


def params_of(f):
    """Numeric parameters of the state file (/parameters attrs) and the config text."""
    p = {k: float(v) for k, v in f["parameters"].attrs.items() if k != "order"}
    cfg = f["config"][()]
    cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
    return p, cfg


def gamma_n(p):
    """E10's γ for m_ij = 1/2 (ContactParams::gamma_n_lammps), including the `exact` factor."""
    ln_e = math.log(p["contact.restitution_coefficient"])
    t_c = math.pi * math.sqrt(0.5 / p["contact.stiffness"])
    g = -2.0 * ln_e / t_c
    if p.get("contact.restitution_exact", 0.0) != 0.0:
        g *= math.pi / math.sqrt(math.pi * math.pi + ln_e * ln_e)
    return g


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("state")
    ap.add_argument("outdir")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--newton", default="off", choices=["on", "off"])
    ap.add_argument("--dump", default="", help="also dump x, v, omega every N steps to OUTDIR/dump.txt (N)")
    a = ap.parse_args()

    with h5py.File(a.state, "r") as f:
        dim = int(f.attrs["dim"])
        p, _cfg = params_of(f)
        radius = f["grains/radius"][:]
        mass = f["grains/mass"][:]
        species = f["grains/species"][:]
        fixed = f["grains/fixed"][:].astype(bool)
        x = f["grains/x"][:].reshape(len(radius), dim)
        v = f["grains/v"][:].reshape(len(radius), dim)
        w = f["grains/w"][:] if "grains/w" in f else np.zeros((len(radius), 1 if dim == 2 else 3))
        w = w.reshape(len(radius), -1)
        plate = float(f.attrs.get("plate_height", 0.0))
    n = len(radius)
    L = p["scene.box_length"]
    mu = p["contact.friction"]
    mu_wall = p["contact.wall_friction"]
    if mu_wall < 0:
        mu_wall = mu
    kn = p["contact.stiffness"]
    kt = p["contact.tangential_stiffness"]
    g = p["grains.gravity"]
    gn = gamma_n(p)
    dt = math.pi * math.sqrt(0.5 / kn) / 50.0  # scene.cpp default_time_step
    if plate != 0.0 or p.get("plate.vibrate", 0.0) != 0.0:
        sys.exit("lammps_bed.py: a vibrating plate is not converted")

    # LAMMPS frame: 3D as is; 2D (x, z) -> (x, y), spin ω_z = -ω_y
    X = np.zeros((n, 3))
    V = np.zeros((n, 3))
    W = np.zeros((n, 3))
    if dim == 3:
        X[:, :] = x
        V[:, :] = v
        W[:, :] = w
        periodic = [0, 1]
        up = 2
    else:
        X[:, 0], X[:, 1] = x[:, 0], x[:, 1]
        V[:, 0], V[:, 1] = v[:, 0], v[:, 1]
        W[:, 2] = -w[:, 0]
        periodic = [0]
        up = 1
    for a_ in periodic:
        X[:, a_] -= L * np.floor(X[:, a_] / L)
    top = max(X[:, up].max() + 2.0 * radius.max(), 10.0)
    types = species.astype(int) + 1  # 1 small, 2 large
    masses = {t: sorted(set(mass[types == t].tolist())) for t in (1, 2)}

    os.makedirs(a.outdir, exist_ok=True)
    box = [L, L, top] if dim == 3 else [L, top]
    write_data(os.path.join(a.outdir, "bed.data"),
               f"LAMMPS data file from {os.path.basename(a.state)} (demark, benchmarks/lammps_bed.py)", dim, box,
               [(types[i], 2.0 * radius[i], X[i], V[i], W[i]) for i in range(n)])

    lines = [
        f"# demark bed {os.path.basename(a.state)}: {n} grains, {dim}D, contact.convention = lammps, nu = 0",
        "units lj",
        f"dimension {dim}",
        "atom_style sphere",
        "boundary p p f" if dim == 3 else "boundary p f p",
        f"newton {a.newton}",
        "comm_modify vel yes",
        "read_data bed.data",
    ]
    for t in (1, 2):  # per-atom masses as in demark (the data file's density is a placeholder)
        for m in masses[t]:
            if len(masses[t]) == 1:
                lines.append(f"set type {t} mass {m!r}")
            else:
                sys.exit("lammps_bed.py: one mass per species expected")
    lines += [
        f"pair_style gran/hooke/history {kn!r} {kt!r} {gn!r} 0.0 {mu!r} 0",
        "pair_coeff * *",
        f"neighbor {a.skin!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"timestep {dt!r}",
    ]
    if fixed.any():
        ids = " ".join(str(i + 1) for i in np.nonzero(fixed)[0])
        lines += [f"group frozen id {ids}", "group mobile subtract all frozen", "fix freeze frozen freeze"]
        group = "mobile"
    else:
        group = "all"
    lines.append(f"fix integrate {group} nve/sphere" + (" disc" if dim == 2 else ""))
    lines.append(f"fix weight {group} gravity {g!r} vector 0 {'0 -1' if dim == 3 else '-1 0'}")
    lines.append(f"fix plate all wall/gran hooke/history {kn!r} {kt!r} {gn!r} 0.0 {mu_wall!r} 0 "
                 f"{'zplane' if dim == 3 else 'yplane'} {plate!r} NULL")
    if dim == 2:
        lines.append("fix plane all enforce2d")
    lines += ["thermo_style custom step ke", f"thermo {a.steps}"]
    if a.dump:
        lines += [f"dump state all custom {a.dump} dump.txt id xu yu zu vx vy vz omegax omegay omegaz",
                  "dump_modify state sort id format float %.17g"]
    lines.append(f"run {a.steps}")
    with open(os.path.join(a.outdir, "in.bed"), "w") as fi:
        fi.write("\n".join(lines) + "\n")
    print(f"{a.outdir}: {n} atoms, {dim}D, L = {L}, gamma_n = {gn!r}, dt = {dt!r}, mobile {int((~fixed).sum())}")


if __name__ == "__main__":
    main()
