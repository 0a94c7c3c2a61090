from dataclasses import dataclass
from pathlib import Path

import pytest

from tracked_ems.config import from_mapping, load_params, read_yaml, to_mapping
from tracked_ems.errors import InputError


@dataclass(frozen=True)
class Inner:
    gain: float
    enabled: bool = True


@dataclass(frozen=True)
class Outer:
    name: str
    steps: int
    inner: Inner
    levels: tuple[float, ...] = ()


def test_nested_mapping_with_coercion_and_defaults():
    obj = from_mapping(Outer, {"name": "a", "steps": 3, "inner": {"gain": 2}, "levels": [1, 2.5]}, "t")
    assert obj == Outer("a", 3, Inner(2.0, True), (1.0, 2.5))
    assert to_mapping(obj)["levels"] == [1.0, 2.5]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"name": "a", "steps": 3, "inner": {"gain": 1}, "extra": 1}, "unknown parameter"),
        ({"name": "a", "inner": {"gain": 1}}, "missing parameter steps"),
        ({"name": "a", "steps": 1.5, "inner": {"gain": 1}}, "expected an integer"),
        ({"name": "a", "steps": 1, "inner": {"gain": "x"}}, r"t.inner.gain: expected a number"),
        ({"name": "a", "steps": 1, "inner": {"gain": float("nan")}}, "finite"),
        ({"name": "a", "steps": 1, "inner": {"gain": 1, "enabled": 1}}, "true/false"),
    ],
)
def test_bad_values_name_the_parameter(data, message):
    with pytest.raises(ValueError, match=message):
        from_mapping(Outer, data, "t")


def test_ros_parameter_file_is_unwrapped(tmp_path):
    path = tmp_path / "node.yaml"
    path.write_text("my_node:\n  ros__parameters:\n    inner:\n      gain: 4.0\n    name: n\n    steps: 2\n")
    assert read_yaml(path)["steps"] == 2
    assert load_params(Inner, "node", section="inner", path=path) == Inner(4.0)


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        read_yaml(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        read_yaml(bad)


def test_unknown_key_names_file_section_and_key(tmp_path: Path) -> None:
    from tracked_ems.ems.mpc import MpcParams

    path = tmp_path / "ems.yaml"
    path.write_text("ems:\n  ros__parameters:\n    mpc:\n      horizon_steps: 5\n      horizon_step: 6\n")
    with pytest.raises(InputError, match=r"ems\.yaml:mpc\.horizon_step: unknown parameter"):
        load_params(MpcParams, "ems", section="mpc", path=path)


def test_unknown_key_of_a_flat_node_file(tmp_path: Path) -> None:
    from tracked_ems.planning.params import load_planner_params

    path = tmp_path / "speed_planner.yaml"
    path.write_text("speed_planner:\n  ros__parameters:\n    v_max_mps: 5.0\n    vmax: 3.0\n")
    with pytest.raises(InputError, match=r"speed_planner\.yaml:speed_planner\.vmax: unknown parameter"):
        load_planner_params(path)


def test_unknown_section_is_an_error(tmp_path: Path) -> None:
    from tracked_ems.ems.mpc import MpcParams

    path = tmp_path / "ems.yaml"
    path.write_text("ems:\n  ros__parameters:\n    mpc:\n      horizon_steps: 5\n    mcp:\n      cost: eq4\n")
    with pytest.raises(InputError, match=r"ems\.yaml:mcp: unknown section"):
        load_params(MpcParams, "ems", section="mpc", path=path)
