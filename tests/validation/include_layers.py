#!/usr/bin/env python3
"""The source folders form layers: a file may include headers of its own folder and of the
folders below it, never of one above (no back-arrows in the include graph).
Exit 1 naming every include that goes up."""
import glob
import re
import sys

# lowest first
LAYERS = ["util", "parallel", "particles", "tree", "sph", "gravity", "domain", "io", "ics", "integrate", "main"]


def folder(path):
    parts = path.split("/")
    if parts[0] == "src":
        return parts[1] if len(parts) > 2 else "main"
    return parts[0]


def main():
    bad = []
    files = sorted(glob.glob("src/**/*.*", recursive=True) + glob.glob("ics/*.*"))
    for f in files:
        a = folder(f)
        if a not in LAYERS:
            bad.append("%s: folder %s is not in the layer list" % (f, a))
            continue
        for n, line in enumerate(open(f, encoding="utf-8"), 1):
            m = re.match(r'\s*#include "([^"/]+)/', line)
            if not m:
                continue
            b = m.group(1)
            if b not in LAYERS:
                continue
            if LAYERS.index(b) > LAYERS.index(a):
                bad.append("%s:%d: %s includes %s, a layer above it" % (f, n, a, line.strip()))
    for b in bad:
        print(b)
    print("include layers (%s): %d files, %s" % (" < ".join(LAYERS), len(files), "ok" if not bad else "%d back-arrows" % len(bad)))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
