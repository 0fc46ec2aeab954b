#!/usr/bin/env python3
"""make bench: MPI strong scaling and communication volume.

The Evrard collapse (params/evrard.toml, default block steps) for a fixed number of steps
from t = 0: the OpenMP binary on 1 process x 2 threads against the MPI binary
(build/mpi/emden) on 2 and 4 ranks x 1 thread (4 oversubscribed on a 2-core machine).
Prints wall times, their ratio to the OpenMP run, the exchange phase, the bytes rank 0
sent per step (summary.json: halo copies, tree data -- the all-gathered keys and leaf boxes --,
gravity -- the leaves' moments --, and migration; the other ranks send about as much), the seconds of file output
(the first and last snapshots and the final restart file: written by one process, or by all
ranks together with parallel HDF5) and the largest rank's peak RSS per particle of the run.
Figures only, judges nothing.

Environment: BENCH_MPI_N (default "1e5"), BENCH_MPI_STEPS (default 60); N = 1e6 with
BENCH_MPI_STEPS_1E6 steps (default 20) follows unless BENCH_1E6=0.
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SERIAL = os.path.join(ROOT, "bin", "emden")
MPI = os.path.join(ROOT, "build", "mpi", "emden")


def run(n, steps, ranks, outdir):
    args = ["run", os.path.join(ROOT, "params", "evrard.toml"), "--set", "ic.particles=%d" % n,
            "--set", "time.max_steps=%d" % steps, "--set", 'output.dir="%s"' % outdir,
            "--set", "output.snapshot_interval=0", "--set", "output.progress_interval=1e9"]
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    if ranks == 0:
        cmd = [SERIAL] + args
        env["OMP_NUM_THREADS"] = "2"
    else:
        cmd = ["mpirun", "--oversubscribe", "-np", str(ranks), MPI] + args
        env["OMP_NUM_THREADS"] = "1"
    subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, timeout=3600)
    with open(os.path.join(outdir, "summary.json")) as f:
        return json.load(f)


def main():
    if not (os.path.exists(MPI) and shutil.which("mpirun")):
        print("mpi scaling: SKIPPED (no build/mpi/emden or mpirun: make deps, make build/mpi/emden)")
        return 0
    sizes = [(int(float(x)), int(os.environ.get("BENCH_MPI_STEPS", "60")))
             for x in os.environ.get("BENCH_MPI_N", "1e5").split()]
    if os.environ.get("BENCH_1E6", "1") == "1":  # (the second size: on unless BENCH_1E6=0)
        sizes.append((1000000, int(os.environ.get("BENCH_MPI_STEPS_1E6", "20"))))
    print("| N | steps | run | wall [s] | ratio to OpenMP | exchange phase [s] | sent per rank per step [kB]: "
          "halo / tree / gravity / migration | file output [s] (writers) | RSS per rank [B/particle]: peak / at the end |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n, steps in sizes:
            base = None
            for ranks in (0, 2, 4):
                s = run(n, steps, ranks, os.path.join(tmp, "n%d_r%d" % (n, ranks)))
                wall = s["wall_s"]
                base = base or wall
                what = "1 process x 2 threads (OpenMP)" if ranks == 0 else "%d ranks x 1 thread" % ranks
                per = lambda k: s.get(k, 0) / 1e3 / max(1, s["steps"])
                sent = "%.0f / %.0f / %.0f / %.0f" % (per("halo_bytes_sent"), per("tree_bytes_sent"),
                                                     per("gravity_bytes_sent"), per("migration_bytes_sent"))
                rss = "%.0f / %.0f" % (s.get("peak_rss_bytes_per_rank", 0) / max(1, s["particles"]),
                                       s.get("rss_bytes_at_end_per_rank", 0) / max(1, s["particles"]))
                print("| %d | %d | %s | %.2f | %.2f | %.2f | %s | %.2f (%d) | %s |" % (
                    s["particles"], s["steps"], what, wall, wall / base, s["phases"].get("exchange", 0.0),
                    sent if ranks else "", s["phases"].get("io", 0.0), s.get("file_writers", 1), rss),
                    flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
