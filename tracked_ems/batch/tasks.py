"""Batch tasks: every (input x setting) of ``tracked-ems batch`` and the rows one task gives.

An input is a bag or a scenario; a setting is one point of the ``--sweep`` grid (node
parameters). A task runs exactly what ``tracked-ems replay`` (mode ``replay``) or ``tracked-ems
evaluate`` (mode ``evaluate``) runs on its input, through the same functions, so its rows equal
theirs bit for bit. Any failure of a task, a corrupt bag included, becomes one ``failed`` row with
its one-line error; the other tasks go on.
"""

from __future__ import annotations

import glob
import itertools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from tracked_ems.bags.bagdir import is_bag
from tracked_ems.errors import InputError

COLUMNS = ("input", "setting", "strategy", "status", "error", "fuel_g", "fuel_equiv_g", "soc_final",
           "gap_to_dp_exact_pct", "gap_closed_pct", "setpoints", "modes", "wall_s")
MODES = ("replay", "evaluate")
DONE, FAILED = "done", "failed"
WORKER_DIED = "worker died"  # the error of a task whose worker died twice: --resume runs it again
DEFAULT_SETTING = "default"
REPLAY_STRATEGY = "ems"  # a replay row: the graph's EMS as configured by the setting
EVALUATE_NODE, EVALUATE_PREFIX = "ems", "mpc."  # what a setting may change in evaluate mode (MpcParams)

Row = dict[str, Any]


@dataclass(frozen=True)
class Setting:
    """Node parameters of one sweep point: (node, parameter, value) in the order given."""

    assignments: tuple[tuple[str, str, str], ...] = ()

    @property
    def label(self) -> str:
        return ";".join(f"{n}:{p}={v}" for n, p, v in self.assignments) or DEFAULT_SETTING

    def ros_args(self) -> list[str]:
        """As ``tracked-ems replay --set`` passes them to the nodes."""
        return [arg for n, p, v in self.assignments for arg in ("-p", f"{n}:{p}:={v}")]

    def mpc_params(self) -> Any:
        """The MPC parameters of evaluate mode (None: the configured ones, as ``evaluate`` runs)."""
        if not self.assignments:
            return None
        from tracked_ems.ems.mpc import MpcParams, load_mpc_params

        names = {f.name for f in fields(MpcParams)}
        configured = load_mpc_params()
        changes: dict[str, Any] = {}
        for node, param, value in self.assignments:
            name = param.removeprefix(EVALUATE_PREFIX)
            if node != EVALUATE_NODE or not param.startswith(EVALUATE_PREFIX) or name not in names:
                target = f"{EVALUATE_NODE}:{EVALUATE_PREFIX}<field>"
                raise InputError(f"--sweep {node}:{param}: evaluate mode sweeps {target}"
                                 f" of the MPC only ({', '.join(sorted(names))}); replay mode takes any node parameter")
            changes[name] = _typed(value, getattr(configured, name), f"{node}:{param}")
        return replace(configured, **changes)  # its own checks: a value out of range is an InputError


def _typed(text: str, default: Any, where: str) -> Any:
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false"):
                raise ValueError(text)
            return text.lower() == "true"
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
    except ValueError:
        raise InputError(f"--sweep {where}={text}: not a {type(default).__name__}") from None
    return text


def parse_sweeps(items: Sequence[str]) -> list[Setting]:
    """``NODE:PARAM=V1,V2`` (repeatable) -> every combination, in order; none -> the default setting."""
    axes: list[list[tuple[str, str, str]]] = []
    seen: set[tuple[str, str]] = set()
    for item in items:
        target, sep, values = item.partition("=")
        node, colon, param = target.partition(":")
        choices = [v.strip() for v in values.split(",")]
        if not sep or not colon or not node or not param or not all(choices):
            raise InputError(f"--sweep {item!r}: expected NODE:PARAM=V1,V2,... (e.g. ems:mpc.horizon_steps=3,5,8)")
        if (node, param) in seen:
            raise InputError(f"--sweep {item!r}: {node}:{param} is swept twice")
        seen.add((node, param))
        axes.append([(node, param, v) for v in choices])
    return [Setting(tuple(point)) for point in itertools.product(*axes)] if axes else [Setting()]


def expand_bags(patterns: Sequence[str]) -> list[str]:
    """Each ``--bags`` item: a bag; a folder of bags (its bag children, sorted); or a glob of bags."""
    out: list[str] = []
    for pattern in patterns:
        path = Path(pattern)
        if path.is_dir() and not is_bag(path):
            children = sorted(str(child) for child in path.iterdir() if is_bag(child))
            if not children:
                raise InputError(f"--bags {pattern}: a folder with no bag in it")
            out += children
        elif path.exists():
            out.append(pattern)
        else:
            matches = sorted(m for m in glob.glob(pattern) if is_bag(m))
            if not matches:
                raise InputError(f"--bags {pattern}: no bag matches")
            out += matches
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class Task:
    mode: str
    input: str
    setting: Setting
    remap: tuple[tuple[str, str], ...] = ()
    seed: int = 0

    @property
    def key(self) -> tuple[str, str]:
        return self.input, self.setting.label


@dataclass
class TaskResult:
    task: Task
    rows: list[Row] = field(default_factory=list)


def tasks_for(mode: str, inputs: Sequence[str], settings: Sequence[Setting],
              remap: Mapping[str, str] | None = None, seed: int = 0) -> list[Task]:
    if mode not in MODES:
        raise InputError(f"--mode {mode!r}: expected one of {', '.join(MODES)}")
    if mode == "evaluate":
        for setting in settings:
            setting.mpc_params()  # a sweep evaluate cannot run is refused before anything starts
    pairs = tuple(sorted((remap or {}).items()))
    return [Task(mode, source, setting, pairs, seed) for source in inputs for setting in settings]


def row(task: Task, strategy: str, status: str = DONE, error: str = "", **values: Any) -> Row:
    out: Row = dict.fromkeys(COLUMNS)
    out.update(input=task.input, setting=task.setting.label, strategy=strategy, status=status, error=error)
    out.update({k: v for k, v in values.items() if k in COLUMNS})
    return out


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, InputError) else f"{type(exc).__name__}: {text}"


def modes_text(counts: Mapping[str, int]) -> str:
    """``{"mpc": 59, "best_effort": 1}`` -> ``best_effort:1 mpc:59`` (a CSV cell)."""
    return " ".join(f"{name}:{count}" for name, count in sorted(counts.items()))


def run_task(task: Task) -> list[Row]:
    """The task's rows; every failure is one failed row (never raises for bad input)."""
    started = time.perf_counter()
    try:
        rows = _replay(task) if task.mode == "replay" else _evaluate(task)
    except Exception as exc:  # noqa: BLE001 - a task's failure is its row, the batch goes on
        return [row(task, task.mode if task.mode == "evaluate" else REPLAY_STRATEGY, FAILED, one_line(exc),
                    wall_s=time.perf_counter() - started)]
    return rows


def _replay(task: Task) -> list[Row]:
    from tracked_ems.replay.offline import replay_bag

    if not is_bag(task.input):
        raise InputError(f"{task.input}: replay mode needs a bag")
    result = replay_bag(task.input, ros_args=task.setting.ros_args(), remap=dict(task.remap))
    metrics = result.metrics()
    return [row(task, REPLAY_STRATEGY, error=result.truncation, setpoints=metrics["steps"],
                modes=modes_text(metrics["modes"]), wall_s=result.wall_s)]


def _evaluate(task: Task) -> list[Row]:
    from tracked_ems.experiments.strategy_eval import score_scenario
    from tracked_ems.model.powertrain import load_powertrain
    from tracked_ems.replay.inputs import load_scenario_spec

    scenario, _ = load_scenario_spec(task.input, dict(task.remap))
    score = score_scenario(scenario, load_powertrain(), seed=task.seed, mpc_params=task.setting.mpc_params())
    out = []
    for name, values in score.table().items():
        run = score.runs[name]
        out.append(row(task, name, **{k: values[k] for k in ("fuel_g", "fuel_equiv_g", "soc_final",
                                                              "gap_to_dp_exact_pct", "gap_closed_pct")},
                       setpoints=len(run.records), modes=modes_text(values["modes"]), wall_s=run.wall_s))
    return out
