"""Session-wide test setup.

- Each pytest session reserves its own ROS_DOMAIN_ID (see helpers.reserve_domain_id;
  override with $TRACKED_EMS_TEST_DOMAIN_ID) and sets it, with
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, in os.environ at start-up, before any test
  calls rclpy.init or starts a process; so two sessions at once never cross-talk.
- Fixtures: ``ros_domain_id`` (int), ``ros_env`` (the env dict for child processes),
  ``start_proc`` (start processes that are stopped when the test ends, logs in tmp_path).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import pytest
from helpers import DomainReservation, Proc, process_env, reserve_domain_id, start_process

_reservation: DomainReservation | None = None


def pytest_configure(config: pytest.Config) -> None:
    global _reservation
    if _reservation is None:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "")  # "gw0", "gw1": a forced id + the worker's number
        _reservation = reserve_domain_id(offset=int(worker[2:]) if worker.startswith("gw") else 0)
    os.environ["ROS_DOMAIN_ID"] = str(_reservation.domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


# Files whose tests take longest (120 s of wall-clock vehicle runs, graphs, the global-DP fixture):
# collected first, so that pytest-xdist (scripts/test.sh: -n 2 --dist loadfile) starts them at once
# and the short files fill in beside them, instead of one of them ending the run alone.
LONG_FIRST = ("test_vehicle_mode.py", "test_strategy_eval.py", "test_graph.py", "test_route_robustness.py",
              "test_batch.py", "test_launch_faults.py", "test_energy_planner.py", "test_bag_scenario.py",
              "test_convert_fuzz.py", "test_bag_damage_fuzz.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: k for k, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: file order kept otherwise


def pytest_unconfigure(config: pytest.Config) -> None:
    global _reservation
    if _reservation is not None:
        _reservation.release()
        _reservation = None


def pytest_report_header(config: pytest.Config) -> str:
    return f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} (this session's own), discovery LOCALHOST"


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """This session's ROS_DOMAIN_ID (already exported in os.environ)."""
    return int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="session")
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Full environment for child processes, with this session's domain id."""
    return process_env({"ROS_DOMAIN_ID": str(ros_domain_id)})


class ProcessStarter:
    """Starts processes for one test; every one is stopped when the test ends."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: list[Proc] = []

    def __call__(
        self,
        args: Sequence[str | os.PathLike[str]],
        *,
        name: str | None = None,
        env: Mapping[str, str] | None = None,
        python: bool = False,
    ) -> Proc:
        """Start ``args`` (``python=True``: with this interpreter); log ``<name>.log``."""
        argv = [sys.executable, *args] if python else list(args)
        label = name or Path(os.fspath(argv[1] if python and len(argv) > 1 else argv[0])).stem
        log_path = self.log_dir / f"{label}-{len(self.procs)}.log"
        proc = start_process(argv, log_path=log_path, env=env)
        self.procs.append(proc)
        return proc

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()


@pytest.fixture
def start_proc(tmp_path: Path, ros_env: dict[str, str]) -> Iterator[ProcessStarter]:
    """``start_proc([...], name=..., python=True)`` -> helpers.Proc, stopped at teardown."""
    starter = ProcessStarter(tmp_path / "proc-logs")
    try:
        yield starter
    finally:
        starter.stop_all()
