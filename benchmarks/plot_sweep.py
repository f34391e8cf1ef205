#!/usr/bin/python3
"""Figures of a sweep (`demark sweep`): from its tables (table.csv, means.csv, manifest.csv) and its jobs' outputs
(<flow>.series.csv, <fgc>.fgc.csv), one PNG of nine panels:

  u_g(t) of every flow phase; the running mean <u_g> against T_w; <u_g>/v_f0 against Theta/Theta_c; <u_g>* against
  alpha; M(Theta) of the fgc phases; M_c(alpha) with the fit -M_ac cos(alpha) + M_dc; Delta M_c^+-; Delta<phi>
  against Theta_p/Theta_c; the histogram of F_gc/F0 - 1.

Panels the sweep has no data for say so. Error bars are the standard errors over the seeds (means.csv); small dots
are single beds. Colours are the groups of the non-seed axes.

Usage: plot_sweep.py SWEEP_DIR [PNG]   (default SWEEP_DIR/sweep.png)
"""
import csv
import glob
import math
import os
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import matplotlib
    import numpy as np
except ImportError as e:
    sys.exit(f"plot_sweep.py: needs the Python module {e.name} (python3-matplotlib, python3-numpy); "
             "run it with /usr/bin/python3")
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def num(row, key):
    try:
        return float(row.get(key, ""))
    except ValueError:
        return math.nan


def phases(table, suffix):
    """The phase names of the table's columns '<phase>.<suffix>', in order."""
    return [c[:-len(suffix) - 1] for c in table[0] if c.endswith("." + suffix)] if table else []


def main():
    root = sys.argv[1]
    png = sys.argv[2] if len(sys.argv) > 2 else os.path.join(root, "sweep.png")
    table = read_csv(os.path.join(root, "table.csv"))
    means = read_csv(os.path.join(root, "means.csv"))
    manifest = {r["job"]: r for r in read_csv(os.path.join(root, "manifest.csv"))}
    axes = [k for k in next(iter(manifest.values())) if k not in ("job", "directory", "hash")]
    group_axes = [a for a in axes if a != "bed.seed"]
    label = lambda row: ", ".join(f"{a.split('.')[-1]} = {row[a]}" for a in group_axes) or "all beds"
    groups = sorted({label(r) for r in table})
    colour = {g: plt.cm.tab10(k % 10) for k, g in enumerate(groups)}
    done = [r for r in table if r["state"] == "done"]
    flows, fgcs = phases(table, "u_g_mean"), phases(table, "M_c_0")
    compactions, conditions = phases(table, "delta_phi"), phases(table, "theta_p")
    theta_c = phases(table, "first_failing") or fgcs  # where Θ_c is recorded: theta-c, else the fgc phases

    fig, ax = plt.subplots(3, 3, figsize=(15, 13))
    ax = ax.ravel()
    styles = ["-", "--", ":", "-."]

    def none(a, what):
        a.text(0.5, 0.5, f"no {what} in this sweep", ha="center", va="center", transform=a.transAxes)

    # (a) u_g(t), (b) the running mean against T_w, from the series of every flow phase
    for r in done:
        d = manifest[r["job"]]["directory"]
        for k, p in enumerate(flows):
            files = glob.glob(os.path.join(d, f"*_{p}.series.csv"))
            if not files:
                continue
            s = read_csv(files[0])
            t = np.array([float(x["t"]) for x in s])
            u = np.array([float(x["u_g"]) for x in s])
            kw = dict(color=colour[label(r)], ls=styles[k % 4], lw=0.8)
            ax[0].plot(t, u, **kw)
            if len(t) > 1:  # trapezoids from t = 0, u_g(0) = 0 (the phase starts from rest)
                tt, uu = np.concatenate([[0.0], t]), np.concatenate([[0.0], u])
                ax[1].plot(t, np.cumsum(0.5 * (uu[1:] + uu[:-1]) * np.diff(tt)) / t, **kw)
    for a, y in ((ax[0], "u_g(t)  [σ_s/t.u.]"), (ax[1], "⟨u_g⟩ over [0, T_w]  [σ_s/t.u.]")):
        a.set_xlabel("time since the phase's start, T_w  [t.u.]" if a is ax[1] else "t since the phase's start  [t.u.]")
        a.set_ylabel(y)
        for k, p in enumerate(flows):
            a.plot([], [], "k", ls=styles[k % 4], label=p)
        if flows:
            a.legend(fontsize=8)
    ax[0].set_title("(a) surface velocity u_g(t) (E34)")
    ax[1].set_title("(b) ⟨u_g⟩ against the window T_w (E35)")

    # (c) <u_g>/v_f0 against Θ/Θ_c, beds and means ± standard errors
    for k, p in enumerate(flows):
        mk = "osd^"[k % 4]
        for r in done:
            ax[2].plot(num(r, f"{p}.theta") / num(r, f"{p}.theta_c"), num(r, f"{p}.u_g_mean_over_v_f0"), mk, ms=3,
                       color=colour[label(r)], alpha=0.5)
        for m in means:
            ax[2].errorbar(num(m, f"{p}.theta.mean") / num(m, f"{p}.theta_c.mean"),
                           num(m, f"{p}.u_g_mean_over_v_f0.mean"), yerr=num(m, f"{p}.u_g_mean_over_v_f0.sem"),
                           fmt=mk, color=colour[label(m)], capsize=3, label=f"{p}, {label(m)}")
    ax[2].set_xlabel("Θ/Θ_c")
    ax[2].set_ylabel("⟨u_g⟩/v_f0")
    ax[2].set_title("(c) flow response against Θ/Θ_c")
    ax[2].legend(fontsize=7) if flows else none(ax[2], "flow phase")

    # (d) <u_g>* against α (the flow phases with a reference)
    starred = [p for p in flows if table and f"{p}.u_g_star" in table[0]]
    for m in means:
        pts = sorted((num(m, f"{p}.alpha_deg.mean"), num(m, f"{p}.u_g_star.mean"), num(m, f"{p}.u_g_star.sem"))
                     for p in starred)
        if pts:
            a_, y_, e_ = zip(*pts)
            ax[3].errorbar(a_, y_, yerr=e_, fmt="o-", color=colour[label(m)], capsize=3, label=label(m))
    for r in done:
        for p in starred:
            ax[3].plot(num(r, f"{p}.alpha_deg"), num(r, f"{p}.u_g_star"), ".", color=colour[label(r)], alpha=0.5)
    ax[3].axhline(1.0, color="grey", lw=0.5)
    ax[3].set_xlabel("flow direction α  [°]")
    ax[3].set_ylabel("⟨u_g⟩* = ⟨u_g⟩(conditioned, α)/⟨u_g⟩(control, 0°)")
    ax[3].set_title("(d) ⟨u_g⟩* against α")
    ax[3].legend(fontsize=8) if starred else none(ax[3], "flow phase with a reference")

    # (e) M(Θ) at α = 0 from the grains' Θ_gc (fgc.csv), one curve per bed and fgc phase
    grid = np.linspace(0.0, 2.0, 401)
    for r in done:
        d = manifest[r["job"]]["directory"]
        for k, p in enumerate(fgcs):
            files = glob.glob(os.path.join(d, f"*_{p}.fgc.csv"))
            if files:
                tgc = np.array([float(x["theta_gc"]) for x in read_csv(files[0]) if float(x["alpha_deg"]) == 0.0])
                ax[4].plot(grid, [(th > tgc).mean() for th in grid], color=colour[label(r)], ls=styles[k % 4], lw=0.8)
        if theta_c:
            ax[4].axvline(num(r, f"{theta_c[0]}.theta_c"), color=colour[label(r)], lw=0.4, alpha=0.6)
    for k, p in enumerate(fgcs):
        ax[4].plot([], [], "k", ls=styles[k % 4], label=p)
    ax[4].set_xlabel("Θ  (thin vertical lines: Θ_c of each bed)")
    ax[4].set_ylabel("M(Θ) = fraction of surface grains with Θ > Θ_gc")
    ax[4].set_title("(e) mobility M(Θ) at α = 0° (E38)")
    ax[4].legend(fontsize=8) if fgcs else none(ax[4], "fgc phase")

    # (f) M_c(α) with the fit −M_ac cos α + M_dc (E39), (g) ΔM_c^± (T11)
    alphas = sorted({float(c.split(".M_c_")[1]) for c in (table[0] if table else []) if ".M_c_" in c})
    aa = np.linspace(0, 180, 181)
    for k, p in enumerate(fgcs):
        for m in means:
            y = [num(m, f"{p}.M_c_{a:g}.mean") for a in alphas]
            e = [num(m, f"{p}.M_c_{a:g}.sem") for a in alphas]
            ax[5].errorbar(alphas, y, yerr=e, fmt="os"[k % 2], color=colour[label(m)], capsize=3,
                           label=f"{p}, {label(m)}")
            ax[5].plot(aa, -num(m, f"{p}.M_ac.mean") * np.cos(np.radians(aa)) + num(m, f"{p}.M_dc.mean"),
                       color=colour[label(m)], ls=styles[k % 4], lw=0.8)
    ax[5].set_xlabel("flow direction α  [°]")
    ax[5].set_ylabel("M_c(α) = M(Θ_c)")
    ax[5].set_title("(f) M_c(α) and the fit −M_ac cos α + M_dc")
    ax[5].legend(fontsize=7) if fgcs else none(ax[5], "fgc phase")
    ref = [p for p in fgcs if table and f"{p}.delta_M_c_plus" in table[0]]
    x = np.arange(len(means))
    for k, (sign, key) in enumerate((("+ (α = 0°)", "delta_M_c_plus"), ("− (α = 180°)", "delta_M_c_minus"))):
        for p in ref:
            ax[6].bar(x + 0.38 * k, [num(m, f"{p}.{key}.mean") for m in means], 0.36,
                      yerr=[num(m, f"{p}.{key}.sem") for m in means], capsize=3, label=f"ΔM_c{sign}, {p}")
    ax[6].set_xticks(x + 0.19, [label(m) for m in means], fontsize=8)
    ax[6].axhline(0.0, color="grey", lw=0.5)
    ax[6].set_ylabel("ΔM_c^± = M_c(conditioned) − M_c(control)")
    ax[6].set_title("(g) ΔM_c^± (T11)")
    ax[6].legend(fontsize=8) if ref else none(ax[6], "fgc phase with a reference")

    # (h) Δ<φ> against Θ_p/Θ_c
    ratio = f"{conditions[0]}.theta_ratio" if conditions else ""  # Θ_p/Θ_c as the condition phase recorded it
    for p in compactions:
        for r in done:
            ax[7].plot(num(r, ratio), num(r, f"{p}.delta_phi"), ".", color=colour[label(r)], alpha=0.5)
        for m in means:
            ax[7].errorbar(num(m, ratio + ".mean"), num(m, f"{p}.delta_phi.mean"), yerr=num(m, f"{p}.delta_phi.sem"),
                           fmt="o", color=colour[label(m)], capsize=3, label=label(m))
    ax[7].axhline(0.0, color="grey", lw=0.5)
    ax[7].set_xlabel("Θ_p/Θ_c of the conditioning")
    ax[7].set_ylabel("Δ⟨φ⟩ of the surface (E40)")
    ax[7].set_title("(h) surface compaction Δ⟨φ⟩")
    ax[7].legend(fontsize=8) if compactions else none(ax[7], "compaction phase")

    # (i) histogram of F_gc/F⁰ − 1 over every bed, grain and direction where both are finite
    n_hist = 0
    for k, p in enumerate(fgcs):
        vals = []
        for r in done:
            for f in glob.glob(os.path.join(manifest[r["job"]]["directory"], f"*_{p}.fgc.csv")):
                vals += [v for v in (float(x["F_gc_over_F0_minus_1"]) for x in read_csv(f)) if math.isfinite(v)]
        if vals:
            ax[8].hist(vals, bins=30, histtype="step", lw=1.2, label=f"{p} (n = {len(vals)})")
            n_hist += 1
    ax[8].set_xlabel("F_gc/F⁰ − 1  (DEM F_gc against the frictionless F⁰, §9)")
    ax[8].set_yscale("log")  # the few grains far above F⁰ would not show otherwise
    ax[8].set_ylabel("grains × directions")
    ax[8].set_title("(i) F_gc/F⁰ − 1 where both are finite")
    ax[8].legend(fontsize=8) if n_hist else none(ax[8], "finite F_gc/F⁰ − 1")

    n_failed = sum(r["state"] != "done" for r in table)
    fig.suptitle(f"sweep {os.path.basename(os.path.abspath(root))}: {len(done)} beds done"
                 + (f", {n_failed} not done (left out)" if n_failed else "") + "; error bars: standard errors over seeds")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    print(png)


if __name__ == "__main__":
    main()
