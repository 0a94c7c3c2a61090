"""Reusable helpers for tests that run real processes (nodes over DDS, CLI commands).

Import from any test module as ``from helpers import ...`` (setup.cfg's pytest ``pythonpath``
lists this folder; child processes get it on PYTHONPATH from :func:`process_env`).

- :func:`reserve_domain_id` picks a ROS_DOMAIN_ID no other running test session holds.
- :func:`process_env` is the full environment a child process must inherit (the ROS
  wheels re-exec Python with LD_LIBRARY_PATH, so never start children with a bare env).
- :func:`start_process` starts a child in its own process group, output to a log file;
  :class:`Proc` stops it (SIGINT, then SIGTERM, then SIGKILL) and reads its log.
- :func:`wait_for` waits for a condition with a deadline (poll, never a fixed sleep).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TypeVar

REPO_ROOT = Path(__file__).resolve().parents[1]
TEST_DIR = Path(__file__).resolve().parent
DOMAIN_ID_ENV = "TRACKED_EMS_TEST_DOMAIN_ID"
DOMAIN_ID_MIN = 1
DOMAIN_ID_MAX = 101  # ids 1..101 are safe with Fast DDS's default port mapping

T = TypeVar("T")


# ------------------------------------------------------------------ domain ids
@dataclass
class DomainReservation:
    """A ROS_DOMAIN_ID held for as long as this object's lock file stays open."""

    domain_id: int
    lock_file: IO[str] | None = field(default=None, repr=False)

    def release(self) -> None:
        if self.lock_file is not None:
            self.lock_file.close()
            self.lock_file = None


def reserve_domain_id(preferred: int | None = None, offset: int = 0) -> DomainReservation:
    """Reserve a ROS_DOMAIN_ID in 1..101 distinct from every other live reservation.

    ``$TRACKED_EMS_TEST_DOMAIN_ID`` forces an id (no lock taken). Otherwise the search
    starts at ``preferred`` (default: derived from the pid) and takes the first id whose
    lock file ``$TMPDIR/tracked_ems_domain_<id>.lock`` it can flock; the OS drops the
    lock when the process dies, so crashed sessions never leak ids.
    """
    forced = os.environ.get(DOMAIN_ID_ENV)
    if forced:
        domain_id = int(forced) + offset  # ``offset``: the xdist worker's number (two workers never share one)
        if not 0 <= domain_id <= 232:
            raise ValueError(f"{DOMAIN_ID_ENV}={forced!r}: ROS domain id must be in 0..232")
        return DomainReservation(domain_id)
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    start = preferred if preferred is not None else DOMAIN_ID_MIN + os.getpid() % span
    lock_dir = Path(tempfile.gettempdir())
    for k in range(span):
        domain_id = DOMAIN_ID_MIN + (start - DOMAIN_ID_MIN + k) % span
        handle = open(lock_dir / f"tracked_ems_domain_{domain_id}.lock", "a")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainReservation(domain_id, handle)
    raise RuntimeError(f"all ROS domain ids {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX} are held by other sessions")


# ------------------------------------------------------------------ environment
def process_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The full current environment plus what every ROS child process needs."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    # peer scripts under test/ (integration/msgs_peer.py) import the shared helpers by name, as the tests do
    env["PYTHONPATH"] = os.pathsep.join([str(TEST_DIR), *filter(None, [env.get("PYTHONPATH")])])
    if extra:
        env.update(extra)
    return env


# ------------------------------------------------------------------ waiting
def wait_for(
    condition: Callable[[], T],
    timeout_s: float,
    *,
    what: str = "condition",
    step: Callable[[], object] | None = None,
    poll_s: float = 0.02,
) -> T:
    """Return ``condition()``'s first truthy value; raise TimeoutError after ``timeout_s``.

    ``step`` runs between checks instead of a short poll sleep, e.g.
    ``step=lambda: executor.spin_once(timeout_sec=0.05)`` to process callbacks.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"timed out after {timeout_s:.1f} s waiting for {what}")
        if step is not None:
            step()
        else:
            time.sleep(poll_s)


# ------------------------------------------------------------------ processes
@dataclass
class Proc:
    """A child process started by :func:`start_process`; output goes to ``log_path``."""

    args: list[str]
    popen: subprocess.Popen[bytes]
    log_path: Path

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        """Everything the process wrote so far (stdout and stderr interleaved)."""
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except FileNotFoundError:
            return ""

    def tail(self, n_chars: int = 3000) -> str:
        return self.output()[-n_chars:]

    def wait_for_output(self, pattern: str, timeout_s: float) -> re.Match[str]:
        """Wait until the output matches regex ``pattern``; fail early if the process exits."""
        regex = re.compile(pattern, re.MULTILINE)

        def check() -> re.Match[str] | None:
            match = regex.search(self.output())
            if match is None and not self.alive():
                # One last read: the match may have been written just before exit.
                match = regex.search(self.output())
                if match is None:
                    code = self.poll()
                    msg = f"{self.args[0]} exited {code} before printing {pattern!r}:\n{self.tail()}"
                    raise AssertionError(msg)
            return match

        return wait_for(check, timeout_s, what=f"{pattern!r} in the output of {' '.join(self.args)}")

    def wait(self, timeout_s: float) -> int:
        """Wait for the process to exit on its own; return its exit code."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise TimeoutError(
                f"{' '.join(self.args)} still running after {timeout_s:.1f} s:\n{self.tail()}"
            ) from None

    def send_signal(self, sig: int) -> None:
        """Signal the whole process group (the ROS wheels re-exec Python once)."""
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.popen.pid, sig)

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each with ``timeout_s``; return the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.alive():
                break
            self.send_signal(sig)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        # Reap anything left in the group (e.g. a grandchild that ignored the signal).
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, signal.SIGKILL)
        return code


def start_process(
    args: Sequence[str | os.PathLike[str]],
    *,
    log_path: Path,
    env: Mapping[str, str] | None = None,
    cwd: Path | None = None,
) -> Proc:
    """Start ``args`` with the full environment (:func:`process_env` + ``env``), in its own
    process group, stdout+stderr to ``log_path``, stdin closed."""
    argv = [os.fspath(a) for a in args]
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "wb") as log:
        popen = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=process_env(env),
            cwd=os.fspath(cwd or REPO_ROOT),
            start_new_session=True,
        )
    return Proc(argv, popen, log_path)


def python_process(
    script_args: Sequence[str | os.PathLike[str]], *, log_path: Path, env: Mapping[str, str] | None = None
) -> Proc:
    """:func:`start_process` for ``sys.executable`` + ``script_args`` (the venv's Python)."""
    return start_process([sys.executable, *script_args], log_path=log_path, env=env)


@contextlib.contextmanager
def running(proc: Proc, timeout_s: float = 10.0) -> Iterator[Proc]:
    """Context manager that always stops ``proc`` on exit, even when the test fails."""
    try:
        yield proc
    finally:
        proc.stop(timeout_s)
