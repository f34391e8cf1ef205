#!/usr/bin/python3
"""Time to rest: plot the rest reports of benchmarks/time_to_rest.sh and extrapolate the decay.

Usage: plot_rest.py OUTDIR [PNG_PREFIX]
Reads OUTDIR/{unvibrated,vibrated}_{2,3}d.h5.history.csv and writes PNG_PREFIX_2d.png and PNG_PREFIX_3d.png
(default OUTDIR/rest): |v|max, |w|max and |F|max against t (log scale), and the contacts at the Coulomb cap.
Prints one table row per bed: the time S(1e-10) held (or the state at the cap) and, for a bed not at rest,
when S would hold if the slowest of |v|max, |w|max, |F|max, |T|max kept decaying exponentially at the rate
fitted over the last 30% of the run (log-linear least squares); "never" if it is not decaying there, and no
estimate while |v|max > 1e-6 (grains still falling or rolling, no creep tail to fit).
"""
import csv
import math
import os
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import matplotlib
except ImportError as e:
    sys.exit(f"plot_rest.py: needs the Python module {e.name} (Debian packages: python3-matplotlib); run it with /usr/bin/python3")

matplotlib.use("Agg")
import matplotlib.pyplot as plt

TOL = 1e-10
BEDS = [("unvibrated", "P0 → P2", "#4c72b0"), ("vibrated", "P0 → P1 → P2", "#c44e52")]
# a bed continued beyond the script's cap (e.g. vibrated_3d_long, resumed from vibrated_3d) replaces its run


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    h = {k: [float(r[k]) for r in rows] for k in rows[0]}
    # a resumed run appends rows whose wall clock restarts at 0: make it cumulative
    offset, wall = 0.0, []
    for k, w in enumerate(h["wall_s"]):
        if k > 0 and w + offset < wall[-1]:
            offset = wall[-1]
        wall.append(w + offset)
    h["wall_s"] = wall
    return h


def extrapolate(t, y):
    """t at which y reaches TOL, fitting log y = a + b t over the last 30% of the run; inf if not decaying."""
    start = t[-1] - 0.3 * (t[-1] - t[0])
    pts = [(ti, math.log(yi)) for ti, yi in zip(t, y) if ti >= start and yi > 0]
    if y[-1] < TOL:
        return t[-1]
    if len(pts) < 3:
        return math.inf
    n = len(pts)
    mt = sum(p[0] for p in pts) / n
    ml = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mt) ** 2 for p in pts)
    b = sum((p[0] - mt) * (p[1] - ml) for p in pts) / sxx
    if b >= 0:
        return math.inf
    a = ml - b * mt
    return max(t[-1], (math.log(TOL) - a) / b)


def main(outdir, prefix):
    print("| bed | t at rest (or cap) | wall s | |v|max | |w|max | |F|max | at cap | contacts + plate | H | phi |"
          " S(1e-10) extrapolated |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for dim in (2, 3):
        fig, (ax, axc) = plt.subplots(2, 1, figsize=(9, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
        plotted = False
        for name, label, colour in BEDS:
            path = os.path.join(outdir, f"{name}_{dim}d_long.h5.history.csv")
            if not os.path.exists(path):
                path = os.path.join(outdir, f"{name}_{dim}d.h5.history.csv")
            if not os.path.exists(path):
                continue
            h = read(path)
            if not h:
                continue
            plotted = True
            t = h["t"]
            ax.semilogy(t, h["max_speed"], color=colour, label=f"{label}: |v|max")
            ax.semilogy(t, h["max_spin"], color=colour, linestyle="--", label=f"{label}: |ω|max")
            ax.semilogy(t, h["max_force"], color=colour, linestyle=":", label=f"{label}: |F|max")
            axc.plot(t, h["at_cap"], color=colour, label=label)
            at_rest = all(h[k][-1] < TOL for k in ("max_speed", "max_spin", "max_force", "max_torque"))
            t_s = max(extrapolate(t, h[k]) for k in ("max_speed", "max_spin", "max_force", "max_torque"))
            s = f"{t[-1]:.4g} (at rest)" if at_rest else f"{t[-1]:.4g} (cap)"
            settling = h["max_speed"][-1] > 1e-6  # grains still falling or rolling: no creep tail to fit
            ext = ("holds" if at_rest else "– (still settling)" if settling
                   else "never (not decaying)" if math.isinf(t_s) else "> 1e9" if t_s > 1e9 else f"≈ {t_s:.2g}")
            print(f"| {dim}D {label} | {s} | {h['wall_s'][-1]:.0f} | {h['max_speed'][-1]:.2e} | "
                  f"{h['max_spin'][-1]:.2e} | {h['max_force'][-1]:.2e} | {h['at_cap'][-1]:.0f} | "
                  f"{h['contacts'][-1]:.0f} + {h['plate_contacts'][-1]:.0f} | {h['bed_height'][-1]:.3f} | "
                  f"{h['packing_fraction'][-1]:.4f} | {ext} |")
        if not plotted:
            plt.close(fig)
            continue
        ax.axhline(TOL, color="k", linewidth=0.8)
        ax.text(0.01, TOL * 1.5, "S tolerance 1e-10", transform=ax.get_yaxis_transform(), fontsize=8)
        ax.set_ylabel("largest speed |v|, spin |ω| and force |F|\nover the mobile grains (σ_s = m_s = K = 1)")
        ax.set_title(f"{dim}D, N = 800, μ = 1, Verlet t_c/50: settling in fluid at rest (ν = 0.1)")
        ax.legend(fontsize=7, ncol=2)
        ax.grid(True, which="major", alpha=0.3)
        axc.set_ylabel("contacts at the\nCoulomb cap (sliding)")
        axc.set_xlabel("time t (units of √(m_s/K))")
        axc.legend(fontsize=7)
        axc.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(f"{prefix}_{dim}d.png", dpi=120)
        plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else os.path.join(sys.argv[1], "rest"))
