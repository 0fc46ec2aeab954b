#!/usr/bin/env python3
"""make bench: whole-run scaling table, µs per particle update against N and threads.

Runs bin/emden on the Evrard collapse (params/evrard.toml) for a fixed number of steps at
each N and thread count, reads summary.json, measures each run's peak resident set size
(wait4 rusage of that child alone), prints a markdown table and writes bench/results.json.
Prints figures, judges nothing.

Environment: BENCH_SCALING_N (default "1e4 1e5"; BENCH_1E6=1 adds 1e6), BENCH_THREADS
(default "1 2"), BENCH_STEPS (default 10), BENCH_RESULTS (default bench/results.json).
"""
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EMDEN = os.path.join(ROOT, "bin", "emden")
PHASES = ("tree", "density", "gravity", "forces")


def run_one(n, threads, steps, outdir):
    cmd = [EMDEN, "run", os.path.join(ROOT, "params", "evrard.toml"),
           "--set", "ic.particles=%d" % n,
           "--set", "time.max_steps=%d" % steps,
           "--set", 'output.dir="%s"' % outdir,
           "--set", "output.snapshot_interval=0",
           "--set", "output.progress_interval=1e9"]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    errpath = outdir + ".stderr"
    t0 = time.time()
    with open(errpath, "w") as errf:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=errf)
        # wait4 gives this child's own rusage (ru_maxrss in KiB on Linux).
        _, status, ru = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    elapsed = time.time() - t0
    if proc.returncode != 0:
        with open(errpath) as errf:
            raise RuntimeError("emden failed (%s): %s" % (proc.returncode, errf.read().strip()[-500:]))
    with open(os.path.join(outdir, "summary.json")) as f:
        s = json.load(f)
    n_real = s["particles"]
    rec = {
        "N": n_real,
        "threads": s["threads"],
        "steps": s["steps"],
        "wall_s": s["wall_s"],
        "process_s": elapsed,
        "particle_updates": s["particle_updates"],
        "us_per_update": 1e6 * s["wall_s"] / s["particle_updates"],
        # per particle update: with block time steps an evaluation updates only some particles
        "phase_us_per_update": {
            k: 1e6 * s["phases"].get(k, 0.0) / s["particle_updates"] for k in PHASES},
        "peak_rss_bytes": ru.ru_maxrss * 1024,
        "peak_rss_bytes_per_particle": ru.ru_maxrss * 1024 / n_real,
        "user_cpu_s": ru.ru_utime,
    }
    return rec


def main():
    sizes = [int(float(x)) for x in os.environ.get("BENCH_SCALING_N", "1e4 1e5").split()]
    if os.environ.get("BENCH_1E6") == "1" and 1000000 not in sizes:
        sizes.append(1000000)
    threads = [int(x) for x in os.environ.get("BENCH_THREADS", "1 2").split()]
    steps = int(os.environ.get("BENCH_STEPS", "10"))
    out = os.environ.get("BENCH_RESULTS", os.path.join(ROOT, "bench", "results.json"))
    if not os.path.exists(EMDEN):
        sys.exit("scaling.py: build bin/emden first (make bench does)")
    version = subprocess.run([EMDEN, "--version"], capture_output=True, text=True).stdout.splitlines()
    runs = []
    print("Evrard collapse, %d steps from t = 0, OMP_WAIT_POLICY=%s, %d cores"
          % (steps, os.environ.get("OMP_WAIT_POLICY", "PASSIVE"), os.cpu_count()))
    print()
    print("| N | threads | µs / particle update | tree | density | gravity | forces "
          "(µs / particle update) | peak RSS / particle [B] | speed-up |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        base = None
        for t in threads:
            with tempfile.TemporaryDirectory() as d:
                rec = run_one(n, t, steps, os.path.join(d, "run"))
            runs.append(rec)
            if base is None:
                base = rec["us_per_update"]
            ph = rec["phase_us_per_update"]
            print("| %d | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.0f | %.2f |" % (
                rec["N"], t, rec["us_per_update"], ph["tree"], ph["density"], ph["gravity"],
                ph["forces"], rec["peak_rss_bytes_per_particle"], base / rec["us_per_update"]))
            sys.stdout.flush()
    result = {
        "benchmark": "evrard-scaling",
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "host": platform.node(),
        "cores": os.cpu_count(),
        "emden_version": version[0] if version else "",
        "steps": steps,
        "runs": runs,
    }
    try:  # keep what the whole-run benchmark (block_vs_global.py) wrote there
        with open(out) as f:
            old = json.load(f)
        if "whole_runs" in old:
            result["whole_runs"] = old["whole_runs"]
    except (OSError, ValueError):
        pass
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
    print()
    print("written to %s" % os.path.relpath(out, ROOT))


if __name__ == "__main__":
    main()
