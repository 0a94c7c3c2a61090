"""Run batch tasks on Ray: an embedded local runtime by default, or a cluster at ``address``.

Each task is one Ray task on one CPU, at most ``workers`` in flight. A worker process that dies
mid-task (killed, out of memory) is retried once by Ray (``max_retries=1``; a task's own errors are
rows, never retried), then reported as a failed row. Rows come back to ``on_result`` as each task
ends, in completion order, so the caller can save and show progress. Ray is the library for this
(scheduling, retries, a cluster by ``ray start``); nothing here schedules by hand but the window
of tasks in flight.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from tracked_ems.batch.tasks import FAILED, REPLAY_STRATEGY, WORKER_DIED, Task, TaskResult, row, run_task
from tracked_ems.errors import InputError

RETRIES = 1  # a dead worker's task runs once more, then it is a failed row
THREADS_ENV = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}  # one CPU a task


def _execute(task: Task) -> list[dict[str, Any]]:
    return run_task(task)


class RayRunner:
    """A Ray runtime for the batch; a context manager (shuts an embedded runtime down)."""

    def __init__(self, workers: int | None = None, address: str | None = None,
                 runtime_env: Mapping[str, Any] | None = None) -> None:
        import ray

        if workers is not None and workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}")
        env: dict[str, Any] = dict(runtime_env or {})
        env["env_vars"] = {**THREADS_ENV, **dict(env.get("env_vars", {}))}
        options: dict[str, Any] = {"runtime_env": env, "logging_level": logging.WARNING, "log_to_driver": False,
                                   "include_dashboard": False}
        try:
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, **options)  # a new runtime
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address}" if address else "an embedded Ray runtime"
            raise InputError(f"cannot start {where}: {' '.join(str(exc).split())}") from None
        self.ray = ray
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = min(workers, cpus) if workers else cpus
        self.nodes = len([node for node in ray.nodes() if node.get("Alive")])
        self.address = address
        self.remote = ray.remote(num_cpus=1, max_retries=RETRIES, retry_exceptions=False)(_execute)

    def __enter__(self) -> RayRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.ray.shutdown()

    def run(self, tasks: Sequence[Task], on_result: Callable[[TaskResult], None], workers: int | None = None) -> None:
        """Run ``tasks``, ``workers`` (default: this runner's) at a time; ``on_result`` for each as it ends."""
        ray = self.ray
        window = max(1, workers or self.workers)
        pending = list(reversed(tasks))
        running: dict[Any, Task] = {}
        while pending or running:
            while pending and len(running) < window:
                task = pending.pop()
                running[self.remote.remote(task)] = task
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                task = running.pop(ref)
                try:
                    rows = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a dead worker after its retry: the task's row
                    strategy = task.mode if task.mode == "evaluate" else REPLAY_STRATEGY
                    reason = " ".join(str(exc).split())[:300]
                    rows = [row(task, strategy, FAILED,
                                f"{WORKER_DIED} ({RETRIES + 1} attempts): {type(exc).__name__}: {reason}")]
                on_result(TaskResult(task, rows))
