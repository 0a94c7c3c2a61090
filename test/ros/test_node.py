"""ros.node: run_node's life of a node (spin, finished, close, exit codes) and the base's helpers, in-process."""

from __future__ import annotations

import signal
from collections.abc import Iterator, Sequence

import pytest

pytest.importorskip("rclpy")

from rclpy.executors import Executor  # noqa: E402

from tracked_ems.errors import InputError  # noqa: E402
from tracked_ems.ros import topics  # noqa: E402
from tracked_ems.ros.node import GraphNode, run_node  # noqa: E402


@pytest.fixture(autouse=True)
def keep_signal_handlers() -> Iterator[None]:
    """run_node installs its own SIGINT/SIGTERM handlers: give pytest its own back."""
    saved = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, handler)


class TimedNode(GraphNode):
    """Finishes on its own after a few timer ticks; records its life."""

    life: list[str] = []

    def __init__(self) -> None:
        super().__init__("test_timed_node")
        self.ticks = 0
        self.wall_timer(0.01, self.tick)
        self.exit_code = 3

    def tick(self) -> None:
        self.ticks += 1
        self.finished = self.ticks >= 3

    def close(self) -> None:
        TimedNode.life.append(f"closed after {self.ticks} ticks")


class OwnLoopNode(GraphNode):
    """A node whose loop is its own (as a bag player): it overrides spin and fails in it."""

    life: list[str] = []

    def __init__(self) -> None:
        super().__init__("test_own_loop_node")

    def spin(self, executor: Executor, stop: Sequence[int]) -> None:
        OwnLoopNode.life.append(f"spin, stop={list(stop)}")
        raise InputError("the bag is damaged past its summary")

    def close(self) -> None:
        OwnLoopNode.life.append("closed")


def test_a_node_that_finishes_ends_the_loop_is_closed_and_gives_its_exit_code() -> None:
    TimedNode.life.clear()
    assert run_node(TimedNode, ["test"]) == 3
    assert TimedNode.life == ["closed after 3 ticks"]


def test_an_input_error_in_spin_exits_2_after_close() -> None:
    OwnLoopNode.life.clear()
    assert run_node(OwnLoopNode, ["test"]) == 2
    assert OwnLoopNode.life == ["spin, stop=[]", "closed"]


def test_a_factory_input_error_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    def factory() -> GraphNode:
        raise InputError("plant_sim.scenario is empty")

    assert run_node(factory, ["test"]) == 2
    assert capsys.readouterr().err.strip() == "error: plant_sim.scenario is empty"


def test_qos_profile_builds_the_graph_profiles() -> None:
    latched = topics.qos_of(topics.TOPIC_PATH)
    assert latched == topics.qos_profile(1, transient_local=True)
    assert topics.qos_profile(10, reliable=False) != topics.QOS_STATE
    assert topics.qos_of(topics.TOPIC_ODOM) == topics.qos_profile(10)
