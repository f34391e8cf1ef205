#!/usr/bin/python3
"""The work-precision summary tables of benchmarks/RESULTS.md from the CSVs (accuracy.py): for each scene and target error
(1e-2, 1e-4, 1e-6 of err1) the cheapest point in RHS evaluations with status ok and err1 <= target (and, for
scenes with a reference, err1 >= 100x the reference disagreement, so that the error is resolved), and the
cheapest Verlet (E13a) point reaching the same target, with the ratios of RHS evaluations and wall time. Where
no Verlet point of the grid (dt >= t_c/500) reaches the target, Verlet's cost is extrapolated at first order
from its finest point (marked ≈).

    accuracy_table.py OUTDIR > table.md
    accuracy_table.py OUTDIR --per-eval     (median wall time per RHS evaluation, µs, per method family)

Standard library only. results_tables.py writes both tables into RESULTS.md (summary_lines, per_eval_lines)."""
import csv
import glob
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_accuracy import SHORT, FAMILY_LABEL  # noqa: E402


def fnum(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def label(r):
    m, t = r["method"], r["table"]
    s = FAMILY_LABEL.get(m, m) + (" " + SHORT.get(t, t) if t != "-" else "")
    if r.get("roots") == "1":
        s += " +roots"
    if r.get("linsol") == "spgmr":
        s += " SPGMR"
    if r["kind"] == "fixed":
        s += f" dt = t_c/{1 / fnum(r['dt_over_tc']):.0f}"
    else:
        s += f" rtol {fnum(r['setting']):.0e}"
    return s


def summary_lines(d):
    """The cheapest point per scene and target against the cheapest Verlet E13a point (markdown lines)."""
    out = []
    order = ["r1", "walton", "r5", "oblique", "pile2d_mu0", "pile2d_mu1", "pile3d_mu0", "pile3d_mu1",
             "flow2d", "flow3d"]
    files = {os.path.basename(p)[3:-4]: p for p in glob.glob(os.path.join(d, "wp_*.csv"))}
    out.append("| scene (err1) | target | cheapest method | RHS evals | wall s | cheapest Verlet E13a | RHS evals | wall s |"
               " RHS ratio Verlet/method | wall ratio Verlet/method |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for sc in [s for s in order if s in files]:
        rows = list(csv.DictReader(open(files[sc])))
        floor = max([fnum(r["ref_floor1"]) for r in rows if not math.isnan(fnum(r["ref_floor1"]))] or [0.0])
        ok = [r for r in rows if r["status"] == "ok" and fnum(r["err1"]) >= 100 * floor]
        for target in (1e-2, 1e-4, 1e-6):
            reach = [r for r in ok if fnum(r["err1"]) <= target]
            best = min(reach, key=lambda r: fnum(r["rhs_total"])) if reach else None
            vreach = [r for r in reach if r["method"] == "verlet"]
            vbest = min(vreach, key=lambda r: fnum(r["rhs_total"])) if vreach else None
            cells = [f"{sc} ({rows[0]['err1_name']})", f"{target:.0e}"]
            if best:
                cells += [label(best) + f" (err {fnum(best['err1']):.1e})", f"{fnum(best['rhs_total']):.0f}",
                          f"{fnum(best['wall_s_median']):.2g}"]
            else:
                cells += ["not reached", "–", "–"]
            if vbest:
                cells += [label(vbest) + f" (err {fnum(vbest['err1']):.1e})", f"{fnum(vbest['rhs_total']):.0f}",
                          f"{fnum(vbest['wall_s_median']):.2g}"]
                if best:
                    cells += [f"{fnum(vbest['rhs_total']) / fnum(best['rhs_total']):.2g}",
                              f"{fnum(vbest['wall_s_median']) / fnum(best['wall_s_median']):.2g}"]
                else:
                    cells += ["–", "–"]
            else:
                vs = sorted([r for r in ok if r["method"] == "verlet"], key=lambda r: fnum(r["rhs_total"]))
                if vs:
                    # Verlet is first order here (the dashpot's jump at contact onset/release, MODEL.md §10):
                    # extrapolate from the finest point with error ∝ dt ∝ 1/N. Where the observed order is below
                    # 1 (Walton, oblique), this underestimates Verlet's cost.
                    b = vs[-1]
                    f = fnum(b["err1"]) / target
                    n_x, w_x = fnum(b["rhs_total"]) * f, fnum(b["wall_s_median"]) * f
                    cells += [f"not reached (best {fnum(b['err1']):.1e} at dt = t_c/{1 / fnum(b['dt_over_tc']):.0f}); "
                              f"first-order extrapolation", f"≈{n_x:.2g}", f"≈{w_x:.2g}"]
                    if best:
                        cells += [f"≈{n_x / fnum(best['rhs_total']):.2g}", f"≈{w_x / fnum(best['wall_s_median']):.2g}"]
                    else:
                        cells += ["–", "–"]
                else:
                    cells += ["–"] * 5
            out.append("| " + " | ".join(cells) + " |")
    return out


def per_eval_lines(d):
    """Median wall time per RHS evaluation (µs) of each method family per scene (ok points with wall > 1 ms)."""
    import statistics
    fams = ["verlet", "verlet_continuous", "erk", "imex", "dirk"]
    out = ["| scene | " + " | ".join(FAMILY_LABEL[f] for f in fams) + " |", "|---|" + "---|" * len(fams)]
    for p in sorted(glob.glob(os.path.join(d, "wp_*.csv"))):
        rows = list(csv.DictReader(open(p)))
        cells = [rows[0]["scene"]]
        for f in fams:
            v = [1e6 * fnum(r["wall_s_median"]) / fnum(r["rhs_total"]) for r in rows
                 if r["method"] == f and r["status"] == "ok" and r.get("linsol", "-") != "spgmr" and r.get("roots") != "1"
                 and fnum(r["wall_s_median"]) > 1e-3]
            cells.append(f"{statistics.median(v):.3g}" if v else "–")
        out.append("| " + " | ".join(cells) + " |")
    return out


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[2] == "--per-eval":
        print("\n".join(per_eval_lines(sys.argv[1])))
    else:
        print("\n".join(summary_lines(sys.argv[1])))
