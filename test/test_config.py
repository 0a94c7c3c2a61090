from dataclasses import dataclass

import pytest

from tracked_ems.config import from_mapping, load_params, read_yaml, to_mapping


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
