#!/usr/bin/python3
"""Work-precision sweeps and stability maps (issue 8): runs bench_accuracy once per point (one process per
point, so its peak RSS is that point's), repeats round-robin over all points of a scene (so the wall-time
median of each point is taken over runs spread across the sweep, alternating methods), writes the CSVs.

    accuracy.py BUILD OUTDIR quick|full [--scenes a,b,...] [--no-stability] [--no-sweep] [--refdir DIR]

Standard library only (charts: plot_accuracy.py, which needs matplotlib)."""
import argparse
import csv
import io
import math
import os
import statistics
import subprocess
import sys
import time

SLOW_S = 2.0
TC = math.pi * math.sqrt(0.5)
REF_SCENES = {"r5", "oblique", "pile2d_mu0", "pile2d_mu1", "pile3d_mu0", "pile3d_mu1", "flow2d", "flow3d"}
ALL_SCENES = ["r1", "walton", "r5", "oblique", "pile2d_mu0", "pile2d_mu1", "pile3d_mu0", "pile3d_mu1",
              "flow2d", "flow3d"]
POINT_TIMEOUT_S = 900  # one point; beyond, the row says "timeout"
ERK = ["ARKODE_HEUN_EULER_2_1_2", "ARKODE_BOGACKI_SHAMPINE_4_2_3", "ARKODE_DORMAND_PRINCE_7_4_5",
       "ARKODE_VERNER_8_5_6", "ARKODE_ARK436L2SA_ERK_6_3_4"]
IMEX = ["ARK324L2SA", "ARK436L2SA", "ARK548L2SA"]
DIRK = ["ARKODE_ARK436L2SA_DIRK_6_3_4", "ARKODE_KVAERNO_7_4_5"]
REF_RTOL, CHECK_RTOL = 1e-11, 1e-10  # the reference and its check, 10x apart


def grid(mode):
    if mode == "full":
        r = [10.0 ** -e for e in range(2, 11)]
        # implicit methods to 1e-8 only: at 1e-9 and 1e-10 one 3D-pile point takes ~30-60 s on the shared cores
        return dict(k=[5, 10, 20, 50, 100, 200, 500], rtol=r, rtol_implicit=r[:7], repeats=3)
    return dict(k=[5, 20, 100, 500], rtol=[1e-2, 1e-4, 1e-6, 1e-8], rtol_implicit=[1e-2, 1e-4, 1e-6], repeats=1)


def flow_points(scene, mode):
    """N = 800 beds: 2-3 points per method family, the best table of each (the piles' charts choose them)."""
    pts = [dict(method="verlet", dt=TC / k) for k in (20, 50, 200)]
    pts += [dict(method="verlet_continuous", dt=TC / 50)]
    for t in ("ARKODE_DORMAND_PRINCE_7_4_5", "ARKODE_VERNER_8_5_6"):
        pts += [dict(method="erk", table=t, rtol=r) for r in (1e-4, 1e-6, 1e-8)]
    implicit = (1e-4, 1e-6) if scene == "flow2d" else (1e-4,)  # 3D: one point (seconds per step, issue 10)
    pts += [dict(method="imex", table="ARK436L2SA", rtol=r) for r in implicit]
    # the same with the reduced solve (integrators/reduced_klu.hpp, issue 10): same Newton iterates, cheaper
    pts += [dict(method="imex", table="ARK436L2SA", rtol=r, linsol="klu_reduced") for r in (1e-4, 1e-6)]
    # no DIRK: it puts every term in f_I, and the fluid forcing has no Jacobian (it depends on x through φ_i),
    # so the KLU setup refuses flow scenes (ConfigError; test_arkode_closed_forms r6_drag checks it)
    if mode == "quick":
        pts = [p for p in pts if p.get("rtol", 1e-4) == 1e-4 and p.get("dt", TC / 50) == TC / 50]
    return pts


def points(scene, mode):
    if scene.startswith("flow"):
        return flow_points(scene, mode)
    g = grid(mode)
    pts = []
    for m in ("verlet", "verlet_continuous"):
        for k in g["k"]:
            pts.append(dict(method=m, dt=TC / k))
    for t in ERK:
        for r in g["rtol"]:
            pts.append(dict(method="erk", table=t, rtol=r))
    for t in IMEX:
        for r in g["rtol_implicit"]:
            pts.append(dict(method="imex", table=t, rtol=r))
    for t in DIRK:
        for r in g["rtol_implicit"]:
            pts.append(dict(method="dirk", table=t, rtol=r))
    if scene in ("r1", "walton"):  # root-located contact events
        for m, t in (("erk", "ARKODE_DORMAND_PRINCE_7_4_5"), ("erk", "ARKODE_VERNER_8_5_6"), ("imex", "ARK436L2SA")):
            for r in g["rtol"]:
                pts.append(dict(method=m, table=t, rtol=r, roots=True))
    if scene.startswith("pile"):  # matrix-free Krylov against KLU
        for m, t in (("imex", "ARK436L2SA"), ("dirk", "ARKODE_ARK436L2SA_DIRK_6_3_4")):
            for r in g["rtol_implicit"]:
                pts.append(dict(method=m, table=t, rtol=r, linsol="spgmr"))
    return pts


def stability_points(scene, mode):
    ratios = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.5, 2.0, 3.0, 5.0]
    if mode == "quick":
        ratios = [0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 2.0, 5.0]
    pts = []
    for m in ("verlet", "verlet_continuous"):
        for q in ratios:
            pts.append(dict(method=m, dt=q * TC))
    for t in ERK[:4]:
        for q in ratios:
            pts.append(dict(method="erk", table=t, dt=q * TC, fixed=True))
    loose = [1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0]
    if mode == "quick":
        loose = [1e-2, 0.1, 1.0, 10.0, 100.0]
    for m, t in (("erk", "ARKODE_BOGACKI_SHAMPINE_4_2_3"), ("erk", "ARKODE_DORMAND_PRINCE_7_4_5"),
                 ("imex", "ARK436L2SA"), ("dirk", "ARKODE_ARK436L2SA_DIRK_6_3_4")):
        for r in loose:
            pts.append(dict(method=m, table=t, rtol=r))
    for p in pts:
        p["sparse"] = True  # only the final time is sampled: output stops must not cap the step
    return pts


def argv_of(exe, scene, p, refs):
    a = [exe, "--scene", scene, "--method", p["method"]]
    if p.get("table"):
        a += ["--table", p["table"]]
    if "dt" in p:
        a += ["--dt", repr(p["dt"])]
    if p.get("fixed"):
        a += ["--fixed-step"]
    if "rtol" in p:
        a += ["--rtol", repr(p["rtol"])]
    if p.get("roots"):
        a += ["--roots"]
    if p.get("sparse"):
        a += ["--sparse"]
    if p.get("linsol"):
        a += ["--linsol", p["linsol"]]
    if refs:
        a += ["--ref", refs[0], "--ref-check", refs[1]]
    return a


def run_rows(exe, scene, pts, refs, repeats, log):
    """Round-robin: repeat r of every point before repeat r + 1 of any. Returns one dict per point."""
    results = [[] for _ in pts]
    for r in range(repeats):
        for i, p in enumerate(pts):
            if r > 0 and results[i] and (results[i][0]["status"] != "ok" or
                                         float(results[i][0].get("wall_s_median") or 0) > SLOW_S):
                continue  # a failed point is not repeated, nor one slower than SLOW_S (less relative noise)
            a = argv_of(exe, scene, p, refs)
            t0 = time.time()
            try:
                pr = subprocess.run(a, capture_output=True, text=True, timeout=POINT_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                pr = subprocess.CompletedProcess(a, -1, "", f"timeout: more than {POINT_TIMEOUT_S} s")
            if pr.returncode == -1 and pr.stderr.startswith("timeout"):
                row = dict(scene=scene, method=p["method"], table=p.get("table", "-"), status="timeout",
                           failure=pr.stderr, wall_s_median=f"{POINT_TIMEOUT_S:.6e}")
            elif pr.returncode != 0:
                row = dict(scene=scene, method=p["method"], table=p.get("table", "-"), status="error",
                           failure=pr.stderr.strip().replace(",", ";")[:300])
            else:
                row = next(csv.DictReader(io.StringIO(HEADER + "\n" + pr.stdout.strip())))
            row["command"] = " ".join(os.path.basename(x) if k == 0 else x for k, x in enumerate(a))
            results[i].append(row)
            log.write(f"  {scene} {p} -> {row.get('status')} err1={row.get('err1')} "
                      f"({time.time() - t0:.2f} s)\n")
            log.flush()
    out = []
    for rows in results:
        row = dict(rows[0])
        walls = [float(x["wall_s_median"]) for x in rows if x.get("wall_s_median")]
        if walls:
            row["wall_s_median"] = f"{statistics.median(walls):.6e}"
            row["wall_s_min"] = f"{min(walls):.6e}"
            row["repeats"] = str(len(walls))
            row["peak_rss_kb"] = str(max(int(x["peak_rss_kb"]) for x in rows))
        out.append(row)
    return out


def write_csv(path, rows, fields):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("outdir")
    ap.add_argument("mode", choices=["quick", "full"])
    ap.add_argument("--scenes", default=",".join(ALL_SCENES))
    ap.add_argument("--no-stability", action="store_true")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--refdir", help="where the reference trajectories go (default OUTDIR/refs; reused if present)")
    args = ap.parse_args()
    exe = os.path.join(args.build, "benchmarks", "bench_accuracy")
    global HEADER
    HEADER = subprocess.run([exe, "--scene", "r1", "--header-only"], capture_output=True, text=True,
                            check=True).stdout.strip()
    fields = HEADER.split(",") + ["command"]
    os.makedirs(args.outdir, exist_ok=True)
    refdir = args.refdir or os.path.join(args.outdir, "refs")
    os.makedirs(refdir, exist_ok=True)
    log = sys.stderr
    g = grid(args.mode)
    scenes = args.scenes.split(",")
    for scene in scenes:
        refs = None
        if scene in REF_SCENES:
            refs = [os.path.join(refdir, f"{scene}_ref.h5"), os.path.join(refdir, f"{scene}_check.h5")]
            for path, rt in zip(refs, (REF_RTOL, CHECK_RTOL)):
                if not os.path.exists(path):
                    t0 = time.time()
                    subprocess.run([exe, "--scene", scene, "--write-ref", path, "--rtol", repr(rt)], check=True)
                    log.write(f"{scene}: reference rtol {rt} in {time.time() - t0:.1f} s\n")
        if not args.no_sweep:
            log.write(f"{scene}: work-precision sweep ({args.mode})\n")
            rows = run_rows(exe, scene, points(scene, args.mode), refs, g["repeats"], log)
            write_csv(os.path.join(args.outdir, f"wp_{scene}.csv"), rows, fields)
        if not args.no_stability and scene in ("r1", "pile2d_mu1"):
            log.write(f"{scene}: stability map ({args.mode})\n")
            rows = run_rows(exe, scene, stability_points(scene, args.mode), refs, 1, log)
            write_csv(os.path.join(args.outdir, f"stability_{scene}.csv"), rows, fields)


HEADER = ""
if __name__ == "__main__":
    main()
