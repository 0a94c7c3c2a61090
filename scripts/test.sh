#!/usr/bin/env bash
# Setup if needed (fast when nothing changed), then lint, type-check and the whole test
# suite. Extra arguments go to pytest, e.g. scripts/test.sh -m "not integration" -x
# Exit status: non-zero if any of ruff, mypy or pytest failed.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

"$ROOT/scripts/setup.sh"
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
failed=()

t0="$(now)"
echo "[test] ruff check tracked_ems test"
ruff check tracked_ems test || failed+=(ruff)
echo "[test] ruff: $(elapsed "$t0") s"

# mypy (one core, ~35 s without its cache) runs beside pytest, whose workers wait on wall-clock
# node processes much of the time: niced, and only after the first MYPY_DELAY_S, while the long
# timing-sensitive node tests (collected first) run alone; its output follows pytest's
MYPY_DELAY_S="${TRACKED_EMS_MYPY_DELAY_S:-$(( $# ? 0 : 150 ))}"  # a subset of the tests (arguments): at once
t_mypy="$(now)"
mypy_log="$(mktemp)"
echo "[test] mypy tracked_ems (beside pytest, after ${MYPY_DELAY_S} s)"
(sleep "$MYPY_DELAY_S"; exec nice -n 19 mypy tracked_ems) > "$mypy_log" 2>&1 &
mypy_pid=$!

t0="$(now)"
echo "[test] pytest test $*"
# three pytest-xdist workers on the two cores (a third of the suite waits on wall-clock node processes),
# each test file on one worker (its module fixtures built once), the longest files first (test/conftest.py
# LONG_FIRST; --no-loadscope-reorder keeps that order), each worker its own ROS_DOMAIN_ID
python -m pytest test -n 3 --dist loadfile --no-loadscope-reorder --durations=25 "$@" || failed+=(pytest)
echo "[test] pytest: $(elapsed "$t0") s"

mypy_status=0
wait "$mypy_pid" || mypy_status=$?
cat "$mypy_log"
rm -f "$mypy_log"
((mypy_status == 0)) || failed+=(mypy)
echo "[test] mypy: done $(elapsed "$t_mypy") s after it started"

if ((${#failed[@]})); then
    echo "[test] FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "[test] all passed"
