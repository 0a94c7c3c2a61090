#!/usr/bin/env bash
# The main job on the bundled default scenario: every strategy through the offline closed loop,
# scored exactly against global DP; table on stdout, figures and JSON under out/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
OUT="${OUT:-$ROOT/out}"
mkdir -p "$OUT"
tracked-ems evaluate --scenario default --json "$OUT/evaluate.json" --plots "$OUT/plots"
echo "figures: $OUT/plots, summary: $OUT/evaluate.json"
