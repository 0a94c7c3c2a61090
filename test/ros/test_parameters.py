"""ros/parameters.py: the node parameters' descriptors come from the field declarations."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rclpy")

from tracked_ems.ems.mpc import MpcParams  # noqa: E402
from tracked_ems.params import param_infos  # noqa: E402
from tracked_ems.planning.params import PlannerParams  # noqa: E402
from tracked_ems.ros.parameters import DataclassParameters, NodeTiming, PlantSimParams  # noqa: E402


@pytest.fixture(scope="module")
def node():  # type: ignore[no-untyped-def]
    import rclpy
    from rclpy.node import Node

    rclpy.init(args=[])
    n = Node("parameters_test")
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown()


def test_descriptors_carry_ranges_descriptions_and_choices(node) -> None:  # type: ignore[no-untyped-def]
    group = DataclassParameters(node, MpcParams, MpcParams(), prefix="mpc.")
    assert group.value == MpcParams()
    (d,) = node.describe_parameters(["mpc.soc_points"])
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (3, 100_000)
    assert "SOC grid" in d.description
    (cost,) = node.describe_parameters(["mpc.cost"])
    assert cost.additional_constraints == "one of: route, terminal, eq4"
    (pull,) = node.describe_parameters(["mpc.soc_pull_g_per_soc2"])
    assert pull.floating_point_range[0].from_value == 0.0 and pull.description.endswith("[g]")


def test_open_lower_bound_excludes_zero(node) -> None:  # type: ignore[no-untyped-def]
    DataclassParameters(node, PlannerParams, PlannerParams())
    (d,) = node.describe_parameters(["v_max_mps"])
    rng = d.floating_point_range[0]
    assert 0.0 < rng.from_value < 1e-300 and rng.to_value == 50.0
    from rclpy.parameter import Parameter

    assert not node.set_parameters([Parameter("v_max_mps", value=0.0)])[0].successful
    assert not node.set_parameters([Parameter("v_max_mps", value=60.0)])[0].successful
    assert node.set_parameters([Parameter("v_max_mps", value=6.0)])[0].successful


@pytest.mark.parametrize("cls", [NodeTiming, PlantSimParams, PlannerParams, MpcParams])
def test_every_field_range_reaches_the_descriptor(cls) -> None:  # type: ignore[no-untyped-def]
    from tracked_ems.ros.parameters import descriptor

    for name, info in param_infos(cls).items():
        value = getattr(cls(), name)
        d = descriptor(name, value, info)
        assert d.read_only == info.read_only
        if isinstance(value, float) and info.hi is not None:
            assert d.floating_point_range[0].to_value == info.hi
            assert math.isclose(d.floating_point_range[0].from_value, info.lo or 0.0, abs_tol=1e-300)
        if isinstance(value, int) and not isinstance(value, bool) and info.hi is not None:
            assert d.integer_range[0].to_value == info.hi
