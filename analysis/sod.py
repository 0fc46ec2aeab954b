"""Sod shock tube: compare an emden snapshot with the exact Riemann solution.

The tube runs along x with the initial discontinuity at x = --x0 (default 0):
left state (rho, p, u) for x < x0, right state for x > x0.  The exact solution
at the snapshot's Header/Time comes from riemann.exact_riemann.

Prints (machine-greppable) the L1 errors, each the mean over the particles
with |x - x0| <= --xrange of |q_sph - q_exact|:
  L1_density, L1_velocity (x-velocity), L1_pressure, L1_energy (specific
  internal energy)
and writes a 4-panel PNG (density, x-velocity, pressure, specific internal
energy against x; particles as dots, exact solution as a line).

Exit status: 0 ok; 1 a --max-l1... bound exceeded (--max-l1 bounds
L1_density); 2 bad input.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402
from riemann import RiemannError, exact_riemann  # noqa: E402


def state(text):
    """'rho,p,u' -> (rho, p, u)."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError("a state is rho,p,u (e.g. 1,1,0), got %r" % text)
    if len(v) != 3 or not all(np.isfinite(v)) or v[0] <= 0 or v[1] <= 0:
        raise argparse.ArgumentTypeError("a state is rho,p,u with rho, p > 0, got %r" % text)
    return v


def plot(a, snap, t, gamma, x, vx, l1):
    """4-panel PNG: density, x-velocity, pressure, specific internal energy against x."""
    (rl, pl, ul), (rr, pr, ur) = a.left, a.right
    pyplot = es.plt()
    fig, axes = pyplot.subplots(2, 2, figsize=(11, 8), sharex=True)
    lo = a.x0 - 1.5 * a.xrange
    hi = a.x0 + 1.5 * a.xrange
    xs = np.linspace(lo, hi, 3000)
    ex = exact_riemann(xs, t, rl, ul, pl, rr, ur, pr, gamma, x0=a.x0)
    shown = (x >= lo) & (x <= hi)
    ids = np.flatnonzero(shown)
    if ids.size > 50000:
        ids = np.random.default_rng(0).choice(ids, 50000, replace=False)
    panels = [(snap["rho"], ex[0], "density", "density"), (vx, ex[1], "x-velocity", "velocity"),
              (snap["pressure"], ex[2], "pressure", "pressure"),
              (snap["u"], ex[3], "specific internal energy", "energy")]
    for ax, (q, qe, label, key) in zip(axes.ravel(), panels):
        ax.plot(x[ids], q[ids], ".", ms=1.5, color="C0", label="SPH particles",
                rasterized=True)
        ax.plot(xs, qe, "-", color="C3", lw=1.2, label="exact Riemann solution")
        for k, edge in enumerate((a.x0 - a.xrange, a.x0 + a.xrange)):
            ax.axvline(edge, color="0.7", ls=":", lw=0.8, label="L1 region" if k == 0 else None)
        ax.legend(fontsize=7.5)
        ax.set_ylabel(label)
        ax.set_title("L1 = %.4g" % l1[key], fontsize=9)
    for ax in axes[1]:
        ax.set_xlabel("x")
        ax.set_xlim(lo, hi)
    fig.suptitle("Sod shock tube, t = %.4g, gamma = %.4g, %d particles" % (t, gamma, snap["n"]))
    fig.tight_layout()
    es.save_figure(fig, a.out or es.default_png(a.snapshot, "sod"))


def main(argv):
    p = es.ArgParser(prog="sod.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot", help="emden snapshot (HDF5)")
    p.add_argument("--out", help="PNG to write (default <snapshot>_sod.png)")
    p.add_argument("--xrange", type=es.positive_float, default=0.4,
                   help="L1 over particles with |x - x0| <= XRANGE (0.4)")
    p.add_argument("--gamma", type=es.parse_number, default=None,
                   help="adiabatic index (default: Parameters eos.gamma, else 1.4)")
    p.add_argument("--left", type=state, default=(1.0, 1.0, 0.0),
                   help="left state rho,p,u (1,1,0)")
    p.add_argument("--right", type=state, default=(0.125, 0.1, 0.0),
                   help="right state rho,p,u (0.125,0.1,0)")
    p.add_argument("--x0", type=float, default=0.0, help="initial interface position (0)")
    p.add_argument("--max-l1", type=es.nonneg_float, default=None,
                   help="exit 1 if L1_density exceeds this")
    p.add_argument("--max-l1-velocity", type=es.nonneg_float, default=None,
                   help="exit 1 if L1_velocity exceeds this")
    p.add_argument("--max-l1-pressure", type=es.nonneg_float, default=None,
                   help="exit 1 if L1_pressure exceeds this")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)

    snap = es.read_snapshot(a.snapshot)
    for key, name in (("rho", "Density"), ("pressure", "Pressure")):
        if key not in snap:
            raise es.AnalysisError("snapshot %s: PartType0 lacks %s" % (a.snapshot, name))
    gamma = a.gamma if a.gamma is not None else es.gamma_of(snap, 1.4)
    if not gamma > 1:
        raise es.AnalysisError("gamma must exceed 1, got %g" % gamma)
    t = snap["time"]
    x = snap["pos"][:, 0]
    vx = snap["vel"][:, 0]
    (rl, pl, ul), (rr, pr, ur) = a.left, a.right
    try:
        rho_e, u_e, p_e, e_e = exact_riemann(x, t, rl, ul, pl, rr, ur, pr, gamma, x0=a.x0)
    except RiemannError as exc:
        raise es.AnalysisError("Riemann problem: %s" % exc)
    sel = np.abs(x - a.x0) <= a.xrange
    nsel = int(sel.sum())
    if nsel == 0:
        raise es.AnalysisError("snapshot %s: no particle with |x - %g| <= %g"
                               % (a.snapshot, a.x0, a.xrange))
    l1 = {
        "density": float(np.mean(np.abs(snap["rho"][sel] - rho_e[sel]))),
        "velocity": float(np.mean(np.abs(vx[sel] - u_e[sel]))),
        "pressure": float(np.mean(np.abs(snap["pressure"][sel] - p_e[sel]))),
        "energy": float(np.mean(np.abs(snap["u"][sel] - e_e[sel]))),
    }
    es.report("time", t)
    es.report("gamma", gamma)
    es.report("particles", snap["n"])
    es.report("particles_in_range", nsel)
    for k in ("density", "velocity", "pressure", "energy"):
        es.report("L1_" + k, l1[k])
    if not a.no_plot:
        plot(a, snap, t, gamma, x, vx, l1)

    bounds = es.Bounds()
    bounds.check("L1_density", l1["density"], a.max_l1)
    bounds.check("L1_velocity", l1["velocity"], a.max_l1_velocity)
    bounds.check("L1_pressure", l1["pressure"], a.max_l1_pressure)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
