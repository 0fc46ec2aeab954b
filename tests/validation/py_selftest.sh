#!/usr/bin/env bash
# Self-test of the Python analysis scripts (analysis/*.py) on synthetic snapshots.
#
# Builds SPEC-layout HDF5 files whose fields are the exact solutions (analysis/synth.py)
# in a temporary folder, runs every script on them and checks exit codes and figures
# (L1 ~ 0 for an exactly sampled Sod tube, Sedov shock radius, polytrope density error,
# energy drift, yt round trip).  Needs no emden build.  Usage:
#   PYTHON=/usr/bin/python3 bash tests/validation/py_selftest.sh
set -u
PY=${PYTHON:-/usr/bin/python3}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
A="$ROOT/analysis"
T=$(mktemp -d "${TMPDIR:-/tmp}/emden_py_selftest.XXXXXX")
trap 'rm -rf "$T"' EXIT
export MPLBACKEND=Agg OMP_NUM_THREADS=1
fails=0
n=0

pass() { n=$((n + 1)); echo "ok   $*"; }
fail() { n=$((n + 1)); fails=$((fails + 1)); echo "FAIL $*"; }

# run EXPECTED_RC LOGNAME cmd...  (output in $T/LOGNAME.log)
run() {
  local want=$1 log=$T/$2.log; shift 2
  "$@" >"$log" 2>&1
  local rc=$?
  if [ "$rc" -eq "$want" ]; then pass "$(basename "$log" .log): exit $rc"
  else fail "$(basename "$log" .log): exit $rc, expected $want"; sed 's/^/     | /' "$log" | tail -15; fi
}
# val LOGNAME NAME -> the value of 'NAME = value' (first word)
val() { sed -n "s/^$2 = \([^ ]*\).*/\1/p" "$T/$1.log" | head -1; }
# within LOGNAME NAME LO HI: LO <= value <= HI
within() {
  local v; v=$(val "$1" "$2")
  if [ -n "$v" ] && awk -v x="$v" -v lo="$3" -v hi="$4" 'BEGIN { exit !(x >= lo && x <= hi) }'; then
    pass "$1: $2 = $v in [$3, $4]"
  else fail "$1: $2 = '${v}' not in [$3, $4]"; fi
}
has() { if grep -q -- "$2" "$T/$1.log"; then pass "$1: prints '$2'"; else fail "$1: no '$2'"; sed 's/^/     | /' "$T/$1.log" | tail -8; fi; }
png() { if [ -s "$1" ] && [ "$(head -c 4 "$1" | tail -c 3)" = "PNG" ]; then pass "figure $(basename "$1")"; else fail "figure $1 missing"; fi; }

if ! "$PY" -c 'import numpy, scipy, h5py, matplotlib' 2>/dev/null; then
  echo "FAIL: $PY lacks numpy/scipy/h5py/matplotlib (use PYTHON=/usr/bin/python3)"; exit 1
fi

# ---- --help of every script, bad input
for s in riemann sod sedov energy evrard polytrope check_yt synth collapse cloud movie check_pynbody; do
  run 0 "help_$s" "$PY" "$A/$s.py" --help
done
run 2 missing_file "$PY" "$A/sod.py" "$T/nope.hdf5"
has missing_file "^analysis: error: snapshot .*nope.hdf5: no such file"
run 2 bad_option "$PY" "$A/sedov.py" "$T/nope.hdf5" --energy -1
has bad_option "^analysis: error:"
echo "not hdf5" >"$T/junk.hdf5"
run 2 junk_file "$PY" "$A/polytrope.py" "$T/junk.hdf5"

# ---- exact Riemann solver
run 0 riemann "$PY" "$A/riemann.py"
within riemann sod_p_star 0.30312 0.30314
within riemann sod_u_star 0.92744 0.92746

# ---- the exact solvers against published numbers (not against themselves): Toro (2009,
# table 4.2, test 1) for Sod, and the Sedov-Taylor post-shock state (gamma + 1)/(gamma - 1)
# rho0 and v = 2/(gamma + 1) dR/dt at the shock (Rankine-Hugoniot, strong shock)
cat >"$T/literature.py" <<'PY'
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from riemann import exact_riemann
from sedov import SedovSolution
t = 0.2
# rarefaction tail at -0.014, contact at u* t = 0.185, shock at S t (S = 1.75216)
xs = np.array([-0.5, 0.0, 0.15, 0.3, 0.4])
rho, u, p, _ = exact_riemann(xs, t, 1.0, 0.0, 1.0, 0.125, 0.0, 0.1, 1.4)
want_rho = [1.0, 0.42632, 0.42632, 0.26557, 0.125]
want_u = [0.0, 0.92745, 0.92745, 0.92745, 0.0]
want_p = [1.0, 0.30313, 0.30313, 0.30313, 0.1]
ok = np.allclose(rho, want_rho, atol=2e-5) and np.allclose(u, want_u, atol=2e-5) and np.allclose(p, want_p, atol=2e-5)
# shock between 0.3504 and 0.3505 (S t = 0.350432)
r2 = exact_riemann(np.array([0.3503, 0.3506]), t, 1.0, 0.0, 1.0, 0.125, 0.0, 0.1, 1.4)[0]
ok = ok and abs(r2[0] - 0.26557) < 2e-5 and abs(r2[1] - 0.125) < 1e-12
s = SedovSolution(5.0 / 3.0)
R = s.shock_radius(0.1)
rho_s, v_s, _ = s.profile(np.array([R * (1 - 1e-9)]), 0.1)
dRdt = 0.4 * R / 0.1
ok = ok and abs(R - 1.15167 * 0.1 ** 0.4) < 1e-5 and abs(rho_s[0] / 4.0 - 1) < 1e-4 \
    and abs(v_s[0] / (0.75 * dRdt) - 1) < 1e-4
print("literature_check =", 1 if ok else 0)
print("sod:", rho, u, p, "sedov R, rho, v:", R, rho_s[0], v_s[0], 0.75 * dRdt)
sys.exit(0 if ok else 1)
PY
run 0 literature "$PY" "$T/literature.py" "$A"

# ---- all synthetic inputs in one process
if ! "$PY" "$A/synth.py" all "$T" >"$T/synth.log" 2>&1; then
  fail "synth.py all"; cat "$T/synth.log"; exit 1
fi

# ---- Sod: exactly sampled -> L1 = 0; noisy density -> bound exceeded
run 0 sod "$PY" "$A/sod.py" "$T/sod.hdf5" --max-l1 1e-12 --max-l1-velocity 1e-12 --max-l1-pressure 1e-12
within sod L1_density 0 1e-12
within sod L1_velocity 0 1e-12
within sod L1_pressure 0 1e-12
png "$T/sod_sod.png"
run 1 sod_noisy "$PY" "$A/sod.py" "$T/sod_noisy.hdf5" --max-l1 1e-3 --no-plot
has sod_noisy "FAIL: L1_density"
within sod_noisy L1_density 0.01 0.05

# ---- Sedov: particles carrying the exact solution, periodic unit box
run 0 sedov "$PY" "$A/sedov.py" "$T/sedov.hdf5" --max-radius-error 0.05
within sedov xi0 1.15166 1.15168
within sedov shock_radius_exact 0.29999 0.30001
within sedov shock_radius 0.285 0.305
within sedov energy_particles 0.9 1.1
png "$T/sedov_sedov.png"
run 1 sedov_tight "$PY" "$A/sedov.py" "$T/sedov.hdf5" --max-radius-error 1e-6 --gamma 1.4 --no-plot
within sedov_tight xi0 1.0327 1.0329

# ---- energy.txt
run 0 energy "$PY" "$A/energy.py" "$T/energy.txt" --max-rel-error 2e-4
within energy max_rel_energy_error 0.99e-4 1.01e-4
png "$T/energy.png"   # energy.txt -> energy.png (not energy_energy.png)
run 1 energy_zero "$PY" "$A/energy.py" "$T/zero.txt" --max-rel-error 1e-4 --no-plot
has energy_zero "E_tot(0) = 0"
within energy_zero max_rel_energy_error 0.99e-3 1.01e-3

# ---- Evrard run folders (eos.gamma as a TOML-literal string, and as a number)
run 0 evrard "$PY" "$A/evrard.py" "$T/evrard" --max-rel-error 1e-2
has evrard "^snapshot = .*snapshot_0002.hdf5"
within evrard gamma 1.6666 1.6667
within evrard max_rel_energy_error 1.99e-3 2.01e-3
png "$T/evrard/evrard_energy.png"
png "$T/evrard/evrard_profiles.png"
run 1 evrard_typed "$PY" "$A/evrard.py" "$T/evrard_typed" --time 0.45 --max-rel-error 1e-4 --no-plot
has evrard_typed "^snapshot = .*snapshot_0001.hdf5"
within evrard_typed gamma 1.6666 1.6667

# ---- movie frames of a run folder (no MP4 here); collapse.py needs a reference problem
run 0 movie "$PY" "$A/movie.py" "$T/evrard" --pixels 32 --no-mp4
within movie frames 2 100
png "$T/evrard/movie/frame_0000.png"
run 2 collapse_nodir "$PY" "$A/collapse.py" "$T/nope"
has collapse_nodir "^analysis: error: .*no snapshot_NNNN.hdf5"

# ---- pynbody's reader logic: synthetic files lack the OWLS VarDescription attributes
run 1 pynbody_synth "$PY" "$A/check_pynbody.py" "$T/star.hdf5"
has pynbody_synth "FAIL .*VarDescription present"

# ---- polytrope n = 1.5 sampled from Lane-Emden, offset centre
run 0 polytrope "$PY" "$A/polytrope.py" "$T/poly.hdf5" --max-density-error 1e-8
within polytrope density_error 0 1e-8
within polytrope xi1 3.6537 3.6538
within polytrope virial_ratio 0.97 1.03
has polytrope "^centre_of_mass = 0.1 -0.2 0.3"
png "$T/poly_polytrope.png"
run 1 polytrope_n3 "$PY" "$A/polytrope.py" "$T/poly.hdf5" --n 3 --max-density-error 0.05 --no-plot

# ---- yt: periodic non-cubic tube (BoxMin/BoxMax, shuffled IDs) and open-boundary star
# (solar units); a Header attribute 'Code' (breaks yt 4.1) must be reported
cp "$T/box.hdf5" "$T/bad.hdf5"
"$PY" -c 'import h5py, sys; f = h5py.File(sys.argv[1], "a"); f["Header"].attrs["Code"] = "emden"; f.close()' "$T/bad.hdf5"
run 1 yt_bad "$PY" "$A/check_yt.py" "$T/bad.hdf5" --layout-only
has yt_bad "FAIL: no Header attribute 'Code'"
run 0 yt_layout "$PY" "$A/check_yt.py" "$T/box.hdf5" --layout-only
if "$PY" -c 'import yt' 2>/dev/null; then
  run 0 yt_periodic "$PY" "$A/check_yt.py" "$T/sod.hdf5" --pixels 64
  has yt_periodic "^yt_dataset_class = GadgetHDF5Dataset"
  has yt_periodic "^yt_periodicity = (True, True, True)"
  within yt_periodic density_max_rel_diff 0 1e-10
  within yt_periodic projection_mass_ratio 0.98 1.02
  png "$T/sod_yt.png"
  run 0 yt_open "$PY" "$A/check_yt.py" "$T/star.hdf5" --pixels 64
  has yt_open "^boundary = open"
  within yt_open density_max_rel_diff 0 1e-10
  within yt_open projection_mass_ratio 0.98 1.02
else
  fail "yt not importable by $PY"
fi

echo "py_selftest: $((n - fails))/$n checks passed"
[ "$fails" -eq 0 ]
