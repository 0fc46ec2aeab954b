"""The 'name = value' lines the analysis scripts print, for run_all.sh's checks."""


def values(path):
    """{name: first word of the value as a float} for each 'name = value' line of a log."""
    out = {}
    for line in open(path):
        if " = " in line:
            k, v = line.split(" = ", 1)
            try:
                out[k.strip()] = float(v.split()[0])
            except ValueError:
                pass
    return out
