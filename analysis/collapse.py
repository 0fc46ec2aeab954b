"""A gravitational collapse run against the independent 1D Lagrangian solution.

For the pressure-depleted polytrope collapse (params/polytrope_collapse.toml, make demo)
and the Evrard collapse (params/evrard.toml).  RUN_DIR holds the run's energy.txt and
snapshot_NNNN.hdf5 files; the problem is taken from the snapshots' Parameters
(ic.generator) unless --problem is given.  The references are analysis/reference/
<problem>_1d.txt (energies every 0.01) and <problem>_1d_profiles.txt (zone profiles at
t = 0, 0.5, 0.7 or 1, 0.8, 1.5, 3), written by analysis/lagrangian1d.py with 4000 zones
(converged to about 0.15% of |E_pot|).

1. Energies E_kin, E_therm, E_pot, E_tot of the run (solid) and of the 1D solution
   (dashed) against time, and the run's (E_tot - E_tot(0)) / |E_tot(0)| (PNG RUN_DIR/
   collapse_energy.png).  Prints for t = 0.5, 0.8, 3 (those the run reached)
   diff_1d_t<T> = max(|dE_kin|, |dE_therm|, |dE_pot|) / |E_pot_1d(T)|.
2. Density against radius (log-log, centred on the centre of mass) before, at and after
   the bounce: SPH particles and the 1D solution's profile at the same times
   (PNG RUN_DIR/collapse_profiles.png).
3. A one-line verdict against the documented bounds (docs/validation.md):
     energy conservation  max |E_tot - E_tot(0)| / |E_tot(0)| <= --max-energy-error
                          (4e-3 with block time steps, the default: they conserve to
                          1-2e-3 at N = 5000-1e4 over the collapse, bounce and
                          re-virialisation; 1e-3 with the global step, which conserves to
                          ~1e-4)
     difference from 1D   at t = 0.5 and 0.8 <= --max-diff (0.08 polytrope, 0.2 Evrard,
                          from N = 5000; scaled up as N^-p below; not judged below N = 1000)
   t = 3 is reported but has no bound: the SPH star re-virialises faster than the 1D one
   and the difference shrinks with N (0.197, 0.113, 0.058 at N = 5000, 2e4, 1e5).

Exit status: 0 verdict PASS; 1 a bound exceeded; 2 bad input.
"""

import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
PROBLEMS = {
    # name: (energy reference, profile reference, default --max-diff at N_REF, bounce time,
    #        measured convergence rate p of the difference from 1D, difference ~ N^-p)
    "polytrope_collapse": ("polytrope_collapse_1d.txt", "polytrope_collapse_1d_profiles.txt", 0.08, 0.71, 0.62),
    "evrard": ("evrard_1d.txt", "evrard_1d_profiles.txt", 0.2, 1.05, 0.38),
}
# The default bound holds from N_REF particles; a smaller run gets it scaled up by the
# measured convergence, (N_REF / N)^p (docs/validation.md: the difference falls by 0.65
# (polytrope) and 0.77 (Evrard) when N doubles), and below N_MIN the run is too small to
# judge against 1D (the verdict says so, exit 0).
N_REF, N_MIN = 5000, 1000
CHECK_TIMES = (0.5, 0.8)
REPORT_TIMES = (0.5, 0.8, 3.0)


def detect_problem(snap):
    gen = es.param(snap, "ic.generator", "")
    if gen == "evrard":
        return "evrard"
    if gen == "polytrope":
        ef = float(es.param(snap, "ic.energy_factor", 1.0))
        n = float(es.param(snap, "ic.polytrope_index", 1.5))
        if abs(ef - 0.2) < 1e-12 and abs(n - 1.5) < 1e-12:
            return "polytrope_collapse"
        raise es.AnalysisError("polytrope run with energy_factor %g and n %g: the 1D reference "
                               "is for n = 1.5, energy_factor 0.2 (make one with "
                               "analysis/lagrangian1d.py polytrope)" % (ef, n))
    raise es.AnalysisError("ic.generator = %r: no 1D reference (evrard or polytrope collapse "
                           "only); give --problem" % gen)


def energy_diffs(run, ref, times):
    """{t: (max |dE| / |E_pot_ref|, {name: (ref, run)})} at times inside both tables."""
    out = {}
    for t in times:
        if t > run["time"][-1] + 1e-9 or t > ref["time"][-1] + 1e-9:
            continue
        scale = abs(float(np.interp(t, ref["time"], ref["E_pot"])))
        vals = {}
        worst = 0.0
        for c in ("E_kin", "E_therm", "E_pot"):
            a = float(np.interp(t, ref["time"], ref[c]))
            b = float(np.interp(t, run["time"], run[c]))
            vals[c] = (a, b)
            worst = max(worst, abs(b - a) / scale)
        out[t] = (worst, vals)
    return out


def energy_plot(run, ref, err, title, path):
    pyplot = es.plt()
    fig, (ax1, ax2) = pyplot.subplots(2, 1, figsize=(8.5, 7.5), sharex=True,
                                      gridspec_kw={"height_ratios": [2.2, 1]})
    t = run["time"]
    etot = run["E_kin"] + run["E_therm"] + run["E_pot"]
    for c, col in (("E_kin", "C0"), ("E_therm", "C1"), ("E_pot", "C2")):
        ax1.plot(t, run[c], "-", color=col, lw=1.6, label=c + " emden (SPH)")
        ax1.plot(ref["time"], ref[c], "--", color=col, lw=1.2, label=c + " 1D Lagrangian")
    ax1.plot(t, etot, "k-", lw=1.6, label="E_tot emden")
    ax1.plot(ref["time"], ref["E_tot"], "k--", lw=1.0, label="E_tot 1D")
    ax1.set_ylabel("energy (code units, G = M = R = 1)")
    ax1.legend(fontsize=7.5, ncol=2, loc="lower right")
    ax1.set_title(title, fontsize=10)
    ax1.grid(alpha=0.3)
    ax2.plot(t, (etot - etot[0]) / abs(etot[0]), "k-", label="emden: (E_tot - E_tot(0)) / |E_tot(0)|")
    ax2.axhline(0.0, color="0.7", lw=0.8)
    ax2.set_ylabel("relative E_tot drift")
    ax2.set_xlabel("time")
    ax2.legend(fontsize=8, loc="best")
    ax2.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    fig.tight_layout()
    es.save_figure(fig, path)


def profile_plot(snaps, profiles, bounce, title, path):
    """snaps: [(t_ref, snapshot dict)], profiles: {t: columns}."""
    pyplot = es.plt()
    n = len(snaps)
    ncol = 3 if n > 4 else max(n, 1)
    nrow = int(np.ceil(n / ncol))
    fig, axes = pyplot.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.9 * nrow), squeeze=False,
                                sharex=True, sharey=True)
    rmin, rmax, dmin, dmax = np.inf, 0.0, np.inf, 0.0
    for k, (tref, snap) in enumerate(snaps):
        ax = axes[k // ncol][k % ncol]
        m = snap["mass"]
        com = np.average(snap["pos"], axis=0, weights=m)
        r = np.sqrt(((snap["pos"] - com) ** 2).sum(axis=1))
        sel = np.arange(snap["n"])
        if snap["n"] > 20000:
            sel = np.random.default_rng(0).choice(snap["n"], 20000, replace=False)
        ax.loglog(r[sel], snap["rho"][sel], ".", ms=1.5, color="C0", alpha=0.5,
                  label="SPH particles (N = %d)" % snap["n"], rasterized=True)
        prof = profiles[tref]
        ax.loglog(prof["r"], prof["rho"], "-", color="C3", lw=1.5, label="1D Lagrangian")
        phase = ("before the bounce" if tref < bounce - 0.05 else
                 "at the bounce" if tref <= bounce + 0.1 else "after the bounce")
        if tref == 0:
            phase = "initial state"
        ax.set_title("t = %.3g (%s)" % (snap["time"], phase), fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7.5, loc="lower left")
        pos = r[r > 0]
        rmin = min(rmin, np.percentile(pos, 0.2), prof["r"].min())
        rmax = max(rmax, np.percentile(r, 99.9), prof["r"].max())
        dmin = min(dmin, np.percentile(snap["rho"], 0.5), prof["rho"].min())
        dmax = max(dmax, snap["rho"].max(), prof["rho"].max())
    for k in range(n, nrow * ncol):
        axes[k // ncol][k % ncol].set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("r (from the centre of mass)")
    for row in axes:
        row[0].set_ylabel("density")
    axes[0][0].set_xlim(rmin * 0.8, rmax * 1.25)
    axes[0][0].set_ylim(max(dmin * 0.5, dmax * 1e-6), dmax * 2)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    es.save_figure(fig, path)


def main(argv):
    p = es.ArgParser(prog="collapse.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="run folder with energy.txt and snapshot_NNNN.hdf5")
    p.add_argument("--problem", choices=sorted(PROBLEMS), help="default: from Parameters")
    p.add_argument("--reference-dir", default=os.path.join(HERE, "reference"),
                   help="folder of the 1D references (analysis/reference)")
    p.add_argument("--max-energy-error", type=es.nonneg_float, default=None,
                   help="bound on max |E_tot - E_tot(0)| / |E_tot(0)| (default 4e-3 with "
                        "block time steps, 1e-3 with the global step)")
    p.add_argument("--max-diff", type=es.nonneg_float, default=None,
                   help="bound on the difference from 1D at t = 0.5, 0.8 (0.08 polytrope, "
                        "0.2 Evrard)")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)

    snaps_all = sorted(glob.glob(os.path.join(a.run_dir, "snapshot_*.hdf5")))
    if not snaps_all:
        raise es.AnalysisError("%s: no snapshot_NNNN.hdf5 files" % a.run_dir)
    first = es.read_snapshot(snaps_all[0], fields=("rho",))
    problem = a.problem or detect_problem(first)
    eref_name, pref_name, diff_bound, bounce, rate = PROBLEMS[problem]
    n = int(first["n"])
    judged = a.max_diff is not None or n >= N_MIN
    scale = (N_REF / n) ** rate if n < 0.95 * N_REF else 1.0  # (generators give N a little off the request)
    max_diff = a.max_diff if a.max_diff is not None else diff_bound * scale
    if a.max_energy_error is None:
        block = str(es.param(first, "time.individual_steps", 1)).lower() in ("1", "true")
        a.max_energy_error = 4e-3 if block else 1e-3
    import lagrangian1d
    ref = es.read_energy(os.path.join(a.reference_dir, eref_name))
    profiles = lagrangian1d.read_profiles(os.path.join(a.reference_dir, pref_name))
    run = es.read_energy(os.path.join(a.run_dir, "energy.txt"))
    # a restarted run repeats times: keep the last row of each
    t = run["time"]
    order = np.argsort(t, kind="stable")
    keep = np.ones(len(order), dtype=bool)
    keep[:-1] = t[order][1:] != t[order][:-1]
    run = {k: v[order[keep]] for k, v in run.items()}
    err, _, _ = es.energy_error(run)

    es.report("problem", problem)
    es.report("particles", first["n"])
    es.report("time_end", run["time"][-1])
    es.report("max_rel_energy_error", err, "max |E_tot - E_tot(0)| / |E_tot(0)|")
    diffs = energy_diffs(run, ref, REPORT_TIMES)
    for tt, (worst, vals) in sorted(diffs.items()):
        for c, (r1, r3) in vals.items():
            es.report("%s_t%g" % (c, tt), r3, "1D: %.6f" % r1)
        es.report("diff_1d_t%g" % tt, worst, "max |dE| / |E_pot_1d|")

    # snapshots nearest the profile times
    times = []
    for path in snaps_all:
        import h5py
        with h5py.File(path, "r") as f:
            times.append(float(np.asarray(f["Header"].attrs["Time"]).ravel()[0]))
    times = np.array(times)
    chosen = []
    for tref in sorted(profiles):
        k = int(np.argmin(np.abs(times - tref)))
        if abs(times[k] - tref) < 0.026:
            chosen.append((tref, snaps_all[k]))
    if not a.no_plot:
        title = ("%s, N = %d: SPH (solid) against the 1D Lagrangian solution (dashed)\n"
                 "difference from 1D / |E_pot|: %s;  max |dE_tot| / |E_tot(0)| = %.2g"
                 % (problem.replace("_", " "), first["n"],
                    ", ".join("%.3g at t = %g" % (d[0], tt) for tt, d in sorted(diffs.items())), err))
        energy_plot(run, ref, err, title, os.path.join(a.run_dir, "collapse_energy.png"))
        snaps = [(tref, es.read_snapshot(path, fields=("rho",))) for tref, path in chosen]
        if snaps:
            profile_plot(snaps, profiles, bounce,
                         "%s, N = %d: density profiles, SPH against 1D at the same times"
                         % (problem.replace("_", " "), first["n"]),
                         os.path.join(a.run_dir, "collapse_profiles.png"))

    ok_e = err <= a.max_energy_error
    checked = [(tt, diffs[tt][0]) for tt in CHECK_TIMES if tt in diffs] if judged else []
    ok_d = all(d <= max_diff for _, d in checked)
    parts = ["energy conserved to %.2g (bound %.2g)" % (err, a.max_energy_error)]
    if not judged:
        parts.append("N = %d is below the %d particles the 1D check can judge (its difference is "
                     "resolution, not error); not checked" % (n, N_MIN))
    elif checked:
        scaled = "" if scale == 1.0 or a.max_diff is not None else ", scaled from %.2g at N = %d as N^-%.2f" % (
            diff_bound, N_REF, rate)
        parts.append("difference from 1D %s (bound %.2g of |E_pot|%s)"
                     % (", ".join("%.3g at t = %g" % (d, tt) for tt, d in checked), max_diff, scaled))
    else:
        parts.append("run too short for the 1D check at t = 0.5, 0.8")
    if 3.0 in diffs:
        parts.append("%.3g at t = 3 (no bound; shrinks with N)" % diffs[3.0][0])
    if not judged:
        verdict = "PASS (energy only)" if ok_e else "FAIL"
    else:
        verdict = "PASS" if ok_e and ok_d and checked else "FAIL"
    print("VERDICT: %s: %s" % (verdict, "; ".join(parts)), flush=True)
    return es.EXIT_OK if verdict.startswith("PASS") else es.EXIT_BOUND


if __name__ == "__main__":
    es.main_wrapper(main)
