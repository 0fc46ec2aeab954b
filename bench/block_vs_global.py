#!/usr/bin/env python3
"""make bench: block (individual) time steps against the global step, whole runs to a
simulated time.

Runs bin/emden on the Evrard collapse (params/evrard.toml) to t = BENCH_BLOCK_T (0.8) at
each N of BENCH_BLOCK_N ("2e4"; 1e5 takes minutes) with time.individual_steps = true and
false, OMP_NUM_THREADS = BENCH_BLOCK_THREADS (2), and prints wall time, particle updates,
synchronisation points, max |dE/E| and the difference from the 1D Lagrangian solution at
t = 0.5 and 0.8 (analysis/reference/evrard_1d.txt).  Prints figures, judges nothing.
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EMDEN = os.path.join(ROOT, "bin", "emden")
PY = os.environ.get("PYTHON", "/usr/bin/python3")


def diff_1d(energy):
    out = subprocess.run([PY, os.path.join(ROOT, "analysis", "lagrangian1d.py"), "compare", energy,
                          os.path.join(ROOT, "analysis", "reference", "evrard_1d.txt"),
                          "--times", "0.5,0.8", "--max-rel", "10"], capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("max_rel_difference"):
            return float(line.split()[1])
    return float("nan")


def main():
    sizes = [int(float(x)) for x in os.environ.get("BENCH_BLOCK_N", "2e4").split()]
    t_end = float(os.environ.get("BENCH_BLOCK_T", "0.8"))
    threads = os.environ.get("BENCH_BLOCK_THREADS", "2")
    env = dict(os.environ, OMP_NUM_THREADS=threads)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    print("Evrard collapse to t = %g, %s threads, OMP_WAIT_POLICY=%s" % (t_end, threads, env["OMP_WAIT_POLICY"]))
    print()
    print("| N | steps | wall [s] | particle updates | sync points | max abs(dE/E) | 1D difference (t <= 0.8) | speed-up |")
    print("|---|---|---|---|---|---|---|---|")
    for n in sizes:
        wall = {}
        for individual in ("false", "true"):
            with tempfile.TemporaryDirectory() as d:
                out = os.path.join(d, "run")
                subprocess.run([EMDEN, "run", os.path.join(ROOT, "params", "evrard.toml"),
                                "--set", "ic.particles=%d" % n, "--set", "time.end=%g" % t_end,
                                "--set", "time.individual_steps=%s" % individual,
                                "--set", 'output.dir="%s"' % out, "--set", "output.progress_interval=1e9"],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
                with open(os.path.join(out, "summary.json")) as f:
                    s = json.load(f)
                wall[individual] = s["wall_s"]
                print("| %d | %s | %.1f | %d | %d | %.2e | %.4f | %s |" % (
                    s["particles"], "block" if individual == "true" else "global", s["wall_s"],
                    s["particle_updates"], s["steps"], s["energy_rel_error_max"],
                    diff_1d(os.path.join(out, "energy.txt")),
                    "%.2f" % (wall["false"] / s["wall_s"]) if individual == "true" else "1"))
                sys.stdout.flush()


if __name__ == "__main__":
    main()
