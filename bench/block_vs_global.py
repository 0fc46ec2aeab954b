#!/usr/bin/env python3
"""make bench: whole runs to a simulated time, block (individual) time steps against the
global step (a whole-run benchmark).

Runs bin/emden on the Evrard collapse (params/evrard.toml, its own step factors) for each
N:t_end of BENCH_WHOLE (default "1e5:0.8 1e4:3"; the global-step run at N = 10^5 takes ~5
minutes) with time.individual_steps = true and false, OMP_NUM_THREADS = BENCH_BLOCK_THREADS
(2), OMP_WAIT_POLICY = PASSIVE unless set, and prints for each run: wall time, CPU time (user
+ system, wait4 rusage of that child alone), synchronisation points, particle updates, µs of
CPU per update, the time of each phase (summary.json), peak resident set size, max |dE/E|
and the largest difference from the 1D Lagrangian solution (analysis/reference/evrard_1d.txt)
at t = 0.5, 0.8 and 3 (those up to t_end).  Writes the same figures into bench/results.json
(key "whole_runs"; BENCH_RESULTS names another file).  Prints figures, judges nothing.
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EMDEN = os.path.join(ROOT, "bin", "emden")
PY = os.environ.get("PYTHON", "/usr/bin/python3")
PHASES = ("gravity", "forces", "density", "tree", "integrate", "io")


def diff_1d(energy, times):
    out = subprocess.run([PY, os.path.join(ROOT, "analysis", "lagrangian1d.py"), "compare", energy,
                          os.path.join(ROOT, "analysis", "reference", "evrard_1d.txt"),
                          "--times", ",".join("%g" % t for t in times), "--max-rel", "10"],
                         capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("max_rel_difference"):
            return float(line.split()[1])
    return float("nan")


def run_one(n, t_end, individual, env, outdir):
    cmd = [EMDEN, "run", os.path.join(ROOT, "params", "evrard.toml"),
           "--set", "ic.particles=%d" % n, "--set", "time.end=%g" % t_end,
           "--set", "time.individual_steps=%s" % ("true" if individual else "false"),
           "--set", 'output.dir="%s"' % outdir, "--set", "output.progress_interval=1e9"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(proc.pid, 0)  # this child's own CPU time and peak memory
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError("emden failed: %s" % " ".join(cmd))
    with open(os.path.join(outdir, "summary.json")) as f:
        s = json.load(f)
    cpu = ru.ru_utime + ru.ru_stime
    times = [t for t in (0.5, 0.8, 3.0) if t <= t_end * (1 + 1e-9)]
    return {
        "N": s["particles"], "t_end": t_end, "steps": "individual" if individual else "global",
        "threads": s["threads"], "wall_s": s["wall_s"], "cpu_s": cpu,
        "sync_points": s["steps"], "particle_updates": s["particle_updates"],
        "cpu_us_per_update": 1e6 * cpu / s["particle_updates"],
        "phases_s": {k: s["phases"].get(k, 0.0) for k in PHASES},
        "peak_rss_bytes": ru.ru_maxrss * 1024,
        "energy_rel_error_max": s["energy_rel_error_max"],
        "diff_1d_times": times,
        "diff_1d_max": diff_1d(os.path.join(outdir, "energy.txt"), times) if times else None,
    }


def main():
    cases = []
    for item in os.environ.get("BENCH_WHOLE", "1e5:0.8 1e4:3").split():
        n, t = item.split(":")
        cases.append((int(float(n)), float(t)))
    threads = os.environ.get("BENCH_BLOCK_THREADS", "2")
    env = dict(os.environ, OMP_NUM_THREADS=threads)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    print("Evrard collapse (params/evrard.toml), %s threads, OMP_WAIT_POLICY=%s" % (threads, env["OMP_WAIT_POLICY"]))
    print()
    print("| N | to t | steps | wall [s] | CPU [s] | sync points | particle updates | CPU µs / update | "
          "gravity / forces / density / tree / drift+kicks / I/O [s] | peak RSS [MB] | max abs(dE/E) | 1D difference | "
          "wall speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    records = []
    for n, t_end in cases:
        wall_global = None
        for individual in (False, True):
            with tempfile.TemporaryDirectory() as d:
                r = run_one(n, t_end, individual, env, os.path.join(d, "run"))
            records.append(r)
            if not individual:
                wall_global = r["wall_s"]
            ph = " / ".join("%.1f" % r["phases_s"][k] for k in PHASES)
            d1 = "%.4f (t = %s)" % (r["diff_1d_max"], ", ".join("%g" % t for t in r["diff_1d_times"])) \
                if r["diff_1d_max"] is not None else ""
            print("| %d | %g | %s | %.1f | %.1f | %d | %d | %.2f | %s | %.0f | %.2e | %s | %s |" % (
                r["N"], t_end, r["steps"], r["wall_s"], r["cpu_s"], r["sync_points"], r["particle_updates"],
                r["cpu_us_per_update"], ph, r["peak_rss_bytes"] / 2**20, r["energy_rel_error_max"], d1,
                "%.2f" % (wall_global / r["wall_s"]) if individual else "1"))
            sys.stdout.flush()
    out = os.environ.get("BENCH_RESULTS", os.path.join(ROOT, "bench", "results.json"))
    try:
        with open(out) as f:
            result = json.load(f)
    except (OSError, ValueError):
        result = {}
    result["whole_runs"] = records
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
    print()
    print("written: %s (key whole_runs)" % out)


if __name__ == "__main__":
    main()
