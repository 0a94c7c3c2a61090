"""A bag played by bag_player (x10, /clock) through the live speed_planner, velocity_predictor
and ems nodes (separate processes, use_sim_time) gives the setpoints recorded in the bag.

The player plays the plant's next local path at its stamp (not when the recorder got it,
just after the previous step's setpoint) and waits for the path's readers to hold it, as
the plant does, so the nodes see each step's inputs as on the vehicle. One period in 50
may still differ when a wall-clock input timeout of a node fires on a loaded machine.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import REPO_ROOT, Proc, wait_for

from tracked_ems.bags.reader import BagReader
from tracked_ems.replay.compare import Tolerance, compare_setpoints, describe_comparison, recorded_setpoints
from tracked_ems.ros.convert import SetpointSample, setpoint_from_msg, stamp_to_s

pytestmark = [pytest.mark.integration, pytest.mark.replay]

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

BAG = REPO_ROOT / "bags" / "default_300s"
WINDOW_S = 60.0
RATE = 10.0
NODES = ("speed_planner", "velocity_predictor", "ems")
MIN_EQUAL_FRACTION = 0.98


def node_args(name: str) -> list[str]:
    return ["-m", f"tracked_ems.ros.nodes.{name}_node", "--ros-args", "-p", "use_sim_time:=true",
            "--params-file", str(REPO_ROOT / "config" / f"{name}.yaml")]  # fmt: skip


def test_live_nodes_reproduce_the_recorded_setpoints(start_proc: Callable[..., Proc], tmp_path: Path) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from tracked_ems_msgs.msg import GensetSetpoint

    reader = BagReader(BAG)
    end_ns = reader.start_ns + int(WINDOW_S * 1e9)
    expected = [
        s for s in recorded_setpoints(reader.raw_messages(["/ems/genset_setpoint"])) if s.t_s * 1e9 < end_ns
    ]
    last_t = max(s.t_s for s in expected)

    context = rclpy.Context()
    rclpy.init(context=context)
    got: dict[float, SetpointSample] = {}
    try:
        probe = rclpy.create_node("setpoint_probe", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)

        def on_setpoint(msg: GensetSetpoint) -> None:
            got.setdefault(round(stamp_to_s(msg.header.stamp), 9), setpoint_from_msg(msg))

        sub = probe.create_subscription(GensetSetpoint, "/ems/genset_setpoint", on_setpoint,
                                        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))  # fmt: skip
        nodes = [start_proc(node_args(name), python=True, name=name) for name in NODES]
        wait_for(lambda: sub.get_publisher_count() > 0, 60, what="the ems node's setpoint publisher",
                 step=lambda: executor.spin_once(timeout_sec=0.05))  # fmt: skip
        player = start_proc(
            ["-m", "tracked_ems.ros.nodes.bag_player_node", "--ros-args", "-p", f"bag:={BAG}", "-p", f"rate:={RATE}",
             "-p", f"end_offset_s:={WINDOW_S}", "-p", "wait_for_subscribers_s:=60.0",
             "-p", f"wait_for_nodes:=[{','.join(NODES)}]"],
            python=True, name="player",
        )  # fmt: skip

        def done() -> bool:
            return any(abs(t - last_t) < 1e-6 for t in got) or player.poll() not in (None, 0)

        wait_for(
            done,
            120,
            what=f"the setpoint for t = {last_t} s",
            step=lambda: executor.spin_once(timeout_sec=0.05),
        )
        assert player.wait(timeout_s=30) == 0, player.tail()
        for node in nodes:
            assert node.alive(), f"{node.args}: died\n{node.tail()}"
    finally:
        rclpy.try_shutdown(context=context)

    live = [s for s in got.values() if s.t_s * 1e9 < end_ns]
    comparison = compare_setpoints(expected, live, Tolerance())
    report = "\n".join(describe_comparison(comparison))
    assert comparison["matched"] == len(expected), report
    assert comparison["differing_steps"] <= (1 - MIN_EQUAL_FRACTION) * len(expected), report
