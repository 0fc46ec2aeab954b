# The runs whose energy.txt files are stored here, made with the global-step integrator
# before block time steps existed (commit 5528142).  tests/unit/test_block_steps.cpp reruns
# them with time.individual_steps = false and requires every row to match byte for byte
# (the gravity runs with gravity.criterion = "geometric" and gravity.multipole_order = 2,
# the defaults of that time).
# Regenerated on 2026-12-22 when energy.txt's sums became exact (ExactSum, for MPI runs that
# do not depend on the number of ranks): the new files were checked against those of
# 5528142 first -- time, step and dt identical in every row (the same trajectory), the
# energies within 1e-13 relative, momenta and angular momenta (sums that cancel to round-off)
# now their exact values.  The rerun commands are the test's (time.individual_steps =
# false, the time-step factors of that time for the Evrard run).
E=bin/emden P=params
$E run $P/sod.toml --set output.dir='"sod"' --set ic.spacing=0.03125 --set time.end=0.05 --set run.threads=2
$E run $P/evrard.toml --set output.dir='"evr"' --set ic.particles=2000 --set time.end=0.6 --set run.threads=2
$E run $P/sedov.toml --set output.dir='"sed"' --set ic.particles=3000 --set time.end=0.01 --set viscosity.switch='"morris_monaghan"' --set run.threads=2
$E run $P/turbulent_cloud.toml --set output.dir='"cloud"' --set ic.particles=2000 --set time.end=0.02 --set run.threads=2
