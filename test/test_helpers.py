"""The shared test helpers (helpers.py) do what the other tests rely on."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from helpers import DOMAIN_ID_ENV, python_process, reserve_domain_id, wait_for


def test_session_domain_id_is_set_and_in_range(ros_domain_id: int, ros_env: dict[str, str]) -> None:
    assert os.environ["ROS_DOMAIN_ID"] == ros_env["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    if DOMAIN_ID_ENV not in os.environ:
        assert 1 <= ros_domain_id <= 101


def test_concurrent_reservations_get_distinct_ids(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DOMAIN_ID_ENV, raising=False)
    session_id = int(os.environ["ROS_DOMAIN_ID"])
    first = reserve_domain_id(preferred=50)
    second = reserve_domain_id(preferred=first.domain_id)  # same start: must skip the held one
    try:
        assert len({first.domain_id, second.domain_id, session_id}) == 3
    finally:
        first.release()
        second.release()
    again = reserve_domain_id(preferred=first.domain_id)  # released: free again
    try:
        assert again.domain_id == first.domain_id
    finally:
        again.release()


def test_domain_override(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(DOMAIN_ID_ENV, "77")
    assert reserve_domain_id().domain_id == 77
    monkeypatch.setenv(DOMAIN_ID_ENV, "999")
    with pytest.raises(ValueError, match="999"):
        reserve_domain_id()


def test_wait_for_returns_value_or_times_out() -> None:
    calls = iter(range(100))
    assert wait_for(lambda: next(calls) >= 3 and "ok", 5.0) == "ok"
    start = time.monotonic()
    with pytest.raises(TimeoutError, match="the impossible"):
        wait_for(lambda: False, 0.1, what="the impossible")
    assert time.monotonic() - start < 5.0


def test_process_output_and_escalating_stop(tmp_path: Path) -> None:
    script = (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
        "print('READY', flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = python_process(["-c", script], log_path=tmp_path / "p.log")
    proc.wait_for_output(r"^READY$", timeout_s=30)
    assert proc.alive()
    code = proc.stop(timeout_s=1.0)  # SIGINT ignored -> SIGTERM ends it
    assert code != 0 and not proc.alive()


def test_child_inherits_environment(tmp_path: Path, start_proc) -> None:  # type: ignore[no-untyped-def]
    proc = start_proc(
        ["-c", "import os; print('DOMAIN', os.environ['ROS_DOMAIN_ID'], os.environ['TEMS_PROBE'])"],
        python=True,
        name="env",
        env={"TEMS_PROBE": "x1"},
    )
    assert proc.wait(timeout_s=30) == 0
    assert f"DOMAIN {os.environ['ROS_DOMAIN_ID']} x1" in proc.output()
