"""Evrard collapse: energies and radial profiles of an emden run directory.

RUN_DIR holds the run's energy.txt and snapshot_NNNN.hdf5 files.

1. Energies (E_kin, E_therm, E_pot, E_tot) against time from RUN_DIR/energy.txt,
   with the maximum relative error of the total energy,
   max_rel_energy_error = max |E_tot - E_tot(0)| / |E_tot(0)|   (PNG 1).
2. Radial profiles (density, radial velocity, entropy A = P / rho^gamma) of
   the snapshot whose Header/Time is nearest to --time, centred on the centre
   of mass: particles as dots and mass-weighted means in logarithmic radial
   bins (PNG 2), with the 1D Lagrangian solution's profiles at the same time
   (analysis/reference/evrard_1d_profiles.txt: t = 0, 0.5, 0.8, 1, 1.5, 3) and
   its energies (evrard_1d.txt) dashed in PNG 1.  gamma comes from the snapshot's Parameters attribute
   eos.gamma (a number or a TOML-literal string), else 5/3, unless --gamma.

Prints (machine-greppable) max_rel_energy_error, snapshot, snapshot_time,
centre_of_mass, central_density, max_infall_velocity (largest inward radial
velocity of the binned profile) and its radius, and the energies at the
snapshot's time.

Exit status: 0 ok; 1 --max-rel-error exceeded; 2 bad input.
"""

import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402
from energy import energy_figure  # noqa: E402

REF_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "reference")


def snapshot_times(run_dir):
    """[(time, path)] of RUN_DIR/snapshot_*.hdf5, read from Header/Time."""
    import h5py
    out = []
    for path in sorted(glob.glob(os.path.join(run_dir, "snapshot_*.hdf5"))):
        try:
            with h5py.File(path, "r") as f:
                out.append((float(np.asarray(f["Header"].attrs["Time"]).ravel()[0]), path))
        except (OSError, KeyError) as exc:
            raise es.AnalysisError("snapshot %s: cannot read Header/Time (%s)" % (path, exc))
    return out


def log_bins(r, m, values, nbins):
    """Mass-weighted means of values in logarithmic radial bins."""
    pos = r[r > 0]
    lo = np.percentile(pos, 0.5) if pos.size else 1e-3
    hi = r.max()
    if not hi > lo:
        hi = lo * 10.0
    edges = np.geomspace(lo, hi * (1 + 1e-12), nbins + 1)
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < nbins)
    msum = np.bincount(idx[ok], weights=m[ok], minlength=nbins)
    count = np.bincount(idx[ok], minlength=nbins)
    centres = np.sqrt(edges[1:] * edges[:-1])
    means = []
    for v in values:
        s = np.bincount(idx[ok], weights=(m * v)[ok], minlength=nbins)
        with np.errstate(invalid="ignore", divide="ignore"):
            means.append(np.where(count >= 3, s / np.where(msum > 0, msum, 1.0), np.nan))
    return centres, means


def main(argv):
    p = es.ArgParser(prog="evrard.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="output.dir of an emden run (energy.txt, snapshot_*.hdf5)")
    p.add_argument("--time", type=float, default=0.8,
                   help="profiles of the snapshot nearest to this time (0.8)")
    p.add_argument("--gamma", type=es.parse_number, default=None,
                   help="adiabatic index (default: Parameters eos.gamma, else 5/3)")
    p.add_argument("--bins", type=int, default=40, help="logarithmic radial bins (40)")
    p.add_argument("--out-energy", help="energy PNG (default RUN_DIR/evrard_energy.png)")
    p.add_argument("--out-profiles", help="profile PNG (default RUN_DIR/evrard_profiles.png)")
    p.add_argument("--max-rel-error", type=es.nonneg_float, default=None,
                   help="exit 1 if max_rel_energy_error exceeds this")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)
    if not os.path.isdir(a.run_dir):
        raise es.AnalysisError("run directory %s: no such directory" % a.run_dir)
    if a.bins < 2:
        p.error("--bins must be at least 2")

    bounds = es.Bounds()
    energy_path = os.path.join(a.run_dir, "energy.txt")
    cols = es.read_energy(energy_path)
    err, scale, note = es.energy_error(cols, energy_path)
    es.report("energy_rows", len(cols["time"]))
    es.report("energy_scale_note", note)
    es.report("max_rel_energy_error", err)
    if not a.no_plot:
        ref = ("1D Lagrangian", es.read_energy(os.path.join(REF_DIR, "evrard_1d.txt")))
        energy_figure(cols, scale, "Evrard collapse: max |dE_tot| / scale = %.3g; dashed: "
                      "1D Lagrangian solution" % err,
                      a.out_energy or os.path.join(a.run_dir, "evrard_energy.png"), ref)

    snaps = snapshot_times(a.run_dir)
    if not snaps:
        raise es.AnalysisError("run directory %s: no snapshot_*.hdf5" % a.run_dir)
    t_snap, path = min(snaps, key=lambda tp: (abs(tp[0] - a.time), tp[1]))
    snap = es.read_snapshot(path)
    gamma = a.gamma if a.gamma is not None else es.gamma_of(snap, 5.0 / 3.0)
    if not gamma > 1:
        raise es.AnalysisError("gamma must exceed 1, got %g" % gamma)
    es.report("snapshot", path)
    es.report("snapshot_time", t_snap)
    es.report("gamma", gamma)
    k = int(np.argmin(np.abs(cols["time"] - t_snap)))
    for c in ("E_kin", "E_therm", "E_pot", "E_tot"):
        if c in cols:
            es.report(c + "_at_snapshot", cols[c][k])

    m = snap["mass"]
    if "rho" not in snap:
        raise es.AnalysisError("snapshot %s: PartType0 lacks Density" % path)
    rho = snap["rho"]
    pres = snap["pressure"] if "pressure" in snap else (gamma - 1.0) * rho * snap["u"]
    com = np.average(snap["pos"], axis=0, weights=m)
    vcom = np.average(snap["vel"], axis=0, weights=m)
    d = snap["pos"] - com
    r = np.sqrt((d ** 2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        vr = np.where(r > 0, ((snap["vel"] - vcom) * d).sum(axis=1) / np.where(r > 0, r, 1.0),
                      0.0)
    A = pres / rho ** gamma
    centres, (rho_b, vr_b, A_b) = log_bins(r, m, (rho, vr, A), a.bins)
    es.report("centre_of_mass", com)
    order = np.argsort(r)
    es.report("central_density", float(np.median(rho[order[:max(8, len(r) // 100)]])),
              "median of the innermost 1%")
    if np.any(np.isfinite(vr_b)):
        j = int(np.nanargmin(vr_b))
        es.report("max_infall_velocity", -vr_b[j])
        es.report("radius_max_infall_velocity", centres[j])

    if not a.no_plot:
        pyplot = es.plt()
        fig, axes = pyplot.subplots(1, 3, figsize=(15, 4.6))
        sel = np.arange(snap["n"])
        if snap["n"] > 40000:
            sel = np.random.default_rng(0).choice(snap["n"], 40000, replace=False)
        rp = np.maximum(r, centres[0] * 0.5)
        import lagrangian1d
        profs = lagrangian1d.read_profiles(os.path.join(REF_DIR, "evrard_1d_profiles.txt"))
        tp = min(profs, key=lambda x: abs(x - t_snap))
        prof = profs[tp] if abs(tp - t_snap) < 0.026 else None
        if prof is None:
            print("note: no 1D profile at t = %g (1D profiles at t = %s)"
                  % (t_snap, ", ".join("%g" % x for x in sorted(profs))))
        ref_q = {} if prof is None else {
            "density": prof["rho"], "radial velocity": prof["v"],
            "entropy A = P / rho^gamma": prof["P"] / prof["rho"] ** gamma}
        for ax, (label, q, qb, logy) in zip(axes, [("density", rho, rho_b, True),
                                                   ("radial velocity", vr, vr_b, False),
                                                   ("entropy A = P / rho^gamma", A, A_b, True)]):
            ax.plot(rp[sel], q[sel], ".", ms=1, color="0.6", label="particles", rasterized=True)
            ax.plot(centres, qb, "o-", ms=3, color="C0", label="binned (mass-weighted)")
            if label in ref_q:
                ax.plot(prof["r"], ref_q[label], "-", color="C3", lw=1.3,
                        label="1D Lagrangian, t = %g" % tp)
            ax.legend(fontsize=8)
            ax.set_xscale("log")
            if logy and np.all(q[sel] > 0):
                ax.set_yscale("log")
            ax.set_xlabel("r (from the centre of mass)")
            ax.set_ylabel(label)
        fig.suptitle("Evrard collapse: %s, t = %.4g, gamma = %.4g"
                     % (os.path.basename(path), t_snap, gamma))
        fig.tight_layout()
        es.save_figure(fig, a.out_profiles or os.path.join(a.run_dir, "evrard_profiles.png"))

    bounds.check("max_rel_energy_error", err, a.max_rel_error)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
