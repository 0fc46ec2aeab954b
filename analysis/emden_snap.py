"""Shared helpers for the emden analysis scripts.

Reading:
  read_snapshot(path)  -> dict of numpy arrays and metadata of one emden
                          (GADGET-style HDF5) snapshot
  cgs(snap, key)       -> a field of it in cgs units (its dataset's to_cgs factor)
  units_of(snap, key)  -> the dataset's unit text ("code mass / code length^3")
  read_energy(path)    -> dict of columns of an energy.txt file
  read_reference(name) -> the 1D Lagrangian reference of "evrard" or
                          "polytrope_collapse": {"energy": columns, "profiles":
                          {time: columns}} (analysis/reference/)
  yt_load(path)        -> yt dataset with the file's units, kernel and domain
                          (yt's GADGET reader reads none of them from the file)

Command-line plumbing shared by every script:
  ArgParser            argparse.ArgumentParser that reports bad options as a
                       one-line "analysis: error: ..." and exits 2
  AnalysisError        raised for bad input; main_wrapper() turns it into the
                       same one-line message and exit status 2
  report(name, value)  prints "name = value" (machine-greppable)
  Bounds               collects --max-... checks; exit status 1 if one fails

Exit status convention of all scripts: 0 success, 1 a --max-... bound given on
the command line was exceeded, 2 bad input.

Only numpy and h5py are needed here; matplotlib is imported lazily through
plt() with the non-interactive Agg backend.
"""

import argparse
import math
import os
import sys

import numpy as np

try:
    import tomllib as _toml
except ImportError:  # Python < 3.11
    _toml = None

EXIT_OK = 0
EXIT_BOUND = 1
EXIT_BAD_INPUT = 2


class AnalysisError(Exception):
    """Bad input: missing file, wrong layout, nonsensical option value."""


# --------------------------------------------------------------- CLI helpers

class ArgParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, 'analysis: error: ...', exit 2."""

    def error(self, message):
        sys.stderr.write("analysis: error: %s: %s (see --help)\n" % (self.prog, message))
        sys.exit(EXIT_BAD_INPUT)


def main_wrapper(main):
    """Run main(argv) and map exceptions to the exit-status convention."""
    try:
        rc = main(sys.argv[1:])
    except AnalysisError as exc:
        sys.stderr.write("analysis: error: %s\n" % (" ".join(str(exc).split()),))
        rc = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        rc = 130
    sys.exit(rc if rc is not None else EXIT_OK)


def fmt(value):
    """Format a number for 'name = value' lines (full precision, parseable)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return "%d" % value
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return "%.6g" % v if v != 0 else "0"
    if isinstance(value, (list, tuple, np.ndarray)):
        return " ".join(fmt(x) for x in value)
    return str(value)


def report(name, value, note=None):
    """Print one machine-greppable line: 'name = value'  [# note]."""
    line = "%s = %s" % (name, fmt(value))
    if note:
        line += "  # " + note
    print(line, flush=True)


class Bounds:
    """Collects --max-... checks; exit_status() is 1 if any was exceeded."""

    def __init__(self):
        self.failed = []

    def check(self, name, value, bound):
        """Check value <= bound (no-op when bound is None). NaN fails."""
        if bound is None:
            return True
        ok = bool(np.isfinite(value)) and value <= bound
        if not ok:
            self.failed.append((name, value, bound))
            print("FAIL: %s = %s exceeds the bound %s" % (name, fmt(value), fmt(bound)),
                  flush=True)
        else:
            print("PASS: %s = %s <= %s" % (name, fmt(value), fmt(bound)), flush=True)
        return ok

    def exit_status(self):
        return EXIT_BOUND if self.failed else EXIT_OK


def positive_float(text):
    """argparse type: a finite float > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("%r is not a number" % text)
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError("%r must be a positive number" % text)
    return v


def nonneg_float(text):
    """argparse type: a finite float >= 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("%r is not a number" % text)
    if not (np.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError("%r must be a non-negative number" % text)
    return v


def parse_number(text):
    """Parse '1.4', '5/3', '1e-3' into a float (argparse type)."""
    s = str(text).strip()
    try:
        if "/" in s:
            a, b = s.split("/", 1)
            v = float(a) / float(b)
        else:
            v = float(s)
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError("%r is not a number" % text)
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError("%r is not finite" % text)
    return v


def default_png(path, suffix):
    """'<dir>/<stem>_<suffix>.png' next to the input file."""
    stem, _ = os.path.splitext(path)
    return "%s_%s.png" % (stem, suffix)


def plt():
    """matplotlib.pyplot with the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot
    return pyplot


def save_figure(fig, path):
    """Save a figure, turning an unwritable path into AnalysisError."""
    try:
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(d):
            raise AnalysisError("cannot write %s: folder %s does not exist" % (path, d))
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise AnalysisError("cannot write %s: %s" % (path, exc))
    finally:
        plt().close(fig)
    report("figure", path)


# ------------------------------------------------------------ attribute values

def _decode(value):
    """HDF5 attribute -> plain Python/numpy value (bytes decoded to str)."""
    if isinstance(value, (bytes, np.bytes_)):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in ("S", "O", "U"):
            out = [_decode(v) for v in value.ravel()]
            return out[0] if len(out) == 1 else out
        if value.shape == ():
            return value[()]
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def parse_param_value(value):
    """A Parameters attribute -> Python value.

    emden stores each parameter either as a number/bool or as a string holding
    its TOML literal ('1.4', 'true', '"cubic"', '[1, 2]').  Numbers are
    returned as they are; strings are parsed as TOML literals, and a string
    that is not valid TOML is returned unchanged.
    """
    value = _decode(value)
    if isinstance(value, str):
        s = value.strip()
        if _toml is not None:
            try:
                return _toml.loads("v = " + s)["v"]
            except Exception:
                pass
        low = s.lower()
        if low in ("true", "false"):
            return low == "true"
        try:
            return int(s.replace("_", ""))
        except ValueError:
            pass
        try:
            return float(s.replace("_", ""))
        except ValueError:
            pass
        if len(s) >= 2 and s[0] == s[-1] and s[0] in "\"'":
            return s[1:-1]
        return value
    if isinstance(value, np.ndarray) and value.size == 1:
        return value.ravel()[0].item()
    return value


# ------------------------------------------------------------------ snapshots

# dataset name -> key in the returned dict
_DATASETS = [
    ("Coordinates", "pos"),
    ("Velocities", "vel"),
    ("Masses", "mass"),
    ("InternalEnergy", "u"),
    ("Density", "rho"),
    ("SmoothingLength", "h"),
    ("Pressure", "pressure"),
    ("Acceleration", "acc"),
    ("ViscosityAlpha", "alpha"),
    ("Potential", "pot"),
    ("GravityAcceleration", "grav_acc"),
    ("ParticleIDs", "ids"),
]

_REQUIRED = ("Coordinates", "Velocities", "InternalEnergy")


def _h5py():
    try:
        import h5py
    except ImportError:
        raise AnalysisError("h5py is not importable by %s; use Debian's /usr/bin/python3"
                            % sys.executable)
    return h5py


def read_snapshot(path, fields=None):
    """Read an emden snapshot (GADGET-style HDF5).

    Returns a dict with numpy arrays
      pos (N,3), vel (N,3), mass (N), u (N), rho (N), h (N; the SmoothingLength
      dataset as stored, i.e. the kernel support radius), pressure (N),
      acc (N,3), pot (N; only if Potential exists), grav_acc (N,3; only if
      GravityAcceleration exists), ids (N, uint64)
    and metadata
      time (Header/Time), n (particle count), header (dict of all Header
      attributes), units, params (Parameters, values parsed from TOML
      literals), code (Code group attributes), attrs (per-dataset attribute
      dicts), box (see box_of), path.
    Datasets other than Coordinates, Velocities, InternalEnergy and
    Masses/MassTable are optional; missing ones are absent from the dict.
    'fields' optionally restricts which keys (of the list above) are read.
    Raises AnalysisError on a missing or malformed file.
    """
    h5py = _h5py()
    if not os.path.isfile(path):
        raise AnalysisError("snapshot %s: no such file" % path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise AnalysisError("snapshot %s: not a readable HDF5 file (%s)" % (path, exc))
    with f:
        if "Header" not in f:
            raise AnalysisError("snapshot %s: no Header group" % path)
        header = {k: _decode(v) for k, v in f["Header"].attrs.items()}
        if "Time" not in header:
            raise AnalysisError("snapshot %s: Header has no attribute Time" % path)
        groups = [k for k in f.keys() if k.startswith("PartType")]
        others = [g for g in groups if g != "PartType0"
                  and "Coordinates" in f[g] and f[g]["Coordinates"].shape[0] > 0]
        if others:
            raise AnalysisError("snapshot %s: particle types other than gas (%s) are not "
                                "supported" % (path, ", ".join(others)))
        if "PartType0" not in f:
            raise AnalysisError("snapshot %s: no PartType0 group" % path)
        g = f["PartType0"]
        for name in _REQUIRED:
            if name not in g:
                raise AnalysisError("snapshot %s: PartType0 has no dataset %s" % (path, name))
        snap = {"path": path, "header": header,
                "time": float(np.asarray(header["Time"]).ravel()[0]), "attrs": {}}
        n = g["Coordinates"].shape[0]
        snap["n"] = n
        for dname, key in _DATASETS:
            if fields is not None and key not in fields and dname not in _REQUIRED \
                    and key != "mass":
                continue
            if dname not in g:
                continue
            ds = g[dname]
            if ds.shape[0] != n:
                raise AnalysisError("snapshot %s: PartType0/%s has %d rows, Coordinates %d"
                                    % (path, dname, ds.shape[0], n))
            arr = ds[()]
            if key != "ids":
                arr = np.asarray(arr, dtype=np.float64)
            snap[key] = arr
            snap["attrs"][dname] = {k: _decode(v) for k, v in ds.attrs.items()}
        if "mass" not in snap:
            mt = np.asarray(header.get("MassTable", np.zeros(6)), dtype=np.float64).ravel()
            if mt.size == 0 or mt[0] <= 0:
                raise AnalysisError("snapshot %s: no PartType0/Masses and MassTable[0] = 0"
                                    % path)
            snap["mass"] = np.full(n, mt[0])
        for key in ("pos", "vel", "acc", "grav_acc"):
            if key in snap and snap[key].shape != (n, 3):
                raise AnalysisError("snapshot %s: %s has shape %s, expected (%d, 3)"
                                    % (path, key, snap[key].shape, n))
        snap["units"] = ({k: _decode(v) for k, v in f["Units"].attrs.items()}
                         if "Units" in f else {})
        snap["params"] = ({k: parse_param_value(v) for k, v in f["Parameters"].attrs.items()}
                          if "Parameters" in f else {})
        snap["code"] = ({k: _decode(v) for k, v in f["Code"].attrs.items()}
                        if "Code" in f else {})
    snap["box"] = box_of(header)
    return snap


def box_of(header):
    """Simulation domain from Header attributes.

    Returns (periodic, lo, hi) with lo/hi 3-vectors.  BoxMin/BoxMax (if
    present) take precedence; else BoxSize > 0 means [0, BoxSize)^3; else the
    boundary is open and lo/hi are None.
    """
    if "BoxMin" in header and "BoxMax" in header:
        lo = np.asarray(header["BoxMin"], dtype=np.float64).ravel()
        hi = np.asarray(header["BoxMax"], dtype=np.float64).ravel()
        if lo.size == 1:
            lo = np.repeat(lo, 3)
        if hi.size == 1:
            hi = np.repeat(hi, 3)
        if np.all(hi > lo):
            return True, lo, hi
    bs = np.asarray(header.get("BoxSize", 0.0), dtype=np.float64).ravel()
    if bs.size and np.any(bs > 0):
        size = np.repeat(bs[0], 3) if bs.size == 1 else bs[:3]
        return True, np.zeros(3), size.astype(np.float64)
    return False, None, None


def param(snap, key, default=None):
    """A run parameter ('eos.gamma') from the snapshot's Parameters group."""
    p = snap.get("params", {})
    if key in p:
        return p[key]
    return default


def gamma_of(snap, default=5.0 / 3.0):
    """eos.gamma from Parameters (number or TOML-literal string), else default."""
    v = param(snap, "eos.gamma", None)
    try:
        v = float(v)
        if np.isfinite(v) and v > 1:
            return v
    except (TypeError, ValueError):
        pass
    return default


def kernel_name(header):
    """The kernel name stored in the Header (any string attribute named *kernel*)."""
    for k, v in header.items():
        if "kernel" in k.lower() and isinstance(v, str):
            return v
    return None


def separation(pos, centre, box):
    """pos - centre with the minimum-image convention for a periodic box."""
    d = np.asarray(pos, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    periodic, lo, hi = box
    if periodic:
        L = hi - lo
        d -= L * np.round(d / L)
    return d


_KEY_TO_DATASET = {key: d for d, key in _DATASETS}


def cgs(snap, key):
    """snap[key] in cgs: multiplied by its dataset's to_cgs attribute (e.g. 'rho' in g/cm^3)."""
    if key not in snap:
        raise AnalysisError("snapshot %s: no field %r" % (snap.get("path"), key))
    attrs = snap["attrs"].get(_KEY_TO_DATASET.get(key, ""), {})
    if "to_cgs" not in attrs:
        raise AnalysisError("snapshot %s: field %r has no to_cgs attribute" % (snap.get("path"), key))
    return snap[key] * float(np.asarray(attrs["to_cgs"]).ravel()[0])


def units_of(snap, key):
    """The Units attribute of the dataset behind snap[key] (code units, in words)."""
    return snap["attrs"].get(_KEY_TO_DATASET.get(key, ""), {}).get("Units", "")


def read_reference(name, reference_dir=None):
    """The 1D Lagrangian reference 'evrard' or 'polytrope_collapse' (analysis/reference/):
    {'energy': {column: array} (time E_kin E_therm E_pot E_tot, every 0.01),
     'profiles': {time: {column: array}} (m r rho u P v of the zones)}."""
    d = reference_dir or os.path.join(os.path.dirname(os.path.abspath(__file__)), "reference")
    if name not in ("evrard", "polytrope_collapse"):
        raise AnalysisError("no 1D reference %r (evrard, polytrope_collapse)" % name)
    energy = read_energy(os.path.join(d, name + "_1d.txt"))
    prof = read_energy(os.path.join(d, name + "_1d_profiles.txt"))
    profiles = {}
    for t in np.unique(prof["time"]):
        sel = prof["time"] == t
        profiles[float(t)] = {k: v[sel] for k, v in prof.items() if k != "time"}
    return {"energy": energy, "profiles": profiles}


YT_KERNELS = {"cubic": "cubic", "quartic": "quartic", "quintic": "quintic",
              "wendland_c2": "wendland2", "wendland_c4": "wendland4", "wendland_c6": "wendland6"}


def yt_load_kwargs(path):
    """The yt.load keyword arguments for an emden snapshot: unit_base from its Units group,
    kernel_name from Header/Kernel, and a bounding_box where yt cannot derive the domain
    (open boundaries: the particles' extent plus the largest kernel support; periodic boxes
    that are not [0, BoxSize)^3: BoxMin/BoxMax).  Returns (kwargs, needs_force_periodicity)."""
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        u = f["Units"].attrs
        unit_base = {k: float(np.asarray(u[k]).ravel()[0]) for k in
                     ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")}
        unit_base["UnitEnergy_in_cgs"] = unit_base["UnitMass_in_g"] * unit_base["UnitVelocity_in_cm_per_s"] ** 2
        header = {k: _decode(v) for k, v in f["Header"].attrs.items()}
        kw = {"unit_base": unit_base}
        kname = header.get("Kernel")
        if kname in YT_KERNELS:
            kw["kernel_name"] = YT_KERNELS[kname]
        periodic, lo, hi = box_of(header)
        force = False
        if not periodic:
            pos = f["PartType0/Coordinates"][()]
            hs = f["PartType0/SmoothingLength"][()] if "SmoothingLength" in f["PartType0"] else [0.0]
            a, b = pos.min(axis=0), pos.max(axis=0)
            margin = float(np.max(hs)) + 0.05 * float((b - a).max())
            kw["bounding_box"] = [[float(a[i] - margin), float(b[i] + margin)] for i in range(3)]
        elif np.any(lo != 0) or np.any(hi != hi[0]):
            kw["bounding_box"] = [[float(lo[i]), float(hi[i])] for i in range(3)]
            force = True
    return kw, force


def yt_load(path, **extra):
    """yt.load(path) with the units, kernel and domain of the file (see yt_load_kwargs), so
    that yt's fields come out in correct cgs.  yt's GADGET-HDF5 reader (4.1 and later)
    takes no unit from the file: without unit_base it assumes 1 kpc, 1e10 Msun, 1 km/s."""
    try:
        import yt
    except ImportError:
        raise AnalysisError("yt is not importable by %s (Debian: python3-yt)" % sys.executable)
    kw, force = yt_load_kwargs(path)
    kw.update(extra)
    ds = yt.load(path, **kw)
    if force:
        ds.force_periodicity()
    return ds


# --------------------------------------------------------------- energy.txt

def read_energy(path):
    """Parse an energy.txt: first line '# col1 col2 ...', then rows of numbers.

    Returns a dict column name -> float64 array (in file order).  Further
    lines starting with '#' and blank lines are skipped.
    """
    if not os.path.isfile(path):
        raise AnalysisError("energy file %s: no such file" % path)
    names = None
    rows = []
    with open(path, "r") as fh:
        for lineno, line in enumerate(fh, 1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                if names is None:
                    names = s.lstrip("#").split()
                continue
            if names is None:
                raise AnalysisError("energy file %s: line %d: data before the '# col1 col2 ...'"
                                    " header line" % (path, lineno))
            parts = s.split()
            if len(parts) != len(names):
                raise AnalysisError("energy file %s: line %d: %d values, header names %d "
                                    "columns" % (path, lineno, len(parts), len(names)))
            try:
                rows.append([float(x) for x in parts])
            except ValueError:
                raise AnalysisError("energy file %s: line %d: not a number" % (path, lineno))
    if names is None:
        raise AnalysisError("energy file %s: empty (no '# col1 col2 ...' header)" % path)
    if len(set(names)) != len(names):
        raise AnalysisError("energy file %s: repeated column names" % path)
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    return {name: data[:, i].copy() for i, name in enumerate(names)}


def conserved_total(cols):
    """E_tot (its column, or the sum of the parts) plus E_lost where energy.txt has it: the
    heating a non-evolving EOS discards, so that E_tot + E_lost is the conserved total."""
    epot = cols.get("E_pot", np.zeros_like(cols["time"]))
    etot = cols["E_tot"] if "E_tot" in cols else cols["E_kin"] + cols["E_therm"] + epot
    return etot + cols["E_lost"] if "E_lost" in cols else etot


def energy_error(cols, path="energy.txt"):
    """max |E_tot - E_tot(0)| / scale over the rows of an energy table.

    scale = |E_tot(0)|, or, if E_tot(0) == 0, |E_kin|+|E_therm|+|E_pot| at
    t = 0.  Returns (max_rel_error, scale, note) with note describing the
    scale used.  E_tot is taken from its column, or summed from the parts.
    """
    for c in ("time", "E_kin", "E_therm"):
        if c not in cols:
            raise AnalysisError("energy file %s: no column %s" % (path, c))
    if len(cols["time"]) == 0:
        raise AnalysisError("energy file %s: no data rows" % path)
    epot = cols.get("E_pot", np.zeros_like(cols["time"]))
    etot = conserved_total(cols)
    e0 = etot[0]
    note = "scale |E_tot(0)|"
    scale = abs(e0)
    if scale == 0:
        scale = abs(cols["E_kin"][0]) + abs(cols["E_therm"][0]) + abs(epot[0])
        note = "E_tot(0) = 0: scale |E_kin|+|E_therm|+|E_pot| at t=0"
    if scale == 0:
        raise AnalysisError("energy file %s: all energies are 0 at t=0, no scale for a "
                            "relative error" % path)
    err = float(np.max(np.abs(etot - e0)) / scale)
    return err, scale, note
