"""The launcher's --set check (tracked_ems/ros/overrides.py): what it takes a node to declare is what
the node declares, and a wrong name or type is refused with the item named."""

from __future__ import annotations

import pytest

pytest.importorskip("tracked_ems_msgs.msg", reason="tracked_ems_msgs not built (run scripts/setup.sh)")

from tracked_ems.errors import InputError  # noqa: E402
from tracked_ems.ros.overrides import LAUNCHED_NODES, check_overrides, declared_parameters, ros_type  # noqa: E402


def test_the_static_declarations_are_the_nodes_own() -> None:
    """Names and ROS types equal what the live node classes declare (headless, no DDS)."""
    from rclpy.parameter import Parameter

    from tracked_ems.replay.headless import HeadlessGraph

    types = {Parameter.Type.BOOL: "bool", Parameter.Type.INTEGER: "integer", Parameter.Type.DOUBLE: "double",
             Parameter.Type.STRING: "string", Parameter.Type.STRING_ARRAY: "string array"}
    with HeadlessGraph() as graph:
        for node in graph.nodes:
            name = node.get_name()
            live = {p: types[node.describe_parameter(p).type and Parameter.Type(node.describe_parameter(p).type)]
                    for p in node._parameters}
            static = {p: ros_type(v) for p, v in declared_parameters(name).items()}
            assert static == live, name
    assert "wait_for_nodes" in declared_parameters("plant_sim") and set(LAUNCHED_NODES) >= {"ems", "plant_sim"}


@pytest.mark.parametrize(("item", "says"), [
    ("plant_sim:rate:=fast", "a double, got a string"),
    ("plant_sim:rate:=10", "a double, got an integer"),
    ("plant_sim:seed:=12.5", "an integer, got a double"),
    ("plant_sim:follow_planner:=1", "a bool, got an integer"),
    ("plant_sim:scenario:=7", "a string, got an integer"),
    ("plant_sim:wait_for_nodes:=[1, 2]", "a string array"),
    ("plant_sim:rate:=[1", "no YAML value"),
    ("ems:mpc.horizon_stepz:=3", "has no parameter mpc.horizon_stepz"),
    ("bag_player:rate:=1.0", "no node bag_player"),
    ("ems:=3", "expected NODE:PARAM:=VALUE"),
    ("ems", "expected NODE:PARAM:=VALUE"),
])
def test_a_bad_override_is_refused_naming_it(item: str, says: str) -> None:
    with pytest.raises(InputError, match="--set ") as info:
        check_overrides([item])
    assert says in str(info.value) and item in str(info.value)


def test_good_overrides_pass() -> None:
    check_overrides(["plant_sim:rate:=2.5", "plant_sim:seed:=3", "plant_sim:follow_planner:=false",
                     "plant_sim:scenario:=stop_and_go", "plant_sim:wait_for_nodes:=[bag_recorder]",
                     "ems:mpc.horizon_steps:=5", "velocity_predictor:predictor:=markov", "ems:use_sim_time:=true",
                     "plant_sim:output_dir:="])
