#!/usr/bin/python3
"""long_settle_table.py OUTDIR — one CSV row per finished run of benchmarks/long_settle.sh (<name>.txt), with the
integrator settings the run used read from its state file's /parameters (<name>.h5; h5py)."""
import csv
import glob
import os
import re
import sys

try:  # Debian's /usr/bin/python3 has these (.ci/setup installs them); a pyenv python3 may not
    import h5py
except ImportError as e:
    sys.exit(f"long_settle_table.py: needs the Python module {e.name} (Debian packages: python3-h5py); run it with /usr/bin/python3")

COUNTERS = ["steps", "attempted_steps", "error_test_failures", "rhs_evals_explicit", "rhs_evals_implicit", "force_evals",
            "jac_evals", "newton_iters", "newton_conv_failures", "step_solve_failures", "lin_setups", "klu_analyses",
            "klu_refactors", "lu_nnz_max", "history_resets", "resizes", "rebuilds", "handover_time", "verlet_steps",
            "verlet_wall_time_s", "erk_steps", "erk_wall_time_s"]
SETTINGS = ["integrator.method", "integrator.handover_method", "integrator.handover_speed", "integrator.handover_table",
            "integrator.handover_rtol", "integrator.table",
            "integrator.rtol", "integrator.linear_solver", "integrator.lsetup_frequency"]


def settings(h5_path):
    """The integrator keys that tell the runs apart, as key=value; '' if the state file is missing."""
    if not os.path.exists(h5_path):
        return ""
    attrs = h5py.File(h5_path, "r")["parameters"].attrs
    values = {k: attrs[k] for k in SETTINGS if k in attrs}
    method = values["integrator.method"].strip('"')
    handover = values.get("integrator.handover_method", '"none"').strip('"')
    if method.startswith("verlet") and handover == "none":
        keep = ["integrator.method"]
    else:
        keep = [k for k in SETTINGS if not k.startswith("integrator.handover_") or handover != "none"]
    return " ".join(f"{k.split('.', 1)[1]}={values[k] if isinstance(values[k], str) else format(values[k], 'g')}"
                    for k in keep if k in values).replace('"', "")


def parse(path):
    text = open(path).read()
    row = {"run": os.path.basename(path)[:-4]}
    m = re.search(r"^t = (\S+) \((.*?)\), wall (\S+) s", text, re.M)
    row["t_reached"], row["at_rest"], row["wall_s"] = m.group(1), "at rest" in m.group(2) and "not" not in m.group(2), m.group(3)
    m = re.search(r"contacts (\d+) \+ (\d+) on the plate, bed height (\S+), packing (\S+)", text)
    row["contacts"], row["plate_contacts"], row["H"], row["phi"] = m.group(1), m.group(2), m.group(3).rstrip(","), m.group(4)
    row["max_overlap"] = re.search(r"max overlap (\S+)", text).group(1)
    row["v_max"], row["w_max"] = re.search(r"max \|v\|, \|w\|\s+(\S+), (\S+)", text).groups()
    row["integrator"] = re.search(r"^integrator (\S+)", text, re.M).group(1)
    row["settings"] = settings(path[:-4] + ".h5")
    for c in COUNTERS:
        m = re.search(r"^\s+%s\s+(\S+)" % c, text, re.M)
        row[c] = m.group(1) if m else ""
    return row


rows = [parse(p) for p in sorted(glob.glob(os.path.join(sys.argv[1], "*.txt"))) if not p.endswith(".failed.txt")]
fields = ["run", "integrator", "settings", "t_reached", "at_rest", "wall_s", "contacts", "plate_contacts", "H", "phi", "max_overlap",
          "v_max", "w_max"] + COUNTERS
w = csv.DictWriter(sys.stdout, fieldnames=fields, lineterminator="\n")
w.writeheader()
for r in rows:
    w.writerow(r)
