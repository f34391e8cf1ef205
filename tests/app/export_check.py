#!/usr/bin/python3
"""`demark export`: a 2D and a 3D control bed (100 grains, shortened times) written as extended XYZ and legacy VTK
are read back with ASE and meshio, and every per-grain column is compared with the state file (h5py): id, species,
position, radius, fixed flag, velocity, spin and surface flag exactly; φ in both files equal and equal to E22
computed here (all pairs, minimum image) to 1e-12.

Usage: export_check.py DEMARK   (exit status 0 = every check passed)
"""
import subprocess
import sys
import tempfile
from pathlib import Path

import ase.io
import h5py
import meshio
import numpy as np


def shared(R, r, d, dim):
    """E23 (2D area) / E24 (3D volume) shared by a test circle/sphere of radius R and a grain of radius r."""
    out = np.zeros_like(d)
    inside = d <= np.abs(R - r)
    lens = (d < R + r) & ~inside
    if dim == 2:
        out[inside] = np.pi * np.minimum(R, r)[inside] ** 2
        D, a, b = d[lens], r[lens], R[lens]
        out[lens] = (a**2 * np.arccos((D**2 + a**2 - b**2) / (2 * D * a)) +
                     b**2 * np.arccos((D**2 + b**2 - a**2) / (2 * D * b)) -
                     0.5 * np.sqrt((-D + a + b) * (D + a - b) * (D - a + b) * (D + a + b)))
    else:
        out[inside] = 4 / 3 * np.pi * np.minimum(R, r)[inside] ** 3
        D, a, b = d[lens], r[lens], R[lens]
        out[lens] = np.pi * (b + a - D)**2 * (D**2 + 2*D*a - 3*a**2 + 2*D*b + 6*a*b - 3*b**2) / (12 * D)
    return out


def packing_fractions(x, radius, box, dim):
    """E22: φ_i over every grain j (i itself included), test radius R_i = a_i + a_l, minimum image horizontally."""
    R = radius + radius.max()
    delta = x[:, None, :] - x[None, :, :]
    delta[..., :dim - 1] -= box * np.round(delta[..., :dim - 1] / box)
    d = np.sqrt((delta**2).sum(axis=-1))
    Ri = np.broadcast_to(R[:, None], d.shape).copy()
    rj = np.broadcast_to(radius[None, :], d.shape).copy()
    s = shared(Ri, rj, d, dim).sum(axis=1)
    return s / (np.pi * R**2 if dim == 2 else 4 / 3 * np.pi * R**3)


def to3(a, dim, spin=False):
    """The export's three components: a 2D bed in the x-y plane, its spin about z."""
    if a.shape[1] == 3:
        return a
    if spin:
        return np.column_stack([np.zeros(len(a)), np.zeros(len(a)), a[:, 0]])
    return np.column_stack([a, np.zeros(len(a))])


def check(demark, tmp, dim, failures):
    bed = tmp / f"bed{dim}"
    sets = {"scene.dim": dim, "bed.n_grains": 100, "bed.sites_x": 25 if dim == 2 else 5, "plate.duration": "20.0",
            "plate.amplitude": "0.01", "protocol.rest_cap": "500.0", "run.checkpoint_interval": "0.0"}
    args = [demark, "control-bed", str(bed), "--quiet"] + sum((["--set", f"{k}={v}"] for k, v in sets.items()), [])
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    state = bed / "04_surface.h5"
    xyz, vtk = tmp / f"bed{dim}.xyz", tmp / f"bed{dim}.vtk"
    subprocess.run([demark, "export", str(state), "--xyz", str(xyz), "--vtk", str(vtk)], check=True,
                   stdout=subprocess.DEVNULL)
    with h5py.File(state, "r") as f:
        g = f["grains"]
        ref = {"id": g["id"][:], "species": g["species"][:], "radius": g["radius"][:], "fixed": g["fixed"][:],
               "pos": to3(g["x"][:], dim), "velocity": to3(g["v"][:], dim), "spin": to3(g["w"][:], dim, spin=True),
               "surface": g["surface"][:]}
        box = float(f["parameters"].attrs["scene.box_length"])
    phi = packing_fractions(ref["pos"][:, :dim], ref["radius"], box, dim)
    a = ase.io.read(xyz, format="extxyz")
    from_xyz = {"id": a.arrays["id"], "species": a.arrays["species_id"], "radius": a.arrays["radius"],
                "fixed": a.arrays["fixed"], "pos": a.positions, "velocity": a.arrays["velo"],
                "spin": a.arrays["spin"], "surface": a.arrays["surface"], "phi": a.arrays["phi"]}
    m = meshio.read(vtk)
    # meshio gives a one-component SCALARS field the shape (N, 1)
    from_vtk = {k: np.asarray(v)[:, 0] if np.ndim(v) == 2 and np.shape(v)[1] == 1 else np.asarray(v)
                for k, v in m.point_data.items()}
    from_vtk["pos"] = m.points

    def expect(ok, what):
        if not ok:
            failures.append(f"{dim}D: {what}")

    expect(list(a.get_chemical_symbols()) == ["H" if s == 0 else "He" for s in ref["species"]], "xyz species names")
    expect(a.cell[0, 0] == box and list(a.pbc) == [True, dim == 3, False], "xyz cell, pbc")
    for name, want in ref.items():
        for fmt, got in (("xyz", from_xyz), ("vtk", from_vtk)):
            have = np.asarray(got.get(name))
            expect(have.shape == want.shape and np.array_equal(have, want),
                   f"{fmt} column '{name}' differs from the state file")
    expect(np.array_equal(from_xyz["phi"], from_vtk["phi"]), "phi differs between xyz and vtk")
    expect(np.allclose(from_xyz["phi"], phi, rtol=0, atol=1e-12),
           f"phi differs from E22 by {np.abs(from_xyz['phi'] - phi).max():.3g}")
    expect(ref["surface"].sum() > 0 and np.all((phi > 0) & (phi < 1)), "a surface set and 0 < phi < 1")
    print(f"{dim}D: {len(ref['id'])} grains, {int(ref['surface'].sum())} on the surface, columns "
          f"{sorted(from_vtk)} checked")


def main():
    demark = sys.argv[1]
    failures = []
    with tempfile.TemporaryDirectory() as d:
        for dim in (2, 3):
            check(demark, Path(d), dim, failures)
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
