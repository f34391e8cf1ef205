#!/usr/bin/python3
"""The tables of benchmarks/RESULTS.md, written from the committed files in benchmarks/results.

Each table sits in RESULTS.md between `<!-- table:NAME -->` and `<!-- end -->`; this script is the only writer.

    results_tables.py                  print every table (with its markers)
    results_tables.py --write [MD]     rewrite the tables in MD (default benchmarks/RESULTS.md) in place
    results_tables.py --check [MD]     exit 1, with a diff, if a table in MD differs from what this prints
                                       (ctest `results_tables`)
    results_tables.py --results DIR    read the results from DIR (default: benchmarks/results next to this file)

Standard library only. A CSV may start with comment lines (`# ...`: the command that produced it)."""
import csv
import difflib
import math
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import accuracy_table  # noqa: E402
from plot_accuracy import FAMILY_LABEL, SHORT  # noqa: E402  (labels only; matplotlib not needed)


def fnum(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def rows_of(path):
    """The rows of a CSV, skipping leading comment lines."""
    with open(path) as f:
        lines = [line for line in f if not line.startswith("#")]
    return list(csv.DictReader(lines))


def md(header, rows, align=None):
    """A markdown table: header cells, rows of cells; align = string of 'l'/'r' per column."""
    align = align or "l" * len(header)
    sep = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
    return ["| " + " | ".join(header) + " |", sep] + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def g3(x):
    return f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def thousands(x):
    return f"{int(round(fnum(x))):,}"


# --- accuracy against cost -------------------------------------------------------------------------------------

def wp_summary(d):
    return accuracy_table.summary_lines(d)


def wp_per_eval(d):
    return accuracy_table.per_eval_lines(d)


# --- stability -------------------------------------------------------------------------------------------------

def series(r):
    lab = FAMILY_LABEL.get(r["method"], r["method"]) + (" " + SHORT.get(r["table"], r["table"]) if r["table"] != "-" else "")
    return lab


def stability(d, scene):
    """Per method: the largest fixed step (or rtol) up to which every run stays bounded, and what happens next."""
    rows = rows_of(os.path.join(d, f"stability_{scene}.csv"))
    out = []
    for kind, key, what in (("fixed", "dt_over_tc", "dt / t_c"), ("adaptive", "setting", "rtol")):
        names = []
        for r in rows:
            if r["kind"] == kind and series(r) not in names:
                names.append(series(r))
        for n in names:
            rs = sorted([r for r in rows if r["kind"] == kind and series(r) == n], key=lambda r: fnum(r[key]))
            bounded, accurate, first_fail = None, None, None
            still_accurate = True
            for r in rs:
                if r["status"] != "ok":
                    first_fail = r
                    break
                bounded = r
                still_accurate = still_accurate and fnum(r["err1"]) < 1e-2
                if still_accurate:
                    accurate = r
            acc = f"{fnum(accurate[key]):g}" if accurate else "–"
            last = (f"{fnum(bounded[key]):g} (error {fnum(bounded['err1']):.1e})" if bounded else "–")
            fail = (f"{first_fail['status']} at {fnum(first_fail[key]):g}" if first_fail else "none in the grid")
            fixed_erk = kind == "fixed" and rs[0]["method"] == "erk"
            out.append([n + (" (fixed step)" if fixed_erk else ""), what, acc, last, fail])
    return md(["method", "setting", "error < 1e-2 at every setting up to", "every run bounded up to", "first failure"], out)


def stability_r1(d):
    return stability(d, "r1")


def stability_pile2d_mu1(d):
    return stability(d, "pile2d_mu1")


# --- long settles ----------------------------------------------------------------------------------------------

def settle_label(r):
    kv = dict(p.split("=", 1) for p in r.get("settings", "").split()) if r.get("settings") else {}
    method = kv.get("method", r["integrator"].split(":")[0])
    if method.startswith("verlet") and kv.get("handover_method", "none") == "none":
        return "Verlet dt = t_c/50"

    def rt(x):
        m, e = f"{float(x):e}".split("e")
        return f"{float(m):g}e{int(e)}"
    # handover_table "" and handover_rtol 0 mean the run's own table and rtol (docs/config-keys.md)
    handover_rtol = kv['rtol'] if float(kv.get('handover_rtol') or 0) == 0 else kv['handover_rtol']
    tail = (f"IMEX {kv.get('handover_table') or kv.get('table')} rtol {rt(handover_rtol)}"
            if kv.get("handover_method", "none") != "none" else f"IMEX {kv.get('table')} rtol {rt(kv['rtol'])}")
    if kv.get("lsetup_frequency", "1") != "1":
        tail += f", lsetup_frequency {kv['lsetup_frequency']}"
    if kv.get("handover_method", "none") == "none":
        return tail
    first = ("Verlet dt = t_c/50" if method.startswith("verlet") else
             f"ERK {SHORT.get(kv.get('table'), kv.get('table'))} rtol {rt(kv['rtol'])}")
    return f"{first} → {tail} (hand-over at \\|v\\|max < {rt(kv['handover_speed'])})"


def seed_of(r):
    last = r["run"].rsplit("_", 1)[-1]
    return last[1:] if last[:1] == "s" and last[1:].isdigit() else ""


def settle_rows(d, csv_name, scene, verlet_ref=None):
    rows = [r for r in rows_of(os.path.join(d, csv_name)) if r["run"].startswith(scene + "_")]
    rows.sort(key=lambda r: (seed_of(r), r["integrator"] != "verlet", -fnum(r["wall_s"])))
    verlet = {seed_of(r): fnum(r["wall_s"]) for r in rows if r["integrator"] == "verlet"}
    out = []
    for r in rows:
        t = fnum(r["t_reached"])
        reached = f"{t:,.0f} (at rest)" if r["at_rest"] == "True" else f"{t:,.0f} (cap)"
        parts = ""
        if r.get("verlet_wall_time_s"):
            parts = f"Verlet to t = {fnum(r['handover_time']):,.0f} in {fnum(r['verlet_wall_time_s']):.1f} s, then "
        elif r.get("erk_wall_time_s"):
            parts = f"ERK to t = {fnum(r['handover_time']):,.0f} in {fnum(r['erk_wall_time_s']):.1f} s, then "
        steps = thousands(r["steps"]) + " steps"
        ref = verlet.get(seed_of(r))
        ratio = f"{ref / fnum(r['wall_s']):.3g}" if ref and r["integrator"] != "verlet" else ("1" if r["integrator"] == "verlet" else "–")
        out.append([settle_label(r), seed_of(r) or "–", reached, f"{fnum(r['wall_s']):.3g}", parts + steps,
                    f"{r['contacts']} + {r['plate_contacts']}", r["H"], r["phi"], f"{fnum(r['v_max']):.3g}", ratio])
    return md(["run", "seed", "t reached", "wall s", "work", "contacts + plate", "H", "φ", "\\|v\\|max",
               "Verlet wall / this wall"], out, "llrrlrrrrr")


def long_settle_c(d):
    return settle_rows(d, "long_settle_v4.csv", "c")


def long_settle_a(d):
    return settle_rows(d, "long_settle_v4.csv", "a")


def long_settle_a_erk(d):
    return settle_rows(d, "long_settle_a_v5.csv", "a")


def imex_tables(d):
    """The table and rtol scan on the creep tail (quick span): steps and Newton failures per setting."""
    rows = [r for r in rows_of(os.path.join(d, "long_settle_quick.csv"))
            if r["run"].startswith("c_") and not r["run"].endswith("_run2")]
    out = []
    names = {"c_imex436": "IMEX ARK436L2SA rtol 1e-4", "c_imex_rtol1e-3": "IMEX ARK436L2SA rtol 1e-3",
             "c_imex_ark324": "IMEX ARK324L2SA rtol 1e-4", "c_imex_ark437": "IMEX ARK437L2SA rtol 1e-4",
             "c_imex_ark548": "IMEX ARK548L2SAb rtol 1e-4", "c_imex_ark548_rtol1e-5": "IMEX ARK548L2SAb rtol 1e-5",
             "c_imex_ark548_rtol1e-6": "IMEX ARK548L2SAb rtol 1e-6",
             "c_imex_ark548_1e-5_lsetup20": "IMEX ARK548L2SAb rtol 1e-5, lsetup_frequency 20",
             "c_dirk": "DIRK ARK436L2SA rtol 1e-4", "c_dirk_ark548": "DIRK ARK548L2SAb rtol 1e-4",
             "c_verlet": "Verlet dt = t_c/50"}
    for r in rows:
        if r["run"] not in names:
            continue
        v = r["integrator"] == "verlet"
        out.append([names[r["run"]], thousands(r["steps"]), "–" if v else r["error_test_failures"],
                    "–" if v else r["newton_conv_failures"], "–" if v else r["lin_setups"], f"{fnum(r['v_max']):.4g}"])
    return md(["run", "steps", "error-test failures", "Newton convergence failures", "Newton matrices",
               "\\|v\\|max at the end"], out, "lrrrrr")


def time_to_rest(d):
    out = []
    for name, label in (("rest_unvibrated_2d", "2D P0 → P2"), ("rest_vibrated_2d", "2D P0 → P1 → P2"),
                        ("rest_unvibrated_3d", "3D P0 → P2"), ("rest_vibrated_3d", "3D P0 → P1 → P2")):
        last = rows_of(os.path.join(d, name + ".history.csv"))[-1]
        rest = max(fnum(last[k]) for k in ("max_force", "max_torque", "max_speed", "max_spin")) < 1e-10
        t = fnum(last["t"])
        out.append([label, f"**{t:,.0f}** (at rest)" if rest else f"{t:g} (cap)", f"{fnum(last['max_speed']):.3g}",
                    f"{fnum(last['max_spin']):.3g}", f"{fnum(last['max_force']):.3g}", last["at_cap"],
                    f"{last['contacts']} + {last['plate_contacts']}", f"{fnum(last['bed_height']):.4g}",
                    f"{fnum(last['packing_fraction']):.4g}"])
    return md(["bed", "t at rest (or cap)", "\\|v\\|max", "\\|ω\\|max", "\\|F\\|max", "contacts at the Coulomb cap",
               "contacts + plate", "H", "φ"], out, "lrrrrrrrr")


# --- implicit solvers against N --------------------------------------------------------------------------------

def scaling_rows(path):
    """Rows of implicit_scaling.sh output: whitespace columns under a header line (numbers right-aligned to their
    header; a column a solver does not have is blank), one header per block; '#' and blank lines end a block.
    Returns the blocks, each a list of dicts."""
    blocks, header, cur = [], None, []
    for line in open(path):
        if line.startswith("#") or not line.strip():
            if cur:
                blocks.append(cur)
            cur, header = [], None
            continue
        tokens = [(m.group(), m.end()) for m in re.finditer(r"\S+", line)]
        if tokens[0][0] == "bed":
            if cur:
                blocks.append(cur)
            header, cur = tokens, []
            continue
        r = {header[i][0]: tokens[i][0] for i in range(4)}  # bed, dim, N, solver: left to right
        for value, end in tokens[4:]:  # the rest by the header whose right edge is nearest
            name = min(header[4:], key=lambda h: abs(h[1] - end))[0]
            r[name] = value
        cur.append(r)
    if cur:
        blocks.append(cur)
    return blocks


def steps_newton(k, g):
    """steps / Newton iterations of the two solvers' runs, once where they agree"""
    if k and g and (k["steps"], k["newton"]) != (g["steps"], g["newton"]):
        return f"{k['steps']} / {k['newton']} (GMRES {g['steps']} / {g['newton']})"
    r = k or g
    return f"{r['steps']} / {r['newton']}"


def implicit_scaling(d):
    """klu_reduced and gmres_reduced per N: the first run of each (bed, solver) is the current build's."""
    first = {}
    for block in scaling_rows(os.path.join(d, "implicit_scaling_compiled_ops.txt")):
        for r in block:
            first.setdefault((r["bed"], r["solver"]), r)
    beds = []
    for (bed, _solver) in first:
        if bed not in beds:
            beds.append(bed)
    beds.sort(key=lambda b: (int(first.get((b, "gmres_reduced"), first.get((b, "klu_reduced")))["dim"]),
                             int(first.get((b, "gmres_reduced"), first.get((b, "klu_reduced")))["N"])))
    out = []
    for bed in beds:
        k, g = first.get((bed, "klu_reduced")), first.get((bed, "gmres_reduced"))
        any_r = k or g

        def per_newton(r):
            return fnum(r["step_ms"]) * fnum(r["steps"]) / fnum(r["newton"]) if r else math.nan

        def cell(r, key, fmt):
            return fmt(fnum(r[key])) if r else "not run"
        out.append([any_r["dim"], f"{int(any_r['N']):,}",
                     steps_newton(k, g),
                     cell(k, "step_ms", g3), cell(g, "step_ms", g3),
                     g3(per_newton(k)) if k else "–", g3(per_newton(g)) if g else "–",
                     f"{fnum(k['lu_nnz_max']):,.0f}" if k else "–",
                     f"{cell(k, 'rss_MB', lambda x: f'{x:,.0f}')} / {cell(g, 'rss_MB', lambda x: f'{x:,.0f}')}"])
    return md(["dim", "N", "steps / Newton iterations", "`klu_reduced` ms/step", "`gmres_reduced` ms/step",
               "`klu_reduced` ms/Newton", "`gmres_reduced` ms/Newton", "`klu_reduced` nnz(L+U)",
               "peak RSS MB (klu / gmres)"], out, "rrrrrrrrr")


def implicit_full_klu(d):
    """The full-state KLU against the reduced one (first block of implicit_scaling.txt)."""
    block = scaling_rows(os.path.join(d, "implicit_scaling.txt"))[0]
    by = {}
    for r in block:
        by.setdefault(r["bed"], {})[r["solver"]] = r
    out = []
    for bed, s in sorted(by.items(), key=lambda kv: (int(next(iter(kv[1].values()))["dim"]),
                                                      int(next(iter(kv[1].values()))["N"]))):
        k, kr = s.get("klu"), s.get("klu_reduced")
        if not (k and kr):
            continue
        out.append([k["dim"], f"{int(k['N']):,}", f"{fnum(k['lu_nnz_max']):,.0f}", f"{fnum(kr['lu_nnz_max']):,.0f}",
                    f"{fnum(k['lu_nnz_max']) / fnum(kr['lu_nnz_max']):.2g}", g3(fnum(k["step_ms"])),
                    g3(fnum(kr["step_ms"])), f"{fnum(k['step_ms']) / fnum(kr['step_ms']):.2g}"])
    return md(["dim", "N", "`klu` nnz(L+U)", "`klu_reduced` nnz(L+U)", "fill ratio", "`klu` ms/step",
               "`klu_reduced` ms/step", "time ratio"], out, "rrrrrrrr")


# --- Verlet ----------------------------------------------------------------------------------------------------

def lammps(d):
    rows = rows_of(os.path.join(d, "lammps_side_by_side.csv"))
    out = []
    for r in rows:
        a, b, c = fnum(r["demark_lammps_forms_ns"]), fnum(r["lammps_ns"]), fnum(r["demark_spec_forms_ns"])
        out.append([f"{r['dim']}D", r["run"], f"{a:.1f}", f"{b:.1f}", f"**{r['ratio_lammps_forms']}**", f"{c:.1f}",
                    r["ratio_spec_forms"],
                    f"{r['demark_skin']}; {r['lammps_skin_newton']}"])
    return md(["bed", "run", "demark, LAMMPS forms (ns)", "LAMMPS (ns)", "ratio", "demark, SPEC forms (ns)", "ratio",
               "skin: demark; LAMMPS (newton)"], out, "lrrrrrrl")


def verlet_scaling(d):
    rows = rows_of(os.path.join(d, "verlet_scaling.csv"))
    out = [[f"{r['dim']}D {r['bed']}", f"{int(r['N']):,}", f"{int(r['slots']):,}", r["ns_per_grain_step"],
            r["instructions_per_grain_step"], r["peak_rss_mb"] + " MB"] for r in rows]
    return md(["bed", "N", "slots", "ns per grain-step (median of 3)", "instructions per grain-step", "peak RSS"], out,
              "lrrrrr")


def grain_order(d):
    rows = rows_of(os.path.join(d, "grain_order.csv"))
    names = {"tiled": "tiled (each tile in its settled bed's order)", "morton": "Morton (Z-order of σ_s cells)",
             "shuffle": "shuffled"}
    tiled = {r["dim"]: fnum(r["ns_per_grain_step"]) for r in rows if r["order"] == "tiled"}
    out = [[f"{r['dim']}D", names[r["order"]], r["ns_per_grain_step"],
            f"{fnum(r['ns_per_grain_step']) / tiled[r['dim']]:.2f}"] for r in rows]
    return md(["bed (N = 80,000)", "grain order", "ns per grain-step", "against tiled"], out, "llrr")


def flow_methods(d):
    rows = rows_of(os.path.join(d, "flow_methods.csv"))
    verlet = {r["dim"]: fnum(r["wall_s"]) for r in rows if r["method"] == "Verlet"}
    out = [[f"{r['dim']}D, {r['span']} time units", f"{r['method']} {r['settings']}", f"{fnum(r['wall_s']):.3g}",
            f"{int(r['work']):,} {r['work_kind']}", f"{verlet[r['dim']] / fnum(r['wall_s']):.3g}"] for r in rows]
    return md(["bed, span", "method", "wall s", "work", "Verlet wall / this wall"], out, "llrlr")


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def wall_cells(w):
    """A run's wall times: their median, and each repeat"""
    return [f"{median(w):.3g}", " / ".join(f"{x:.3g}" for x in w)]


def end_state_cells(r):
    """bed height, packing fraction and contacts at a run's end"""
    return [f"{fnum(r['bed_height']):.4f}", f"{fnum(r['packing']):.4f}", r["contacts"]]


def walls_by(rows, keys):
    """The wall_s of the rows grouped by their values of `keys` (the repeats or rounds of one run)."""
    walls = {}
    for r in rows:
        walls.setdefault(tuple(r[k] for k in keys), []).append(fnum(r["wall_s"]))
    return walls


PHASE_METHODS = {"verlet": "Verlet dt = t_c/50", "erk_imex": "ERK BS3 rtol 1e-3 → IMEX ARK548L2SAb rtol 1e-5",
                 "erk_imex_freeze": "the same ERK → IMEX, freezing at 1e-6", "auto": "auto"}


def phase_methods(d):
    """Single phases by method, 2D (phase_methods.csv) and 3D (phase_methods_3d.csv), with the end state."""
    names = {"settle": "P2 settle after P1, to S(1e-10)", "theta_c_run": "P5, one Θ = 0.3 run, to S(1e-10)",
             "flow": "P7 flow response, Θ = 0.432, T_w = 1e4", "settle_2e5": "P2 settle after P1, to t = 2e5"}
    out = []
    for dim, name in (("2D", "phase_methods.csv"), ("3D", "phase_methods_3d.csv")):
        if not os.path.exists(os.path.join(d, name)):
            continue
        rows = rows_of(os.path.join(d, name))
        walls = walls_by(rows, ("phase", "method"))
        for r in rows:
            if r["repeat"] != "1":
                continue
            w = walls[(r["phase"], r["method"])]
            out.append([f"{dim} {names[r['phase']]}", PHASE_METHODS[r["method"]], *wall_cells(w), r["outcome"],
                        f"{fnum(r['duration']):,.0f}", *end_state_cells(r),
                        f"**{median(walls[(r['phase'], 'verlet')]) / median(w):.3g}**"])
    return md(["phase", "method", "wall s (median)", "repeats", "outcome", "time units", "bed height",
               "packing fraction", "contacts at the end", "Verlet wall / this wall"], out, "llrrlrrrrr")


def settle_seeds(d):
    """The settle's end state on three seeds against the methods' on seed 1."""
    seeds = rows_of(os.path.join(d, "settle_seeds.csv"))
    rows = [r for r in rows_of(os.path.join(d, "phase_methods.csv")) if r["phase"] == "settle" and r["repeat"] == "1"]
    out = []
    for key, label, fmt in (("bed_height", "bed height", "{:.4f}"), ("packing", "packing fraction", "{:.4f}"),
                            ("contacts", "contacts", "{:.0f}")):
        v = [fnum(r[key]) for r in seeds]
        spread = max(v) - min(v)
        base = next(fnum(r[key]) for r in rows if r["method"] == "verlet")
        diffs = [fnum(r[key]) - base for r in rows if r["method"] != "verlet"]
        out.append([label, " / ".join(fmt.format(x) for x in v), fmt.format(spread),
                    ", ".join(f"{r['method']} {fmt.format(fnum(r[key]) - base)}" for r in rows if r["method"] != "verlet"),
                    "yes" if all(abs(x) <= spread for x in diffs) else "**no**"])
    return md(["observable", "seeds 1 / 2 / 3", "spread", "seed 1: method − Verlet", "within the spread"], out,
              "llrll")


def settle_by_seed(d):
    """The settle after P1 on three seeds' beds, Verlet against auto (landing_seeds.csv)."""
    rows = rows_of(os.path.join(d, "landing_seeds.csv"))
    walls = walls_by(rows, ("bed", "method"))
    out = []
    ratios = []
    for bed in sorted({r["bed"] for r in rows}):
        v = median(walls[(bed, "verlet")])
        for r in [r for r in rows if r["bed"] == bed and r["repeat"] == "1"]:
            w = walls[(bed, r["method"])]
            if r["method"] != "verlet":
                ratios.append(v / median(w))
            out.append([bed, PHASE_METHODS[r["method"]], *wall_cells(w), f"{r['outcome']} after {fnum(r['duration']):,.0f}",
                        *end_state_cells(r), f"**{v / median(w):.3g}**"])
    out.append(["mean of the seeds", "auto", "", "", "", "", "", "", f"**{sum(ratios) / len(ratios):.3g}**"])
    return md(["bed", "method", "wall s (median)", "repeats", "outcome", "bed height", "packing fraction",
               "contacts at the end", "Verlet wall / this wall"], out, "llrrlrrrr")


FLOW_METHODS = {"verlet": "Verlet dt = t_c/50", "erk": "ERK BS3(2) rtol 1e-3",
                "mri": "MRI MIS_KW3, H = 20; fast BS3(2) rtol 1e-3",
                "mri_freeze": "MRI MIS_KW3, H = 20; fast BS3(2) rtol 1e-3, freezing at 5e-7; IMEX at rest",
                "mri_damped": "the same MRI with the fast table DEMARK_DAMPED_5_2_3",
                "mri_bounded": "the same with the stability bound",
                "auto": "auto (the MRI above, freezing at 5e-7; IMEX at rest)"}
# in 3D auto's fast table is DEMARK_DAMPED_5_2_3, under the stability bound, and its slow step 40
FLOW_METHODS_3D = dict(FLOW_METHODS, auto="auto (the same with H = 40)")


def flow_table(d, name, bed, labels=FLOW_METHODS):
    """P7 on one control bed by each method: median wall time over the rounds, work and the observables (round 1)."""
    rows = [r for r in rows_of(os.path.join(d, name)) if r["bed"] == bed]
    walls = walls_by(rows, ("theta_ratio", "method"))
    out = []
    order = list(FLOW_METHODS)
    for r in sorted(rows, key=lambda r: (fnum(r["theta_ratio"]), order.index(r["method"]))):
        if r["round"] != "1":
            continue
        w = walls[(r["theta_ratio"], r["method"])]
        evals = f"{int(r['rhs_evals']):,}" + (f" + {int(r['fast_rhs_evals']):,} fast" if int(r["fast_rhs_evals"]) else "")
        if r["method"] == "verlet":
            evals = f"{int(r['steps']):,} steps"
        out.append([r["theta_ratio"], labels[r["method"]], *wall_cells(w), evals,
                    f"{r['outcome']} after {fnum(r['duration']):,.0f}", f"{fnum(r['f_p']):.4f}",
                    f"{fnum(r['u_g_mean']):.6g}", r["contacts"],
                    f"**{median(walls[(r['theta_ratio'], 'verlet')]) / median(w):.2f}**"])
    return md(["Θ/Θ_c", "method", "wall s (median)", "rounds", "evaluations", "outcome after time units", "f_p",
               "⟨u_g⟩", "contacts at the end", "Verlet wall / this wall"], out, "llrrrlrrrr")


def flow_performance(d):
    return flow_table(d, "flow_performance.csv", "seed1")


def flow_performance_3d(d):
    return flow_table(d, "flow_performance_3d.csv", "3d", FLOW_METHODS_3D)


def flow_seeds(d):
    """The spread of three seeds (auto on each control bed) against the methods' differences on seed 1."""
    rows = [r for r in rows_of(os.path.join(d, "flow_performance.csv")) if r["round"] == "1"]
    out = []
    for ratio in sorted({r["theta_ratio"] for r in rows}, key=float):
        seeds = [r for r in rows if r["theta_ratio"] == ratio and r["method"] == "auto"]
        one = {r["method"]: r for r in rows if r["theta_ratio"] == ratio and r["bed"] == "seed1"}
        if len(seeds) < 3 or "verlet" not in one:
            continue
        for key, fmt in (("f_p", "{:.4f}"), ("u_g_mean", "{:.4g}"), ("contacts", "{:.0f}")):
            v = [fnum(r[key]) for r in seeds]
            spread = max(v) - min(v)
            diffs = ", ".join(f"{m} {fmt.format(fnum(one[m][key]) - fnum(one['verlet'][key]))}"
                              if fnum(one[m][key]) != fnum(one["verlet"][key]) else f"{m} equal"
                              for m in ("erk", "mri", "auto") if m in one)
            inside = all(abs(fnum(one[m][key]) - fnum(one["verlet"][key])) <= spread for m in ("erk", "mri", "auto")
                         if m in one)
            out.append([ratio, {"f_p": "f_p", "u_g_mean": "⟨u_g⟩", "contacts": "contacts"}[key],
                        " / ".join(fmt.format(x) for x in v), fmt.format(spread), diffs, "yes" if inside else "**no**"])
    return md(["Θ/Θ_c", "observable", "seeds 1 / 2 / 3 (auto)", "spread", "seed 1: method − Verlet (6 digits)",
               "within the spread"], out, "lllrll")


def freeze_sweep(d):
    """Freezing against v_q: cost and the change of the observables from v_q = 0 (the same method without it)."""
    rows = rows_of(os.path.join(d, "freeze_sweep.csv"))
    names = {"flow": "P7, Θ/Θ_c = 0.8: MRI → IMEX", "theta": "P5, one Θ = 0.3 run: MRI → IMEX",
             "settle": "P2 settle after P1: ERK → IMEX"}
    out = []
    for r in rows:
        base = next(b for b in rows if b["scene"] == r["scene"] and fnum(b["freeze_speed"]) == 0)
        def diff(key, fmt):
            x, y = fnum(r[key]), fnum(base[key])
            return "" if math.isnan(x) else ("equal" if x == y else fmt.format(x - y))
        out.append([names[r["scene"]], r["freeze_speed"], f"{fnum(r['wall_s']):.3g}",
                    f"{fnum(base['wall_s']) / fnum(r['wall_s']):.2f}", f"{r['outcome']} after {fnum(r['duration']):,.0f}",
                    f"{fnum(r['handover_after']):,.0f}",
                    diff("f_p", "{:+.4f}"), diff("u_g_mean", "{:+.3g}"), diff("bed_height", "{:+.2g}"),
                    diff("packing", "{:+.2g}"), diff("contacts", "{:+.0f}")])
    return md(["run", "v_q", "wall s", "wall at v_q = 0 / this", "outcome after time units", "hand-over after",
               "Δf_p", "Δ⟨u_g⟩", "Δ bed height", "Δ packing fraction", "Δ contacts"], out, "llrrlrrrrrr")


def freeze_seeds(d):
    """auto's v_q under flow (5e-7) against others, on three seeds' control beds: medians over repeats."""
    rows = rows_of(os.path.join(d, "freeze_seeds.csv"))
    walls = walls_by(rows, ("bed", "scene", "freeze_speed"))
    speeds = sorted({r["freeze_speed"] for r in rows}, key=float)
    names = {"flow": "P7, Θ/Θ_c = 0.8", "theta": "P5, one Θ = 0.3 run"}
    out = []
    for bed, scene in sorted({(r["bed"], r["scene"]) for r in rows}, key=lambda k: (k[1], k[0])):
        w = {v: median(walls[(bed, scene, v)]) for v in speeds if (bed, scene, v) in walls}
        best = min(w.values())
        out.append([names[scene], bed] + [f"{w[v]:.3g}" + (f" ({len(walls[(bed, scene, v)])})"
                                                           if len(walls[(bed, scene, v)]) > 1 else "")
                                          for v in speeds] + [f"**{w['5e-7'] / best:.2f}**"])
    return md(["run", "bed"] + [f"wall s at v_q = {v}" for v in speeds] + ["auto (5e-7) / best"], out,
              "ll" + "r" * (len(speeds) + 1))


def evaluation_cost(d):
    rows = rows_of(os.path.join(d, "evaluation_cost.csv"))
    out = [[r["bed"], r["code"], r["pass"], r["ns"], r["instructions"], r["ratio_ns"], r["ratio_instructions"]]
           for r in rows]
    return md(["bed", "code", "pass", "ns per grain-evaluation (median of 5)", "instructions per grain-evaluation",
               "rhs / Verlet (ns)", "rhs / Verlet (instructions)"], out, "lllrrrr")


def erk_stability(d):
    """Each table's largest stable step on the beds' Jacobian spectra (erk_stability.py)."""
    rows = rows_of(os.path.join(d, "erk_stability.csv"))
    out = [[r["bed"], f"{r['min_re']} / ±{r['max_abs_im']}i", r["table"], r["evals_per_step"], r["real_interval"],
            r["imag_interval"], r["h_max"], f"**{fnum(r['h_per_eval']):.3f}**"] for r in rows]
    return md(["bed", "spectrum: min Re λ / max \\|Im λ\\|", "table", "evaluations per step",
               "real interval of R", "imaginary interval of R", "largest stable h", "h per evaluation"], out,
              "lllrrrrr")


STABILITY_CASES = {"flow3d_0.8_5e3": "3D P7 at Θ/Θ_c = 0.8, 5e3 time units (MRI, fast DEMARK_DAMPED_5_2_3)",
                   "flow2d_0.8_rest": "2D P7 at Θ/Θ_c = 0.8 to rest, seed 1 (MRI, fast BS3(2))",
                   "settle3d_5e4": "3D settle after P1 to t ≈ 5e4 (ERK DEMARK_DAMPED_5_2_3 rtol 1e-2)"}


def stability_bound(d):
    """integrator.stability_bound off and on, and fixed caps h_max (stability_bound.sh)."""
    rows = rows_of(os.path.join(d, "stability_bound.csv"))
    walls = walls_by(rows, ("case", "setting"))
    out = []
    cases = list(STABILITY_CASES)
    order = lambda r: (cases.index(r["case"]), {"none": 0, "bound": 1}.get(r["setting"], 2), r["setting"])
    for r in sorted([r for r in rows if r["round"] == "1"], key=order):
        w = walls[(r["case"], r["setting"])]
        setting = {"none": "none", "bound": "**stability_bound**"}.get(r["setting"], f"h_max = {r['setting']}")
        attempted, fails = int(r["attempted_steps"]), int(r["error_test_failures"])
        out.append([STABILITY_CASES[r["case"]], setting, *wall_cells(w), f"{int(r['steps']):,}",
                    f"{fails:,} ({100 * fails / attempted:.0f}%)", f"{int(r['rhs_evals']):,}", f"{int(r['jtimes']):,}",
                    f"**{median(walls[(r['case'], 'none')]) / median(w):.2f}**"])
    return md(["window", "step bound", "wall s (median)", "rounds", "steps", "error-test failures (of attempts)",
               "evaluations", "J·v products", "wall without / this wall"], out, "llrrrrrrr")


def slow_step(d):
    """auto's rule 2 at several slow steps H (slow_step.sh)."""
    rows = rows_of(os.path.join(d, "slow_step.csv"))
    walls = walls_by(rows, ("case", "theta_ratio", "slow_step"))
    out = []
    label = {"3d": "3D, 5e3 time units", "2d": "2D seed 1, to rest"}
    for r in sorted([r for r in rows if r["round"] == "1"],
                    key=lambda r: (r["case"] != "3d", fnum(r["theta_ratio"]), fnum(r["slow_step"]))):
        w = walls[(r["case"], r["theta_ratio"], r["slow_step"])]
        base = walls[(r["case"], r["theta_ratio"], "20")]
        out.append([label[r["case"]], r["theta_ratio"], r["slow_step"], *wall_cells(w),
                    f"{int(r['slow_evals']):,} + {int(r['fast_evals']):,} fast", f"{fnum(r['u_g_mean']):.6g}",
                    f"{fnum(r['f_p']):.4f}", f"{r['outcome']} after {fnum(r['duration']):,.0f}",
                    f"**{median(base) / median(w):.2f}**"])
    return md(["bed", "Θ/Θ_c", "H", "wall s (median)", "rounds", "evaluations", "⟨u_g⟩", "f_p", "outcome",
               "wall at H = 20 / this wall"], out, "lrrrrrrrlr")


TABLES = {
    "wp_summary": wp_summary, "wp_per_eval": wp_per_eval,
    "stability_r1": stability_r1, "stability_pile2d_mu1": stability_pile2d_mu1,
    "long_settle_c": long_settle_c, "long_settle_a": long_settle_a, "long_settle_a_erk": long_settle_a_erk,
    "long_settle_imex_tables": imex_tables, "time_to_rest": time_to_rest,
    "implicit_scaling": implicit_scaling, "implicit_full_klu": implicit_full_klu,
    "lammps": lammps, "verlet_scaling": verlet_scaling, "grain_order": grain_order, "flow_methods": flow_methods,
    "phase_methods": phase_methods, "settle_seeds": settle_seeds, "flow_performance": flow_performance,
    "flow_performance_3d": flow_performance_3d, "flow_seeds": flow_seeds, "freeze_sweep": freeze_sweep,
    "freeze_seeds": freeze_seeds, "settle_by_seed": settle_by_seed,
    "evaluation_cost": evaluation_cost, "erk_stability": erk_stability, "stability_bound": stability_bound,
    "slow_step": slow_step,
}

BLOCK = re.compile(r"(<!-- table:(\w+) -->\n)(.*?)(<!-- end -->)", re.S)


def render(text, d):
    """text with every marked table replaced by the current one; unknown table names are errors."""
    def sub(m):
        name = m.group(2)
        if name not in TABLES:
            sys.exit(f"results_tables.py: unknown table '{name}' in the markdown (known: {', '.join(TABLES)})")
        return m.group(1) + "\n".join(TABLES[name](d)) + "\n" + m.group(4)
    return BLOCK.sub(sub, text)


def main(argv):
    d = os.path.join(HERE, "results")
    if "--results" in argv:
        i = argv.index("--results")
        d = argv[i + 1]
        del argv[i:i + 2]
    mode = argv[1] if len(argv) > 1 else None
    target = argv[2] if len(argv) > 2 else os.path.join(HERE, "RESULTS.md")
    if mode is None:
        for name, f in TABLES.items():
            print(f"<!-- table:{name} -->\n" + "\n".join(f(d)) + "\n<!-- end -->\n")
        return 0
    if mode not in ("--write", "--check"):
        sys.exit(__doc__)
    text = open(target).read()
    found = {m.group(2) for m in BLOCK.finditer(text)}
    new = render(text, d)
    if mode == "--write":
        if new != text:
            open(target, "w").write(new)
        print(f"{target}: {len(found)} tables written")
        return 0
    missing = sorted(set(TABLES) - found)
    if new != text or missing:
        sys.stdout.writelines(difflib.unified_diff(text.splitlines(True), new.splitlines(True), target,
                                                   "results_tables.py"))
        if missing:
            print(f"{target}: no markers for {', '.join(missing)}")
        print(f"{target}: tables differ from the committed results; run benchmarks/results_tables.py --write")
        return 1
    print(f"{target}: {len(found)} tables as generated")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
