"""Does pynbody's GADGET-HDF reader read this snapshot, with the right units?

pynbody is not packaged for Debian, so this script follows, step by step, what its
GadgetHDFSnap reader (pynbody/snapshot/gadgethdf.py, pynbody 2.x) reads from a file,
written from its public source:

 1. it claims a file that is HDF5 and has a group PartType0..PartType5 (and no FOF,
    Policy, ... for the SubFind/SWIFT/EAGLE readers); particle counts from ParticleIDs;
 2. units from the Units group (else Parameters): UnitVelocity_in_cm_per_s must be there
    (else "No unit information", gadget default units), UnitLength_in_cm, UnitMass_in_g,
    UnitTime_in_s (else length / velocity);
 3. "parameter attributes" are the Parameters group's if it is non-empty, else the
    Header's; if HubbleParam is among them the file is cosmological for pynbody and every
    array needs a_scaling/h_scaling (or aexp-/h-scale-exponent) attributes;
 4. properties omegaM0, omegaL0, h, boxsize from Omega0, OmegaLambda, HubbleParam, BoxSize
    of the parameter attributes; the time from Time_GYR there, or else from a cosmology,
    which needs Omega0 and HubbleParam (KeyError 'Omega0' without them);
 5. each array's units from its VarDescription ("U_M U_L^-3 ..."; powers after '^'),
    checked against CGSConversionFactor to 1e-3 (UnitsException otherwise), times
    a^aexp h^hexp.

Prints one "ok"/"FAIL" line per check, the cgs density and position range it infers, and
exits 1 if any check fails (2 for bad input).
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

UNIT_NAMES = ("U_V", "U_L", "U_M", "U_T")


class Checks:
    def __init__(self):
        self.failed = 0

    def ok(self, what, cond, detail=""):
        print("%s %s%s" % ("ok  " if cond else "FAIL", what, (": " + detail) if detail else ""),
              flush=True)
        if not cond:
            self.failed += 1
        return cond


def parse_description(desc, unitvar):
    """cgs factor of a VarDescription, the way pynbody's _get_units_from_description reads
    it: for each unit name found, power 1 (-1 after '/'), or the number after '^' (the
    description's last character is dropped before the number is read)."""
    factor = 1.0
    for name in UNIT_NAMES:
        if name not in desc:
            continue
        power = 1.0
        s = desc.find(name)
        if s > 0 and desc[s - 1] == "/":
            power = -1.0
        if len(desc) > s + len(name) and desc[s + len(name)] == "^":
            if desc[s + len(name) + 1] == "-":
                power *= -float(desc[s + len(name) + 2:-1].split()[0])
            else:
                power *= float(desc[s + len(name) + 1:-1].split()[0])
        factor *= unitvar[name] ** power
    return factor


def main(argv):
    p = es.ArgParser(prog="check_pynbody.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot", help="emden snapshot (HDF5)")
    a = p.parse_args(argv)
    h5py = es._h5py()
    if not os.path.isfile(a.snapshot):
        raise es.AnalysisError("snapshot %s: no such file" % a.snapshot)
    if not h5py.is_hdf5(a.snapshot):
        raise es.AnalysisError("snapshot %s: not an HDF5 file" % a.snapshot)
    c = Checks()
    with h5py.File(a.snapshot, "r") as f:
        types = [g for g in ("PartType%d" % k for k in range(6)) if g in f]
        c.ok("claimed by GadgetHDFSnap (a PartType group)", bool(types), ", ".join(types))
        others = [g for g in ("FOF", "Policy", "Config", "Subhalo", "Group") if g in f]
        c.ok("no group that routes it to SubFind/SWIFT/Arepo/EAGLE readers", not others,
             ", ".join(others))
        n = f["PartType0/ParticleIDs"].shape[0] if "PartType0/ParticleIDs" in f else 0
        c.ok("PartType0/ParticleIDs gives the particle count", n > 0, "%d" % n)

        atr = dict(f["Units"].attrs) if "Units" in f else dict(f["Parameters"].attrs) if "Parameters" in f else {}
        if not c.ok("units: UnitVelocity_in_cm_per_s found", "UnitVelocity_in_cm_per_s" in atr):
            return 1
        V = float(np.ravel(atr["UnitVelocity_in_cm_per_s"])[0])
        L = float(np.ravel(atr["UnitLength_in_cm"])[0])
        M = float(np.ravel(atr["UnitMass_in_g"])[0])
        T = float(np.ravel(atr["UnitTime_in_s"])[0]) if "UnitTime_in_s" in atr else L / V
        unitvar = {"U_V": V, "U_L": L, "U_M": M, "U_T": T}
        print("units: L = %.6g cm, M = %.6g g, V = %.6g cm/s, T = %.6g s" % (L, M, V, T))

        params = dict(f["Parameters"].attrs) if "Parameters" in f and len(f["Parameters"].attrs) else {}
        patr = params if params else dict(f["Header"].attrs)
        print("parameter attributes from: %s" % ("Parameters" if params else "Header"))
        for k in ("Omega0", "OmegaLambda", "HubbleParam"):
            c.ok("parameter attributes have %s" % k, k in patr,
                 "%s" % (np.ravel(patr[k])[0] if k in patr else "KeyError %r in pynbody" % k))
        has_time = "Time_GYR" in patr
        c.ok("time from Time_GYR (no cosmology needed)", has_time or ("Omega0" in patr and "HubbleParam" in patr),
             "%.6g Gyr" % float(np.ravel(patr["Time_GYR"])[0]) if has_time else "from a cosmology")
        if has_time:
            t_code = float(np.ravel(f["Header"].attrs["Time"])[0])
            gyr = float(np.ravel(patr["Time_GYR"])[0])
            c.ok("Time_GYR = Header/Time x UnitTime_in_s", np.isclose(gyr, t_code * T / 3.15576e16, rtol=1e-6),
                 "%.6g vs %.6g" % (gyr, t_code * T / 3.15576e16))
        cosmo = "HubbleParam" in patr
        g = f["PartType0"]
        for name in g:
            ds = g[name]
            at = ds.attrs
            if cosmo:
                has_a = "aexp-scale-exponent" in at or "a_scaling" in at
                has_h = "h-scale-exponent" in at or "h_scaling" in at
                c.ok("%s: cosmological factors present (pynbody needs them with HubbleParam)" % name,
                     has_a and has_h)
            if not c.ok("%s: VarDescription present (else pynbody gives NoUnit)" % name,
                        "VarDescription" in at):
                continue
            desc = es._decode(at["VarDescription"])
            fac = parse_description(desc, unitvar)
            want = float(np.ravel(at["CGSConversionFactor"])[0])
            c.ok("%s: VarDescription %r parses to the CGSConversionFactor" % (name, desc),
                 np.isclose(fac, want, rtol=1e-3), "%.6g vs %.6g" % (fac, want))
            if "to_cgs" in at:
                c.ok("%s: and equals to_cgs" % name, np.isclose(fac, float(np.ravel(at["to_cgs"])[0]), rtol=1e-12))
        if "Density" in g:
            rho = g["Density"][()] * parse_description(es._decode(g["Density"].attrs["VarDescription"]), unitvar)
            print("density (g/cm^3): %.6g .. %.6g" % (rho.min(), rho.max()))
        pos = g["Coordinates"][()] * L
        print("positions (cm): %.6g .. %.6g" % (pos.min(), pos.max()))
    print("%d checks failed" % c.failed if c.failed else "pynbody's reader logic: all checks passed")
    return 1 if c.failed else 0


if __name__ == "__main__":
    es.main_wrapper(main)
