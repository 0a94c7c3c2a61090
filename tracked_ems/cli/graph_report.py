"""A node-graph run's results: the summary plant_sim writes, and the table and figures of scripts/demo.sh.

    python -m tracked_ems.cli.graph_report --run out/demo [--offline out/demo/offline.json
        --offline-trace out/demo/offline_trace.csv]

Reads the run's summary.json and trace.csv (written by plant_sim), prints a table (fuel,
equivalent fuel, SOC range, mode counts, latency; beside the offline closed loop when
given) and writes run/plots/{soc,power,latency}.png.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tracked_ems.tables import read_table  # noqa: E402

MODES = ("mpc", "fallback_rule", "best_effort", "hold", "safe_idle")


def read_trace(path: Path) -> dict[str, np.ndarray]:
    table = read_table(path)
    columns: dict[str, np.ndarray] = {k: table.column(k) for k in table.header if k != "mode"}
    if "mode" in table:
        columns["mode"] = np.array(table.text("mode"))
    return columns


def summary_table(graph: dict[str, Any], offline: dict[str, Any] | None = None) -> str:
    def modes(s: dict[str, Any]) -> str:
        counts = s.get("modes", {})
        return ", ".join(f"{m} {counts[m]}" for m in MODES if m in counts) or "-"

    rows: list[tuple[str, str, str]] = []

    def add(label: str, key: str, fmt: str) -> None:
        g = fmt.format(graph[key]) if key in graph else "-"
        o = fmt.format(offline[key]) if offline is not None and key in offline else "-"
        rows.append((label, g, o))

    add("fuel [g]", "fuel_g", "{:.2f}")
    add("equivalent fuel [g]", "fuel_equiv_g", "{:.2f}")
    add("SOC initial", "soc_initial", "{:.4f}")
    add("SOC final", "soc_final", "{:.4f}")
    add("SOC min", "soc_min", "{:.4f}")
    add("SOC max", "soc_max", "{:.4f}")
    add("distance [m]", "distance_m", "{:.0f}")
    add("duration [s]", "duration_s", "{:.0f}")
    rows.append(("modes", modes(graph), modes(offline) if offline else "-"))
    add("latency p50 [ms]", "latency_p50_ms", "{:.1f}")
    add("latency p99 [ms]", "latency_p99_ms", "{:.1f}")
    add("latency max [ms]", "latency_max_ms", "{:.1f}")
    add("setpoint timeouts", "setpoint_timeouts", "{}")
    add("steps with the driver's own plan", "own_plan_steps", "{}")
    add("wall [s]", "wall_s", "{:.1f}")
    width = max(len(r[0]) for r in rows)
    head = f"{'':{width}}  {'node graph':>24}  {'offline loop':>24}"
    lines = [head, "-" * len(head)] + [f"{a:{width}}  {b:>24}  {c:>24}" for a, b, c in rows]
    if offline is not None and "fuel_g" in offline and offline.get("steps") == graph.get("steps"):
        rel = (graph["fuel_g"] - offline["fuel_g"]) / offline["fuel_g"]
        lines.append(f"graph vs offline fuel: {rel:+.2e} (relative)")
    return "\n".join(lines)


def with_latency_ms(summary: dict[str, Any]) -> dict[str, Any]:
    out = dict(summary)
    for key in ("latency_p50_s", "latency_p99_s", "latency_max_s"):
        if key in summary:
            out[key.replace("_s", "_ms")] = 1e3 * float(summary[key])
    return out


def plots(run: Path, trace: dict[str, np.ndarray], summary: dict[str, Any],
          offline: dict[str, np.ndarray] | None) -> list[Path]:
    out = run / "plots"
    out.mkdir(parents=True, exist_ok=True)
    t = trace["t_s"]
    made = []
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, trace["soc"], lw=1.2, label="node graph")
    if offline is not None:
        ax.plot(offline["t_s"], offline["soc"], "--", lw=1.0, label="offline closed loop")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("SOC [-]")
    ax.set_title(f"{summary.get('scenario', '')}: battery SOC")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    made.append(out / "soc.png")
    fig.savefig(made[-1], dpi=110)
    plt.close(fig)

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    top.plot(t, trace["v_mps"], lw=1.0)
    top.set_ylabel("speed [m/s]")
    top.grid(alpha=0.3)
    for key, label in (("p_req_w", "demand"), ("p_gen_w", "genset"), ("p_batt_w", "battery")):
        bottom.plot(t, trace[key] / 1e3, lw=0.8, label=label)
    bottom.set_ylabel("power [kW]")
    bottom.set_xlabel("time [s]")
    bottom.grid(alpha=0.3)
    bottom.legend(fontsize=8)
    if "mode" in trace:
        not_mpc = trace["mode"] != "mpc"
        if not_mpc.any():
            bottom.scatter(t[not_mpc], np.zeros(int(not_mpc.sum())), s=6, c="r", label="not MPC")
    fig.suptitle("speed and DC-bus power split (node graph)")
    fig.tight_layout()
    made.append(out / "power.png")
    fig.savefig(made[-1], dpi=110)
    plt.close(fig)

    latency = 1e3 * np.array(summary.get("latency_s", [])[1:])
    if latency.size:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.hist(latency, bins=40)
        ax.axvline(float(np.percentile(latency, 99)), color="r", lw=1, label="p99")
        ax.set_xlabel("odometry -> setpoint round trip [ms]")
        ax.set_ylabel("steps")
        ax.legend()
        fig.tight_layout()
        made.append(out / "latency.png")
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    return made


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="the graph run's output folder")
    parser.add_argument("--offline", type=Path, default=None, help="offline summary JSON (tracked-ems simulate)")
    parser.add_argument("--offline-trace", type=Path, default=None, help="offline trace CSV")
    args = parser.parse_args(argv)
    summary = with_latency_ms(json.loads((args.run / "summary.json").read_text()))
    offline = json.loads(args.offline.read_text()) if args.offline else None
    trace = read_trace(args.run / "trace.csv")
    offline_trace = read_trace(args.offline_trace) if args.offline_trace else None
    print(summary_table(summary, offline))
    for path in plots(args.run, trace, summary, offline_trace):
        print(f"figure: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
