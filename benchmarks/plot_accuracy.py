#!/usr/bin/python3
"""Charts of the accuracy benchmark from the CSVs of accuracy.py.

    /usr/bin/python3 plot_accuracy.py OUTDIR      # every wp_*.csv and stability_*.csv in OUTDIR

wp_<scene>.png: error vs RHS evaluations, error vs wall time (and the secondary error vs RHS evaluations),
log-log; Verlet (E13a) as the black reference line; one colour per method family, one marker per table;
dashed = root events, SPGMR or the reduced KLU; failed points as x on the top edge (reason in the CSV); points within 100x
of the reference's own error are not drawn (counted in the title).
stability_<scene>.png: status of every fixed step (dt/t_c) and loose rtol."""
import csv
import glob
import math
import os
import sys

try:  # the charts need matplotlib; the label tables below do not (accuracy_table.py, results_tables.py import them)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: E402
    from matplotlib.lines import Line2D  # noqa: E402
    from matplotlib.patches import Patch  # noqa: E402
except ImportError:
    matplotlib = None

FAMILY_COLOUR = {"verlet": "black", "verlet_continuous": "0.55", "erk": "tab:blue", "imex": "tab:orange",
                 "dirk": "tab:green"}
FAMILY_LABEL = {"verlet": "Verlet E13a", "verlet_continuous": "Verlet E13b", "erk": "ERK", "imex": "IMEX ARK",
                "dirk": "DIRK"}
TABLE_MARKER = {"-": "o", "ARKODE_HEUN_EULER_2_1_2": "v", "ARKODE_BOGACKI_SHAMPINE_4_2_3": "^",
                "ARKODE_DORMAND_PRINCE_7_4_5": "s", "ARKODE_VERNER_8_5_6": "D", "ARKODE_ARK436L2SA_ERK_6_3_4": "P",
                "ARK324L2SA": "<", "ARK436L2SA": "P", "ARK548L2SA": ">", "ARKODE_ARK436L2SA_DIRK_6_3_4": "P",
                "ARKODE_KVAERNO_7_4_5": "*"}
SHORT = {"-": "", "ARKODE_HEUN_EULER_2_1_2": "Heun-Euler 2(1)", "ARKODE_BOGACKI_SHAMPINE_4_2_3": "Bogacki-Shampine 3(2)",
         "ARKODE_DORMAND_PRINCE_7_4_5": "Dormand-Prince 5(4)", "ARKODE_VERNER_8_5_6": "Verner 6(5)",
         "ARKODE_ARK436L2SA_ERK_6_3_4": "ARK436 ERK", "ARK324L2SA": "ARK324", "ARK436L2SA": "ARK436",
         "ARK548L2SA": "ARK548", "ARKODE_ARK436L2SA_DIRK_6_3_4": "ARK436 DIRK", "ARKODE_KVAERNO_7_4_5": "Kvaerno 7(4)5"}
ERR_LABEL = {"delta_traj_rel": "overlap error in contact, max |δ − δ_E44| / δ_max",
             "restitution_rel": "restitution error |e − e_exact| / e",
             "dvt_adw_rel": "tangential impulse error (E51) / μ(1+e)v0",
             "rebound_rel": "rebound speed error |v_z − e v0| / (e v0)",
             "sliding_rel": "sliding speed error (E52) / v0",
             "rolling_speed_rel": "rolling speed error |v̄ − 5/7 v0| / v∞",
             "pos_rms_max": "position error vs reference, max over t of RMS [σ_s]",
             "final_vel_rel": "final velocity error (v, aω), relative",
             "final_ke_rel": "final kinetic energy error, relative",
             "final_ug_rel": "final mean grain velocity ⟨u_g⟩ error, relative"}


TITLE = {"r1": "R1 head-on s–s collision (2D, e = 0.05)", "walton": "R4 Walton sliding impact (2D, μ = 0.5)",
         "r5": "R5 slide-to-roll (3D sphere, μ = 0.5)", "oblique": "oblique s–l collision, stick → slip (2D, μ = 0.5)",
         "pile2d_mu0": "2D 50-grain pile, μ = 0, t ≤ 14 t_c", "pile2d_mu1": "2D 50-grain pile, μ = 1, t ≤ 14 t_c",
         "pile3d_mu0": "3D 50-grain pile, μ = 0, t ≤ 14 t_c", "pile3d_mu1": "3D 50-grain pile, μ = 1, t ≤ 14 t_c",
         "flow2d": "2D settled N = 800 bed under flow, Θ = 0.5, t ≤ 20 t_c",
         "flow3d": "3D settled N = 800 bed under flow, Θ = 0.5, t ≤ 20 t_c"}


kMaxLabelledSeries = 6  # above this many series the first panel labels only each series' ends


def fnum(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def series_key(r):
    return (r["method"], r["table"], r.get("roots", "0"), r.get("linsol", "-"))


def series_label(k):
    m, t, roots, ls = k
    lab = FAMILY_LABEL.get(m, m) + (" " + SHORT.get(t, t) if t != "-" else "")
    if roots == "1":
        lab += " +roots"
    if ls == "spgmr":
        lab += " SPGMR"
    if ls == "klu_reduced":
        lab += " reduced KLU"
    return lab


def setting_label(r):
    """A point's step, t_c/n for a fixed step, or its rtol for an adaptive one."""
    if r["kind"] == "fixed":
        return f"t_c/{1 / fnum(r['dt_over_tc']):.3g}"
    return f"rtol {fnum(r['setting']):.0e}"


def wp_chart(path):
    rows = list(csv.DictReader(open(path)))
    scene = rows[0]["scene"]
    e1n, e2n = rows[0]["err1_name"], rows[0]["err2_name"]
    floors = [fnum(r["ref_floor1"]) for r in rows if not math.isnan(fnum(r["ref_floor1"]))]
    floors2 = [fnum(r["ref_floor2"]) for r in rows if not math.isnan(fnum(r["ref_floor2"]))]
    floor1 = max(floors) if floors else 0.0
    floor2 = max(floors2) if floors2 else 0.0
    fig, axes = plt.subplots(1, 3, figsize=(17, 6.2))
    work = "work: right-hand-side evaluations (explicit + implicit)"
    panels = [("rhs_total", "err1", floor1, work, e1n, "error against work"),
              ("wall_s_median", "err1", floor1, "wall time [s] (median of the repeats)", e1n, "error against wall time"),
              ("rhs_total", "err2", floor2, work, e2n, "second error measure against work")]
    dropped = 0
    handles = {}
    for ax, (xk, ek, floor, xl, en, panel_title) in zip(axes, panels):
        ax.set_title(panel_title, fontsize=10)
        groups = {}
        for r in rows:
            groups.setdefault(series_key(r), []).append(r)
        fails_x = []
        for k, rs in groups.items():
            m, t, roots, ls = k
            good = []
            for r in rs:
                x, e = fnum(r[xk]), fnum(r[ek])
                if r["status"] != "ok":
                    if not math.isnan(x) and x > 0:
                        fails_x.append((x, FAMILY_COLOUR.get(m, "red")))
                    continue
                if not (e > 0) or (floor > 0 and e < 100 * floor):
                    if ek == "err1" and xk == "rhs_total":
                        dropped += 1
                    continue
                good.append((fnum(r["setting"]), x, e, setting_label(r)))
            good.sort()
            if not good:
                continue
            ls_style = "--" if (roots == "1" or ls in ("spgmr", "klu_reduced")) else "-"
            lw = 2.2 if m == "verlet" else 1.2
            h, = ax.plot([g[1] for g in good], [g[2] for g in good], ls_style, color=FAMILY_COLOUR.get(m, "red"),
                         marker=TABLE_MARKER.get(t, "o"), ms=6, lw=lw, mfc="none" if ls_style == "--" else None,
                         zorder=5 if m == "verlet" else 3)
            handles[series_label(k)] = h
            if ax is axes[0]:  # each point's step (dt as a fraction of t_c) or tolerance (rtol), in the first panel;
                # with many series only each one's two ends, so that the labels stay legible
                ends_only = len(groups) > kMaxLabelledSeries
                for g in (good if not ends_only or len(good) <= 2 else [good[0], good[-1]]):
                    ax.annotate(g[3], (g[1], g[2]), textcoords="offset points", xytext=(4, 3), fontsize=6,
                                color=FAMILY_COLOUR.get(m, "red"))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xl)
        ax.set_ylabel(ERR_LABEL.get(en, en))
        ax.grid(True, which="major", alpha=0.3)
        if floor > 0:
            ax.axhline(100 * floor, color="red", lw=0.8, ls=":")
            ax.text(0.01, 100 * floor, " 100× the reference's own error", color="red", fontsize=7, va="bottom",
                    transform=ax.get_yaxis_transform())
        if fails_x:
            y_top = ax.get_ylim()[1]
            for x, c in fails_x:
                ax.plot([x], [y_top], "x", color=c, ms=8, mew=2, clip_on=False)
    nfail = sum(1 for r in rows if r["status"] != "ok")
    failed = (f"{nfail} failed run{'s' if nfail > 1 else ''} marked x on the top edge" if nfail else "no run failed")
    hidden = (f"{dropped} run{'s' if dropped > 1 else ''} more accurate than 100× the reference's own error not shown"
              if dropped
              else "every run shown")
    labelled = ("labels: each series' coarsest and finest dt or rtol" if len({series_key(r) for r in rows}) >
                kMaxLabelledSeries else "labels: fixed step dt or rtol")
    fig.suptitle(f"{TITLE.get(scene, scene)}: error against cost for each integrator\n"
                 f"{len(rows)} runs, lower left is better; {failed}; {hidden}; {labelled}",
                 fontsize=11)
    labels = sorted(handles, key=lambda s: (not s.startswith("Verlet"), s))
    fails = Line2D([], [], marker="x", ls="none", color="k", mew=2, label="failed (see CSV)")
    fig.legend([handles[l] for l in labels] + [fails], labels + ["failed (see CSV)"], loc="lower center",
               ncol=6, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 0.93))
    out = path[:-4] + ".png"
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


STATUS_COLOUR = {"accurate": "#4caf50", "rough": "#c5e1a5", "garbage": "#ffd54f", "through": "#e53935", "rhs-refused": "#f48fb1", "blow-up": "#8e0000",
                 "non-finite": "#212121", "newton-failure": "#8e24aa", "too-much-work": "#795548",
                 "error-test-failure": "#ff9800", "error": "#9e9e9e"}


def status_of(r):
    if r["status"] == "ok":
        e = fnum(r["err1"])
        return "accurate" if e < 1e-2 else "rough" if e < 1 else "garbage"
    return r["status"]


def stability_chart(path):
    rows = list(csv.DictReader(open(path)))
    scene = rows[0]["scene"]
    fixed = [r for r in rows if r["kind"] == "fixed"]
    adapt = [r for r in rows if r["kind"] == "adaptive"]
    fig, axes = plt.subplots(1, 2, figsize=(16, 5.2), gridspec_kw=dict(width_ratios=[1.6, 1]))
    for ax, rs, xkey, xlab in ((axes[0], fixed, "dt_over_tc", "fixed step size as a fraction of the contact time, dt / t_c"),
                               (axes[1], adapt, "setting", "relative tolerance of the adaptive step, rtol")):
        names = []
        for r in rs:
            n = series_label(series_key(r)) + (" fixed" if r["kind"] == "fixed" and r["method"] == "erk" else "")
            r["_n"] = n
            if n not in names:
                names.append(n)
        xs = sorted({fnum(r[xkey]) for r in rs})
        for r in rs:
            i, j = names.index(r["_n"]), xs.index(fnum(r[xkey]))
            st = status_of(r)
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color=STATUS_COLOUR.get(st, "white")))
            e = fnum(r["err1"])
            txt = f"{e:.0e}" if r["status"] == "ok" else {"through": "thru", "rhs-refused": "refus", "blow-up": "blow", "non-finite": "nan",
                                                          "newton-failure": "Newt", "too-much-work": "work"}.get(
                r["status"], r["status"][:5])
            ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                    color="white" if st in ("through", "blow-up", "non-finite", "newton-failure") else "black")
        ax.set_xlim(-0.5, len(xs) - 0.5)
        ax.set_ylim(len(names) - 0.5, -0.5)
        ax.set_xticks(range(len(xs)))
        ax.set_xticklabels([f"{x:g}" for x in xs], fontsize=8)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names, fontsize=8)
        ax.set_xlabel(xlab)
    extra = {"accurate": " (err < 1e-2)", "rough": " (1e-2 ≤ err < 1)", "garbage": " (bounded, err ≥ 1)",
             "through": " (overlap > 0.5 σ_s)", "blow-up": " (KE > 10 KE0)",
             "rhs-refused": " (stage overlap > 0.5 or moved > skin/2)"}
    legend = [Patch(color=c, label=s + extra.get(s, "")) for s, c in STATUS_COLOUR.items()]
    fig.legend(handles=legend, loc="lower center", ncol=5, fontsize=8, frameon=False)
    what = ("restitution error |e − e_exact| / e" if scene == "r1"
            else "RMS position error at t = 14 t_c against the reference [σ_s]")
    fig.suptitle(f"{TITLE.get(scene, scene)}: stability map, one cell per run (only the final state sampled)\n"
                 f"colour = bounded and how accurate, or why it failed; text = {what}, or the failure", fontsize=11)
    fig.tight_layout(rect=(0, 0.13, 1, 0.92))
    out = path[:-4] + ".png"
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def main():
    if matplotlib is None:
        sys.exit("plot_accuracy.py: needs the Python module matplotlib (Debian package python3-matplotlib); "
                 "run it with /usr/bin/python3")
    d = sys.argv[1]
    for p in sorted(glob.glob(os.path.join(d, "wp_*.csv"))):
        print(wp_chart(p))
    for p in sorted(glob.glob(os.path.join(d, "stability_*.csv"))):
        print(stability_chart(p))


if __name__ == "__main__":
    main()
