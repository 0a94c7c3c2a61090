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

t0="$(now)"
echo "[test] mypy tracked_ems"
mypy tracked_ems || failed+=(mypy)
echo "[test] mypy: $(elapsed "$t0") s"

t0="$(now)"
echo "[test] pytest test $*"
# both cores: two pytest-xdist workers, each test file on one worker (its module fixtures built once),
# each worker its own pytest session with its own ROS_DOMAIN_ID (test/conftest.py)
python -m pytest test -n 2 --dist loadfile --durations=15 "$@" || failed+=(pytest)
echo "[test] pytest: $(elapsed "$t0") s"

if ((${#failed[@]})); then
    echo "[test] FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "[test] all passed"
