"""Batch benchmark: the same replay tasks on Ray with one worker, then two, in one runtime.

``speedup_2_workers`` = wall(1 worker) / wall(2 workers) over the same tasks (the bundled bag,
``TASKS`` times), after a warm-up round that starts and imports both worker processes. Both
rounds run in the same Ray runtime, one after the other, so the machine's swings hit both.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tracked_ems.batch.runner import RayRunner
from tracked_ems.batch.tasks import DONE, Setting, Task, TaskResult

BAG = Path(__file__).resolve().parents[2] / "bags" / "default_300s"
TASKS = 8


def run(quick: bool) -> dict[str, Any]:
    count = 4 if quick else TASKS
    tasks = [Task("replay", str(BAG), Setting()) for _ in range(count)]
    out: dict[str, Any] = {"bag": BAG.name, "tasks": count, "mode": "replay"}
    with RayRunner(workers=2) as runner:
        results: list[TaskResult] = []
        runner.run(tasks[:2], results.append, workers=2)  # warm-up: both workers started and imported
        for workers in (1, 2):
            results = []
            tick = time.perf_counter()
            runner.run(tasks, results.append, workers=workers)
            wall = time.perf_counter() - tick
            failed = [r for result in results for r in result.rows if r["status"] != DONE]
            if failed:
                raise RuntimeError(f"batch benchmark: {failed[0]['error']}")
            out[f"workers_{workers}"] = {"wall_s": wall, "tasks_per_s": count / wall}
    out["speedup_2_workers"] = out["workers_1"]["wall_s"] / out["workers_2"]["wall_s"]
    return out
