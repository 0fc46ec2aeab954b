#!/usr/bin/env bash
# make bench: prints figures, judges nothing.  Thread scaling is measured with
# OMP_WAIT_POLICY=PASSIVE as well as the default (spinning) policy, since on a 2-core
# machine spin-waiting can make 2 threads slower than 1.
set -uo pipefail
cd "$(dirname "$0")/.."
B=build/release/bench_emden
echo "== emden bench on $(nproc) cores, $(date -u +%Y-%m-%dT%H:%M:%SZ), $(./bin/emden --version | head -1)"
echo
echo "== SPH density + forces (OMP_WAIT_POLICY=PASSIVE)"
OMP_WAIT_POLICY=PASSIVE $B hydro ${BENCH_HYDRO_N:-10000 100000 1000000}
echo
echo "== SPH density + forces (default wait policy)"
$B hydro ${BENCH_HYDRO_N_SPIN:-100000}
echo
echo "== gravity: tree build and walk vs N (OMP_WAIT_POLICY=PASSIVE)"
OMP_WAIT_POLICY=PASSIVE $B gravity ${BENCH_GRAVITY_N:-10000 100000 1000000}
echo
echo "== gravity: one force evaluation on a Plummer sphere (collapsed-core stand-in), 1 and 2 threads"
for t in 1 2; do
  OMP_NUM_THREADS=$t OMP_WAIT_POLICY=PASSIVE $B gravity-step --plummer ${BENCH_STEP_N:-100000}
done
echo
echo "== gravity accuracy against direct summation"
OMP_WAIT_POLICY=PASSIVE $B gravity-accuracy
echo
echo "== whole run: Evrard collapse N = 10^4 to t = 0.5 (particle updates per second)"
d=$(mktemp -d)
for t in 1 2; do
  OMP_NUM_THREADS=$t OMP_WAIT_POLICY=PASSIVE ./bin/emden run params/evrard.toml --set output.dir="\"$d/t$t\"" \
    --set time.end=0.5 --set output.progress_interval=1e9 --set output.snapshot_interval=0.5 >/dev/null 2>&1
  printf 'threads %d: ' "$t"
  ${PYTHON:-/usr/bin/python3} -c "import json,sys; s=json.load(open('$d/t$t/summary.json')); print('updates/s %.4g  wall %.2f s  steps %d  phases %s' % (s['updates_per_second'], s['wall_s'], s['steps'], {k: round(v, 2) for k, v in s['phases'].items()}))" 2>/dev/null || echo "(no summary)"
done
rm -rf "$d"
echo
echo "== whole runs: Evrard N = 10^5 to t = 0.8 and N = 10^4 to t = 3, block time steps against the global step"
echo "   (BENCH_WHOLE, default \"1e5:0.8 1e4:3\"; the global-step run at 10^5 takes ~5 min; bench/results.json)"
${PYTHON:-/usr/bin/python3} bench/block_vs_global.py
echo
echo "== whole run scaling: Evrard collapse, µs per particle update vs N and threads (bench/results.json)"
echo "   (BENCH_1E6=1 adds N = 10^6; BENCH_STEPS, BENCH_SCALING_N, BENCH_THREADS)"
${PYTHON:-/usr/bin/python3} bench/scaling.py
echo
echo "== MPI: 1 x 2 threads against 2 and 4 ranks x 1 thread, Evrard, fixed steps, N = 1e5 and 1e6 (BENCH_MPI_N, BENCH_1E6=0)"
${PYTHON:-/usr/bin/python3} bench/mpi_scaling.py
