#!/usr/bin/env bash
# The main job: the node graph (plant_sim, speed_planner, velocity_predictor with the shipped
# CNN-LSTM, energy_planner, ems) on the bundled default scenario at a sim-time speed-up, recorded into an MCAP
# bag; then the same scenario through the offline closed loop, a summary table of both (fuel,
# equivalent fuel, SOC range, mode counts, latency) and figures.
#
#   scripts/demo.sh            environment: OUT (default out/), DEMO_RATE (default 20),
#                              DEMO_SCENARIO (default default), DEMO_DURATION (default: whole)
# Writes OUT/demo/{summary.json,trace.csv,logs/,bag/,plots/*.png,offline.json,offline_trace.csv,
# rule.json,global_dp.json}.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/setup.sh"
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
OUT="${OUT:-$ROOT/out}"
RUN="$OUT/demo"
rate="${DEMO_RATE:-20}" scenario="${DEMO_SCENARIO:-default}"
rm -rf "$RUN"
mkdir -p "$RUN"

args=(--scenario "$scenario" --rate "$rate" --out "$RUN" --record "$RUN/bag")
[[ -n "${DEMO_DURATION:-}" ]] && args+=(--duration "$DEMO_DURATION")
echo "demo: node graph on '$scenario' at x$rate sim time (logs in $RUN/logs)"
"$ROOT/scripts/launch_graph.sh" "${args[@]}"

echo "demo: the same scenario through the offline closed loop"
offline=(--scenario "$scenario" --strategy mpc --json "$RUN/offline.json" --trace "$RUN/offline_trace.csv")
tracked-ems simulate "${offline[@]}"
echo "demo: the paper's baseline (power-following rule) and the optimum (global DP) on the same drive"
tracked-ems simulate --scenario "$scenario" --strategy rule --json "$RUN/rule.json"
tracked-ems simulate --scenario "$scenario" --strategy global-dp --json "$RUN/global_dp.json"

echo
python -m tracked_ems.cli.graph_report --run "$RUN" --offline "$RUN/offline.json" \
    --offline-trace "$RUN/offline_trace.csv"
if [[ -d "$RUN/bag" ]]; then
    echo "bag: $RUN/bag ($(du -sh "$RUN/bag" | cut -f1))"
else
    echo "bag: not recorded (no bag_recorder installed)"
fi
