"""Energy conservation of an emden run, from its energy.txt.

Plots E_kin, E_therm, E_pot and E_tot against time (and the relative drift
of E_tot in a second panel), with the independent 1D Lagrangian solution's
energies dashed where one exists (--reference auto: a run whose snapshot_0000.hdf5
is the Evrard or the n = 1.5, u x 0.2 polytrope collapse; analysis/reference/),
and prints (machine-greppable)
  max_rel_energy_error = max_t |E_tot(t) - E_tot(0)| / |E_tot(0)|
  (with E_tot + E_lost where energy.txt has E_lost: a non-evolving EOS's discarded heating)
If E_tot(0) == 0 the scale is |E_kin| + |E_therm| + |E_pot| at t = 0 instead,
and the output says so (energy_scale_note).  Also prints the final relative
error, the number of rows and the time span.

Exit status: 0 ok; 1 --max-rel-error exceeded; 2 bad input.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402


def reference_for(energy_txt, choice):
    """(label, columns) of the 1D reference to overlay, or None."""
    if choice == "none":
        return None
    if choice != "auto":
        return ("1D reference " + os.path.basename(choice), es.read_energy(choice))
    snap0 = os.path.join(os.path.dirname(os.path.abspath(energy_txt)), "snapshot_0000.hdf5")
    if not os.path.isfile(snap0):
        return None
    import collapse
    try:
        problem = collapse.detect_problem(es.read_snapshot(snap0, fields=("rho",)))
    except es.AnalysisError:
        return None
    path = os.path.join(collapse.HERE, "reference", collapse.PROBLEMS[problem][0])
    return ("1D Lagrangian", es.read_energy(path))


def energy_figure(cols, err_scale, title, path, reference=None):
    """Two-panel PNG: energies vs time, and (E_tot - E_tot(0)) / scale; reference:
    (label, columns) of a 1D solution drawn dashed."""
    pyplot = es.plt()
    t = cols["time"]
    epot = cols.get("E_pot", np.zeros_like(t))
    etot = cols["E_tot"] if "E_tot" in cols else cols["E_kin"] + cols["E_therm"] + epot
    fig, (ax1, ax2) = pyplot.subplots(2, 1, figsize=(8, 7), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    ax1.plot(t, cols["E_kin"], color="C0", label="E_kin")
    ax1.plot(t, cols["E_therm"], color="C1", label="E_therm")
    ax1.plot(t, epot, color="C2", label="E_pot")
    ax1.plot(t, etot, "k-", lw=1.5, label="E_tot")
    lost = "E_lost" in cols and np.any(cols["E_lost"] != 0)
    if lost:  # a non-evolving EOS: the heating it discarded, and the conserved total
        ax1.plot(t, etot + cols["E_lost"], "k:", lw=1.5, label="E_tot + E_lost")
    conserved = es.conserved_total(cols)
    if reference is not None:
        label, ref = reference
        for c, col in (("E_kin", "C0"), ("E_therm", "C1"), ("E_pot", "C2")):
            ax1.plot(ref["time"], ref[c], "--", color=col, lw=1.0, label="%s %s" % (c, label))
    ax1.set_ylabel("energy (code units)")
    ax1.legend(fontsize=7.5, ncol=2, loc="lower right")
    ax1.set_title(title, fontsize=10)
    name = "E_tot + E_lost" if lost else "E_tot"
    ax2.plot(t, (conserved - conserved[0]) / err_scale, "k-", label="(%s - E_tot(0)) / scale" % name)
    ax2.legend(fontsize=8)
    ax2.axhline(0.0, color="0.7", lw=0.8)
    ax2.set_ylabel("change of %s / scale" % name)
    ax2.set_xlabel("time")
    fig.tight_layout()
    es.save_figure(fig, path)


def analyse(path, out, bound, bounds, reference="auto"):
    """Read, report and plot (unless out is None) one energy.txt; returns the error."""
    cols = es.read_energy(path)
    err, scale, note = es.energy_error(cols, path)
    t = cols["time"]
    epot = cols.get("E_pot", np.zeros_like(t))
    etot = cols["E_tot"] if "E_tot" in cols else cols["E_kin"] + cols["E_therm"] + epot
    es.report("rows", len(t))
    es.report("time_start", t[0])
    es.report("time_end", t[-1])
    es.report("E_tot_initial", etot[0])
    es.report("E_tot_final", etot[-1])
    es.report("energy_scale", scale)
    es.report("energy_scale_note", note)
    if "E_lost" in cols:
        es.report("E_lost_final", cols["E_lost"][-1])
    conserved = es.conserved_total(cols)
    es.report("final_rel_energy_error", abs(conserved[-1] - conserved[0]) / scale)
    es.report("max_rel_energy_error", err)
    if out:
        ref = reference_for(path, reference)
        energy_figure(cols, scale, "%s: max |dE_tot| / scale = %.3g" % (path, err), out, ref)
    bounds.check("max_rel_energy_error", err, bound)
    return err


def main(argv):
    p = es.ArgParser(prog="energy.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("energy_txt", help="energy.txt written by an emden run")
    p.add_argument("--out", help="PNG to write (default: energy.png beside energy.txt; "
                   "<name>_energy.png for other names)")
    p.add_argument("--reference", default="auto",
                   help="1D energies to overlay: auto (default), none, or a file written by "
                        "analysis/lagrangian1d.py")
    p.add_argument("--max-rel-error", type=es.nonneg_float, default=None,
                   help="exit 1 if max_rel_energy_error exceeds this")
    p.add_argument("--no-plot", action="store_true", help="print the figures only, no PNG")
    a = p.parse_args(argv)
    bounds = es.Bounds()
    if os.path.basename(a.energy_txt) == "energy.txt":
        default = os.path.join(os.path.dirname(a.energy_txt), "energy.png")  # not energy_energy.png
    else:
        default = es.default_png(a.energy_txt, "energy")
    out = None if a.no_plot else (a.out or default)
    analyse(a.energy_txt, out, a.max_rel_error, bounds, a.reference)
    return bounds.exit_status()


if __name__ == "__main__":
    es.main_wrapper(main)
