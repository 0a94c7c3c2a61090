"""Stamp checks for an input stream: one bad stamp is refused on its own and never becomes the
reference that later messages must follow.

A node keeps one :class:`StampGate` per input topic and asks :meth:`StampGate.check` with each
message's stamp and the node's clock. A stamp is refused when it is

- further than ``future_tolerance_s`` ahead of the node's clock (when the clock is known), or
- before the last accepted stamp by more than ``backward_tolerance_s`` (a jump back).

Refused stamps do not move the reference. If the reference itself was the outlier (a far-future
stamp that the clock could not catch, e.g. in a replay without a clock), the stream's later
messages are all "before" it; after ``reanchor_after`` consecutive refused messages whose stamps
advance among themselves, the gate takes them as the stream's time again and says so. A gate that
has refused every message for ``error_after_s`` reports itself as refusing (ERROR in diagnostics).

Pure: times are passed in, nothing here reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tracked_ems.errors import InputError
from tracked_ems.params import check_ranges, param


@dataclass(frozen=True)
class StampPolicy:
    """Every node's stamp checks (ROS parameters ``stamps.*`` of each node)."""

    future_tolerance_s: float = param(5.0, unit="s", lo=0.0, hi=1e6,
                                      description="a stamp further ahead of the node's clock is refused")
    backward_tolerance_s: float = param(1e-6, unit="s", lo=0.0, hi=60.0,
                                        description="a stamp further before the stream's last one is refused")
    reanchor_after: int = param(3, unit="", lo=1, hi=1000,
                                description="refused, advancing stamps in a row that become the stream's time")
    error_after_s: float = param(5.0, unit="s", lo=0.0, hi=1e6,
                                 description="refusing every message of a stream this long is an ERROR")

    def __post_init__(self) -> None:
        check_ranges(self, "stamps")


class StampGate:
    """Accepts or refuses the stamps of one input stream (see the module docstring)."""

    def __init__(self, stream: str, policy: StampPolicy | None = None) -> None:
        self.stream = stream
        self.policy = policy or StampPolicy()
        self.last_s: float | None = None  # the last accepted stamp
        self.refused = 0  # refused since the last accepted stamp
        self.refused_total = 0
        self.reanchored = 0
        self._refusing_since_s: float | None = None  # node clock at the first of the current refusals
        self._run: list[float] = []  # advancing refused stamps behind the reference (re-anchor candidates)

    def check(self, stamp_s: float, now_s: float | None = None) -> None:
        """Accept ``stamp_s`` (it becomes the reference) or raise InputError naming why.
        ``now_s``: the node's clock, None or <= 0 when it is not known (sim time before /clock)."""
        clock = now_s if now_s is not None and math.isfinite(now_s) and now_s > 0.0 else None
        if not math.isfinite(stamp_s):
            self._refuse(clock)
            raise InputError(f"{self.stream} stamp {stamp_s} is not finite")
        if clock is not None and stamp_s > clock + self.policy.future_tolerance_s:
            self._refuse(clock)
            raise InputError(f"{self.stream} stamp {stamp_s:.3f} s is {stamp_s - clock:.3f} s ahead of the clock "
                             f"({clock:.3f} s; tolerance {self.policy.future_tolerance_s:g} s)")
        if self.last_s is not None and stamp_s < self.last_s - self.policy.backward_tolerance_s:
            if self._reanchors(stamp_s, clock):
                return
            self._refuse(clock)
            raise InputError(f"{self.stream} stamp {stamp_s:.3f} s is before the previous {self.last_s:.3f} s")
        self._accept(stamp_s)

    def _reanchors(self, stamp_s: float, clock: float | None) -> bool:
        """A refused stamp behind the reference: does it complete a run that makes the new time?"""
        if self._run and stamp_s <= self._run[-1] + self.policy.backward_tolerance_s:
            self._run = []
        self._run.append(stamp_s)
        if len(self._run) < self.policy.reanchor_after:
            return False
        self.reanchored += 1
        self._accept(stamp_s)
        return True

    def _accept(self, stamp_s: float) -> None:
        self.last_s, self.refused, self._refusing_since_s, self._run = stamp_s, 0, None, []

    def _refuse(self, clock: float | None) -> None:
        self.refused += 1
        self.refused_total += 1
        if self._refusing_since_s is None and clock is not None:
            self._refusing_since_s = clock

    def refusing(self, now_s: float | None) -> bool:
        """Whether every message for ``error_after_s`` (by the node's clock) has been refused."""
        if self.refused == 0 or self._refusing_since_s is None or now_s is None:
            return False
        return now_s - self._refusing_since_s >= self.policy.error_after_s

    def status(self, now_s: float | None) -> str:
        """Empty when healthy; else one line for diagnostics."""
        if not self.refusing(now_s):
            return ""
        return f"{self.stream}: refused {self.refused} message(s) in a row (stamps before {self.last_s} s or ahead)"
