#!/usr/bin/python3
"""The long-settle cost chart (issues 8 and 10): wall time per run of benchmarks/long_settle.sh, one panel per
scene, Verlet (black) and the ARKODE settings (orange: IMEX, green: DIRK, purple: Verlet handing over to
ARKODE), each bar labelled with its final observables (contacts + plate contacts, |v|max) so that agreement with
Verlet can be read beside the cost.

    plot_long_settle.py CSV PNG [MACHINE]   (e.g. benchmarks/results/long_settle_quick.csv; MACHINE describes the
                                             machine in the axis label, default "loaded 2-core machine")"""
import csv
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import matplotlib
except ImportError as e:
    sys.exit(f"plot_long_settle.py: needs the Python module {e.name} (Debian packages: python3-matplotlib); run it with /usr/bin/python3")

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

SCENES = {"a": "(a) 2D from P0", "b": "(b) 3D from P0", "c": "(c) 2D creep tail from t = 1e6"}


def short(x):
    """1e-05 → 1e-5, 3e-06 → 3e-6, 0.0001 → 1e-4"""
    m, e = f"{float(x):e}".split("e")
    return f"{float(m):g}e{int(e)}"


def seed(row):
    """the seed of a run named <scene>_<setting>_s<seed> ('' for scene c)"""
    last = row["run"].rsplit("_", 1)[-1]
    return last if last[:1] == "s" and last[1:].isdigit() else ""


def label(row):
    run = row["run"][2:]
    integ = row["integrator"]
    if integ == "verlet":
        return "Verlet t_c/50 " + run.replace("verlet", "").strip("_")
    if row.get("settings"):  # long_settle_table.py's record of /parameters
        kv = dict(p.split("=", 1) for p in row["settings"].split())
        table, rtol = kv.get("table", ""), kv.get("rtol", 0)
        first = "Verlet"
        if kv["method"] == "erk" and "handover_method" in kv:  # ERK → IMEX: the hand-over's own table and rtol
            short_names = {"ARKODE_BOGACKI_SHAMPINE_4_2_3": "BS3(2)", "ARKODE_DORMAND_PRINCE_7_4_5": "DP5(4)"}
            first = f"ERK {short_names.get(table, table.replace('ARKODE_', ''))} rtol {short(rtol)}"
            table = kv.get("handover_table") or table
            rtol = kv.get("handover_rtol", "0") if kv.get("handover_rtol", "0") != "0" else rtol
        text = f"{kv.get('handover_method', kv['method'])} {table} rtol {short(rtol)}"
        if kv.get("lsetup_frequency", "1") != "1":
            text += f" lsetup {kv['lsetup_frequency']}"
        if "handover_method" in kv:
            text = f"{first} → {text} at |v|max < {short(kv['handover_speed'])}"
        return (text + " " + seed(row)).strip()
    method, rest = integ.split(":", 1)
    table = rest.split("/")[0].replace("ARKODE_", "").replace("_DIRK", "")
    parts = run.split("_")
    # CSVs written before the settings column: rtol 1e-4 unless the run name says otherwise; long_settle.sh's
    # "imex" setting (runs imex_s<seed>) is 1e-5
    default = "1e-5" if run.startswith("imex_s") else "1e-4"
    rtol = next((p.replace("rtol", "") for p in parts if p.startswith("rtol") or p.startswith("1e")), default)
    extra = [p.replace("lsetup", "lsetup_frequency ") for p in parts if p.startswith("lsetup") or p.startswith("run")]
    return f"{method} {table} rtol {rtol} " + " ".join(extra)


def main():
    rows = list(csv.DictReader(open(sys.argv[1])))
    present = [k for k in SCENES if any(r["run"].startswith(k + "_") for r in rows)]
    counts = [sum(r["run"].startswith(k + "_") for r in rows) for k in present]
    fig, axes = plt.subplots(len(present), 1, figsize=(11, 1.4 + 0.42 * sum(counts) + 0.7 * len(present)),
                             gridspec_kw=dict(height_ratios=[c + 1 for c in counts]), squeeze=False)
    for ax, key in zip(axes[:, 0], present):
        rs = [r for r in rows if r["run"].startswith(key + "_")]
        t_end = max(float(r["t_reached"]) for r in rs)
        title = f"{SCENES[key]}, to S(1e-10) or t = {t_end:.6g}"
        rs.sort(key=lambda r: (seed(r), r["integrator"] != "verlet", float(r["wall_s"])))
        y = list(range(len(rs)))[::-1]
        colours = ["black" if r["integrator"] == "verlet" else
                   "tab:purple" if "handover" in r.get("settings", "") else
                   ("tab:orange" if r["integrator"].startswith("imex") else "tab:green") for r in rs]
        walls = [float(r["wall_s"]) for r in rs]
        ax.barh(y, walls, color=colours, height=0.7)
        ax.set_yticks(y)
        ax.set_yticklabels([label(r) for r in rs], fontsize=8)
        ax.set_xscale("log")
        ax.set_xlim(min(walls) / 2, max(walls) * 1500)
        for yi, r, w in zip(y, rs, walls):
            rest = f"at rest at t = {float(r['t_reached']):.6g}" if r["at_rest"] == "True" else "not at rest"
            ax.text(w * 1.1, yi, f"{w:.3g} s · {r['contacts']}+{r['plate_contacts']} contacts · "
                                 f"|v|max {float(r['v_max']):.2e} · {int(float(r['steps'])):,} steps · {rest}",
                    va="center", fontsize=7)
        verlet = [float(r["wall_s"]) for r in rs if r["integrator"] == "verlet"]
        if verlet:
            ax.axvline(min(verlet), color="black", lw=0.8, ls=":")
        ax.set_title(title, fontsize=10, loc="left")
        ax.grid(True, axis="x", which="major", alpha=0.3)
    machine = sys.argv[3] if len(sys.argv) > 3 else "loaded 2-core machine"
    axes[-1, 0].set_xlabel(f"wall time [s], one run each ({machine})\ndotted: fastest Verlet run", fontsize=9)
    fig.suptitle(f"Long settles: cost per method with the final state beside it ({sys.argv[1].split('/')[-1]})",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(sys.argv[2], dpi=110)


if __name__ == "__main__":
    main()
