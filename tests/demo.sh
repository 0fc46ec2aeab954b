#!/usr/bin/env bash
# make demo: the main job at a size that finishes in a few minutes on 2 cores.
#
# The pressure-depleted polytrope collapse (N = 5000) to t = 3, then what the problem is
# about: its energies and density profiles before, at and after the bounce against the
# independent 1D Lagrangian solution (analysis/collapse.py), a movie of the projected
# density, and a one-line verdict.
set -euo pipefail
PYTHON=${PYTHON:-/usr/bin/python3}
DEMO_PARAMS=${DEMO_PARAMS:-params/polytrope_collapse.toml}
DEMO_N=${DEMO_N:-5000}
out=runs/demo
if [ -e "$out" ]; then
  # a fresh run each time (a run refuses a folder holding another run's files)
  rm -rf "$out.old" && mv "$out" "$out.old"
fi
mkdir -p "$out"
echo "emden demo: $DEMO_PARAMS with $DEMO_N particles -> $out/"
./bin/emden run "$DEMO_PARAMS" --set output.dir="\"$out\"" --set ic.particles="$DEMO_N"
echo
echo "== energy conservation (analysis/energy.py)"
"$PYTHON" analysis/energy.py "$out/energy.txt" --out "$out/energy.png"
last=$(ls "$out"/snapshot_*.hdf5 | tail -n 1)
verdict=0
case "$DEMO_PARAMS" in
  *polytrope_collapse*|*evrard*)
    echo
    echo "== against the 1D Lagrangian solution (analysis/collapse.py)"
    set +e
    "$PYTHON" analysis/collapse.py "$out" | tee "$out/collapse.txt"
    verdict=${PIPESTATUS[0]}
    set -e
    echo
    echo "== movie of the projected density (analysis/movie.py)"
    "$PYTHON" analysis/movie.py "$out" --field u || echo "emden demo: movie failed (see above)"
    ;;
  *polytrope*) "$PYTHON" analysis/polytrope.py "$last" --out "$out/profile.png" ;;
  *sod*) "$PYTHON" analysis/sod.py "$last" --out "$out/sod.png" ;;
esac
echo
echo "emden demo: done; plots in $out/*.png (collapse_energy.png, collapse_profiles.png, energy.png)," \
     "movie frames in $out/movie/; open $out/snapshots.xmf in ParaView"
[ -f "$out/collapse.txt" ] && grep -h '^VERDICT' "$out/collapse.txt"
exit "$verdict"
