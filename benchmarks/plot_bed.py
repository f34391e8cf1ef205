#!/usr/bin/python3
"""Draw a demark state file: grains as circles (2D) or a side view of spheres (3D), coloured by species,
fixed grains dark. Usage: plot_bed.py STATE.h5 OUT.png"""
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import h5py
    import matplotlib
except ImportError as e:
    sys.exit(f"plot_bed.py: needs the Python module {e.name} (Debian packages: python3-h5py, python3-matplotlib); run it with /usr/bin/python3")

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import PatchCollection
from matplotlib.patches import Circle


def main(path, out):
    with h5py.File(path, "r") as f:
        x = f["grains/x"][:]
        r = f["grains/radius"][:]
        species = f["grains/species"][:]
        fixed = f["grains/fixed"][:]
        t = f.attrs["time"]
        dim = int(f.attrs["dim"])
        box = f["parameters"].attrs.get("scene.box_length", None)
        surface = f["grains/surface"][:] if "surface" in f["grains"] else None  # P4's set, if identified
    up = dim - 1
    xs = x[:, 0] % box if box else x[:, 0]
    colours = ["#4c72b0" if s == 0 else "#dd8452" for s in species]
    colours = ["#333333" if fx else c for c, fx in zip(colours, fixed)]
    top = max(x[:, up] + r) + 0.5
    zoom = box is not None and box > 60  # a wide 2D bed: add a close-up of its left end
    fig, axes = plt.subplots(2 if zoom else 1, 1, figsize=(14, 6 if zoom else 4), squeeze=False)
    for ax, right, panel in zip(axes[:, 0], [box if box else xs.max() + 1, 40.0],
                                ["whole periodic box" if box else "whole bed", "close-up of its left end"]):
        patches = [Circle((a, z), rad) for a, z, rad in zip(xs, x[:, up], r)]
        ax.add_collection(PatchCollection(patches, facecolor=colours, edgecolor="k", linewidth=0.2))
        if surface is not None:  # the surface grains ringed
            ring = [Circle((a, z), rad) for a, z, rad, s in zip(xs, x[:, up], r, surface) if s]
            ax.add_collection(PatchCollection(ring, facecolor="none", edgecolor="#c00000", linewidth=1.5))
        ax.axhline(0.0, color="k", linewidth=1)
        ax.set_xlim(0, right)
        ax.set_ylim(-0.5, top)
        ax.set_aspect("equal")
        ax.set_xlabel("horizontal position x / σ_s (small-grain diameters)")
        ax.set_ylabel("height z / σ_s")
        if zoom:
            ax.set_title(panel, fontsize=10)
    fig.suptitle(f"{dim}D bed of N = {len(r)} grains at time t = {t:.6g}" + (" (side view)" if dim == 3 else "")
                 + "; small grains blue, large orange, fixed grains dark"
                 + (", surface grains (P4) ringed red" if surface is not None else "") + "; the plate at z = 0")
    fig.tight_layout()
    fig.savefig(out, dpi=150)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
