#!/usr/bin/env bash
# MPI tests (make mpi-test, part of make test): runs on 1, 2 and 4 ranks (--oversubscribe
# on a 2-core machine) must give bitwise the results of the OpenMP binary: energy.txt byte
# for byte and every dataset of every snapshot and restart file bit for bit
# (tests/mpi/compare_runs.py).  docs/mpi.md and docs/validation.md, "MPI tests".
set -uo pipefail
cd "$(dirname "$0")/../.."
PYTHON=${PYTHON:-/usr/bin/python3}
MPI_BIN=${EMDEN_MPI_BIN:-build/mpi/emden}
SERIAL_BIN=${EMDEN_BIN:-bin/emden}
OUT=${MPI_TEST_OUT:-tests/out/mpi}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
# Open MPI refuses to run as root without these (CI runs as root); --oversubscribe lets 4
# ranks share 2 cores.  Every mpirun has a time limit: ranks whose copies diverged would
# wait for each other for ever.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_rmaps_base_oversubscribe=1
rm -rf "$OUT"
mkdir -p "$OUT"
Q="--set output.progress_interval=1e9"

mpi() {  # mpi K ARGS...: the MPI binary on K ranks, one thread each
  local k=$1
  shift
  OMP_NUM_THREADS=1 timeout "${MPI_TIMEOUT:-600}" mpirun --oversubscribe -np "$k" "$MPI_BIN" "$@"
}
serial() {  # the OpenMP binary on 2 threads
  OMP_NUM_THREADS=2 timeout 600 "$SERIAL_BIN" "$@"
}
same() { $PYTHON tests/mpi/compare_runs.py "$1" "$2"; }

passed=0
failed=0
failures=()
check() {  # check NAME FUNCTION
  local name=$1
  local t0=$SECONDS
  if "$2" >"$OUT/$name.log" 2>&1; then
    passed=$((passed + 1))
    echo "[PASS] mpi $name ($((SECONDS - t0)) s)"
  else
    failed=$((failed + 1))
    failures+=("$name")
    echo "[FAIL] mpi $name ($((SECONDS - t0)) s); last lines of $OUT/$name.log:"
    tail -n 15 "$OUT/$name.log" | sed 's/^/    /'
  fi
  grep -E '^(identical|median|p99)' "$OUT/$name.log" | sed 's/^/    /' || true
}

# A problem on the OpenMP binary and on each rank count given, compared bit for bit.
agree() {  # agree NAME PARAMS "SETTINGS" K...
  local name=$1 params=$2 settings=$3
  shift 3
  # shellcheck disable=SC2086
  serial run "$params" $Q $settings --set output.dir="$OUT/$name/serial" || return 1
  for k in "$@"; do
    # shellcheck disable=SC2086
    mpi "$k" run "$params" $Q $settings --set output.dir="$OUT/$name/np$k" || return 1
    same "$OUT/$name/serial" "$OUT/$name/np$k" || return 1
  done
}

# The MPI unit tests (tests/mpi_unit): the distributed state against one process in the same
# program -- migration (every ID once, one process's order), halo completeness (random and
# clustered sets), one force evaluation bit for bit -- on 1, 2, 3 and 4 ranks.
t_mpi_unit() {
  local unit=${EMDEN_MPI_UNIT:-build/mpi/mpi_unit_tests}
  for k in 1 2 3 4; do
    OMP_NUM_THREADS=1 timeout 600 mpirun --oversubscribe -np "$k" "$unit" || return 1
  done
}

t_sod() { agree sod params/sod.toml "--set ic.particles=3000 --set time.end=0.05 --set output.snapshot_interval=0.025" 1 2 4; }
# Block steps with the limiter's wake-ups (the blast's shock runs into cold gas).
t_sedov() { agree sedov params/sedov.toml "--set ic.particles=8000 --set time.end=0.01 --set output.snapshot_interval=0.005" 1 2 4; }
t_sedov_global() {
  agree sedov_global params/sedov.toml "--set ic.particles=4000 --set time.end=0.005 --set time.individual_steps=false" 3
}
# Evrard N = 2e4 to t = 0.5 (tree gravity, adaptive softening, grad-h terms).
t_evrard() { agree evrard params/evrard.toml "--set ic.particles=20000 --set time.end=0.5 --set output.snapshot_interval=0.25" 2 4; }
# 20 steps and the restart file written at the end: every particle field compared.
t_evrard_20_steps() { agree evrard20 params/evrard.toml "--set ic.particles=20000 --set time.max_steps=20" 2 4; }
# Hybrid MPI + OpenMP: 2 ranks x 2 threads (oversubscribed here) against the OpenMP binary.
t_hybrid_threads() {
  local name=hybrid s="--set ic.particles=8000 --set time.end=0.3 --set output.snapshot_interval=0.15"
  # shellcheck disable=SC2086
  serial run params/evrard.toml $Q $s --set output.dir="$OUT/$name/serial" || return 1
  # shellcheck disable=SC2086
  OMP_NUM_THREADS=2 timeout 600 mpirun --oversubscribe -np 2 "$MPI_BIN" run params/evrard.toml $Q $s \
    --set output.dir="$OUT/$name/np2x2" || return 1
  same "$OUT/$name/serial" "$OUT/$name/np2x2"
}
t_evrard_direct() {
  agree evrard_direct params/evrard.toml "--set ic.particles=2000 --set time.end=0.2 --set gravity.solver=\"direct\"" 2 3
}
t_polytrope_relaxed() {  # the relaxation stage (fixed entropy, damping) runs divided too
  agree polytrope params/polytrope_equilibrium.toml \
    "--set ic.particles=2000 --set ic.relax_time=0.2 --set time.end=0.1 --set output.snapshot_interval=0.1" 2
}
t_turbulent_cloud() {  # FFTW velocity field, barotropic EOS, gravity
  agree cloud params/turbulent_cloud.toml "--set ic.particles=3000 --set time.max_steps=30" 2 4
}

# Tiny and uneven pieces: N = 60, 150 and 2000 (15 to 1000 particles a rank, the pieces cut
# by measured work) on 2, 3 and 4 ranks, with block steps and the limiter and with global
# steps, each bit for bit the OpenMP run.  Every collective must be reached by every rank
# whatever its particle count or active set: a rank-dependent choice of a collective hangs
# (mpirun's time limit then fails the check).
t_tiny_pieces() {
  local n mode settings
  for n in 60 150 2000; do
    for mode in block global; do
      settings="--set ic.particles=$n --set time.end=0.3 --set output.snapshot_interval=0.15"
      [ "$mode" = global ] && settings="$settings --set time.individual_steps=false"
      MPI_TIMEOUT=60 agree "tiny/${mode}_$n" params/evrard.toml "$settings" 2 3 4 || return 1
    done
  done
}

# Restart files written on 2 ranks continue on 1 and on 4 ranks bitwise as the
# uninterrupted run (and so does the OpenMP binary from an MPI-written file).
t_restart_across_ranks() {
  local s="--set ic.particles=5000 --set time.end=0.3 --set output.snapshot_interval=0.1 --set output.checkpoint_interval=0.1"
  local d=$OUT/restart
  # shellcheck disable=SC2086
  serial run params/evrard.toml $Q $s --set output.dir="$d/whole" || return 1
  # shellcheck disable=SC2086
  mpi 2 run params/evrard.toml $Q $s --set time.end=0.1 --set output.dir="$d/first" || return 1
  for k in 1 4 serial; do
    mkdir -p "$d/cont_$k"
    cp "$d/first/"* "$d/cont_$k/"
    local file
    file=$(ls "$d/cont_$k"/restart_*.hdf5 | tail -1)
    if [ "$k" = serial ]; then
      # shellcheck disable=SC2086
      serial run params/evrard.toml $Q $s --restart "$file" || return 1
    else
      # shellcheck disable=SC2086
      mpi "$k" run params/evrard.toml $Q $s --restart "$file" || return 1
    fi
    same "$d/whole" "$d/cont_$k" || return 1
  done
}

# Tree gravity on 2 and 4 ranks is bitwise the same, and within the tree's accuracy of
# direct summation on one rank (emden ic writes the forces of the initial conditions).
t_gravity_vs_direct() {
  local s="--set ic.particles=5000"
  mpi 1 ic params/evrard.toml $s --set gravity.solver=\"direct\" -o "$OUT/grav_direct.hdf5" || return 1
  for k in 2 4; do mpi "$k" ic params/evrard.toml $s -o "$OUT/grav_tree_np$k.hdf5" || return 1; done
  serial ic params/evrard.toml $s -o "$OUT/grav_tree_serial.hdf5" || return 1
  $PYTHON - "$OUT/grav_direct.hdf5" "$OUT/grav_tree_np2.hdf5" "$OUT/grav_tree_np4.hdf5" "$OUT/grav_tree_serial.hdf5" <<'PY'
import sys
import h5py
import numpy as np
# The IC files written collectively by 2 and 4 ranks hold the OpenMP binary's bits in every
# dataset (the open-boundary coordinate shift included).
with h5py.File(sys.argv[4], "r") as s:
    for path in sys.argv[2:4]:
        with h5py.File(path, "r") as f:
            for k in s["PartType0"]:
                assert f["PartType0/" + k][...].tobytes() == s["PartType0/" + k][...].tobytes(), (path, k)
            assert np.array_equal(f["Header"].attrs["CoordinateShift"], s["Header"].attrs["CoordinateShift"])
print("identical: the ic files of 2 and 4 ranks and of the OpenMP binary, every dataset")
def acc(path):
    with h5py.File(path, "r") as f:
        ids = f["PartType0/ParticleIDs"][...]
        a = f["PartType0/GravityAcceleration"][...]
    return a[np.argsort(ids)]
direct, t2, t4 = (acc(p) for p in sys.argv[1:4])
assert np.array_equal(t2.view(np.uint8), t4.view(np.uint8)), "tree forces on 2 and 4 ranks differ"
err = np.linalg.norm(t2 - direct, axis=1) / np.linalg.norm(direct, axis=1)
med, p99 = np.median(err), np.percentile(err, 99)
print(f"median relative error {med:.2e} (bound 1e-4), p99 {p99:.2e} (bound 1e-3)")
# the defaults (relative criterion, octupoles): measured median 6.5e-6, p99 8.0e-5 here;
# the bounds are those of the quadrupole theta = 0.5 default before (median 2.7e-5 at N = 1e4)
assert med < 1e-4 and p99 < 1e-3
PY
}

# Initial-condition files are read in parallel (each rank a slice, then every rank all of
# them): a file written by the OpenMP binary (emden ic), and the same without ParticleIDs
# and SmoothingLength (IDs from the row numbers, h guessed), run on 2 and 4 ranks equal the
# OpenMP runs; the MPI ranks wrote their files together (summary.json's file_writers).
t_ic_file_parallel_read() {
  local d=$OUT/icread
  mkdir -p "$d"
  serial ic params/evrard.toml --set ic.particles=4000 -o "$d/ic.hdf5" || return 1
  $PYTHON - "$d/ic.hdf5" "$d/ic_bare.hdf5" <<'PY' || return 1
import sys
import h5py
with h5py.File(sys.argv[1], "r") as f, h5py.File(sys.argv[2], "w") as g:
    f.copy("Header", g)
    f.copy("Units", g)
    p = g.create_group("PartType0")
    for k in ("Coordinates", "Velocities", "Masses", "InternalEnergy"):
        p[k] = f["PartType0/" + k][...]
PY
  for ic in ic ic_bare; do
    agree "icread/$ic" params/evrard.toml "--set ic.generator=\"file\" --set ic.file=\"$d/$ic.hdf5\" --set time.max_steps=10" 2 4 \
      || return 1
    for k in 2 4; do
      grep -q "\"file_writers\": $k," "$OUT/icread/$ic/np$k/summary.json" || { echo "np$k: files not written by $k ranks"; return 1; }
    done
  done
}

# A disk that fills up during a collective write: every rank stops with exit 1 and the
# failing rank's reason, the temporary file is removed and the earlier files are intact
# (a 700 kB tmpfs: the first snapshot fits, the second does not: refused before it is
# begun, from the free space).  Needs mount (root).
t_disk_full() {
  local m=$OUT/small
  mkdir -p "$m"
  if ! mount -t tmpfs -o size=700k tmpfs "$m" 2>/dev/null; then
    echo "SKIPPED: cannot mount a small tmpfs here (not root?)"
    return 0
  fi
  local log=$OUT/disk_full_run.log rc
  mpi 2 run params/evrard.toml $Q --set ic.particles=2000 --set time.end=0.1 --set output.dir="$m/run" 2>"$log"
  rc=$?
  cp "$m/run/snapshot_0000.hdf5" "$OUT/disk_full_snapshot_0000.hdf5" 2>/dev/null
  ls "$m/run" >"$OUT/disk_full_listing.txt"
  umount "$m"
  [ "$rc" -eq 1 ] || { echo "exit $rc, expected 1"; cat "$log"; return 1; }
  grep -q "emden: error: .*snapshot_0001.hdf5: cannot write snapshot: No space left on device" "$log" \
    || { echo "no error line naming the file:"; cat "$log"; return 1; }
  ! grep -q "\.tmp" "$OUT/disk_full_listing.txt" || { echo "temporary file left:"; cat "$OUT/disk_full_listing.txt"; return 1; }
  ! grep -q "snapshot_0001.hdf5" "$OUT/disk_full_listing.txt" || { echo "partial snapshot left"; return 1; }
  $PYTHON -c "import h5py, sys; f = h5py.File(sys.argv[1], 'r'); assert f['PartType0/Coordinates'].shape[0] > 1900" \
    "$OUT/disk_full_snapshot_0000.hdf5" || { echo "the first snapshot is damaged"; return 1; }
  echo "identical: exit 1, one error line, no partial file, the earlier snapshot intact"
}

# A collective write that fails on one rank only (a file-size limit on that rank, SIGXFSZ
# ignored: its MPI-IO writes fail with EFBIG): the failure is agreed, every rank stops with
# exit 1 and one line giving that rank's reason, and no temporary file is left; for
# `emden ic` (rank 1 limited) and for a run's first snapshot (rank 0 limited).  Before the
# agreement, and with the failed file closed or left to MPI_Finalize, the ranks hung.
t_write_fails_on_one_rank() {
  local d=$OUT/onerank log rc
  mkdir -p "$d"
  cat >"$d/wrap.sh" <<'SH'
#!/bin/sh
if [ "$OMPI_COMM_WORLD_RANK" = "$CAP_RANK" ]; then ulimit -f 64; trap '' XFSZ; fi
exec "$@"
SH
  chmod +x "$d/wrap.sh"
  for what in ic run; do
    log=$d/$what.log
    if [ "$what" = ic ]; then
      CAP_RANK=1 OMP_NUM_THREADS=1 timeout 120 mpirun --oversubscribe -np 2 "$d/wrap.sh" "$MPI_BIN" ic params/evrard.toml \
        --set ic.particles=5000 -o "$d/ic.hdf5" 2>"$log"
    else
      CAP_RANK=0 OMP_NUM_THREADS=1 timeout 120 mpirun --oversubscribe -np 2 "$d/wrap.sh" "$MPI_BIN" run params/evrard.toml $Q \
        --set ic.particles=5000 --set output.dir="$d/run" 2>"$log"
    fi
    rc=$?
    [ "$rc" -eq 1 ] || { echo "$what: exit $rc, expected 1"; cat "$log"; return 1; }
    [ "$(grep -c '^emden: error: .*cannot write snapshot: cannot write dataset' "$log")" -eq 1 ] \
      || { echo "$what: expected one error line naming the dataset:"; cat "$log"; return 1; }
    if find "$d" -name '*.tmp' | grep -q .; then echo "$what: temporary file left"; return 1; fi
  done
  [ ! -e "$d/ic.hdf5" ] && [ ! -e "$d/run/snapshot_0000.hdf5" ] || { echo "a failed file was renamed into place"; return 1; }
  echo "identical: exit 1 and one error line from the failing rank, for ic and run; no partial file"
}

# Bad input on several ranks: exit 2, one error line, and another run's folder untouched.
t_bad_input() {
  local log=$OUT/bad.log rc
  mpi 2 run params/sod.toml --set sph.no_such_key=1 2>"$log"
  rc=$?
  [ "$rc" -eq 2 ] || { echo "exit $rc, expected 2"; return 1; }
  [ "$(grep -c 'emden: error' "$log")" -eq 1 ] || { echo "expected one error line:"; cat "$log"; return 1; }
  local d=$OUT/other
  serial run params/sod.toml $Q --set ic.particles=3000 --set time.max_steps=2 --set output.dir="$d" || return 1
  local before
  before=$(cd "$d" && sha1sum -- * | sha1sum)
  mpi 2 run params/sod.toml $Q --set ic.particles=3000 --set time.max_steps=2 --set output.dir="$d" 2>"$log"
  rc=$?
  [ "$rc" -eq 2 ] || { echo "exit $rc on another run's folder, expected 2"; return 1; }
  grep -q "holds another run's files" "$log" || { cat "$log"; return 1; }
  [ "$(cd "$d" && sha1sum -- * | sha1sum)" = "$before" ] || { echo "the other run's files changed"; return 1; }
}

# A signal stops every rank at the same step with one restart file, and the continued run
# equals the uninterrupted one: SIGTERM to the ranks (as a batch system sends it), and
# SIGUSR1 to mpirun, which passes it on to them (Open MPI's mpirun does not pass SIGTERM on).
signal_run() {  # signal_run NAME SIGNAL TARGET(ranks|mpirun)
  local name=$1 sig=$2 target=$3
  local s="--set ic.particles=20000 --set time.end=0.5 --set output.snapshot_interval=0.5"
  local d=$OUT/$name
  # shellcheck disable=SC2086
  serial run params/evrard.toml $Q $s --set output.dir="$d/whole" || return 1
  # shellcheck disable=SC2086
  OMP_NUM_THREADS=1 timeout 600 mpirun --oversubscribe -np 2 "$MPI_BIN" run params/evrard.toml $Q $s \
    --set output.dir="$d/cut" &
  local pid=$!
  # Signal once the run loop is under way (energy.txt has 5 rows), not after a fixed time.
  local waited=0 rows=0
  while [ "${rows:-0}" -lt 5 ] && [ "$waited" -lt 3000 ]; do
    sleep 0.1
    waited=$((waited + 1))
    rows=$(grep -vc '^#' "$d/cut/energy.txt" 2>/dev/null)
  done
  local mpirun_pid
  mpirun_pid=$(pgrep -P "$pid" -x mpirun || echo "$pid")  # (timeout's child)
  if [ "$target" = ranks ]; then
    kill -"$sig" $(pgrep -P "$mpirun_pid")
  else
    kill -"$sig" "$mpirun_pid"
  fi
  wait "$pid"
  echo "exit status after SIG$sig: $? (mpirun's own; the ranks exit 128 + N)"
  grep -q "signal [0-9]* at step" "$OUT/$name.log" || { echo "no checkpoint message"; return 1; }
  [ "$(ls "$d/cut"/restart_*.hdf5 | wc -l)" -eq 1 ] || { echo "expected one restart file"; return 1; }
  local file
  file=$(ls "$d/cut"/restart_*.hdf5 | tail -1) || return 1
  # shellcheck disable=SC2086
  mpi 2 run params/evrard.toml $Q $s --restart "$file" || return 1
  $PYTHON tests/mpi/compare_runs.py "$d/whole" "$d/cut" --newest-restart
}
t_signal_stop() { signal_run signal_stop TERM ranks; }
t_signal_usr1_to_mpirun() { signal_run signal_usr1_to_mpirun USR1 mpirun; }

if ! command -v mpirun >/dev/null 2>&1; then
  echo "mpi-test: SKIPPED: mpirun not found (make deps installs openmpi-bin)"
  exit 0
fi
for t in ${MPI_TESTS:-mpi_unit sod sedov sedov_global evrard evrard_20_steps hybrid_threads evrard_direct polytrope_relaxed turbulent_cloud tiny_pieces \
  restart_across_ranks gravity_vs_direct ic_file_parallel_read disk_full write_fails_on_one_rank bad_input signal_stop signal_usr1_to_mpirun}; do
  check "$t" "t_$t"
done
echo
if [ "$failed" -gt 0 ]; then echo "mpi test failures: ${failures[*]}"; fi
echo "mpi: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
