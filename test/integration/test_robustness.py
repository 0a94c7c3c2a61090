"""Bad input and bad parameters over real DDS: malformed messages on every input topic kill no
node, each is warned about (throttled) and the outputs stay inside their limits (plant_sim refuses
the injected setpoints as not its EMS's, README "Guarded setpoint path"); out-of-range
parameters are rejected at start and on a runtime set."""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from graph_helpers import Listener, assert_setpoints_inside_limits, node_cmd
from helpers import Proc, start_process

pytestmark = pytest.mark.integration
pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

MIN_ROUNDS = 20
INJECT_TIMEOUT_S = 20.0
INJECTED = "injected"  # frame_id of the test's own (bad) messages, so its listener can tell them apart


class Graph:
    def __init__(self, procs: dict[str, Proc], listener: Listener) -> None:
        self.procs, self.listener = procs, listener

    def outputs(self, topic: str) -> list[Any]:
        return [m for _, m in self.listener.msgs[topic] if m.header.frame_id != INJECTED]

    def setpoint_stamps(self) -> list[int]:
        from tracked_ems.ros.topics import TOPIC_SETPOINT

        return [m.header.stamp.sec for m in self.outputs(TOPIC_SETPOINT)]


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    from diagnostic_msgs.msg import DiagnosticArray

    from tracked_ems.ros.topics import TOPIC_DIAGNOSTICS, TOPIC_FORECAST, TOPIC_PROFILE, TOPIC_SETPOINT
    from tracked_ems_msgs.msg import GensetSetpoint, SpeedProfile, VelocityForecast

    logs = tmp_path_factory.mktemp("robustness")
    procs = {name: start_process(cmd, log_path=logs / f"{name}.log") for name, cmd in (
        ("ems", node_cmd("ems")), ("velocity_predictor", node_cmd("velocity_predictor", predictor="markov")),
        ("speed_planner", node_cmd("speed_planner")),
        ("plant_sim", node_cmd("plant_sim", scenario="stop_and_go", rate=10.0)))}
    listener = Listener({TOPIC_SETPOINT: GensetSetpoint, TOPIC_PROFILE: SpeedProfile,
                         TOPIC_FORECAST: VelocityForecast, TOPIC_DIAGNOSTICS: DiagnosticArray})
    g = Graph(procs, listener)
    try:
        listener.wait(lambda: len(g.setpoint_stamps()) >= 8, 60, "the graph running (8 setpoints)")
        yield g
    finally:
        listener.close()
        for proc in procs.values():
            proc.stop()


def bad_messages(now_s: float) -> dict[str, list[Any]]:
    """Malformed messages for every input topic of the graph (stamps 'now' unless going backwards)."""
    from nav_msgs.msg import Path as PathMsg

    from tracked_ems.ems.strategy import Decision, Mode
    from tracked_ems.model.genset import GensetSetpoint as CoreSetpoint
    from tracked_ems.ros import convert, topics

    def stamped(msg: Any, t: float = now_s) -> Any:
        msg.header.stamp = convert.time_msg(t)
        msg.header.frame_id = INJECTED
        return msg

    def odom(v: float = 1.0, x: float = 0.0, t: float = now_s) -> Any:
        return stamped(convert.odom_msg(t, x, 0.0, 0.0, v, 0.0, INJECTED, "base_link"), t)

    def battery(soc: float, t: float = now_s) -> Any:
        msg = convert.battery_msg(t, 0.5, 650.0, 0.0, 96.0)
        msg.percentage = soc
        return stamped(msg, t)

    def genset(speed: float) -> Any:
        return stamped(convert.genset_state_msg(convert.GensetSample(now_s, speed, 0.0, 0.0, 0.0, 0.0)))

    def profile(**change: Any) -> Any:
        msg = convert.uniform_speed_profile_msg([1.0, 2.0, 3.0], 1.0, now_s, INJECTED)
        for k, v in change.items():
            setattr(msg, k, v)
        return stamped(msg)

    def forecast(valid: bool = True, t: float = now_s, **change: Any) -> Any:
        msg = convert.forecast_msg(convert.ForecastSample(t, "bad", 1.0, 1.0, np.ones(5), np.ones(5)), valid, "test")
        for k, v in change.items():
            setattr(msg, k, v)
        return stamped(msg, t)

    def setpoint(torque: float = 100.0, mode: int = 0) -> Any:
        msg = convert.setpoint_msg(Decision(CoreSetpoint(2000.0, torque), Mode.MPC, 0.0), now_s, 0.0)
        msg.mode = mode
        return stamped(msg)

    one_point = convert.path_msg([0.0, 1.0], [0.0, 0.0], now_s, INJECTED)
    one_point.poses = one_point.poses[:1]
    short_cloud = convert.path_attributes_msg(convert.PathAttributes(now_s, v_max_mps=np.ones(3)), INJECTED)
    short_cloud.data = short_cloud.data[:-4]
    return {
        topics.TOPIC_PATH: [stamped(PathMsg()), stamped(one_point),
                            stamped(convert.path_msg([0.0, math.nan, 2.0], [0.0, 0.0, 0.0], now_s, INJECTED))],
        topics.TOPIC_SPEED_LIMITS: [stamped(convert.path_attributes_msg(
            convert.PathAttributes(now_s, v_max_mps=np.array([1.0, -1.0])), INJECTED)), stamped(short_cloud)],
        topics.TOPIC_ODOM: [odom(v=math.nan), odom(v=500.0), odom(x=math.inf), odom(t=1.0)],
        topics.TOPIC_BATTERY: [battery(1.5), battery(math.nan), battery(0.5, t=1.0)],
        topics.TOPIC_GENSET_STATE: [genset(math.nan), genset(-100.0)],
        topics.TOPIC_PROFILE: [profile(v_mps=[1.0, math.nan, 2.0]), profile(v_mps=[1.0, -1.0, 2.0]),
                               profile(t_s=[0.0, 1.0]), profile(v_mps=[], s_m=[], a_mps2=[], t_s=[], curvature_1pm=[])],
        topics.TOPIC_FORECAST: [forecast(v_mps=[1.0, math.nan]), forecast(v_mps=[]), forecast(valid=False),
                                forecast(dt_s=0.0), forecast(t=1.0)],
        topics.TOPIC_SETPOINT: [setpoint(torque=math.nan), setpoint(mode=9)],
    }


def message_class(topic: str) -> Any:
    from tracked_ems.ros.topics import GRAPH_TOPICS
    from tracked_ems.ros.topics import message_class as cls

    return cls(GRAPH_TOPICS[topic])


def test_malformed_inputs_kill_no_node_and_are_warned_about(graph: Graph) -> None:
    from tracked_ems.ros import topics
    from tracked_ems.ros.node import WARN_THROTTLE_S

    node = graph.listener.node
    messages = bad_messages(float(graph.setpoint_stamps()[-1]))
    qos = {topics.TOPIC_PATH: topics.QOS_LATCHED, topics.TOPIC_SPEED_LIMITS: topics.QOS_LATCHED,
           topics.TOPIC_SETPOINT: topics.QOS_SETPOINT}  # plant_sim requests the setpoint's deadline and lease
    pubs = {topic: node.create_publisher(message_class(topic), topic, qos.get(topic, topics.QOS_STATE))
            for topic in messages}
    reads = {"speed_planner": (topics.TOPIC_PATH, topics.TOPIC_SPEED_LIMITS, topics.TOPIC_ODOM),
             "velocity_predictor": (topics.TOPIC_ODOM, topics.TOPIC_PROFILE),
             "ems": (topics.TOPIC_ODOM, topics.TOPIC_BATTERY, topics.TOPIC_GENSET_STATE, topics.TOPIC_PROFILE,
                     topics.TOPIC_FORECAST),
             "plant_sim": (topics.TOPIC_SETPOINT, topics.TOPIC_PROFILE)}
    readers = {topic: sum(topic in topics for topics in reads.values()) for topic in messages}
    # every reader of a topic matched to the injector (one match is not enough: discovery is per pair)
    graph.listener.wait(lambda: all(p.get_subscription_count() >= readers[t] for t, p in pubs.items()), 20,
                        "injectors matched by every reader")
    def warnings(name: str, topic: str) -> int:
        # plant_sim refuses a setpoint from another publisher than its EMS before reading it (setpoint_guard)
        said = "ignoring a setpoint on" if (name, topic) == ("plant_sim", topics.TOPIC_SETPOINT) else \
            "ignoring bad message on"
        return len(re.findall(rf"WARN.*{said} {re.escape(topic)}", graph.procs[name].output()))

    def all_warned() -> bool:
        return all(warnings(name, topic) for name, topics in reads.items() for topic in topics)

    # Inject until every node has warned about every bad topic it reads: a writer that matched
    # a reader may still be unknown to that reader, which drops an unknown writer's samples.
    before = len(graph.setpoint_stamps())
    start, rounds = time.monotonic(), 0
    while rounds < MIN_ROUNDS or (not all_warned() and time.monotonic() - start < INJECT_TIMEOUT_S):
        for topic, msgs in messages.items():
            for msg in msgs:
                pubs[topic].publish(msg)
        for _ in range(3):
            graph.listener.spin()
        rounds += 1
    injected_s = time.monotonic() - start
    node.destroy_publisher(pubs[topics.TOPIC_SETPOINT])  # gone, plant_sim takes its EMS's setpoints again
    # the graph goes on, every node alive, the outputs inside their limits
    graph.listener.wait(lambda: len(graph.setpoint_stamps()) >= before + 10, 30, "10 more setpoints")
    for name, proc in graph.procs.items():
        assert proc.alive(), f"{name} died:\n{proc.tail()}"
    stamps = graph.setpoint_stamps()
    assert stamps == sorted(stamps), "setpoint stamps went backwards"
    assert_setpoints_inside_limits(graph.outputs(topics.TOPIC_SETPOINT))
    for msg in graph.outputs(topics.TOPIC_FORECAST):
        assert all(0.0 <= v <= 8.0 for v in msg.v_mps), msg.v_mps
    for msg in graph.outputs(topics.TOPIC_PROFILE):
        assert all(0.0 <= v <= 8.0 + 1e-9 for v in msg.v_mps) and all(math.isfinite(v) for v in msg.v_mps)
    # each node warned about each bad input topic it reads, throttled (not once per message)
    graph.listener.wait(all_warned, 10, "a warning from every node about every bad topic it reads")
    allowed = 2 + int(injected_s / WARN_THROTTLE_S)
    for name, read_topics in reads.items():
        log = graph.procs[name].output()
        for topic in read_topics:
            sent = rounds * len(messages[topic])
            assert 1 <= warnings(name, topic) <= allowed, (
                f"{name}: {warnings(name, topic)} warnings for {sent} bad {topic} messages in {injected_s:.1f} s")
        assert "Traceback" not in log, log


def test_out_of_range_parameter_is_rejected_at_start(tmp_path: Path) -> None:
    planner = start_process(node_cmd("speed_planner", v_max_mps=-1.0), log_path=tmp_path / "planner.log")
    predictor = start_process(node_cmd("velocity_predictor", v_min_mps=9.0), log_path=tmp_path / "predictor.log")
    assert planner.wait(timeout_s=60) == 2
    assert re.search(r"v_max_mps", planner.output()), planner.output()
    assert predictor.wait(timeout_s=60) == 2  # in range alone, but not below v_max_mps (the dataclass says so)
    assert re.search(r"v_min_mps", predictor.output()), predictor.output()


def test_an_override_of_no_parameter_is_warned_about(tmp_path: Path) -> None:
    proc = start_process(node_cmd("speed_planner", v_max_mpz=3.0), log_path=tmp_path / "planner.log")
    try:
        proc.wait_for_output(r"WARN.*ignored: no parameter v_max_mpz on this node", timeout_s=30)
    finally:
        proc.stop()


def test_out_of_range_parameter_is_rejected_on_a_runtime_set(graph: Graph) -> None:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    listener = graph.listener

    def set_param(node_name: str, name: str, value: Any) -> Any:
        client = AsyncParameterClient(listener.node, node_name)
        listener.wait(lambda: client.services_are_ready(), 20, f"{node_name} parameter services")
        future = client.set_parameters([Parameter(name, value=value)])
        listener.wait(future.done, 20, f"set {node_name} {name}")
        return future.result().results[0]

    def get_param(node_name: str, name: str) -> Any:
        client = AsyncParameterClient(listener.node, node_name)
        future = client.get_parameters([name])
        listener.wait(future.done, 20, f"get {node_name} {name}")
        return future.result().values[0].double_value

    checks: list[tuple[str, str, Any, bool, Callable[[str], bool]]] = [
        ("speed_planner", "v_max_mps", -1.0, False, lambda r: "range" in r),
        ("velocity_predictor", "v_min_mps", 9.0, False, lambda r: "v_min_mps" in r),
        ("ems", "supervisor.solve_budget_s", 0.0, False, lambda r: "range" in r),
        ("plant_sim", "scenario", "proving_ground", False, lambda r: "read-only" in r or "read only" in r),
        ("ems", "supervisor.solve_budget_s", 0.3, True, lambda r: True),
    ]
    for node_name, name, value, ok, reason in checks:
        result = set_param(node_name, name, value)
        assert result.successful == ok, (node_name, name, value, result.reason)
        assert reason(result.reason), result.reason
    assert get_param("speed_planner", "v_max_mps") == 8.0
    assert get_param("ems", "supervisor.solve_budget_s") == 0.3
    started = len(graph.setpoint_stamps())
    listener.wait(lambda: len(graph.setpoint_stamps()) >= started + 3, 30, "setpoints after the parameter changes")


def test_every_node_publishes_diagnostics(graph: Graph) -> None:
    from tracked_ems.ros.topics import TOPIC_DIAGNOSTICS

    def statuses() -> dict[str, dict[str, str]]:
        return {st.name: {kv.key: kv.value for kv in st.values} for _, msg in graph.listener.msgs[TOPIC_DIAGNOSTICS]
                for st in msg.status}

    names = {f"tracked_ems/{n}" for n in ("ems", "velocity_predictor", "speed_planner", "plant_sim")}
    got = graph.listener.wait(lambda: statuses() if names <= set(statuses()) else None, 20, "diagnostics of all nodes")
    assert "last_decision_stamp_s" in got["tracked_ems/ems"]
    assert got["tracked_ems/velocity_predictor"]["predictor"] == "markov"
    assert int(got["tracked_ems/plant_sim"]["steps"]) > 0
