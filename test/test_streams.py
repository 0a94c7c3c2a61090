"""tracked_ems/streams.py: a bad stamp is refused on its own and never poisons the stream."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tracked_ems.errors import InputError
from tracked_ems.streams import StampGate, StampPolicy


def feed(gate: StampGate, stamps: list[float], clock: float | None = None) -> list[bool]:
    accepted = []
    for stamp in stamps:
        try:
            gate.check(stamp, clock if clock is not None else None)
            accepted.append(True)
        except InputError:
            accepted.append(False)
    return accepted


def test_a_far_future_stamp_is_refused_against_the_clock_and_the_stream_goes_on() -> None:
    gate = StampGate("odometry")
    assert gate.check(10.0, 10.0) is None
    with pytest.raises(InputError, match="ahead of the clock"):
        gate.check(1e12, 11.0)
    for t in (11.0, 12.0, 13.0):
        gate.check(t, t)  # the correct messages after it are all accepted
    assert gate.last_s == 13.0 and gate.refused_total == 1


def test_a_jump_back_is_refused_alone() -> None:
    gate = StampGate("battery")
    assert feed(gate, [1.0, 2.0, 0.5, 3.0, 4.0]) == [True, True, False, True, True]


def test_an_outlier_reference_without_a_clock_costs_only_the_reanchor_run() -> None:
    gate = StampGate("genset state", StampPolicy(reanchor_after=3))
    accepted = feed(gate, [1.0, 2.0, 1e9, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert accepted == [True, True, True, False, False, True, True, True]
    assert gate.reanchored == 1 and gate.last_s == 7.0


def test_equal_stamps_are_accepted_a_resend() -> None:
    gate = StampGate("forecast")
    assert feed(gate, [5.0, 5.0, 5.0 - 1e-9]) == [True, True, True]


def test_not_finite_stamps_are_refused() -> None:
    gate = StampGate("profile")
    assert feed(gate, [math.nan, math.inf, 1.0]) == [False, False, True]


def test_a_stream_refused_for_long_is_reported() -> None:
    gate = StampGate("odometry", StampPolicy(error_after_s=2.0, reanchor_after=100))
    gate.check(100.0, 100.0)
    for now in (101.0, 102.0, 103.5):
        with pytest.raises(InputError):
            gate.check(50.0 - now, now)  # all behind the reference, going backwards: no re-anchor
    assert gate.refusing(103.5) and "refused 3" in gate.status(103.5)
    gate.check(104.0, 104.0)
    assert not gate.refusing(104.0) and gate.status(104.0) == ""


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(0.01, 10.0), min_size=1, max_size=40), st.integers(0, 39), st.floats(1e5, 1e15))
def test_one_poisoned_stamp_costs_at_most_the_reanchor_run(steps: list[float], at: int, poison: float) -> None:
    stamps = [sum(steps[: i + 1]) for i in range(len(steps))]  # a stream advancing by >= 10 ms
    at = min(at, len(stamps))
    gate = StampGate("odometry")
    accepted = feed(gate, [*stamps[:at], poison, *stamps[at:]])
    assert all(accepted[:at])
    # without a clock the poison is taken, then the stream re-anchors: reanchor_after - 1 lost
    assert accepted[at + 1:].count(False) == min(len(stamps) - at, gate.policy.reanchor_after - 1)
    assert all(accepted[at + gate.policy.reanchor_after:])
