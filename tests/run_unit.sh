#!/usr/bin/env bash
# Runs the unit tests and fails if any test was skipped without a documented reason.
# A test may skip only if its full name is listed in tests/unit/allowed_skips.txt, one per
# line as "Suite.Name  reason" ('#' starts a comment); today the list is empty.
set -uo pipefail
bin=${1:?usage: run_unit.sh UNIT_TEST_BINARY [gtest options]}
shift
log=$(mktemp)
trap 'rm -f "$log"' EXIT
"$bin" "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
allowed="$(dirname "$0")/unit/allowed_skips.txt"
bad=0
while read -r name; do
  [ -z "$name" ] && continue
  if ! grep -v '^#' "$allowed" 2>/dev/null | awk '{print $1}' | grep -qxF "$name"; then
    echo "run_unit.sh: test $name was skipped without a documented reason (tests/unit/allowed_skips.txt)" >&2
    bad=1
  fi
done < <(sed -n 's/^\[  SKIPPED \] \([A-Za-z0-9_/.]*\).*/\1/p' "$log" | grep -v '^[0-9]*$' | sort -u)
if [ "$status" -ne 0 ]; then exit "$status"; fi
exit $bad
