#!/usr/bin/python3
"""The largest stable step of explicit RK tables on a bed's Jacobian spectrum (docs/integrators.md "An ERK table for
beds").

    erk_stability.py OUT.csv [--png OUT.png] NAME=JAC.txt...

JAC.txt is the analytic Jacobian of a saved bed's rhs, every term, as `benchmarks/bed_jacobian STATE.h5 JAC.txt`
writes it. Beds of up to 8,000 unknowns get their whole spectrum (numpy.linalg.eigvals, dense: ~5 min at 7,600);
larger ones the 40 eigenvalues of largest modulus, of largest imaginary part and of smallest real part (scipy
ARPACK), which bound the spectrum's two arms but may miss its interior. Eigenvalues with Re λ > 1e-6 are the
bed's own instabilities (a grain rolling off, say), which no step size makes decay, and are left out.

For each table: its stability polynomial R(z) from its Butcher coefficients (stage recursion Y_i = 1 + z Σ a_ij Y_j,
R = 1 + z Σ b_i Y_i), the largest h with |R(hλ)| ≤ 1 + 1e-9 for every eigenvalue λ (scanned in steps of 0.001), and
that h per evaluation (FSAL tables: one fewer than their stages). Also R's intervals on the negative real and the
imaginary axis. Writes OUT.csv (one row per bed and table) and, with --png, the first bed's spectrum scaled by
each table's step on top of its stability region."""
import argparse
import csv
import os
import sys

import numpy as np

# name: (A, b, evaluations per step)
TABLES = {
    "ARKODE_HEUN_EULER_2_1_2": ([[0, 0], [1, 0]], [0.5, 0.5], 2),
    "ARKODE_BOGACKI_SHAMPINE_4_2_3": ([[0, 0, 0, 0], [1 / 2, 0, 0, 0], [0, 3 / 4, 0, 0], [2 / 9, 1 / 3, 4 / 9, 0]],
                                      [2 / 9, 1 / 3, 4 / 9, 0], 3),
    "classical RK4 (not in ARKODE 6.4.1: no embedding)": (
        [[0, 0, 0, 0], [1 / 2, 0, 0, 0], [0, 1 / 2, 0, 0], [0, 0, 1, 0]], [1 / 6, 1 / 3, 1 / 3, 1 / 6], 4),
    "DEMARK_DAMPED_5_2_3": ([[0] * 5, [1 / 2, 0, 0, 0, 0], [0, 1 / 2, 0, 0, 0], [0, 13 / 25, 12 / 25, 0, 0],
                             [1 / 6, 1 / 3, 1 / 3, 1 / 6, 0]], [1 / 6, 1 / 3, 1 / 3, 1 / 6, 0], 4),
}


def stability_polynomial(A, b):
    def R(z):
        Y = []
        for i in range(len(b)):
            Y.append(1 + z * sum(A[i][j] * Y[j] for j in range(i)))
        return 1 + z * sum(b[i] * Y[i] for i in range(len(b)))
    return R


def largest_step(R, points, h_max=10.0, dh=1e-3):
    h = 0.0
    for hh in np.arange(dh, h_max, dh):
        if np.abs(R(hh * points)).max() > 1 + 1e-9:
            break
        h = hh
    return h


def spectrum(path):
    with open(path) as f:
        n, nnz = map(int, f.readline().split())
    d = np.loadtxt(path, skiprows=1, ndmin=2)
    if d.shape[0] != nnz:
        sys.exit(f"erk_stability.py: {path}: {d.shape[0]} entries, the header says {nnz}")
    rows, cols = d[:, 0].astype(int), d[:, 1].astype(int)
    if n <= 8000:
        J = np.zeros((n, n))
        J[rows, cols] = d[:, 2]
        return np.linalg.eigvals(J), "all"
    import scipy.sparse as sp
    import scipy.sparse.linalg as sl
    J = sp.csr_matrix((d[:, 2], (rows, cols)), shape=(n, n))
    ev = [sl.eigs(J, k=40, which=w, return_eigenvectors=False, maxiter=100000, tol=1e-8) for w in ("LM", "LI", "SR")]
    return np.concatenate(ev), "extremes"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("--png")
    ap.add_argument("beds", nargs="+", help="NAME=JAC.txt")
    a = ap.parse_args()
    rows, spectra = [], []
    for spec in a.beds:
        name, _, path = spec.rpartition("=")
        if not os.path.isfile(path):
            sys.exit(f"erk_stability.py: {path}: no such file")
        ev, kind = spectrum(path)
        ev = ev[(ev.real <= 1e-6) & (np.abs(ev) > 1e-8)]
        spectra.append((name, ev))
        for table, (A, b, evals) in TABLES.items():
            R = stability_polynomial(A, b)
            h = largest_step(R, ev)
            real = largest_step(R, np.array([-1.0 + 0j]))
            imag = largest_step(R, np.array([1j]))
            rows.append({"bed": name, "eigenvalues": f"{kind} ({len(ev)})", "min_re": f"{ev.real.min():.3f}",
                         "max_abs_im": f"{np.abs(ev.imag).max():.3f}", "table": table, "evals_per_step": evals,
                         "real_interval": f"{real:.3f}", "imag_interval": f"{imag:.3f}", "h_max": f"{h:.3f}",
                         "h_per_eval": f"{h / evals:.4f}"})
            print(", ".join(f"{k} {v}" for k, v in rows[-1].items()))
    with open(a.out, "w", newline="") as f:
        f.write("# " + " ".join(["benchmarks/erk_stability.py", os.path.basename(a.out)] + a.beds) + "\n")
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        name, ev = spectra[0]
        shown = ["ARKODE_BOGACKI_SHAMPINE_4_2_3", "DEMARK_DAMPED_5_2_3"]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        x, y = np.meshgrid(np.linspace(-6.5, 1, 600), np.linspace(-3.2, 3.2, 400))
        for ax, table in zip(axes, shown):
            A, b, evals = TABLES[table]
            R = stability_polynomial(A, b)
            h = largest_step(R, ev)
            ax.contourf(x, y, np.abs(R(x + 1j * y)), levels=[0, 1], colors=["#dbe9f6"])
            ax.contour(x, y, np.abs(R(x + 1j * y)), levels=[1], colors=["#1f4e79"], linewidths=1)
            ax.plot((h * ev).real, (h * ev).imag, ".", ms=2, color="#c0392b")
            ax.set_title(f"{table}\nh = {h:.2f}, {evals} evaluations per step", fontsize=10)
            ax.set_xlabel("Re(hλ)")
            ax.axhline(0, color="grey", lw=0.5)
            ax.axvline(0, color="grey", lw=0.5)
            ax.set_aspect("equal")
        axes[0].set_ylabel("Im(hλ)")
        fig.suptitle(f"{name}: the Jacobian's eigenvalues λ times each table's largest stable step h (red), "
                     "inside the region |R(z)| ≤ 1 (blue)", fontsize=10)
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
