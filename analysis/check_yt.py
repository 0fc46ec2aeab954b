"""Check that yt (4.1, GADGET-HDF5 frontend) reads an emden snapshot correctly.

1. Layout checks (with h5py) of what yt 4.1 depends on: the Header attributes
   it reads (Time, BoxSize, MassTable, NumFilesPerSnapshot, NumPart_ThisFile),
   the other SPEC Header attributes, no Header attribute 'Code' (yt 4.1 calls
   .decode() on it and crashes on a str, or picks the SWIFT reader), no group
   Constants/Policy/FOF/Group/Subhalo, no Parameters attribute named like a
   Header attribute (yt merges Parameters into the header, so it would
   override it), OmegaLambda == 0 (else yt treats the run as cosmological),
   a Units group (UnitEnergy_in_cgs, if present, = UnitMass UnitVelocity^2).
   --layout-only stops here, without importing yt.
2. yt.load(path, unit_base=<Units group>, bounding_box=..., kernel_name=...):
   unit_base holds UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s
   and UnitEnergy_in_cgs (else yt assumes (km/s)^2 for InternalEnergy); the
   kernel is Header/Kernel in yt's spelling.  For an open
   boundary (BoxSize 0) a box enclosing all particles with a margin (the
   largest SmoothingLength plus 5% of the extent); for a periodic box with
   Header BoxMin/BoxMax not [0, BoxSize) that box, made periodic again with
   ds.force_periodicity().  The dataset class must be GadgetHDF5Dataset.
3. After matching particles by ParticleIDs, yt's ("gas", "density") in
   g/cm^3 divided by UnitMass_in_g / UnitLength_in_cm^3 must equal
   PartType0/Density to relative 1e-10; likewise positions, masses,
   smoothing lengths and internal energies (in code units); the time too.
4. Renders a ("gas", "density") ProjectionPlot along z to the PNG and
   reports the projected mass relative to the particle mass.

Prints 'name = value' lines and 'PASS:'/'FAIL:' lines; the last line is
check_yt = pass|fail.  Exit status: 0 all checks pass; 1 a check failed;
2 bad input (no such file, not a snapshot).  See analysis/YT_NOTES.md.
"""

import argparse
import os
import shutil
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

YT_HEADER_NEEDS = ("Time", "BoxSize", "MassTable", "NumFilesPerSnapshot", "NumPart_ThisFile")
SPEC_HEADER = ("Time", "NumPart_ThisFile", "NumPart_Total", "NumPart_Total_HighWord",
               "MassTable", "NumFilesPerSnapshot", "BoxSize", "Dimension", "Redshift",
               "Omega0", "OmegaLambda", "HubbleParam", "Flag_DoublePrecision")
VETO_GROUPS = ("Constants", "Policy", "FOF", "Group", "Subhalo")
UNIT_KEYS = ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")
ENERGY_KEY = "UnitEnergy_in_cgs"
# emden kernel names -> yt's kernel_name
YT_KERNELS = {"cubic": "cubic", "quartic": "quartic", "quintic": "quintic",
              "wendland_c2": "wendland2", "wendland_c4": "wendland4",
              "wendland_c6": "wendland6", "wendland2": "wendland2",
              "wendland4": "wendland4", "wendland6": "wendland6"}
RTOL = 1e-10


class Checks:
    def __init__(self):
        self.failed = []

    def ok(self, name, cond, detail=""):
        print("%s: %s%s" % ("PASS" if cond else "FAIL", name, (" (" + detail + ")") if detail
                            else ""), flush=True)
        if not cond:
            self.failed.append(name)
        return cond


def rel_diff(a, b):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    scale = np.maximum(np.abs(b), 1e-300)
    return float(np.max(np.abs(a - b) / scale)) if a.size else 0.0


def layout_checks(path, checks):
    """h5py-level checks of what yt needs; returns (header, units)."""
    import h5py
    with h5py.File(path, "r") as f:
        hd = f["Header"].attrs
        for k in YT_HEADER_NEEDS:
            checks.ok("Header attribute %s present (yt needs it)" % k, k in hd)
        missing = [k for k in SPEC_HEADER if k not in hd]
        checks.ok("Header has every SPEC attribute", not missing,
                  "missing: " + ", ".join(missing) if missing else "")
        checks.ok("no Header attribute 'Code' (breaks yt 4.1 GADGET detection)",
                  "Code" not in hd)
        vetoed = [g for g in VETO_GROUPS if g in f]
        checks.ok("no group Constants/Policy/FOF/Group/Subhalo", not vetoed,
                  ", ".join(vetoed))
        if "Parameters" in f:
            pa = f["Parameters"].attrs
            clash = sorted(k for k in set(pa.keys()) & set(hd.keys())
                           if not np.array_equal(np.asarray(pa[k]), np.asarray(hd[k])))
            checks.ok("no Parameters attribute shadows a Header attribute with another value",
                      not clash, ", ".join(clash))
        ol = float(np.asarray(hd.get("OmegaLambda", 0.0)).ravel()[0])
        checks.ok("OmegaLambda == 0 (non-cosmological for yt)", ol == 0.0, "%g" % ol)
        units = {}
        if checks.ok("Units group present", "Units" in f):
            ua = f["Units"].attrs
            for k in UNIT_KEYS:
                if checks.ok("Units/%s present" % k, k in ua):
                    units[k] = float(np.asarray(ua[k]).ravel()[0])
            if ENERGY_KEY in ua:
                units[ENERGY_KEY] = float(np.asarray(ua[ENERGY_KEY]).ravel()[0])
        g = f["PartType0"]
        for name in ("Coordinates", "Masses", "ParticleIDs", "Density", "SmoothingLength"):
            checks.ok("PartType0/%s present" % name, name in g)
        if "ParticleIDs" in g:
            checks.ok("ParticleIDs are uint64", g["ParticleIDs"].dtype == np.uint64,
                      str(g["ParticleIDs"].dtype))
    return units


def main(argv):
    p = es.ArgParser(prog="check_yt.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot", help="emden snapshot (HDF5)")
    p.add_argument("--out", help="projection PNG (default <snapshot>_yt.png)")
    p.add_argument("--axis", default="z", choices=["x", "y", "z"], help="projection axis (z)")
    p.add_argument("--pixels", type=int, default=400, help="projection buffer size (400)")
    p.add_argument("--layout-only", action="store_true",
                   help="only the h5py layout checks (step 1), without importing yt")
    a = p.parse_args(argv)
    if a.pixels < 16:
        p.error("--pixels must be at least 16")

    snap = es.read_snapshot(a.snapshot)
    checks = Checks()
    units = layout_checks(a.snapshot, checks)
    if any(k not in units for k in UNIT_KEYS):
        print("check_yt = fail")
        return 1
    L, M, V = (units[k] for k in UNIT_KEYS)
    if ENERGY_KEY in units:
        checks.ok("Units/UnitEnergy_in_cgs = UnitMass_in_g UnitVelocity_in_cm_per_s^2",
                  abs(units[ENERGY_KEY] / (M * V * V) - 1.0) <= 1e-12,
                  "%g vs %g" % (units[ENERGY_KEY], M * V * V))
    else:
        print("note: no Units/UnitEnergy_in_cgs; passing UnitMass_in_g UnitVelocity^2 to yt "
              "(yt 4.1 would assume (km/s)^2 for InternalEnergy)")
    if a.layout_only:
        print("check_yt = %s" % ("fail" if checks.failed else "pass"))
        return 1 if checks.failed else 0
    if "ids" not in snap or "rho" not in snap or "h" not in snap:
        print("check_yt = fail")
        return 1
    ids = snap["ids"]
    if not checks.ok("ParticleIDs unique", np.unique(ids).size == ids.size):
        print("check_yt = fail")
        return 1
    checks.ok("ParticleIDs below 2^53 (yt returns them as float64)",
              int(ids.max()) < 2 ** 53 if ids.size else True)

    try:
        import yt
    except ImportError as exc:
        raise es.AnalysisError("cannot import yt (%s); use Debian's /usr/bin/python3" % exc)
    yt.set_log_level(40)
    es.report("yt_version", yt.__version__)

    # the Units group as unit_base; UnitEnergy_in_cgs matters: without it yt 4.1
    # assumes (km/s)^2 for InternalEnergy.  (UnitTime_in_s is not used by yt.)
    unit_base = {"UnitLength_in_cm": L, "UnitMass_in_g": M, "UnitVelocity_in_cm_per_s": V,
                 ENERGY_KEY: units.get(ENERGY_KEY, M * V * V)}
    kwargs = {"unit_base": unit_base}
    periodic, lo, hi = snap["box"]
    bs = float(np.asarray(snap["header"].get("BoxSize", 0.0)).ravel()[0])
    force_periodic = False
    if periodic:
        if not (np.allclose(lo, 0.0) and np.allclose(hi, bs)):
            kwargs["bounding_box"] = [[float(lo[i]), float(hi[i])] for i in range(3)]
            force_periodic = True
        es.report("boundary", "periodic")
    else:
        pmin = snap["pos"].min(axis=0)
        pmax = snap["pos"].max(axis=0)
        margin = float(snap["h"].max()) + 0.05 * float((pmax - pmin).max())
        margin = max(margin, 1e-6 * max(1.0, float(np.abs(snap["pos"]).max())))
        kwargs["bounding_box"] = [[float(pmin[i] - margin), float(pmax[i] + margin)]
                                  for i in range(3)]
        es.report("boundary", "open")
    kname = es.kernel_name(snap["header"])
    if kname is not None and kname.lower() in YT_KERNELS:
        kwargs["kernel_name"] = YT_KERNELS[kname.lower()]
    es.report("kernel", kwargs.get("kernel_name", "cubic (yt default)"))
    call = "yt.load(%r, unit_base=%r%s%s)" % (
        a.snapshot, unit_base,
        ", bounding_box=%r" % (kwargs["bounding_box"],) if "bounding_box" in kwargs else "",
        ", kernel_name=%r" % kwargs["kernel_name"] if "kernel_name" in kwargs else "")
    print("yt_load_call = " + call)
    try:
        ds = yt.load(a.snapshot, **kwargs)
    except Exception as exc:  # yt raises many kinds
        checks.ok("yt.load succeeds", False, "%s: %s" % (type(exc).__name__, exc))
        print("check_yt = fail")
        return 1
    if force_periodic:
        ds.force_periodicity()
    cls = type(ds).__name__
    es.report("yt_dataset_class", cls)
    if not checks.ok("yt chose the GADGET HDF5 frontend", cls == "GadgetHDF5Dataset", cls):
        print("check_yt = fail")
        return 1
    es.report("yt_domain_left_edge", ds.domain_left_edge.to("code_length").d)
    es.report("yt_domain_right_edge", ds.domain_right_edge.to("code_length").d)
    es.report("yt_periodicity", "%s" % (tuple(bool(x) for x in ds.periodicity),))
    checks.ok("yt: non-cosmological", not ds.cosmological_simulation)
    t_yt = float(ds.current_time.in_cgs().d)
    t_code = snap["time"] * L / V
    checks.ok("yt current_time equals Header/Time", abs(t_yt - t_code) <= RTOL * max(abs(t_code),
                                                                                     1e-300),
              "%g s vs %g s" % (t_yt, t_code))

    ad = ds.all_data()
    try:
        yid = ad["PartType0", "ParticleIDs"].d
        yrho = ad["gas", "density"].in_cgs().d / (M / L ** 3)
        ypos = ad["PartType0", "Coordinates"].in_cgs().d / L
        ymass = ad["PartType0", "Masses"].in_cgs().d / M
        yh = ad["PartType0", "SmoothingLength"].in_cgs().d / L
        yu = ad["PartType0", "InternalEnergy"].in_cgs().d / (V * V)
    except Exception as exc:
        checks.ok("yt reads the particle fields", False, "%s: %s" % (type(exc).__name__, exc))
        print("check_yt = fail")
        return 1
    es.report("yt_particles", yid.size)
    if not checks.ok("yt sees every particle", yid.size == snap["n"],
                     "%d vs %d" % (yid.size, snap["n"])):
        print("check_yt = fail")
        return 1
    oy = np.argsort(yid, kind="stable")
    oh = np.argsort(ids.astype(np.float64), kind="stable")
    checks.ok("ParticleIDs match", np.array_equal(yid[oy], ids[oh].astype(np.float64)))
    d_rho = rel_diff(yrho[oy], snap["rho"][oh])
    es.report("density_max_rel_diff", d_rho)
    checks.ok("yt (gas, density) equals PartType0/Density to %g" % RTOL, d_rho <= RTOL)
    box_scale = float(np.abs(snap["pos"]).max()) or 1.0
    d_pos = float(np.max(np.abs(ypos[oy] - snap["pos"][oh]))) / box_scale
    es.report("position_max_rel_diff", d_pos)
    checks.ok("positions agree", d_pos <= RTOL)
    for label, yv, hv in (("masses", ymass, snap["mass"]), ("smoothing lengths", yh, snap["h"]),
                          ("internal energies", yu, snap["u"])):
        dv = rel_diff(yv[oy], hv[oh])
        es.report(label.replace(" ", "_") + "_max_rel_diff", dv)
        checks.ok("%s agree" % label, dv <= RTOL)

    out = a.out or es.default_png(a.snapshot, "yt")
    outdir = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(outdir):
        raise es.AnalysisError("cannot write %s: folder %s does not exist" % (out, outdir))
    try:
        prj = yt.ProjectionPlot(ds, a.axis, ("gas", "density"),
                                buff_size=(a.pixels, a.pixels))
        prj.annotate_title("%s  t = %.4g" % (os.path.basename(a.snapshot), snap["time"]))
        frb = prj.frb["gas", "density"].in_cgs().d / (M / L ** 2)
        saved = prj.save(out)
        if os.path.abspath(saved[0]) != os.path.abspath(out):
            shutil.move(saved[0], out)
    except Exception as exc:
        checks.ok("ProjectionPlot renders", False, "%s: %s" % (type(exc).__name__, exc))
        print("check_yt = fail")
        return 1
    es.report("figure", out)
    finite = bool(np.all(np.isfinite(frb))) and frb.max() > 0
    checks.ok("projection finite and non-zero", finite)
    width = prj.width  # (x width, y width) as yt quantities
    area = float(width[0].in_cgs().d) * float(width[1].in_cgs().d) / L ** 2
    proj_mass = float(frb.mean()) * area
    es.report("projection_mass_ratio", proj_mass / float(snap["mass"].sum()),
              "projected column x area / particle mass")

    ok = not checks.failed
    print("check_yt = %s" % ("pass" if ok else "fail"))
    return 0 if ok else 1


if __name__ == "__main__":
    es.main_wrapper(main)
