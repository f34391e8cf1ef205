#!/usr/bin/python3
"""Freezing quiet grains against v_q (benchmarks/freeze_sweep.sh): the wall time, and the change of each end-state
observable from the run without freezing as a fraction of the three seeds' spread of that observable (P7 and the
settle; the P5 run has no three-seed spread).

    plot_freeze.py [RESULTS_DIR]    reads freeze_sweep.csv, flow_performance.csv, settle_seeds.csv; writes
                                    freeze_sweep.png there
Needs matplotlib (Debian python3-matplotlib)."""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results_tables import fnum, rows_of  # noqa: E402


def spreads(d):
    """scene → {observable: max − min over the three seeds}"""
    flow = [r for r in rows_of(os.path.join(d, "flow_performance.csv"))
            if r["method"] == "auto" and r["round"] == "1" and r["theta_ratio"] == "0.8"]
    settle = rows_of(os.path.join(d, "settle_seeds.csv"))
    span = lambda rows, k: max(fnum(r[k]) for r in rows) - min(fnum(r[k]) for r in rows)
    return {"flow": {k: span(flow, k) for k in ("f_p", "u_g_mean", "contacts")},
            "settle": {k: span(settle, k) for k in ("bed_height", "packing", "contacts")}}


def main(argv):
    d = argv[1] if len(argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
    rows = rows_of(os.path.join(d, "freeze_sweep.csv"))
    spread = spreads(d)
    names = {"flow": "P7 flow response, Θ/Θ_c = 0.8 (MRI → IMEX)", "theta": "P5, one Θ = 0.3 run (MRI → IMEX)",
             "settle": "P2 settle after P1 (ERK → IMEX)"}
    labels = {"f_p": "f_p", "u_g_mean": "mean u_g", "contacts": "contacts", "bed_height": "bed height",
              "packing": "packing fraction"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {"flow": "tab:blue", "theta": "tab:green", "settle": "tab:red"}
    for scene in ("flow", "theta", "settle"):
        rs = [r for r in rows if r["scene"] == scene]
        base = next(r for r in rs if fnum(r["freeze_speed"]) == 0)
        on = sorted((r for r in rs if fnum(r["freeze_speed"]) > 0), key=lambda r: fnum(r["freeze_speed"]))
        v = [fnum(r["freeze_speed"]) for r in on]
        axes[0].plot(v, [fnum(r["wall_s"]) for r in on], "o-", color=colours[scene], label=names[scene])
        axes[0].axhline(fnum(base["wall_s"]), color=colours[scene], ls="--", lw=1,
                        label=f"the same without freezing ({fnum(base['wall_s']):.3g} s)")
        for k, marker in zip(spread.get(scene, {}), "sdv"):  # (P5: no three-seed spread measured)
            dev = [max(abs(fnum(r[k]) - fnum(base[k])) / spread[scene][k], 1e-4) for r in on]
            axes[1].plot(v, dev, marker + "-", color=colours[scene], label=f"{scene}: {labels[k]}")
    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    axes[0].set_xlabel("integrator.freeze_speed v_q [σ_s per time unit]")
    axes[0].set_ylabel("wall time [s]")
    axes[0].set_title("(a) cost")
    axes[0].legend(fontsize=7)
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].axhline(1.0, color="k", lw=1)
    smallest = min(fnum(r["freeze_speed"]) for r in rows if fnum(r["freeze_speed"]) > 0)
    axes[1].text(smallest, 1.25, "the three seeds' spread", fontsize=7)
    axes[1].set_xlabel("integrator.freeze_speed v_q [σ_s per time unit]")
    axes[1].set_ylabel("|change from v_q = 0| / the seeds' spread")
    axes[1].set_ylim(5e-5, 5.0)
    axes[1].set_title("(b) end state, P7 and settle (unchanged: drawn at 1e-4)")
    axes[1].legend(fontsize=7, ncol=2, loc="lower right")
    fig.suptitle("Freezing quiet grains: 2D N = 800, μ = 1, seed 1 (benchmarks/freeze_sweep.sh)", fontsize=10)
    fig.tight_layout()
    out = os.path.join(d, "freeze_sweep.png")
    fig.savefig(out, dpi=110)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
