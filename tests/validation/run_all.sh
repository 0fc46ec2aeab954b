#!/usr/bin/env bash
# Validation tests: run the test problems at small N and compare with analytic or
# independent solutions.  Bounds come from analytic estimates or two-resolution convergence
# checks, each said where it is set (docs/validation.md).
# Usage: run_all.sh [CASE...]: the named checks only (yt_reads reads sod's and
# evrard_energy's files), all of them when none is named.
set -uo pipefail
cd "$(dirname "$0")/../.."
PYTHON=${PYTHON:-/usr/bin/python3}
EMDEN=${EMDEN:-./bin/emden}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
OUT=${VALIDATION_OUT:-tests/out}
rm -rf "$OUT"
mkdir -p "$OUT"
QUIET="--set output.progress_interval=1e9"

passed=0
failed=0
failures=()
selected=("$@")  # case names to run (all when none are given)
check() {  # check NAME COMMAND...
  local name=$1
  shift
  if [ ${#selected[@]} -gt 0 ] && [[ " ${selected[*]} " != *" $name "* ]]; then return 0; fi
  local t0=$SECONDS
  if "$@" >"$OUT/$name.log" 2>&1; then
    passed=$((passed + 1))
    echo "[PASS] $name ($((SECONDS - t0)) s)"
  else
    failed=$((failed + 1))
    failures+=("$name")
    echo "[FAIL] $name ($((SECONDS - t0)) s); last lines of $OUT/$name.log:"
    tail -n 15 "$OUT/$name.log" | sed 's/^/    /'
  fi
  grep -E '^(L1_density|L1_velocity|L1_pressure|converges|peak_density|shock_radius|max_rel_energy_error|density_error|central_density|max_rel_difference|1D difference)' "$OUT/$name.log" |
    grep -vE '^shock_radius_(shell|densest)' | sed 's/^/    /' || true
}

# Each block runs a problem, then checks it with the analysis scripts' bounds.
# Convergence check between two runs: value(fine) <= value(coarse) * RATIO for each NAME,
# from the 'name = value' lines the analysis scripts print.
converges() {  # converges COARSE_LOG FINE_LOG RATIO NAME...
  local coarse=$1 fine=$2 ratio=$3
  shift 3
  $PYTHON - "$coarse" "$fine" "$ratio" "$@" <<'PY'
import sys
sys.path.insert(0, "tests/validation")
from log_values import values
c, f = values(sys.argv[1]), values(sys.argv[2])
ratio = float(sys.argv[3])
ok = True
for name in sys.argv[4:]:
    r = f[name] / c[name]
    good = r <= ratio
    ok = ok and good
    print("converges %s: coarse %.4g fine %.4g ratio %.3f (bound %.3f) %s" % (name, c[name], f[name], r, ratio, "ok" if good else "FAIL"))
sys.exit(0 if ok else 1)
PY
}

sod() {
  # Left spacing 1/32 and 1/64 (half the default resolution).  Bounds, independent of this
  # code's own figures:
  #  * convergence: L1 of rho, v and P must fall by at least 2^(-1/2) when the spacing halves
  #    (at least half order; SPH with artificial viscosity is first order at the shock and
  #    contact, measured 0.60, 0.59, 0.54);
  #  * L1(rho) < 0.015 at 1/64, the analytic estimate of a first-order scheme that smears the
  #    shock (jump 0.14) and the contact (0.16) linearly over the kernel diameter 2 zeta h
  #    (M5: zeta = 2.5, h = 1.1 x spacing): sum |jump| zeta h / 2 over the range 0.8.
  $EMDEN run params/sod.toml $QUIET --set output.dir="\"$OUT/sod32\"" --set ic.spacing=0.03125 &&
    $PYTHON analysis/sod.py "$OUT/sod32/snapshot_0002.hdf5" --no-plot >"$OUT/sod32.txt" &&
    $EMDEN run params/sod.toml $QUIET --set output.dir="\"$OUT/sod\"" --set ic.spacing=0.015625 &&
    $PYTHON analysis/sod.py "$OUT/sod/snapshot_0002.hdf5" --max-l1 "${SOD_MAX_L1:-0.015}" | tee "$OUT/sod64.txt" &&
    converges "$OUT/sod32.txt" "$OUT/sod64.txt" 0.7071 L1_density L1_velocity L1_pressure &&
    $PYTHON analysis/energy.py "$OUT/sod/energy.txt" --max-rel-error 1e-3
}
sedov() {
  # 16^3 and 32^3 particles (h halves).  Shock radius within 3% of 1.15167 (E t^2/rho)^(1/5)
  # (at 32^3 the radial bins are ~h wide: 3% is about one bin).  Peak density against the
  # similarity solution's (gamma+1)/(gamma-1) = 4 at the run's resolution: SPH smears the
  # shock over a few h, and behind it the exact density falls by half within ~R/10, so at
  # these resolutions (2h ~ R/10) the peak converges slowly (pre-asymptotic, below first
  # order).  Two-resolution check: the deficit 1 - rho_peak/4 must shrink at least as h^(1/4)
  # (ratio <= 2^(-1/4) = 0.841 when h halves; measured order 0.35, ratio 0.78), and the peak
  # may not exceed the exact 4 (no overshoot).
  $EMDEN run params/sedov.toml $QUIET --set output.dir="\"$OUT/sedov16\"" --set ic.particles=4096 &&
    $PYTHON analysis/sedov.py "$OUT/sedov16/snapshot_0002.hdf5" --no-plot >"$OUT/sedov16.txt" &&
    $EMDEN run params/sedov.toml $QUIET --set output.dir="\"$OUT/sedov\"" --set ic.particles=32768 &&
    $PYTHON analysis/sedov.py "$OUT/sedov/snapshot_0002.hdf5" --max-radius-error "${SEDOV_MAX_ERR:-0.03}" |
      tee "$OUT/sedov32.txt" &&
    $PYTHON - "$OUT/sedov16.txt" "$OUT/sedov32.txt" <<'PY' &&
import sys
sys.path.insert(0, "tests/validation")
from log_values import values
c, f = values(sys.argv[1]), values(sys.argv[2])
exact = f["peak_density_exact"]
dc, df = 1 - c["peak_density"] / exact, 1 - f["peak_density"] / exact
ok = 0 < df <= 2 ** -0.25 * dc and f["peak_density"] <= exact
print("peak_density_deficit: 16^3 %.4f  32^3 %.4f  ratio %.3f (bound 0.841)  %s"
      % (dc, df, df / dc, "ok" if ok else "FAIL"))
sys.exit(0 if ok else 1)
PY
    # Block time steps (the default, limiter factor 2): 6.8e-4 measured (1.2e-3 with the
    # factor 4: the blast's onset, where neighbours' steps 4x apart miss each other's change;
    # 5e-4 with one global step; without the limiter 0.6).
    $PYTHON analysis/energy.py "$OUT/sedov/energy.txt" --max-rel-error 1e-3
}
# converges_1d COARSE_ENERGY FINE_ENERGY REFERENCE: with twice the particles, the largest
# difference from the independent 1D solution at t = 0.5 and 0.8 must fall at least as
# fast as half of first order in h (h ~ N^-1/3: ratio <= 2^-1/6 = 0.891).  SPH converges
# at first order in h at shocks (the bounce); a solution converging to a wrong answer
# stalls and fails this.  Measured: Evrard 0.197 -> 0.152 (ratio 0.77), polytrope
# collapse 0.100 -> 0.065 (ratio 0.65), N = 2500 -> 5000.
converges_1d() {
  local c f
  c=$($PYTHON analysis/lagrangian1d.py compare "$1" "$3" --times 0.5,0.8 --max-rel 10 | sed -n 's/^max_rel_difference //p') &&
    f=$($PYTHON analysis/lagrangian1d.py compare "$2" "$3" --times 0.5,0.8 --max-rel 10 | sed -n 's/^max_rel_difference //p') &&
    $PYTHON -c "
import sys
c, f = float('$c'), float('$f')
ok = f <= 2 ** (-1 / 6) * c
print('1D difference: N/2 %.4f  N %.4f  ratio %.3f (bound 0.891)  %s' % (c, f, f / c, 'ok' if ok else 'FAIL'))
sys.exit(0 if ok else 1)"
}
evrard() {
  # Energy: block time steps (the default) 1.1e-3 measured at this N to t = 1 with the file's
  # step factors C = 0.6, f = 0.06 (each particle on its own criteria; evrard_energy_t3 holds
  # N = 1e4 to 1e-3 over the whole run); the global step, with every particle on the core's
  # step, 3.7e-4, held to 1e-3.
  $EMDEN run params/evrard.toml $QUIET --set output.dir="\"$OUT/evrard\"" --set ic.particles=5000 \
    --set time.end=1.0 --set output.snapshot_interval=0.2 &&
    $PYTHON analysis/energy.py "$OUT/evrard/energy.txt" --max-rel-error 2e-3 &&
    $EMDEN run params/evrard.toml $QUIET --set output.dir="\"$OUT/evrard_global\"" --set ic.particles=5000 \
      --set time.end=1.0 --set output.snapshot_interval=0.2 --set time.individual_steps=false &&
    $PYTHON analysis/energy.py "$OUT/evrard_global/energy.txt" --max-rel-error 1e-3 &&
    # Against the independent 1D Lagrangian solution (analysis/reference): convergence with N
    # (converges_1d, above) is the test; 0.2 of |E_pot| is only a guard against gross errors
    # (measured at this N 2.6e-2 at t = 0.5 and 1.5e-1 at the bounce, t = 0.8).
    $PYTHON analysis/lagrangian1d.py compare "$OUT/evrard/energy.txt" analysis/reference/evrard_1d.txt \
      --times 0.5,0.8 --max-rel 0.2 &&
    $EMDEN run params/evrard.toml $QUIET --set output.dir="\"$OUT/evrard_half\"" --set ic.particles=2500 \
      --set time.end=0.8 --set output.snapshot_interval=0.4 &&
    converges_1d "$OUT/evrard_half/energy.txt" "$OUT/evrard/energy.txt" analysis/reference/evrard_1d.txt
}
evrard_energy_t3() {
  # The whole collapse, bounce and re-expansion (N = 1e4 to t = 3, params/evrard.toml as it
  # is): block steps with the defaults conserve energy to 1e-3 (7.2e-4 measured; 2.0e-3
  # with the limiter factor 4, whose neighbours on steps 4x apart miss the bounce).
  $EMDEN run params/evrard.toml $QUIET --set output.dir="\"$OUT/evrard_t3\"" --set ic.particles=10000 &&
    $PYTHON analysis/energy.py "$OUT/evrard_t3/energy.txt" --max-rel-error 1e-3
}
evrard_fixed_softening() {
  # A fixed gravitational softening (gravity.softening = 0.02: the kernel's with h = eps, no
  # grad-h term; the gravity time step dt = f sqrt(eps / |a_grav|)), block steps:
  # energy to t = 1 (2.5e-4 measured at N = 5000; bound as for the adaptive softening's
  # global step).
  $EMDEN run params/evrard.toml $QUIET --set output.dir="\"$OUT/evrard_eps\"" --set ic.particles=5000 \
    --set time.end=1.0 --set output.snapshot_interval=0.5 --set gravity.softening=0.02 &&
    $PYTHON analysis/energy.py "$OUT/evrard_eps/energy.txt" --max-rel-error 1e-3
}
restart_bitwise() {
  local d="$OUT/restart"
  tube() {  # tube FOLDER T_END [ARGS...]: the small Sod tube into $d/FOLDER to T_END
    $EMDEN run params/sod.toml $QUIET --set output.dir="\"$d/$1\"" --set ic.spacing=0.03125 \
      --set ic.cross_section=12 --set time.end="$2" --set output.snapshot_interval=0.03 "${@:3}"
  }
  tube full 0.06 && tube part 0.03 && tube part 0.06 --restart "$d/part/restart_0000.hdf5" &&
    $PYTHON tests/validation/compare_snapshots.py "$d/full/snapshot_0002.hdf5" "$d/part/snapshot_0002.hdf5"
}
polytrope_equilibrium() {
  # N = 5000, relaxed, three dynamical times: profile, central density and virial ratio.
  # Measured: density error within 0.9 R 0.040 (surface layers dominate at this N; 0.018
  # at N = 2e4), central density 0.957 of Lane-Emden, virial ratio 0.9987.
  $EMDEN run params/polytrope_equilibrium.toml $QUIET --set output.dir="\"$OUT/poly_eq\"" \
    --set ic.particles=5000 --set time.end=3.0 &&
    $PYTHON analysis/polytrope.py "$OUT/poly_eq/snapshot_0003.hdf5" --max-density-error 0.05 \
      --out "$OUT/poly_eq.png" | tee "$OUT/poly_eq.txt" &&
    $PYTHON - "$OUT/poly_eq.txt" <<'PY'
import sys
vals = {}
for line in open(sys.argv[1]):
    if "=" in line:
        k, v = line.split("=", 1)
        vals[k.strip()] = v.split("#")[0].split()
rc, rho_c = float(vals["rho_sph_central"][0]), float(vals["rho_c"][0])
vr = float(vals["virial_ratio"][0])
com = max(abs(float(c)) for c in vals["centre_of_mass"])
print(f"central_density_ratio = {rc / rho_c:.4f}  virial_ratio = {vr:.4f}  com = {com:.2e}")
ok = abs(rc / rho_c - 1) < 0.06 and abs(vr - 1) < 0.02 and com < 1e-3
sys.exit(0 if ok else 1)
PY
}
polytrope_collapse() {
  # N = 5000 pressure-depleted collapse through the bounce (t = 1.2): energy conserved.
  $EMDEN run params/polytrope_collapse.toml $QUIET --set output.dir="\"$OUT/poly_col\"" \
    --set ic.particles=5000 --set time.end=1.2 --set output.snapshot_interval=0.4 &&
    # Block time steps: 9.8e-4 measured with the file's step factors C = 0.6, f = 0.06 and the
    # limiter factor 2 (1.8e-3 with the factor 4; the global step: 2.9e-4, bound 2e-3 before
    # block steps).
    $PYTHON analysis/energy.py "$OUT/poly_col/energy.txt" --max-rel-error 4e-3 &&
    # Against the 1D Lagrangian solution: convergence with N (converges_1d, above) is the test;
    # 0.08 of |E_pot| only guards against gross errors (measured 4.7e-2 at t = 0.5 and
    # 6.5e-2 at t = 0.8 at this N, 2.0e-2 and 4.4e-2 at N = 2e4).
    $PYTHON analysis/lagrangian1d.py compare "$OUT/poly_col/energy.txt" \
      analysis/reference/polytrope_collapse_1d.txt --times 0.5,0.8 --max-rel 0.08 &&
    # The verdict make demo prints (analysis/collapse.py, its default bounds) must be PASS on
    # the default problem.
    $PYTHON analysis/collapse.py "$OUT/poly_col" --no-plot &&
    $EMDEN run params/polytrope_collapse.toml $QUIET --set output.dir="\"$OUT/poly_col_half\"" \
      --set ic.particles=2500 --set time.end=0.8 --set output.snapshot_interval=0.4 &&
    converges_1d "$OUT/poly_col_half/energy.txt" "$OUT/poly_col/energy.txt" analysis/reference/polytrope_collapse_1d.txt &&
    # Half the particles: collapse.py's bound scaled by the measured convergence (0.12) says
    # PASS for the healthy smaller run; a run below 1000 particles is not judged against 1D.
    $PYTHON analysis/collapse.py "$OUT/poly_col_half" --no-plot > "$OUT/poly_col_half/verdict.txt" &&
    cat "$OUT/poly_col_half/verdict.txt" &&
    grep -q "^VERDICT: PASS: .*scaled from 0.08 at N = 5000" "$OUT/poly_col_half/verdict.txt"
}
yt_reads() {
  $PYTHON analysis/check_yt.py "$OUT/sod/snapshot_0002.hdf5" --out "$OUT/yt_sod.png" &&
    $PYTHON analysis/check_yt.py "$OUT/evrard/snapshot_0001.hdf5" --out "$OUT/yt_evrard.png"
}

docs_params() {
  # The manual's parameter reference (docs/parameters.md includes the page docs/gen_params.py
  # writes from --list-params, as make docs does) holds every row of --list-params: each key
  # with its type, default and unit.
  $EMDEN --list-params >"$OUT/params_table.md" &&
    $PYTHON docs/gen_params.py "$EMDEN" "$OUT/parameters.md" &&
    grep -q 'include} ../build/docs-gen/parameters.md' docs/parameters.md &&
    $PYTHON - "$OUT/params_table.md" "$OUT/parameters.md" <<'PY'
import re, sys
sys.path.insert(0, "docs")
from gen_params import escape
rows = [l for l in open(sys.argv[1]).read().splitlines()[2:] if l.startswith("| `")]
page = open(sys.argv[2]).read()
missing = []
for row in rows:
    key, typ, default, unit = [c.strip() for c in row.split("|")[1:5]]
    want = r"^\| %s \| %s \| %s \| *%s *\|" % tuple(re.escape(c) for c in (key, typ, default, escape(unit)))
    if not re.search(want, page, re.M):
        missing.append(key)
print("docs_params: %d parameters, %d missing from the reference%s"
      % (len(rows), len(missing), (": " + " ".join(missing)) if missing else ""))
sys.exit(1 if missing or not rows else 0)
PY
}

check docs_params docs_params
check include_layers $PYTHON tests/validation/include_layers.py
check sod sod
check sedov sedov
check evrard_energy evrard
check evrard_fixed_softening evrard_fixed_softening
check evrard_energy_t3 evrard_energy_t3
check restart_bitwise restart_bitwise
check polytrope_equilibrium polytrope_equilibrium
check polytrope_collapse polytrope_collapse
check yt_reads yt_reads
check analysis_selftest bash tests/validation/py_selftest.sh

echo
if [ "$failed" -gt 0 ]; then echo "validation failures: ${failures[*]}"; fi
echo "validation: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
