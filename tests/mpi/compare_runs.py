"""Compare two emden output folders bit for bit: energy.txt byte for byte and, for every
snapshot_*.hdf5 and restart_*.hdf5 the first folder holds, every dataset of the file (the
restart files hold every particle field) and Header/Time.

usage: compare_runs.py DIR_A DIR_B [--newest-restart]
  --newest-restart: compare the snapshots and only the newest restart file of each folder
  (for runs whose restart files are numbered differently, e.g. one stopped by a signal)
exit 0 if identical, 1 otherwise (one line per difference)
"""
import glob
import os
import sys

import h5py
import numpy as np


def datasets(f):
    out = {}
    f.visititems(lambda name, obj: out.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None)
    return out


def compare_files(a_path, b_path):
    bad = []
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        if a["Header"].attrs["Time"] != b["Header"].attrs["Time"]:
            bad.append("Header/Time")
        da, db = datasets(a), datasets(b)
        if sorted(da) != sorted(db):
            bad.append("dataset lists")
        for name in sorted(set(da) & set(db)):
            x, y = da[name], db[name]
            if x.shape != y.shape or not np.array_equal(x.view(np.uint8), y.view(np.uint8)):
                bad.append(name)
    return bad


def main(a_dir, b_dir, newest_restart=False):
    ok = True
    ea, eb = (open(os.path.join(d, "energy.txt"), "rb").read() for d in (a_dir, b_dir))
    if ea != eb:
        print(f"energy.txt differs between {a_dir} and {b_dir}")
        ok = False
    files = sorted(glob.glob(os.path.join(a_dir, "snapshot_*.hdf5")) + glob.glob(os.path.join(a_dir, "restart_*.hdf5")))
    if not files:
        print(f"{a_dir}: no snapshot or restart file")
        return 1
    pairs = [(fa, os.path.join(b_dir, os.path.basename(fa))) for fa in files]
    if newest_restart:
        pairs = [(fa, fb) for fa, fb in pairs if "snapshot_" in os.path.basename(fa)]
        ra, rb = (sorted(glob.glob(os.path.join(d, "restart_*.hdf5")))[-1:] for d in (a_dir, b_dir))
        if not ra or not rb:
            print("no restart file")
            return 1
        pairs.append((ra[0], rb[0]))
    for fa, fb in pairs:
        if not os.path.exists(fb):
            print(f"{fb}: missing")
            ok = False
            continue
        bad = compare_files(fa, fb)
        if bad:
            print(f"{os.path.basename(fa)}: differs in {', '.join(bad[:8])}{' ...' if len(bad) > 8 else ''}")
            ok = False
    if ok:
        print(f"identical: energy.txt and {len(files)} files")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], "--newest-restart" in sys.argv[3:]))
